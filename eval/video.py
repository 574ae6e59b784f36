"""Render one monitoring episode to an .mp4: chase view | drone camera, with a text overlay.

    python -m eval.video --policy baseline|runs/<run> --out episode.mp4 [--preset paper-single] [--behaviour crw]
        [--animals replay:data/processed/pigeons:test]
        [--fidelity kinematic|dynamic] [--set KEY=VALUE ...] [--episode 0] [--seed 42] [--steps N]
        [--width 640 --height 360] [--fps 30] [--every 2] [--msaa 0] [--closeup]

``--out still.png`` writes one frame instead, the last of ``--steps`` (the README's picture:
``python -m eval.video --policy baseline --steps 400 --out docs/images/episode.png``).

``--episode i`` is the evaluation episode ``i`` of ``python -m eval.evaluate`` with the same ``--seed`` (its seed is
``--seed`` + i: the ``episode`` and ``seed`` columns of its episodes.parquet), so a row of an evaluation can be
watched.

``--fidelity dynamic`` flies the MuJoCo quadrotor; its video adds a close-up of the tilting airframe (bottom left
of the chase view; ``--no-closeup`` drops it) and each drone's tilt and gimbal angle in the text.

The chase view follows the drone as close as keeps its target in view, draws the drone and the animals at a
visible size (scaled-up stand-ins, the scale in their labels), their trails, the drone's altitude line, a top-down
inset (the camera's footprint and the stand-off ring) and the distance, altitude and disturbance in numbers; the
drone-camera panel boxes each animal in view (``wildsim.view.render.EpisodeRenderer``).

The episode is rolled out first, then rendered and streamed to ffmpeg (``wildsim.view.render``), with a progress bar
(stderr) for each. Default ``--steps``: the whole episode, 2048 steps of 0.1 s; by default every 2nd step is a
frame at 30 fps, six times real time (the text says ``x6 speed``), so a whole episode is 1024 frames = 34 s of
video. ``--every 1 --fps 10`` plays it in real time (204.8 s).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from tqdm import tqdm

from wildsim.config import FIDELITIES, ConfigError, parse_overrides, resolve
from wildsim.eval.evaluate import add_policy_flags, animals_flag, load_policy, trained_env
from wildsim.sim import evaluation
from wildsim.tools import cli
from wildsim.view.render import EpisodeRenderer, record_episode, write_video

FPS = 30.0  # frames per second of video
EVERY = 2  # a frame every EVERY-th env step: at 30 fps, 6 x real time, a 2048-step episode in 34 s


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = cli.parser("wildsim.eval.video", __doc__, epilog=True)
    add_policy_flags(p)
    cli.add_out(p, "output .mp4 path (parent folders are created)", "episode.mp4")
    cli.add_behaviour(p, default=None, help="animal movement model (default: crw, or the tracks a run was trained on "
                                            "with --animals)")
    cli.add_animals(p, "replay a recorded track of a processed folder (python -m wildsim.data.ingest) instead of "
                       "--behaviour; SPLIT is train, test (default) or all; --episode picks the episode")
    p.add_argument("--fidelity", default="kinematic", choices=FIDELITIES, help="drone model")
    p.add_argument("--closeup", action=argparse.BooleanOptionalAction, default=None,
                   help="close-up of the drone (default: on in dynamic fidelity)")
    p.add_argument("--episode", type=cli.integer(0), default=0, metavar="I",
                   help="the evaluation episode to render: seed --seed + I, as eval.evaluate's episode I")
    cli.add_seed(p, evaluation.PAPER_SEED, "the first evaluation episode's seed (eval.evaluate's --seed)")
    p.add_argument("--steps", type=int, default=None, help="at most this many env steps (default: whole episode)")
    p.add_argument("--width", type=int, default=640, help="width of each of the two panels, px")
    p.add_argument("--height", type=int, default=360, help="panel height, px (even)")
    p.add_argument("--fps", type=float, default=FPS, help="frames per second of the video")
    p.add_argument("--every", type=int, default=EVERY, help="render every N-th step")
    p.add_argument("--msaa", type=int, default=0, help="MSAA samples (0 off; 4 is smoother, ~2x slower)")
    args = p.parse_args(argv)
    checks = (("--width", args.width, 16 <= args.width <= 4096, "in 16..4096 px"),
              ("--height", args.height, 16 <= args.height <= 4096 and args.height % 2 == 0,
               "even and in 16..4096 px (the video codec needs even sizes)"),
              ("--fps", args.fps, math.isfinite(args.fps) and 0 < args.fps <= 240, "in (0, 240]"),
              ("--every", args.every, args.every >= 1, ">= 1"),
              ("--steps", args.steps, args.steps is None or args.steps >= 1, ">= 1"),
              ("--msaa", args.msaa, args.msaa in (0, 1, 2, 4, 8, 16), "one of 0, 1, 2, 4, 8, 16"))
    for flag, value, ok, want in checks:
        if not ok:
            p.error(f"{flag} {value}: must be {want}")
    if args.seed + args.episode > 2**63 - 1:
        p.error(f"--episode {args.episode}: --seed + --episode is too large for a seed")
    return args


def episode_seed(seed: int, episode: int) -> int:
    """The seed of evaluation episode ``episode`` when the first one's is ``seed`` (as ``wildsim.sim.evaluation``
    seeds ``eval.evaluate``'s episodes)."""
    return seed + episode


