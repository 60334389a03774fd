<!--
  A small balancing robot whose centre of mass is low: a 0.5 kg flat box chassis
  0.05 m tall, its centre 0.025 m above the axle, on two 3.5 cm wheels. It follows the
  model contract of models/README.md with the same conventions as models/mini.xml (x
  forward, y left, z up; the chassis frame origin is the axle midpoint), whose wheels,
  motors, contacts and sensors it shares; only the chassis differs. The tests run laws
  on it that were designed for no particular robot.
-->
<mujoco model="twr-lowcom">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast">
    <flag island="disable"/>
  </option>

  <default>
    <default class="low">
      <geom friction="1.0 0.005 0.0001"/>
      <joint damping="0" armature="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-0.2 0.2" forcerange="-0.2 0.2"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
        <default class="wheel_collision">
          <geom type="sphere" size="0.035" priority="1" solref="0.005 1"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="chassis" pos="0 0 0.035" childclass="low">
      <freejoint name="root"/>
      <!-- Uniform 0.10 x 0.11 x 0.05 m box of 0.5 kg centred 0.025 m above the axle:
        I = m (b^2 + c^2) / 12 about each axis. -->
      <inertial pos="0 0 0.025" mass="0.5" diaginertia="0.000608 0.000521 0.000921"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.05 0.055 0.025"
        pos="0 0 0.025" rgba="0.85 0.6 0.2 1"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.05 0.055 0.025"
        pos="0 0 0.025"/>
      <site name="imu" pos="0 0 0.0125" size="0.005"/>
      <body name="left_wheel_body" pos="0 0.075 0">
        <joint name="left_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.5913e-05 3.0625e-05 1.5913e-05"/>
        <geom name="left_tyre_visual" class="visual" type="cylinder" size="0.035 0.006"
          zaxis="0 1 0" rgba="0.12 0.12 0.12 1"/>
        <geom name="left_wheel_collision" class="wheel_collision"/>
      </body>
      <body name="right_wheel_body" pos="0 -0.075 0">
        <joint name="right_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.5913e-05 3.0625e-05 1.5913e-05"/>
        <geom name="right_tyre_visual" class="visual" type="cylinder" size="0.035 0.006"
          zaxis="0 1 0" rgba="0.12 0.12 0.12 1"/>
        <geom name="right_wheel_collision" class="wheel_collision"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" class="low" joint="left_wheel"/>
    <motor name="right_motor" class="low" joint="right_wheel"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <jointpos name="left_wheel_pos" joint="left_wheel"/>
    <jointpos name="right_wheel_pos" joint="right_wheel"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.035 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
