"""The compiled engine's step noise: ``wildsim.core.rng.uniform`` as a numba kernel (the same splitmix64 stream,
bit for bit: integer arithmetic modulo 2**64 and an exact conversion), and ``StepNoise`` drawing through it
(``Simulator(..., engine="numba")``, docs/speed.md)."""

from __future__ import annotations

import numpy as np

from wildsim.core import rng
from wildsim.core.jit import kernel


@kernel
def _uniform(keys, step, n, golden, m1, m2, to_unit):
    out = np.empty((keys.shape[0], n))
    s30, s27, s31, s11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
    for e in range(keys.shape[0]):
        base = keys[e] + (np.uint64(step[e]) * np.uint64(n) + np.uint64(1)) * golden
        for j in range(n):
            z = base + np.uint64(j) * golden
            z = (z ^ (z >> s30)) * m1
            z = (z ^ (z >> s27)) * m2
            z = z ^ (z >> s31)
            out[e, j] = (np.float64(z >> s11) + 0.5) * to_unit
    return out


def uniform(keys: np.ndarray, step: np.ndarray, n: int) -> np.ndarray:
    """``wildsim.core.rng.uniform``, compiled: (n_envs, n) float64 in (0, 1), the same numbers."""
    return _uniform(keys, step, n, rng._GOLDEN, rng._M1, rng._M2, rng._TO_UNIT)


class StepNoise(rng.StepNoise):
    """``wildsim.core.rng.StepNoise`` drawing its block with the compiled ``uniform``."""

    def draw(self, keys: np.ndarray, step: np.ndarray) -> dict[str, np.ndarray]:
        u = uniform(keys, step, self.size)
        out, i = {}, 0
        for name, k in self.layout.items():
            out[name] = u[:, i:i + k]
            i += k
        return out
