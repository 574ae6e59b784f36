"""Compose the MuJoCo scene: world + N quadrotors + M animals (+ optional box occluders).

Physics and geometry constants live in ``assets/mjcf/*.xml``; this module only attaches the models
with the prefixes of :mod:`wildsim.core.names`, makes root bodies mocap, sets each drone camera's fovy and
resolves the ids code needs (:class:`SceneIds`) by name from the compiled model.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from wildsim import config
from wildsim.core import names
from wildsim.world.terrain import FLAT, HFIELD_BASE, MIN_ELEVATION, NO_VEGETATION, Ground, Vegetation, vegetation_mesh

# The checkout's top-level assets/mjcf; installed from a wheel, wildsim/assets/mjcf (pyproject's package-dir).
PACKAGE = Path(__file__).resolve().parent.parent  # wildsim/
ASSETS_DIR = PACKAGE / "assets" / "mjcf"
if not ASSETS_DIR.is_dir():
    ASSETS_DIR = PACKAGE.parent / "assets" / "mjcf"

# Fidelities build_spec knows: mocap drones, or free-flying ones (free joint + rotor thrust, wildsim.flight.dynamics).

# Initial placement, so attached bodies never overlap; the env moves them via mocap_pos.
_DRONE_START = np.array([0.0, 0.0, 20.0])
_ANIMAL_START = np.array([10.0, 0.0, 0.0])
_SPACING_Y = 3.0


@dataclass(frozen=True)
class Occluder:
    """A box in GROUP_OCCLUDER (wall, vegetation block), static in the world.

    ``size`` is the box half-extents (m); ``euler_deg`` the intrinsic xyz Euler angles (deg, MJCF's
    default ``eulerseq``).
    """

    name: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    euler_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _load(filename: str) -> mujoco.MjSpec:
    return mujoco.MjSpec.from_file(str(ASSETS_DIR / filename))


def load_quadrotor(path: str | Path | None = None) -> mujoco.MjSpec:
    """The airframe spec (default ``assets/mjcf/quadrotor.xml``); a clear error for a bad file.

    Raises:
      ValueError: the file is missing, not MJCF, or lacks the body ``names.DRONE_BODY`` with the free
        joint ``names.FREE_JOINT``.
    """
    path = ASSETS_DIR / names.QUADROTOR_XML if path is None else Path(path)
    if not path.is_file():
        raise ValueError(f"quadrotor model {path}: no such file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as e:
        raise ValueError(f"quadrotor model {path}: not a valid MJCF file: {e}") from e
    if spec.body(names.DRONE_BODY) is None:
        raise ValueError(f"quadrotor model {path}: no body named {names.DRONE_BODY!r}")
    if spec.joint(names.FREE_JOINT) is None:
        raise ValueError(f"quadrotor model {path}: body {names.DRONE_BODY!r} needs a free joint named "
                         f"{names.FREE_JOINT!r}")
    return spec


def _check_args(
    drone_vfov_deg: Sequence[float], animal_kinds: Sequence[str], fidelity: str
) -> None:
    if fidelity not in config.FIDELITIES:
        raise ValueError(f"unknown fidelity {fidelity!r}; expected one of {config.FIDELITIES}")
    if len(drone_vfov_deg) == 0:
        raise ValueError("drone_vfov_deg is empty: a scene needs at least one drone")
    for i, fov in enumerate(drone_vfov_deg):
        if not 0.0 < float(fov) < 180.0:
            raise ValueError(f"drone {i}: vertical fov {fov} deg is not in (0, 180)")
    for j, kind in enumerate(animal_kinds):
        if kind not in names.ANIMAL_XML:
            raise ValueError(
                f"animal {j}: unknown kind {kind!r}; expected one of {tuple(names.ANIMAL_XML)}"
            )


def build_spec(
    drone_vfov_deg: Sequence[float],
    animal_kinds: Sequence[str],
    occluders: Sequence[Occluder] = (),
    fidelity: str = "kinematic",
    world_xml: str = names.SCENE_XML,
    quadrotor_xml: str | Path | None = None,
    ground: Ground = FLAT,
    vegetation: Vegetation = NO_VEGETATION,
) -> mujoco.MjSpec:
    """The scene spec: one quadrotor per fov entry, one animal per kind, plus occluder boxes.

    Args:
      drone_vfov_deg: (n_drones,) vertical field of view of each drone's camera, deg.
      animal_kinds: (n_animals,) each ``"mammal"`` or ``"bird"`` (keys of ``names.ANIMAL_XML``).
      occluders: boxes added to the world body in GROUP_OCCLUDER.
      fidelity: ``"kinematic"``: drone and animal root bodies are mocap (the drone's free joint is
        deleted); ``"dynamic"``: drones keep their free joint, actuators and sensors (animals stay mocap).
      world_xml: the world file under ``assets/mjcf`` (``names.FLIGHT_XML``: the dynamic physics world).
      quadrotor_xml: the airframe's MJCF (None: ``assets/mjcf/quadrotor.xml``).
      ground: a ``wildsim.world.terrain.Heightfield`` becomes the ``names.TERRAIN_GEOM`` heightfield (``add_terrain``).
      vegetation: its trees and shrubs become the ``names.VEGETATION_MESHES`` meshes (``add_vegetation``).

    Raises:
      ValueError: empty drone list, bad fov, unknown animal kind or fidelity.
    """
    _check_args(drone_vfov_deg, animal_kinds, fidelity)
    spec = _load(world_xml)
    world = spec.worldbody
    frame = world.add_frame()  # attachment point at the world origin

    for i, fov in enumerate(drone_vfov_deg):
        child = load_quadrotor(quadrotor_xml)
        if fidelity == "kinematic":
            child.delete(child.joint(names.FREE_JOINT))
        prefix = names.drone_prefix(i)
        body = frame.attach_body(child.body(names.DRONE_BODY), prefix)
        body.pos = _DRONE_START + [0.0, _SPACING_Y * i, 0.0]
        body.mocap = fidelity == "kinematic"
        spec.camera(prefix + names.CAMERA).fovy = float(fov)

    for j, kind in enumerate(animal_kinds):
        child = _load(names.ANIMAL_XML[kind])
        body = frame.attach_body(child.body(names.ANIMAL_BODY), names.animal_prefix(j))
        body.pos = _ANIMAL_START + [0.0, _SPACING_Y * j, 0.0]
        body.mocap = True  # animals are mocap in every fidelity

    for occ in occluders:
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.deg2rad(np.asarray(occ.euler_deg, dtype=np.float64)), "xyz")
        world.add_geom(
            name=occ.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=np.asarray(occ.pos, dtype=np.float64),
            size=np.asarray(occ.size, dtype=np.float64),
            quat=quat,
            group=names.GROUP_OCCLUDER,
            rgba=np.array([0.35, 0.3, 0.25, 1.0]),
        )
    if ground.enabled:
        add_terrain(spec, ground)
    if vegetation.n:
        add_vegetation(spec, vegetation)
    return spec


_VEGETATION_TEXELS = ((51, 102, 43), (92, 66, 41))  # foliage, bark: RGB of the vegetation texture's two texels


def add_terrain(spec: mujoco.MjSpec, ground: Ground) -> None:
    """The heightfield ``ground`` (``wildsim.world.terrain.Heightfield``) as MuJoCo's ``hfield`` asset and geom (both
    ``names.TERRAIN_*``), in GROUP_GROUND (line-of-sight rays of a terrain world hit it), on the world's flat floor:
    elevation 0 at z = 0, data normalised by the highest point (MuJoCo's elevation range)."""
    top = max(ground.max_height, MIN_ELEVATION)
    hf = spec.add_hfield(name=names.TERRAIN_HFIELD, nrow=ground.n, ncol=ground.n,
                         size=[ground.size, ground.size, top, HFIELD_BASE])
    hf.userdata = (ground.heights / top).ravel().tolist()
    spec.worldbody.add_geom(name=names.TERRAIN_GEOM, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=names.TERRAIN_HFIELD,
                            group=names.GROUP_GROUND, contype=0, conaffinity=0, material=names.GROUND_MATERIAL)


def add_vegetation(spec: mujoco.MjSpec, vegetation: Vegetation) -> None:
    """Canopies, shrubs and trunks as one mesh (world frame vertices; foliage and bark coloured by a two-texel
    texture), in GROUP_OCCLUDER; no contacts (the drones' collisions with them are tested on the analytic shapes,
    ``Vegetation.inside``)."""
    verts, faces, u = vegetation_mesh(vegetation)
    name = names.VEGETATION_MESH
    tex = spec.add_texture(name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=2, height=1, nchannel=3)
    tex.data = bytes(np.array(_VEGETATION_TEXELS, np.uint8).ravel())
    spec.add_material(name=names.VEGETATION_MATERIAL, textures=["", name])
    mesh = spec.add_mesh(name=name, inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL)
    mesh.uservert = verts.ravel().tolist()
    mesh.userface = faces.ravel().tolist()
    mesh.usertexcoord = np.column_stack([u, np.full(len(u), 0.5)]).ravel().tolist()
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, group=names.GROUP_OCCLUDER,
                            contype=0, conaffinity=0, material=names.VEGETATION_MATERIAL)


