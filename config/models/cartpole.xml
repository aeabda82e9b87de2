<!-- Reference cart-pole (Kelly 2017): cart 1.0 kg on a frictionless slider with end stops at +-2.2 m (the
     rail's ends, a little beyond the controllers' |x| <= 2 m), pole a 0.3 kg point mass
     at 0.5 m on a massless rod, force actuator limited to +-20 N. theta = 0 hangs down; positive theta
     swings the pole towards +x (hinge axis -y). The CasADi model reads these numbers from this file. -->
<mujoco model="cartpole">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset><texture type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.95 0.97 1" width="64" height="64"/></asset>
  <worldbody>
    <light pos="0 -3 3" dir="0 1 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.8" size="4 1 0.1" rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0"/>
    <geom name="rail" type="capsule" fromto="-2.2 0 0 2.2 0 0" size="0.01" rgba="0.3 0.3 0.3 1" contype="0" conaffinity="0"/>
    <camera name="side" pos="0 -3.2 0.2" xyaxes="1 0 0 0 0 1"/>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0" limited="true" range="-2.2 2.2"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="1e-3 1e-3 1e-3"/>
      <geom type="box" size="0.12 0.06 0.05" rgba="0.2 0.4 0.8 1" contype="0" conaffinity="0"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.5" mass="0.3" diaginertia="1e-7 1e-7 1e-7"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.012" rgba="0.8 0.5 0.2 1" contype="0" conaffinity="0"/>
        <geom type="sphere" pos="0 0 -0.5" size="0.04" rgba="0.8 0.2 0.2 1" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="cart_force" joint="slider" gear="1" ctrllimited="true" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
