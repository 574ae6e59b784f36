<!-- A pigeon-sized bird (~0.32 m long, ~0.65 m wingspan, wings spread), facing +x.

Attached by wildsim/scene.py as body `animal` with prefix animal{j}/, as a mocap body. The body origin
is the bird's ground/reference point (z = 0 at the feet); the body is centred 0.12 m above it, where
site `center` is. All geoms are GROUP_ANIMAL (2), except `marker`: a flat translucent disc at the
reference point in GROUP_VISUAL (4), drawn so the animal can be found from 100 m; the env recolours it
via model.geom_rgba.
-->
<mujoco model="bird">
  <compiler angle="radian"/>

  <default>
    <default class="animal">
      <!-- light (feathers, air sacs): about 0.35 kg in all. -->
      <geom contype="0" conaffinity="0" group="2" density="200" rgba="0.55 0.57 0.62 1"/>
      <site group="5" size="0.01"/>
      <default class="leg">
        <geom type="capsule" size="0.005" rgba="0.8 0.35 0.35 1"/>
      </default>
      <default class="wing">
        <geom type="ellipsoid" size="0.07 0.16 0.008" rgba="0.45 0.47 0.52 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="animal" childclass="animal">
      <geom name="torso" type="ellipsoid" size="0.1 0.045 0.045" pos="0 0 0.12"/>
      <geom name="head" type="sphere" size="0.028" pos="0.11 0 0.165"/>
      <geom name="beak" type="capsule" size="0.006" fromto="0.135 0 0.163 0.158 0 0.158"
            rgba="0.3 0.3 0.3 1"/>
      <geom name="wing_l" class="wing" pos="0 0.18 0.135"/>
      <geom name="wing_r" class="wing" pos="0 -0.18 0.135"/>
      <geom name="tail" type="box" size="0.05 0.03 0.004" pos="-0.13 0 0.125"/>
      <geom name="leg_l" class="leg" fromto="0.01 0.02 0.09 0.01 0.02 0.005"/>
      <geom name="leg_r" class="leg" fromto="0.01 -0.02 0.09 0.01 -0.02 0.005"/>
      <site name="center" pos="0 0 0.12"/>
      <!-- Radius of the bird as a camera sees it (wildsim.sensing.body_points). -->
      <site name="silhouette" pos="0 0 0.12" size="0.1"/>
      <geom name="marker" type="cylinder" size="3 0.005" pos="0 0 0.05" mass="0" group="4"
            contype="0" conaffinity="0" rgba="1 0.85 0 0.35"/>
    </body>
  </worldbody>
</mujoco>
