"""twr: trajectory tracking of a two-wheeled balancing robot.

Reproduces Uddin, Harno and Caesarendra, "Vector-Based Modeling and Trajectory
Tracking Control of Autonomous Two-Wheeled Robot" (IAENG 2021) on an ideal
unicycle and on a balancing robot simulated in MuJoCo.
"""

__version__ = "0.1.0"
