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


def test_readme_real_track_numbers_come_from_the_committed_results():
    import json

    text = README.read_text()
    root = README.parent
    for species in ("pigeons", "bats"):
        report = (root / "results" / "data" / species / "fit.md").read_text().splitlines()
        rows = [line for line in report if line.startswith(("| CRW", "| EE", "| POI", "| LPOI", "| crw", "| explore",
                                                            "| exploit", "| fitted", "| pigeon"))]
        assert rows and all(line in text for line in rows), species
        ev = json.loads((root / "results" / "data" / species / "baseline_replay_test" / "summary.json").read_text())
        total = ev["replay"]["mean"]["total_reward"], ev["replay"]["std"]["total_reward"]
        assert f"{total[0]:.3f} ± {total[1]:.3f}" in text
    bench = json.loads((root / "results" / "bench" / "data.json").read_text())
    assert f"**{bench['ingest_s']['median']:.2f} s**" in text
    assert f"**{bench['fit_all_models_s']['median']:.1f} s**" in text
