"""Paired evaluation: the same episode seeds for every policy, scored the way the paper scores them.

Episode ``i`` of an evaluation is env seed ``first_seed + i`` (42.. by default), so the baseline and
any learned policy see identical episodes. Metrics per episode (``Simulator`` episode records):
total reward = sum of rewards / 2048 (even when an episode ends early), distance reward = per-step
mean of (1 - d / range) while visible, disturbance penalty = per-step mean of D_bar, calm / avoid /
flee fractions of animal-steps, length and track fraction; and the fleet metrics of Tables 3-5
(``wildsim.task.fleet_metrics``): mean drone-to-target distance in m (``distance_m``, and ``distance_m_<type>`` per
drone type), the angular uniformity score ``angular_separation`` (NaN with one drone) and each animal's
calm / avoid / flee fractions (``calm_a0``, ...).

:func:`run_episodes_recorded` adds, per episode, every ``POSITIONS_EVERY``-th step's drone positions in the target
animal's heading frame (``wildsim.sim.rollout.PositionRecords``); the episode rows are the same as without.
"""

from __future__ import annotations

from collections.abc import Callable

import pandas as pd

from wildsim.config import EnvConfig
from wildsim.sim.rollout import EpisodeRecords, Policy, PositionRecords, first_episodes
from wildsim.sim.simulator import TERMINATION_REASONS, Simulator

METRICS = ("total_reward", "distance_reward", "disturbance_penalty", "calm", "avoid", "flee", "length",
           "track_fraction")
FLEET_METRICS = ("distance_m", "angular_separation")  # besides the per-type and per-animal columns
CONDITIONS = ("episode", "seed", "alpha")  # numeric columns that say which episode it was, not how it went
PAPER_SEED = 42
POSITIONS_EVERY = 10  # steps between recorded positions: 100 full episodes of one drone, 20 k rows


def run_episodes(cfg: EnvConfig, policy: Policy, episodes: int,
                 first_seed: int = PAPER_SEED, batch: int = 256, progress: Callable[[int], None] | None = None
                 ) -> pd.DataFrame:
    """Run ``episodes`` episodes (seeds ``first_seed``..) and return one row per episode.

    ``policy(obs)`` maps (E, D, obs) to (E, D, 5). Envs run in batches of
    ``batch``; each env's first episode is recorded, and the batch stops when all have finished.
    """
    return run_episodes_recorded(cfg, policy, episodes, first_seed, batch, progress, every=None)[0]


def run_episodes_recorded(cfg: EnvConfig, policy: Policy, episodes: int, first_seed: int = PAPER_SEED,
                          batch: int = 256, progress: Callable[[int], None] | None = None,
                          every: int | None = POSITIONS_EVERY) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """:func:`run_episodes`, and the drone positions of every ``every``-th step of each episode (None: not
    recorded, and None returned): ``PositionRecords.frame`` rows (``episode``, ``seed``, ``drone``, ``step``,
    ``forward_m``, ``left_m``, ``up_m``, ``radial_m``, ``altitude_m``, ``visible``)."""
    rows, positions = [], []
    for start in range(0, episodes, batch):
        sim = Simulator(cfg, n_envs=min(batch, episodes - start), seed=first_seed + start)
        labels = getattr(sim.animal_model, "labels", None)  # what each env's first episode replays, if anything
        labels = labels(sim.animal_params) if labels else {}
        recorders = [] if every is None else [PositionRecords(sim, every)]
        batch_rows = episode_rows(first_episodes(sim, policy, recorders, progress=progress), first_seed + start, start)
        for k, v in labels.items():
            for row in batch_rows:
                x = v[row["episode"] - start]
                row[k] = x.item() if hasattr(x, "item") else x
        rows += batch_rows
        positions += [r.frame(first_seed + start, start) for r in recorders]
    return pd.DataFrame(rows), (pd.concat(positions, ignore_index=True) if every is not None else None)


def episode_rows(records: EpisodeRecords, first_seed: int, first_episode: int = 0) -> list[dict]:
    """One row per env: ``episode`` (``first_episode`` + env), ``seed`` (``first_seed`` + env), the ``METRICS``,
    the termination ``reason``, then the fleet metrics (every other key of the episode records)."""
    return [{"episode": first_episode + env, "seed": first_seed + env}
            | {m: float(rec[m]) for m in METRICS} | {"reason": TERMINATION_REASONS[int(rec["reason"])]}
            | {k: float(v) for k, v in rec.items() if k not in METRICS and k != "reason"}
            for env, rec in sorted(records.records.items())]


def metric_columns(df: pd.DataFrame) -> tuple[str, ...]:
    """The metric columns of per-episode rows: ``METRICS``, then the other numeric columns (the fleet metrics) in
    row order; not the ``CONDITIONS`` (episode and seed numbers, a drawn ``alpha``)."""
    extra = [c for c in df.select_dtypes("number").columns if c not in METRICS and c not in CONDITIONS]
    return METRICS + tuple(extra)


def summarise(df: pd.DataFrame, metrics: tuple[str, ...] | None = None) -> pd.DataFrame:
    """Mean and sample std of each metric (rows: metric; columns: mean, std, n); default: ``metric_columns``.
    A metric undefined in every episode (``angular_separation`` of one drone) has NaN mean and std."""
    cols = list(metric_columns(df) if metrics is None else metrics)
    return pd.DataFrame({"mean": df[cols].mean(), "std": df[cols].std(ddof=1), "n": len(df)})
