<!-- A jackal-sized ground mammal (~0.7 m nose to rump, ~0.45 m at the shoulder), facing +x.

Attached by wildsim/scene.py as body `animal` with prefix animal{j}/, as a mocap body. The body origin
is the ground point (z = 0 at the soles of the feet); site `center` is the visual centre of the torso.
All geoms are GROUP_ANIMAL (2), except `marker`: a flat translucent disc on the ground in GROUP_VISUAL
(4), drawn so the animal can be found from 100 m; the env recolours it via model.geom_rgba.
-->
<mujoco model="mammal">
  <compiler angle="radian"/>

  <default>
    <default class="animal">
      <!-- density 700 kg/m3: about 11 kg in all. -->
      <geom contype="0" conaffinity="0" group="2" density="700" rgba="0.66 0.52 0.34 1"/>
      <site group="5" size="0.02"/>
      <default class="leg">
        <geom type="capsule" size="0.022"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="animal" childclass="animal">
      <geom name="torso" type="ellipsoid" size="0.24 0.1 0.11" pos="0 0 0.36"/>
      <geom name="neck" type="capsule" size="0.045" fromto="0.17 0 0.39 0.27 0 0.47"/>
      <geom name="head" type="ellipsoid" size="0.075 0.055 0.055" pos="0.3 0 0.49"/>
      <geom name="snout" type="capsule" size="0.025" fromto="0.34 0 0.48 0.41 0 0.465"
            rgba="0.45 0.36 0.25 1"/>
      <geom name="ear_l" type="capsule" size="0.012" fromto="0.28 0.03 0.53 0.27 0.04 0.58"/>
      <geom name="ear_r" type="capsule" size="0.012" fromto="0.28 -0.03 0.53 0.27 -0.04 0.58"/>
      <geom name="leg_fl" class="leg" fromto="0.16 0.055 0.34 0.16 0.055 0.022"/>
      <geom name="leg_fr" class="leg" fromto="0.16 -0.055 0.34 0.16 -0.055 0.022"/>
      <geom name="leg_bl" class="leg" fromto="-0.16 0.055 0.34 -0.17 0.055 0.022"/>
      <geom name="leg_br" class="leg" fromto="-0.16 -0.055 0.34 -0.17 -0.055 0.022"/>
      <geom name="tail" type="capsule" size="0.03" fromto="-0.22 0 0.38 -0.38 0 0.27"
            rgba="0.5 0.4 0.28 1"/>
      <site name="center" pos="0 0 0.36"/>
      <!-- Radius of the animal as a camera sees it (wildsim.sensing.body_points: visibility rays aim at its
           centre and round a ring of this radius facing the drone). -->
      <site name="silhouette" pos="0 0 0.36" size="0.16"/>
      <geom name="marker" type="cylinder" size="3 0.005" pos="0 0 0.05" mass="0" group="4"
            contype="0" conaffinity="0" rgba="1 0.85 0 0.35"/>
    </body>
  </worldbody>
</mujoco>
