"""Camera frames and angles, as pure functions over batched arrays.

The paper's camera frame (used for actions and observations):

* ``x``: the view direction, pitched down by the gimbal pitch, turned by the camera yaw;
* ``y = unit(z_world x x)``: to the left;
* ``z = x cross y``: up and forward.

MuJoCo's camera frame (``cam_xmat`` columns) is x right, y up, looking along -z, so
``x_paper = -z_mj``, ``y_paper = -x_mj`` and ``z_paper = y_mj``. ``tests/test_scene.py`` holds the
numpy frame equal to MuJoCo's for the composed scene.
"""

from __future__ import annotations

import functools

import numpy as np


def camera_axes(yaw: np.ndarray, pitch: float) -> np.ndarray:
    """Paper camera axes as rows.

    Args:
      yaw: (...) rad, camera heading about world z (0 looks along +x).
      pitch: rad, downward tilt of the view direction (positive looks down).

    Returns:
      (..., 3, 3) world frame: ``[..., 0, :]`` is x (view), ``[..., 1, :]`` y (left), ``[..., 2, :]`` z.
    """
    yaw = np.asarray(yaw, dtype=np.float64)
    a, b, c = _yaw_basis(float(pitch))
    return np.cos(yaw)[..., None, None] * a + np.sin(yaw)[..., None, None] * b + c


@functools.lru_cache(maxsize=8)
def _yaw_basis(pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant (3, 3) matrices with ``camera_axes = cos(yaw) a + sin(yaw) b + c`` at this pitch (read-only)."""
    cp, sp = np.cos(pitch), np.sin(pitch)
    a = np.array([[cp, 0.0, 0.0], [0.0, 1.0, 0.0], [sp, 0.0, 0.0]])
    b = np.array([[0.0, cp, 0.0], [-1.0, 0.0, 0.0], [0.0, sp, 0.0]])
    c = np.array([[0.0, 0.0, -sp], [0.0, 0.0, 0.0], [0.0, 0.0, cp]])
    for m in (a, b, c):
        m.flags.writeable = False
    return a, b, c


def view_direction(yaw: np.ndarray, pitch: float) -> np.ndarray:
    """The camera's view direction (x axis of ``camera_axes``), (...) -> (..., 3) world frame."""
    yaw = np.asarray(yaw, dtype=np.float64)
    cp = np.cos(pitch)
    return np.stack([cp * np.cos(yaw), cp * np.sin(yaw), np.full(yaw.shape, -np.sin(pitch))], -1)


def yaw_quat(yaw: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) of rotations by ``yaw`` (...) rad about world z."""
    h = np.asarray(yaw, dtype=np.float64) / 2.0
    z = np.zeros_like(h)
    return np.stack([np.cos(h), z, z, np.sin(h)], -1)


def paper_axes_from_mujoco(cam_xmat: np.ndarray) -> np.ndarray:
    """Paper camera axes (rows) from MuJoCo's ``cam_xmat``, (..., 9) or (..., 3, 3) -> (..., 3, 3)."""
    m = np.asarray(cam_xmat, dtype=np.float64)
    if m.shape[-1] == 9:
        m = m.reshape(m.shape[:-1] + (3, 3))
    return np.stack([-m[..., :, 2], -m[..., :, 0], m[..., :, 1]], axis=-2)


def norm(x: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis (einsum is the cheapest short-axis reduction in numpy here)."""
    return np.sqrt(np.einsum("...i,...i->...", x, x))


def mean1(x: np.ndarray) -> np.ndarray:
    """Mean over axis 1 as float64, without ``np.mean``'s per-call overhead (hot path)."""
    if x.shape[1] == 1:  # one drone or one animal: the mean is the only entry
        return x[:, 0].astype(np.float64, copy=False)
    return np.add.reduce(x, axis=1) * (1.0 / x.shape[1])
