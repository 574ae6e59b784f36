"""Named configurations: the species presets (the authors' fits, and fitted presets shipped as JSON), the paper's
presets ``paper-single`` and ``paper-multi``, and the landscapes laid on them (``forest``, ``savanna``)."""

from __future__ import annotations

import dataclasses
import difflib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from wildsim.config.overrides import _replace_path, drones_from_names, override
from wildsim.config.schema import (
    DRONE_TYPES,
    RANDOM_TEAM,
    ConfigError,
    EnvConfig,
    Kernel,
    MovementConfig,
    ResponseConfig,
    RewardConfig,
    WorldConfig,
)

# ---------------------------------------------------------------------------------------------
# Species presets (the authors' published fits; parameters.md "Species fits").

SPECIES: dict[str, dict[str, Any]] = {
    "jackal": dict(
        crw=Kernel(1.2, 0.8, 5.2214, 2.1444, 0.20905),
        explore=Kernel(0.925, 0.405, 5.4547, 2.1767, 0.20047),
        exploit=Kernel(0.375, 0.6025, 4.9471, 2.0816, 0.22053),
        dwell_s=6.0, arrive_m=50.0, animal_kind="mammal"),
    "pigeon": dict(
        crw=Kernel(0.65, 0.2075, 5.8135, 1.1330, 0.010945),
        explore=Kernel(0.925, 0.01, 14.968, 2.1074, 0.035385),
        exploit=Kernel(0.1, 0.405, 2.8854, 0.88626, 0.018018),
        dwell_s=110.0, arrive_m=15.0, animal_kind="bird"),
    "lapwing": dict(
        crw=Kernel(0.1, 0.01, 0.74016, 0.17156, 0.0044461),
        explore=Kernel(0.1, 0.01, 0.71791, 0.16384, 0.0043259),
        exploit=Kernel(0.925, 0.2075, 0.64193, 0.38716, 0.013033),
        dwell_s=16.0, arrive_m=50.0, animal_kind="bird"),
}
SPECIES_DIR = Path(__file__).resolve().parent.parent / "species"  # fitted presets shipped as JSON (``name.json``)
SPECIES_POI_BIAS = 0.2  # POI/LPOI explore bias for species presets
SPECIES_LPOI_EPSILON = 0.2


def species_preset(raw: dict) -> dict[str, Any]:
    """A species preset from its JSON form: ``crw``, ``explore``, ``exploit`` (``Kernel`` fields as dicts),
    ``dwell_s``, ``arrive_m``, and optionally ``animal_kind``, ``lpoi_initial_value``, ``animal_speed_max``,
    ``encounter_rate`` and ``ee_dwell_s`` (EE's dwell when it differs from ``dwell_s``; fitted presets,
    ``python -m wildsim.data.fit``, have all of them); other keys are ignored."""
    sp = {k: Kernel(**raw[k]) for k in ("crw", "explore", "exploit")}
    sp.update(dwell_s=float(raw["dwell_s"]), arrive_m=float(raw["arrive_m"]),
              animal_kind=raw.get("animal_kind", "mammal"),
              lpoi_initial_value=float(raw.get("lpoi_initial_value", 0.0)))
    if "animal_speed_max" in raw:
        sp["animal_speed_max"] = float(raw["animal_speed_max"])
    for key in ("encounter_rate", "ee_dwell_s"):
        if raw.get(key) is not None:
            sp[key] = float(raw[key])
    return sp


def species_movement(name_or_file: str | dict, behaviour: str) -> tuple[MovementConfig, str, float | None]:
    """Movement config, animal kind and speed clamp (None: keep the world's) of a species preset, a preset
    shipped in ``wildsim/species/`` (by name, e.g. ``pigeon_fitted``), a JSON file, or a preset's JSON form as
    a dict (``species_preset``).
    """
    if isinstance(name_or_file, dict):
        try:
            sp = species_preset(name_or_file)
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            raise ConfigError(f"species: not a species preset ({type(e).__name__}: {e}); it needs crw, explore, "
                              f"exploit (kernel fields), dwell_s and arrive_m") from e
    elif name_or_file in SPECIES:
        sp = SPECIES[name_or_file]
    else:
        path = Path(name_or_file)
        if not path.is_file() and (SPECIES_DIR / f"{name_or_file}.json").is_file():
            path = SPECIES_DIR / f"{name_or_file}.json"
        if not path.is_file():
            shipped = tuple(sorted(p.stem for p in SPECIES_DIR.glob("*.json")))
            raise ConfigError(f"species: {name_or_file!r} is neither a preset {tuple(SPECIES) + shipped} nor a file")
        try:
            sp = species_preset(json.loads(path.read_text()))
        except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError) as e:
            raise ConfigError(f"species: cannot read preset file {path}: {e}") from e
    explore = sp["explore"]
    mv = MovementConfig(
        behaviour=behaviour, crw=sp["crw"], explore=explore, exploit=sp["exploit"],
        poi_explore=dataclasses.replace(explore, bias=SPECIES_POI_BIAS),
        ee_dwell_s=sp.get("ee_dwell_s", sp["dwell_s"]), poi_dwell_s=sp["dwell_s"], lpoi_dwell_s=sp["dwell_s"],
        arrive_m=sp["arrive_m"], lpoi_epsilon=SPECIES_LPOI_EPSILON,
        lpoi_initial_value=sp.get("lpoi_initial_value", 0.0), encounter_rate=sp.get("encounter_rate"))
    return mv, sp["animal_kind"], sp.get("animal_speed_max")


# ---------------------------------------------------------------------------------------------
# Presets.

def _paper_single() -> EnvConfig:
    return EnvConfig()


