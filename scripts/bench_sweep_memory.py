"""Peak memory of the `twr sweep` client against the number of runs (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_sweep_memory.py N OUT_DIR [--plant P] [--duration S]

Runs paper-1 (feedforward) from start postures in a 10 m x 10 m box on the local Dask
cluster and prints N, wall time, success rate, the client's largest RSS while rows
stream in (sampled at each written chunk) and its peak RSS over the whole command,
the summary, TOMLs and plot included (getrusage; ru_maxrss is in KiB on Linux). Run
each N in a fresh process:
scripts/bench_dask.py runs 1,000 and 10,000 kinematic runs of 0.5 s.
"""

import argparse
import os
import resource

from twr import config as sc
from twr.sweep.run import run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("n", type=int, help="runs")
    parser.add_argument("out", help="output folder")
    parser.add_argument("--plant", default="mujoco", help="mujoco or kinematic")
    parser.add_argument("--duration", type=float, default=None, help="run duration, s")
    args = parser.parse_args()
    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["controller"]["kind"] = "feedforward"
    if args.duration is not None:
        doc["duration"] = args.duration
    page = os.sysconf("SC_PAGE_SIZE")
    streaming = [0]

    def sample(done: int, failed: int) -> None:
        with open("/proc/self/statm") as f:
            streaming[0] = max(streaming[0], int(f.read().split()[1]) * page)

    s = run_sweep(
        sc.from_dict(doc), args.n, seed=0, box=(10.0, 10.0), out=args.out, plant=args.plant,
        progress=sample,
    ).summary  # fmt: skip
    parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"n={args.n} wall={s['wall_time_s']:.1f}s success={s['success_rate']:.3f} "
        f"streaming_rss={streaming[0] / 2**20:.1f}MiB parent_peak_rss={parent:.1f}MiB"
    )


if __name__ == "__main__":
    main()