def bar_through(frames, bar):
    """Yield ``frames``, advancing ``bar`` by one after each (it counts frames handed to the encoder)."""
    for f in frames:
        yield f
        bar.update()


def render_video(cfg, policy, out: str | Path, seed: int = 42, steps: int | None = None, every: int = EVERY,
                 fps: float = FPS, width: int = 640, height: int = 360, samples: int = 0, closeup: bool = False,
                 progress: bool = True) -> tuple[Path, int, float]:
    """Roll out one episode and stream it to the .mp4 ``out``, every ``every``-th step a frame at ``fps``, with a
    progress bar for the rollout and one for the frames (stderr); returns (path, frames, playback speed: simulated
    seconds per second of video). Used by ``eval.video`` and ``eval.main``."""
    sim, snaps = record_episode(cfg, policy, seed=seed, max_steps=steps, every=every, progress=progress)
    speed = every * cfg.world.dt * fps
    with EpisodeRenderer(sim.model, sim.ids, width, height, samples=samples, closeup=closeup, speed=speed) as r, \
            tqdm(total=len(snaps), desc="render", unit="frame", dynamic_ncols=True, disable=not progress) as bar:
        path = write_video(bar_through(r.frames(snaps), bar), out, fps=fps)
    return path, len(snaps), speed


def render_still(cfg, policy, out: str | Path, seed: int = 42, steps: int | None = None, width: int = 640,
                 height: int = 360, samples: int = 0, closeup: bool = False) -> Path:
    """Roll out one episode for ``steps`` steps (default: all) and write its last frame (chase view | drone camera)
    as the PNG ``out``, written whole (``wildsim.core.files``)."""
    import io

    from PIL import Image

    from wildsim.core import files

    sim, snaps = record_episode(cfg, policy, seed=seed, max_steps=steps, every=1, progress=False)
    with EpisodeRenderer(sim.model, sim.ids, width, height, samples=samples, closeup=closeup) as r:
        frame = r.render(snaps[-1])
    buf = io.BytesIO()
    Image.fromarray(frame).save(buf, format="png")
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    files.write_bytes(out, buf.getvalue())
    return Path(out)


def main(argv: list[str] | None = None) -> Path:
    args = parse_args(argv)
    suffix = Path(args.out).suffix.lower()
    if suffix not in (".mp4", ".png"):
        raise cli.UserError(f"eval.video: --out {args.out}: must end in .mp4 (a video) or .png (one frame)")
    behaviour, replay = animals_flag(args.animals, args.behaviour, [args.policy])
    try:
        preset, overrides = trained_env([args.policy], args.preset, parse_overrides(args.set) | replay)
        overrides["fidelity"] = args.fidelity
        cfg = resolve(preset, behaviour=behaviour, **overrides)
    except ConfigError as e:
        raise cli.UserError(f"config error: {e}") from e
    policy = load_policy(args.policy, cfg)
    closeup = args.fidelity == "dynamic" if args.closeup is None else args.closeup
    if suffix == ".png":
        path = render_still(cfg, policy, args.out, seed=episode_seed(args.seed, args.episode), steps=args.steps,
                            width=args.width, height=args.height, samples=args.msaa, closeup=closeup)
        print(f"{path}: the frame of step {args.steps or cfg.world.max_steps}")
        return path
    t0 = time.perf_counter()
    path, n, speed = render_video(cfg, policy, args.out, seed=episode_seed(args.seed, args.episode),
                                  steps=args.steps, every=args.every,
                                  fps=args.fps, width=args.width, height=args.height, samples=args.msaa,
                                  closeup=closeup)
    dt = time.perf_counter() - t0
    print(f"{path}: {n} frames ({n / args.fps:.1f} s of video at x{speed:.3g} real time) in "
          f"{dt:.1f} s ({n / dt:.1f} frames/s)")
    return path


if __name__ == "__main__":
    cli.run(main)
