<!-- World for wildsim: flat ground, sky, light and an overview camera.

Drones (quadrotor.xml) and animals (mammal.xml, bird.xml) are attached by wildsim/scene.py with
prefixes drone{i}/ and animal{j}/. Geom groups follow wildsim/names.py: the floor is GROUP_GROUND (0),
which line-of-sight rays skip; occluders (GROUP_OCCLUDER, 1) are added by the composer, none here.
-->
<mujoco model="wildsim_scene">
  <compiler angle="radian"/>
  <option timestep="0.005"/>

  <!-- Objects are ~1 m, the world is kilometres: extent 100 m, so znear 0.001 -> 0.1 m near clip and
       zfar 50 -> 5 km far clip. -->
  <statistic extent="100" center="0 0 10"/>

  <visual>
    <global offwidth="1280" offheight="720" azimuth="90" elevation="-45"/>
    <!-- Shadows off: about 10x faster software rendering. -->
    <quality shadowsize="0"/>
    <map znear="0.001" zfar="50"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <rgba haze="0.75 0.82 0.9 1"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.72 0.92" rgb2="0.95 0.97 1"
             width="512" height="512"/>
    <!-- One texture tile per 10 m (texuniform): 5 m checker squares with edge marks, so ground motion
         is visible from a drone camera. -->
    <texture name="ground" type="2d" builtin="checker" rgb1="0.42 0.5 0.3" rgb2="0.36 0.44 0.26"
             mark="edge" markrgb="0.3 0.36 0.22" width="512" height="512"/>
    <material name="ground" texture="ground" texuniform="true" texrepeat="0.1 0.1" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" castshadow="false" pos="0 0 500" dir="0.3 0.2 -1"
           diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <!-- 2 km half-extent; the third size is the rendering grid spacing. -->
    <geom name="floor" type="plane" size="2000 2000 1" material="ground" group="0"/>
    <!-- High, fixed, looking down at the origin from -y (view direction (0, 0.6, -1)). -->
    <camera name="overview" mode="fixed" pos="0 -60 100" xyaxes="1 0 0 0 1 0.6" fovy="60"/>
  </worldbody>
</mujoco>
