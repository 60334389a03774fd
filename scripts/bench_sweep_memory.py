"""Peak memory of `twr sweep` against the number of runs (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_sweep_memory.py N [OUT_DIR]

Runs paper-1 (feedforward) from start postures in a 10 m x 10 m box, all cores, and
prints N, wall time, success rate and the peak RSS of the parent (VmHWM) and of the
largest worker (getrusage; ru_maxrss is in KiB on Linux). Run each N in a fresh process.
"""

import sys

from twr.bench import memory_sweep


def main() -> None:
    n = int(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else None
    wall, success, parent, child = memory_sweep(n, out)
    print(
        f"n={n} wall={wall:.1f}s success={success:.3f} "
        f"parent_peak_rss={parent:.1f}MiB worker_peak_rss={child:.1f}MiB"
    )


if __name__ == "__main__":
    main()
