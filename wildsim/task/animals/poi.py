"""POI: explore towards a point of interest of the resource map, exploit ``movement.poi_dwell_s`` there.

The target is drawn uniformly among the ``movement.n_nearest`` POIs (the one just left excluded); within
``movement.arrive_m`` the animal exploits. Kernels ``movement.poi_explore`` (with its bias towards the target)
and ``movement.exploit``; ``movement.update_poi`` holds the switch.
"""

from __future__ import annotations

import numpy as np

from wildsim.task import movement as mv
from wildsim.task.animals.common import KernelModel


class PointsOfInterest(KernelModel):
    uses_pois = True
    switch_slots = ("choice", "eps")

    def kernels(self, cfg):
        return cfg.movement.poi_explore, cfg.movement.exploit

    def dwell_s(self, cfg) -> float:
        return cfg.movement.poi_dwell_s

    def behaviour(self, p, state, world, encounter, frozen) -> np.ndarray:
        return mv.update_poi(state, world.pois, encounter.astype(np.float64), world.disturbance, frozen,
                             world.noise["choice"], world.noise["eps"], p.poi)


MODEL = PointsOfInterest()
