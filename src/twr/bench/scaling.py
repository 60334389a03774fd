"""``twr bench scaling``: how ``twr sweep`` scales over the cores.

The same sweep, ``--runs`` paper-1 runs (20 s at 1 ms) from starts in a 1 m x 1 m box,
on 1, 2, ... local Dask workers up to one per core: physics steps of all runs over the
sweep's wall time (the local cluster's start included), and the speed-up over one worker.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log

BOX_M = (1.0, 1.0)


def sweep_steps_per_second(runs: int, workers: int) -> float:
    """Returns the physics steps/s of a sweep of ``runs`` on ``workers`` local workers."""
    import twr
    from twr.core import timing
    from twr.sweep.run import run_sweep  # the sweep's entry point in Python

    scenario = twr.load_scenario("paper-1")
    result = run_sweep(scenario, runs, box=BOX_M, workers=workers)
    dt = scenario.simulation.timestep
    steps = sum(
        timing.nearest_steps(r["duration_s"], dt)
        for r in result.rows
        if r["duration_s"] is not None
    )
    return steps / result.summary["wall_time_s"]


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per worker count."""
    cores = os.cpu_count() or 1
    sweep_steps_per_second(2, 1)  # warm-up: imports, the kernels' cache
    rates, rows = [], []
    for workers in range(1, cores + 1):
        rates.append(sweep_steps_per_second(o.runs, workers))
        rows.append((workers, f"{rates[-1]:,.0f}", f"{rates[-1] / rates[0]:.2f}"))
        log(f"{workers} worker(s): {rates[-1]:,.0f} steps/s")
    return (
        f"{o.runs} paper-1 runs of 20 s per sweep, {cores} cores; the cluster's start "
        "included.\n\n" + report.table(("workers", "physics steps/s", "speed-up"), rows)
    )
