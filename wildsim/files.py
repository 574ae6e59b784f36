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
