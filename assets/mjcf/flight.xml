<!-- Physics world of the dynamic fidelity: what MuJoCo steps for the drones of one env.

wildsim/dynamics.py attaches the quadrotors (quadrotor.xml, free joint kept) here with prefixes drone{i}/
and steps one such simulation per env (mujoco.batch.Batch). Animals, ground and occluders are not here:
they are task logic and line-of-sight geometry (scene.xml), and drones collide with nothing, so contacts
and constraints are off; so is MuJoCo's auto-reset of unstable simulations (wildsim/dynamics.py
detects and handles them itself). The physics timestep is 5 ms (20 substeps per 0.1 s env step).

Air: density 1.204 kg/m3 (sea level, 20 C) for MuJoCo's fluid model of the drone's `drag` ellipsoid.
wildsim/quadrotor.py evaluates that model along each body axis at construction; wildsim/dynamics.py then
applies the drag, on the airspeed (ground velocity minus the env's wind), as an explicit force at each
controller update and steps this model with density 0 (the fluid model per physics step would halve the
physics throughput). So wind acts on the drone as a drag force.
-->
<mujoco model="flight">
  <compiler angle="radian"/>
  <option timestep="0.005" integrator="implicitfast" gravity="0 0 -9.81" density="1.204" viscosity="0">
    <flag contact="disable" constraint="disable" autoreset="disable"/>
  </option>
  <worldbody/>
</mujoco>
