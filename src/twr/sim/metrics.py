"""Run metrics: the keys of the metrics JSON (``docs/cli.md``), computed from a run's log.

Every run ends in one of four verdicts (:data:`VERDICTS`), in this order of precedence:

``FELL``
    the robot fell (the plant's pitch limit, a non-finite state, a MuJoCo warning);
``LOST``
    tracking was lost for good (:func:`lost_time`);
``NOT CONVERGED``
    neither, but the errors are not within the settling bounds at the end of the run;
``TRACKING``
    the errors entered the settling bounds and stayed there to the end
    (:func:`settling_time`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from twr.core.kinematics import Array

SETTLING_POSITION_M = 0.05
"""Position error below which a run counts as settled, m."""

SETTLING_HEADING_DEG = 2.0
"""Heading error below which a run counts as settled, degrees."""

LOST_MARGIN_M = 1.0
"""Position error beyond the start's at which tracking counts as lost (with twice it), m."""

LOST_HEADING_DEG = 90.0
"""Heading error beyond which tracking counts as lost, degrees: driving away from B."""

LOST_MIN_S = 2.0
"""How long the error must stay beyond a lost bound, to the end of the run, s."""

VERDICTS = ("TRACKING", "NOT CONVERGED", "LOST", "FELL")
"""The verdicts of a run (module docstring), best first."""

METRIC_KEYS = (
    "scenario",
    "plant",
    "controller",
    "engine",
    "duration_s",
    "verdict",
    "converged",
    "fell",
    "fall_time_s",
    "rms_position_error_m",
    "max_position_error_m",
    "final_position_error_m",
    "max_abs_error_x_m",
    "max_abs_error_y_m",
    "max_heading_error_deg",
    "final_heading_error_deg",
    "settling_time_s",
    "reference_feasible",
    "tracking_lost",
    "tracking_lost_time_s",
    "max_pitch_deg",
    "max_wheel_torque_nm",
    "torque_saturation_fraction",
    "max_command_v_mps",
    "max_command_w_radps",
    "wall_time_s",
    "realtime_factor",
)
"""Keys of the metrics JSON, always all present, in this order."""


def settling_time(t: Array, position_error: Array, heading_error_deg: Array) -> float | None:
    """Returns the earliest time after which both errors stay below the settling bounds.

    ``None`` if the last sample is not settled.
    """
    inside = (position_error < SETTLING_POSITION_M) & (
        np.abs(heading_error_deg) < SETTLING_HEADING_DEG
    )
    if len(inside) == 0 or not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if len(outside) == 0 else t[outside[-1] + 1])


def lost_time(t: Array, position_error: Array, heading_error_deg: Array) -> float | None:
    """Returns when tracking was lost for good, s, or None if it was not.

    Lost: from some time on, to the end of the run and for at least
    :data:`LOST_MIN_S`, the position error stays beyond twice the start's plus
    :data:`LOST_MARGIN_M`, or the heading error stays beyond :data:`LOST_HEADING_DEG`.
    A transient that comes back, however large, is not lost.
    """
    if len(t) == 0:
        return None
    bound = lost_bound(float(position_error[0]))
    with np.errstate(invalid="ignore"):
        away = (position_error > bound) | (np.abs(heading_error_deg) > LOST_HEADING_DEG)
    if not away[-1]:
        return None
    inside = np.flatnonzero(~away)
    start = float(t[0] if len(inside) == 0 else t[inside[-1] + 1])
    return start if t[-1] - start >= LOST_MIN_S else None


def verdict(*, fell: bool, lost: bool, settled: bool) -> str:
    """Returns the run's verdict (:data:`VERDICTS`): a fall, then lost, then settled or not."""
    if fell:
        return "FELL"
    if lost:
        return "LOST"
    return "TRACKING" if settled else "NOT CONVERGED"


def lost_bound(start_error: float) -> float:
    """Returns the position error beyond which tracking counts as lost, m, for a run that
    started ``start_error`` m from the reference: twice that plus :data:`LOST_MARGIN_M`."""
    return 2.0 * start_error + LOST_MARGIN_M


