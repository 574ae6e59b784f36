"""Offscreen rendering of recorded episodes: a chase view and the drone's own camera, side by side.

Rendering stays out of ``Simulator.step``: an episode is first rolled out and recorded as per-step
snapshots (:func:`snapshot`, plain dicts of copied arrays for one env), then drawn by
:class:`EpisodeRenderer` and written with :func:`write_video`::

    sim, snaps = record_episode(resolve("paper-single"), baselines.act, seed=42)
    with EpisodeRenderer(sim.model, sim.ids) as r:
        write_video((r.render(s) for s in snaps), "episode.mp4", fps=10)

Frame ``k`` of an episode shows the state after ``k`` env steps, ``k = 0 .. T - 1`` for an episode
of ``T`` steps: the simulator resets an env inside the step that ends its episode, so the state after
that last step is not observable (a full truncated episode gives exactly ``max_steps`` = 2048 frames).

Speed (software GL, llvmpipe on CPU): the renderer draws on its own copy of the model with MSAA off
and the floor's rendering grid coarsened (``floor_grid``); both are rendering-only settings that do
not change the look of the flat textured ground (see :class:`EpisodeRenderer`).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from wildsim import names
from wildsim.movement import RESPONSE_NAMES
from wildsim.scene import SceneIds

# Marker disc colours by response state (calm, avoid, flee), RGBA.
RESPONSE_RGBA = np.array([
    [0.15, 0.85, 0.2, 0.6],  # calm: green
    [1.0, 0.55, 0.0, 0.7],  # avoid: orange
    [0.95, 0.1, 0.1, 0.8],  # flee: red
])

# A policy maps (E, D, obs) observations and the layout to (E, D, 5) actions (``baselines.act``).
Policy = Callable[[np.ndarray, object], np.ndarray]


def _yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """(..., 4) (w, x, y, z) rotations about world z."""
    h = np.asarray(yaw, dtype=np.float64) / 2.0
    z = np.zeros_like(h)
    return np.stack([np.cos(h), z, z, np.sin(h)], -1)


# ------------------------------------------------------------------------------------------------
# Snapshots.


def snapshot(sim, info: dict | None = None, env: int = 0) -> dict:
    """What is needed to draw env ``env`` now, as copied arrays.

    Args:
      sim: a ``wildsim.sim.Simulator``.
      info: the ``info`` dict of the step just taken, or None right after a reset (no disturbance or
        reward yet: those come back NaN).
      env: which env.

    Returns:
      dict with ``step`` (int), ``time`` (s), ``drone_pos`` (D, 3), ``drone_quat`` (D, 4),
      ``drone_yaw`` (D,), ``target`` (D,) target animal of each drone, ``animal_pos`` (A, 3),
      ``animal_quat`` (A, 4), ``response`` (A,) 0 calm / 1 avoid / 2 flee, ``disturbance`` (A,),
      ``reward`` (float), ``visible`` (D, A) bool, ``target_visible`` (D,) bool.
    """
    e = int(env)
    heading = sim.animals.heading[e]
    step = int(sim.step_count[e])
    snap = {
        "step": step,
        "time": step * float(sim.cfg.world.dt),
        "drone_pos": sim.drones.pos[e].copy(),
        "drone_quat": sim.drone_quat()[e].copy(),
        "drone_yaw": sim.drones.yaw[e].copy(),
        "target": np.asarray(sim.target).copy(),
        "animal_pos": sim.animals.pos[e].copy(),
        "animal_quat": _yaw_quat(np.arctan2(heading[:, 1], heading[:, 0])),
        "response": np.asarray(sim.animals.response[e]).astype(np.int64),
        "visible": np.asarray(sim.visible[e]).copy(),
    }
    if info is None:
        snap["disturbance"] = np.full(sim.n_animals, np.nan)
        snap["reward"] = float("nan")
        tv = np.take_along_axis(snap["visible"], snap["target"][:, None], axis=1)[:, 0]
    else:
        snap["disturbance"] = np.asarray(info["disturbance"][e], dtype=np.float64).copy()
        snap["reward"] = float(np.asarray(info["reward"])[e])
        snap["response"] = np.asarray(info["response"][e]).astype(np.int64) if "response" in info else snap["response"]
        snap["visible"] = np.asarray(info["visible"][e]).copy()
        tv = np.asarray(info["target_visible"][e])
    snap["target_visible"] = np.asarray(tv, dtype=bool).copy()
    return snap


def record_episode(cfg, policy: Policy, seed: int = 42, max_steps: int | None = None, every: int = 1):
    """Roll out one episode of a 1-env ``Simulator`` and record snapshots.

    Args:
      cfg: an ``EnvConfig`` (``wildsim.config.resolve``).
      policy: ``policy(obs (1, D, obs), layout) -> (1, D, 5)``, e.g. ``wildsim.baselines.act``.
      seed: the simulator seed.
      max_steps: at most this many frames (None: the whole episode, up to ``cfg.world.max_steps``).
      every: keep every ``every``-th frame (frames whose step is a multiple of ``every``).

    Returns:
      (sim, snaps): the simulator (its ``model`` and ``ids`` build an :class:`EpisodeRenderer`) and the
      list of snapshots for steps 0, every, 2 every, ... below the episode length (see module doc).
    """
    from wildsim.sim import Simulator  # local: keeps ``import wildsim.render`` light

    if every < 1:
        raise ValueError(f"every: must be >= 1, got {every}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps: must be >= 1, got {max_steps}")
    sim = Simulator(cfg, n_envs=1, seed=seed)
    limit = sim.cfg.world.max_steps if max_steps is None else min(int(max_steps), sim.cfg.world.max_steps)
    snaps = [snapshot(sim, None)]
    obs = sim.obs
    for step in range(1, limit):
        obs, _, terminated, truncated, info = sim.step(policy(obs, sim.layout))
        if terminated[0] or truncated[0]:
            break  # the env was reset inside step(): its final state is gone
        if step % every == 0:
            snaps.append(snapshot(sim, info))
    return sim, snaps


# ------------------------------------------------------------------------------------------------
# Rendering.


def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


class EpisodeRenderer:
    """Draws snapshots as ``(height, 2 width, 3)`` uint8 frames: chase view | drone camera.

    Args:
      model: the scene (``sim.model``); the renderer works on its own copy (marker colours, offscreen
        size and the rendering-only settings below never touch the simulator's model).
      ids: the scene ids (``sim.ids``).
      width, height: size of each panel in pixels (height even, for the H.264 encoder).
      drone: whose camera the right panel shows and whom the chase camera follows.
      overlay: draw the text and chase-view rings (False: raw MuJoCo images).
      samples: MSAA samples of the offscreen buffer (0: off, about 2x faster in software GL).
      floor_grid: rendering grid spacing of the floor plane, m (the scene uses 1 m, which MuJoCo caps at
        its maximum number of grid lines; 50 m draws ~6x fewer quads at the same look on flat ground).
        None keeps the scene's value.

    Raises:
      RuntimeError: no OpenGL context could be created (``MUJOCO_GL``: egl, osmesa or glfw).
    """

    def __init__(self, model: mujoco.MjModel, ids: SceneIds, width: int = 640, height: int = 360, drone: int = 0,
                 overlay: bool = True, samples: int = 0, floor_grid: float | None = 50.0):
        if width < 16 or height < 16:
            raise ValueError(f"panel size: need width, height >= 16, got {width} x {height}")
        if height % 2:
            raise ValueError(f"height: must be even (H.264 with yuv420p), got {height}")
        if not 0 <= drone < ids.n_drones:
            raise ValueError(f"drone: must be in [0, {ids.n_drones}), got {drone}")
        self.width, self.height, self.drone, self.overlay = int(width), int(height), int(drone), overlay
        self.ids = ids
        self.model = m = copy.deepcopy(model)
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), self.width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), self.height)
        m.vis.quality.offsamples = int(samples)
        floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR_GEOM)
        if floor_grid is not None and floor >= 0:
            m.geom_size[floor, 2] = float(floor_grid)
        self.data = mujoco.MjData(m)
        try:
            self.renderer = mujoco.Renderer(m, self.height, self.width)
        except Exception as e:  # noqa: BLE001  (any GL backend error)
            raise RuntimeError(f"cannot create an offscreen OpenGL context (MUJOCO_GL="
                               f"{os.environ.get('MUJOCO_GL')!r}): {e}") from e
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:5] = 1  # drones (3) and marker discs (4) too
        self.chase = mujoco.MjvCamera()
        self.chase.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.chase.elevation = -25.0
        self.fovy = float(m.vis.global_.fovy)  # free camera fovy, deg
        self.font = _font(max(9, self.height // 28))
        self.line_h = max(9, self.height // 28) + 2

    # Context manager and cleanup.
    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> EpisodeRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # Scene state.
    def set_state(self, snap: dict) -> None:
        """Write the snapshot's poses and marker colours into the renderer's model and data."""
        ids, m, d = self.ids, self.model, self.data
        d.mocap_pos[ids.drone_mocap] = snap["drone_pos"]
        d.mocap_quat[ids.drone_mocap] = snap["drone_quat"]
        d.qpos[ids.gimbal_qpos] = 0.0  # the airframe quat already carries the camera yaw
        d.mocap_pos[ids.animal_mocap] = snap["animal_pos"]
        d.mocap_quat[ids.animal_mocap] = snap["animal_quat"]
        m.geom_rgba[ids.animal_marker_geom] = RESPONSE_RGBA[np.clip(snap["response"], 0, 2)]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)

    def chase_camera(self, snap: dict) -> mujoco.MjvCamera:
        """The free camera behind and above the drone, looking at the drone-target midpoint."""
        k = self.drone
        p = snap["drone_pos"][k]
        a = snap["animal_pos"][int(snap["target"][k])]
        cam = self.chase
        cam.lookat[:] = 0.5 * (p + a)
        cam.distance = 1.2 * float(np.linalg.norm(p - a)) + 20.0
        cam.azimuth = float(np.degrees(snap["drone_yaw"][k]))
        return cam

    def _draw(self, camera) -> np.ndarray:
        self.renderer.update_scene(self.data, camera=camera, scene_option=self.option)
        return self.renderer.render()

    def _project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (u, v) of world points in the last rendered free-camera view, and in-front flags."""
        c0, c1 = self.renderer.scene.camera[0], self.renderer.scene.camera[1]
        pos = 0.5 * (np.asarray(c0.pos) + np.asarray(c1.pos))
        fwd, up = np.asarray(c0.forward), np.asarray(c0.up)
        right = np.cross(fwd, up)
        rel = np.asarray(pts, dtype=np.float64) - pos
        z = rel @ fwd
        t = np.tan(np.radians(self.fovy) / 2.0)
        zs = np.maximum(z, 1e-6)
        x = (rel @ right) / (zs * t * self.width / self.height)
        y = (rel @ up) / (zs * t)
        u = (x + 1.0) * 0.5 * self.width
        v = (1.0 - y) * 0.5 * self.height
        return np.stack([u, v], -1), z > 0.0

    def render(self, snap: dict) -> np.ndarray:
        """One (height, 2 width, 3) uint8 frame: chase view (left) and drone camera (right)."""
        if self.renderer is None:
            raise RuntimeError("EpisodeRenderer is closed")
        self.set_state(snap)
        left = self._draw(self.chase_camera(snap))
        marks = self._project(np.concatenate([snap["drone_pos"], snap["animal_pos"]])) if self.overlay else None
        right = self._draw(int(self.ids.camera[self.drone]))
        frame = np.concatenate([left, right], axis=1)
        if self.overlay:
            frame = self._annotate(frame, snap, marks)
        return frame

    def _annotate(self, frame: np.ndarray, snap: dict, marks) -> np.ndarray:
        img = Image.fromarray(frame)
        dr = ImageDraw.Draw(img, "RGBA")
        w, lh, font = self.width, self.line_h, self.font
        n_d = len(snap["drone_pos"])
        # Rings and labels in the chase view (a 0.3 m drone is a pixel or two from 100 m).
        uv, front = marks
        rad = max(4, self.height // 40)
        for i, ((u, v), ok) in enumerate(zip(uv, front)):
            if not ok or not (-rad <= u < w + rad and -rad <= v < self.height + rad):
                continue
            is_drone = i < n_d
            col = (255, 255, 255, 230) if is_drone else (255, 255, 0, 200)
            r = rad if is_drone else rad // 2 + 1
            dr.ellipse([u - r, v - r, u + r, v + r], outline=col, width=max(1, rad // 4))
            label = f"drone{i}" if is_drone else f"animal{i - n_d}"
            dr.text((u + r + 2, v - lh // 2), label, fill=col, font=font)
        # Text block, top left of the chase view.
        rew = snap["reward"]
        lines = [f"step {snap['step']}   t {snap['time']:.1f} s",
                 "reward -" if not np.isfinite(rew) else f"reward {rew:+.3f}"]
        for j, (dist, resp) in enumerate(zip(snap["disturbance"], snap["response"])):
            ds = "-" if not np.isfinite(dist) else f"{dist:.2f}"
            lines.append(f"animal{j}: D {ds}  {RESPONSE_NAMES[int(resp)]}")
        for k in range(n_d):
            seen = "yes" if snap["target_visible"][k] else "no"
            lines.append(f"drone{k} sees animal{int(snap['target'][k])}: {seen}")
        tw = max(dr.textlength(s, font=font) for s in lines)
        dr.rectangle([0, 0, tw + 8, lh * len(lines) + 6], fill=(0, 0, 0, 140))
        for i, s in enumerate(lines):
            fill = (255, 255, 255, 255)
            if s.startswith("animal"):
                rgb = (RESPONSE_RGBA[int(snap["response"][i - 2])][:3] * 255).astype(int)
                fill = (*[int(c) for c in np.minimum(rgb + 60, 255)], 255)
            dr.text((4, 3 + i * lh), s, fill=fill, font=font)
        # Panel labels.
        for x0, s in ((0, "chase"), (w, f"drone{self.drone} camera")):
            tl = dr.textlength(s, font=font)
            dr.rectangle([x0 + w - tl - 8, self.height - lh - 6, x0 + w, self.height], fill=(0, 0, 0, 140))
            dr.text((x0 + w - tl - 4, self.height - lh - 4), s, fill=(255, 255, 255, 255), font=font)
        return np.asarray(img)

    def frames(self, snaps: Iterable[dict]) -> Iterator[np.ndarray]:
        """Render snapshots lazily (pass to :func:`write_video` to stream without holding all frames)."""
        for s in snaps:
            yield self.render(s)


# ------------------------------------------------------------------------------------------------
# Video.


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 10, preset: str | None = "veryfast"
                ) -> Path:
    """Encode (H, W, 3) uint8 frames to an H.264 ``.mp4`` (mediapy + the imageio-ffmpeg binary).

    ``frames`` may be a generator (frames are streamed to ffmpeg). Parent folders are created.
    ``preset``: the x264 speed preset (``veryfast`` encodes ~2x faster than ffmpeg's ``medium`` for
    ~2x the file size, about 5 MB for a full 1280 x 360 episode; None: ffmpeg's default).

    Raises:
      ValueError: the suffix is not ``.mp4``, ``fps`` is not positive, or there are no frames.
    """
    import imageio_ffmpeg
    import mediapy

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"write_video: {path}: the output must be an .mp4 file (got suffix {path.suffix!r})")
    if not fps > 0:
        raise ValueError(f"write_video: fps must be > 0, got {fps}")
    it = iter(frames)
    try:
        first = next(it)
    except StopIteration:
        raise ValueError(f"write_video: {path}: no frames to write") from None
    first = np.asarray(first)
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise ValueError(f"write_video: frames must be (H, W, 3) uint8, got {first.shape} {first.dtype}")
    path.parent.mkdir(parents=True, exist_ok=True)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    args = ["-preset", preset] if preset else []
    with mediapy.VideoWriter(path, shape=first.shape[:2], fps=fps, ffmpeg_args=args) as writer:
        writer.add_image(first)
        for f in it:
            writer.add_image(np.asarray(f))
    return path


def render_episode(cfg, policy: Policy, seed: int = 42, max_steps: int | None = None, width: int = 640,
                   height: int = 360, every: int = 1, **renderer_kw) -> list[np.ndarray]:
    """Roll out (``record_episode``), then render every snapshot; returns the list of frames.

    A full episode at 640 x 360 is 2048 x 1.4 MB = 2.8 GB of frames: for long videos stream instead,
    ``EpisodeRenderer(...).frames(snaps)`` into :func:`write_video` (what ``eval.video`` does).
    """
    sim, snaps = record_episode(cfg, policy, seed=seed, max_steps=max_steps, every=every)
    with EpisodeRenderer(sim.model, sim.ids, width, height, **renderer_kw) as r:
        return [r.render(s) for s in snaps]
