"""A sweep worker's resident memory over many runs on MuJoCo's batch engine (BENCHMARKS.md).

A RUNS-run sweep of DURATION s paper-1 runs (start postures in a 10 m x 10 m box) streams
through the local cluster (one worker per core) with the sweep's own chunking; the
workers' resident memory (VmRSS of each worker process) is sampled every 0.2 s and
printed, its largest since the previous line, against the rows written. A worker whose
memory grew with the runs would show it down the lines.

    .venv/bin/python scripts/bench_worker_memory.py [--runs 10000] [--duration 2]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path


def _rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return int(next(ln.split()[1] for ln in f if ln.startswith("VmRSS:"))) / 1024


def memory(runs: int, duration: float) -> None:
    from twr import config as sc
    from twr.sweep import batch, cluster, store
    from twr.sweep import plan as sweep_plan
    from twr.sweep.stream import stream

    base = sc.resolve("paper-1").replace(duration=duration)
    plan = sweep_plan.Plan(sc.to_dict(base), runs, 0, (10.0, 10.0), (), "mujoco", None)
    cores = os.cpu_count() or 1
    samples: list[tuple[int, list[float]]] = []
    written = [0]
    with cluster.client(None, cores, lambda: batch.warm_up(plan)) as client:
        pids = sorted(client.run(os.getpid).values())
        stop = threading.Event()

        def sample() -> None:
            while not stop.is_set():
                samples.append((written[0], [_rss_mib(p) for p in pids]))
                stop.wait(0.2)

        sampler = threading.Thread(target=sample, daemon=True)
        sampler.start()
        with tempfile.TemporaryDirectory() as tmp:
            writer = store.RowWriter(Path(tmp) / store.CSV_FILE)
            writer.start(plan.columns, fresh=True)
            t0 = time.perf_counter()
            stream(
                client, plan, 0, 0, writer, lambda done, failed: written.__setitem__(0, done),
                batch.run_chunk_batched, batch.TASK_TARGET_S,
            )  # fmt: skip
            wall = time.perf_counter() - t0
            writer.close()
        stop.set()
        sampler.join()
    print(f"{runs} runs of {duration:g} s on {cores} workers, {wall:.0f} s")
    print("rows written | worker RSS, MiB (largest since the previous line)")
    step = max(1, runs // 10)
    for mark in range(step, runs + 1, step):
        seen = [rss for done, rss in samples if mark - step < done <= mark]
        if seen:
            peak = [max(r[w] for r in seen) for w in range(len(pids))]
            print(f"{mark:>12,} | " + ", ".join(f"{x:.1f}" for x in peak))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10000)
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    args = parser.parse_args()
    memory(args.runs, args.duration)


if __name__ == "__main__":
    main()
