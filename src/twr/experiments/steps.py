"""``twr balance``: step responses of the inner (balance) loop on the MuJoCo robot.

Three experiments on the balancing plant (:class:`twr.sim.balancing.BalancingPlant`) of a
default scenario, whose inner loop is every scenario's: the LQI of
:mod:`twr.control.lqi` designed on the loaded model (``--model``: a robot MJCF on twr's
stage, default the shipped TWR-A). Each starts from rest at the origin, and the plant's
shaper passes the command through unchanged (:class:`twr.control.shaping.PassThrough`),
so that what is measured is the inner loop's own response:

- ``tilt``: released at ``--tilt`` degrees of pitch, commands (0, 0); the
  response is the pitch, in degrees.
- ``velocity``: command step 0 -> ``--v-step`` m/s; the response is the
  chassis forward velocity (a wheeled inverted pendulum is non-minimum-phase:
  the wheels first roll backwards to lean the body forward).
- ``yaw``: command step 0 -> ``--w-step`` rad/s; the response is the heading
  rate measured from the physics.

The inner loop updates every ``1 / --rate`` s and holds its torques in between;
the physics runs at the model's timestep. A run that falls (the plant's fall check:
a pitch beyond :data:`FALL_PITCH_DEG`, or a MuJoCo warning) stops there, and the table
says so in place of the step's figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twr.config import Scenario, SimulationConfig
from twr.control.shaping import PassThrough
from twr.core.errors import ConfigError
from twr.core.timing import grid_time, nearest_steps, rate_steps
from twr.model.robot import Robot, load_robot
from twr.sim.balancing import BalancingPlant
from twr.sim.plant import READINGS

_V, _W, _PITCH = READINGS.index("v_a"), READINGS.index("w_a"), READINGS.index("pitch")
_TORQUES = slice(READINGS.index("torque_left"), READINGS.index("torque_right") + 1)
_SETTLE_BAND = 0.05  # settling band, fraction of the step
FALL_PITCH_DEG = SimulationConfig().pitch_limit_deg
"""A larger pitch is a fall, deg: a scenario's default ``simulation.pitch_limit_deg``,
which the plant of these runs has."""

_MAX_TILT_DEG = FALL_PITCH_DEG  # a start beyond it has fallen already
_SAMPLE_BYTES = 8 * (1 + len(READINGS) + 1)  # t, the readings and the response in its unit
_MEMORY_BYTES = 2**30  # the three runs' samples held at once, at most


@dataclass
class StepResponse:
    """One simulated step response, sampled at the inner-loop updates."""

    name: str
    unit: str
    start: float
    target: float
    t: np.ndarray  # s
    y: np.ndarray  # response, in `unit`
    pitch: np.ndarray  # rad
    torques: np.ndarray  # (n, 2) N m, commanded
    metrics: dict[str, float] = field(default_factory=dict)
    fall_time_s: float | None = None  # the time of the fall, s


def step_metrics(t: np.ndarray, y: np.ndarray, start: float, target: float) -> dict[str, float]:
    """Returns the usual figures of a step from ``start`` to ``target``.

    With the normalized response :math:`\\hat y = (y - y_0) / (y_f - y_0)`:
    rise time from the first :math:`\\hat y \\ge 0.1` to the first
    :math:`\\hat y \\ge 0.9`; settling time is the last time with
    :math:`|\\hat y - 1| > 0.05` (0 if never outside, inf if still outside at the
    end); overshoot is :math:`\\max(\\hat y - 1)`, undershoot
    :math:`\\max(-\\hat y)` (the initial wrong-way motion), both in % of the step
    (never negative); final error is :math:`y_\\mathrm{end} - y_f` in the unit of ``y``.
    """
    step = target - start
    if step == 0.0:
        raise ValueError("step amplitude must be non-zero")
    yn = (np.asarray(y, dtype=float) - start) / step

    def first(cond: np.ndarray) -> float:
        idx = np.flatnonzero(cond)
        return float(t[idx[0]]) if idx.size else math.inf

    rise = first(yn >= 0.9) - first(yn >= 0.1)
    outside = np.flatnonzero(np.abs(yn - 1.0) > _SETTLE_BAND)
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == yn.size - 1:
        settling = math.inf
    else:
        settling = float(t[outside[-1] + 1])
    return {
        "rise_time_s": rise,
        "settling_time_s": settling,
        "overshoot_pct": 100.0 * max(0.0, float(np.max(yn)) - 1.0),
        "undershoot_pct": 100.0 * max(0.0, -float(np.min(yn))),
        "final_error": float(y[-1] - target),
    }


def step_run(
    plant: BalancingPlant,
    *,
    duration: float,
    v: float = 0.0,
    w: float = 0.0,
    pitch: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (t s, readings) of a run of ``plant`` from rest at the origin, pitched by
    ``pitch`` rad, with the command ``(v m/s, w rad/s)`` held.

    One sample per inner update, ``duration`` s of them and the one at the end:
    ``readings`` (n, 5) are :data:`twr.sim.plant.READINGS`, the state the update read and
    the torques it set. The run ends early at the plant's fall, whose sample is the last
    (with the torques held from the update before).
    """
    per_inner = plant.steps_per_inner
    updates = nearest_steps(duration, per_inner * plant.timestep)
    plant.reset(np.zeros(3), 0.0, pitch=pitch)
    t = np.empty(updates + 1)
    rows = np.zeros((updates + 1, len(READINGS)))
    for k in range(updates + 1):
        t[k] = grid_time(k * per_inner, plant.timestep)
        rows[k] = plant.readings()
        plant.advance(v, w, per_inner)  # the update at t[k], then the physics to the next
        rows[k, _TORQUES] = plant.readings()[_TORQUES]
        if plant.fell:
            break
    return t[: k + 1], rows[: k + 1]


