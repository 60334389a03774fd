"""``twr bench dask``: ``twr sweep`` on Dask, measured in one run.

- the local cluster's start (one forked worker per core, the parent's warm-up included);
- a task's overhead: :data:`TASKS` trivial tasks through a window of two per worker, as
  the sweep keeps, in ms of a worker's time (the wall time per task times the workers);
- throughput: ``--runs`` paper-1 runs (the paper's law, 20 s at 1 ms) streamed on the
  running cluster (its start excluded), physics steps/s over single-thread bare
  ``mj_step`` measured just before, paired per repeat;
- a killed worker: a ``--scheduler`` sweep of :data:`KILL_RUNS` 0.5 s runs on two
  ``dask worker`` processes, one killed once rows arrive: rows lost and duplicated.

The client's memory over many runs is ``twr bench sweep-memory``.
"""

from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from twr.bench import physics, report
from twr.bench.registry import Log

# twr.sweep's own pieces, as `twr sweep` puts them together: the plan of the runs (which
# holds the scenario as a document), the cluster, a task of runs, the stream of rows.
from twr.config import to_dict
from twr.sweep import chunk, cluster, store
from twr.sweep.plan import Plan
from twr.sweep.stream import stream

TASKS = 1000
KILL_RUNS = 40
GOALS = {"start_s": 3.0, "throughput_ratio": 1.5}  # cluster start <=, sweep / bare >=
_DASK = Path(sys.executable).parent / "dask"  # the dask command of this environment


def _noop(x: int) -> int:
    return x


def _plan(runs: int) -> tuple[Plan, int]:
    """Returns the plan of ``runs`` paper-1 runs of 20 s and the physics steps of all."""
    import twr
    from twr.core import timing

    base = twr.load_scenario("paper-1").replace(duration=20.0)
    steps = runs * timing.run_steps(base.duration, base.simulation.timestep)
    return Plan(to_dict(base), runs, 0, (1.0, 1.0), (), "mujoco", None), steps


def _task_overhead_s(client: Any, workers: int) -> float:
    from distributed import as_completed

    client.gather(client.map(_noop, range(2 * workers), pure=False))  # the workers warm
    window = 2 * workers
    tasks = as_completed()
    t0 = time.perf_counter()
    for i in range(window):
        tasks.add(client.submit(_noop, i, pure=False))
    submitted = window
    for _ in tasks:
        if submitted < TASKS:
            tasks.add(client.submit(_noop, submitted, pure=False))
            submitted += 1
    return (time.perf_counter() - t0) / TASKS * workers


def throughput(runs: int, workers: int, repeats: int, log: Log) -> dict[str, Any]:
    """Returns the cluster's start s, a task's overhead s (of a worker's time), the steps of
    a sweep, and per repeat the steps/s of bare ``mj_step`` and of the sweep."""
    plan, steps = _plan(runs)
    figures: dict[str, Any] = {"steps": steps, "bare": [], "dask": []}
    t0 = time.perf_counter()
    with cluster.client(None, min(workers, runs), lambda: chunk.warm_up(plan)) as client:
        figures["start"] = time.perf_counter() - t0
        figures["overhead"] = _task_overhead_s(client, workers)
        for i in range(repeats):
            figures["bare"].append(physics.bare_steps_per_second())
            with tempfile.TemporaryDirectory() as tmp:
                out = store.RowWriter(Path(tmp) / store.CSV_FILE)
                out.start(plan.columns, fresh=True)
                t0 = time.perf_counter()
                stream(client, plan, 0, 0, out, None, chunk.run_chunk)
                figures["dask"].append(steps / (time.perf_counter() - t0))
                out.close()
            log(f"repeat {i + 1}/{repeats}: sweep {figures['dask'][-1]:,.0f} steps/s")
    return figures


def lost_and_duplicated(n: int, runs: Sequence[int]) -> tuple[int, int]:
    """Returns (runs of 0..n-1 missing from ``runs``, rows of ``runs`` beyond one per run)."""
    return len(set(range(n)) - set(runs)), len(runs) - len(set(runs))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def killed_worker_rows(n: int = KILL_RUNS) -> tuple[int, int]:
    """Returns (rows lost, rows duplicated) of a ``--scheduler`` sweep of n 0.5 s runs when
    one of its two ``dask worker`` processes is killed after some rows arrived."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [str(_DASK), *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        procs.append(proc)
        return proc

    try:
        port = address.rsplit(":", 1)[1]
        start("scheduler", "--host", "127.0.0.1", "--port", port, "--dashboard-address", ":0")
        workers = [
            start("worker", address, "--nthreads", "1", "--dashboard-address", ":0")
            for _ in range(2)
        ]
        time.sleep(1.0)
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            cmd = [
                sys.executable,
                "-m",
                "twr",
                "sweep",
                "paper-1",
                "--n",
                str(n),
                "--box",
                "4",
                "4",
                "--duration",
                "0.5",
                "--out",
                str(out),
                "--scheduler",
                address,
            ]
            sweep = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            path = out / store.CSV_FILE
            while sweep.poll() is None and not (path.exists() and path.read_text().count("\n") > 5):
                time.sleep(0.05)
            os.killpg(workers[0].pid, signal.SIGKILL)
            if sweep.wait(120) != 0:
                raise RuntimeError(sweep.stderr.read().decode())
            runs = [int(r["run"]) for r in csv.DictReader(path.open())]
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return lost_and_duplicated(n, runs)


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: one row per figure."""
    workers = os.cpu_count() or 1
    f = throughput(o.runs, workers, o.repeats, log)
    ratios = report.paired_ratios(f["dask"], f["bare"])
    lost, duplicated = killed_worker_rows()
    rows = [
        (
            f"local cluster start, {workers} workers",
            f"{f['start']:.2f} s",
            f"<= {GOALS['start_s']:g} s: {report.verdict(f['start'] <= GOALS['start_s'])}",
        ),
        ("task overhead, of a worker's time", f"{1e3 * f['overhead']:.1f} ms", ""),
        (
            f"sweep of {o.runs} paper-1 runs (20 s), cluster start excluded / bare `mj_step`",
            f"{report.ratio_text(ratios)} (sweep {report.median(f['dask']):,.0f}, bare "
            f"{report.median(f['bare']):,.0f} steps/s)",
            f">= {GOALS['throughput_ratio']:g}: "
            + report.verdict(report.median(ratios) >= GOALS["throughput_ratio"]),
        ),
        (
            f"a killed worker, {KILL_RUNS} runs: rows lost, duplicated",
            f"{lost}, {duplicated}",
            "0, 0: " + report.verdict(lost == 0 and duplicated == 0),
        ),
    ]
    return f"Median of {o.repeats} back-to-back pairs for the throughput.\n\n" + report.table(
        ("figure", "measured", "goal"), rows
    )
