<!-- Differential-drive base: a 4 kg chassis on a free joint, two driven wheels (radius 0.05 m, 0.30 m apart,
     velocity actuators, |wheel speed| <= 20 rad/s, i.e. 1 m/s at the rim, torque <= 2 N m) and a passive
     ball caster (frictionless: condim 1 with priority, else the floor's friction would apply). base_link
     is the point midway between the wheel contacts, at axle height; the wheels grip the floor through
     MuJoCo's soft frictional contact, so they slip a little (about 7 % of the yaw rate turning in place). -->
<mujoco model="diffdrive">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="480"/></visual>
  <default>
    <geom friction="1.0 0.005 0.0001"/>
  </default>
  <worldbody>
    <light pos="0 0 5" dir="0 0 -1"/>
    <camera name="top" pos="0 0 5" xyaxes="1 0 0 0 1 0"/>
    <geom name="floor" type="plane" size="5 5 0.1" rgba="0.85 0.85 0.85 1"/>
    <body name="base_link" pos="0 0 0.05">
      <freejoint name="base"/>
      <geom name="chassis" type="box" pos="-0.05 0 0.04" size="0.16 0.12 0.03" mass="4.0" rgba="0.2 0.4 0.8 1"/>
      <geom name="caster" type="sphere" pos="-0.17 0 -0.025" size="0.025" mass="0.05" condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <body name="wheel_left" pos="0 0.15 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0" damping="0.001"/>
        <geom name="wheel_left" type="cylinder" fromto="0 -0.012 0 0 0.012 0" size="0.05" mass="0.2" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_right" pos="0 -0.15 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0" damping="0.001"/>
        <geom name="wheel_right" type="cylinder" fromto="0 -0.012 0 0 0.012 0" size="0.05" mass="0.2" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="drive_left" joint="wheel_left" kv="5" ctrllimited="true" ctrlrange="-20 20" forcelimited="true" forcerange="-2 2"/>
    <velocity name="drive_right" joint="wheel_right" kv="5" ctrllimited="true" ctrlrange="-20 20" forcelimited="true" forcerange="-2 2"/>
  </actuator>
</mujoco>
