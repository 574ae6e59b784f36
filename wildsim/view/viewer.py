"""A policy flown live in the MuJoCo scene, in MuJoCo's interactive viewer (``mujoco.viewer.launch_passive``).

    python -m eval.view --policy baseline --preset paper-single --behaviour ee --set drones=D1

(The command is ``eval/view.py``: it loads saved policies through ``eval.evaluate``, and ``wildsim`` never imports
``eval`` or ``train``.) Each frame is one env step, shown at real time times ``speed``: :class:`LiveEpisode` steps
a 1-env simulator under the policy and poses the scene (``sim.model``'s drones and animals are mocap bodies) in its
own ``MjData`` with ``wildsim.view.render.write_state``, as the offscreen renderer does; no physics runs in the viewer.
When an episode ends, its record is printed and the next one starts. The viewer's camera is re-aimed every frame
behind a drone at it and its target (``chase``, the videos' chase view), looks through the drone's camera
(``drone``), from the scene's overview camera (``overview``), or starts at the chase view and is left to the mouse
(``free``). Without a display, :func:`run` raises :class:`NoDisplayError` before any window is tried.
"""

from __future__ import annotations

import copy
import os
import sys
import time
import warnings
from collections.abc import Callable

import mujoco
import numpy as np

from wildsim.config import EnvConfig
from wildsim.sim.rollout import Policy
from wildsim.sim.simulator import Simulator
from wildsim.task.episode import TERMINATION_REASONS
from wildsim.task.movement import RESPONSE_NAMES
from wildsim.view.render import chase, scene_option, snapshot, write_state

CAMERAS = ("chase", "drone", "overview", "free")
CHASE_ELEVATION = -25.0  # deg, as the videos' chase view


class NoDisplayError(RuntimeError):
    """No window can be opened here (no display, or GLFW cannot reach it)."""


class LiveEpisode:
    """A 1-env simulator flown by ``policy`` one step at a time, its state written into ``data``.

    Args:
      cfg: the config (``wildsim.resolve``).
      policy: ``policy(obs (1, D, O)) -> (1, D, 5)`` (``eval.evaluate.load_policy``).
      seed: the first episode's seed; later episodes continue its generator.

    Attributes:
      sim: the simulator (no autoreset). model: a copy of ``sim.model`` (marker colours and camera fields of view
        are written into it). data: the ``MjData`` the viewer shows. episodes: episodes finished so far.
      record: the last finished episode's record (``reason`` by name), or None. snap: the last snapshot.
    """

    def __init__(self, cfg: EnvConfig, policy: Policy, seed: int | None = None):
        self.sim = Simulator(cfg, n_envs=1, seed=seed, autoreset=False)
        self.policy = policy
        self.model = copy.deepcopy(self.sim.model)
        self.data = mujoco.MjData(self.model)
        self.episodes = 0
        self.record: dict | None = None
        self.snap = snapshot(self.sim)
        write_state(self.model, self.data, self.sim.ids, self.snap)

    @property
    def dt(self) -> float:
        """Simulated seconds per step."""
        return float(self.sim.cfg.world.dt)

    def advance(self) -> dict | None:
        """One env step written into ``data``; returns the episode's record if it ended (the frame shows its last
        state, and the next episode starts at the next call)."""
        sim = self.sim
        _, _, term, trunc, info = sim.step(self.policy(sim.obs))
        self.snap = snapshot(sim, info)
        write_state(self.model, self.data, sim.ids, self.snap)
        if not (term[0] or trunc[0]):
            return None
        rec = {k: v[0].item() for k, v in info["episode"].items()}
        rec["reason"] = TERMINATION_REASONS[int(rec["reason"])]
        self.record, self.episodes = rec, self.episodes + 1
        sim.reset()
        return rec

    def text(self) -> tuple[str, str]:
        """The overlay's two columns (labels, values) for the current frame."""
        s = self.snap
        labels = ["episode", "time", "reward", "target visible", "animals"]
        values = [str(self.episodes + 1), f"{s['time']:.1f} s (step {s['step']})", f"{s['reward']:.3f}",
                  " ".join("yes" if v else "no" for v in s["target_visible"]),
                  " ".join(RESPONSE_NAMES[int(r)] for r in np.clip(s["response"], 0, 2))]
        if self.record is not None:
            labels.append("last episode")
            values.append(f"{self.record['total_reward']:.3f} ({self.record['reason']})")
        return "\n".join(labels), "\n".join(values)


