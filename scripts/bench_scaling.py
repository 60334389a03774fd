"""How ``twr sweep`` scales over the cores: the same sweep on 1, 2, ... local Dask workers.

Runs ``run_sweep('paper-1', N, box=(1, 1))`` (20 s runs at 1 ms) once per worker
count, and prints physics steps per second of each (all runs' steps over the sweep's
wall time, the local cluster's start included) and the speed-up over one worker.

    .venv/bin/python scripts/bench_scaling.py [--robots 64]
"""

from __future__ import annotations

import argparse
import os

from twr.sweep.run import run_sweep

_STEPS = 20000  # physics steps of one run: 20 s at 1 ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=64, help="runs of each sweep")
    n = parser.parse_args().robots
    cores = os.cpu_count() or 1
    run_sweep("paper-1", 2, box=(1.0, 1.0), workers=1)  # warm-up: imports, caches
    print(f"{n} runs of paper-1 x {_STEPS} steps, {cores} cores")
    walls = []
    for workers in range(1, cores + 1):
        walls.append(
            run_sweep("paper-1", n, box=(1.0, 1.0), workers=workers).summary["wall_time_s"]
        )
        rate = n * _STEPS / walls[-1]
        print(f"{workers} worker(s) {rate:>11,.0f} steps/s ({walls[0] / walls[-1]:.2f}x)")


if __name__ == "__main__":
    main()
