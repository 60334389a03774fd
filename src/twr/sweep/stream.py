"""A sweep's runs on a Dask client: chunks submitted in a bounded window, rows written in
run order, a task whose workers died split into its runs and, at last, a row."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from twr.sweep.chunk import ChunkRunner, failed_row
from twr.sweep.plan import Plan
from twr.sweep.store import RowWriter

TASK_TARGET_S = 0.5
"""Work per task the chunking aims at by default, s: long beside what a task costs a
worker on Dask (BENCHMARKS.md, "Sweeps", `twr bench dask`), short beside a sweep, so that the tail
stays balanced."""

WINDOW_PER_THREAD = 2
"""Tasks in flight (or finished and waiting for an earlier one) per worker thread."""

_THREADS_ASKED_S = 1.0  # how often the cluster's worker threads are counted again


def stream(
    client: Any,
    plan: Plan,
    done: int,
    failed: int,
    writer: RowWriter,
    progress: Callable[[int, int], None] | None,
    runner: ChunkRunner,
    task_target_s: float = TASK_TARGET_S,
) -> None:
    """Runs runs ``done`` .. ``plan.n - 1`` on ``client`` with ``runner`` and appends
    their rows to ``writer`` in run order.

    At most :data:`WINDOW_PER_THREAD` tasks per worker thread of the cluster (counted
    again at most once a second: workers may join or leave) are in flight, and finished
    chunks that wait for an earlier one count against the same window, so the client's
    memory does not grow with the number of runs. A chunk holds one run until rows have
    said how long a run takes; then about ``task_target_s`` of work, and no more
    than a quarter of the remaining runs per worker thread. ``progress`` is called with
    (runs written, failed runs among them) as rows are written; ``failed`` counts the
    failures among the first ``done`` runs.
    """
    from distributed import as_completed

    threads, asked = 1, -math.inf  # worker threads of the cluster, and when last asked
    held: dict[int, list[dict[str, Any]]] = {}  # start -> rows, finished out of order
    tasks = as_completed()
    in_flight: dict[Any, tuple[int, int]] = {}
    next_start = done  # the first run not yet submitted
    run_s: list[float] = [0.0, 0]  # wall time of finished runs, and their number

    def size() -> int:
        balanced = math.ceil((plan.n - next_start) / (4 * threads))  # even at the tail
        if not run_s[1]:
            return 1  # until a run has said how long runs take
        return max(1, min(balanced, round(task_target_s / max(run_s[0] / run_s[1], 1e-6))))

    def submit(start: int, stop: int) -> None:
        fut = client.submit(runner, plan, start, stop, pure=False)
        in_flight[fut] = (start, stop)
        tasks.add(fut)

    def fill() -> None:
        nonlocal next_start, threads, asked
        if time.monotonic() - asked > _THREADS_ASKED_S:
            threads, asked = max(1, sum(client.nthreads().values())), time.monotonic()
        while next_start < plan.n and len(in_flight) + len(held) < WINDOW_PER_THREAD * threads:
            stop = min(plan.n, next_start + size())
            submit(next_start, stop)
            next_start = stop

    retried: set[int] = set()
    fill()
    for fut in tasks:
        start, stop = in_flight.pop(fut)
        try:
            rows = fut.result()
        except Exception as exc:  # the task itself failed: its workers died running it
            if stop - start > 1:  # alone, the innocent runs of the chunk come back
                for i in range(start, stop):
                    submit(i, i + 1)
                continue
            if start not in retried:
                # A run queued on a worker that another run kept killing is charged with
                # those deaths too: once more, alone, it comes back if it is innocent.
                retried.add(start)
                submit(start, stop)
                continue
            lost = type(exc).__name__ == "KilledWorker"
            why = "every worker that ran it died" if lost else str(exc)
            rows = [failed_row(plan, start, f"worker lost: {type(exc).__name__} ({why})")]
        fut.release()
        if start >= done:  # a run written already is not written again
            held[start] = rows
        while done in held:
            rows = held.pop(done)
            writer.write(rows)
            done += len(rows)
            failed += sum(not r["success"] for r in rows)
            for r in rows:
                if r.get("wall_time_s") is not None:
                    run_s[0] += r["wall_time_s"]
                    run_s[1] += 1
            if progress is not None:
                progress(done, failed)
        fill()
