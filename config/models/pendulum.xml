<!-- Torque-limited pendulum: a 1.0 kg point mass at 0.5 m on a massless rod, light viscous damping,
     |torque| <= 3 N m (less than m g l = 4.9 N m, so a swing-up must pump). theta = 0 hangs down. -->
<mujoco model="pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <camera name="side" pos="0 -2.5 0" xyaxes="1 0 0 0 0 1"/>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 -1 0" damping="0.05"/>
      <inertial pos="0 0 -0.5" mass="1.0" diaginertia="1e-7 1e-7 1e-7"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.012" rgba="0.8 0.5 0.2 1" contype="0" conaffinity="0"/>
      <geom type="sphere" pos="0 0 -0.5" size="0.05" rgba="0.8 0.2 0.2 1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="1" ctrllimited="true" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
