"""A camera that can miss animals: detection probability, missed detections and noisy detections.

The paper's camera sees an animal whenever it is in the field of view and range and a line of sight reaches it
(``wildsim.sensing.line_of_sight``). With ``perception.enabled`` the observation instead reports what a detector on the
drone's image would: each step, an animal that the camera sees is *detected* with probability

    p = p_max * p_size * p_visible * p_blur

    f        = (image_width_px / 2) / tan(hfov / 2)              focal length in pixels
    size_px  = size_m * f / d                                     the animal's length in the image, d its distance
    p_size   = 1 / (1 + exp(-(size_px - size_px50) / size_px_scale))
    p_visible = visible_fraction ** visible_exponent              the share of its body points a ray reaches
    blur_px  = f * omega * exposure_s                             omega = |v_rel x u| / d: the angular speed of the
                                                                  animal across the image, v_rel its velocity
                                                                  relative to the drone, u the unit line of sight
    p_blur   = 1 / (1 + (blur_px / (blur_ratio50 * size_px)) ** 2)

so a small, distant, half-hidden or blurred animal is found less often. A missed detection makes the observation
report the animal "not visible" (its distance, angles and velocity zeroed, its last-seen memory kept). A detection
carries noise: the distance is multiplied by ``1 + distance_noise * n1`` and the camera angles get
``angle_noise_deg * n2``, ``n3`` (standard normals; the angles are clipped to the field of view). The simulator
still knows the truth: the reward, the termination and every metric use the geometric visibility, so a run with
perception scores the same task, only seen through a worse sensor.

The draws are a counter-based stream of their own (``wildsim.core.rng``, the episode key salted with ``SALT``), so
switching perception on leaves every other random number of the episode where it was, and a batch of envs sees
exactly what each env would see alone.
"""

from __future__ import annotations

import numpy as np

from wildsim.core import rng
from wildsim.sensing.line_of_sight import View

SALT = np.uint64(0x5045524345505431)  # "PERCEPT1": the perception stream's key offset
SLOTS = 5  # uniforms per drone-animal pair and step: the coin, then two Box-Muller pairs for the three noise normals


def focal_px(image_width_px: float, half_hfov: np.ndarray) -> np.ndarray:
    """The camera's focal length in pixels, (image width / 2) / tan(half horizontal FOV)."""
    return 0.5 * image_width_px / np.tan(half_hfov)


def size_px(size_m: np.ndarray, dist: np.ndarray, f_px: np.ndarray) -> np.ndarray:
    """The animal's length in the image, pixels (pinhole camera, the animal across the line of sight)."""
    return size_m * f_px / np.maximum(dist, 1e-9)


def blur_px(rel_vel: np.ndarray, line: np.ndarray, f_px: np.ndarray, exposure_s: float) -> np.ndarray:
    """Motion blur in pixels: the image speed of the animal over one exposure.

    Args:
      rel_vel: (..., 3) animal velocity minus drone velocity, m/s. line: (..., 3) animal minus camera, m.
      f_px: (...) focal length, pixels. exposure_s: the exposure time, s.
    """
    d2 = np.maximum(np.einsum("...i,...i->...", line, line), 1e-18)
    omega = np.linalg.norm(np.cross(rel_vel, line), axis=-1) / d2  # |v x u| / d = |v x r| / d^2, rad/s
    return f_px * omega * exposure_s


def detection_probability(size: np.ndarray, visible_fraction: np.ndarray, blur: np.ndarray, p_max: float,
                          size_px50: float, size_px_scale: float, visible_exponent: float,
                          blur_ratio50: float) -> np.ndarray:
    """The module formula's ``p`` from the animal's size in pixels, its visible fraction in [0, 1] and its blur in
    pixels (arrays of one shape)."""
    p_size = 1.0 / (1.0 + np.exp(-(size - size_px50) / size_px_scale))
    p_visible = np.clip(visible_fraction, 0.0, 1.0) ** visible_exponent
    p_blur = 1.0 / (1.0 + (blur / (blur_ratio50 * np.maximum(size, 1e-9))) ** 2)
    return p_max * p_size * p_visible * p_blur