def _ids(model: mujoco.MjModel, obj: mujoco.mjtObj, full_names: Sequence[str]) -> np.ndarray:
    out = np.empty(len(full_names), dtype=np.int64)
    for k, name in enumerate(full_names):
        out[k] = mujoco.mj_name2id(model, obj, name)
        if out[k] < 0:
            raise KeyError(f"{obj.name} {name!r} not in the model")
    out.setflags(write=False)
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.int64).copy()
    a.setflags(write=False)
    return a


def _camera_pitch(model: mujoco.MjModel, cam_ids: np.ndarray) -> float:
    """Downward pitch (rad) of the view direction (-z) in the gimbal frame, equal for all drones."""
    pitches = []
    for cam in cam_ids:
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, model.cam_quat[cam])
        view = -mat.reshape(3, 3)[:, 2]
        pitches.append(np.arctan2(-view[2], np.hypot(view[0], view[1])))
    if not np.allclose(pitches, pitches[0], rtol=0.0, atol=1e-12):
        raise ValueError(f"drone cameras have different pitches: {pitches}")
    return float(pitches[0])


@dataclass(frozen=True, eq=False)
class SceneIds:
    """Ids resolved by name from a compiled scene (read-only int64 arrays)."""

    drone_body: np.ndarray  # (n_drones,) model body ids of the airframes
    drone_mocap: np.ndarray  # (n_drones,) rows of data.mocap_pos / mocap_quat
    gimbal_qpos: np.ndarray  # (n_drones,) qpos addresses of the gimbal yaw hinges
    gimbal_dof: np.ndarray  # (n_drones,) dof addresses of the gimbal yaw hinges
    camera: np.ndarray  # (n_drones,) drone camera ids
    drone_center_site: np.ndarray  # (n_drones,)
    animal_body: np.ndarray  # (n_animals,)
    animal_mocap: np.ndarray  # (n_animals,)
    animal_marker_geom: np.ndarray  # (n_animals,) GROUP_VISUAL marker discs
    animal_center_site: np.ndarray  # (n_animals,) visual centres (line-of-sight targets)
    animal_silhouette_site: np.ndarray  # (n_animals,) size: the radius of the visibility points' ring
    animal_kinds: tuple[str, ...]
    overview_camera: int
    camera_pitch: float  # rad, downward tilt of the drone cameras, read from the model

    @property
    def n_drones(self) -> int:
        return len(self.drone_body)

    @property
    def n_animals(self) -> int:
        return len(self.animal_body)

    @classmethod
    def from_model(
        cls, model: mujoco.MjModel, n_drones: int, animal_kinds: Sequence[str]
    ) -> SceneIds:
        o = mujoco.mjtObj
        dp = [names.drone_prefix(i) for i in range(n_drones)]
        ap = [names.animal_prefix(j) for j in range(len(animal_kinds))]
        drone_body = _ids(model, o.mjOBJ_BODY, [p + names.DRONE_BODY for p in dp])
        animal_body = _ids(model, o.mjOBJ_BODY, [p + names.ANIMAL_BODY for p in ap])
        joints = _ids(model, o.mjOBJ_JOINT, [p + names.GIMBAL_JOINT for p in dp])
        camera = _ids(model, o.mjOBJ_CAMERA, [p + names.CAMERA for p in dp])
        drone_mocap = _frozen(model.body_mocapid[drone_body])
        animal_mocap = _frozen(model.body_mocapid[animal_body])
        return cls(
            drone_body=drone_body,
            drone_mocap=drone_mocap,
            gimbal_qpos=_frozen(model.jnt_qposadr[joints]),
            gimbal_dof=_frozen(model.jnt_dofadr[joints]),
            camera=camera,
            drone_center_site=_ids(model, o.mjOBJ_SITE, [p + names.DRONE_CENTER_SITE for p in dp]),
            animal_body=animal_body,
            animal_mocap=animal_mocap,
            animal_marker_geom=_ids(
                model, o.mjOBJ_GEOM, [p + names.ANIMAL_MARKER_GEOM for p in ap]
            ),
            animal_center_site=_ids(
                model, o.mjOBJ_SITE, [p + names.ANIMAL_CENTER_SITE for p in ap]
            ),
            animal_silhouette_site=_ids(
                model, o.mjOBJ_SITE, [p + names.ANIMAL_SILHOUETTE_SITE for p in ap]
            ),
            animal_kinds=tuple(animal_kinds),
            overview_camera=int(_ids(model, o.mjOBJ_CAMERA, [names.OVERVIEW_CAMERA])[0]),
            camera_pitch=_camera_pitch(model, camera),
        )


