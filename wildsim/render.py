"""Offscreen rendering of recorded episodes: a chase view and the drone's own camera, side by side.

Rendering stays out of ``Simulator.step``: an episode is first rolled out and recorded as per-step
snapshots (:func:`snapshot`, plain dicts of copied arrays for one env), then drawn by
:class:`EpisodeRenderer` and written with :func:`write_video`::

    cfg = resolve("paper-single")
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    sim, snaps = record_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42)
    with EpisodeRenderer(sim.model, sim.ids) as r:
        write_video(r.frames(snaps), "episode.mp4", fps=10)

Frame ``k`` shows the state after env step ``k`` (``k = 1 .. T`` for an episode of ``T`` steps, the
terminal step included: the rollout runs the simulator with ``autoreset=False``), so a full truncated
episode gives exactly ``world.max_steps`` = 2048 frames.

Speed (software GL, llvmpipe on CPU): the renderer draws on its own copy of the model with MSAA off
and the floor's rendering grid coarsened (``floor_grid``); both are rendering-only settings that do
not change the look of the flat textured ground (see :class:`EpisodeRenderer`).
"""

from __future__ import annotations

import copy
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco  # the rendering backend (MUJOCO_GL) is chosen once, in wildsim/__init__.py, before MuJoCo loads
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from wildsim import names
from wildsim.geometry import yaw_quat
from wildsim.movement import RESPONSE_NAMES
from wildsim.rollout import Policy, Step, unroll
from wildsim.scene import SceneIds

# Marker disc colours by response state (calm, avoid, flee), RGBA.
RESPONSE_RGBA = np.array([
    [0.15, 0.85, 0.2, 0.6],  # calm: green
    [1.0, 0.55, 0.0, 0.7],  # avoid: orange
    [0.95, 0.1, 0.1, 0.8],  # flee: red
])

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
      dict with ``step`` (int), ``time`` (s), ``drone_pos`` (D, 3), ``drone_quat`` (D, 4) airframe attitude
      (dynamic fidelity: tilted), ``drone_yaw`` (D,) camera heading, ``gimbal`` (D,) rad, ``target`` (D,)
      target animal of each drone, ``vfov_deg`` (D,) each camera's vertical field of view, ``animal_pos``
      (A, 3), ``animal_quat`` (A, 4), ``response`` (A,) 0 calm / 1 avoid / 2 flee, ``disturbance`` (A,),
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
        "gimbal": sim.gimbal_angle()[e].copy(),
        "target": np.asarray(sim.target).copy(),
        "vfov_deg": np.degrees(2.0 * sim.consts.ed.half_vfov[e]),  # this episode's types (random teams deal them)
        "animal_pos": sim.animals.pos[e].copy(),
        "animal_quat": yaw_quat(np.arctan2(heading[:, 1], heading[:, 0])),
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
    """Roll out one episode of a 1-env ``Simulator`` (no autoreset) and record snapshots.

    Args:
      cfg: an ``EnvConfig`` (``wildsim.config.resolve``).
      policy: ``policy(obs (1, D, obs)) -> (1, D, 5)`` actions.
      seed: the simulator seed.
      max_steps: stop after this many steps (None: at the episode's end, at most ``cfg.world.max_steps``).
      every: keep the snapshot of every ``every``-th step (steps ``every, 2 every, ...``).

    Returns:
      (sim, snaps): the simulator (its ``model`` and ``ids`` build an :class:`EpisodeRenderer`) and the
      snapshots after the kept steps, the terminal step included (see the module docstring).
    """
    from wildsim.sim import Simulator  # local: keeps ``import wildsim.render`` light

    if every < 1:
        raise ValueError(f"every: must be >= 1, got {every}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps: must be >= 1, got {max_steps}")
    sim = Simulator(cfg, n_envs=1, seed=seed, autoreset=False)
    snaps = []

    def keep(step: Step) -> None:
        if (step.t + 1) % every == 0:
            snaps.append(snapshot(sim, step.info))

    unroll(sim, policy, [keep], until=lambda step: bool(step.done[0]),
           max_steps=sim.cfg.world.max_steps if max_steps is None else int(max_steps))
    return sim, snaps


