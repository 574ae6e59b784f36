"""``eval.agree``: a regenerated result against the committed one within a tolerance, not bit for bit; numbers
that differ by more, a key only one side has, text that changed, are listed by key path or table cell."""

from __future__ import annotations

import json

import pytest

from wildsim.eval import agree


def test_json_numbers_agree_within_the_tolerance_and_machine_keys_are_left_out(tmp_path):
    a = {"crw": {"mean": {"total_reward": 0.7731127833844222, "distance_m": 103.0693813589886}, "episodes": 100},
         "machine": {"cpu_model": "Intel"}, "wall_clock_s": 12.0, "invocation": {"command": "x"}}
    b = {"crw": {"mean": {"total_reward": 0.7731127833844221, "distance_m": 103.06938135898864}, "episodes": 100},
         "machine": {"cpu_model": "AMD EPYC"}, "wall_clock_s": 30.0, "invocation": {"command": "y"}}
    (tmp_path / "a.json").write_text(json.dumps(a))
    (tmp_path / "b.json").write_text(json.dumps(b))
    assert agree.main([str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 0
    b["crw"]["mean"]["total_reward"] = 0.7731
    b["crw"]["extra"] = 1
    (tmp_path / "b.json").write_text(json.dumps(b))
    diffs = agree.compare(tmp_path / "a.json", tmp_path / "b.json")
    assert diffs == ["crw.extra: only in the second file", "crw.mean.total_reward: 0.7731127833844222 against 0.7731"]
    assert agree.main([str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 1


def test_markdown_tables_are_compared_cell_by_cell(tmp_path):
    a = "caption with /tmp/x\n\n| Metric | CRW |\n|---|---|\n| Total reward | 0.773 ± 0.028 |\n| n | 1,000 |\n"
    b = "caption with /tmp/y\n\n| Metric | CRW |\n|---|---|\n| Total reward | 0.773 ± 0.028 |\n| n | 1,000 |\n"
    assert agree.compare_markdown(a, b, 1e-9, 1e-12) == []  # captions are not compared
    c = b.replace("0.773 ± 0.028", "0.774 ± 0.028")
    assert agree.compare_markdown(a, c, 1e-9, 1e-12) == ["line 5, cell 2: '0.773 ± 0.028' against '0.774 ± 0.028'"]
    assert agree.compare_markdown(a, c, 1e-2, 0) == []
    d = b.replace("Total reward", "Reward")
    assert agree.compare_markdown(a, d, 1e-9, 1e-12) == ["line 5, cell 1: 'Total reward' against 'Reward'"]


def test_files_of_two_kinds_or_not_json_are_one_line_errors(tmp_path):
    (tmp_path / "a.json").write_text("{")
    (tmp_path / "b.md").write_text("| x |")
    (tmp_path / "c.json").write_text("{}")
    with pytest.raises(SystemExit, match="not of one kind"):
        agree.main([str(tmp_path / "a.json"), str(tmp_path / "b.md")])
    with pytest.raises(SystemExit, match="is not JSON"):
        agree.main([str(tmp_path / "a.json"), str(tmp_path / "c.json")])
