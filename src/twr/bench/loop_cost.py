"""``twr bench loop-cost``: where a 20 s paper-1 run's time goes.

Each run is ``twr.simulate`` on a balancing plant whose ``advance`` is timed (a subclass
of :class:`twr.BalancingPlant`), with ``mujoco.mj_step`` wrapped by a clock for the
run's duration (each clock adds its own small cost to every call). Of the whole call:

- physics: the time inside ``mj_step``;
- inner loop: ``advance`` less ``mj_step`` (the shaping, the LQI and the fall checks of
  every inner period, and the calls between them);
- outer loop: the rest (the reference, the law, the log, the metrics).

The physics steps the wrapper saw are reported with the run's own count: if the plant
stops stepping MuJoCo through ``mujoco.mj_step`` the split no longer holds, and the
table says so. Below the table: the first call of a compiled function in a fresh process
(:func:`twr.bench.process.first_compiled_call_seconds`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from twr.bench import process, report
from twr.bench.registry import Log

SCENARIO = "paper-1"


@dataclass
class Split:
    """One run's time, s, and the physics steps seen inside ``mj_step`` against the run's."""

    total: float
    advance: float
    physics: float
    steps_seen: int
    steps_run: int

    @property
    def inner(self) -> float:
        """Returns the inner loop's own time, s: ``advance`` less the physics in it."""
        return self.advance - self.physics

    @property
    def outer(self) -> float:
        """Returns the outer loop's time, s: the run less ``advance``."""
        return self.total - self.advance


def timed_run(scenario: Any) -> Split:
    """Returns the split of one ``twr.simulate(scenario)`` on the balancing plant."""
    import mujoco

    import twr
    from twr.core import timing

    clock, step = time.perf_counter, mujoco.mj_step
    spent = {"advance": 0.0, "physics": 0.0, "steps": 0}

    class TimedPlant(twr.BalancingPlant):
        def advance(self, *args: Any, **kwargs: Any) -> None:  # whatever Plant.advance takes
            t = clock()
            super().advance(*args, **kwargs)
            spent["advance"] += clock() - t

    def timed_step(model, data, n=1):
        t = clock()
        step(model, data, n)
        spent["physics"] += clock() - t
        spent["steps"] += int(n)

    plant = TimedPlant(scenario)
    mujoco.mj_step = timed_step
    try:
        t = clock()
        result = twr.simulate(scenario, plant=plant)
        total = clock() - t
    finally:
        mujoco.mj_step = step
    steps = timing.nearest_steps(result.metrics["duration_s"], scenario.simulation.timestep)
    return Split(total, spent["advance"], spent["physics"], spent["steps"], steps)


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per run, and the first compiled call."""
    import twr

    scenario = twr.load_scenario(SCENARIO)
    timed_run(scenario)  # warm-up: imports, the kernels' cache
    rows = []
    for i in range(o.repeats):
        s = timed_run(scenario)
        seen = "all" if s.steps_seen == s.steps_run else f"{s.steps_seen} of {s.steps_run}"
        rows.append(
            (
                i + 1,
                f"{1e3 * s.total:.0f}",
                f"{1e3 * s.physics:.0f}",
                f"{1e3 * s.inner:.0f}",
                f"{1e3 * s.outer:.0f}",
                f"{(s.inner + s.outer) / s.physics:.2f}",
                seen,
            )
        )
        log(f"run {i + 1}/{o.repeats}: {1e3 * s.total:.0f} ms")
    first = process.first_compiled_call_seconds()
    return (
        f"20 s {SCENARIO} `twr.simulate` on a plant built beforehand, ms; loop / physics is "
        "(inner + outer) / physics.\n\n"
        + report.table(
            (
                "run",
                "simulate",
                "mj_step",
                "inner loop",
                "outer loop",
                "loop / physics",
                "physics steps seen",
            ),
            rows,
        )
        + f"\n\nFirst call of a compiled function in a fresh process, its code cached: "
        f"{1e3 * first:.0f} ms."
    )
