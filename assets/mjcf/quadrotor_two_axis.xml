<!-- The airframe of quadrotor.xml with a two-axis gimbal: the camera stabilised in yaw and pitch, each axis
rate-limited. Select it with dynamics.gimbal=two_axis (wildsim/world/scene.py, quadrotor_file); the shipped default,
quadrotor.xml, is the paper's camera geometry (a yaw gimbal only, so the camera pitches and rolls with the airframe).

Everything but the gimbal is quadrotor.xml's (the same rotors, drag and 1.31 kg: the pitch stage's 0.005 kg is taken
from the frame, so the inertia differs by a fraction of a percent). Read quadrotor.xml for the frame, rotor numbering
and thrust model.

Gimbal: body `gimbal` turns about the airframe's z axis (hinge `gimbal_yaw`, turns freely); inside it body
`gimbal_pitch` turns about its y axis (hinge `gimbal_pitch`, +y: a positive angle pitches the camera further down;
range -1.05..0.96 rad about the 35 deg nominal, i.e. from 25 deg above to 90 deg below the airframe's x axis, enforced by the controller since the
flight world has constraints off). The camera sits in `gimbal_pitch` at the drone origin, pitched 35 deg down at zero
angles, as in quadrotor.xml. Both axes are driven by integrated-velocity servos (MuJoCo's intvelocity): the control is
the axis rate (rad/s), its ctrlrange the gimbal's rate limit (pi rad/s = 180 deg/s on each axis, a typical camera
gimbal's), the actuator's activation the angle set point that a stiff position servo holds (kp 5 N m/rad, kv 0.1 N m
s/rad on a 0.0005 kg m2 armature: about 100 rad/s, critically damped). wildsim/flight/dynamics.py computes each
axis's set point from the airframe's attitude so that the camera looks along the commanded yaw at the nominal pitch.
-->
<mujoco model="quadrotor_two_axis">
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
      <!-- Masses: frame 0.695 + arms 4 x 0.05 + rotors/motors 4 x 0.1 = 1.295 kg (+ gimbal 0.01 kg yaw stage,
           0.005 kg pitch stage): 1.31 kg, as quadrotor.xml. -->
      <geom name="frame" type="box" size="0.08 0.05 0.03" pos="0 0 0.06" mass="0.695"/>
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
        <body name="gimbal_pitch" pos="0 0 0">
          <joint name="gimbal_pitch" type="hinge" axis="0 1 0" range="-1.05 0.96" armature="0.0005" damping="0.001"/>
          <!-- The pitch stage's cradle, behind the lens as well. Visual only; no drag of its own (a zero-coefficient
               fluid ellipsoid, so MuJoCo's inertia-box drag does not add it): the drag is the airframe's. -->
          <geom name="gimbal_cradle" type="box" size="0.01 0.02 0.015" pos="-0.03 0 0" mass="0.005"
                group="4" contype="0" conaffinity="0" rgba="0.15 0.15 0.15 1" fluidshape="ellipsoid"
                fluidcoef="0 0 0 0 0"/>
          <!-- Pitched 35 deg down at zero angles, as in quadrotor.xml. fovy is set per drone type by the composer. -->
          <camera name="camera" mode="fixed" pos="0 0 0"
                  xyaxes="0 -1 0 0.573576436351046 0 0.819152044288992" fovy="90"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="rotor0" class="thrust" site="rotor0" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor1" class="thrust" site="rotor1" gear="0 0 1 0 0 0.016"/>
    <general name="rotor2" class="thrust" site="rotor2" gear="0 0 1 0 0 -0.016"/>
    <general name="rotor3" class="thrust" site="rotor3" gear="0 0 1 0 0 0.016"/>
    <intvelocity name="gimbal" joint="gimbal_yaw" kp="5" kv="0.1" ctrlrange="-3.14159265 3.14159265"/>
    <intvelocity name="gimbal_pitch" joint="gimbal_pitch" kp="5" kv="0.1" ctrlrange="-3.14159265 3.14159265"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <accelerometer name="accelerometer" site="imu"/>
    <framequat name="attitude" objtype="site" objname="imu"/>
    <framelinvel name="velocity" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
