"""LPOI: POI with learned preferences.

As POI, but the target is epsilon-greedy (``movement.lpoi_epsilon``) on a value per POI, updated on leaving it
by ``V <- V + lr (R - V)`` with R = encounters (from the resource map) minus the disturbance summed over the
visit. Exploit lasts ``movement.lpoi_dwell_s``; values start at ``movement.lpoi_initial_value``.
"""

from __future__ import annotations

from wildsim.task.animals.poi import PointsOfInterest


class LearnedPointsOfInterest(PointsOfInterest):
    uses_map = True
    switch_slots = ("encounter", "choice", "eps")
    learns_values = True

    def dwell_s(self, cfg) -> float:
        return cfg.movement.lpoi_dwell_s


MODEL = LearnedPointsOfInterest()
