"""Peak memory of `twr sweep` against the number of runs (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_sweep_memory.py N [OUT_DIR]

Runs paper-1 (feedforward) from start postures in a 10 m x 10 m box, all cores, and
prints N, wall time, success rate and the peak RSS of the parent and of the largest
worker (getrusage: the workers are forked, and ru_maxrss is in KiB on Linux). Run
each N in a fresh process.
"""

import resource
import sys

from twr import scenario as sc
from twr.sweep import run_sweep


def main() -> None:
    n = int(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else None
    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["controller"]["kind"] = "feedforward"
    s = run_sweep(sc.from_dict(doc), n, seed=0, box=(10.0, 10.0), out=out).summary
    parent = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(
        f"n={n} wall={s['wall_time_s']:.1f}s success={s['success_rate']:.3f} "
        f"parent_peak_rss={parent:.1f}MiB worker_peak_rss={child:.1f}MiB"
    )


if __name__ == "__main__":
    main()
