"""CRW: the correlated random walk, one kernel (``movement.crw``) and no behaviour switch."""

from __future__ import annotations

from wildsim.task.animals.common import KernelModel


class Crw(KernelModel):
    two_state = False

    def kernels(self, cfg):
        return cfg.movement.crw, cfg.movement.crw


MODEL = Crw()
