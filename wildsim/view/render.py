"""Offscreen rendering of recorded episodes: a chase view and the drone's own camera, side by side.

Rendering stays out of ``Simulator.step``: an episode is first rolled out and recorded as per-step
snapshots (:func:`snapshot`, plain dicts of copied arrays for one env), then drawn by
:class:`EpisodeRenderer` and written with :func:`write_video`::

    cfg = resolve("paper-single")
    layout = ObsLayout(cfg.n_drones, cfg.n_animals)
    sim, snaps = record_episode(cfg, lambda obs: baselines.act(obs, layout), seed=42)
    with EpisodeRenderer(sim.model, sim.ids) as r:
        write_video(r.frames(snaps), "episode.mp4", fps=30)

Frame ``k`` shows the state after env step ``k`` (``k = 1 .. T`` for an episode of ``T`` steps, the
terminal step included: the rollout runs the simulator with ``autoreset=False``), so a full truncated
episode gives exactly ``world.max_steps`` = 2048 frames.

Speed (software GL, llvmpipe on CPU): the renderer draws on its own copy of the model with MSAA off
and the floor's rendering grid coarsened (``floor_grid``); both are rendering-only settings that do
not change the look of the flat textured ground (see :class:`EpisodeRenderer`). Its overlay (markers, trails,
the top-down inset, boxes) is drawn from the snapshots alone, in the rendering copy: the simulator is never touched.
"""

from __future__ import annotations

import copy
import os
from collections import deque
from collections.abc import Iterable, Iterator
from pathlib import Path

import mujoco  # the rendering backend (MUJOCO_GL) is chosen once, in wildsim/__init__.py, before MuJoCo loads
import numpy as np

from wildsim.core import files, names
from wildsim.sim.rollout import Policy, Step, unroll
from wildsim.view import overlay
from wildsim.view.overlay import (  # noqa: F401  (re-exported: the colours and drawing constants)
    ANIMAL_TRAIL_RGBA,
    BOX_HIDDEN_RGB,
    BOX_MIN_PX,
    DRONE_TRAIL_RGBA,
    FOOTPRINT_RGBA,
    INSET_BG_RGBA,
    INSET_EXTENTS_M,
    RESPONSE_RGBA,
    STANDOFF_RGB,
    Sprites,
    box_colour,
)
from wildsim.world.scene import SceneIds

TRAIL_SECONDS = 60.0  # s of the drones' and animals' paths drawn behind them


def _body_radius(model: mujoco.MjModel, body: int) -> float:
    """Bounding radius (m) of the drawn geoms (groups up to ``names.GROUP_VISUAL``) of ``body`` and the bodies
    below it, about the body's origin."""
    below = {int(body)}
    for b in range(model.nbody):
        if int(model.body_parentid[b]) in below and b != 0:
            below.add(b)
    r = 0.0
    for g in range(model.ngeom):
        if int(model.geom_bodyid[g]) in below and model.geom_group[g] <= names.GROUP_VISUAL:
            r = max(r, float(np.linalg.norm(model.geom_pos[g])) + float(model.geom_rbound[g]))
    return max(r, 0.05)


# ------------------------------------------------------------------------------------------------
# Snapshots.