def draws(keys: np.ndarray, step: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(n, D, A, SLOTS) uniforms in (0, 1) of this step for the drone-animal pairs of n envs: the perception
    stream (``keys`` salted), block ``step``."""
    d, a = shape
    with np.errstate(over="ignore"):
        u = rng.uniform(keys + SALT, step, d * a * SLOTS)
    return u.reshape(len(keys), d, a, SLOTS)


def detect(seen: np.ndarray, p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Detections: seen by the camera and the step's coin ``u[..., 0]`` below ``p``."""
    return seen & (u[..., 0] < p)


def noisy(dist: np.ndarray, v_angle: np.ndarray, h_angle: np.ndarray, u: np.ndarray, half_vfov: np.ndarray,
          half_hfov: np.ndarray, distance_noise: float, angle_noise_deg: float):
    """A detection's distance (m) and camera angles (rad) with the model's noise (``u``: the step's uniforms):
    distance x (1 + distance_noise n1), kept >= 0; angles + angle_noise_deg n2, n3, clipped to the half-FOVs (a
    detection lies in the image)."""
    n1 = rng.normal_from_uniform(u[..., 1], u[..., 2])
    n2 = np.sqrt(-2.0 * np.log(u[..., 1])) * np.sin(2.0 * np.pi * u[..., 2])  # Box-Muller's second normal
    n3 = rng.normal_from_uniform(u[..., 3], u[..., 4])
    sigma = np.radians(angle_noise_deg)
    return (np.maximum(dist * (1.0 + distance_noise * n1), 0.0),
            np.clip(v_angle + sigma * n2, -half_vfov, half_vfov),
            np.clip(h_angle + sigma * n3, -half_hfov, half_hfov))


def observe(cfg, vw: View, seen: np.ndarray, fraction: np.ndarray, cam_pos: np.ndarray, drone_vel: np.ndarray,
            animal_pos: np.ndarray, animal_vel: np.ndarray, half_hfov: np.ndarray, half_vfov: np.ndarray,
            size_m: np.ndarray, keys: np.ndarray, step: np.ndarray) -> tuple[np.ndarray, np.ndarray, View]:
    """One step of the detector for n envs.

    Args:
      cfg: the ``PerceptionConfig``. vw: the camera's (n, D, A) view. seen: (n, D, A) the camera sees the animal
        (field of view, range, line of sight). fraction: (n, D, A) its visible fraction in [0, 1].
      cam_pos, drone_vel: (n, D, 3) m, m/s. animal_pos, animal_vel: (n, A, 3) m, m/s, world frame.
      half_hfov, half_vfov: (n, D, A) rad. size_m: (A,) or (n, D, A) the animals' lengths, m.
      keys, step: (n,) the envs' episode keys and step counters (the draws).

    Returns:
      detected (n, D, A) bool, the detection probability p (n, D, A), and the view the observation reports: the
      noisy distance and angles (only detections are read from it).
    """
    f = focal_px(cfg.image_width_px, half_hfov)
    line = animal_pos[:, None, :, :] - cam_pos[:, :, None, :]  # (n, D, A, 3)
    rel = animal_vel[:, None, :, :] - drone_vel[:, :, None, :]
    size = size_px(size_m, vw.dist, f)
    p = detection_probability(size, fraction, blur_px(rel, line, f, cfg.exposure_s), cfg.p_max, cfg.size_px50,
                              cfg.size_px_scale, cfg.visible_exponent, cfg.blur_ratio50)
    u = draws(keys, step, p.shape[1:])
    detected = detect(seen, p, u)
    dist, v, h = noisy(vw.dist, vw.v_angle, vw.h_angle, u, half_vfov, half_hfov, cfg.distance_noise,
                       cfg.angle_noise_deg)
    return detected, p, View(vw.cam, dist, v, h, vw.in_fov)


def body_length(model, body: int, group: int) -> float:
    """The longest horizontal extent (x or y, body frame), m, of the geoms of group ``group`` on body ``body`` of a
    compiled MuJoCo ``model``: the animal's length for ``size_m = None`` (the mammal: 0.86 m, nose to tail tip;
    the bird: 0.68 m, its wingspan)."""
    import mujoco

    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    for g in np.flatnonzero((model.geom_bodyid == body) & (model.geom_group == group)):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        box = model.geom_aabb[g]  # centre (3) and half sizes (3) in the geom's frame
        local = box[:3] + signs * box[3:]
        corners.append(model.geom_pos[g] + local @ rot.reshape(3, 3).T)
    if not corners:
        raise ValueError(f"body {body}: no geoms of group {group} to measure")
    pts = np.concatenate(corners)
    return float(max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1])))