def _paper_multi() -> EnvConfig:
    return EnvConfig(
        drones=(DRONE_TYPES["D2"], DRONE_TYPES["D2"]),
        n_animals=1,
        world=WorldConfig(animal_spawn_radius=200.0),
        response=ResponseConfig(tau_avoid=0.40, avoid_on_max_single=True),
        reward=RewardConfig(
            beta_speed=0.01, beta_yaw=0.01, beta_turn=0.02,
            weights=(("trade", 0.7), ("align", 0.3), ("sep", 0.10), ("bonus", 0.10), ("speed", -1.0),
                     ("yaw", -1.0), ("turn", -1.0), ("lost", -0.01), ("state", -1.0),
                     ("prox_drone", -0.75), ("prox_animal", -0.30), ("hard", -1.5)),
            one_drone_weights=(("trade", 0.9), ("align", 0.1), ("speed", -1.0), ("yaw", -1.0), ("turn", -1.0),
                               ("lost", -0.01)),
            terminate_on_hard=True),
    )


# Landscapes: terrain, vegetation and visibility on top of any preset (``resolve(preset, landscape=NAME)``, CLI
# ``--set landscape=NAME``); plain data, so a landscape can never run code. docs/terrain.md describes them.
LANDSCAPES: dict[str, dict[str, Any]] = {
    "forest": {"terrain.enabled": True, "terrain.amplitude_m": 35.0, "terrain.wavelength_m": 350.0,
               "vegetation.tree_cover": 0.55, "vegetation.shrub_cover": 0.25, "vegetation.contrast": 0.6,
               "visibility.points": 5},
    "savanna": {"terrain.enabled": True, "terrain.amplitude_m": 8.0, "terrain.wavelength_m": 600.0,
                "terrain.octaves": 2, "vegetation.tree_cover": 0.06, "vegetation.shrub_cover": 0.08,
                "vegetation.contrast": 0.8, "vegetation.tree_spacing_m": 20.0, "vegetation.canopy_radius_m": 5.0,
                "vegetation.canopy_half_height_m": 2.0, "vegetation.trunk_height_m": 3.0,
                "visibility.points": 5},
}


def _landscape(name: str, base: Callable[[], EnvConfig]) -> Callable[[], EnvConfig]:
    return lambda: apply_landscape(base(), name)


def apply_landscape(cfg: EnvConfig, name: str) -> EnvConfig:
    """``cfg`` with the landscape ``name`` (``LANDSCAPES``) applied; ``ConfigError`` for an unknown one."""
    if name not in LANDSCAPES:
        hint = difflib.get_close_matches(str(name), list(LANDSCAPES), n=1)
        raise ConfigError(f"landscape: unknown landscape {name!r}; landscapes: {tuple(LANDSCAPES)}"
                          + (f"; did you mean {hint[0]!r}?" if hint else ""))
    return dataclasses.replace(override(cfg, LANDSCAPES[name]), landscape=name)


PRESETS = {"paper-single": _paper_single, "paper-multi": _paper_multi,
           "forest": _landscape("forest", _paper_single), "savanna": _landscape("savanna", _paper_single)}


# Short aliases accepted by make()/resolve() and the CLIs.
ALIASES = {"behaviour": "movement.behaviour", "behavior": "movement.behaviour", "wind_kind": "wind.kind"}


def resolve(preset: str | EnvConfig = "paper-single", **overrides: Any) -> EnvConfig:
    """A validated config from a preset and overrides.

    Overrides are dotted paths (``**{"reward.alpha": 0.5}``), double-underscore paths
    (``reward__alpha=0.5``), top-level fields, or the aliases ``behaviour`` and ``wind_kind``.
    ``drones`` accepts type names (``"D1,D2,D3"``, or ``"random:D1,D2,D3"`` to deal them to the drones afresh
    each episode, ``team_assignment``); ``species`` applies a species preset's movement.
    """
    if isinstance(preset, EnvConfig):
        cfg = preset
    else:
        if preset not in PRESETS:
            hint = difflib.get_close_matches(str(preset), list(PRESETS), n=1)
            raise ConfigError(f"unknown preset {preset!r}; presets: {tuple(PRESETS)}"
                              + (f"; did you mean {hint[0]!r}?" if hint else ""))
        cfg = PRESETS[preset]()
    species = overrides.pop("species", None)
    landscape = overrides.pop("landscape", None)
    if landscape is not None:  # first, so that the other overrides can adjust it
        if not isinstance(landscape, str):
            raise ConfigError(f"landscape: expected a landscape name {tuple(LANDSCAPES)}, got {landscape!r}")
        cfg = apply_landscape(cfg, landscape)
    for raw_key, value in overrides.items():
        key = ALIASES.get(raw_key, raw_key.replace("__", "."))
        if key == "drones":
            team = cfg.team_assignment
            if isinstance(value, str) and value.startswith(RANDOM_TEAM):
                value, team = value[len(RANDOM_TEAM):], "random"
            cfg = dataclasses.replace(cfg, drones=drones_from_names(value), team_assignment=team)
            continue
        cfg = _replace_path(cfg, key.split("."), value, key)
    if species is not None:
        if not isinstance(species, str | dict):
            raise ConfigError(f"species: expected a preset name or a JSON file, got {species!r}")
        mv, kind, speed_max = species_movement(species, cfg.movement.behaviour)
        cfg = dataclasses.replace(cfg, movement=mv, animal_kind=kind, species=str(species))
        if speed_max is not None:
            cfg = dataclasses.replace(cfg, world=dataclasses.replace(cfg.world, animal_speed_max=speed_max))
    return cfg.validate()
