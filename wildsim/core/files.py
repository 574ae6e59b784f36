"""Files that a later run trusts are written whole or not at all: into a temporary file beside the target, then
renamed over it (``os.replace`` is atomic on one file system). A killed process leaves the previous file, or none,
and at most a hidden ``.<name>.tmp-<random>`` that the next successful write of the same file does not depend on.

No file is written through a link wildsim did not make: the temporary file is created new (``tempfile.mkstemp``,
``O_EXCL``: a name planted beforehand is never opened), the rename replaces a link at the target instead of writing
through it, and lock files are opened with ``O_NOFOLLOW`` (``open_lock``): a planted link is refused, naming it."""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed over ``path`` when the block ends without error, removed
    when it raises (a full disk, an interrupt)."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.tmp-", suffix=path.suffix, dir=path.parent)
    tmp = Path(name)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; the result gets the mode a plain open would give
        os.close(fd)
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def open_lock(path: str | Path) -> int:
    """A read-write descriptor of the lock file ``path``, created if absent (for ``fcntl.flock``): ``OSError``
    naming it when ``path`` is a symbolic link or not a regular file, which a lock of wildsim's never is (a link
    planted there would have the lock's owner line written through it)."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK, 0o644)
    except OSError as e:
        if path.is_symlink():
            raise OSError(f"{path}: is a symbolic link, not a lock file of wildsim's; remove it") from None
        raise OSError(f"{path}: cannot open the lock file ({e.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OSError(f"{path}: is not a regular file, not a lock file of wildsim's; remove it")
    os.set_blocking(fd, True)
    return fd


def take_lock(path: str | Path) -> tuple[int | None, str]:
    """An exclusive ``flock`` on the lock file ``path`` (``open_lock``) for this process, released when the process
    ends, however it ends, or when the descriptor is closed: ``(fd, "")``, the file then naming this process; or
    ``(None, holder)`` when another process holds it, ``holder`` what that one wrote ("process N on HOST")."""
    import fcntl
    import socket

    fd = open_lock(path)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
        os.close(fd)
        return None, holder
    os.ftruncate(fd, 0)
    os.write(fd, f"process {os.getpid()} on {socket.gethostname()}".encode())
    return fd, ""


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
