"""The flight interface: the part of a ``Simulator`` step that moves the drones and says where their cameras look.

Two fidelities implement it, both constructed as ``Flight(cfg, n_envs, pitch, z_min, z_max, yaw_rate)``:
``wildsim.flight.kinematics.KinematicFlight`` (the paper's holonomic drone) and
``wildsim.flight.dynamics.DynamicFlight``
(MuJoCo quadrotors under a velocity controller). ``make_flight`` picks one from ``cfg.fidelity`` once, at
construction; the step never branches on the fidelity again.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wildsim.config import EnvConfig


@dataclass
class DroneState:
    """Every drone's state between steps (E envs, D drones, A animals)."""

    pos: np.ndarray  # (E, D, 3) m, world frame (the camera sits at the drone origin)
    yaw: np.ndarray  # (E, D) rad, camera yaw
    speed: np.ndarray  # (E, D) m/s, commanded speed of the last step (0 when hovering)
    u: np.ndarray  # (E, D, 3) unit commanded direction of the last step (0 when hovering), world frame
    vel: np.ndarray  # (E, D, 3) m/s, ground velocity at the end of the last step (kinematic: including wind)
    theta: np.ndarray  # (E, D) rad, last camera yaw command
    lost: np.ndarray  # (E, D) int, consecutive steps without the target
    seen: np.ndarray  # (E, D, A, 3) last-seen (distance / range, v_norm, h_norm)
    since: np.ndarray  # (E, D, A) time since seen in [0, 1]

    @classmethod
    def zeros(cls, n_envs: int, n_drones: int, n_animals: int) -> DroneState:
        e, d, a = n_envs, n_drones, n_animals
        return cls(pos=np.zeros((e, d, 3)), yaw=np.zeros((e, d)), speed=np.zeros((e, d)), u=np.zeros((e, d, 3)),
                   vel=np.zeros((e, d, 3)), theta=np.zeros((e, d)), lost=np.zeros((e, d), np.int64),
                   seen=np.zeros((e, d, a, 3)), since=np.ones((e, d, a)))


class Flight(Protocol):
    """How the drones of ``n_envs`` envs fly (E envs, D drones; ``ids`` selects n of the envs, None all).

    Constructor (the same for every fidelity): ``cfg`` the validated config, ``n_envs``, ``pitch`` the nominal
    camera pitch (rad), ``z_min``, ``z_max`` (E, D) altitude limits above the ground (m) and ``yaw_rate`` (E, D)
    the camera yaw smoothing gain, each at full shape (hot path: same-shape operands).
    """

    still_speed: float  # m/s: drones slower than this count as hovering in the disturbance's heading term

    def __init__(self, cfg: EnvConfig, n_envs: int, pitch: float, z_min: np.ndarray, z_max: np.ndarray,
                 yaw_rate: np.ndarray) -> None: ...

    def reset(self, ids: np.ndarray, pos: np.ndarray, yaw: np.ndarray) -> None:
        """Start envs ``ids`` with drones at rest at ``pos`` (n, D, 3) world frame m, camera yaw (n, D) rad."""

    def move(self, dr: DroneState, u: np.ndarray, speed: np.ndarray, theta: np.ndarray, wind: np.ndarray) -> dict:
        """Advance one env step from the decoded action: world unit directions ``u`` (E, D, 3), speeds (E, D) m/s,
        camera yaw commands (E, D) rad, and the wind (E, 3) m/s world frame. Writes ``dr.pos``, ``dr.vel`` and
        ``dr.yaw``; returns the step's flags: (E, D) ``command_saturated`` and ``thrust_saturated``, (E,)
        ``physics_failure``, and the (E, D, 3) ``velocity_command`` it flew."""

    def frames(self, ids: np.ndarray | None, dr: DroneState) -> tuple[np.ndarray, np.ndarray]:
        """(n, D, 3, 3) camera axes used for sensing (rows: view, left, up; world frame) and (n, D, 3, 3) the
        frame the next action's direction is read in."""

    def quat(self, dr: DroneState) -> np.ndarray:
        """(E, D, 4) airframe orientations (w, x, y, z), for rendering."""

    def gimbal(self, dr: DroneState) -> np.ndarray:
        """(E, D) gimbal yaw relative to the airframe, rad."""

    def yaw_reference(self, dr: DroneState) -> np.ndarray:
        """(E, D) rad: where the camera is commanded to look."""

    def get_state(self) -> dict:
        """A copy of the flight's own state (beyond ``DroneState``) for snapshots."""

    def set_state(self, state: dict) -> None:
        """Restore a ``get_state`` copy."""


FLIGHTS = {"kinematic": "wildsim.flight.kinematics:KinematicFlight", "dynamic": "wildsim.flight.dynamics:DynamicFlight"}
"""``cfg.fidelity`` -> the flight class implementing it (imported on first use: the dynamic one loads MuJoCo's
batch stepping)."""


def make_flight(cfg: EnvConfig, n_envs: int, pitch: float, z_min: np.ndarray, z_max: np.ndarray,
                yaw_rate: np.ndarray) -> Flight:
    """The flight of ``cfg.fidelity`` (arguments: ``Flight``)."""
    module, name = FLIGHTS[cfg.fidelity].split(":")
    flight_class = getattr(importlib.import_module(module), name)
    return flight_class(cfg, n_envs, pitch, z_min, z_max, yaw_rate)
