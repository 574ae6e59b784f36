"""EE: explore-exploit (area-restricted search) on the resource map.

An encounter (probability from the map at the animal's position, ``wildsim.world.resources``) starts or restarts
``movement.ee_dwell_s`` of exploit; without encounters the animal explores again. With
``movement.encounter_rate`` set (fitted presets), encounters are Poisson at that fixed rate instead of the map's.
Kernels ``movement.explore`` and ``movement.exploit``.
"""

from __future__ import annotations

import numpy as np

from wildsim.task import movement as mv
from wildsim.task.animals.common import KernelModel


class ExploreExploit(KernelModel):
    uses_map = True
    switch_slots = ("encounter",)

    def kernels(self, cfg):
        return cfg.movement.explore, cfg.movement.exploit

    def dwell_s(self, cfg) -> float:
        return cfg.movement.ee_dwell_s

    def behaviour(self, p, state, world, encounter, frozen) -> np.ndarray:
        state.mode, state.timer = mv.update_ee(state.mode, state.timer, encounter, frozen, p.dwell)
        return np.zeros(state.pos.shape[:2] + (2,))


MODEL = ExploreExploit()
