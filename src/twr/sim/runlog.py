"""The run log: one row per outer update, its columns and units, and its CSV file."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from twr.core.kinematics import Array, posture_error

LOG_COLUMNS = (
    "t",  # s
    "x_a", "y_a", "psi_a",  # TWR-A posture: m, m, rad
    "x_b", "y_b", "psi_b",  # TWR-B posture: m, m, rad
    "v_b", "w_b",  # reference velocities: m/s, rad/s
    "v_cmd", "w_cmd",  # tracking command held over the next period: m/s, rad/s
    "v_a", "w_a",  # TWR-A's measured forward velocity and yaw rate: m/s, rad/s
    "e_x", "e_y", "e_psi",  # inertial posture error B - A, eqs. (6)-(7): m, m, rad
    "pitch",  # rad, positive leaning forward (0 on the kinematic plant)
    "torque_left", "torque_right",  # N m, last inner-loop torques
)  # fmt: skip
"""Columns of the run log, in order, with their units."""

UNITS = {
    "t": "s", "psi_a": "rad", "psi_b": "rad", "e_psi": "rad", "pitch": "rad",
    "v_b": "m/s", "v_cmd": "m/s", "v_a": "m/s", "w_b": "rad/s", "w_cmd": "rad/s",
    "w_a": "rad/s", "torque_left": "N m", "torque_right": "N m",
}  # fmt: skip
"""Unit of each column of :data:`LOG_COLUMNS`; the others are in m."""


def record(
    row: Array,
    t: float,
    pa: Sequence[float],
    pb: Sequence[float],
    vb: float,
    wb: float,
    u: Sequence[float],
    readings: Sequence[float],
) -> None:
    """Fills one log row (in :data:`LOG_COLUMNS` order) from the loop's values at time ``t``.

    The posture errors are left to :func:`add_errors`, computed for all rows at once.
    """
    row[:_ERRORS] = (t, *pa, *pb, vb, wb, u[0], u[1], readings[0], readings[1])
    row[_ERRORS + 3 :] = readings[2:]


_ERRORS = LOG_COLUMNS.index("e_x")


def add_errors(rows: Array) -> None:
    """Fills the columns e_x, e_y, e_psi of log rows: B - A, eqs. (6)-(7)."""
    i = {name: j for j, name in enumerate(LOG_COLUMNS)}
    a = rows[:, [i["x_a"], i["y_a"], i["psi_a"]]].T
    b = rows[:, [i["x_b"], i["y_b"], i["psi_b"]]].T
    rows[:, _ERRORS : _ERRORS + 3] = np.column_stack(posture_error(a, b))


def write_log_csv(log: dict[str, Array], path: str) -> None:
    """Writes a run log as CSV, with a header naming each column and its unit, atomically."""
    from twr.core.io import atomic_write

    header = ",".join(f"{c} [{UNITS.get(c, 'm')}]" for c in LOG_COLUMNS)
    data = np.column_stack([log[c] for c in LOG_COLUMNS])

    def write(f):
        np.savetxt(f, data, delimiter=",", header=header, comments="", fmt="%.9g")

    atomic_write(path, write, binary=False)
