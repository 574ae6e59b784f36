"""The README's Python tour runs as written."""

from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_tour_runs():
    text = README.read_text()
    code = text.split("```python", 1)[1].split("```", 1)[0]
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)  # noqa: S102 - our own documentation
    assert scope["obs"].shape == (1024, 1, 20)
    assert set(scope["fleet"].possible_agents) == {"drone0", "drone1", "drone2"}


def test_readme_states_both_setup_commands_and_ci_uses_the_test_one():
    lines = README.read_text().split("```bash", 1)[1].split("```", 1)[0].strip().splitlines()
    assert len(lines) == 2 and lines[0].endswith("-m eval.main") and lines[1].endswith("-m pytest")
    ci = (README.parent / ".ci" / "run").read_text()
    assert lines[1] in ci.splitlines()