def check_display(environ: dict | None = None, platform: str = sys.platform) -> None:
    """Raise :class:`NoDisplayError` when there is plainly no display (Linux without ``DISPLAY`` or
    ``WAYLAND_DISPLAY``); other platforms are left to GLFW."""
    env = os.environ if environ is None else environ
    if platform.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        raise NoDisplayError("no display: the live viewer opens a window, and neither DISPLAY nor WAYLAND_DISPLAY is "
                             "set (headless, render a video instead: python -m eval.video)")


def launcher() -> Callable:
    """``mujoco.viewer.launch_passive``, once GLFW has shown it can open the display."""
    check_display()
    try:
        import glfw
        from mujoco import viewer
    except (ImportError, RuntimeError) as e:
        raise NoDisplayError(f"the MuJoCo viewer cannot start: {e}") from e
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if not ok:  # the viewer's own thread would fail and leave launch_passive waiting for ever
        why = "; ".join(str(w.message) for w in caught) or "glfw.init() failed"
        raise NoDisplayError(f"cannot open a window on display {os.environ.get('DISPLAY', '')!r}: {why}")
    return viewer.launch_passive


def aim(cam: mujoco.MjvCamera, live: LiveEpisode, mode: str, drone: int = 0) -> None:
    """Point the viewer's camera (``CAMERAS``) for the current frame: behind ``drone`` looking at it and its target
    (as the videos' chase view, ``render.chase``), through its camera, or the overview; ``free`` leaves it."""
    ids = live.sim.ids
    if mode == "chase":
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.elevation = CHASE_ELEVATION
        chase(cam, live.snap, drone)
    elif mode == "drone":
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = int(ids.camera[drone])
    elif mode == "overview":
        cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        cam.fixedcamid = int(ids.overview_camera)
    elif mode == "free":
        aim(cam, live, "chase", drone)
    else:
        raise ValueError(f"camera: one of {CAMERAS}, got {mode!r}")


def run(live: LiveEpisode, speed: float = 1.0, camera: str = "chase", drone: int = 0, max_steps: int | None = None,
        launch: Callable | None = None, log: Callable[[str], None] = print) -> int:
    """Show ``live`` until the window is closed (or ``max_steps`` steps); returns the steps shown.

    ``launch``: ``mujoco.viewer.launch_passive`` by default (after :func:`check_display` and a GLFW start, which
    raise :class:`NoDisplayError`); tests pass a stand-in. ``log`` gets one line per finished episode."""
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: must be > 0, got {speed}")
    if not 0 <= drone < live.sim.n_drones:
        raise ValueError(f"drone: must be in [0, {live.sim.n_drones}), got {drone}")
    launch = launcher() if launch is None else launch
    steps = 0
    with launch(live.model, live.data, show_left_ui=False, show_right_ui=False) as handle:
        with handle.lock():
            scene_option(handle.opt)
            aim(handle.cam, live, camera, drone)
        handle.sync()
        while handle.is_running() and (max_steps is None or steps < max_steps):
            t0 = time.perf_counter()
            with handle.lock():
                rec = live.advance()
                if camera == "chase":
                    aim(handle.cam, live, camera, drone)
            handle.set_texts((None, None, *live.text()))
            handle.sync()
            steps += 1
            if rec is not None:
                log(f"episode {live.episodes}: total reward {rec['total_reward']:.3f}, {rec['length']} steps, "
                    f"{rec['reason']}")
            time.sleep(max(0.0, live.dt / speed - (time.perf_counter() - t0)))
    return steps
