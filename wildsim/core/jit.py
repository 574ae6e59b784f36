"""Compiling the step's kernels with numba: ``kernel(fn)`` is ``fn`` compiled (``nopython``, ``nogil``), its machine
code cached between processes in the user's cache folder, never in the source tree.

The cache folder is ``$NUMBA_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/wildsim/numba`` (``~/.cache/wildsim/numba``);
numba keys each entry by the source file's path and time stamp, so an edited kernel is compiled afresh. Where no
cache can be written, the kernel is compiled in each process (a fraction of a second per kernel, at its first call).
Importing this module imports numba: the modules that hold kernels are imported only by the compiled engine
(``Simulator(..., engine="numba")``, docs/speed.md).
"""

from __future__ import annotations

import os
from pathlib import Path

import numba


def cache_dir() -> Path:
    """Where compiled kernels are cached (see the module docstring)."""
    if numba.config.CACHE_DIR:
        return Path(numba.config.CACHE_DIR)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "wildsim" / "numba"


def _use_user_cache() -> bool:
    """Point numba's cache at ``cache_dir()`` unless the user chose one; False where it cannot be written."""
    if numba.config.CACHE_DIR:
        return True
    path = cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    if not os.access(path, os.W_OK):
        return False
    numba.config.CACHE_DIR = str(path)
    return True


_CACHE = _use_user_cache()


def kernel(fn):
    """``fn`` compiled by numba (nopython, nogil; cached in ``cache_dir()`` where it can be written)."""
    if _CACHE:
        try:
            return numba.njit(cache=True, nogil=True)(fn)
        except RuntimeError:  # numba: "cannot cache function ...: no locator available"
            pass
    return numba.njit(nogil=True)(fn)