def snapshot(sim, info: dict | None = None, env: int = 0) -> dict:
    """What is needed to draw env ``env`` now, as copied arrays.

    Args:
      sim: a ``wildsim.sim.simulator.Simulator``.
      info: the ``info`` dict of the step just taken, or None right after a reset (no disturbance or
        reward yet: those come back NaN).
      env: which env.

    Returns:
      dict with ``step`` (int), ``time`` (s), ``drone_pos`` (D, 3), ``drone_quat`` (D, 4) airframe attitude
      (dynamic fidelity: tilted), ``drone_yaw`` (D,) camera heading, ``gimbal`` (D,) rad, ``target`` (D,)
      target animal of each drone, ``vfov_deg`` (D,) each camera's vertical field of view, ``animal_pos``
      (A, 3), ``animal_quat`` (A, 4), ``response`` (A,) 0 calm / 1 avoid / 2 flee, ``disturbance`` (A,),
      ``reward`` (float), ``visible`` (D, A) bool, ``target_visible`` (D,) bool, ``drone_ground`` (D,) the ground
      height under each drone, m, and with partial visibility (``partial`` True) ``visible_fraction`` (D, A).
    """
    e = int(env)
    step = int(sim.step_count[e])
    snap = {k: v[0] for k, v in sim.poses([e]).items()}  # this episode's camera types (random teams deal them)
    snap |= {
        "step": step,
        "time": step * float(sim.cfg.world.dt),
        "drone_yaw": sim.drones.yaw[e].copy(),
        "target": np.asarray(sim.target).copy(),
        "visible": np.asarray(sim.visible[e]).copy(),
        "drone_ground": np.asarray(sim.ground.height(sim.drones.pos[e][:, :2]), dtype=np.float64),
        "partial": bool(sim.partial),
        "visible_fraction": np.asarray(sim.visible_fraction[e], dtype=np.float64).copy(),
        # For the overlay (the drone-camera boxes, the top-down inset's camera footprint and avoid ring):
        "hfov_deg": np.degrees(2.0 * sim.consts.ed.half_hfov[e]),
        "view_range": np.asarray(sim.consts.ed.range[e], dtype=np.float64).copy(),
        "camera_axes": np.asarray(sim.camera_frames[e], dtype=np.float64).copy(),  # (D, 3, 3) sensing frames
    }
    mult = np.asarray(sim.multiplier, dtype=np.float64)
    mult = mult[e, 0] if mult.ndim == 3 else np.broadcast_to(mult, (sim.n_drones,))
    tgt = snap["animal_pos"][snap["target"]]  # (D, 3) each drone's target
    snap["standoff_m"] = np.array([standoff_radius(float(h), sim.cfg.disturbance, float(m),
                                                   float(sim.cfg.response.tau_avoid))
                                   for h, m in zip(snap["drone_pos"][:, 2] - tgt[:, 2], mult, strict=True)])
    if info is None:
        snap["disturbance"] = np.full(sim.n_animals, np.nan)
        snap["reward"] = float("nan")
        tv = np.take_along_axis(snap["visible"], snap["target"][:, None], axis=1)[:, 0]
    else:
        snap["disturbance"] = np.asarray(info["disturbance"][e], dtype=np.float64).copy()
        snap["reward"] = float(np.asarray(info["reward"])[e])
        snap["response"] = np.asarray(info["response"][e]).astype(np.int64) if "response" in info else snap["response"]
        snap["visible"] = np.asarray(info["visible"][e]).copy()
        if "visible_fraction" in info:
            snap["visible_fraction"] = np.asarray(info["visible_fraction"][e], dtype=np.float64).copy()
        tv = np.asarray(info["target_visible"][e])
    snap["target_visible"] = np.asarray(tv, dtype=bool).copy()
    return snap


def standoff_radius(height: float, cfg, multiplier: float = 1.0, tau: float = 0.5, reach: float = 1000.0) -> float:
    """Horizontal stand-off, m: the largest horizontal distance at which a drone hovering ``height`` m above an
    animal disturbs it at ``tau`` (``response.tau_avoid``: closer, the animal avoids) or more, by
    ``wildsim.task.disturbance.pairwise`` (a hovering drone beside the animal: no heading or axis term); 0 when a drone
    at that height disturbs it less than ``tau`` everywhere. Drawn as the avoid ring of the top-down inset."""
    from wildsim.task import disturbance

    rho = np.linspace(0.0, reach, 2001)
    rel = np.stack([rho, np.zeros_like(rho), np.full_like(rho, height)], -1)
    d = disturbance.pairwise(rel, np.zeros_like(rel), np.broadcast_to([0.0, 1.0, 0.0], rel.shape), cfg, multiplier)
    above = np.nonzero(d >= tau)[0]
    return float(rho[above[-1]]) if above.size else 0.0


