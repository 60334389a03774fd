"""Figures of ``twr sweep`` on Dask (BENCHMARKS.md), all measured in one run:

- local cluster start (2 forked workers, the parent's warm-up included), s;
- per-task overhead: trivial tasks through the sweep's window of 2 per thread, ms of a
  worker's time (the wall time per task times the workers);
- sweep throughput, physics steps/s of paper-1 runs (the paper's law, 20 s at 1 ms) on the
  local cluster without its start, over single-thread bare ``mj_step``
  (``twr.bench.perf.bare_steps_per_second``) and, with ``--baseline``, over the process pool
  ``twr sweep`` had before Dask (its sweep.py saved to a file, see below);
- client peak RSS of a 1,000- and a 10,000-run sweep of 0.5 s kinematic runs, each in a
  fresh process (scripts/bench_sweep_memory.py);
- rows lost and duplicated when one of two ``dask worker`` processes is killed mid-sweep.

    git show COMMIT:src/twr/sweep.py > /tmp/old_sweep.py
    git show COMMIT:src/twr/sweep_report.py > /tmp/old_sweep_report.py
    sed -i 's/from twr.sweep.report import/from old_sweep_report import/' /tmp/old_sweep.py
    .venv/bin/python scripts/bench_dask.py [--runs 16] [--baseline /tmp/old_sweep.py]
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from twr import config as sc
from twr.bench.perf import bare_steps_per_second
from twr.sweep import plan as sweep_plan
from twr.sweep import run as sweep

HERE = Path(__file__).resolve().parent
BIN = Path(sys.executable).parent


def _base(duration: float) -> sc.Scenario:
    return sc.resolve("paper-1").replace(duration=duration)


def _noop(x: int) -> int:
    return x


def _old_sweep(path: Path) -> Any:
    """Returns the module of the sweep.py at ``path`` (the process pool's)."""
    sys.path.insert(0, str(path.parent))
    spec = importlib.util.spec_from_file_location("old_sweep", path)
    old = importlib.util.module_from_spec(spec)
    sys.modules["old_sweep"] = old
    spec.loader.exec_module(old)
    return old


def throughput(runs: int, workers: int, repeats: int, baseline: Path | None) -> dict:
    """Returns the cluster's start s, a task's overhead s, and per repeat the steps/s of
    bare mj_step, of the sweep on the local cluster (its start excluded) and, with a
    baseline, of the same sweep on its process pool (its start included), measured
    back to back within each repeat."""
    from distributed import as_completed

    base = _base(20.0)
    steps = runs * round(base.duration / base.simulation.timestep)
    plan = sweep_plan.Plan(sc.to_dict(base), runs, 0, (1.0, 1.0), (), "mujoco", None)
    old = _old_sweep(baseline) if baseline is not None else None
    if old is not None:  # its warm-up, as for the cluster's first sweep below
        old.run_sweep(base.replace(duration=0.5), workers, box=(1.0, 1.0), workers=workers)
    figures: dict[str, Any] = {"steps": steps, "bare": [], "dask": [], "pool": []}
    t0 = time.perf_counter()
    with sweep._client(None, workers, plan) as client:
        figures["start"] = time.perf_counter() - t0
        client.gather(client.map(_noop, range(2 * workers), pure=False))  # tasks warm
        tasks, window, count = as_completed(), 2 * workers, 1000
        t0 = time.perf_counter()
        for i in range(window):
            tasks.add(client.submit(_noop, i, pure=False))
        submitted = window
        for _ in tasks:
            if submitted < count:
                tasks.add(client.submit(_noop, submitted, pure=False))
                submitted += 1
        # what a task costs a worker's timeline: the wall time per task times the workers
        figures["overhead"] = (time.perf_counter() - t0) / count * workers
        for _ in range(repeats):
            figures["bare"].append(bare_steps_per_second())
            with tempfile.TemporaryDirectory() as tmp:
                out = sweep._Csv(Path(tmp) / "sweep.csv")
                out.start(plan.columns, fresh=True)
                t0 = time.perf_counter()
                sweep._stream(client, plan, 0, 0, out, None)
                figures["dask"].append(steps / (time.perf_counter() - t0))
                out.close()
            if old is not None:
                t0 = time.perf_counter()
                old.run_sweep(base, runs, box=(1.0, 1.0), workers=workers)
                figures["pool"].append(steps / (time.perf_counter() - t0))
    return figures


def memory_mib(n: int) -> tuple[float, float]:
    """Returns the client's (largest RSS while rows stream in, peak RSS), MiB, of an
    n-run kinematic sweep in a fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(
            [sys.executable, HERE / "bench_sweep_memory.py", str(n), tmp, "--plant",
             "kinematic", "--duration", "0.5"],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
    fields = dict(w.split("=") for w in proc.stdout.split())
    return tuple(float(fields[k].removesuffix("MiB")) for k in ("streaming_rss", "parent_peak_rss"))


def killed_worker_rows(n: int = 40) -> tuple[int, int]:
    """Returns (rows lost, rows duplicated) of a --scheduler sweep of n 0.5 s MuJoCo runs
    when one of its two ``dask worker`` processes is killed after some rows arrived."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    procs = []

    def start(*args: str) -> subprocess.Popen:
        proc = subprocess.Popen(
            [str(BIN / "dask"), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True,
        )  # fmt: skip
        procs.append(proc)
        return proc

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", ":0")
        workers = [
            start("worker", address, "--nthreads", "1", "--dashboard-address", ":0")
            for _ in range(2)
        ]
        from distributed import Client

        time.sleep(1.0)
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp)
            cmd = [sys.executable, "-m", "twr", "sweep", "paper-1", "--n", str(n), "--box", "4",
                   "4", "--duration", "0.5", "--out", str(out), "--scheduler", address]  # fmt: skip
            sweep_proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            path = out / "sweep.csv"
            while sweep_proc.poll() is None and not (
                path.exists() and path.read_text().count("\n") > 5
            ):
                time.sleep(0.05)
            os.killpg(workers[0].pid, signal.SIGKILL)
            if sweep_proc.wait(120) != 0:
                raise RuntimeError(sweep_proc.stderr.read().decode())
            runs = [int(r["run"]) for r in csv.DictReader(path.open())]
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return len(set(range(n)) - set(runs)), len(runs) - len(set(runs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16, help="paper-1 runs of the throughput sweep")
    parser.add_argument("--repeats", type=int, default=3, help="back-to-back pairs, median taken")
    parser.add_argument("--baseline", type=Path, help="sweep.py of the process pool to compare")
    parser.add_argument("--no-memory", action="store_true", help="skip the 10,000-run sweeps")
    args = parser.parse_args()
    workers = os.cpu_count() or 1
    f = throughput(args.runs, workers, args.repeats, args.baseline)
    med = statistics.median
    print(f"{workers} cores; sweeps of {args.runs} paper-1 runs (20 s at 1 ms), {f['steps']} steps")
    print(f"local cluster start             {f['start']:.2f} s (goal <= 3 s)")
    print(f"task overhead                   {1000 * f['overhead']:.1f} ms of a worker's time")
    dask = ", ".join(f"{r:,.0f}" for r in f["dask"])
    bare = ", ".join(f"{r:,.0f}" for r in f["bare"])
    print(f"Dask sweep, steps/s             {dask} (cluster start excluded)")
    print(f"bare mj_step, one thread        {bare}")
    ratios = [d / b for d, b in zip(f["dask"], f["bare"], strict=True)]
    print(
        f"Dask sweep / bare mj_step       {med(ratios):.2f}, median of "
        f"{ratios_text(ratios)} (goal >= 1.5)"
    )
    if f["pool"]:
        pool = ", ".join(f"{r:,.0f}" for r in f["pool"])
        print(f"process pool sweep, steps/s     {pool} (its start included)")
        ratios = [d / p for d, p in zip(f["dask"], f["pool"], strict=True)]
        print(
            f"Dask sweep / process pool       {med(ratios):.2f}, median of "
            f"{ratios_text(ratios)} (goal >= 0.9)"
        )
    if not args.no_memory:
        for n in (1000, 10000):
            streaming, peak = memory_mib(n)
            print(
                f"client RSS, {n:>6,} runs          {streaming:.0f} MiB streaming, "
                f"{peak:.0f} MiB peak with the summary (goal <= 300, flat)"
            )
    lost, duplicated = killed_worker_rows()
    print(f"killed worker: rows lost {lost}, duplicated {duplicated} (goal 0, 0)")


def ratios_text(ratios: list[float]) -> str:
    return ", ".join(f"{r:.2f}" for r in ratios)


if __name__ == "__main__":
    main()
