"""Each drone's observation vector: its layout (``ObsLayout``, named slices) and the pure functions that write it.

The observation is assembled in float64 (``write_constant``, ``write_changing``) and cast to the float32 buffer
learners read once per pass (``wildsim.sim.simulator.Simulator``).
"""

from __future__ import annotations

import numpy as np

from wildsim.config import ObservationConfig
from wildsim.core.geometry import norm
from wildsim.sensing.line_of_sight import View

DRONE_FEATURES = ("view_x", "view_y", "view_z", "altitude", "alpha", "range", "hfov", "vfov")
OTHER_FEATURES = ("rel_x", "rel_y", "rel_z", "rel_norm")
ANIMAL_FEATURES = ("visible", "distance", "v_angle", "h_angle", "vel_x", "vel_y", "vel_z", "seen_distance",
                   "seen_v_angle", "seen_h_angle", "since_seen", "is_target")

UNSEEN = (1.0, 0.0, 0.0)  # the last-seen memory of an animal not seen yet: (distance / range, v_norm, h_norm)


def _span(features: tuple[str, ...], first: str, last: str) -> slice:
    """The slice of ``features`` from ``first`` to ``last``, both included."""
    return slice(features.index(first), features.index(last) + 1)


class ObsLayout:
    """Named indices of one drone's observation vector: ``8 + 4 (D - 1) + 12 A`` entries (D drones, A animals).

    ============================  ==================  ==============================================================
    index                         name                meaning (unit, frame)
    ============================  ==================  ==============================================================
    0, 1, 2                       view_x, _y, _z      camera view direction, unit vector, world frame
    3                             altitude            (height above the ground) / z_max, m / m
    4                             alpha               the episode's trade-off weight ``reward.alpha`` (constant in
                                                      an episode; drawn per episode for a distribution)
    5                             range               view range / largest view range in the fleet (constant)
    6                             hfov                horizontal field of view / 180 deg (constant)
    7                             vfov                vertical field of view / 180 deg (constant)
    8 + 4 k + (0, 1, 2)           rel_x, _y, _z       other drone k (others in index order) minus this drone, in
                                                      this drone's camera axes (x view, y left, z up),
                                                      / ``observation.other_drone_scale`` (60 m)
    8 + 4 k + 3                   rel_norm            norm of that vector (same scale)
    o + 12 j + 0                  visible             visible fraction of animal j this step, in [0, 1]: 0/1 with
                                                      the paper's one ray (``cfg.visibility``); 0 when the
                                                      perception model misses it; o = 8 + 4 (D - 1)
    o + 12 j + 1                  distance            distance / view range, m / m (1 if not visible)
    o + 12 j + 2                  v_angle             vertical angle in the camera / (vfov / 2), rad / rad (0 if not)
    o + 12 j + 3                  h_angle             horizontal angle in the camera / (hfov / 2) (0 if not visible)
    o + 12 j + (4, 5, 6)          vel_x, _y, _z       animal velocity in camera axes / ``observation.
                                                      animal_speed_scale`` (12 m/s), 0 if not visible
    o + 12 j + 7                  seen_distance       distance when last seen / view range (starts 1)
    o + 12 j + (8, 9)             seen_v/h_angle      v_angle, h_angle when last seen, normalised as above (start 0)
    o + 12 j + 10                 since_seen          time since seen: +1 / ``observation.memory_steps`` (50) per
                                                      step, 0 when visible, capped at 1 (starts 1)
    o + 12 j + 11                 is_target           1 if animal j is this drone's target (constant)
    ============================  ==================  ==============================================================

    Named slices of the whole vector: ``drone``, ``others``, ``animals``; inside the drone block ``view``
    (``VIEW``) and the index ``ALTITUDE``; inside one animal's block (``ANIMAL_FEATURES``) the indices and slices
    ``VISIBLE``, ``DISTANCE``, ``V_ANGLE``, ``H_ANGLE``, ``VEL``, ``SEEN``, ``SINCE``, ``IS_TARGET``.
    ``index(name, animal=j | other=k)`` gives any single index.
    """

    VIEW = _span(DRONE_FEATURES, "view_x", "view_z")
    ALTITUDE = DRONE_FEATURES.index("altitude")
    VISIBLE = ANIMAL_FEATURES.index("visible")
    DISTANCE = ANIMAL_FEATURES.index("distance")
    V_ANGLE = ANIMAL_FEATURES.index("v_angle")
    H_ANGLE = ANIMAL_FEATURES.index("h_angle")
    VEL = _span(ANIMAL_FEATURES, "vel_x", "vel_z")
    SEEN = _span(ANIMAL_FEATURES, "seen_distance", "seen_h_angle")
    SINCE = ANIMAL_FEATURES.index("since_seen")
    IS_TARGET = ANIMAL_FEATURES.index("is_target")

    def __init__(self, n_drones: int, n_animals: int):
        self.n_drones, self.n_animals = n_drones, n_animals
        self.drone = slice(0, len(DRONE_FEATURES))
        o0 = len(DRONE_FEATURES)
        self.others = slice(o0, o0 + len(OTHER_FEATURES) * (n_drones - 1))
        a0 = self.others.stop
        self.animals = slice(a0, a0 + len(ANIMAL_FEATURES) * n_animals)
        self.size = self.animals.stop

    def index(self, feature: str, animal: int | None = None, other: int | None = None) -> int:
        """Index of a named feature; ``animal=j`` for animal blocks, ``other=k`` (0-based among others)."""
        if animal is not None:
            return self.animals.start + animal * len(ANIMAL_FEATURES) + ANIMAL_FEATURES.index(feature)
        if other is not None:
            return self.others.start + other * len(OTHER_FEATURES) + OTHER_FEATURES.index(feature)
        return DRONE_FEATURES.index(feature)

    def animal_blocks(self, obs: np.ndarray) -> np.ndarray:
        """(n, D, A, 12) the animal blocks of observations ``obs`` (n, D, obs): a view (the slice is contiguous)."""
        return obs[..., self.animals].reshape(obs.shape[:2] + (self.n_animals, len(ANIMAL_FEATURES)))


