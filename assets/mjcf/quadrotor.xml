<!-- A ~1.3 kg quadrotor (X configuration, 0.18 m arms) with a yaw gimbal and a camera.

Used by wildsim/scene.py, which attaches the body `drone` with prefix drone{i}/. The body has no joint
here: in kinematic fidelity the composer makes it a mocap body; a dynamic fidelity would add a free
joint instead. All geoms have contype=conaffinity=0 (no contacts; rays hit them regardless).

Frame: x forward, y left, z up. The camera sits exactly at the gimbal origin, which is the drone body
origin; the airframe is raised above it (z >= 0.03) so it stays out of the camera's view
(upper edge of the view is 10 deg above the horizon at fovy 90).

Rotor numbering (sites rotor0..rotor3), counter-clockwise seen from above:
rotor0 front-left (+x +y), rotor1 back-left (-x +y), rotor2 back-right (-x -y), rotor3 front-right (+x -y).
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
    </default>
  </default>

  <worldbody>
    <body name="drone" childclass="drone">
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
      <site name="rotor0" pos="0.127279 0.127279 0.08"/>
      <site name="rotor1" pos="-0.127279 0.127279 0.08"/>
      <site name="rotor2" pos="-0.127279 -0.127279 0.08"/>
      <site name="rotor3" pos="0.127279 -0.127279 0.08"/>
      <site name="imu" pos="0 0 0.06"/>
      <site name="center" pos="0 0 0"/>

      <body name="gimbal" pos="0 0 0">
        <joint name="gimbal_yaw" type="hinge" axis="0 0 1" armature="0.001" damping="0.01"/>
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
</mujoco>
