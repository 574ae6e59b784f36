"""Registries of the parts a user may add, kept on the ground floor so that every floor can ask them: the
configuration checks a name against the registry, the floor that defines the parts fills it, and nothing imports
upward to do so.

A ``Registry`` maps a name to a part, or to the part's entry point ``"module:ATTRIBUTE"``, imported when the part is
first used (so that listing names imports nothing). Built-in parts register themselves where they are defined
(``wildsim.task.animals``); parts from other packages arrive through the packaging entry-point group named by the
registry (``[project.entry-points."wildsim.animal_models"]`` in a ``pyproject.toml``), read by ``import wildsim``.
"""

from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any


class Registry:
    """Named parts of one ``kind`` (``"animal model"``), each with flags (``synthetic=True``), in registration
    order. ``group``: the entry-point group third-party packages register under."""

    def __init__(self, kind: str, group: str, flags: tuple[str, ...] = ()):
        self.kind, self.group, self.flag_names = kind, group, flags
        self._parts: dict[str, Any] = {}
        self._flags: dict[str, dict[str, Any]] = {}

    def register(self, name: str, part: Any, replace: bool = False, **flags: Any) -> None:
        """Make ``part`` (or its entry point ``"module:ATTRIBUTE"``) available as ``name``; ``flags`` must give every
        flag of the registry for an entry point (it is not imported to ask)."""
        if isinstance(part, str):
            missing = [f for f in self.flag_names if f not in flags]
            if ":" not in part or missing:
                raise ValueError(f"{self.kind} {name!r}: an entry point is 'module:ATTRIBUTE' and needs "
                                 f"{', '.join(f + '=' for f in missing) or 'its flags'}")
        if name in self._parts and not replace:
            raise ValueError(f"{self.kind} {name!r} is already registered (replace=True to override)")
        self._parts[name] = part
        self._flags[name] = {f: flags.get(f, getattr(part, f, None)) for f in self.flag_names}

    def unregister(self, name: str) -> None:
        self._parts.pop(name, None)
        self._flags.pop(name, None)

    def names(self, **flags: Any) -> tuple[str, ...]:
        """Every registered name (with ``flags``: those whose flags have these values), in registration order."""
        return tuple(n for n in self._parts if all(self._flags[n].get(k) == v for k, v in flags.items()))

    def get(self, name: str) -> Any:
        """The part (its entry point imported on first use); ``KeyError`` naming the registered ones."""
        if name not in self._parts:
            raise KeyError(f"unknown {self.kind} {name!r}; registered: {self.names()}")
        part = self._parts[name]
        if isinstance(part, str):
            module, attribute = part.split(":", 1)
            part = self._parts[name] = getattr(importlib.import_module(module), attribute)
        return part

    def load_entry_points(self) -> None:
        """Register every entry point of ``group`` that is not registered yet (its flags from the entry point's
        ``extras``-free attributes cannot be read without importing it, so it is imported: third-party parts are
        few)."""
        for ep in metadata.entry_points(group=self.group):
            if ep.name not in self._parts:
                part = ep.load()
                self.register(ep.name, part, **{f: getattr(part, f) for f in self.flag_names})


ANIMAL_MODELS = Registry("animal model", "wildsim.animal_models", flags=("synthetic",))
REWARD_TERMS = Registry("reward term", "wildsim.reward_terms")
"""Reward terms by name: the built-in ones (``wildsim.task.reward_terms``) and any other, each a function of the
step's ``RewardFacts`` giving (E,) values, weighted by ``reward.weights``."""
