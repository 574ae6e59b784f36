"""What a drone sees, as a pipeline of stages chosen once per simulator: the camera's field of view and range
(always), then one line-of-sight stage (none: the paper's geometry alone; one ray to the animal's ground point; or
K rays to points on its body, giving a visible fraction), then optionally a detector that can miss what the camera
sees (``perception``). Each stage reads and writes one ``Sight``; ``stages(...)`` builds the list a config asks for,
and a new sensor is one stage class plus its place in that list.

Shapes: ``n`` envs of the batch being sensed, ``D`` drones, ``A`` animals, ``K`` rays per pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wildsim.sensing import perception
from wildsim.sensing.line_of_sight import LineOfSight, View, body_points


@dataclass
class Sight:
    """One batch's sensing, filled stage by stage.

    Inputs: ``ids`` (n,) envs (or all), ``pos`` (n, D, 3) and ``vel`` (n, D, 3) the cameras, ``apos`` (n, A, 3) and
    ``avel`` (n, A, 3) the animals (world frame, m, m/s), ``half_hfov``/``half_vfov`` (n, D, A) rad, ``keys`` and
    ``step`` (n,) the episodes' keys and step counters (the detector's draws).
    Results: ``view`` (the truth: distance, angles, in field of view and range), ``visible`` (n, D, A) the camera sees
    the animal, ``fraction`` (n, D, A) of it seen (None: 0/1), and what the observation reports, ``seen_view`` and
    ``seen`` (the truth, or the detector's), with ``p`` (n, D, A) the detection probability (None: no detector).
    """

    ids: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    apos: np.ndarray
    avel: np.ndarray
    half_hfov: np.ndarray
    half_vfov: np.ndarray
    keys: np.ndarray
    step: np.ndarray
    view: View
    visible: np.ndarray = field(init=False)
    fraction: np.ndarray | None = None
    seen_view: View | None = None
    seen: np.ndarray | None = None
    p: np.ndarray | None = None

    def __post_init__(self):
        self.visible = self.view.in_fov


@dataclass(frozen=True)
class OneRay:
    """The paper's camera with occlusion: one MuJoCo ray from each camera to each animal in view."""

    los: LineOfSight

    def __call__(self, s: Sight) -> None:
        s.visible = self.los.clear(s.ids, s.pos, s.apos, s.visible)


@dataclass(frozen=True)
class BodyPoints:
    """K rays to points on each animal's silhouette (``body_points``): the visible fraction, and the animal seen
    where more than ``min_fraction`` of it is."""

    los: LineOfSight
    height: float  # m, the silhouette's centre above the animal's ground point
    radius: float  # m, the silhouette's radius
    min_fraction: float

    def __call__(self, s: Sight) -> None:
        centre = s.apos + np.array([0.0, 0.0, self.height])  # (n, A, 3) the silhouettes' centres, m
        pts = body_points(s.pos, centre, self.radius, self.los.points)  # (n, D, A, K, 3)
        s.fraction = self.los.reaching(s.ids, s.pos, pts, s.visible, s.apos).mean(axis=-1)  # (n, D, A)
        s.visible = s.fraction > self.min_fraction


@dataclass(frozen=True)
class Detector:
    """A detector that can miss an animal the camera sees (``perception.observe``): the observation reports its
    detections, with noisy distances and angles."""

    cfg: object  # a PerceptionConfig
    size_m: np.ndarray  # (A,) the animals' lengths, m

    def __call__(self, s: Sight) -> None:
        frac = s.visible.astype(float) if s.fraction is None else s.fraction
        s.seen, s.p, s.seen_view = perception.observe(self.cfg, s.view, s.visible, frac, s.pos, s.vel, s.apos, s.avel,
                                                      s.half_hfov, s.half_vfov, self.size_m, s.keys, s.step)


def stages(los: LineOfSight | None, partial: bool, silhouette: tuple[float, float], min_fraction: float,
           detector: Detector | None) -> tuple:
    """The stages after the field of view, in order: the line of sight (``BodyPoints`` when ``partial``, ``OneRay``
    with rays, none without), then the detector if any."""
    out: list = []
    if los is not None:
        out.append(BodyPoints(los, *silhouette, min_fraction) if partial else OneRay(los))
    if detector is not None:
        out.append(detector)
    return tuple(out)


def sense(sight: Sight, pipeline: tuple) -> Sight:
    """Run the stages on ``sight`` (its view already computed); what the observation reports is the truth unless a
    stage (a detector) reported otherwise."""
    for stage in pipeline:
        stage(sight)
    if sight.seen is None:
        sight.seen_view, sight.seen = sight.view, sight.visible
    return sight
