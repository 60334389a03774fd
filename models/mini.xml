<!--
  A small two-wheeled balancing robot (TWR-mini), about an eighth of TWR-A's mass: a
  0.5 kg box chassis on a free joint and two 3.5 cm wheels on hinges about the axle.
  It follows the model contract of README.md beside this file, as twr.xml does, with
  the same conventions: x forward, y left, z up; the chassis frame origin is the axle
  midpoint; positive rotation about +y leans the chassis forward and rolls the wheels
  forward. Parameters and their reasons are in README.md.
-->
<mujoco model="twr-mini">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast">
    <flag island="disable"/>
  </option>

  <default>
    <default class="mini">
      <geom friction="1.0 0.005 0.0001"/>
      <joint damping="0" armature="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-0.2 0.2" forcerange="-0.2 0.2"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
        <default class="wheel_collision">
          <!-- As twr.xml: a sphere touches the floor at one point, and a 5 ms contact time
            constant taken over the floor's by priority keeps the tyres from creeping
            sideways in steady turns. -->
          <geom type="sphere" size="0.035" priority="1" solref="0.005 1"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="mini_body" rgba="0.85 0.6 0.2 1"/>
    <material name="mini_tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="mini_hub" rgba="0.8 0.8 0.8 1"/>
    <material name="mini_marker" rgba="0.2 0.3 0.9 1"/>
  </asset>

  <worldbody>
    <body name="chassis" pos="0 0 0.035" childclass="mini">
      <freejoint name="root"/>
      <!-- Uniform 0.05 x 0.11 x 0.16 m box of 0.5 kg centred 0.08 m above the axle. -->
      <inertial pos="0 0 0.08" mass="0.5" diaginertia="0.001571 0.001171 0.000608"/>
      <camera name="track" mode="trackcom" pos="0.25 -1.0 0.4" xyaxes="1 0.25 0 -0.07 0.3 1"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.025 0.055 0.08"
        pos="0 0 0.08" material="mini_body"/>
      <geom name="chassis_front_marker" class="visual" type="box" size="0.002 0.04 0.01"
        pos="0.026 0 0.13" material="mini_marker"/>
      <geom name="axle_visual" class="visual" type="cylinder" size="0.005 0.075" zaxis="0 1 0"
        material="mini_hub"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.025 0.055 0.08"
        pos="0 0 0.08"/>
      <site name="imu" pos="0 0 0.04" size="0.005"/>
      <body name="left_wheel_body" pos="0 0.075 0">
        <joint name="left_wheel" class="wheel"/>
        <!-- 0.05 kg disc, r = 0.035 m, w = 0.012 m: I_spin = m r^2 / 2,
          I_diam = m r^2 / 4 + m w^2 / 12. -->
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.5913e-05 3.0625e-05 1.5913e-05"/>
        <geom name="left_tyre_visual" class="visual" type="cylinder" size="0.035 0.006"
          zaxis="0 1 0" material="mini_tyre"/>
        <geom name="left_hub_visual" class="visual" type="box" size="0.024 0.0065 0.005"
          material="mini_hub"/>
        <geom name="left_wheel_collision" class="wheel_collision"/>
      </body>
      <body name="right_wheel_body" pos="0 -0.075 0">
        <joint name="right_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1.5913e-05 3.0625e-05 1.5913e-05"/>
        <geom name="right_tyre_visual" class="visual" type="cylinder" size="0.035 0.006"
          zaxis="0 1 0" material="mini_tyre"/>
        <geom name="right_hub_visual" class="visual" type="box" size="0.024 0.0065 0.005"
          material="mini_hub"/>
        <geom name="right_wheel_collision" class="wheel_collision"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" class="mini" joint="left_wheel"/>
    <motor name="right_motor" class="mini" joint="right_wheel"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
    <jointvel name="left_wheel_vel" joint="left_wheel"/>
    <jointvel name="right_wheel_vel" joint="right_wheel"/>
    <jointpos name="left_wheel_pos" joint="left_wheel"/>
    <jointpos name="right_wheel_pos" joint="right_wheel"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.035 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
