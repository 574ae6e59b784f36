"""Fly a policy live in the MuJoCo scene, in MuJoCo's interactive viewer (needs a display).

    python -m eval.view [--policy baseline|runs/<run>] [--preset paper-single] [--behaviour crw]
        [--fidelity kinematic|dynamic] [--set KEY=VALUE ...] [--episode 0] [--seed 42] [--speed 1.0]
        [--camera chase|drone|overview|free] [--drone 0] [--steps N]

One env step per frame at real time times ``--speed``; episodes follow one another (each one's record is printed)
until the window is closed; the first is evaluation episode ``--episode`` (seed ``--seed`` + episode, as in
``eval.evaluate`` and ``eval.video``), the later ones continue its random generator. The mouse moves the camera
as in MuJoCo's viewer. Headless, it stops with one line saying so: render a video with ``python -m eval.video``
instead. The loop is ``wildsim.view.viewer``.
"""

from __future__ import annotations

import argparse
import math

from wildsim.config import FIDELITIES, ConfigError, parse_overrides, resolve
from wildsim.eval.evaluate import add_policy_flags, load_policy, trained_env
from wildsim.eval.video import episode_seed
from wildsim.sim import evaluation
from wildsim.tools import cli
from wildsim.view import viewer


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = cli.parser("wildsim.eval.view", __doc__, epilog=True)
    add_policy_flags(p)
    cli.add_behaviour(p)
    p.add_argument("--fidelity", default="kinematic", choices=FIDELITIES, help="drone model")
    p.add_argument("--episode", type=cli.integer(0), default=0, metavar="I",
                   help="the first evaluation episode shown: seed --seed + I, as eval.evaluate's episode I")
    cli.add_seed(p, evaluation.PAPER_SEED, "the first evaluation episode's seed (eval.evaluate's --seed)")
    p.add_argument("--speed", type=float, default=1.0, help="times real time (world.dt per step)")
    p.add_argument("--camera", default="chase", choices=viewer.CAMERAS, help="where the view starts")
    p.add_argument("--drone", type=int, default=0, help="the drone the chase and drone cameras follow")
    p.add_argument("--steps", type=int, default=None, help="stop after this many steps (default: on closing)")
    args = p.parse_args(argv)
    if not (math.isfinite(args.speed) and 0 < args.speed <= 1000):
        p.error(f"--speed {args.speed}: must be in (0, 1000]")
    if args.steps is not None and args.steps < 1:
        p.error(f"--steps {args.steps}: must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        preset, overrides = trained_env([args.policy], args.preset, parse_overrides(args.set))
        overrides["fidelity"] = args.fidelity
        cfg = resolve(preset, behaviour=args.behaviour, **overrides)
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    if not 0 <= args.drone < cfg.n_drones:
        raise cli.UserError(f"--drone {args.drone}: the fleet has {cfg.n_drones} drone(s)")
    try:
        launch = viewer.launcher()  # before building anything: a missing display is told at once
    except viewer.NoDisplayError as e:
        raise cli.UserError(f"eval.view: {e}") from None
    live = viewer.LiveEpisode(cfg, load_policy(args.policy, cfg), seed=episode_seed(args.seed, args.episode))
    viewer.run(live, args.speed, args.camera, args.drone, args.steps, launch=launch)
    return 0


if __name__ == "__main__":
    cli.run(main)
