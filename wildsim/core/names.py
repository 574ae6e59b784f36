"""Every MJCF element that code touches, by name, in one place.

Scenes are composed by attaching the drone and animal models with a prefix: drone ``i`` becomes
``drone{i}/...`` and animal ``j`` becomes ``animal{j}/...``. Code never indexes ``qpos`` or bodies by
number; it asks MuJoCo for the id of one of these names (``tests/test_scene.py`` checks each exists).
"""

from __future__ import annotations

# Files under assets/mjcf/.
SCENE_XML = "scene.xml"
FLIGHT_XML = "flight.xml"  # physics world of the dynamic fidelity (drones only)
QUADROTOR_XML = "quadrotor.xml"
QUADROTOR_TWO_AXIS_XML = "quadrotor_two_axis.xml"  # the same airframe, camera on a yaw-and-pitch gimbal
# The shipped airframes by their gimbal (``dynamics.gimbal``): "yaw", the paper's camera geometry (pitched with the
# airframe), is the default.
AIRFRAMES = {"yaw": QUADROTOR_XML, "two_axis": QUADROTOR_TWO_AXIS_XML}
ANIMAL_XML = {"mammal": "mammal.xml", "bird": "bird.xml"}

# Scene-level elements (scene.xml).
FLOOR_GEOM = "floor"
OVERVIEW_CAMERA = "overview"
GROUND_MATERIAL = "ground"  # the floor's checker material, also drawn on the terrain
TERRAIN_HFIELD = "terrain"  # the heightfield asset (terrain on; wildsim.world.terrain)
TERRAIN_GEOM = "terrain"  # its geom, GROUP_GROUND
VEGETATION_MESH = "vegetation"  # canopies, trunks and shrubs: one mesh (asset and geom), GROUP_OCCLUDER
VEGETATION_MATERIAL = "vegetation"  # its two-colour texture (foliage, bark), chosen per vertex

# Elements inside quadrotor.xml (before prefixing).
DRONE_BODY = "drone"  # the airframe; mocap in kinematic fidelity
FREE_JOINT = "root"  # the airframe's free joint (deleted in kinematic fidelity)
GIMBAL_BODY = "gimbal"  # child of the airframe, turns about world z
GIMBAL_JOINT = "gimbal_yaw"  # hinge, rad; camera yaw relative to the airframe
CAMERA = "camera"  # pitched down; MuJoCo looks along its -z axis
DRONE_CENTER_SITE = "center"
IMU_SITE = "imu"
ROTOR_SITES = ("rotor0", "rotor1", "rotor2", "rotor3")  # counter-clockwise from front-left
ROTOR_ACTUATORS = ROTOR_SITES  # thrust actuators (N), one per rotor site
GIMBAL_ACTUATOR = "gimbal"  # servo on GIMBAL_JOINT: position (rad), or integrated velocity (rad/s, rate-limited)
# Only in a two-axis airframe (QUADROTOR_TWO_AXIS_XML): the pitch stage inside GIMBAL_BODY, holding the camera.
GIMBAL_PITCH_BODY = "gimbal_pitch"
GIMBAL_PITCH_JOINT = "gimbal_pitch"  # hinge about the stage's y axis, rad; + pitches the camera down
GIMBAL_PITCH_ACTUATOR = "gimbal_pitch"  # integrated-velocity servo on GIMBAL_PITCH_JOINT (rad/s, rate-limited)
DRAG_GEOM = "drag"  # the fluid-model ellipsoid (hidden, massless)

# Elements inside mammal.xml / bird.xml (before prefixing).
ANIMAL_BODY = "animal"  # mocap in every fidelity (animals are task logic, not physics)
ANIMAL_CENTER_SITE = "center"
ANIMAL_SILHOUETTE_SITE = "silhouette"  # at the centre; its size is the ring radius of the visibility points
ANIMAL_MARKER_GEOM = "marker"  # GROUP_VISUAL disc on the ground; recoloured via model.geom_rgba

# Geom groups (MuJoCo has 6). Line-of-sight rays include only LOS_GROUPS.
GROUP_GROUND = 0  # the ground: the flat floor (a segment between two points above it cannot cross it, so rays
#   skip it) and the terrain heightfield (rays include it in a terrain world,
# ``wildsim.sensing.line_of_sight.LineOfSight``)
GROUP_OCCLUDER = 1  # vegetation, walls
GROUP_ANIMAL = 2
GROUP_DRONE = 3
GROUP_VISUAL = 4  # markers, gimbal housing: drawn, never hit by rays
GROUP_AERO = 5  # the drone's drag ellipsoid: neither drawn nor hit by rays
LOS_GROUPS = (GROUP_OCCLUDER, GROUP_ANIMAL, GROUP_DRONE)


def drone_prefix(i: int) -> str:
    return f"drone{i}/"


def animal_prefix(j: int) -> str:
    return f"animal{j}/"
