"""``python -m eval.fidelity --ablate``: the ablation table of the kinematic-to-dynamic gap, each cause removed by a
real config option, on the same episode seeds in every row."""

from __future__ import annotations

import json

import pytest

from wildsim.config import resolve
from wildsim.eval import fidelity


def test_every_ablation_is_a_real_config_option():
    for key, label, over in fidelity.ABLATIONS:
        cfg = resolve("paper-single", fidelity="dynamic", **over)  # validated like any override
        for k, v in over.items():
            assert fidelity.getattr_path(cfg, k) == v and k in label, key
    assert {k for k, _, _ in fidelity.ABLATIONS} == {"saturation", "lag", "camera", "altitude", "wind"}


@pytest.mark.slow
def test_ablate_writes_the_table_and_the_paired_rows(tmp_path, capsys):
    camera = next(r for r in fidelity.ABLATIONS if r[0] == "camera")
    wind = next(r for r in fidelity.ABLATIONS if r[0] == "wind")
    res = fidelity.ablate(["baseline-paper"], "paper-single", "crw", 2, 42, {"world.max_steps": 40}, tmp_path, 1,
                          rows=(camera, wind), winds=fidelity.ABLATION_WINDS[:1])
    rows = res["baseline-paper"]["calm"]
    assert list(rows) == ["kinematic", "dynamic", "camera", "all"]  # no wind to remove in calm air: not run
    assert rows["camera"]["overrides"] == {"dynamics.gimbal": "two_axis"}
    assert rows["kinematic"]["camera_error_deg_rms"] == 0.0
    # The pitch-stabilised camera looks where it is told far better than the paper's (the cause it removes).
    assert rows["camera"]["camera_error_deg_rms"] < 0.7 * rows["dynamic"]["camera_error_deg_rms"]
    for key in ("dynamic", "camera", "all"):
        assert rows[key]["paired_vs_kinematic"]["n"] == 2
    saved = json.loads((tmp_path / "ablation.json").read_text())
    assert saved["results"]["baseline-paper"]["calm"]["camera"]["total_reward"]["mean"] == pytest.approx(
        rows["camera"]["total_reward"]["mean"])
    text = (tmp_path / "ablation.md").read_text()
    assert "pitch-stabilised camera (dynamics.gimbal=two_axis)" in text and "not run: dynamic, no wind" in text


def test_ablate_is_a_flag_of_the_fidelity_tool(capsys):
    with pytest.raises(SystemExit):
        fidelity.main(["--help"])
    assert "--ablate [POLICY ...]" in capsys.readouterr().out
