"""The package: what it installs (``wildsim`` only: the learners and tools as ``wildsim.train``, ``wildsim.eval``),
the ``wildsim`` command, and one name per module in a checkout.

The install tests build throwaway virtual environments whose dependencies are this one's (a ``.pth`` file naming
this environment's site-packages, so nothing is downloaded), install the checkout into them as a wheel and as an
editable install (``scripts/setup.sh``'s command), and run them from a folder holding a user's own ``train.py``
and ``eval.py``.
"""

import ast
import importlib
import json
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import types
from dataclasses import dataclass
from pathlib import Path

import pytest

from wildsim import __main__ as dispatcher
from wildsim.core import checkout

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
# The files a build reads (a copy of them is built, so that the checkout gets no build/ or egg-info).
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "wildsim", "train", "eval", "assets")


def run(cmd: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, timeout=timeout)
    assert out.returncode == 0, f"{cmd}: exit {out.returncode}\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    return out


# ---------------------------------------------------------------------------------------------------
# The layout: pyproject's packages are the checkout's package folders, under wildsim.


def package_folders() -> dict[str, Path]:
    """Every package the checkout holds, by its installed name: wildsim/..., train/... as wildsim.train..., etc."""
    out = {}
    for top, name in (("wildsim", "wildsim"), ("train", "wildsim.train"), ("eval", "wildsim.eval")):
        for init in sorted((ROOT / top).rglob("__init__.py")):
            rel = init.parent.relative_to(ROOT / top).parts
            out[".".join((name, *rel))] = init.parent
    return out


def test_pyproject_installs_every_package_folder_under_wildsim_and_nothing_else():
    setuptools = PYPROJECT["tool"]["setuptools"]
    assert set(setuptools["packages"]) == set(package_folders()) | {"wildsim.assets"}
    assert all(p == "wildsim" or p.startswith("wildsim.") for p in setuptools["packages"])
    assert setuptools["package-dir"] == {"wildsim.train": "train", "wildsim.eval": "eval", "wildsim.assets": "assets"}
    assert PYPROJECT["project"]["scripts"] == {"wildsim": "wildsim.__main__:main"}
    assert PYPROJECT["project"]["license-files"] == ["LICENSE"] and (ROOT / "LICENSE").read_text().startswith("MIT")


def test_a_checkout_gives_wildsim_train_and_eval_its_own_folders():
    from importlib.machinery import PathFinder

    import wildsim.eval.paper
    import wildsim.train.common

    assert checkout.in_checkout()  # ahead of the path (and of any editable install's finder, which follows it)
    assert sys.meta_path.index(checkout.CheckoutFinder) < sys.meta_path.index(PathFinder)
    assert Path(wildsim.train.common.__file__).resolve() == ROOT / "train" / "common.py"
    assert Path(wildsim.eval.paper.__file__).resolve() == ROOT / "eval" / "paper" / "__init__.py"


OLD_NAME = re.compile(r"^(train|eval)\.[\w.:]*$")  # "train.squashed:TanhGaussianDistribution", f"train.{algo}"
NOT_A_MODULE = {"eval.csv", "train.bench"}  # a run's file; the learners' benchmark's name in its JSON