def record_episode(cfg, policy: Policy, seed: int = 42, max_steps: int | None = None, every: int = 1,
                   progress: bool = False):
    """Roll out one episode of a 1-env ``Simulator`` (no autoreset) and record snapshots.

    Args:
      cfg: an ``EnvConfig`` (``wildsim.config.resolve``).
      policy: ``policy(obs (1, D, obs)) -> (1, D, 5)`` actions.
      seed: the simulator seed.
      max_steps: stop after this many steps (None: at the episode's end, at most ``cfg.world.max_steps``).
      every: keep the snapshot of every ``every``-th step (steps ``every, 2 every, ...``).
      progress: a progress bar of the steps (stderr); its total is ``max_steps``, and becomes the steps taken
        when the episode ends before.

    Returns:
      (sim, snaps): the simulator (its ``model`` and ``ids`` build an :class:`EpisodeRenderer`) and the
      snapshots after the kept steps, the terminal step included (see the module docstring).
    """
    from wildsim.sim.simulator import Simulator  # local: keeps ``import wildsim.view.render`` light

    if every < 1:
        raise ValueError(f"every: must be >= 1, got {every}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"max_steps: must be >= 1, got {max_steps}")
    from tqdm import tqdm

    sim = Simulator(cfg, n_envs=1, seed=seed, autoreset=False)
    snaps = []
    limit = sim.cfg.world.max_steps if max_steps is None else int(max_steps)

    def keep(step: Step) -> None:
        if (step.t + 1) % every == 0:
            snaps.append(snapshot(sim, step.info))
        bar.update()

    with tqdm(total=limit, desc="rollout", unit="step", disable=not progress, dynamic_ncols=True) as bar:
        taken = unroll(sim, policy, [keep], until=lambda step: bool(step.done[0]), max_steps=limit)
        if taken < limit:  # the episode ended first: the bar ends at the steps taken
            bar.total = taken
            bar.refresh()
    return sim, snaps


def write_state(model: mujoco.MjModel, data: mujoco.MjData, ids: SceneIds, snap: dict) -> None:
    """Pose the scene as a snapshot says: drone and animal mocap poses and gimbal angles into ``data``, camera
    fields of view and the response colours of the animal markers into ``model`` (so ``model`` should be a copy,
    not the simulator's), then the kinematics and camera/light positions. Shared by :class:`EpisodeRenderer` and
    the live viewer (``wildsim.view.viewer``)."""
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


def _free_camera_axes(azimuth_deg: float, elevation_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of a MuJoCo free camera (world frame)."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    fwd = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    right = np.array([np.sin(az), -np.cos(az), 0.0])
    return fwd, right, np.cross(right, fwd)


def chase(cam: mujoco.MjvCamera, snap: dict, drone: int = 0, fovy: float = 45.0, aspect: float = 16 / 9,
          margin: float = 0.75, min_distance: float = 6.0, centre_y: float = 0.0,
          width_margin: float | None = None) -> mujoco.MjvCamera:
    """Aim a free camera behind ``drone`` (looking along the horizontal bearing from it to its target, or its camera
    heading when it is within 1 m of straight above the target) at the midpoint of the drone and its target,
    from the smallest distance (at least ``min_distance`` m) at which both lie inside the central ``margin`` of a
    view of vertical field of view ``fovy`` deg and width / height ``aspect``, so that it follows as close as both
    allow; returns ``cam``. Its elevation is left as it is. ``centre_y`` (-1..1, image heights / 2 up from the
    centre) puts the midpoint there instead of the centre and the band of the margin with it (the videos use -0.4:
    both stay in the lower part, below the text and the inset); ``width_margin``: the margin across (None: the
    same)."""
    p = np.asarray(snap["drone_pos"][drone], dtype=np.float64)
    a = np.asarray(snap["animal_pos"][int(snap["target"][drone])], dtype=np.float64)
    look = 0.5 * (p + a)
    bearing = a[:2] - p[:2]
    cam.azimuth = float(np.degrees(np.arctan2(bearing[1], bearing[0]) if np.hypot(*bearing) > 1.0
                                   else snap["drone_yaw"][drone]))
    fwd, right, up = _free_camera_axes(cam.azimuth, cam.elevation)
    dists = np.geomspace(min_distance, min_distance + 50.0 * (float(np.linalg.norm(p - a)) + 10.0), 400)
    t = np.tan(np.radians(fovy) / 2.0)
    aims = look[None, :] - centre_y * dists[:, None] * t * up[None, :]  # lookat: the midpoint shows at centre_y
    eye = aims - dists[:, None] * fwd[None, :]  # (K, 3) candidate camera positions
    ok = np.ones(dists.shape, bool)
    for q in (p, a):
        rel = q[None, :] - eye
        z = rel @ fwd
        zs = np.maximum(z, 1e-6)
        y = (rel @ up) / (zs * t)
        wm = margin if width_margin is None else width_margin
        ok &= (z > 0.5 * min_distance) & (np.abs(rel @ right) <= wm * zs * t * aspect) \
            & (y >= centre_y - margin) & (y <= centre_y + margin)
    k = int(np.argmax(ok)) if ok.any() else len(dists) - 1
    cam.lookat[:] = aims[k]
    cam.distance = float(dists[k])
    return cam


def scene_option(option: mujoco.MjvOption) -> mujoco.MjvOption:
    """Draw every geom group up to the drones and the markers (``names.GROUP_VISUAL``; MuJoCo draws 0-2 by
    default), not the drag bodies (``names.GROUP_AERO``)."""
    option.geomgroup[: names.GROUP_VISUAL + 1] = 1
    return option


# ------------------------------------------------------------------------------------------------
# Rendering.


def rendering_model(model: mujoco.MjModel, width: int, height: int, samples: int = 0,
                    floor_grid: float | None = 50.0) -> mujoco.MjModel:
    """A copy of ``model`` for offscreen rendering at ``width`` x ``height``: its offscreen buffer at least that
    large, ``samples`` MSAA samples, the floor's rendering grid ``floor_grid`` m (None: the scene's); the
    simulator's model is never touched."""
    m = copy.deepcopy(model)
    m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), int(width))
    m.vis.global_.offheight = max(int(m.vis.global_.offheight), int(height))
    m.vis.quality.offsamples = int(samples)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.FLOOR_GEOM)
    if floor_grid is not None and floor >= 0:
        m.geom_size[floor, 2] = float(floor_grid)
    return m


