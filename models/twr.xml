<!--
  Two-wheeled balancing robot (TWR-A): a box chassis on a free joint and two
  driven wheels on hinges about the axle. Parameters and their reasons are in
  README.md beside this file. Conventions: x forward, y left, z up; the chassis
  frame origin is the axle midpoint, so pitching rotates about the axle.
  Positive rotation about +y leans the chassis forward and rolls the wheels forward.
-->
<mujoco model="twr">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.001" integrator="implicitfast">
    <!-- One kinematic tree is one constraint island: finding it each step is pure overhead,
      and trajectories are bitwise the same without it (tests/test_robot.py). -->
    <flag island="disable"/>
  </option>

  <default>
    <default class="twr">
      <geom friction="1.0 0.005 0.0001"/>
      <joint damping="0" armature="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-3 3" forcerange="-3 3"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="collision">
        <geom group="3" density="0" condim="3"/>
        <default class="wheel_collision">
          <!-- A sphere touches the floor at one point: no two-rim-point scrub in turns.
            A 5 ms contact time constant (MuJoCo's default is 20 ms), taken over the floor's
            by priority: the softer the contact, the more the friction constraint lets the
            tyres creep sideways under the centripetal force of a steady turn, and the
            further outside its path the robot settles. -->
          <geom type="sphere" size="0.09" priority="1" solref="0.005 1"/>
        </default>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="body" rgba="0.25 0.45 0.75 1"/>
    <material name="tyre" rgba="0.12 0.12 0.12 1"/>
    <material name="hub" rgba="0.8 0.8 0.8 1"/>
    <material name="marker" rgba="0.9 0.3 0.1 1"/>
  </asset>

  <worldbody>
    <body name="chassis" pos="0 0 0.09" childclass="twr">
      <freejoint name="root"/>
      <!-- Uniform 0.12 x 0.22 x 0.40 m box of 4 kg centred 0.20 m above the axle. -->
      <inertial pos="0 0 0.2" mass="4.0" diaginertia="0.0695 0.0581 0.0209"/>
      <camera name="track" mode="trackcom" pos="0.6 -2.4 0.9" xyaxes="1 0.25 0 -0.07 0.3 1"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.06 0.11 0.2" pos="0 0 0.2"
        material="body"/>
      <geom name="chassis_front_marker" class="visual" type="box" size="0.005 0.08 0.02"
        pos="0.062 0 0.32" material="marker"/>
      <geom name="axle_visual" class="visual" type="cylinder" size="0.012 0.15" zaxis="0 1 0"
        material="hub"/>
      <geom name="chassis_collision" class="collision" type="box" size="0.06 0.11 0.2"
        pos="0 0 0.2"/>
      <site name="imu" pos="0 0 0.1" size="0.01"/>
      <body name="left_wheel_body" pos="0 0.15 0">
        <joint name="left_wheel" class="wheel"/>
        <!-- 0.4 kg disc, r = 0.09 m: I_spin = m r^2 / 2, I_diam = m r^2 / 4 + m w^2 / 12. -->
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.00084 0.00162 0.00084"/>
        <geom name="left_tyre_visual" class="visual" type="cylinder" size="0.09 0.015"
          zaxis="0 1 0" material="tyre"/>
        <geom name="left_hub_visual" class="visual" type="box" size="0.06 0.016 0.012"
          material="hub"/>
        <geom name="left_wheel_collision" class="wheel_collision"/>
      </body>
      <body name="right_wheel_body" pos="0 -0.15 0">
        <joint name="right_wheel" class="wheel"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.00084 0.00162 0.00084"/>
        <geom name="right_tyre_visual" class="visual" type="cylinder" size="0.09 0.015"
          zaxis="0 1 0" material="tyre"/>
        <geom name="right_hub_visual" class="visual" type="box" size="0.06 0.016 0.012"
          material="hub"/>
        <geom name="right_wheel_collision" class="wheel_collision"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Wheel torque in N m, applied between chassis and wheel (the chassis takes the reaction). -->
    <motor name="left_motor" class="twr" joint="left_wheel"/>
    <motor name="right_motor" class="twr" joint="right_wheel"/>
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
    <key name="home" qpos="0 0 0.09 1 0 0 0 0 0"/>
  </keyframe>
</mujoco>
