<!-- A 1.31 kg quadrotor (X configuration, 0.18 m arms) with a yaw gimbal and a camera.

Used by wildsim/scene.py, which attaches the body `drone` with prefix drone{i}/. In kinematic fidelity the
composer deletes the free joint `root` and makes the body mocap; in dynamic fidelity (wildsim/dynamics.py)
MuJoCo flies it: the four rotor actuators below, gravity, and drag on the airspeed from MuJoCo's fluid
model of the `drag` ellipsoid (air density in flight.xml; see there how it is applied). Every physical constant of the
drone is here; wildsim/quadrotor.py reads them from the compiled model (mass, inertia, the mixing matrix
from the actuator gears, thrust limits from ctrlrange, the drag curve from the fluid model) and checks them.
All geoms have contype=conaffinity=0 (no contacts; rays hit them regardless).

Frame: x forward, y left, z up. The camera sits exactly at the gimbal origin, which is the drone body
origin; the airframe is raised above it (z >= 0.03) so it stays out of the camera's view
(upper edge of the view is 10 deg above the horizon at fovy 90).

Rotor numbering (sites rotor0..rotor3), counter-clockwise seen from above:
rotor0 front-left (+x +y), rotor1 back-left (-x +y), rotor2 back-right (-x -y), rotor3 front-right (+x -y).
Diagonal pairs spin alike: rotors 0 and 2 counter-clockwise seen from above, so their drag torque on the
airframe is clockwise (gear yaw -0.016 m: 0.016 N m of yaw per N of thrust), rotors 1 and 3 clockwise (+0.016).
With these signs the mixing matrix [thrust; roll; pitch; yaw] has rank 4 (tests/test_dynamics.py); equal
signs on a side pair (the trap in Menagerie's Skydio X2) would tie yaw to roll.

Rotor thrust: 0..7 N each (T/W 2.18), a first-order motor lag of 20 ms (dyntype filter: the actuator's act is
the thrust reached, ctrl the thrust commanded). Gimbal: a position servo on the yaw hinge, kp 0.5 N m/rad,
kv 0.03 N m s/rad (about 30 rad/s natural frequency with its 0.0005 kg m2 armature, damping ratio ~0.9).
-->
<mujoco model="quadrotor">
  <compiler angle="radian"/>

  <default>
    <default class="drone">
      <geom contype="0" conaffinity="0" group="3" rgba="0.2 0.2 0.22 1"/>
      <site group="5" size="0.01"/>
      <default class="rotor">
        <geom type="cylinder" size="0.1 0.005" mass="0.1" rgba="0.75 0.1 0.1 0.6"/>
      </default>
      <default class="arm">
        <geom type="capsule" size="0.012" mass="0.05"/>
      </default>
      <default class="thrust">
        <general dyntype="filter" dynprm="0.02" gainprm="1" ctrlrange="0 7" ctrllimited="true"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="drone" childclass="drone">
      <freejoint name="root"/>
      <!-- Masses: frame 0.7 + arms 4 x 0.05 + rotors/motors 4 x 0.1 = 1.3 kg (+ gimbal 0.01 kg). -->
      <geom name="frame" type="box" size="0.08 0.05 0.03" pos="0 0 0.06" mass="0.7"/>
      <geom name="arm0" class="arm" fromto="0.04 0.04 0.065 0.127279 0.127279 0.065"/>
      <geom name="arm1" class="arm" fromto="-0.04 0.04 0.065 -0.127279 0.127279 0.065"/>
      <geom name="arm2" class="arm" fromto="-0.04 -0.04 0.065 -0.127279 -0.127279 0.065"/>
      <geom name="arm3" class="arm" fromto="0.04 -0.04 0.065 0.127279 -0.127279 0.065"/>
      <geom name="rotor0" class="rotor" pos="0.127279 0.127279 0.08"/>
      <geom name="rotor1" class="rotor" pos="-0.127279 0.127279 0.08"/>
      <geom name="rotor2" class="rotor" pos="-0.127279 -0.127279 0.08"/>
      <geom name="rotor3" class="rotor" pos="0.127279 -0.127279 0.08"/>
      <!-- Aerodynamic body: massless, hidden (group 5), fluid ellipsoid model. Effective drag about
           0.0165 v^2 N flying level (top speed ~25 m/s at 40 deg tilt), 0.044 v^2 N vertically (slender-drag
           coefficient 0.1 instead of MuJoCo's 0.25; no lift terms). -->
      <geom name="drag" type="ellipsoid" size="0.15 0.15 0.03" pos="0 0 0.06" mass="0" group="5"
            fluidshape="ellipsoid" fluidcoef="0.5 0.1 1.5 0 0"/>
      <site name="rotor0" pos="0.127279 0.127279 0.08"/>
      <site name="rotor1" pos="-0.127279 0.127279 0.08"/>
      <site name="rotor2" pos="-0.127279 -0.127279 0.08"/>
      <site name="rotor3" pos="0.127279 -0.127279 0.08"/>
      <site name="imu" pos="0 0 0.06"/>
      <site name="center" pos="0 0 0"/>

      <body name="gimbal" pos="0 0 0">
        <joint name="gimbal_yaw" type="hinge" axis="0 0 1" armature="0.0005" damping="0.001"/>
        <!-- Housing behind the lens (x < -0.02), so the camera never sees it. Visual only. -->
        <geom name="gimbal_housing" type="box" size="0.02 0.025 0.02" pos="-0.045 0 0" mass="0.01"
              group="4" contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>
        <!-- Pitched 35 deg down: at zero yaw it looks along (cos35, 0, -sin35); x to world -y, y up-ish
             (sin35, 0, cos35). fovy is set per drone type by the composer. -->
        <camera name="camera" mode="fixed" pos="0 0 0"
                xyaxes="0 -1 0 0.573576436351046 0 0.819152044288992" fovy="90"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="rotor0" class="thrust" site="rotor0" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor1" class="thrust" site="rotor1" gear="0 0 1 0 0 0.016"/>
    <general name="rotor2" class="thrust" site="rotor2" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor3" class="thrust" site="rotor3" gear="0 0 1 0 0 0.016"/>
    <position name="gimbal" joint="gimbal_yaw" kp="0.5" kv="0.03"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <framequat name="attitude" objtype="site" objname="imu"/>
    <framelinvel name="velocity" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