def compile_scene(
    drone_vfov_deg: Sequence[float],
    animal_kinds: Sequence[str],
    occluders: Sequence[Occluder] = (),
    fidelity: str = "kinematic",
    quadrotor_xml: str | Path | None = None,
    ground: Ground = FLAT,
    vegetation: Vegetation = NO_VEGETATION,
) -> tuple[mujoco.MjModel, SceneIds]:
    """Compile :func:`build_spec` and resolve its ids; see there for the arguments.

    The last few compiled models are kept in this process, keyed by a digest of the arguments and of the MJCF
    files they read (``scene_digest``): a second env of the same scene gets a copy of the model rather than a
    second compile (a forest's vegetation mesh takes MuJoCo about 10 s)."""
    key = scene_digest(drone_vfov_deg, animal_kinds, occluders, fidelity, quadrotor_xml, ground, vegetation)
    if key not in _COMPILED:
        spec = build_spec(drone_vfov_deg, animal_kinds, occluders, fidelity, quadrotor_xml=quadrotor_xml,
                          ground=ground, vegetation=vegetation)
        try:
            _COMPILED[key] = spec.compile()
        except ValueError as e:
            raise ValueError(f"scene: MuJoCo cannot compile the model "
                             f"({quadrotor_xml or names.QUADROTOR_XML}): {e}") from e
        while len(_COMPILED) > _COMPILED_KEPT:
            _COMPILED.popitem(last=False)
    _COMPILED.move_to_end(key)
    model = copy.copy(_COMPILED[key])  # callers may change options of their model; the kept one stays as compiled
    return model, SceneIds.from_model(model, len(drone_vfov_deg), animal_kinds)


