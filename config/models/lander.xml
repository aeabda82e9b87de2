<!-- Planar lunar lander in the x-z plane (lunar gravity 1.62 m/s^2): 1.0 kg, pitch inertia 0.1 kg m^2,
     a main engine through the centre of mass pushing 0..3 N along the body z axis, and attitude
     thrusters giving +-0.5 N m about the pitch axis. The ground is at z = 0 (visual only). -->
<mujoco model="lander">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -1.62"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -10 10" dir="0 1 -1"/>
    <camera name="side" pos="0 -16 5" xyaxes="1 0 0 0 0 1"/>
    <geom name="ground" type="plane" size="20 2 0.1" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0"/>
    <body name="body">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="theta" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.1 0.1 0.1"/>
      <geom type="box" size="0.3 0.3 0.25" rgba="0.8 0.7 0.2 1" contype="0" conaffinity="0"/>
      <site name="engine" pos="0 0 0" size="0.05"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="main_thrust" site="engine" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 3"/>
    <motor name="attitude_torque" joint="theta" gear="1" ctrllimited="true" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
