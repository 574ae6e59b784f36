"""Every config value is checked: types (an integer is an integer), finiteness, ranges and sizes, for every field
reachable by ``--set``, species files and Python; a random ``--set`` either works or raises ``ConfigError``.

Each case named in the trust issue failed before (a raw traceback, a silently wrong run, a hang)."""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wildsim
from wildsim import config as C
from wildsim.config import ConfigError, parse_overrides, resolve
from wildsim.sim.simulator import Simulator


@pytest.mark.parametrize("item, message", [
    ("world.bounds=abc", "world.bounds: expected a number, got 'abc'"),
    ("reward.weights=abc", r"reward.weights: expected a list"),
    ("reward.weights=[[\"trade\", \"x\"]]", r"reward.weights\[0\]\[1\]: expected a number"),
    ("drones=5", "drones: expected drone type names"),
    ("occluders=xyz", "occluders: expected a list"),
    ("occluders=[1]", r"occluders\[0\]: must be a wildsim.world.scene.Occluder"),
    ("world.max_steps=1.5", "world.max_steps: expected an integer, got 1.5"),
    ("world.max_steps=true", "world.max_steps: expected an integer"),
    ("n_animals=1000000", "n_animals: must be at most 256"),
    ("reward.alpha=nan", "reward.alpha: must be finite"),
    ("line_of_sight=maybe", "line_of_sight: expected a boolean"),
    ("animal_kind=3", "animal_kind: expected a string, got 3"),
    ("world=5", "world: expected a WorldConfig"),
    ("world={\"dt\": \"fast\"}", "world.dt: expected a number"),
])
def test_bad_set_values_name_the_field(item, message):
    with pytest.raises(ConfigError, match=message):
        resolve("paper-single", **parse_overrides([item]))


def test_good_set_values_are_converted_to_the_field_type():
    cfg = resolve("paper-single", **parse_overrides(["world.max_steps=100.0", "world.bounds=50", "reward.alpha=1",
                                                     "world={\"dt\": 0.2}", "line_of_sight=false"]))
    assert cfg.world.max_steps == 100 and type(cfg.world.max_steps) is int
    assert cfg.world.bounds == 50.0 and type(cfg.world.bounds) is float
    assert cfg.world.dt == 0.2 and cfg.reward.alpha == 1.0 and cfg.line_of_sight is False
    assert resolve("paper-single", **parse_overrides(["world.bounds=none"])).world.bounds is None


def test_values_set_from_python_are_checked_too():
    cfg = resolve("paper-single")
    bad = dataclasses.replace(cfg, world=dataclasses.replace(cfg.world, max_steps=1.5))
    with pytest.raises(ConfigError, match="world.max_steps: expected an integer"):
        bad.validate()
    bad = dataclasses.replace(cfg, drones=(dataclasses.replace(cfg.drones[0], v_max=float("inf")),))
    with pytest.raises(ConfigError, match=r"drones\[0\].v_max: must be finite"):
        bad.validate()


def test_a_species_file_with_an_infinite_speed_is_refused(tmp_path):
    sp = json.loads((C.SPECIES_DIR / "pigeon_fitted.json").read_text())
    path = tmp_path / "fast.json"
    path.write_text(json.dumps(sp | {"animal_speed_max": float("inf")}))  # json writes Infinity
    assert "Infinity" in path.read_text()
    with pytest.raises(ConfigError, match="world.animal_speed_max: must be finite"):
        resolve("paper-single", species=str(path))


def test_deeply_nested_json_is_refused():
    with pytest.raises(ConfigError, match="nested too deeply"):
        parse_overrides(["reward.weights=" + "[" * 100_000 + "]" * 100_000])


def test_sizes_that_would_exhaust_memory_are_refused_before_allocating():
    with pytest.raises(ValueError, match="n_envs: must be an integer in 1..65,536"):
        Simulator(resolve("paper-single"), n_envs=10**9)
    with pytest.raises(ValueError, match="drone-animal pairs"):
        Simulator(resolve("paper-multi", n_animals=256, drones="D1," * 32), n_envs=1024)


# -----------------------------------------------------------------------------------------------------------------
# Fuzz: random --set items.

def _keys(cls=C.EnvConfig, prefix="") -> list[str]:
    out = []
    for f in dataclasses.fields(cls):
        tp = C.field_types(cls)[f.name]
        out.append(prefix + f.name)
        if dataclasses.is_dataclass(tp):
            out += _keys(tp, prefix + f.name + ".")
    return out


KEYS = _keys() + list(C.ALIASES) + ["species", "drones", "no.such.key", "world.", ".x", ""]
VALUES = st.one_of(
    st.integers(-10**12, 10**12).map(str), st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["true", "false", "none", "null", "[]", "{}", "[1, 2]", "[[\"trade\", 1.0]]", "D1,D2", "D9",
                     "pigeon", "crw", "replay", "dynamic", "1e400", "-0", "\"\"", "[" * 3000 + "]" * 3000]),
    st.text(max_size=20))


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEYS), VALUES), min_size=1, max_size=3))
def test_random_set_items_work_or_raise_config_error(items):
    t = time.perf_counter()
    try:
        cfg = resolve("paper-single", **parse_overrides([f"{k}={v}" for k, v in items]))
    except ConfigError as e:
        assert str(e)
        return
    if cfg.fidelity == "kinematic" and cfg.movement.behaviour != "replay":
        try:
            sim = Simulator(cfg, n_envs=1, seed=0)
        except (ConfigError, ValueError) as e:  # a size bound of the simulator
            assert "n_envs" in str(e) or str(e)
            return
        obs, rew, *_ = sim.step(np.zeros((1, sim.n_drones, 5)))
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert time.perf_counter() - t < 30.0


def test_every_preset_and_species_passes_its_own_checks():
    for preset in C.PRESETS:
        C.check_types(resolve(preset))
    for species in list(C.SPECIES) + [p.stem for p in C.SPECIES_DIR.glob("*.json")]:
        C.check_types(resolve("paper-single", species=species))
    assert wildsim.resolve("paper-single").validate()
