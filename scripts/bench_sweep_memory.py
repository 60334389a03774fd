"""Peak memory of the `twr sweep` client against the number of runs (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_sweep_memory.py N OUT_DIR [--plant P] [--duration S]

Runs paper-1 (feedforward) from start postures in a 10 m x 10 m box on the local Dask
cluster and prints N, wall time, success rate and the peak RSS of this process, the
client (getrusage; ru_maxrss is in KiB on Linux). Run each N in a fresh process:
scripts/bench_dask.py runs 1,000 and 10,000 kinematic runs of 0.5 s.
"""

import argparse
import resource

from twr import scenario as sc
from twr.sweep import run_sweep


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
    s = run_sweep(
        sc.from_dict(doc), args.n, seed=0, box=(10.0, 10.0), out=args.out, plant=args.plant
    ).summary
    parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"n={args.n} wall={s['wall_time_s']:.1f}s success={s['success_rate']:.3f} "
        f"parent_peak_rss={parent:.1f}MiB"
    )


if __name__ == "__main__":
    main()
