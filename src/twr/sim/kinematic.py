"""The ideal unicycle as a plant: the kinematic oracle the balancing robot is compared with."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from twr.config import ignored_tables
from twr.control.limits import CommandLimits
from twr.core.kinematics import Array, unicycle_advance, wrap_angle
from twr.sim.plant import Plant, ideal_limits


class KinematicPlant(Plant):
    """The ideal unicycle of eq. (2): executes (v_a, w_a) exactly, integrated in closed form.

    It has no inner loop, no pitch and no torques: its readings are the command it
    executes, and it never falls. Commands are limited to ``v_max`` (m/s) and ``w_max``
    (rad/s), infinite for none.
    """

    name = "kinematic"
    engine = "none"

    def __init__(self, timestep: float, *, v_max: float = math.inf, w_max: float = math.inf):
        super().__init__()
        self._timestep = float(timestep)
        self._limits = ideal_limits(v_max, w_max)
        self._posture = (0.0, 0.0, 0.0)
        self._vw = (0.0, 0.0)

    @property
    def timestep(self) -> float:
        return self._timestep

    def ignores(self, scenario: Any) -> list[str]:
        """Returns the scenario's fault and inner-loop tables and its robot model: it
        executes its commands exactly."""
        ignored = ignored_tables(scenario)
        if scenario.robot.model is not None:
            ignored.append("[robot] model")
        return ignored

    @property
    def limits(self) -> CommandLimits:
        return self._limits

    def reset(self, posture: Array, speed: float) -> None:
        x, y, psi = (float(p) for p in posture)
        self._posture = (x, y, psi)
        self._vw = (float(speed), 0.0)

    def posture(self) -> Array:
        x, y, psi = self._posture
        return np.array([x, y, wrap_angle(psi)])

    def advance(self, v: float, w: float, steps: int, accel: float = 0.0) -> None:
        # One exact arc: the held command makes the substeps redundant; the speed is the
        # command's at once, so an acceleration to lean for means nothing here.
        self._posture = unicycle_advance(self._posture, v, w, steps * self._timestep)
        self._vw = (v, w)

    def readings(self) -> tuple[float, float, float, float, float]:
        return self._vw[0], self._vw[1], 0.0, 0.0, 0.0
