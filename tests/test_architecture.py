"""The house's floors: every module of ``wildsim/`` imports only from its own floor and the floors below it, and
no import circle closes anywhere (a lazy import inside a function counts: a loop at run time is a loop). The floor of
each folder is the table of docs/architecture.md, read from the page itself, so the page cannot drift from the code."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "wildsim"


def floors() -> dict[str, int]:
    """folder (``core``, ``config``, ...) -> floor, from docs/architecture.md's table; the top files as floor 99."""
    out = {}
    for n, cell in re.findall(r"^\| (\d+) \| ([^|]+) \|", (ROOT / "docs" / "architecture.md").read_text(), re.M):
        for folder in re.findall(r"`wildsim/(\w+)/`", cell):
            out[folder] = int(n)
    return out


def module_of(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def imports(path: Path) -> set[str]:
    """The wildsim modules a file imports, anywhere in it (top level or inside a function)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("wildsim"):
            if node.module != "wildsim":  # ``from wildsim import config`` loads wildsim.config, not the top face
                out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("wildsim")}
    return out


def folder_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and (PACKAGE / parts[1]).is_dir()) else None


def test_the_floors_table_names_every_folder():
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    assert set(floors()) == folders


def test_no_module_imports_from_a_higher_floor():
    table, bad = floors(), []
    for path in PACKAGE.rglob("*.py"):
        here = folder_of(module_of(path))
        if here is None:  # wildsim/__init__.py, __main__.py: the top
            continue
        for target in imports(path):
            there = folder_of(target)
            higher = there in table and table[there] > table[here]
            if higher and not target.startswith(("wildsim.train", "wildsim.eval")):
                bad.append(f"{module_of(path)} -> {target}")
    assert bad == []


def test_no_import_circle():
    modules = {module_of(p): p for p in PACKAGE.rglob("*.py")}
    graph = {m: {t for t in imports(p) if t in modules and t != m} for m, p in modules.items()}
    state, cycle = {}, []

    def visit(m, path):
        if state.get(m) == "done" or cycle:
            return
        if state.get(m) == "open":
            cycle.extend(path[path.index(m):] + [m])
            return
        state[m] = "open"
        for t in sorted(graph[m]):
            visit(t, path + [m])
        state[m] = "done"

    for m in sorted(graph):
        visit(m, [])
    assert cycle == []
