<!-- Planar quadrotor in the x-z plane: 0.5 kg body, pitch inertia 2.5e-3 kg m^2, two rotors at +-0.15 m
     each pushing 0..5 N along the body z axis. theta (hinge about +y) tilts the body z axis towards +x. -->
<mujoco model="quadrotor">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -4 4" dir="0 1 -1"/>
    <camera name="side" pos="0.5 -5 1" xyaxes="1 0 0 0 0 1"/>
    <geom name="floor" type="plane" pos="0 0 -0.2" size="5 1 0.1" rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0"/>
    <body name="body">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="z" type="slide" axis="0 0 1"/>
      <joint name="theta" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="2.5e-3 2.5e-3 2.5e-3"/>
      <geom type="box" size="0.18 0.04 0.015" rgba="0.2 0.4 0.8 1" contype="0" conaffinity="0"/>
      <site name="rotor_left" pos="-0.15 0 0.02" size="0.02"/>
      <site name="rotor_right" pos="0.15 0 0.02" size="0.02"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="thrust_left" site="rotor_left" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 5"/>
    <motor name="thrust_right" site="rotor_right" gear="0 0 1 0 0 0" ctrllimited="true" ctrlrange="0 5"/>
  </actuator>
</mujoco>