def run_balance(
    *,
    tilt_deg: float = 10.0,
    v_step: float = 1.0,
    w_step: float = 0.8,
    duration: float = 5.0,
    rate_hz: float = 500.0,
    robot: Robot | None = None,
) -> list[StepResponse]:
    """Returns the tilt, velocity and yaw-rate step responses (see the module docstring)."""
    check(tilt_deg, v_step, w_step, duration, rate_hz)
    robot = robot if robot is not None else load_robot()
    rate_steps(rate_hz, robot.timestep, "--rate")
    simulation = {"timestep": robot.timestep, "inner_rate_hz": rate_hz}
    plant = BalancingPlant(Scenario(simulation=simulation), robot=robot, shaper=PassThrough())
    cases = [
        ("tilt", "deg", _PITCH, tilt_deg, 0.0, {"pitch": math.radians(tilt_deg)}),
        ("velocity", "m/s", _V, 0.0, v_step, {"v": v_step}),
        ("yaw", "rad/s", _W, 0.0, w_step, {"w": w_step}),
    ]
    out = []
    for name, unit, index, start, target, kw in cases:
        t, rows = step_run(plant, duration=duration, **kw)
        y = np.degrees(rows[:, index]) if unit == "deg" else rows[:, index]
        torques = rows[:, _TORQUES]
        resp = StepResponse(name, unit, start, target, t, y, rows[:, _PITCH], torques)
        if plant.fell:
            resp.fall_time_s = plant.fall_time
        else:
            resp.metrics = step_metrics(t, resp.y, start, target)
        resp.metrics["peak_pitch_deg"] = math.degrees(float(np.max(np.abs(resp.pitch))))
        resp.metrics["peak_torque_nm"] = float(np.max(np.abs(torques)))
        out.append(resp)
    return out


