"""Replay: recorded GPS tracks (processed episodes, ``wildsim.data.movebank``) as an animal model.

``ReplayBank(folder, split)`` holds the episodes of one split of a processed folder; ``positions(j, times)``
interpolates episode ``j`` linearly at the given times (s from the episode start; clamped to its first and last
fix). At every reset each animal of each env draws one episode from the env's own generator, interpolated at
``k * dt`` for the whole episode, and moves along it. Without ``replay.react`` it ignores the response state
(which is still computed and scored); with it the avoid / flee response moves it off the track, which it then
follows displaced. World frame = the episode's segment frame (projected metres, east and north, centred on the
segment's mean position).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wildsim.config import REPLAY_SPLITS, ConfigError, EnvConfig, ResponseConfig
from wildsim.data import DataError
from wildsim.task import movement as mv
from wildsim.task.animals.base import Start, Surroundings
from wildsim.task.animals.common import respond
from wildsim.world.terrain import Ground, ground_of


class ReplayBank:
    """Episodes of one split: ``t`` (s from each episode's start), ``xy`` (m), episode ``offsets`` into them."""

    def __init__(self, folder: str | Path, split: str = "test"):
        from wildsim.data.movebank import load_processed  # pandas and parquet, only when replaying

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


def parse_animals(spec: str, flag: str = "--animals") -> tuple[str, str | None]:
    """``replay:<folder>[:<split>]`` -> (folder, split, None when not given); ``ValueError`` naming ``flag``."""
    if not spec.startswith("replay:"):
        raise ValueError(f"{flag} {spec!r}: expected replay:<processed folder>[:<train|test|all>]")
    rest = spec[len("replay:"):]
    head, sep, tail = rest.rpartition(":")
    folder, split = (head, tail) if sep and tail in REPLAY_SPLITS else (rest, None)
    if not folder:
        raise ValueError(f"{flag} {spec!r}: no processed folder given")
    return folder, split


def animals_option(spec: str, flag: str = "--animals") -> dict:
    """``replay:<folder>:<split>`` (split train | test | all, default test) -> config overrides."""
    folder, split = parse_animals(spec, flag)
    return {"behaviour": "replay", "replay.data": folder, "replay.split": split or "test"}


def check_animals(spec: str, flag: str = "--animals", need_split: bool = False) -> tuple[dict, dict]:
    """Config overrides of ``spec`` (``animals_option``) and what it replays (folder, split, source SHA-256 of the
    ingested file, episodes and individuals of the split), after checking that the folder exists, is an ingested
    folder (``python -m wildsim.data.ingest``) and has episodes in the split. ``DataError`` naming ``flag`` and
    ``spec`` otherwise, e.g. for an unknown split (``replay:<folder>:dev``) or, with ``need_split``, none given."""
    from wildsim.data.movebank import load_processed

    folder, split = parse_animals(spec, flag)
    where = f"{flag} {spec}"
    if not Path(folder).is_dir():
        head, sep, tail = folder.rpartition(":")
        if sep and Path(head).is_dir():
            raise DataError(f"{where}: unknown split {tail!r}; the split is train, test or all")
        raise DataError(f"{where}: no such folder {folder}; make one with python -m wildsim.data.ingest <csv> "
                        f"--out {folder}")
    if split is None and need_split:
        raise DataError(f"{where}: give the split, replay:{folder}:train (train, test or all)")
    split = split or "test"
    try:
        _, _, manifest, record = load_processed(folder)
    except DataError as e:
        raise DataError(f"{where}: {e}") from e
    sel = manifest if split == "all" else manifest[manifest.split == split]
    if len(sel) == 0:
        have = ", ".join(f"{n} {s}" for s, n in manifest.split.value_counts().items())
        raise DataError(f"{where}: no {split!r} episodes in {folder} (it has {have})")
    info = {"animals": spec, "folder": folder, "split": split, "source": record["source"],
            "source_sha256": record["source_sha256"], "episodes": int(len(sel)),
            "individuals": sorted(str(i) for i in sel.individual.unique())}
    return {"behaviour": "replay", "replay.data": folder, "replay.split": split}, info


BY_SEED_SHUFFLE = 20_240_501  # the seed of replay.draw=by_seed's fixed shuffle of a split's episodes


@dataclass
class ReplayTracks:
    """The bank and the replay's per-env arrays (E envs, A animals, T = ``world.max_steps``)."""

    bank: ReplayBank
    track: np.ndarray  # (E, A, T + 1, 2) world frame, m, at k * dt
    times: np.ndarray  # (T + 1,) s
    offset: np.ndarray  # (E, A, 2) m, react: displacement of the response from the track
    episode_index: np.ndarray  # (E, A) int64, bank entry replayed by each animal
    envs: np.ndarray  # (E,) env indices
    draw: str  # replay.draw: random | by_seed
    order: np.ndarray  # (n,) the fixed shuffle of the bank's entries that by_seed walks
    seeded: list  # by_seed: the generator each env drew its last by-seed episode from (a new one: seeded again)
    dt: float
    react: bool
    response: ResponseConfig
    ground: Ground  # the terrain the tracks are replayed on


def track_motion(step: np.ndarray, heading: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Heading (unit, kept where the track stands still) and speed (m/s) of a track step (..., 2) m."""
    n = np.sqrt(step[..., 0] ** 2 + step[..., 1] ** 2)
    ok = (n > 1e-12)[..., None]
    new = heading.copy()
    new[..., :2] = np.where(ok, step / np.where(ok, n[..., None], 1.0), heading[..., :2])
    return new, n / dt


class Replay:
    synthetic = False
    uses_map = False
    uses_pois = False

    def validate(self, cfg: EnvConfig) -> None:
        if not cfg.replay.data:
            raise ConfigError("replay.data: movement.behaviour 'replay' needs a processed folder "
                              "(replay.data=<folder>)")

    def setup(self, cfg: EnvConfig, n_envs: int) -> ReplayTracks:
        e, a, t = n_envs, cfg.n_animals, cfg.world.max_steps
        bank = load_bank(cfg.replay.data, cfg.replay.split)
        order = np.random.default_rng(BY_SEED_SHUFFLE).permutation(len(bank))
        return ReplayTracks(bank, np.zeros((e, a, t + 1, 2)), np.arange(t + 1) * cfg.world.dt, np.zeros((e, a, 2)),
                            np.zeros((e, a), np.int64), np.arange(e), cfg.replay.draw, order, [None] * e,
                            cfg.world.dt, cfg.replay.react, cfg.response, ground_of(cfg.terrain))

    def slots(self, n_animals: int) -> dict[str, int]:
        return {}  # no kernel noise

    def reset(self, p: ReplayTracks, state: mv.AnimalState, ids: np.ndarray, gens: list) -> Start:
        """Draw an episode per animal from each env's generator; the start of its track."""
        n_animals = p.track.shape[1]
        for i in ids:
            if p.draw == "by_seed" and p.seeded[i] is not gens[i]:  # the env's first episode since it was seeded
                p.seeded[i] = gens[i]
                s = int(gens[i].bit_generator.seed_seq.entropy)
                p.episode_index[i] = p.order[(s * n_animals + np.arange(n_animals)) % len(p.bank)]
            else:
                p.episode_index[i] = gens[i].integers(len(p.bank), size=n_animals)
            for j in range(n_animals):
                p.track[i, j] = p.bank.positions(int(p.episode_index[i, j]), p.times)
        p.offset[ids] = 0.0
        tr = p.track[ids]  # (n, A, T + 1, 2)
        pos = np.zeros(tr.shape[:2] + (3,))
        pos[..., :2] = tr[:, :, 0]
        pos[..., 2] = p.ground.height(pos[..., :2])
        heading, speed = track_motion(tr[:, :, 1] - tr[:, :, 0], np.tile([1.0, 0.0, 0.0], tr.shape[:2] + (1,)), p.dt)
        return pos, heading, speed

    def step(self, p: ReplayTracks, state: mv.AnimalState, world: Surroundings) -> None:
        """Each animal moves to its track's next position (displaced by its responses, with ``react``)."""
        respond(state, p.response, world)
        k = np.minimum(world.step + 1, p.track.shape[2] - 1)
        prev = p.track[p.envs, :, k - 1]  # (E, A, 2)
        nxt = p.track[p.envs, :, k]
        heading, speed = track_motion(nxt - prev, state.heading, p.dt)
        if p.react and state.response.any():
            rc = p.response
            h2, s2, direction = mv.apply_response(heading, speed, state.response, world.escape, rc.eta,
                                                  rc.renormalise_avoid, rc.flee_speed)
            moved = (s2 * p.dt)[..., None] * direction[..., :2]
            p.offset += np.where((state.response != mv.CALM)[..., None], moved - (nxt - prev), 0.0)
            heading, speed = h2, s2
        state.pos = np.zeros_like(state.pos)
        state.pos[..., :2] = nxt + p.offset
        state.pos[..., 2] = world.ground.height(state.pos[..., :2])
        state.heading, state.speed = heading, speed

    def state_arrays(self, p: ReplayTracks) -> dict[str, np.ndarray]:
        return {"track": p.track, "offset": p.offset, "episode_index": p.episode_index}

    def labels(self, p: ReplayTracks) -> dict[str, np.ndarray]:
        """(E,) what each env's current episode replays, for its target animal (animal 0): the processed folder's
        ``individual`` and ``replay_episode`` (its manifest episode id); evaluations record them per episode."""
        j = p.episode_index[:, 0]
        return {"individual": p.bank.individuals[j].astype(str), "replay_episode": p.bank.episodes[j]}


MODEL = Replay()
