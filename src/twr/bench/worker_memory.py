"""``twr bench worker-memory``: a sweep worker's resident memory over many runs.

A ``--runs``-run sweep of ``--duration`` s paper-1 runs (start postures in a 10 m x 10 m
box) streams through the local cluster (one worker per core) on MuJoCo's batch engine,
with the sweep's own chunking. Each worker's resident memory (VmRSS of its process) is
sampled every 0.2 s; the table gives its largest since the previous line against the
rows written. A worker whose memory grew with the runs would show it down the lines; the
verdict compares the last tenth of the runs with the second (the first holds the
workers' warm-up).
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
from pathlib import Path
from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log

BOX_M = (10.0, 10.0)
GROWTH_GOAL_MIB = 10.0
"""Flat: no worker's peak in the last tenth of the runs exceeds its peak in the second
tenth by more than this (a few MuJoCo arenas' worth, far below one leaked run per chunk)."""


def _rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return int(next(ln.split()[1] for ln in f if ln.startswith("VmRSS:"))) / 1024


def measure(runs: int, duration: float) -> tuple[float, list[int], list[list[float]]]:
    """Runs the sweep; returns its wall time s, the rows written at each tenth and each
    worker's largest resident memory (MiB) within that tenth."""
    from twr import config
    from twr.sweep import batch, cluster, store
    from twr.sweep import plan as sweep_plan
    from twr.sweep.stream import stream

    base = config.resolve("paper-1").replace(duration=duration)
    plan = sweep_plan.Plan(config.to_dict(base), runs, 0, BOX_M, (), "mujoco", None)
    samples: list[tuple[int, list[float]]] = []
    written = [0]
    with cluster.client(None, os.cpu_count() or 1, lambda: batch.warm_up(plan)) as client:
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
    step = max(1, runs // 10)
    marks, peaks = [], []
    for mark in range(step, runs + 1, step):
        seen = [rss for done, rss in samples if mark - step < done <= mark]
        if seen:
            marks.append(mark)
            peaks.append([max(r[w] for r in seen) for w in range(len(pids))])
    return wall, marks, peaks


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: the workers' memory at each tenth of the runs."""
    log(f"{o.runs} runs of {o.duration:g} s")
    wall, marks, peaks = measure(o.runs, o.duration)
    rows = [(f"{m:,}", ", ".join(f"{x:.1f}" for x in p)) for m, p in zip(marks, peaks, strict=True)]
    if len(peaks) >= 3:
        growth = max(last - second for last, second in zip(peaks[-1], peaks[1], strict=True))
        flat = (
            f"largest growth from the second tenth to the last: {growth:+.1f} MiB "
            f"(<= {GROWTH_GOAL_MIB:g} MiB: {report.verdict(growth <= GROWTH_GOAL_MIB)})"
        )
    else:
        flat = "too few samples to judge growth: a longer sweep (--runs) is needed"
    return (
        f"{o.runs:,} paper-1 runs of {o.duration:g} s on {os.cpu_count()} workers "
        f"(batch engine), {wall:.0f} s. Each worker's resident memory, MiB, its largest "
        f"within each tenth of the runs. {flat}.\n\n"
        + report.table(("rows written", "worker RSS, MiB"), rows)
    )
