"""The one rollout loop (``wildsim.sim.rollout``) and the import boundaries of the library."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wildsim.config import resolve
from wildsim.sim.rollout import EpisodeRecords, Step, Stopwatch, first_episodes, unroll
from wildsim.sim.simulator import Simulator

ROOT = Path(__file__).resolve().parent.parent
HOVER = np.zeros((1, 1, 5))  # zero direction: hover


def short_sim(n_envs: int = 3, max_steps: int = 5, autoreset: bool = True) -> Simulator:
    return Simulator(resolve("paper-single", **{"world.max_steps": max_steps}), n_envs=n_envs, seed=0,
                     autoreset=autoreset)


def test_unroll_hands_every_step_to_the_recorders_in_order_and_stops_at_max_steps():
    sim = short_sim(1, max_steps=100)
    seen: list[tuple[str, int]] = []
    inputs = []

    def policy(obs):
        inputs.append(obs.copy())
        return HOVER

    n = unroll(sim, policy, [lambda s: seen.append(("a", s.t)), lambda s: seen.append(("b", s.t))], max_steps=3)
    assert n == 3 and seen == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)]
    assert len(inputs) == 3 and int(sim.step_count[0]) == 3


def test_unroll_checks_until_after_each_step_and_needs_a_stop():
    sim = short_sim(1, max_steps=100)
    assert unroll(sim, lambda _: HOVER, until=lambda s: s.t == 4) == 5  # steps t = 0..4
    with pytest.raises(ValueError, match="never stops"):
        unroll(sim, lambda _: HOVER)


def test_step_done_is_terminated_or_truncated():
    s = Step(0, np.zeros(3), np.zeros(3), np.array([True, False, False]), np.array([False, True, False]), {})
    assert s.done.tolist() == [True, True, False]


def test_first_episodes_records_each_env_once_with_autoreset():
    # 5-step episodes truncate at step 5 in every env at once; auto-reset restarts them, and nothing more is kept.
    sim = short_sim(3, max_steps=5)
    told = []
    records = first_episodes(sim, lambda _: np.zeros((3, 1, 5)), progress=told.append)
    assert records.complete and sorted(records.records) == [0, 1, 2] and told == [3]
    assert records.column("length").tolist() == [5.0, 5.0, 5.0]
    assert records.column("track_fraction").tolist() == [1.0, 1.0, 1.0]
    assert int(sim.step_count[0]) == 0  # auto-reset right after the last recorded step


def test_episode_records_keep_the_first_episode_of_a_finished_env():
    # Without auto-reset a finished env keeps reporting its episode: only the first report counts.
    sim = short_sim(2, max_steps=3, autoreset=False)
    records = EpisodeRecords(2)
    unroll(sim, lambda _: np.zeros((2, 1, 5)), [records], max_steps=6)
    assert records.column("length").tolist() == [3.0, 3.0]


def test_stopwatch_stops_a_rollout_after_its_time():
    sim = short_sim(1, max_steps=10_000)
    clock = Stopwatch(0.05)
    n = unroll(sim, lambda _: HOVER, until=clock)
    assert n >= 1 and clock.elapsed >= 0.05


# ---------------------------------------------------------------------------------------------------
# Import boundaries: the library (``wildsim`` itself: wildsim/*.py, wildsim/animals, wildsim/data) never imports
# (or launches) the learners or the tools, ``wildsim.train`` and ``wildsim.eval`` (the checkout's train/ and eval/,
# the top-level packages ``train`` and ``eval`` before they were installed under ``wildsim``), and its folders import
# each other one way only. Two modules name them, by design, in strings: the ``wildsim`` command (wildsim/__main__.py),
# which imports a tool only to run it, and wildsim/core/checkout.py, which says where a checkout keeps them.
LIBRARY = sorted((ROOT / "wildsim").rglob("*.py"))
NAMING_THEM = {ROOT / "wildsim" / "__main__.py", ROOT / "wildsim" / "core" / "checkout.py"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def learner_or_tool(module: str) -> bool:
    """Whether ``module`` is (in) ``wildsim.train`` or ``wildsim.eval``, or their old names ``train``, ``eval``."""
    parts = module.split(".")
    return parts[0] in ("train", "eval") or parts[:2] in (["wildsim", "train"], ["wildsim", "eval"])


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth of the file (function-level imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
    return out


def test_the_library_imports_nothing_from_train_or_eval():
    assert module_name(LIBRARY[0]).startswith("wildsim") and "wildsim.sim.simulator" in map(module_name, LIBRARY)
    bad = {module_name(p): sorted(m for m in imports(p) if learner_or_tool(m)) for p in LIBRARY}
    assert {k: v for k, v in bad.items() if v} == {}


def test_the_library_launches_no_train_or_eval_module():
    # e.g. ``subprocess.run([sys.executable, "-m", f"wildsim.train.{algo}"])``: the string constant "wildsim.train."
    launch = re.compile(r"^(wildsim\.(train|eval)\b|(train|eval)\.)[\w.:]*$")
    assert launch.match("wildsim.train.") and launch.match("train.ppo") and launch.match("wildsim.eval.paper.cells:x")
    assert not launch.match("train") and not launch.match("wildsim.trainer")
    bad = [module_name(p) for p in LIBRARY if p not in NAMING_THEM for node in ast.walk(ast.parse(p.read_text()))
           if isinstance(node, ast.Constant) and isinstance(node.value, str) and launch.match(node.value)]
    assert bad == []


def test_importing_every_library_module_loads_no_train_or_eval():
    # wildsim.__main__ included: its table names the tools, and ``wildsim --help`` imports none of them.
    names = [module_name(p) for p in LIBRARY]
    code = ("import importlib, sys\n"
            f"for m in {names!r}: importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('train', 'eval') or "
            "m.split('.')[:2] in (['wildsim', 'train'], ['wildsim', 'eval'])))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]"


# Edges from the top-level modules or the animal models into ``wildsim.data`` (which imports both: config,
# movement, the models' base); each would close a folder-level loop. The replay model is an entry point.
KNOWN_LOOP_EDGES: set[tuple[str, str]] = set()


def as_module(name: str) -> str:
    """``wildsim.data.replay.load_bank`` -> ``wildsim.data.replay``: the longest prefix that is a module file."""
    parts = name.split(".")
    while parts and not ((ROOT / Path(*parts)).with_suffix(".py").exists() or (ROOT / Path(*parts)).is_dir()):
        parts.pop()
    return ".".join(parts)


def test_no_folder_level_import_loop_between_wildsim_and_wildsim_data():
    top = [p for p in LIBRARY if p.parent.name in ("wildsim", "animals")]
    into_data = {(module_name(p), as_module(m)) for p in top for m in imports(p) if m.startswith("wildsim.data")}
    assert into_data <= KNOWN_LOOP_EDGES
    data = [p for p in LIBRARY if p.parent.name == "data"]
    assert not any(m.startswith("wildsim.tools.bench") for p in data for m in imports(p))


def test_camera_frames_are_a_read_only_view_of_the_observed_frames():
    sim = short_sim(2)
    frames = sim.camera_frames  # (E, D, 3, 3), row 0 the view direction, which the observation carries
    assert frames.shape == (2, 1, 3, 3) and not frames.flags.writeable
    view = [sim.layout.index(f) for f in ("view_x", "view_y", "view_z")]
    np.testing.assert_allclose(sim.obs[..., view], frames[..., 0, :], atol=1e-6)
