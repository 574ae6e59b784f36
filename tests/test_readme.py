"""The README and docs/: set-up commands, the Python tour, links, and numbers generated from result files."""

import json
import re
import shutil
from pathlib import Path

import pytest

from wildsim.eval import docs

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
SETUP = ["bash scripts/setup.sh && .venv/bin/python -m eval.main",
         "bash scripts/setup.sh && .venv/bin/python -m pytest"]


def test_readme_tour_runs():
    text = README.read_text()
    code = text.split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["obs"].shape == (1024, 1, 20)
    assert set(scope["fleet"].possible_agents) == {"drone0", "drone1", "drone2"}


def test_readme_opens_with_the_two_setup_commands_and_ci_runs_the_test_one_verbatim():
    text = README.read_text()
    first_block = text.split("```", 2)[1]
    assert first_block.startswith("bash\n")
    assert first_block.removeprefix("bash\n").strip().splitlines() == SETUP
    assert text.index("```bash") < text.index("\n## ")  # before the first section
    assert SETUP[1] in (ROOT / ".ci" / "run").read_text().splitlines()


def test_docs_generated_blocks_match_the_committed_result_files():
    assert docs.main(["--check"]) == 0


def _copy_docs_and_results(tmp_path: Path) -> Path:
    (tmp_path / "wildsim").mkdir()
    shutil.copy(README, tmp_path / "README.md")
    for folder in ("docs", "results", "wildsim/species"):
        shutil.copytree(ROOT / folder, tmp_path / folder)
    return tmp_path


def test_docs_check_fails_when_a_result_file_changes_and_the_rewrite_fixes_it(tmp_path, capsys):
    root = _copy_docs_and_results(tmp_path)
    bench = root / "results" / "bench" / "dynamic.json"
    data = json.loads(bench.read_text())
    data["envs"][2]["env_steps_per_s"] = 12345.6
    bench.write_text(json.dumps(data))
    table = root / "results" / "table2" / "table.md"
    table.write_text(table.read_text().replace("0.906 ± 0.009", "0.907 ± 0.009"))

    assert docs.main(["--check"], root=root) == 1
    err = capsys.readouterr().err
    assert "results/bench/dynamic.json:envs.2.env_steps_per_s" in err and "include: results/table2/table.md" in err
    assert docs.main([], root=root) == 0
    assert docs.main(["--check"], root=root) == 0
    assert "-->12,346<!-- end -->" in (root / "README.md").read_text()
    assert "0.907 ± 0.009" in (root / "docs" / "results.md").read_text()


def test_markers_render_values_and_tables_and_leave_code_blocks_alone(tmp_path):
    (tmp_path / "r.json").write_text('{"a": {"b": [1.5, 2345.678]}}')
    (tmp_path / "t.md").write_text("caption\n\n| x |\n|---|\n| 1 |\n\n## Cells: done, time\n\ntext\n\n"
                                   "| y |\n|---|\n| 2 |\n\n## Next\n\n| z |\n|---|\n| 3 |\n")
    text = ("v <!-- value: r.json:a.b.1:,.1f -->old<!-- end -->\n"
            "<!-- include: t.md table=2 -->\nold\n<!-- end -->\n"
            "<!-- include: t.md section=Cells: done, time -->\nold\n<!-- end -->\n"
            "```text\n<!-- value: r.json:a.b.0:.1f -->kept<!-- end -->\n```\n")
    new, changed = docs.render(text, tmp_path)
    assert new == ("v <!-- value: r.json:a.b.1:,.1f -->2,345.7<!-- end -->\n"
                   "<!-- include: t.md table=2 -->\n| y |\n|---|\n| 2 |\n<!-- end -->\n"
                   "<!-- include: t.md section=Cells: done, time -->\n| y |\n|---|\n| 2 |\n<!-- end -->\n"
                   "```text\n<!-- value: r.json:a.b.0:.1f -->kept<!-- end -->\n```\n")
    assert len(changed) == 3
    assert docs.render(new, tmp_path) == (new, [])


@pytest.mark.parametrize("marker", [
    "<!-- value: r.json:a.c:.1f --><!-- end -->",      # no such key
    "<!-- value: r.json:a.b.7:.1f --><!-- end -->",    # no such index
    "<!-- value: r.json:a:.1f --><!-- end -->",        # a dict is not a number
    "<!-- value: missing.json:a:.1f --><!-- end -->",  # no such file
    "<!-- value: ../r.json:a:.1f --><!-- end -->",     # outside the repository
    "<!-- include: t.md table=3 -->\n<!-- end -->",    # no such table
    "<!-- include: t.md section=Cells -->\n<!-- end -->",  # no such heading
    "<!-- include: t.md section=Empty -->\n<!-- end -->",  # a heading without a table
])
def test_bad_markers_are_errors_naming_the_file(tmp_path, marker):
    root = tmp_path / "repo"
    root.mkdir()
    (root / "r.json").write_text('{"a": {"b": [1.5]}}')
    (tmp_path / "r.json").write_text('{"a": 1}')
    (root / "t.md").write_text("| x |\n|---|\n\n## Empty\n\ntext\n")
    with pytest.raises(docs.DocsError, match=r"\.(json|md)"):
        docs.render(marker, root)


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _links(path: Path) -> list[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.DOTALL | re.MULTILINE)
    return re.findall(r"\]\(([^)\s]+)\)", text)


@pytest.mark.parametrize("page", docs.doc_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    for link in _links(page):
        if re.match(r"[a-z]+:", link):  # https:, mailto:
            continue
        target, _, anchor = link.partition("#")
        path = (page.parent / target).resolve() if target else page
        assert path.exists(), f"{page.relative_to(ROOT)}: {link}"
        if anchor:
            headings = re.findall(r"^#+ (.+)$", path.read_text(), flags=re.MULTILINE)
            assert anchor in {_slug(h) for h in headings}, f"{page.relative_to(ROOT)}: {link}"