def old_names(path: Path, strings: bool) -> list[str]:
    """The imports of ``train``/``eval`` by their old top-level names in a file (any depth) and, with ``strings``,
    the strings naming one of their modules that way."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if a.name.split(".")[0] in ("train", "eval")]
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module.split(".")[0] in ("train", "eval"):
            bad.append(node.module)
        elif strings and isinstance(node, ast.Constant) and isinstance(node.value, str):
            bad += [node.value] if OLD_NAME.match(node.value) and node.value not in NOT_A_MODULE else []
    return bad


def test_the_code_and_the_tests_name_train_and_eval_only_as_wildsim_train_and_wildsim_eval():
    # The tests' own strings may name the old form: ``python -m eval.main`` from the checkout's root still works.
    bad = {str(p.relative_to(ROOT)): old_names(p, strings=top != "tests")
           for top in ("wildsim", "train", "eval", "tests") for p in sorted((ROOT / top).rglob("*.py"))}
    assert {k: v for k, v in bad.items() if v} == {}


def test_importing_every_learner_and_tool_loads_each_module_under_one_name():
    names = sorted(name + ("" if p.name == "__init__.py" else "." + p.stem)
                   for name, folder in package_folders().items() if name.startswith(("wildsim.train", "wildsim.eval"))
                   for p in folder.glob("*.py"))
    code = ("import importlib, sys\n"
            f"for m in {names!r}: importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('train', 'eval')))")
    out = run([sys.executable, "-c", code], cwd=ROOT)
    assert "wildsim.eval.paper.__main__" in names and out.stdout.strip() == "[]"


# A cell record as a store written before the rename holds it (results/paper/small at e442f40, and
# results/paper/paper/cells/synthetic/eval/baseline/crw/cell.json): the function under its old module name.
OLD_STORE_CELL = {"id": "ff940c20bdae9321", "fn": "eval.paper.cells:evaluate",
                  "params": {"policy": "baseline", "label": "baseline", "preset": "paper-single", "behaviour": "crw",
                             "overrides": {}, "episodes": 100, "first_seed": 42}, "deps": []}


def test_a_cell_id_of_a_store_written_under_the_old_name_is_unchanged():
    from wildsim.eval import sweep

    doc = OLD_STORE_CELL
    new = sweep.Cell("c", "wildsim." + doc["fn"], doc["params"])
    assert sweep.cell_ids([new]) == {"c": doc["id"]}
    renamed = sweep.Cell("c", "wildsim.eval.paper.cells:figure", doc["params"])  # another function: another id
    assert sweep.cell_ids([renamed]) != {"c": doc["id"]}


# ---------------------------------------------------------------------------------------------------
# The wildsim command.


def test_every_command_names_a_tool_with_a_main():
    for name, entry in dispatcher.COMMANDS.items():
        for module, text in (entry.values() if isinstance(entry, dict) else [entry]):
            assert callable(importlib.import_module(module).main), (name, module)
            assert text and "\n" not in text


def test_wildsim_help_lists_every_command_on_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        dispatcher.main(["--help"])
    assert e.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    for name, entry in dispatcher.COMMANDS.items():
        for sub in (entry if isinstance(entry, dict) else [""]):
            assert sum(line.split()[:2 if sub else 1] == f"{name} {sub}".split() for line in lines) == 1, name


@pytest.mark.parametrize("argv, message", [
    (["tran"], "unknown command 'tran'; the commands are train, eval, video"),
    (["train"], "wildsim train needs one of ppo, sac, dqn, mappo, bench"),
    (["train", "a2c"], "unknown train command 'a2c'; the train commands are ppo, sac"),
    ([], "usage: wildsim COMMAND"),
])
def test_a_bad_command_exits_2_naming_it_and_the_choices(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        dispatcher.main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and message in err
    assert argv == [] or (err.startswith("error: ") and err.count("\n") == 1)


def test_a_command_passes_the_rest_of_its_line_to_its_tools_main(monkeypatch, capsys):
    seen = []

    def main(argv):
        seen.append((argv, sys.argv[0]))
        if argv == ["--bad"]:
            raise ValueError("--bad: no such option")
        return 3

    monkeypatch.setitem(sys.modules, "fake_tool", types.SimpleNamespace(main=main))
    monkeypatch.setitem(dispatcher.COMMANDS, "fake", ("fake_tool", "a tool"))
    monkeypatch.setattr(sys, "argv", list(sys.argv))
    with pytest.raises(SystemExit) as e:  # through wildsim.tools.cli.run: an int is the exit status
        dispatcher.main(["fake", "--x", "1", "rest"])
    assert e.value.code == 3 and seen == [(["--x", "1", "rest"], "wildsim fake")]
    with pytest.raises(SystemExit) as e:  # a user error is one line and exit 2
        dispatcher.main(["fake", "--bad"])
    assert e.value.code == 2 and capsys.readouterr().err == "error: --bad: no such option\n"


def test_python_m_wildsim_and_the_old_module_form_run_from_the_checkout():
    assert "train ppo" in run([sys.executable, "-m", "wildsim", "--help"], cwd=ROOT).stdout
    assert "--budget" in run([sys.executable, "-m", "wildsim", "paper", "--help"], cwd=ROOT).stdout
    assert "usage" in run([sys.executable, "-m", "wildsim.eval.paper", "--help"], cwd=ROOT).stdout


# ---------------------------------------------------------------------------------------------------
# Installs, into throwaway environments, used from a folder holding a user's own train.py and eval.py.


def throwaway_venv(path: Path) -> Path:
    """A virtual environment at ``path`` whose dependencies are this environment's (through a ``.pth`` file); its
    python."""
    run([sys.executable, "-m", "venv", "--without-pip", path], cwd=path.parent)
    python = path / "bin" / "python"
    purelib = run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=path).stdout
    (Path(purelib.strip()) / "_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return python


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("user")
    (folder / "train.py").write_text("MINE = 'train'\n")
    (folder / "eval.py").write_text("MINE = 'eval'\n")
    return folder


@dataclass
class Install:
    kind: str  # "wheel" or "editable"
    python: Path  # the throwaway environment's

    @property
    def wildsim(self) -> Path:
        return self.python.parent / "wildsim"


@pytest.fixture(scope="module", params=["wheel", "editable"])
def installed(request, tmp_path_factory) -> Install:
    """A throwaway environment with wildsim installed from a copy of the checkout: as a wheel, or editable
    (``scripts/setup.sh``'s ``pip install --no-deps --no-build-isolation -e .``)."""
    base = tmp_path_factory.mktemp(request.param)
    source = base / "wildsim-src"
    source.mkdir()
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(ROOT / name, source / name)
    python = throwaway_venv(base / "venv")
    editable = ["-e"] if request.param == "editable" else []
    # --ignore-installed: pip neither removes nor reuses the wildsim installed where the dependencies come from.
    run([python, "-m", "pip", "install", "-q", "--disable-pip-version-check", "--no-deps", "--no-build-isolation",
         "--no-index", "--ignore-installed", *editable, source], cwd=base)
    return Install(request.param, python)


@pytest.mark.slow
def test_an_install_leaves_a_users_train_and_eval_theirs(installed, user_folder, tmp_path):
    code = "import train, eval, wildsim.train, wildsim.eval.paper; print(train.MINE, eval.MINE, wildsim.train.__file__)"
    out = run([installed.python, "-c", code], cwd=user_folder).stdout.split()
    assert out[:2] == ["train", "eval"] and out[2].endswith("__init__.py")
    # Nothing installed is called train or eval: from an empty folder there is none.
    code = "import importlib.util as u; print(u.find_spec('train'), u.find_spec('eval'))"
    assert run([installed.python, "-c", code], cwd=tmp_path).stdout.split() == ["None", "None"]


@pytest.mark.slow
def test_an_install_runs_the_tools_from_any_folder(installed, user_folder):
    assert "usage" in run([installed.python, "-m", "wildsim.train.ppo", "--help"], cwd=user_folder).stdout
    assert "train ppo" in run([installed.wildsim, "--help"], cwd=user_folder).stdout
    assert "usage: wildsim train ppo" in run([installed.wildsim, "train", "ppo", "--help"], cwd=user_folder).stdout
    assert "usage" in run([installed.wildsim, "paper", "--help"], cwd=user_folder).stdout
    # The MJCF models come along: a scene builds.
    code = "import wildsim; print(wildsim.make().reset(seed=0)[0].shape)"
    assert run([installed.python, "-c", code], cwd=user_folder).stdout.strip() == "(20,)"


@pytest.mark.slow
def test_the_installed_files_are_wildsim_only(installed, user_folder):
    code = ("import importlib.metadata as m, json; d = m.distribution('wildsim'); "
            "print(json.dumps({'files': [str(f) for f in d.files], 'scripts': [e.value for e in "
            "d.entry_points if e.group == 'console_scripts'], 'license': d.metadata['License-Expression']}))")
    doc = json.loads(run([installed.python, "-c", code], cwd=user_folder).stdout)
    assert doc["scripts"] == ["wildsim.__main__:main"] and doc["license"] == "MIT"
    assert "wildsim-0.1.0.dist-info/licenses/LICENSE" in doc["files"]
    tops = {f.split("/")[0] for f in doc["files"] if not f.startswith("..")}  # ../../../bin/wildsim
    if installed.kind == "wheel":
        assert tops == {"wildsim", "wildsim-0.1.0.dist-info"}
        assert {"wildsim/train/ppo.py", "wildsim/eval/paper/__main__.py", "wildsim/assets/mjcf/scene.xml",
                "wildsim/species/pigeon_fitted.json"} <= set(doc["files"])
    else:  # the editable install's finder maps wildsim's names only
        assert not any(t.split(".")[0] in ("train", "eval") for t in tops)
        finder = next(installed.python.parents[1].rglob("__editable___wildsim_*_finder.py")).read_text()
        mapping = ast.literal_eval(finder.split("MAPPING: dict[str, str] = ", 1)[1].split("\n", 1)[0])
        assert sorted(mapping) == ["wildsim", "wildsim.assets", "wildsim.eval", "wildsim.train"]