def write_state(model: mujoco.MjModel, data: mujoco.MjData, ids: SceneIds, snap: dict) -> None:
    """Pose the scene as a snapshot says: drone and animal mocap poses and gimbal angles into ``data``, camera
    fields of view and the response colours of the animal markers into ``model`` (so ``model`` should be a copy,
    not the simulator's), then the kinematics and camera/light positions. Shared by :class:`EpisodeRenderer` and
    the live viewer (``wildsim.viewer``)."""
    data.mocap_pos[ids.drone_mocap] = snap["drone_pos"]
    data.mocap_quat[ids.drone_mocap] = snap["drone_quat"]
    data.qpos[ids.gimbal_qpos] = snap.get("gimbal", 0.0)  # kinematic: 0, the airframe quat carries the yaw
    data.mocap_pos[ids.animal_mocap] = snap["animal_pos"]
    data.mocap_quat[ids.animal_mocap] = snap["animal_quat"]
    if "vfov_deg" in snap:
        model.cam_fovy[ids.camera] = snap["vfov_deg"]
    model.geom_rgba[ids.animal_marker_geom] = RESPONSE_RGBA[np.clip(snap["response"], 0, 2)]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)


def chase(cam: mujoco.MjvCamera, snap: dict, drone: int = 0) -> mujoco.MjvCamera:
    """Aim a free camera behind ``drone`` (along its camera heading), looking at the midpoint of the drone and its
    target, far enough back to show both; returns ``cam``. Its elevation is left as it is."""
    p = snap["drone_pos"][drone]
    a = snap["animal_pos"][int(snap["target"][drone])]
    cam.lookat[:] = 0.5 * (p + a)
    cam.distance = 1.2 * float(np.linalg.norm(p - a)) + 20.0
    cam.azimuth = float(np.degrees(snap["drone_yaw"][drone]))
    return cam


