"""``wildsim.train`` and ``wildsim.eval`` in a source checkout.

The learners and the tools live in the checkout's top-level folders ``train/`` and ``eval/``; installed, they are
the subpackages ``wildsim.train`` and ``wildsim.eval`` (``pyproject.toml`` maps them with ``package-dir``), and
every module imports them by those names only, so none is ever loaded twice under two names. Where ``wildsim`` is
imported from a checkout (the repository root on ``sys.path``, or an editable install), this finder gives the two
names the checkout's own folders, ahead of any other finder: a checkout never runs another checkout's learners
through an editable install made elsewhere, and it needs no install for ``python -m wildsim.train.ppo`` or
``python -m train.ppo`` to work from its root. An installed wheel has the real subpackages, and no finder is added.

It imports nothing from either folder: ``import wildsim`` only says where they are.
"""

from __future__ import annotations

import sys
from importlib.machinery import ModuleSpec
from importlib.util import spec_from_file_location
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent  # wildsim/
ROOT = PACKAGE.parent
FOLDERS = {"wildsim.train": ROOT / "train", "wildsim.eval": ROOT / "eval"}


class CheckoutFinder:
    """A ``sys.meta_path`` finder for exactly ``wildsim.train`` and ``wildsim.eval`` (their submodules are found
    through the packages' ``__path__`` as usual)."""

    @staticmethod
    def find_spec(name: str, path=None, target=None) -> ModuleSpec | None:
        folder = FOLDERS.get(name)
        if folder is None:
            return None
        return spec_from_file_location(name, folder / "__init__.py", submodule_search_locations=[str(folder)])


def in_checkout() -> bool:
    """Whether this ``wildsim`` is a checkout's folder: ``train/`` and ``eval/`` beside it, none inside it."""
    return all((f / "__init__.py").is_file() and not (PACKAGE / f.name).exists() for f in FOLDERS.values())


def install() -> None:
    """Add the finder (first) when ``wildsim`` is a checkout's; idempotent."""
    if in_checkout() and CheckoutFinder not in sys.meta_path:
        sys.meta_path.insert(0, CheckoutFinder)
