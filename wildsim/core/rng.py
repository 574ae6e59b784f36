"""Per-env random streams for batched stepping.

Each env owns a ``numpy.random.Generator`` seeded once (``reset(seed=...)``); every episode draws its
start state and a 64-bit episode key from it, so consecutive resets differ. Inside an episode, the
per-step noise of env ``e`` is a counter-based stream: ``splitmix64(key_e + counter * golden)``.
Being a pure function of (key, step, slot), it is drawn for all envs in one vectorised call, and env
``e`` of a batch sees exactly the numbers it would see alone (batched equals unbatched).
"""

from __future__ import annotations

import functools

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TO_UNIT = 1.0 / 9007199254740992.0  # 2**-53


def _mix(z: np.ndarray) -> np.ndarray:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@functools.lru_cache(maxsize=16)
def _slots(n: int) -> np.ndarray:
    """(1, n) slot offsets ``slot * golden`` (mod 2**64), read-only."""
    with np.errstate(over="ignore"):
        out = (np.arange(n, dtype=np.uint64) * _GOLDEN)[None, :]
    out.flags.writeable = False
    return out


def uniform(keys: np.ndarray, step: np.ndarray, n: int) -> np.ndarray:
    """Uniform numbers in (0, 1).

    Args:
      keys: (n_envs,) uint64 episode keys.
      step: (n_envs,) int, the env's step counter (one block of ``n`` numbers per step).
      n: numbers per env.

    Returns:
      (n_envs, n) float64.
    """
    # keys + (step * n + slot + 1) * golden, mod 2**64, split into a per-env and a per-slot part.
    with np.errstate(over="ignore"):
        base = keys + (step.astype(np.uint64) * np.uint64(n) + np.uint64(1)) * _GOLDEN
        bits = _mix(base[:, None] + _slots(n))
    return ((bits >> _S11).astype(np.float64) + 0.5) * _TO_UNIT


def normal_from_uniform(u1: np.ndarray, u2: np.ndarray) -> np.ndarray:
    """Standard normals by Box-Muller from two uniform arrays of one shape."""
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


class StepNoise:
    """The uniform block of one step, handed out by named slots.

    ``layout`` maps a slot name to its count per env; ``draw(keys, step)`` returns a dict of
    (n_envs, count) uniform arrays, and ``normal(block, a, b)`` pairs two equal slots into normals.
    """

    def __init__(self, layout: dict[str, int]):
        self.layout = dict(layout)
        self.size = max(1, sum(self.layout.values()))

    def draw(self, keys: np.ndarray, step: np.ndarray) -> dict[str, np.ndarray]:
        u = uniform(keys, step, self.size)
        out, i = {}, 0
        for name, k in self.layout.items():
            out[name] = u[:, i:i + k]
            i += k
        return out


def episode_seeds(gen: np.random.Generator) -> tuple[np.uint64, int]:
    """A fresh episode key (for ``uniform``) and resource-map seed from an env's generator."""
    key, map_seed = gen.bit_generator.random_raw(2)
    return np.uint64(key), int(map_seed) >> 2
