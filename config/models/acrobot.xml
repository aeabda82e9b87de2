<!-- Acrobot (Spong's two-link): two 0.5 m links of 1.0 kg (uniform rods, centre of mass mid-link, pitch
     inertia m l^2 / 12), the shoulder passive, the elbow driven by |torque| <= 6 N m. Both angles are measured
     like the pendulum's: shoulder 0 = hanging down, elbow 0 = the links in line. Light viscous damping. -->
<mujoco model="acrobot">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <camera name="side" pos="0 -3.5 0" xyaxes="1 0 0 0 0 1"/>
    <body name="link1">
      <joint name="shoulder" type="hinge" axis="0 -1 0" damping="0.02"/>
      <inertial pos="0 0 -0.25" mass="1.0" diaginertia="0.0208333 0.0208333 1e-6"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" rgba="0.2 0.4 0.8 1" contype="0" conaffinity="0"/>
      <body name="link2" pos="0 0 -0.5">
        <joint name="elbow" type="hinge" axis="0 -1 0" damping="0.02"/>
        <inertial pos="0 0 -0.25" mass="1.0" diaginertia="0.0208333 0.0208333 1e-6"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" rgba="0.8 0.5 0.2 1" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow_torque" joint="elbow" gear="1" ctrllimited="true" ctrlrange="-6 6"/>
  </actuator>
</mujoco>