def write_constant(obs: np.ndarray, lay: ObsLayout, alpha: float | np.ndarray, view_range: np.ndarray,
                   half_hfov: np.ndarray, half_vfov: np.ndarray, target: np.ndarray) -> None:
    """Write the features that never change during an episode into ``obs`` (E, D, obs).

    Args: alpha the reward weight, one or (E,) per episode; view_range (D,) m; half_hfov, half_vfov (D,) rad;
    target (D,) animal index.
    """
    obs[..., lay.index("alpha")] = np.asarray(alpha)[..., None]
    obs[..., lay.index("range")] = view_range / view_range.max()
    obs[..., lay.index("hfov")] = np.degrees(2 * half_hfov) / 180.0
    obs[..., lay.index("vfov")] = np.degrees(2 * half_vfov) / 180.0
    blocks = lay.animal_blocks(obs)
    blocks[..., lay.IS_TARGET] = target[:, None] == np.arange(lay.n_animals)
    obs[..., lay.animals] = blocks.reshape(obs.shape[:2] + (-1,))


def remember(vw: View, vis: np.ndarray, half_hfov: np.ndarray, half_vfov: np.ndarray, view_range: np.ndarray,
             seen: np.ndarray, since: np.ndarray, memory_steps: int):
    """Normalised view and updated memory of n envs.

    Args:
      vw: the (n, D, A) view. vis: (n, D, A) visible. half_hfov, half_vfov, view_range: (n, D, A) rad, rad, m.
      seen: (n, D, A, 3) last-seen (distance / range, v_norm, h_norm). since: (n, D, A) time since seen.

    Returns:
      dnorm, v_norm, h_norm (n, D, A) this step's distance / range and angles / half-FOV; the new ``seen`` and
      ``since``.
    """
    v_norm = vw.v_angle / half_vfov
    h_norm = vw.h_angle / half_hfov
    dnorm = vw.dist / view_range
    seen = np.where(vis[..., None], np.stack([dnorm, v_norm, h_norm], -1), seen)
    since = np.where(vis, 0.0, np.minimum(since + 1.0 / memory_steps, 1.0))
    return dnorm, v_norm, h_norm, seen, since


def write_changing(out: np.ndarray, lay: ObsLayout, pos: np.ndarray, axes: np.ndarray, avel: np.ndarray,
                   vis: np.ndarray, dnorm: np.ndarray, v_norm: np.ndarray, h_norm: np.ndarray, seen: np.ndarray,
                   since: np.ndarray, z_max: np.ndarray, scales: ObservationConfig, ground_z: np.ndarray | None = None,
                   fraction: np.ndarray | None = None) -> None:
    """Write the changing features of observation rows ``out`` (n, D, obs) float64.

    Args:
      pos: (n, D, 3) drone positions, world frame, m. axes: (n, D, 3, 3) camera axes (rows), world frame.
      avel: (n, A, 3) animal velocities, world frame, m/s. vis, dnorm, v_norm, h_norm, seen, since: as returned by
        ``remember``. z_max: (n, D) m. scales: the observation config. ground_z: (n, D) the ground's height under
        the drones, m, the altitude is above it (None: the flat ground z = 0).
      fraction: (n, D, A) visible fractions in [0, 1] for the ``visible`` feature (None: ``vis`` as 0/1).
    """
    n, d, a = pos.shape[0], lay.n_drones, lay.n_animals
    out[..., lay.VIEW] = axes[..., 0, :]
    out[..., lay.ALTITUDE] = (pos[..., 2] if ground_z is None else pos[..., 2] - ground_z) / z_max  # above ground
    if d > 1:
        rel = pos[:, None, :, :] - pos[:, :, None, :]  # (n, D, D, 3): [i, k] = pos_k - pos_i, world frame
        rc = np.einsum("nimj,nikj->nikm", axes, rel)  # (n, D, D, 3) in drone i camera axes
        other = ~np.eye(d, dtype=bool)
        rc = rc[:, other].reshape(n, d, d - 1, 3) / scales.other_drone_scale
        blk = np.concatenate([rc, norm(rc)[..., None]], -1)
        out[..., lay.others] = blk.reshape(n, d, -1)
    vcam = np.einsum("ndij,naj->ndai", axes, avel) / scales.animal_speed_scale  # (n, D, A, 3) camera axes
    blk = out[..., lay.animals].reshape(n, d, a, len(ANIMAL_FEATURES))  # a view: the slice is contiguous
    blk[..., lay.VISIBLE] = vis if fraction is None else fraction
    blk[..., lay.DISTANCE] = np.where(vis, dnorm, 1.0)
    blk[..., lay.V_ANGLE] = np.where(vis, v_norm, 0.0)
    blk[..., lay.H_ANGLE] = np.where(vis, h_norm, 0.0)
    blk[..., lay.VEL] = np.where(vis[..., None], vcam, 0.0)
    blk[..., lay.SEEN] = seen
    blk[..., lay.SINCE] = since
