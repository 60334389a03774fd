"""The model contract's names: every element of a robot MJCF that twr reads or edits.

models/README.md ("Model contract") states what each element must be; this module is
the one place that spells their names, and every other module (the robot wrapper, the
world's model edits, the sensors, the renderer, the viewer) reads them from here.
"""

from __future__ import annotations

ROOT_JOINT = "root"
"""The chassis's free joint."""

CHASSIS_BODY = "chassis"
"""The chassis, a child of the world body; its frame origin is the axle midpoint."""

WHEEL_BODIES = ("left_wheel_body", "right_wheel_body")
"""The (left, right) wheel bodies, children of the chassis on its y axis."""

WHEEL_JOINTS = ("left_wheel", "right_wheel")
"""The (left, right) wheel hinges, about the chassis +y axis."""

WHEEL_GEOMS = ("left_wheel_collision", "right_wheel_collision")
"""The (left, right) wheels' collision spheres."""

TYRE_VISUALS = ("left_tyre_visual", "right_tyre_visual")
"""The (left, right) tyres' visual geoms (optional: scaled with the wheels when present)."""

MOTORS = ("left_motor", "right_motor")
"""The (left, right) wheel motors: direct torque, ``ctrl`` times gear in N m."""

IMU_SITE = "imu"
"""The site of the chassis's gyro and accelerometer."""

SENSORS = ("imu_gyro", "imu_accel", "left_wheel_pos", "right_wheel_pos")
"""The sensors the state estimators read: 3-axis gyro and accelerometer at :data:`IMU_SITE`,
then the (left, right) wheel angles, in this order."""

HOME_KEY = "home"
"""The keyframe of the robot standing upright at rest at the origin."""

STAGE_PREFIX = "stage_"
"""Prefix of the names of twr's stage (floor, light, textures) in a composed scene."""
