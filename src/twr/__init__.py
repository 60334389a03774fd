"""twr: trajectory tracking of a two-wheeled balancing robot.

Reproduces Uddin, Harno and Caesarendra, "Vector-Based Modeling and Trajectory
Tracking Control of Autonomous Two-Wheeled Robot" (IAENG 2021) on an ideal
unicycle and on a balancing robot simulated in MuJoCo.
"""

import os as _os

# MuJoCo picks its GL backend when it is first imported: off-screen EGL unless told
# otherwise, so rendering works on a headless machine whatever imports mujoco first.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