def lost_now(position_error: float, heading_error_deg: float, start_error: float) -> bool:
    """Returns whether one sample is beyond the lost bounds of :func:`lost_time` (the
    quick test a running episode makes before it asks :func:`lost_time` about the run)."""
    return position_error > lost_bound(start_error) or abs(heading_error_deg) > LOST_HEADING_DEG


def _finite_max(values: Array) -> float:
    values = np.abs(values[np.isfinite(values)])
    return float(values.max()) if len(values) else 0.0


def compute(
    log: dict[str, Array],
    *,
    scenario: str,
    plant: str,
    controller: str,
    engine: str,
    fell: bool,
    fall_time_s: float | None,
    saturation_fraction: float,
    wall_time_s: float,
    peak_pitch_rad: float = 0.0,
    peak_torque_nm: float = 0.0,
    reference_feasible: bool = True,
) -> dict[str, Any]:
    """Returns the metrics dictionary of a run from its log (see :data:`METRIC_KEYS`).

    ``engine`` names what ran the inner loop (``"jit"``, ``"python"``, or ``"none"``
    on a plant without one). ``log`` needs the columns ``t``, ``e_x``, ``e_y`` (m),
    ``e_psi`` (rad), ``pitch`` (rad), ``torque_left``, ``torque_right`` (N m), ``v_cmd``
    (m/s) and ``w_cmd`` (rad/s).
    ``reference_feasible`` is the caller's verdict on the reference (see
    :func:`twr.control.feasibility.reference_violations`). The log is sampled at the outer rate; a
    plant with a faster inner loop passes the
    peaks it saw there (``peak_pitch_rad``, ``peak_torque_nm``), which the maxima include.
    Final values are those of the last sample with a finite posture (after a physics
    failure the last state is not a posture).
    """
    t = log["t"]
    e_x, e_y = log["e_x"], log["e_y"]
    pos = np.hypot(e_x, e_y)
    head_deg = np.degrees(log["e_psi"])
    finite = np.flatnonzero(np.isfinite(pos) & np.isfinite(head_deg))
    last = int(finite[-1]) if len(finite) else -1
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    # RMS over time: trapezoidal mean of the squared norm, so uneven last samples weigh right.
    if len(t) > 1 and duration > 0:
        ok = np.isfinite(pos)
        rms = math.sqrt(float(np.trapezoid(pos[ok] ** 2, t[ok])) / duration)
    else:
        rms = float(pos[0]) if len(pos) else 0.0
    torques = np.concatenate([log["torque_left"], log["torque_right"]])
    ok = np.isfinite(pos) & np.isfinite(head_deg)
    lost = lost_time(t[ok], pos[ok], head_deg[ok])
    settled = settling_time(t, pos, head_deg)
    metrics = {
        "scenario": scenario,
        "plant": plant,
        "controller": controller,
        "engine": engine,
        "duration_s": duration,
        "verdict": verdict(fell=bool(fell), lost=lost is not None, settled=settled is not None),
        "converged": settled is not None and not fell and lost is None,
        "fell": bool(fell),
        "fall_time_s": None if fall_time_s is None else float(fall_time_s),
        "rms_position_error_m": rms,
        "max_position_error_m": _finite_max(pos),
        "final_position_error_m": float(pos[last]),
        "max_abs_error_x_m": _finite_max(e_x),
        "max_abs_error_y_m": _finite_max(e_y),
        "max_heading_error_deg": _finite_max(head_deg),
        "final_heading_error_deg": float(abs(head_deg[last])),
        "settling_time_s": settled,
        "reference_feasible": bool(reference_feasible),
        "tracking_lost": lost is not None,
        "tracking_lost_time_s": lost,
        "max_pitch_deg": max(_finite_max(np.degrees(log["pitch"])), math.degrees(peak_pitch_rad)),
        "max_wheel_torque_nm": max(_finite_max(torques), peak_torque_nm),
        "torque_saturation_fraction": float(saturation_fraction),
        "max_command_v_mps": _finite_max(log["v_cmd"]),
        "max_command_w_radps": _finite_max(log["w_cmd"]),
        "wall_time_s": float(wall_time_s),
        "realtime_factor": duration / wall_time_s if wall_time_s > 0 else None,
    }
    assert tuple(metrics) == METRIC_KEYS
    return metrics
