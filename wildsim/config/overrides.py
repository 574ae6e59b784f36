"""A configuration from a preset and overrides: ``resolve(preset, **overrides)`` with dotted paths
(``{"reward.alpha": 0.5}`` or ``reward__alpha=0.5``), values coerced to each field's type, ``ConfigError`` naming the
field for an unknown key or an out-of-range value; ``parse_overrides`` reads ``--set KEY=VALUE`` items."""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from typing import Any

from wildsim.config.schema import DRONE_TYPES, ConfigError, DroneType, EnvConfig, field_types

# ---------------------------------------------------------------------------------------------
# Overrides by dotted path.

def _replace_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(f"{full}: {type(obj).__name__} has no fields")
    names = [f.name for f in dataclasses.fields(obj)]
    key = path[0]
    if key not in names:
        hint = difflib.get_close_matches(key, names, n=1)
        raise ConfigError(f"unknown config key {full!r}" + (f"; did you mean {hint[0]!r}?" if hint else "")
                          + f" (fields here: {', '.join(names)})")
    if len(path) == 1:
        return dataclasses.replace(obj, **{key: _coerce(field_types(type(obj))[key], getattr(obj, key), value, full)})
    return dataclasses.replace(obj, **{key: _replace_path(getattr(obj, key), path[1:], value, full)})


def override(obj: Any, overrides: dict[str, Any], prefix: str = "") -> Any:
    """A frozen dataclass with dotted-path overrides applied (errors name ``prefix`` + the path)."""
    for key, value in overrides.items():
        obj = _replace_path(obj, key.split("."), value, prefix + key)
    return obj


_NONE_WORDS = ("none", "null")


def _coerce(tp: Any, old: Any, value: Any, full: str) -> Any:
    """A command-line string or JSON value converted to the field's type ``tp``; ``ConfigError`` naming the field
    when it cannot be (``old`` is the current value, a dataclass whose fields a JSON object overrides)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (types.UnionType, typing.Union):
        if value is None or (isinstance(value, str) and value.lower() in _NONE_WORDS):
            if type(None) in args:
                return None
        inner = [a for a in args if a is not type(None)]
        errors = {}
        for a in inner:  # the first member the value converts to (``float | str``: a number, else the string)
            try:
                return _coerce(a, old, value, full)
            except ConfigError as e:
                errors[a] = e
        listed = [a for a in inner if a is tuple or typing.get_origin(a) is tuple]
        raise errors[listed[0]] if listed and isinstance(value, list | tuple) else next(iter(errors.values()))
    if tp is bool:
        if isinstance(value, str) and value.lower() in ("1", "true", "yes", "0", "false", "no"):
            return value.lower() in ("1", "true", "yes")
        if isinstance(value, bool) or (isinstance(value, int) and value in (0, 1)):
            return bool(value)
        raise ConfigError(f"{full}: expected a boolean (true or false), got {value!r}")
    if tp is int:
        if isinstance(value, str):
            try:
                value = json.loads(value)
            except ValueError:
                pass
        if isinstance(value, float) and math.isfinite(value) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{full}: expected an integer, got {value!r}")
        return value
    if tp is float:
        try:
            out = float(value) if not isinstance(value, bool) else None
        except (TypeError, ValueError):
            out = None
        if out is None:
            raise ConfigError(f"{full}: expected a number, got {value!r}")
        if not math.isfinite(out):
            raise ConfigError(f"{full}: must be finite, got {value!r}")
        return out
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{full}: expected a string, got {value!r}")
        return value
    if tp is tuple or origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{full}: expected a list (JSON, e.g. [1, 2]), got {value!r}")
        if not args:
            return tuple(value)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], None, v, f"{full}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{full}: expected {len(args)} entries, got {len(value)}")
        return tuple(_coerce(a, None, v, f"{full}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if isinstance(value, dict):
            base = old if isinstance(old, tp) else tp()
            return override(base, {k: v for k, v in value.items()}, prefix=f"{full}.")
        raise ConfigError(f"{full}: expected a {tp.__name__} (or a JSON object of its fields), got {value!r}")
    return value


def drones_from_names(names: str | list | tuple) -> tuple[DroneType, ...]:
    """``"D1,D2"`` or ``["D1", "D2"]`` -> drone types; DroneType entries pass through."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    if not isinstance(names, list | tuple):
        raise ConfigError(f"drones: expected drone type names such as D1,D2, got {names!r}")
    out = []
    for n in names:
        if isinstance(n, DroneType):
            out.append(n)
        elif n in DRONE_TYPES:
            out.append(DRONE_TYPES[n])
        else:
            raise ConfigError(f"drones: unknown drone type {n!r}; known: {tuple(DRONE_TYPES)}")
    return tuple(out)


def to_dict(cfg: EnvConfig) -> dict:
    """JSON-ready dict of a config (written next to every run's results)."""
    return dataclasses.asdict(cfg)


def parse_overrides(items: list[str], flag: str = "--set") -> dict:
    """``key=value`` strings of a command-line ``flag`` (values parsed as JSON where possible) -> dict."""
    out = {}
    for it in items:
        if "=" not in it:
            raise ConfigError(f"{flag} {it!r}: expected key=value")
        k, v = it.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
        except RecursionError:
            raise ConfigError(f"{flag} {k}: the value is nested too deeply") from None
    return out
