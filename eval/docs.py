"""Rewrite the generated blocks of README.md and docs/ from the committed result files.

    python -m eval.docs            # rewrite the blocks in place
    python -m eval.docs --check    # change nothing; exit 1 naming each stale block

A block is an HTML comment (hidden on a rendered page), the generated text, and `<!-- end -->`:

    <!-- include: results/table2/table.md -->           the whole markdown file
    ...
    <!-- end -->
    <!-- include: results/fidelity/table.md table=2 --> only its 2nd table
    ...
    <!-- end -->
    <!-- include: results/paper/paper/REPORT.md section=Cells: done, missing, time -->
    ...                                                 the first table under that heading
    <!-- end -->
    <!-- value: results/bench/dynamic.json:envs.2.env_steps_per_s:,.0f -->15,749<!-- end -->

A value is `file:key path:format`: the key path is dot-separated (list items by index) and the format is a
Python format spec, applied with `format()` (`.3f`, `,.0f`, `.0%`, `.0e`; empty: `str`). Markers inside
fenced code blocks are left alone. Result files are only read, as text or JSON: nothing in them is run.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

from wildsim.tools import cli

ROOT = Path(__file__).resolve().parent.parent
# A fenced code block (left as it is, so markers can be shown in one), or a generated block.
BLOCK = re.compile(r"(^```.*?^```)|<!-- (include|value): (.+?) -->(.*?)<!-- end -->", re.DOTALL | re.MULTILINE)


class DocsError(ValueError):
    """A marker that names a missing file, key or table."""


def doc_files(root: Path = ROOT) -> list[Path]:
    """README.md and every markdown page under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def _source(root: Path, name: str) -> Path:
    path = (root / name).resolve()
    if not path.is_relative_to(root.resolve()) or not path.is_file():
        raise DocsError(f"{name}: no such result file in the repository")
    return path


def tables(text: str) -> list[str]:
    """The markdown tables of a text (runs of lines starting with '|'), in order."""
    found, current = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            found.append("\n".join(current))
            current = []
    return found


def section(text: str, heading: str) -> str | None:
    """The lines under the markdown heading ``heading`` (any level) up to the next heading; None without it."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if re.fullmatch(r"#+ " + re.escape(heading), line.strip())]
    if not starts:
        return None
    rest = lines[starts[0] + 1:]
    end = next((i for i, line in enumerate(rest) if line.startswith("#")), len(rest))
    return "\n".join(rest[:end])


def include(root: Path, spec: str) -> str:
    """`FILE`, `FILE table=N` or `FILE section=HEADING`: the file's text, its Nth table (1-based), or the first table
    under its heading HEADING (which keeps pointing at the same table when tables are added above it)."""
    name, _, which = spec.partition(" table=")
    heading = None
    if not which:
        name, _, heading = spec.partition(" section=")
    text = _source(root, name).read_text().strip()
    if heading:
        found = tables(section(text, heading) or "")
        if not found:
            raise DocsError(f"{name}: asked for the first table under the heading {heading!r}, found none")
        return found[0]
    if not which:
        return text
    found = tables(text)
    if not which.isdigit() or not 1 <= int(which) <= len(found):
        raise DocsError(f"{name}: asked for table {which}, the file has {len(found)}")
    return found[int(which) - 1]


def value(root: Path, spec: str) -> str:
    """`FILE:key.path:format`: one JSON value, formatted."""
    try:
        name, keys, fmt = spec.split(":", 2)
    except ValueError:
        raise DocsError(f"value {spec!r}: expected FILE:key.path:format") from None
    item = json.loads(_source(root, name).read_text())
    for key in keys.split("."):
        try:
            item = item[int(key)] if isinstance(item, list) else item[key]
        except (KeyError, IndexError, ValueError, TypeError):
            raise DocsError(f"{name}: no key {keys!r} (failed at {key!r})") from None
    try:
        return format(item, fmt)
    except (ValueError, TypeError):
        raise DocsError(f"{name}:{keys}: cannot format {item!r} as {fmt!r}") from None


def render(text: str, root: Path = ROOT) -> tuple[str, list[str]]:
    """The text with every block regenerated, and the markers of the blocks that changed."""
    changed = []

    def fill(match: re.Match) -> str:
        fence, kind, spec, old = match.groups()
        if fence:
            return fence
        new = f"\n{include(root, spec)}\n" if kind == "include" else value(root, spec)
        if new != old:
            changed.append(f"<!-- {kind}: {spec} -->")
        return f"<!-- {kind}: {spec} -->{new}<!-- end -->"

    return BLOCK.sub(fill, text), changed


def main(argv: list[str] | None = None, root: Path = ROOT) -> int:
    parser = cli.parser("wildsim.eval.docs", __doc__, epilog=True)
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a block is stale")
    args = parser.parse_args(argv)
    stale = []
    for path in doc_files(root):
        try:
            new, changed = render(path.read_text(), root)
        except DocsError as err:
            print(f"{path.relative_to(root)}: {err}", file=sys.stderr)
            return 2
        name = path.relative_to(root)
        if args.check:
            stale += [f"stale: {name}: {marker}" for marker in changed]
        elif changed:
            path.write_text(new)
            print(f"rewrote {len(changed)} blocks in {name}")
    if args.check:
        print("\n".join(stale) or "docs: every generated block matches the result files", file=sys.stderr)
    return 1 if stale else 0


if __name__ == "__main__":
    cli.run(main)
