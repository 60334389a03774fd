"""Peak memory of `twr sweep` against the number of runs (BENCHMARKS.md, issue 5).

Usage: .venv/bin/python scripts/bench_sweep_memory.py N [OUT_DIR]

Runs paper-1 (feedforward) from start postures in a 10 m x 10 m box, all cores, and
prints N, wall time, success rate and the peak RSS of the parent (VmHWM) and of the
largest worker (getrusage; ru_maxrss is in KiB on Linux). Run each N in a fresh process.
"""

import resource
import sys

from twr import scenario as sc
from twr.sweep import run_sweep


def main() -> None:
    n = int(sys.argv[1])
    out = sys.argv[2] if len(sys.argv) > 2 else None
    base = sc.BUILTIN["paper-1"][1].with_controller(kind="feedforward")
    result = run_sweep(base, n, seed=0, box=(10.0, 10.0), out=out)
    # VmHWM, not RUSAGE_SELF: Linux carries ru_maxrss across exec (a process started
    # from a larger one would report that one's size).
    with open("/proc/self/status") as f:
        parent = int(next(ln.split()[1] for ln in f if ln.startswith("VmHWM:"))) / 1024
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    s = result.summary
    print(
        f"n={n} wall={s['wall_time_s']:.1f}s success={s['success_rate']:.3f} "
        f"parent_peak_rss={parent:.1f}MiB worker_peak_rss={child:.1f}MiB"
    )


if __name__ == "__main__":
    main()
