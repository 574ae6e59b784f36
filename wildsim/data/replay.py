"""Processed GPS episodes as the simulator's ``replay`` movement model.

``ReplayBank(folder, split)`` holds the episodes of one split of a processed folder
(``wildsim.data.movebank``); ``positions(j, times)`` interpolates episode ``j`` linearly at the given times
(s from the episode start; clamped to its first and last fix). The simulator draws one episode per animal
per env from the env's own generator at every reset, interpolates it at ``k * dt`` for the whole episode,
and moves the animal along it (``Simulator._replay_animals``). World frame = the episode's segment frame
(projected metres, east and north, centred on the segment's mean position).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from wildsim.data import DataError
from wildsim.data.movebank import load_processed


class ReplayBank:
    """Episodes of one split: ``t`` (s from each episode's start), ``xy`` (m), episode ``offsets`` into them."""

    def __init__(self, folder: str | Path, split: str = "test"):
        fixes, _, manifest, _ = load_processed(folder)
        sel = manifest if split == "all" else manifest[manifest.split == split]
        if len(sel) == 0:
            raise DataError(f"{folder}: no {split!r} episodes (the folder has "
                            + ", ".join(f"{n} {s}" for s, n in manifest.split.value_counts().items())
                            + "); replay.split is train, test or all")
        t, x, y = (fixes[c].to_numpy() for c in ("t", "x", "y"))
        i0, i1 = sel.i0.to_numpy(), sel.i1.to_numpy()
        idx = np.concatenate([np.arange(a, b) for a, b in zip(i0, i1, strict=True)])
        self.offsets = np.r_[0, np.cumsum(i1 - i0)]
        start = np.repeat(t[i0], i1 - i0)
        self.t = t[idx] - start  # (F,) s since the episode's first fix
        self.xy = np.stack([x[idx], y[idx]], -1)  # (F, 2) m, segment frame
        self.episodes = sel.episode.to_numpy()  # manifest episode id of each bank entry
        self.individuals = sel.individual.to_numpy()
        self.folder, self.split = str(folder), split

    def __len__(self) -> int:
        return len(self.episodes)

    def fixes(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(times (n,), positions (n, 2)) of entry ``j``."""
        a, b = self.offsets[j], self.offsets[j + 1]
        return self.t[a:b], self.xy[a:b]

    def positions(self, j: int, times: np.ndarray) -> np.ndarray:
        """(len(times), 2) positions of entry ``j`` interpolated linearly at ``times`` (s)."""
        t, xy = self.fixes(j)
        return np.stack([np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1])], -1)


@functools.lru_cache(maxsize=8)
def _cached(folder: str, split: str, stamp: float) -> ReplayBank:
    return ReplayBank(folder, split)


def load_bank(folder: str, split: str) -> ReplayBank:
    """A ``ReplayBank``, cached while the folder's manifest is unchanged (evaluation builds many simulators)."""
    path = Path(folder).resolve()
    manifest = path / "manifest.parquet"
    return _cached(str(path), split, manifest.stat().st_mtime if manifest.is_file() else 0.0)


def animals_option(spec: str) -> dict:
    """``replay:<folder>:<split>`` (split train | test | all, default test) -> config overrides."""
    if not spec.startswith("replay:"):
        raise ValueError(f"--animals {spec!r}: expected replay:<processed folder>[:<train|test|all>]")
    rest = spec[len("replay:"):]
    folder, split = rest, "test"
    head, sep, tail = rest.rpartition(":")
    if sep and tail in ("train", "test", "all"):
        folder, split = head, tail
    if not folder:
        raise ValueError(f"--animals {spec!r}: no processed folder given")
    return {"behaviour": "replay", "replay.data": folder, "replay.split": split}