_COMPILED: OrderedDict[str, mujoco.MjModel] = OrderedDict()  # scene_digest -> compiled model, least recent first
_COMPILED_KEPT = 4


def scene_digest(drone_vfov_deg: Sequence[float], animal_kinds: Sequence[str], occluders: Sequence[Occluder],
                 fidelity: str, quadrotor_xml: str | Path | None, ground: Ground, vegetation: Vegetation) -> str:
    """SHA-256 of everything ``compile_scene`` compiles: its arguments (arrays by their bytes) and the content of
    every file under ``assets/mjcf`` and of ``quadrotor_xml``."""
    h = hashlib.sha256()

    def put(v) -> None:
        if isinstance(v, np.ndarray):
            h.update(f"{v.dtype}{v.shape}".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        elif dataclasses.is_dataclass(v) and not isinstance(v, type):
            h.update(type(v).__qualname__.encode())
            for f in dataclasses.fields(v):
                put(getattr(v, f.name))
        elif isinstance(v, (list, tuple)):
            h.update(f"seq{len(v)}".encode())
            for x in v:
                put(x)
        elif isinstance(v, Ground):
            h.update(type(v).__qualname__.encode())
            for k in sorted(vars(v)):
                h.update(k.encode())
                put(vars(v)[k])
        else:
            h.update(repr(v).encode())

    put([[float(f) for f in drone_vfov_deg], list(animal_kinds), list(occluders), fidelity, str(quadrotor_xml),
         ground, vegetation])
    files = sorted(ASSETS_DIR.glob("*.xml")) + ([Path(quadrotor_xml)] if quadrotor_xml is not None else [])
    for f in files:
        h.update(str(f).encode())
        h.update(f.read_bytes() if f.is_file() else b"missing")
    return h.hexdigest()


def drone_radius(model: mujoco.MjModel, ids: SceneIds) -> float:
    """m, the radius about the first drone's origin that holds all its GROUP_DRONE geoms (bounding spheres), in
    the model's initial pose: its collision radius against the ground and vegetation (``wildsim.world.terrain``)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    root = int(ids.drone_body[0])
    mine = (model.body_rootid[model.geom_bodyid] == model.body_rootid[root]) & (model.geom_group == names.GROUP_DRONE)
    reach = np.linalg.norm(data.geom_xpos[mine] - data.xpos[root], axis=1) + model.geom_rbound[mine]
    return float(reach.max())


def los_geomgroup() -> np.ndarray:
    """(6,) uint8 geomgroup mask for ``mujoco.mj_ray``: 1 for ``names.LOS_GROUPS``."""
    mask = np.zeros(6, dtype=np.uint8)
    mask[list(names.LOS_GROUPS)] = 1
    return mask
