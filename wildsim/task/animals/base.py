"""The animal-model contract: what the simulator (and the fit) hand a model, and what it must do with it.

A model is chosen once, at construction, by ``cfg.movement.behaviour`` (``wildsim.task.animals.get``); the step never
branches on its name again. Its life in a ``Simulator`` (and in ``wildsim.data.fit.simulate``):

1. ``validate(cfg)`` when the config is validated (clear ``ConfigError`` for what this model needs);
2. ``params = setup(cfg, n_envs)`` once: constants read from the config, plus any per-env arrays of the model;
3. ``slots(n_animals)``: the uniform numbers the model draws per step and env, by slot name, in draw order;
   the simulator draws them from the per-episode counter-based streams (``wildsim.core.rng``);
4. ``reset(params, state, ids, gens)`` at every episode start of envs ``ids``: the behaviour state, and
   optionally the animals' start (position, heading, speed); otherwise the simulator draws it;
5. ``step(params, state, world)`` every step: response state from the disturbance, behaviour switch, kernel,
   response layer, move; in place on the ``AnimalState``;
6. ``state_arrays(params)``: the model's mutable per-env arrays, for state snapshots.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from wildsim.task.movement import AnimalState
from wildsim.world.terrain import FLAT, Ground

if TYPE_CHECKING:
    from wildsim.config import EnvConfig

# Start state returned by ``reset``: position (n, A, 3) m world frame, unit heading (n, A, 3), speed (n, A) m/s.
Start = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Surroundings:
    """What one step of the animals sees (E envs, A animals; P POIs)."""

    noise: dict[str, np.ndarray]  # slot name -> (E, count) uniforms in (0, 1) of this step (the model's ``slots``)
    disturbance: np.ndarray  # (E, A) aggregated disturbance D of every drone on each animal
    disturbance_single: np.ndarray  # (E, A) the largest single-drone disturbance
    escape: np.ndarray  # (E, A, 3) world frame, direction away from the drones (not unit)
    tables: np.ndarray  # (E, TABLE_SIZE) int64 resource-map permutation tables of the episodes
    pois: np.ndarray  # (E, P, 2) world frame, m, NaN padded (P = 0 unless the model ``uses_pois``)
    step: np.ndarray  # (E,) int64, steps already taken in each episode
    ground: Ground = FLAT  # the ground the animals stand on (``wildsim.world.terrain``)


@runtime_checkable
class AnimalModel(Protocol):
    """One movement model (see the module docstring for the call order)."""

    synthetic: bool  # moves by parameters the fit can estimate (``wildsim.data.fit``); False: e.g. replayed data
    uses_map: bool  # meets resources on the episode's resource map (its tables are drawn at every reset)
    uses_pois: bool  # moves among the map's points of interest (extracted at every reset into ``world.pois``)

    def validate(self, cfg: EnvConfig) -> None: ...

    def setup(self, cfg: EnvConfig, n_envs: int) -> Any: ...

    def slots(self, n_animals: int) -> dict[str, int]: ...

    def reset(self, params: Any, state: AnimalState, ids: np.ndarray, gens: list[np.random.Generator]
              ) -> Start | None: ...

    def step(self, params: Any, state: AnimalState, world: Surroundings) -> None: ...

    def state_arrays(self, params: Any) -> dict[str, np.ndarray]: ...
