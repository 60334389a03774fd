"""How the batched closed loop scales over the cores: threads of one process or processes.

Runs ``twr.batch.run_batch`` on N paper-1 robots (starts spread over 1 m, 20 s each):
once on one thread, once on all cores' threads in one process, and once as one
process per core, each with N / cores robots on one thread (what ``twr sweep`` does).
Prints physics steps per second of each and the speed-ups over one thread.

    .venv/bin/python scripts/bench_scaling.py [--robots 64]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor

from twr import compiled
from twr import scenario as sc
from twr.batch import run_batch

_STEPS = 20000  # 20 s at 1 ms


def _robots(n: int, offset: int = 0) -> list[sc.Scenario]:
    base = sc.resolve("paper-1")
    out = []
    for i in range(offset, offset + n):
        start = (1.0 + 0.03 * (i % 33), 1.0 - 0.02 * (i % 29), math.pi / 2 + 0.1 * i)
        robot = dataclasses.replace(base.robot, start=start)
        out.append(dataclasses.replace(base, name=f"robot-{i}", robot=robot))
    return out


def _run(n: int, offset: int, nthread: int) -> float:
    """Returns the wall time of one run_batch call, s."""
    group = _robots(n, offset)
    t0 = time.perf_counter()
    run_batch(group, nthread=nthread)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=64)
    args = parser.parse_args()
    n, cores = args.robots, os.cpu_count() or 1
    compiled.load()  # built before the pool forks
    _run(2, 0, 1)  # warm-up
    one = _run(n, 0, 1)
    threads = _run(n, 0, cores)
    with ProcessPoolExecutor(max_workers=cores) as pool:
        list(pool.map(_run, [2] * cores, [0] * cores, [1] * cores))  # warm-up the workers
        t0 = time.perf_counter()
        parts = [n * k // cores for k in range(cores + 1)]
        sizes = [b - a for a, b in zip(parts[:-1], parts[1:], strict=True)]
        list(pool.map(_run, sizes, parts[:-1], [1] * cores))
        processes = time.perf_counter() - t0
    steps = n * _STEPS
    print(f"{n} robots x {_STEPS} steps, {cores} cores")
    for label, wall in (
        ("1 thread", one),
        (f"{cores} threads, 1 process", threads),
        (f"{cores} processes, 1 thread each", processes),
    ):
        print(f"{label:32s} {steps / wall:>9,.0f} steps/s ({one / wall:.2f}x)")


if __name__ == "__main__":
    main()
