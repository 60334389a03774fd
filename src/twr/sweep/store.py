"""A sweep on disk: ``sweep.csv`` appended in run order, read back, and resumed.

``sweep.csv`` holds runs 0 .. k-1, whole, at every moment: rows are appended a chunk at
a time, flushed and fsync'd, and floats are written as their ``repr``, so that
:func:`read_rows` gives back each value bit for bit. ``sweep.json`` beside it records
the sweep's command (:meth:`twr.sweep.plan.Plan.canonical`) and its sha256;
:func:`resume_point` finds where an interrupted sweep of the same command stops.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from twr.core.errors import ConfigError
from twr.sweep.plan import Plan

CSV_FILE = "sweep.csv"
"""The sweep's rows, one per run, in run order."""

STATE_FILE = "sweep.json"
"""Beside sweep.csv: the sweep's command in canonical form and its sha256 (``--resume``)."""

_TEXT = ("error", "scenario", "plant", "controller", "engine", "verdict")


class RowWriter:
    """sweep.csv held for appending rows, locked against a second sweep in the same
    folder; each batch of rows is flushed and fsync'd."""

    def __init__(self, path: Path) -> None:
        import fcntl

        self._file = path.open("a", newline="", encoding="utf-8")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.close()
            raise ConfigError("--out", f"another sweep is writing {path}") from None
        self._writer: Any = None

    def start(self, columns: list[str], fresh: bool) -> None:
        """Begins writing rows of ``columns``: after a new header, or after the rows there."""
        self._writer = csv.DictWriter(
            self._file, fieldnames=columns, extrasaction="ignore", lineterminator="\n"
        )
        self._file.seek(0, os.SEEK_END)
        if fresh:
            self._file.truncate(0)
            self._writer.writeheader()
            self._sync()

    def write(self, rows: list[dict[str, Any]]) -> None:
        """Appends ``rows`` and makes them durable."""
        self._writer.writerows(rows)
        self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Closes the file (and releases its lock)."""
        self._file.close()


def _value(column: str, text: str) -> Any:
    """Returns the value of a CSV cell as it was in the row (the CSV holds repr's)."""
    if column == "error":
        return text  # "" for a run without one
    if text == "":
        return None
    if column in _TEXT:
        return text
    if text in ("True", "False"):
        return text == "True"
    try:
        return int(text)
    except ValueError:
        return float(text)


def read_rows(path: Path) -> Iterator[dict[str, Any]]:
    """Yields the rows of a sweep.csv one by one, with the values they were written with."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            yield {k: _value(k, v) for k, v in row.items()}


def write_state(out: Path, plan: Plan) -> None:
    """Writes ``sweep.json``: the command of ``plan`` and its sha256."""
    from twr.core.io import write_json

    write_json(out / STATE_FILE, {"command": plan.canonical(), "sha256": plan.sha256})


def resume_point(out: Path, plan: Plan, cut: bool = False) -> tuple[int, int]:
    """Returns (runs done, failures among them) of the interrupted sweep in ``out``
    (with ``cut``, after cutting a torn last line off its CSV); raises ConfigError
    naming ``--resume`` unless ``sweep.json`` records this very command."""
    state, path = out / STATE_FILE, out / CSV_FILE
    if not state.is_file() or not path.is_file():
        raise ConfigError(
            "--resume", f"no interrupted sweep in {out} (needs {STATE_FILE} and {CSV_FILE})"
        )
    try:
        recorded = json.loads(state.read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("--resume", f"{state} is not a sweep's state file") from None
    if recorded != plan.sha256:
        raise ConfigError(
            "--resume",
            f"{state} records another command (sha256 {recorded[:12]}, this one "
            f"{plan.sha256[:12]}): same scenario, --n, --seed, --box, --vary, --plant, "
            "--controller, --duration and --run-timeout needed",
        )
    columns = plan.columns
    done = failed = 0
    good = 0  # bytes of whole, expected lines
    with path.open("rb") as f:
        header = f.readline()
        if header.decode("utf-8", "replace").rstrip("\n").split(",") != columns:
            raise ConfigError("--resume", f"{path} does not have this sweep's columns")
        good = len(header)
        for line in f:
            if not line.endswith(b"\n"):
                break  # torn by the interruption
            values = next(csv.reader([line.decode("utf-8", "replace")]))
            if len(values) != len(columns) or values[0] != str(done):
                break
            done += 1
            failed += values[columns.index("success")] != "True"
            good += len(line)
    if cut:
        with path.open("r+b") as f:
            f.truncate(good)
    return done, failed
