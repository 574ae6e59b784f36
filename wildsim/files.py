"""Files that a later run trusts are written whole or not at all: into a temporary file beside the target, then
renamed over it (``os.replace`` is atomic on one file system). A killed process leaves the previous file, or none,
and at most a hidden ``.<name>.tmp-<pid>`` that the next successful write of the same file does not depend on."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block ends without error, removed
    when it raises (a full disk, an interrupt)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> None:
    """``Path.write_text``, atomically."""
    with replacing(path) as tmp:
        tmp.write_text(text)


def write_bytes(path: str | Path, data: bytes) -> None:
    """``Path.write_bytes``, atomically."""
    with replacing(path) as tmp:
        tmp.write_bytes(data)


OUTPUTS = Path("outputs")  # untracked (.gitignore): where tools write by default


def fresh_folder(tool: str, label: str = "") -> Path:
    """A new, empty folder ``outputs/<tool>/<label>-<UTC time>`` (``-2``, ``-3``... when that one exists): a tool's
    default output, so that a run never overwrites an earlier one or a committed result."""
    import time

    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = OUTPUTS / tool / (f"{label}-{stamp}" if label else stamp)
    path, n = base, 1
    while True:
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            n += 1
            path = base.with_name(f"{base.name}-{n}")
