"""Trajectory files: TWR-B's samples (t, x, y[, psi]) from a CSV file, every cell checked.

A file is a header row naming the columns, then one row per sample, in SI units: ``t``
(s, strictly increasing), ``x`` and ``y`` (m) and optionally ``psi`` (rad, the heading),
in any order. Blank rows are skipped. A file that cannot be a trajectory is refused with
one line naming its row (the line of the file: the header is row 1) and column: a
missing, unknown or repeated column, a cell that is not a finite number, a ``t`` that does
not increase, fewer than :data:`MIN_SAMPLES` samples, and (checked against the robot's
speed limit, :func:`jump_violation`) a jump between two samples faster than ``v_max``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twr.config.validation import shown
from twr.core.errors import ConfigError

COLUMNS = ("t", "x", "y", "psi")
"""The columns a trajectory file may have; all but ``psi`` are required."""

MIN_SAMPLES = 4
"""Fewest samples a file may have: a cubic spline needs four."""

_FIELD = "trajectory"


@dataclass(frozen=True)
class Samples:
    """A trajectory file's samples, each a tuple of floats, with the file row of each."""

    t: tuple[float, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]
    psi: tuple[float, ...] | None
    rows: tuple[int, ...]


def _error(name: str, where: str, message: str) -> ConfigError:
    return ConfigError(_FIELD, f"{name} {where}: {message}")


def _header(name: str, cells: list[str]) -> list[str]:
    """Returns the header's column names, each one of :data:`COLUMNS`, the required there."""
    names = [c.strip().lstrip("\ufeff") for c in cells]
    for i, column in enumerate(names):
        where = f"row 1 (the header), column {i + 1}"
        if column not in COLUMNS:
            raise _error(
                name, where, f"unknown column {shown(column)!r}; the columns are t, x, y "
                "and optionally psi (SI units: s, m, m, rad)",
            )  # fmt: skip
        if column in names[:i]:
            raise _error(name, where, f"column {column} is named twice")
    for column in COLUMNS[:3]:
        if column not in names:
            raise _error(name, "row 1 (the header)", f"column {column} is missing (t, x, y and "
                         "optionally psi are the columns)")  # fmt: skip
    return names


def read_samples(path: str | Path) -> Samples:
    """Returns the samples of the trajectory file at ``path``.

    Raises
    ------
    ConfigError
        Naming ``trajectory``, the file, and the row and column of what is wrong.
    """
    path = Path(path)
    name = shown(path.name)
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            rows = [
                (n, cells) for n, cells in _numbered(csv.reader(f)) if any(c.strip() for c in cells)
            ]
    except FileNotFoundError:
        raise ConfigError(_FIELD, f"file not found: {shown(path)}") from None
    except IsADirectoryError:
        raise ConfigError(_FIELD, f"is a directory, not a CSV file: {shown(path)}") from None
    except UnicodeDecodeError:
        raise ConfigError(_FIELD, f"{name} is not UTF-8 text") from None
    except (OSError, csv.Error) as exc:
        raise ConfigError(_FIELD, f"cannot read {name}: {exc}") from None
    if not rows:
        raise ConfigError(
            _FIELD, f"{name} is empty: it needs a header row (t, x, y[, psi]) and at least "
            f"{MIN_SAMPLES} rows of samples",
        )  # fmt: skip
    names = _header(name, rows[0][1])
    values: dict[str, list[float]] = {c: [] for c in names}
    numbers = []
    for row, cells in rows[1:]:
        if len(cells) != len(names):
            raise _error(name, f"row {row}", f"{len(cells)} values, the header names {len(names)}")
        for column, cell in zip(names, cells, strict=True):
            try:
                value = float(cell)
            except ValueError:
                raise _error(
                    name, f"row {row}, column {column}", f"{shown(cell.strip())!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise _error(name, f"row {row}, column {column}", f"{cell.strip()} is not a "
                             "finite number")  # fmt: skip
            values[column].append(value)
        t = values["t"]
        if len(t) > 1 and not t[-1] > t[-2]:
            raise _error(
                name, f"row {row}, column t", f"{t[-1]:g} s is not after the {t[-2]:g} s of row "
                f"{numbers[-1]} (t must increase from row to row)",
            )  # fmt: skip
        numbers.append(row)
    if len(numbers) < MIN_SAMPLES:
        where = f"row {rows[-1][0]}" if numbers else "row 1 (the header)"
        raise _error(name, where, f"the file ends after {len(numbers)} sample(s); a spline "
                     f"needs at least {MIN_SAMPLES}")  # fmt: skip
    psi = tuple(values["psi"]) if "psi" in values else None
    return Samples(tuple(values["t"]), tuple(values["x"]), tuple(values["y"]), psi, tuple(numbers))


def _numbered(reader):
    """Yields (the file line a row starts on, its cells)."""
    start = 1
    for cells in reader:
        yield start, cells
        start = reader.line_num + 1


def jump_violation(samples: Samples, name: str, v_max: float) -> str | None:
    """Returns the message of the first jump between consecutive samples faster than
    ``v_max`` m/s (the straight line between them over their time), or None."""
    t, x, y = (np.asarray(a) for a in (samples.t, samples.x, samples.y))
    speeds = np.hypot(np.diff(x), np.diff(y)) / np.diff(t)
    beyond = np.flatnonzero(speeds > v_max)
    if not len(beyond):
        return None
    i = int(beyond[0])
    return (
        f"{name} row {samples.rows[i + 1]}, columns x and y: a jump of {speeds[i]:.3g} m/s from "
        f"row {samples.rows[i]}, beyond controller.v_max = {v_max:g} m/s"
    )
