"""Metrics against closed forms, and the peaks that fall between log rows."""

import math

import numpy as np
import pytest

from twr import config as sc
from twr.sim import metrics as met
from twr.sim.balancing import BalancingPlant
from twr.sim.run import simulate


def _log(t, e_x, e_y=None, e_psi=None, pitch=None):
    z = np.zeros_like(t)
    return {"t": t, "e_x": e_x, "e_y": z if e_y is None else e_y,
            "e_psi": z if e_psi is None else e_psi, "pitch": z if pitch is None else pitch,
            "torque_left": z, "torque_right": z, "v_cmd": z, "w_cmd": z}  # fmt: skip


def _compute(log, **kw):
    args = dict(scenario="s", plant="p", controller="c", engine="e", fell=False, fall_time_s=None,
                saturation_fraction=0.0, wall_time_s=1.0)  # fmt: skip
    args.update(kw)
    return met.compute(log, **args)


def test_rms_of_a_ramp_is_its_end_over_root_3():
    # RMS of e(t) = a t / T over [0, T] is a / sqrt(3); the trapezoid rule on 10001
    # samples of t^2 is exact to ~1e-9 relative.
    t = np.linspace(0.0, 4.0, 10001)
    m = _compute(_log(t, 0.3 * t / 4.0))
    assert m["rms_position_error_m"] == pytest.approx(0.3 / math.sqrt(3.0), rel=1e-7)
    assert m["max_position_error_m"] == pytest.approx(0.3)
    assert m["duration_s"] == 4.0


def test_settling_time_is_the_last_entry_into_the_bounds():
    # Position error 0.1 m until t = 2 s, back out at 3 s for one sample, then 0.01 m:
    # settled from the first sample after the last excursion. Heading out of bounds
    # until 3.5 s pushes it later.
    t = np.round(np.arange(0.0, 10.0, 0.1), 10)
    e = np.where(t < 2.0, 0.1, 0.01)
    e[np.isclose(t, 3.0)] = 0.2
    assert met.settling_time(t, e, np.zeros_like(t)) == pytest.approx(3.1)
    head = np.where(t < 3.5, 5.0, 0.0)
    assert met.settling_time(t, e, head) == pytest.approx(3.5)
    assert met.settling_time(t, np.full_like(t, 0.1), np.zeros_like(t)) is None


def test_final_values_skip_a_non_finite_last_state():
    # After a physics failure the last row is not a posture; finals are the last good one.
    t = np.array([0.0, 0.01, 0.02])
    m = _compute(_log(t, np.array([0.0, 0.02, np.nan])), fell=True, fall_time_s=0.02)
    assert m["final_position_error_m"] == pytest.approx(0.02)
    assert math.isfinite(m["rms_position_error_m"])


def test_peaks_include_what_the_inner_loop_saw():
    # The log is at the outer rate (100 Hz), the torques change at 500 Hz: the reported
    # peak torque must be the largest one the plant commanded, not the largest logged.
    # Seen independently of the plant's statistics: the motor controls at every call of
    # the world's physics, which a shaper of one's own (the stock one's arithmetic, run
    # from Python) makes the plant call from Python.
    from twr.control.shaping import CommandShaper

    class Stock(CommandShaper):
        def step(self, v_cmd, w_cmd):
            return super().step(v_cmd, w_cmd)

    scenario = sc.BUILTIN["paper-2"][1].with_controller(kind="feedforward")
    plant = BalancingPlant(scenario)
    s = plant.shaper
    plant.shaper = Stock(
        s.limits, s.dt, lead_zero=s.lead_zero, lead_ratio=s.lead_ratio, ramp_time=s.ramp_time
    )
    (left, gear_left), (right, gear_right) = plant.robot.motor_controls
    ctrl = plant.robot.data.ctrl
    seen = []
    step = plant.world.step

    def spy(n):
        seen.append(max(abs(ctrl[left] * gear_left), abs(ctrl[right] * gear_right)))
        step(n)

    plant.world.step = spy
    result = simulate(scenario, plant=plant)
    logged = np.max(np.abs([result.log["torque_left"], result.log["torque_right"]]))
    assert result.metrics["max_wheel_torque_nm"] == pytest.approx(max(seen), rel=1e-12)
    assert result.metrics["max_wheel_torque_nm"] >= logged
