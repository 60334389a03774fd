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


def _lines(path: Path, name: str) -> list[tuple[int, list[str]]]:
    """Returns the file's rows that are not blank, each with the line it starts on."""
    try:
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader, rows, start = csv.reader(f), [], 1
            for cells in reader:
                if any(c.strip() for c in cells):
                    rows.append((start, cells))
                start = reader.line_num + 1
    except FileNotFoundError:
        raise ConfigError(_FIELD, f"file not found: {shown(path)}") from None
    except IsADirectoryError:
        raise ConfigError(_FIELD, f"is a directory, not a CSV file: {shown(path)}") from None
    except UnicodeDecodeError:
        raise ConfigError(_FIELD, f"{name} is not UTF-8 text") from None
    except (OSError, ValueError, csv.Error) as exc:  # ValueError: a NUL in the path
        raise ConfigError(_FIELD, f"cannot read {name}: {exc}") from None
    if not rows:
        message = f"a header row (t, x, y[, psi]) and at least {MIN_SAMPLES} rows of samples"
        raise ConfigError(_FIELD, f"{name} is empty: it needs {message}")
    return rows


def _header(name: str, row: int, cells: list[str]) -> list[str]:
    """Returns the header's column names, each one of :data:`COLUMNS`, the required there."""
    names = [c.strip() for c in cells]
    where = f"row {row} (the header)"
    for i, column in enumerate(names):
        if column not in COLUMNS:
            message = "the columns are t, x, y and optionally psi (SI units: s, m, m, rad)"
            raise _error(name, f"{where}, column {i + 1}", f"unknown column {column!r}; {message}")
        if column in names[:i]:
            raise _error(name, f"{where}, column {i + 1}", f"column {column} is named twice")
    for column in COLUMNS[:3]:
        if column not in names:
            message = f"column {column} is missing (t, x, y and optionally psi are the columns)"
            raise _error(name, where, message)
    return names


def _number(name: str, row: int, column: str, cell: str) -> float:
    """Returns the cell as a finite number."""
    try:
        value = float(cell)
    except ValueError:
        where, message = f"row {row}, column {column}", f"{cell.strip()!r} is not a number"
        raise _error(name, where, message) from None
    if not math.isfinite(value):
        raise _error(name, f"row {row}, column {column}", f"{cell.strip()} is not finite")
    return value


def read_samples(path: str | Path) -> Samples:
    """Returns the samples of the trajectory file at ``path``.

    Raises
    ------
    ConfigError
        Naming ``trajectory``, the file, and the row and column of what is wrong.
    """
    path = Path(path)
    name = shown(path.name)
    rows = _lines(path, name)
    names = _header(name, *rows[0])
    values: dict[str, list[float]] = {c: [] for c in names}
    numbers: list[int] = []
    for row, cells in rows[1:]:
        if len(cells) != len(names):
            column = names[len(cells)] if len(cells) < len(names) else str(len(names) + 1)
            message = f"{len(cells)} values, the header names {len(names)} columns"
            raise _error(name, f"row {row}, column {column}", message)
        for column, cell in zip(names, cells, strict=True):
            values[column].append(_number(name, row, column, cell))
        t = values["t"]
        if len(t) > 1 and not t[-1] > t[-2]:
            message = f"{t[-1]:g} s is not after row {numbers[-1]}'s {t[-2]:g} s (t must increase)"
            raise _error(name, f"row {row}, column t", message)
        numbers.append(row)
    if len(numbers) < MIN_SAMPLES:
        message = f"the file ends after {len(numbers)} sample(s); a spline needs {MIN_SAMPLES}"
        raise _error(name, f"row {rows[-1][0]}, column t", message)
    psi = tuple(values["psi"]) if "psi" in values else None
    return Samples(tuple(values["t"]), tuple(values["x"]), tuple(values["y"]), psi, tuple(numbers))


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