def max_duration(rate_hz: float) -> float:
    """Returns the longest ``--duration`` whose three runs' samples fit in memory, s.

    Every inner-loop update keeps its time, readings and response (``_SAMPLE_BYTES``) for
    the table and the plot; the three runs together may hold ``_MEMORY_BYTES``.
    """
    return (_MEMORY_BYTES // (3 * _SAMPLE_BYTES) - 1) / rate_hz


def check(tilt_deg: float, v_step: float, w_step: float, duration: float, rate_hz: float) -> None:
    """Raises a :class:`ConfigError` naming the option (``--tilt``, ...) of a value
    :func:`run_balance` cannot run with."""
    for name, value in (("--tilt", tilt_deg), ("--v-step", v_step), ("--w-step", w_step)):
        if not math.isfinite(value):
            raise ConfigError(name, f"must be finite, got {value}")
        if value == 0.0:
            raise ConfigError(name, "must be non-zero (a step of zero has no response to measure)")
    if abs(tilt_deg) >= _MAX_TILT_DEG:
        raise ConfigError(
            "--tilt",
            f"must be within +-{_MAX_TILT_DEG:g} deg (beyond is a fall), got {tilt_deg:g}",
        )
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise ConfigError("--rate", f"must be a positive finite rate in Hz, got {rate_hz}")
    if not (math.isfinite(duration) and duration > 0.0):
        raise ConfigError(
            "--duration", f"must be a positive finite number of seconds, got {duration}"
        )
    limit = max_duration(rate_hz)
    if duration > limit:
        raise ConfigError(
            "--duration",
            f"must be at most {math.floor(limit):.0f} s at --rate {rate_hz:g} Hz, got "
            f"{duration:g}: every "
            f"update's sample is kept, and the three runs may hold {_MEMORY_BYTES >> 30} GiB",
        )


def format_table(responses: list[StepResponse]) -> str:
    """Returns the step-response figures as a fixed-width text table, each step in its
    own unit (``unit``); a run that fell says when, in place of the step's figures."""
    head = (
        f"{'step':<9}{'from':>8}{'to':>8} {'unit':<6}{'rise s':>8}{'settle s':>9}"
        f"{'over %':>8}{'under %':>8}{'pitch deg':>10}{'torque Nm':>10}{'final err':>11}"
    )
    lines = [head, "-" * len(head)]
    for r in responses:
        m = r.metrics
        row = f"{r.name:<9}{r.start:>8.3f}{r.target:>8.3f} {r.unit:<6}"
        if r.fall_time_s is not None:
            fell = f"  FELL at {r.fall_time_s:.3f} s, pitch > {FALL_PITCH_DEG:g} deg"
            row += f"{fell:<33}"  # in place of rise, settle, over and under
        else:
            row += (
                f"{m['rise_time_s']:>8.3f}{m['settling_time_s']:>9.3f}"
                f"{m['overshoot_pct']:>8.1f}{m['undershoot_pct']:>8.1f}"
            )
        row += f"{m['peak_pitch_deg']:>10.2f}{m['peak_torque_nm']:>10.2f}"
        if r.fall_time_s is None:
            row += f"{m['final_error']:>11.2e}"
        lines.append(row)
    return "\n".join(lines)


def plot_responses(responses: list[StepResponse], path: str) -> None:
    """Writes a plot of the three responses, their pitch and torques (.png, .svg or .pdf)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from twr.viz.plots import save_figure

    fig, axes = plt.subplots(3, len(responses), figsize=(4.2 * len(responses), 7.5), sharex=True)
    axes = np.asarray(axes).reshape(3, len(responses))
    for col, r in enumerate(responses):
        ax = axes[0, col]
        ax.plot(r.t, r.y, label="measured")
        ax.axhline(r.target, color="k", lw=0.8, ls="--", label="target")
        band = _SETTLE_BAND * abs(r.target - r.start)
        ax.axhspan(r.target - band, r.target + band, color="k", alpha=0.08)
        fell = "" if r.fall_time_s is None else f", fell at {r.fall_time_s:.2f} s"
        ax.set_title(f"{r.name} step ({r.unit}){fell}")
        ax.legend(loc="best", fontsize=8)
        axes[1, col].plot(r.t, np.degrees(r.pitch))
        axes[1, col].set_ylabel("pitch (deg)")
        axes[2, col].plot(r.t, r.torques[:, 0], label="left")
        axes[2, col].plot(r.t, r.torques[:, 1], label="right", ls="--")
        axes[2, col].set_ylabel("torque (N m)")
        axes[2, col].set_xlabel("time (s)")
        axes[2, col].legend(loc="best", fontsize=8)
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)
