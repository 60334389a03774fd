"""Figures of MuJoCo's batch engine in twr (BENCHMARKS.md), each against single-thread bare
``mj_step`` (``twr.bench.perf.bare_steps_per_second``, the robot at rest, 1 ms), measured
just before and just after it:

- ``sweep``: ``twr.sweep.run.run_sweep("paper-1", RUNS, box=(1, 1))`` on the local
  cluster (one worker per core), physics steps of all runs per second of the sweep's
  wall time, the cluster's start included; c / a, and a2 (one bare ``mj_step`` process
  per core, all at once, over one alone: ``twr.bench.perf.parallel_bare_scaling``);
- ``env``: ``gymnasium.make_vec("twr/Tracking-v0", num_envs=N)`` on paper-1, actions
  (0.5, 0), physics steps per second over 200 vector steps after 20 of warm-up;
- ``memory``: a RUNS-run sweep of DURATION s paper-1 runs on the local cluster, the
  workers' resident memory (VmRSS) sampled every 0.2 s, printed against the rows written.

    .venv/bin/python scripts/bench_batch.py sweep [--runs 256] [--repeats 3]
    .venv/bin/python scripts/bench_batch.py env [--envs 64] [--threads 0] [--repeats 3]
    .venv/bin/python scripts/bench_batch.py memory [--runs 10000] [--duration 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from twr.bench.perf import bare_steps_per_second, parallel_bare_scaling

_BARE_STEPS = 60000


def _bare() -> float:
    return bare_steps_per_second(_BARE_STEPS)


def sweep(runs: int, repeats: int) -> None:
    from twr.sweep.run import run_sweep

    run_sweep("paper-1", 2, box=(1.0, 1.0))  # warm-up: imports, numba's cache
    ratios = []
    for i in range(repeats):
        a0 = _bare()
        t0 = time.perf_counter()
        result = run_sweep("paper-1", runs, seed=i, box=(1.0, 1.0))
        wall = time.perf_counter() - t0
        a = 0.5 * (a0 + _bare())
        steps = sum(round(r["duration_s"] / 0.001) for r in result.rows)
        c = steps / wall
        ratios.append(c / a)
        failed = sum(not r["success"] for r in result.rows)
        print(
            f"repeat {i + 1}: c {c:,.0f} steps/s ({wall:.1f} s, cluster start included, "
            f"{failed} failed), a {a:,.0f}; c / a {c / a:.2f}"
        )
    low, high = min(ratios), max(ratios)
    print(f"c / a median {statistics.median(ratios):.2f} (range {low:.2f}-{high:.2f})")
    print(f"a2 {parallel_bare_scaling():.2f}")


def env(envs: int, threads: int, repeats: int) -> None:
    import gymnasium as gym

    import twr

    warnings.simplefilter("ignore")
    vec = gym.make_vec(twr.ENV_ID, num_envs=envs, scenario="paper-1", num_threads=threads)
    vec.reset(seed=0)
    actions = np.tile([0.5, 0.0], (envs, 1))
    per_step = envs * 10  # physics steps of one vector step: 10 ms periods of 1 ms steps
    for _ in range(20):
        vec.step(actions)
    ratios = []
    for i in range(repeats):
        a0 = _bare()
        t0 = time.perf_counter()
        for _ in range(200):
            vec.step(actions)
        rate = 200 * per_step / (time.perf_counter() - t0)
        a = 0.5 * (a0 + _bare())
        ratios.append(rate / a)
        print(f"repeat {i + 1}: {rate:,.0f} physics steps/s, a {a:,.0f}; ratio {rate / a:.2f}")
    print(f"{envs} envs: ratio median {statistics.median(ratios):.2f}")


def _rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        return int(next(ln.split()[1] for ln in f if ln.startswith("VmRSS:"))) / 1024


def memory(runs: int, duration: float) -> None:
    from twr.config import scenario as sc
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
    sub = parser.add_subparsers(dest="figure", required=True)
    p = sub.add_parser("sweep")
    p.add_argument("--runs", type=int, default=256)
    p.add_argument("--repeats", type=int, default=3)
    p = sub.add_parser("env")
    p.add_argument("--envs", type=int, default=64)
    p.add_argument("--threads", type=int, default=0, help="the batch's threads (0: all)")
    p.add_argument("--repeats", type=int, default=3)
    p = sub.add_parser("memory")
    p.add_argument("--runs", type=int, default=10000)
    p.add_argument("--duration", type=float, default=2.0, help="simulated s per run")
    args = parser.parse_args()
    if args.figure == "sweep":
        sweep(args.runs, args.repeats)
    elif args.figure == "env":
        env(args.envs, args.threads, args.repeats)
    else:
        memory(args.runs, args.duration)


if __name__ == "__main__":
    main()
