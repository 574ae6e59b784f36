"""Do two result files agree, within the tolerance at which results hold across CPUs?

    python -m eval.agree results/main/summary.json outputs/main/summary.json
    python -m eval.agree results/main/baseline_table.md outputs/main/baseline_table.md --rtol 1e-6

A result regenerated on another CPU differs from the committed one in the last bits (numpy's and torch's SIMD
kernels round differently: docs/setup.md, "Where results are exact"); this compares two files number by number with
a relative tolerance (default 1e-9: the rule-based baseline's evaluations agree to 1e-15 between an AVX-512 and an
AVX2 CPU) and an absolute one for numbers near zero. JSON files are compared value by value at every key path;
markdown files table cell by table cell (numbers within the tolerance, any other text exactly). What depends on the
machine and the moment is left out: ``machine``, ``invocation``, ``time``, ``command``, and keys naming wall-clock
seconds or rates. Exit status 0 when they agree, 1 listing where they do not (at most ``--show``), 2 for a user
error."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from wildsim.tools import cli

SKIP_KEYS = ("machine", "invocation", "time", "command")
SKIP_PARTS = ("wall_clock", "seconds", "_per_s", "_s_", "elapsed")
NUMBER = re.compile(r"[-+]?(?:\d[\d,]*\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _skipped(key: str) -> bool:
    return key in SKIP_KEYS or any(p in key for p in SKIP_PARTS) or key.endswith("_s")


def close(a: float, b: float, rtol: float, atol: float) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    if math.isnan(a) and math.isnan(b):
        return True
    return math.isclose(a, b, rel_tol=rtol, abs_tol=atol)


def compare_json(a, b, rtol: float, atol: float, path: str = "") -> list[str]:
    """Where two JSON values differ beyond the tolerance: one line per key path."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            if _skipped(str(k)):
                continue
            where = f"{path}.{k}" if path else str(k)
            if k not in a or k not in b:
                out.append(f"{where}: only in {'the second' if k not in a else 'the first'} file")
                continue
            out += compare_json(a[k], b[k], rtol, atol, where)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} entries against {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in compare_json(x, y, rtol, atol,
                                                                                           f"{path}[{i}]")]
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return [] if close(float(a), float(b), rtol, atol) else [f"{path}: {a!r} against {b!r}"]
    return [] if a == b else [f"{path}: {a!r} against {b!r}"]


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def compare_markdown(a: str, b: str, rtol: float, atol: float) -> list[str]:
    """Where two markdown files' tables differ: cell by cell (numbers within the tolerance, text exactly); lines
    outside tables are not compared (captions and commands name folders)."""
    ta = [(i, ln) for i, ln in enumerate(a.splitlines(), 1) if ln.lstrip().startswith("|")]
    tb = [ln for ln in b.splitlines() if ln.lstrip().startswith("|")]
    if len(ta) != len(tb):
        return [f"{len(ta)} table rows against {len(tb)}"]
    out = []
    for (lineno, la), lb in zip(ta, tb, strict=True):
        ca, cb = _cells(la), _cells(lb)
        if len(ca) != len(cb):
            out.append(f"line {lineno}: {len(ca)} cells against {len(cb)}")
            continue
        for k, (x, y) in enumerate(zip(ca, cb, strict=True)):
            nx, ny = NUMBER.findall(x), NUMBER.findall(y)
            if NUMBER.sub("#", x) != NUMBER.sub("#", y) or len(nx) != len(ny):
                out.append(f"line {lineno}, cell {k + 1}: {x!r} against {y!r}")
            elif not all(close(float(p.replace(",", "")), float(q.replace(",", "")), rtol, atol)
                         for p, q in zip(nx, ny, strict=True)):
                out.append(f"line {lineno}, cell {k + 1}: {x!r} against {y!r}")
    return out


def compare(first: Path, second: Path, rtol: float = 1e-9, atol: float = 1e-12) -> list[str]:
    """The differences between two result files of one kind (JSON, or markdown by its ``.md`` suffix)."""
    try:
        ta, tb = first.read_text(), second.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise cli.UserError(f"eval.agree: cannot read {e.filename or first}: {e}") from None
    if first.suffix == ".md":
        return compare_markdown(ta, tb, rtol, atol)
    try:
        return compare_json(json.loads(ta), json.loads(tb), rtol, atol)
    except ValueError as e:
        raise cli.UserError(f"eval.agree: {first} or {second} is not JSON ({e}); compare .json or .md files") from None


def main(argv: list[str] | None = None) -> int:
    ap = cli.parser("wildsim.eval.agree", __doc__)
    ap.add_argument("first", type=Path, help="a result file (the committed one)")
    ap.add_argument("second", type=Path, help="the same result regenerated")
    ap.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance")
    ap.add_argument("--atol", type=float, default=1e-12, help="absolute tolerance, for numbers near zero")
    ap.add_argument("--show", type=cli.integer(1), default=20, help="differences listed at most")
    args = ap.parse_args(argv)
    if args.first.suffix != args.second.suffix:
        raise cli.UserError(f"eval.agree: {args.first} and {args.second} are not of one kind (their suffixes differ)")
    diffs = compare(args.first, args.second, args.rtol, args.atol)
    if not diffs:
        print(f"agree: {args.first} and {args.second} within rtol {args.rtol:g}, atol {args.atol:g}")
        return 0
    print(f"differ: {len(diffs)} place(s) beyond rtol {args.rtol:g}, atol {args.atol:g}:")
    for d in diffs[:args.show]:
        print(f"  {d}")
    return 1


if __name__ == "__main__":
    cli.run(main)
