"""What every command-line tool shares: user errors end in one line and a non-zero exit, never a traceback.

    if __name__ == "__main__":
        cli.run(main)

A bad value, file or checkpoint (``ValueError`` and its kinds: ``ConfigError``, ``DataError``, ``CheckpointError``)
or a failed read or write (``OSError``: a missing path, a full or read-only disk) prints ``error: <message>`` and
exits with status 2; Ctrl-C exits with 130; anything else prints one line naming it as an internal error and exits
with status 1. ``WILDSIM_DEBUG=1`` in the environment shows the full traceback instead.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable

DEBUG_VARIABLE = "WILDSIM_DEBUG"


def run(main: Callable[[list[str] | None], object], argv: list[str] | None = None) -> None:
    """Call ``main(argv)`` as a command-line entry point (see the module docstring); an ``int`` it returns is the
    exit status."""
    try:
        result = main(argv)
    except SystemExit:
        raise
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
    except (ValueError, OSError) as e:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    except Exception as e:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"internal error: {type(e).__name__}: {e} (set {DEBUG_VARIABLE}=1 for the traceback, and please "
              f"report it)", file=sys.stderr)
        raise SystemExit(1) from None
    if isinstance(result, int) and not isinstance(result, bool):
        raise SystemExit(result)