def scene_option(option: mujoco.MjvOption) -> mujoco.MjvOption:
    """Draw every geom group up to the drones and the markers (``names.GROUP_VISUAL``; MuJoCo draws 0-2 by
    default), not the drag bodies (``names.GROUP_AERO``)."""
    option.geomgroup[: names.GROUP_VISUAL + 1] = 1
    return option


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
      floor_grid: rendering grid spacing of the floor plane, m (the scene's 1 m subdivides the 4 km
        floor into as many quads as MuJoCo allows; 50 m renders the same image, mean pixel difference
        < 0.001, in about half the time with MSAA off). None keeps the scene's value.
      closeup: add a close-up of the drone (a third of the panel, bottom left of the chase view) so that its
        attitude can be seen: in dynamic fidelity the airframe tilts as it accelerates and the gimbal turns.

    Raises:
      RuntimeError: no OpenGL context could be created (``MUJOCO_GL``: egl, osmesa or glfw).
    """

    def __init__(self, model: mujoco.MjModel, ids: SceneIds, width: int = 640, height: int = 360, drone: int = 0,
                 overlay: bool = True, samples: int = 0, floor_grid: float | None = 50.0, closeup: bool = False):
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
                               f"{os.environ.get('MUJOCO_GL')!r}; headless, it must be set, e.g. to egl, before "
                               f"mujoco is first imported): {e}") from e
        self.closeup = None
        if closeup:
            ch = max(16, (self.height // 3) // 2 * 2)
            self.closeup = mujoco.Renderer(m, ch, max(16, self.width // 3))
            self.near = mujoco.MjvCamera()
            self.near.type = mujoco.mjtCamera.mjCAMERA_FREE
            self.near.elevation, self.near.distance = -12.0, 1.3
        self.option = scene_option(mujoco.MjvOption())
        self.chase = mujoco.MjvCamera()
        self.chase.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.chase.elevation = -25.0
        self.fovy = float(m.vis.global_.fovy)  # free camera fovy, deg
        self.font = _font(max(9, self.height // 28))
        self.line_h = max(9, self.height // 28) + 2
        self._sprites: dict = {}

    # Context manager and cleanup.
    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None
        if getattr(self, "closeup", None) is not None:
            self.closeup.close()
            self.closeup = None

    def __enter__(self) -> EpisodeRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # Scene state.
    def set_state(self, snap: dict) -> None:
        """Write the snapshot's poses and marker colours into the renderer's model and data."""
        write_state(self.model, self.data, self.ids, snap)

    def chase_camera(self, snap: dict) -> mujoco.MjvCamera:
        """The free camera behind and above the drone, looking at the drone-target midpoint."""
        return chase(self.chase, snap, self.drone)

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
        if self.closeup is not None:  # the airframe from 1.3 m, behind and to the side of its camera heading
            k = self.drone
            self.near.lookat[:] = snap["drone_pos"][k] + [0.0, 0.0, 0.05]
            self.near.azimuth = float(np.degrees(snap["drone_yaw"][k])) + 140.0
            self.closeup.update_scene(self.data, camera=self.near, scene_option=self.option)
            img = self.closeup.render()
            frame[self.height - img.shape[0]:self.height, :img.shape[1]] = img
        if self.overlay:
            frame = self._annotate(frame, snap, marks)
        return frame

    # Overlay: small RGBA sprites drawn with Pillow and alpha-blended into the frame with numpy (no
    # full-frame PIL round trip); constant sprites (labels, rings, text lines that repeat) are cached.
    def _sprite(self, key, draw_fn, size) -> np.ndarray:
        spr = self._sprites.get(key)
        if spr is None:
            img = Image.new("RGBA", (max(1, int(size[0])), max(1, int(size[1]))), (0, 0, 0, 0))
            draw_fn(ImageDraw.Draw(img))
            spr = np.asarray(img)
            if len(self._sprites) > 512:
                self._sprites.clear()
            self._sprites[key] = spr
        return spr

    def _text_sprite(self, text: str, fill=(255, 255, 255, 255), box: int | None = 140) -> np.ndarray:
        """A line of text, optionally on a translucent dark box."""
        font, lh = self.font, self.line_h
        tw = int(np.ceil(font.getlength(text))) + 8

        def draw(d):
            if box:
                d.rectangle([0, 0, tw, lh + 2], fill=(0, 0, 0, box))
            d.text((4, 1), text, fill=fill, font=font)

        return self._sprite(("text", text, fill, box), draw, (tw, lh + 2))

    @staticmethod
    def _blit(frame: np.ndarray, rgba: np.ndarray, x: int, y: int) -> None:
        """Alpha-blend an RGBA sprite into ``frame`` with its top-left corner at (x, y), clipped."""
        h, w = rgba.shape[:2]
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, frame.shape[1]), min(y + h, frame.shape[0])
        if x1 <= x0 or y1 <= y0:
            return
        src = rgba[y0 - y:y1 - y, x0 - x:x1 - x]
        a = src[..., 3:4].astype(np.uint16)
        dst = frame[y0:y1, x0:x1]
        dst[:] = ((src[..., :3] * a + dst * (255 - a) + 127) // 255).astype(np.uint8)

    def _annotate(self, frame: np.ndarray, snap: dict, marks) -> np.ndarray:
        w, h, lh = self.width, self.height, self.line_h
        n_d = len(snap["drone_pos"])
        # Rings and labels in the chase view (a 0.3 m drone is a pixel or two from 100 m).
        uv, front = marks
        rad = max(4, h // 40)
        for i, ((u, v), ok) in enumerate(zip(uv, front, strict=True)):
            if not ok or not (-4 * rad <= u < w + rad and -rad <= v < h + rad):
                continue
            is_drone = i < n_d
            col = (255, 255, 255, 230) if is_drone else (255, 255, 0, 200)
            r = rad if is_drone else rad // 2 + 1
            ring = self._sprite(("ring", r, col), lambda d, r=r, col=col: d.ellipse(
                [0, 0, 2 * r, 2 * r], outline=col, width=max(1, rad // 4)), (2 * r + 1, 2 * r + 1))
            ui, vi = int(round(u)), int(round(v))
            left = frame[:, :w]
            self._blit(left, ring, ui - r, vi - r)
            label = self._text_sprite(f"drone{i}" if is_drone else f"animal{i - n_d}", col, box=None)
            lx = ui - r - label.shape[1] + 2 if is_drone and i % 2 else ui + r - 2  # odd drones: on the left
            self._blit(left, label, lx, vi - lh // 2 - 1)
        # Text block, top left of the chase view.
        rew = snap["reward"]
        lines = [(f"step {snap['step']}   t {snap['time']:.1f} s", (255, 255, 255, 255)),
                 ("reward -" if not np.isfinite(rew) else f"reward {rew:+.3f}", (255, 255, 255, 255))]
        for j, (dist, resp) in enumerate(zip(snap["disturbance"], snap["response"], strict=True)):
            ds = "-" if not np.isfinite(dist) else f"{dist:.2f}"
            rgb = np.minimum(RESPONSE_RGBA[int(resp)][:3] * 255 + 60, 255).astype(int)
            lines.append((f"animal{j}: D {ds}  {RESPONSE_NAMES[int(resp)]}", (*(int(c) for c in rgb), 255)))
        for k in range(n_d):
            seen = "yes" if snap["target_visible"][k] else "no"
            lines.append((f"drone{k} sees animal{int(snap['target'][k])}: {seen}", (255, 255, 255, 255)))
        q = np.asarray(snap["drone_quat"])
        tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2), -1.0, 1.0)))
        if np.any(tilt > 0.05):  # dynamic fidelity: the airframe's tilt and the gimbal's turn
            gimbal = np.degrees(np.asarray(snap.get("gimbal", np.zeros(n_d))))
            for k in range(n_d):
                lines.append((f"drone{k} tilt {tilt[k]:4.1f} deg, gimbal {gimbal[k]:+5.1f} deg", (200, 220, 255, 255)))
        sprites = [self._text_sprite(t, c, box=None) for t, c in lines]
        bw, bh = max(sp.shape[1] for sp in sprites), lh * len(lines) + 6
        region = frame[:bh, :bw]
        region[:] = (region.astype(np.uint16) * (255 - 140) // 255).astype(np.uint8)  # dark translucent box
        for i, sp in enumerate(sprites):
            self._blit(frame, sp, 0, 2 + i * lh)
        if self.closeup is not None:
            sp = self._text_sprite(f"drone{self.drone} close-up", box=None)
            self._blit(frame, sp, 0, h - self.closeup.height)
        # Panel labels, bottom right of each panel.
        for x0, t in ((0, "chase"), (w, f"drone{self.drone} camera")):
            sp = self._text_sprite(t)
            self._blit(frame, sp, x0 + w - sp.shape[1], h - sp.shape[0])
        return frame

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


def read_video(path: str | Path) -> np.ndarray:
    """(T, H, W, 3) uint8 frames of a video, decoded with the imageio-ffmpeg binary.

    ``mediapy.read_video`` (1.2.7) fails with the ffmpeg 9 that imageio-ffmpeg 0.8.2 ships (it passes
    the removed ``-vsync`` option), so read back through ``imageio_ffmpeg.read_frames`` instead.
    """
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen]
    return np.stack(frames) if frames else np.zeros((0, h, w, 3), np.uint8)


def render_episode(cfg, policy: Policy, seed: int = 42, max_steps: int | None = None, width: int = 640,
                   height: int = 360, every: int = 1, **renderer_kw) -> list[np.ndarray]:
    """Roll out (``record_episode``), then render every snapshot; returns the list of frames.

    A full episode at 640 x 360 is 2048 x 1.4 MB = 2.8 GB of frames: for long videos stream instead,
    ``EpisodeRenderer(...).frames(snaps)`` into :func:`write_video` (what ``eval.video`` does).
    """
    sim, snaps = record_episode(cfg, policy, seed=seed, max_steps=max_steps, every=every)
    with EpisodeRenderer(sim.model, sim.ids, width, height, **renderer_kw) as r:
        return [r.render(s) for s in snaps]