class EpisodeRenderer:
    """Draws snapshots as ``(height, 2 width, 3)`` uint8 frames: chase view | drone camera.

    The chase view follows the drone from behind as close as keeps its target in view (:func:`chase`). With the
    overlay on, it also draws, in that view only and from the snapshot alone (the simulator is never touched):

    * the drone and the animals at a visible size: a stand-in airframe (arms, rotors, the camera side in red) at
      the drone's attitude and a translucent sphere round each animal in its response colour, scaled up so that
      each is at least ``marker_px`` pixels across wherever the real one would be smaller, and labelled with the
      scale (``drone0 x12``); the drone's altitude as a line to the ground with a shadow under it, and a line to
      its target while it sees it;
    * trails: the last ``trail_s`` seconds of the drones' (cyan) and animals' (yellow) paths;
    * a top-down inset (top right): north up, centred on the target, the drone camera's footprint on the ground
      (blue: where the sensing model sees an animal, its field of view and range), the avoid ring (orange:
      a drone hovering at the current height closer than this disturbs the animal above ``response.tau_avoid``,
      :func:`standoff_radius`), both trails, the drone (a triangle along its camera heading) and the animals;
    * text: time, step and the playback speed, reward, and per drone the distance to its target (3-D and
      horizontal), the altitude and whether it sees it, per animal the disturbance and response state;

    and in the drone-camera panel a box round each animal in view (solid in its response colour while the drone
    sees it, grey and dashed while out of range or hidden) with its name and distance.

    Args:
      model: the scene (``sim.model``); the renderer works on its own copy (marker colours, offscreen
        size and the rendering-only settings below never touch the simulator's model).
      ids: the scene ids (``sim.ids``).
      width, height: size of each panel in pixels (height even, for the H.264 encoder).
      drone: whose camera the right panel shows and whom the chase camera follows.
      overlay: draw the text, markers, trails, inset and boxes (False: raw MuJoCo images).
      samples: MSAA samples of the offscreen buffer (0: off, about 2x faster in software GL).
      floor_grid: rendering grid spacing of the floor plane, m (the scene's 1 m subdivides the 4 km
        floor into as many quads as MuJoCo allows; 50 m renders the same image, mean pixel difference
        < 0.001, in about half the time with MSAA off). None keeps the scene's value.
      closeup: add a close-up of the drone (a third of the panel, bottom left of the chase view) so that its
        attitude can be seen: in dynamic fidelity the airframe tilts as it accelerates and the gimbal turns.
      speed: simulated seconds per second of video (``every * dt * fps``), shown in the text; None: not shown.
      trail_s: length of the trails, simulated seconds.
      marker_px: smallest size of the drone and animal markers in the chase view, pixels (default: height / 12).

    Raises:
      RuntimeError: no OpenGL context could be created (``MUJOCO_GL``: egl, osmesa or glfw).
    """

    def __init__(self, model: mujoco.MjModel, ids: SceneIds, width: int = 640, height: int = 360, drone: int = 0,
                 overlay: bool = True, samples: int = 0, floor_grid: float | None = 50.0, closeup: bool = False,
                 speed: float | None = None, trail_s: float = TRAIL_SECONDS, marker_px: float | None = None):
        if width < 16 or height < 16:
            raise ValueError(f"panel size: need width, height >= 16, got {width} x {height}")
        if height % 2:
            raise ValueError(f"height: must be even (H.264 with yuv420p), got {height}")
        if not 0 <= drone < ids.n_drones:
            raise ValueError(f"drone: must be in [0, {ids.n_drones}), got {drone}")
        self.width, self.height, self.drone, self.overlay = int(width), int(height), int(drone), overlay
        self.speed, self.trail_s = speed, float(trail_s)
        self.marker_px = float(marker_px) if marker_px is not None else max(8.0, self.height / 12.0)
        self.ids = ids
        self.model = m = rendering_model(model, self.width, self.height, samples, floor_grid)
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
        self.chase.elevation = -30.0
        self.fovy = float(m.vis.global_.fovy)  # free camera fovy, deg
        self.sprites = Sprites(self.height)
        # Bounding radii (m) of the drawn airframes and animals: how much the markers must be scaled up.
        self.drone_radius = np.array([_body_radius(m, b) for b in ids.drone_body])
        self.animal_radius = np.array([_body_radius(m, b) for b in ids.animal_body])
        self.inset_size = max(32, int(min(0.46 * self.height, 0.34 * self.width)))
        self._reset_memory()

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

    def _reset_memory(self) -> None:
        self._trail: deque = deque()  # (time, drone_pos (D, 3), animal_pos (A, 3)) of the frames drawn
        self._last_step: int | None = None
        self._cam: tuple | None = None  # smoothed chase camera (lookat, distance)
        self._inset_half: float | None = None

    def _remember(self, snap: dict) -> None:
        """Trails and camera smoothing follow the frames drawn; a step not after the last one starts afresh."""
        step = int(snap["step"])
        if self._last_step is not None and step <= self._last_step:
            self._reset_memory()
        self._last_step = step
        t = float(snap["time"])
        self._trail.append((t, np.asarray(snap["drone_pos"], float).copy(), np.asarray(snap["animal_pos"], float)
                            .copy()))
        while self._trail and self._trail[0][0] < t - self.trail_s:
            self._trail.popleft()

    def chase_camera(self, snap: dict) -> mujoco.MjvCamera:
        """The free camera behind and above the drone, looking at the drone-target midpoint from as close as keeps
        both in view (:func:`chase`), smoothed over consecutive frames so that it does not jitter."""
        cam = chase(self.chase, snap, self.drone, self.fovy, self.width / self.height, margin=0.375, centre_y=-0.325,
                    width_margin=0.8)
        if self._cam is not None and len(self._trail) > 1:
            look, dist, az = self._cam
            cam.lookat[:] = 0.5 * look + 0.5 * np.asarray(cam.lookat)
            cam.distance = 0.5 * dist + 0.5 * cam.distance
            cam.azimuth = az + 0.5 * ((cam.azimuth - az + 180.0) % 360.0 - 180.0)  # the short way round
        self._cam = (np.asarray(cam.lookat).copy(), float(cam.distance), float(cam.azimuth))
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

    def project_drone_camera(self, pts: np.ndarray, drone: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (u, v) in the drone-camera panel of world points (N, 3) and their depths along the view, m (> 0:
        in front), for the scene as last posed (:meth:`set_state`): MuJoCo's camera ``cam_xpos`` / ``cam_xmat``,
        its ``fovy`` and the panel's aspect."""
        cam = int(self.ids.camera[self.drone if drone is None else drone])
        rel = np.asarray(pts, dtype=np.float64) - self.data.cam_xpos[cam]
        c = rel @ self.data.cam_xmat[cam].reshape(3, 3)  # camera frame: x right, y up, looking along -z
        depth = -c[:, 2]
        f = (self.height / 2.0) / np.tan(np.radians(float(self.model.cam_fovy[cam])) / 2.0)
        ds = np.maximum(depth, 1e-6)
        return np.stack([self.width / 2.0 + f * c[:, 0] / ds, self.height / 2.0 - f * c[:, 1] / ds], -1), depth

    def render(self, snap: dict) -> np.ndarray:
        """One (height, 2 width, 3) uint8 frame: chase view (left) and drone camera (right)."""
        if self.renderer is None:
            raise RuntimeError("EpisodeRenderer is closed")
        self.set_state(snap)
        if self.overlay:
            self._remember(snap)
        self.renderer.update_scene(self.data, camera=self.chase_camera(snap), scene_option=self.option)
        scale = self._decorate(snap) if self.overlay else None
        left = self.renderer.render()
        marks = self._project(np.concatenate([snap["drone_pos"], snap["animal_pos"]]))
        self.last_marks = marks  # (u, v) of the drones, then the animals, in the chase view; in-front flags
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
            frame = self._annotate(frame, snap, marks, scale)
        return frame

    def _decorate(self, snap: dict) -> dict:
        """Add the chase view's markers, altitude lines, sight line and trails (``overlay.add_*``, to the scene
        MuJoCo just built for the chase camera); returns each marker's scale."""
        scn = self.renderer.scene
        cam = scn.camera[0]
        eye, fwd = np.asarray(cam.pos), np.asarray(cam.forward)
        m_per_px = 2.0 * np.tan(np.radians(self.fovy) / 2.0) / self.height  # per m of depth
        eye3 = np.eye(3)
        scale = {}
        if len(self._trail) > 1:
            d_tr = np.stack([p for _, p, _ in self._trail])  # (T, D, 3)
            a_tr = np.stack([q for _, _, q in self._trail])  # (T, A, 3)
            for k in range(d_tr.shape[1]):
                overlay.add_polyline(scn, d_tr[:, k], DRONE_TRAIL_RGBA)
            for j in range(a_tr.shape[1]):
                overlay.add_polyline(scn, a_tr[:, j] + [0.0, 0.0, 0.3], ANIMAL_TRAIL_RGBA)
        for j, centre in enumerate(self.data.site_xpos[self.ids.animal_center_site]):
            depth = max(float((centre - eye) @ fwd), 1e-3)
            r = max(float(self.animal_radius[j]), 0.5 * self.marker_px * depth * m_per_px)
            scale[("animal", j)] = r / max(float(self.animal_radius[j]), 1e-6)
            if scale[("animal", j)] > 1.3:
                rgba = RESPONSE_RGBA[int(np.clip(snap["response"][j], 0, 2))].copy()
                rgba[3] = 0.55
                overlay.add_geom(scn, mujoco.mjtGeom.mjGEOM_SPHERE, [r, r, r], centre, eye3, rgba)
        for k, (p, q) in enumerate(zip(snap["drone_pos"], snap["drone_quat"], strict=True)):
            p = np.asarray(p, np.float64)
            depth = max(float((p - eye) @ fwd), 1e-3)
            r0 = float(self.drone_radius[k])
            r = max(r0, 0.5 * self.marker_px * depth * m_per_px)
            scale[("drone", k)] = s = r / max(r0, 1e-6)
            ground = np.array([p[0], p[1], float(snap.get("drone_ground", np.zeros(len(snap["drone_pos"])))[k])])
            overlay.add_line(scn, p, ground, (1.0, 1.0, 1.0, 0.55), 1.5)  # altitude
            overlay.add_geom(scn, mujoco.mjtGeom.mjGEOM_CYLINDER, [r, r, 0.02], ground + [0.0, 0.0, 0.05], eye3,
                       (0.0, 0.0, 0.0, 0.35))  # shadow
            if snap["target_visible"][k]:
                a = self.data.site_xpos[self.ids.animal_center_site[int(snap["target"][k])]]
                overlay.add_line(scn, p, a, (0.3, 1.0, 0.4, 0.7), 1.5)  # sight line
            if s > 1.5:
                overlay.add_airframe(scn, p, np.asarray(q, np.float64), r)
        return scale

    def _annotate(self, frame: np.ndarray, snap: dict, marks, scale: dict | None = None) -> np.ndarray:
        """The 2-D overlay (``wildsim.view.overlay``): marker labels in the chase view, the drone-camera panel's
        boxes, the text block, the inset map and the panel labels."""
        w, h, sp = self.width, self.height, self.sprites
        n_d = len(snap["drone_pos"])
        scale = scale or {}
        uv, front = marks  # labels in the chase view, beside the markers
        rad = max(4, h // 40)
        left = frame[:, :w]
        for i, ((u, v), ok) in enumerate(zip(uv, front, strict=True)):
            if not ok or not (-4 * rad <= u < w + rad and -rad <= v < h + rad):
                continue
            is_drone = i < n_d
            col = (255, 255, 255, 230) if is_drone else (255, 255, 0, 220)
            s = scale.get(("drone", i) if is_drone else ("animal", i - n_d), 1.0)
            name = f"drone{i}" if is_drone else f"animal{i - n_d}"
            r = int(round(0.5 * self.marker_px)) + 2
            ui, vi = int(round(u)), int(round(v))
            label = sp.text(f"{name} x{s:.0f}" if s > 1.5 else name, col, box=100, small=True)
            lx = ui - r - label.shape[1] if is_drone and i % 2 else ui + r  # odd drones: on the left
            sp.blit(left, label, lx, vi - label.shape[0] // 2)
        cam = int(self.ids.camera[self.drone])
        focal = (self.height / 2.0) / np.tan(np.radians(float(self.model.cam_fovy[cam])) / 2.0)
        uv, depth = self.project_drone_camera(self.data.site_xpos[self.ids.animal_center_site])
        overlay.draw_boxes(frame[:, w:], snap, self.drone, uv, depth, focal, self.animal_radius, sp)
        sprites = [sp.text(t, c, box=None) for t, c in overlay.text_block(snap, self.speed)]
        bw, bh = min(max(x.shape[1] for x in sprites), w), min(sp.line_h * len(sprites) + 6, h)
        region = frame[:bh, :bw]
        region[:] = (region.astype(np.uint16) * (255 - 140) // 255).astype(np.uint8)  # dark translucent box
        for i, x in enumerate(sprites):
            sp.blit(frame, x, 0, 2 + i * sp.line_h)
        if "camera_axes" in snap:  # the top-down inset, top right of the chase view
            dp, ap = np.asarray(snap["drone_pos"], float), np.asarray(snap["animal_pos"], float)
            centre = ap[int(snap["target"][self.drone])]
            ring = float(snap.get("standoff_m", np.zeros(len(dp)))[self.drone])
            need = 1.15 * max(float(np.hypot(*(dp[self.drone, :2] - centre[:2]))), ring, 40.0)
            self._inset_half = overlay.inset_extent(need, self._inset_half)
            inset = overlay.inset_map(snap, self.drone, self.inset_size, self._inset_half, self._trail, sp)
            sp.blit(frame, inset, w - self.inset_size - 2, 2)
        if self.closeup is not None:
            sp.blit(frame, sp.text(f"drone{self.drone} close-up", box=None), 0, h - self.closeup.height)
        for x0, t in ((0, "chase"), (w, f"drone{self.drone} camera")):  # panel labels, bottom right of each
            label = sp.text(t)
            sp.blit(frame, label, x0 + w - label.shape[1], h - label.shape[0])
        return frame

    def frames(self, snaps: Iterable[dict]) -> Iterator[np.ndarray]:
        """Render snapshots lazily (pass to :func:`write_video` to stream without holding all frames)."""
        for s in snaps:
            yield self.render(s)


# ------------------------------------------------------------------------------------------------
# Video.


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 30, preset: str | None = "veryfast"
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
    with files.replacing(path) as tmp, mediapy.VideoWriter(tmp, shape=first.shape[:2], fps=fps,
                                                             ffmpeg_args=args) as writer:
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
