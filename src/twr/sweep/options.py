"""The range of every option of a sweep, checked before any run.

Each check raises :class:`twr.core.errors.ConfigError` naming the option, in one line.
The options that scale the work are bounded so that a slip of the keyboard
(``--n 1e9``, ``--box 1e6 1e6``, ``--workers 500``) is refused at once rather than
started: docs/sweep.md lists the ranges.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twr.core.errors import ConfigError
from twr.core.timing import run_steps

if TYPE_CHECKING:
    from twr.sweep.plan import Plan

MAX_RUNS = 1_000_000
"""Most runs of a sweep (``--n``): the summary pass keeps a few floats per run."""

MAX_SWEEP_STEPS = 1e11
"""Most physics steps of a whole sweep: ``--n`` times the steps of its longest run."""

MAX_BOX_M = 1000.0
"""Largest side of the ``--box`` of start postures, m."""

WORKERS_PER_CORE = 4
"""Most local worker processes (``--workers``) per core: beyond one per core they only
share the cores, and each is a process with its own memory."""

MAX_RUN_TIMEOUT_S = 86_400.0
"""Longest ``--run-timeout``, s (a day; the watchdog's timer cannot wait without bound)."""


def check_int(option: str, value: Any, low: int, high: int | None = None) -> int:
    """Returns ``value``; raises ConfigError naming ``option`` unless it is an integer in
    [low, high] (no upper bound if ``high`` is None)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(option, f"must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ConfigError(option, f"must be an integer <= {high:,}, got {value:,}")
    return value


def check_box(box: Sequence[float] | None) -> tuple[float, float] | None:
    """Returns ``--box`` as (X, Y) m, or None."""
    if box is None:
        return None
    if len(box) != 2:
        raise ConfigError("--box", f"needs two sizes X Y in m, got {list(box)}")
    x, y = (float(b) for b in box)
    if not all(math.isfinite(b) and b >= 0.0 for b in (x, y)):
        raise ConfigError("--box", f"needs two finite sizes >= 0 m, got {list(box)}")
    if max(x, y) > MAX_BOX_M:
        raise ConfigError("--box", f"sizes must be at most {MAX_BOX_M:g} m, got {list(box)}")
    return x, y


def check_timeout(timeout: float | None) -> float | None:
    """Returns ``--run-timeout`` in s, or None."""
    if timeout is None:
        return None
    if not (math.isfinite(timeout) and 0 < timeout <= MAX_RUN_TIMEOUT_S):
        raise ConfigError(
            "--run-timeout",
            f"must be a number of seconds > 0 and <= {MAX_RUN_TIMEOUT_S:g}, got {timeout!r}",
        )
    return float(timeout)


def check_scheduler(address: str | None) -> str | None:
    """Returns the ``--scheduler`` address, or None."""
    if address is not None and not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", address):
        raise ConfigError(
            "--scheduler", f"must be an address such as tcp://HOST:8786, got {address!r}"
        )
    return address


def check_workers(workers: int | None, scheduler: str | None) -> int:
    """Returns the local cluster's worker processes: ``workers``, or every core if None."""
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers", "sizes the local cluster; a --scheduler has its own workers")
    cores = os.cpu_count() or 1
    if workers is None:
        return cores
    workers = check_int("--workers", workers, 1)
    if workers > WORKERS_PER_CORE * cores:
        raise ConfigError(
            "--workers",
            f"must be at most {WORKERS_PER_CORE} per core, {WORKERS_PER_CORE * cores} on "
            f"these {cores} cores, got {workers}",
        )
    return workers


def _widest(plan: Plan, field: str, pick: Any) -> float:
    """Returns the top-level or simulation ``field`` of the plan's runs, its ``--vary``
    end chosen by ``pick`` (max or min) if it is varied."""
    table, _, key = field.rpartition(".")
    value = plan.base[table][key] if table else plan.base[key]
    ends = [end for v in plan.vary if v.field == field for end in (v.low, v.high)]
    return pick([value, *ends]) if ends else value


def check_work(plan: Plan) -> None:
    """Raises ConfigError naming ``--n`` if the sweep's runs would take more than
    :data:`MAX_SWEEP_STEPS` physics steps, each counted at its longest ``duration`` and
    smallest ``simulation.timestep`` (the base's, or a ``--vary`` end)."""
    duration = _widest(plan, "duration", max)
    timestep = _widest(plan, "simulation.timestep", min)
    steps = plan.n * run_steps(duration, timestep)
    if steps > MAX_SWEEP_STEPS:
        raise ConfigError(
            "--n",
            f"{plan.n:,} runs of {duration:g} s are {steps:.6g} physics steps of {timestep:g} s, "
            f"more than {MAX_SWEEP_STEPS:.0e}: fewer runs or a shorter --duration",
        )


def check_out_dir(out: Path, files: Sequence[str]) -> None:
    """Raises ConfigError naming ``--out`` unless the sweep can write ``files`` there
    (``out`` is made if its parent folder exists). Checked before any run."""
    from twr.core.io import check_folder, check_outputs

    if not out.exists():
        check_folder("--out", out.parent)
        return
    check_folder("--out", out)
    check_outputs([("--out", out / name) for name in files])
