"""``twr sweep``: Monte Carlo over initial postures of TWR-A and scenario parameters, on Dask.

Each run is the base scenario with

- TWR-A's start drawn uniformly in a ``--box X Y`` (m) centred on TWR-B's start,
  with a uniform heading in [-180, 180) deg (the initial speed stays the base's);
- each ``--vary FIELD=LOW:HIGH`` drawn uniformly in [LOW, HIGH] (``FIELD`` a dotted
  scenario field such as ``mismatch.chassis_mass_scale`` or ``push.0.force_n``), then
  put on the field's grid (:func:`twr.sweep.plan.quantize`);
- its own ``seed`` (for sensor noise).

Run ``i`` draws from ``numpy.random.default_rng([seed, i])`` alone
(:func:`twr.sweep.plan.draw_run`), so its row depends on the sweep seed and its index,
never on the cluster, the worker count or the chunking. The runs go to a Dask cluster
(:mod:`twr.sweep.cluster`) as tasks of contiguous runs, stepped together on MuJoCo's batch
engine where they can be (:func:`twr.sweep.batch.run_chunk_batched`); a run never raises:
a fall, an exception or a run longer than ``--run-timeout`` is a row with its reason.

The client keeps a bounded window of tasks in flight and appends each finished chunk's
rows to ``sweep.csv`` in run order (:mod:`twr.sweep.stream`, :mod:`twr.sweep.store`), so
that the CSV is always the runs 0..k-1, whole; ``--resume`` continues from there once
``sweep.json`` shows the command is the same. A worker that dies has its tasks run again
elsewhere by the scheduler; a row whose run was written already is not written again.
See docs/sweep.md.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from twr import config as sc
from twr.core.errors import ConfigError
from twr.sweep import batch, cluster, options, store
from twr.sweep.plan import Plan, Vary, check_vary, draw_run, parse_vary
from twr.sweep.report import OUTPUT_FILES, write_outputs
from twr.sweep.result import SweepResult
from twr.sweep.stream import stream


def run_sweep(
    scenario: sc.Scenario | str,
    n: int,
    seed: int = 0,
    box: Sequence[float] | None = None,
    vary: Sequence[Vary | str] = (),
    out: str | Path | None = None,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    *,
    plant: str = "mujoco",
    scheduler: str | None = None,
    run_timeout: float | None = None,
    resume: bool = False,
) -> SweepResult:
    """Runs the Monte Carlo sweep (module docstring) and returns its summary.

    Every value is checked against its range (:mod:`twr.sweep.options`) before anything
    runs or is written; one beyond it raises ConfigError naming its option.

    Parameters
    ----------
    scenario
        Base scenario, or a built-in name or TOML path.
    n
        Number of runs, 1 .. :data:`~twr.sweep.options.MAX_RUNS`, and at most
        :data:`~twr.sweep.options.MAX_SWEEP_STEPS` physics steps in all.
    seed
        Seed of every draw, >= 0.
    box
        (X, Y) m, each 0 .. :data:`~twr.sweep.options.MAX_BOX_M`: start postures uniform
        in that box around TWR-B's start, any heading; None keeps the base's start.
    vary
        Fields drawn uniformly per run (:class:`Vary` or ``"FIELD=LOW:HIGH"``).
    out
        Directory for sweep.csv, sweep.json, the summary, plot and TOMLs; None: a
        temporary one, kept as long as the result.
    workers
        Processes of the local cluster, 1 .. :data:`~twr.sweep.options.WORKERS_PER_CORE`
        per core; default all cores. Not with ``scheduler``.
    progress
        Called with (runs done, failed runs so far) as rows are written.
    plant
        ``"mujoco"`` or ``"kinematic"``.
    scheduler
        Address of a Dask scheduler (``tcp://HOST:8786``) whose workers run the sweep.
    run_timeout
        Wall time a run may take, s, up to :data:`~twr.sweep.options.MAX_RUN_TIMEOUT_S`;
        a longer run is a failure row. None: no bound.
    resume
        Continue the interrupted sweep in ``out`` (same command, see ``sweep.json``).
    """
    base = sc.resolve(scenario) if isinstance(scenario, str) else scenario
    options.check_int("--n", n, 1, options.MAX_RUNS)
    options.check_int("--seed", seed, 0)
    box_m = options.check_box(box)
    if plant not in sc.PLANTS:
        raise ConfigError("--plant", f"unknown {plant!r}; allowed: {', '.join(sc.PLANTS)}")
    base_doc = sc.to_dict(base)
    sc.from_dict(base_doc)  # the document form of the base must itself be valid
    varies = tuple(parse_vary(v) if isinstance(v, str) else v for v in vary)
    check_vary(base_doc, varies, plant)
    timeout = options.check_timeout(run_timeout)
    scheduler = options.check_scheduler(scheduler)
    workers = options.check_workers(workers, scheduler)
    plan = Plan(base_doc, n, seed, box_m, varies, plant, timeout)
    options.check_work(plan)
    keep = None
    if out is None:
        if resume:
            raise ConfigError("--resume", "needs the --out folder of the interrupted sweep")
        import tempfile

        keep = tempfile.TemporaryDirectory(prefix="twr-sweep-")
        out = keep.name
    out_dir = Path(out)
    options.check_out_dir(out_dir, (*OUTPUT_FILES, store.STATE_FILE))
    done, failed = store.resume_point(out_dir, plan) if resume else (0, 0)  # refused: no change
    wall0 = time.perf_counter()
    if done == n:
        runs_left = contextlib.nullcontext()
    else:
        runs_left = cluster.client(scheduler, min(workers, n), lambda: batch.warm_up(plan))
    with runs_left as client:  # connected before anything is written
        out_dir.mkdir(exist_ok=True)
        writer = store.RowWriter(out_dir / store.CSV_FILE)
        try:
            if resume:
                done, failed = store.resume_point(out_dir, plan, cut=True)
            else:
                store.write_state(out_dir, plan)
            writer.start(plan.columns, fresh=not resume)
            if progress is not None:
                progress(done, failed)
            if client is not None:
                stream(
                    client, plan, done, failed, writer, progress, batch.run_chunk_batched,
                    batch.TASK_TARGET_S,
                )  # fmt: skip
        finally:
            writer.close()
    wall = time.perf_counter() - wall0

    result = SweepResult(summary={}, out=out_dir, _keep=keep)
    write_outputs(
        result,
        plan=plan,
        doc_of=lambda i: draw_run(plan, i)[0],
        extra={
            "wall_time_s": wall,
            "workers": scheduler or f"{workers} local worker(s)",
            "resumed_at": done if resume else None,
        },
    )
    return result
