"""``twr sweep``: Monte Carlo over initial postures of TWR-A and scenario parameters.

Each run is the base scenario with

- TWR-A's start drawn uniformly in a ``--box X Y`` (m) centred on TWR-B's start,
  with a uniform heading in [-180, 180) deg (the initial speed stays the base's);
- each ``--vary FIELD=LOW:HIGH`` drawn uniformly in [LOW, HIGH] (``FIELD`` a
  dotted scenario field such as ``mismatch.chassis_mass_scale`` or
  ``push[0].force_n``; integer fields are rounded);
- its own ``seed`` (for sensor noise).

Everything a run needs is drawn in the parent from ``numpy.random.default_rng(seed)``
before any run starts, so the sweep does not depend on the number of workers.

Two engines run them, with rows of one form (``engine``, ``--engine``):

- *batch* (on the mujoco plant): the ideal runs (:func:`twr.batch.ideal_reason`),
  grouped by :func:`twr.batch.batch_key` in chunks of up to 128, each split in
  ``workers`` parts that go through :func:`twr.batch.run_batch` in ``workers``
  processes (one thread each: on these machines two processes step about 1.73x
  as fast as one, two threads of one process only 1.28x, BENCHMARKS.md).
  A chunk's logs live only while it runs; a MuJoCo error in one robot is that
  run's error. A chunk that ``run_batch`` refuses, or whose worker dies, goes to
  the pool.
- *pool*: every other run goes to a process pool in chunks; workers return
  metrics dictionaries, never logs. A worker that dies marks its chunk's runs as
  errors and the pool is rebuilt.

``auto`` (the default) batches what it can and pools the rest; ``batch`` is the
same but refuses a base scenario, or a ``--vary`` bound, that is not ideal;
``pool`` pools everything.
Either way the parent holds one small row per run, and a run that falls, or
raises, is a row with its reason.

Outputs in ``--out DIR``: ``sweep.csv`` (one row per run: start posture, varied
values, seed, success, error and every metrics key), ``summary.json``,
``sweep.png`` and ``failures/run-NNNN.toml`` for every failed run, which
``twr run DIR/failures/run-NNNN.toml --plant mujoco`` reproduces alone.
"""

from __future__ import annotations

import argparse
import copy
import csv
import functools
import math
import multiprocessing as mp
import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twr import scenario as sc
from twr.errors import ConfigError
from twr.metrics import METRIC_KEYS, SETTLING_POSITION_M

SUCCESS_POSITION_M = SETTLING_POSITION_M
"""A run succeeds if it neither falls nor raises and ends within this position error, m."""

_PERCENTILES = (50, 90, 95, 99)
_SUMMARY_METRICS = (
    "rms_position_error_m",
    "max_position_error_m",
    "final_position_error_m",
    "final_heading_error_deg",
    "max_pitch_deg",
)
_WORST = 10
_FIELD = re.compile(
    r"^(?:(?P<list>push)\[(?P<index>\d+)\]\.|(?P<table>[a-z_]+)\.)?(?P<key>[A-Za-z_]+)$"
)
_NOT_VARIABLE = {"name", "seed"}  # the sweep sets these itself
ENGINES = ("auto", "batch", "pool")
# Workers forked from the parent inherit its imports and the compiled loop (and start
# in milliseconds); where fork is not offered, the platform's default start method.
_FORK = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
_BATCH_CHUNK = 128  # runs per batch chunk, split over the workers; logs ~0.13 MB per 20 s run
_BATCH_BUFFER = 4  # at most this many chunks of drawn runs wait for their batch_key group


@dataclass(frozen=True)
class Vary:
    """A scenario field drawn uniformly in [low, high] for each run."""

    field: str
    low: float
    high: float


@dataclass
class SweepResult:
    """A finished sweep: one row per run (in run order), its summary and where it was written."""

    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    out: Path | None = None
    files: list[Path] = field(default_factory=list)

    @property
    def success_rate(self) -> float:
        """Returns the share of successful runs."""
        return float(self.summary["success_rate"])


# --- parsing and validation -----------------------------------------------------------------


def parse_vary(text: str) -> Vary:
    """Returns the Vary of ``FIELD=LOW:HIGH`` (raises ConfigError naming ``--vary``)."""
    name, sep, bounds = text.partition("=")
    low_text, sep2, high_text = bounds.partition(":")
    if not sep or not sep2 or not name.strip():
        raise ConfigError("--vary", f"must be FIELD=LOW:HIGH, got {text!r}")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise ConfigError(
            f"--vary {name}", f"LOW and HIGH must be numbers, got {bounds!r}"
        ) from None
    return Vary(name.strip(), low, high)


def _leaf(doc: dict[str, Any], dotted: str, *, create: bool = False) -> tuple[dict, str]:
    """Returns (container, key) of a dotted field in a scenario document."""
    m = _FIELD.match(dotted)
    if m is None:
        raise ConfigError(
            f"--vary {dotted}", "is not a dotted scenario field (e.g. ground.slope_deg)"
        )
    key = m["key"]
    if m["list"]:
        pushes = doc.get("push", [])
        i = int(m["index"])
        if i >= len(pushes):
            raise ConfigError(
                f"--vary {dotted}", f"the scenario has {len(pushes)} push(es); add [[push]] first"
            )
        return pushes[i], key
    if m["table"]:
        table = doc.get(m["table"])
        if not isinstance(table, dict):
            raise ConfigError(f"--vary {dotted}", f"unknown table {m['table']!r}")
        return table, key
    return doc, key


def _check_vary(doc: dict[str, Any], vary: Vary) -> None:
    where, key = _leaf(doc, vary.field)
    value = where.get(key)
    if key not in where or vary.field in _NOT_VARIABLE:
        known = ", ".join(_variable_fields(doc))
        raise ConfigError(f"--vary {vary.field}", f"unknown field; numeric fields: {known}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"--vary {vary.field}", f"is not a number ({value!r}); cannot be varied")
    if not (math.isfinite(vary.low) and math.isfinite(vary.high) and vary.low <= vary.high):
        raise ConfigError(
            f"--vary {vary.field}", f"needs finite LOW <= HIGH, got {vary.low}:{vary.high}"
        )
    for bound in (vary.low, vary.high):  # both ends must make a valid scenario
        trial = copy.deepcopy(doc)
        w, k = _leaf(trial, vary.field)
        w[k] = round(bound) if isinstance(value, int) else bound
        try:
            sc.from_dict(trial)
        except ConfigError as exc:
            raise ConfigError(
                f"--vary {vary.field}", f"bound {bound:g} is invalid: {exc}"
            ) from None


def _variable_fields(doc: dict[str, Any]) -> list[str]:
    out = []
    for k, v in doc.items():
        if isinstance(v, dict):
            out += [f"{k}.{kk}" for kk, vv in v.items() if _is_number(vv)]
        elif _is_number(v) and k not in _NOT_VARIABLE:
            out.append(k)
    for i, push in enumerate(doc.get("push", [])):
        out += [f"push[{i}].{kk}" for kk, vv in push.items() if _is_number(vv)]
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _check_box(box: Sequence[float] | None) -> tuple[float, float] | None:
    if box is None:
        return None
    if len(box) != 2:
        raise ConfigError("--box", f"needs two sizes X Y in m, got {list(box)}")
    x, y = (float(b) for b in box)
    if not all(math.isfinite(b) and b >= 0.0 for b in (x, y)):
        raise ConfigError("--box", f"needs two finite sizes >= 0 m, got {list(box)}")
    return x, y


# --- drawing the runs -------------------------------------------------------------------------


def _draw_runs(
    base_doc: dict[str, Any],
    n: int,
    seed: int,
    box: tuple[float, float] | None,
    vary: list[Vary],
    ref_start_deg: list[float],
) -> Iterator[tuple[int, dict[str, Any], dict[str, Any]]]:
    """Yields (index, scenario document, drawn values) for each run, in order."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        doc = copy.deepcopy(base_doc)
        drawn: dict[str, Any] = {}
        if box is not None:
            x = ref_start_deg[0] + float(rng.uniform(-0.5, 0.5)) * box[0]
            y = ref_start_deg[1] + float(rng.uniform(-0.5, 0.5)) * box[1]
            heading = float(rng.uniform(-180.0, 180.0))
            doc["robot"]["start"] = [x, y, heading]
        for v in vary:
            where, key = _leaf(doc, v.field)
            value = float(rng.uniform(v.low, v.high))
            where[key] = round(value) if isinstance(where[key], int) else value
            drawn[v.field] = where[key]
        doc["seed"] = int(rng.integers(0, 2**31 - 1))
        doc["name"] = f"{base_doc['name']}-run-{i:04d}"
        yield i, doc, drawn


def _row(
    index: int,
    doc: dict[str, Any],
    drawn: dict[str, Any],
    metrics: dict[str, Any] | None,
    fall_reason: str = "",
    error: str = "",
) -> dict[str, Any]:
    """Returns the row of one run from its metrics, or from its error (metrics None)."""
    x0, y0, h0 = doc["robot"]["start"]
    row: dict[str, Any] = {"run": index, "seed": doc["seed"], "x0_m": x0, "y0_m": y0}
    row["heading0_deg"] = h0
    row.update(drawn)
    if metrics is None or error:
        row["error"] = error
        row.update({k: None for k in METRIC_KEYS})
    else:
        fell = metrics["fell"]
        row["error"] = (f"fell: {fall_reason}" if fall_reason else "fell") if fell else ""
        row.update(metrics)
    row["success"] = bool(
        not row["error"]
        and row.get("fell") is False
        and row["final_position_error_m"] is not None
        and row["final_position_error_m"] <= SUCCESS_POSITION_M
    )
    return row


def _run_one(index: int, doc: dict[str, Any], drawn: dict[str, Any], plant: str) -> dict[str, Any]:
    """Returns the row of one run; never raises (an exception is the row's error)."""
    from twr.sim import make_plant, simulate

    try:
        scenario = sc.from_dict(doc)
        plant_obj = make_plant(plant, scenario)
        m = simulate(scenario, plant=plant_obj).metrics
        reason = getattr(plant_obj, "fall_reason", "")
    except Exception as exc:  # a failed run is a result of the sweep, not its end
        return _row(index, doc, drawn, None, error=f"{type(exc).__name__}: {exc}")
    return _row(index, doc, drawn, m, reason)


def _run_chunk(chunk: list[tuple[int, dict, dict]], plant: str) -> list[dict[str, Any]]:
    return [_run_one(i, doc, drawn, plant) for i, doc, drawn in chunk]


def _chunks(items: Iterator, size: int) -> Iterator[list]:
    chunk = []
    for item in items:
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def _error_rows(chunk: list[tuple[int, dict, dict]], message: str) -> list[dict[str, Any]]:
    return [_row(i, doc, drawn, None, error=message) for i, doc, drawn in chunk]


# --- the batch engine -------------------------------------------------------------------------


def _batch_groups(runs: Iterator[tuple[int, dict, dict]], size: int) -> Iterator[list[tuple]]:
    """Yields chunks of (index, document, drawn, scenario) of ideal runs with one batch_key.

    Runs whose document does not parse, or that are not ideal, are not yielded (the
    pool reports them). At most ``_BATCH_BUFFER`` chunks' worth of runs wait for
    their group to fill: beyond, the largest group goes as it is (flat memory even
    when every run has its own key).
    """
    from twr.batch import batch_key, ideal_reason

    groups: dict[Any, list[tuple]] = {}
    waiting = 0
    for i, doc, drawn in runs:
        try:
            scenario = sc.from_dict(doc)
        except Exception:
            continue
        if ideal_reason(scenario):
            continue
        group = groups.setdefault(batch_key(scenario), [])
        group.append((i, doc, drawn, scenario))
        waiting += 1
        if len(group) == size:
            waiting -= len(group)
            yield groups.pop(batch_key(scenario))
        elif waiting >= _BATCH_BUFFER * size:
            key = max(groups, key=lambda k: len(groups[k]))
            waiting -= len(groups[key])
            yield groups.pop(key)
    yield from groups.values()


def _split(chunk: list, parts: int) -> Iterator[list]:
    """Yields ``chunk`` in up to ``parts`` contiguous pieces of near-equal size."""
    parts = max(1, min(parts, len(chunk)))
    for k in range(parts):
        piece = chunk[len(chunk) * k // parts : len(chunk) * (k + 1) // parts]
        if piece:
            yield piece


def _batch_parts(runs: Iterator[tuple[int, dict, dict]], size: int, workers: int) -> Iterator:
    """Yields the pieces of each batch_key chunk for the workers. The first chunk's plant
    is designed here (``twr.batch.prepare``) before its first piece goes to the pool,
    which starts its workers then: they fork with it instead of each designing its own.
    Later keys' plants are designed by the workers (they have forked by then)."""
    from twr.batch import prepare

    first = True
    for chunk in _batch_groups(runs, size):
        if len(chunk) == 1 and workers > 1:  # a lone run of its key: the pool's
            continue
        if first:
            first = False
            try:
                prepare(chunk[0][3])
            except Exception:  # the worker's own run_batch meets it again and reports it
                pass
        yield from _split(chunk, workers)


def _batch_chunk(chunk: list[tuple]) -> list[dict[str, Any]] | None:
    """Returns the rows of one batch_key chunk, or None if run_batch refused it."""
    from twr.batch import run_batch

    try:
        runs = run_batch([s for *_, s in chunk], nthread=1)
    except Exception:  # ValueError: not batchable after all; anything else: the pool knows
        return None
    return [
        _row(i, doc, drawn, run.metrics, run.fall_reason, run.error)
        for (i, doc, drawn, _), run in zip(chunk, runs, strict=True)
    ]


# --- the sweep --------------------------------------------------------------------------------


def _check_out_dir(out: Path) -> None:
    """Raises ConfigError unless ``out`` is, or can be made as, a writable directory.

    Checked before any run: a sweep must not be lost to its output folder.
    """
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"exists and is not a directory: {out}")
    parent = out if out.exists() else out.parent
    if not parent.is_dir():
        raise ConfigError("--out", f"parent directory does not exist: {parent}")
    if not os.access(parent, os.W_OK):
        raise ConfigError("--out", f"directory is not writable: {parent}")


def run_sweep(
    scenario: sc.Scenario | str,
    n: int,
    seed: int = 0,
    box: Sequence[float] | None = None,
    vary: Sequence[Vary | str] = (),
    out: str | Path | None = None,
    workers: int | None = None,
    progress: Callable[[float], None] | None = None,
    *,
    plant: str = "mujoco",
    engine: str = "auto",
) -> SweepResult:
    """Runs the Monte Carlo sweep (module docstring) and returns its rows and summary.

    Parameters
    ----------
    scenario
        Base scenario, or a built-in name or TOML path.
    n
        Number of runs, > 0.
    seed
        Seed of every draw, >= 0.
    box
        (X, Y) m: start postures uniform in that box around TWR-B's start, any
        heading; None keeps the base's start.
    vary
        Fields drawn uniformly per run (:class:`Vary` or ``"FIELD=LOW:HIGH"``).
    out
        Directory for the CSV, summary, plot and failure TOMLs; None writes nothing.
    workers
        Processes of the pool and of the batch engine; default all cores; 1 runs
        everything in this process.
    progress
        Called with the fraction of runs done.
    plant
        ``"mujoco"`` or ``"kinematic"``.
    engine
        ``"auto"``, ``"batch"`` or ``"pool"`` (module docstring); ``"batch"`` needs
        the mujoco plant, an ideal base scenario and ideal ``vary`` bounds.
    """
    base = sc.resolve(scenario) if isinstance(scenario, str) else scenario
    if isinstance(n, bool) or not isinstance(n, int) or n <= 0:
        raise ConfigError("--n", f"must be an integer > 0, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError("--seed", f"must be an integer >= 0, got {seed!r}")
    box_m = _check_box(box)
    if plant not in sc.PLANTS:
        raise ConfigError("--plant", f"unknown {plant!r}; allowed: {', '.join(sc.PLANTS)}")
    base_doc = sc.to_dict(base)
    sc.from_dict(base_doc)  # the document form of the base must itself be valid
    varies = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    seen = set()
    for v in varies:
        if v.field in seen:
            raise ConfigError(f"--vary {v.field}", "given twice")
        seen.add(v.field)
        _check_vary(base_doc, v)
    if workers is None:
        workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError("--workers", f"must be an integer >= 1, got {workers!r}")
    workers = min(workers, n)
    if engine not in ENGINES:
        raise ConfigError("--engine", f"unknown {engine!r}; allowed: {', '.join(ENGINES)}")
    if out is not None:
        _check_out_dir(Path(out))
    if engine == "batch":
        from twr.batch import ideal_reason

        if plant != "mujoco":
            raise ConfigError("--engine", "batch runs only on the mujoco plant")
        reason = ideal_reason(base)
        if reason:
            raise ConfigError(
                "--engine", f"batch needs an ideal scenario; {base.name} has {reason}"
            )
        for v in varies:  # the bounds of a varied field must keep the runs ideal too
            for bound in (v.low, v.high):
                trial = copy.deepcopy(base_doc)
                where, key = _leaf(trial, v.field)
                where[key] = round(bound) if isinstance(where[key], int) else bound
                reason = ideal_reason(sc.from_dict(trial))
                if reason:
                    raise ConfigError(
                        "--engine",
                        f"batch needs ideal runs; --vary {v.field} at {bound:g}: {reason}",
                    )
    out_dir = Path(out) if out is not None else None

    ref_start = list(base_doc["reference"]["start"])
    runs = _draw_runs(base_doc, n, seed, box_m, varies, ref_start)
    docs: dict[int, dict] = {}  # only the failures' documents are kept, for their TOMLs
    rows: list[dict[str, Any]] = []

    def collect(chunk_rows: list[dict[str, Any]], chunk: list) -> None:
        for row, (i, doc, _) in zip(chunk_rows, chunk, strict=True):
            rows.append(row)
            if not row["success"]:
                docs[i] = doc
        if progress is not None:
            progress(len(rows) / n)

    wall0 = time.perf_counter()
    # Imported (and built) before the pools fork their workers, which inherit them (a
    # module each worker imported itself cost it that much: python-control, when it
    # designed the tracking LQR, took 1.1 s, a 64-run sweep 5.9 s instead of 4.5 s).
    if plant == "mujoco":
        from twr import balancing_plant, compiled  # noqa: F401

        compiled.load()
    batched: set[int] = set()  # runs the batch engine did; the pool does the others

    def collect_batch(chunk_rows: list[dict[str, Any]] | None, chunk: list) -> None:
        if chunk_rows is not None:  # None: refused, the pool runs them
            batched.update(i for i, *_ in chunk)
            collect(chunk_rows, [c[:3] for c in chunk])

    if engine != "pool" and plant == "mujoco":
        size = math.ceil(n / math.ceil(n / _BATCH_CHUNK))  # even chunks, none a remnant
        parts = _batch_parts(runs, size, workers)
        if workers == 1:
            for part in parts:
                collect_batch(_batch_chunk(part), part)
        else:  # a worker that dies leaves its runs to the pool
            _pool_map(parts, _batch_chunk, workers, collect_batch, failed=lambda c, m: None)
        # The pool's share, drawn again (the draws are deterministic; none were kept).
        again = _draw_runs(base_doc, n, seed, box_m, varies, ref_start)
        runs = (r for r in again if r[0] not in batched)
    n_pool = n - len(batched)
    pool_workers = min(workers, n_pool)
    if n_pool == 0:
        pass
    elif pool_workers == 1:
        for chunk in _chunks(runs, 1):
            collect(_run_chunk(chunk, plant), chunk)
    else:
        size = max(1, min(8, math.ceil(n_pool / (4 * pool_workers))))
        job = functools.partial(_run_chunk, plant=plant)
        _pool_map(_chunks(runs, size), job, pool_workers, collect)
    wall = time.perf_counter() - wall0
    rows.sort(key=lambda r: r["run"])

    summary = summarize(rows, base=base, plant=plant, seed=seed, box=box_m, vary=varies)
    summary["wall_time_s"] = wall
    summary["workers"] = workers
    summary["engine"] = {"requested": engine, "batch_runs": len(batched), "pool_runs": n_pool}
    result = SweepResult(rows=rows, summary=summary, out=out_dir)
    if out_dir is not None:
        _write_outputs(result, docs, [v.field for v in varies])
    return result


def _pool_map(
    chunks: Iterator[list],
    job: Callable[[list], Any],
    workers: int,
    collect: Callable[[Any, list], None],
    failed: Callable[[list, str], None] | None = None,
) -> None:
    """Runs ``job(chunk)`` on a process pool, at most 2 chunks per worker in flight.

    ``collect(result, chunk)`` takes each result; a chunk whose worker could not
    return goes to ``failed(chunk, message)`` (default: error rows, collected).
    """
    if failed is None:

        def failed(chunk: list, message: str) -> None:
            collect(_error_rows(chunk, message), chunk)

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_FORK)
    pending: dict = {}
    try:
        exhausted = False
        while True:
            while not exhausted and len(pending) < 2 * workers:
                chunk = next(chunks, None)
                if chunk is None:
                    exhausted = True
                    break
                pending[pool.submit(job, chunk)] = chunk
            if not pending:
                break
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                chunk = pending.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken = True
                    failed(chunk, "worker process died")
                except Exception as exc:  # e.g. a result that could not be pickled
                    failed(chunk, f"{type(exc).__name__}: {exc}")
                else:
                    collect(result, chunk)
            if broken:  # the pool is unusable: its other chunks are lost too; start again
                for chunk in list(pending.values()):
                    failed(chunk, "worker process died")
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=_FORK)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# --- summary and outputs ----------------------------------------------------------------------


def reproduce_command(out: Path | str, index: int) -> str:
    """Returns the ``twr run`` command that reproduces run ``index`` of a sweep in ``out``."""
    return f"twr run {Path(out) / 'failures' / f'run-{index:04d}.toml'} --plant mujoco"


def _percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    out = {f"p{p}": float(np.percentile(a, p)) for p in _PERCENTILES}
    out["max"] = float(a.max())
    return out


def summarize(
    rows: list[dict[str, Any]],
    *,
    base: sc.Scenario,
    plant: str,
    seed: int,
    box: tuple[float, float] | None,
    vary: list[Vary],
) -> dict[str, Any]:
    """Returns the summary of a sweep's rows (success rate, percentiles, worst runs)."""
    n = len(rows)
    ok = [r for r in rows if r["error"] == "" or r.get("fell") is not None]
    n_success = sum(r["success"] for r in rows)
    settled = [r["settling_time_s"] for r in ok if r.get("settling_time_s") is not None]
    pct = {k: _percentiles([r[k] for r in ok if r.get(k) is not None]) for k in _SUMMARY_METRICS}
    pct["settling_time_s"] = _percentiles(settled)

    def badness(r: dict[str, Any]) -> tuple:
        final = r.get("final_position_error_m")
        return (r["success"], -(final if final is not None else math.inf))

    worst = sorted(rows, key=badness)[:_WORST]
    keys = ("run", "success", "error", "final_position_error_m", "x0_m", "y0_m", "heading0_deg")
    return {
        "scenario": base.name,
        "plant": plant,
        "controller": base.controller.kind,
        "duration_s": base.duration,
        "n": n,
        "seed": seed,
        "box_m": list(box) if box is not None else None,
        "vary": {v.field: [v.low, v.high] for v in vary},
        "success_criterion": f"no fall, no error, final_position_error_m <= {SUCCESS_POSITION_M}",
        "n_success": n_success,
        "success_rate": n_success / n if n else 0.0,
        "n_fell": sum(bool(r.get("fell")) for r in rows),
        "n_error": sum(r.get("fell") is None for r in rows),
        "n_never_settled": sum(r.get("settling_time_s") is None for r in rows),
        "percentiles": pct,
        "worst_runs": [{k: r.get(k) for k in keys} for r in worst],
        "failures": [
            {
                "run": r["run"],
                "error": r["error"],
                "final_position_error_m": r.get("final_position_error_m"),
            }
            for r in rows
            if not r["success"]
        ],
    }


def format_summary(result: SweepResult) -> str:
    """Returns the summary as text, with one reproduction command per failed run."""
    s = result.summary
    lines = [
        f"sweep of {s['scenario']} ({s['controller']} on {s['plant']}, {s['duration_s']:g} s): "
        f"{s['n']} runs, seed {s['seed']}, box {s['box_m']}, vary {s['vary'] or 'nothing'}",
        f"  success {s['n_success']}/{s['n']} = {100 * s['success_rate']:.1f} % "
        f"({s['success_criterion']}); fell {s['n_fell']}, errors {s['n_error']}, "
        f"never settled {s['n_never_settled']}",
    ]
    for key, p in s["percentiles"].items():
        if p is not None:
            lines.append(
                f"  {key:<24} p50 {p['p50']:.4g}  p90 {p['p90']:.4g}  p95 {p['p95']:.4g}  "
                f"p99 {p['p99']:.4g}  max {p['max']:.4g}"
            )
    eng = s.get("engine") or {}
    how = f" (batch {eng['batch_runs']} runs, pool {eng['pool_runs']})" if eng else ""
    lines.append(f"  wall {s['wall_time_s']:.1f} s on {s['workers']} worker(s){how}")
    for f in s["failures"]:
        where = f"  -> {reproduce_command(result.out, f['run'])}" if result.out else ""
        err = f["error"] or f"final error {f['final_position_error_m']:.3f} m"
        lines.append(f"  FAILED run {f['run']:04d}: {err}{where}")
    return "\n".join(lines)


def _write_outputs(result: SweepResult, docs: dict[int, dict], varied: list[str]) -> None:
    from twr.io import atomic_write, write_json

    out = result.out
    assert out is not None
    out.mkdir(parents=True, exist_ok=True)
    columns = ["run", "seed", "x0_m", "y0_m", "heading0_deg", *varied, "success", "error"]
    columns += list(METRIC_KEYS)

    def write_csv(f) -> None:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(result.rows)

    csv_path = out / "sweep.csv"
    atomic_write(csv_path, write_csv, binary=False)
    failures = out / "failures"
    if failures.exists():
        for old in failures.glob("run-*.toml"):  # a previous sweep's failures are not ours
            old.unlink()
    for f in result.summary["failures"]:
        path = failures / f"run-{f['run']:04d}.toml"
        text = sc.to_toml(docs[f["run"]])
        atomic_write(path, lambda fh, text=text: fh.write(text), binary=False)
        f["toml"] = str(path)
        f["command"] = reproduce_command(out, f["run"])
    summary_path = out / "summary.json"
    write_json(summary_path, _jsonable(result.summary))
    plot_path = out / "sweep.png"
    plot_sweep(result, plot_path, varied)
    result.files = [csv_path, summary_path, plot_path]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plot_sweep(result: SweepResult, path: Path, varied: list[str]) -> None:
    """Writes a PNG: start postures coloured by outcome, and the final-error distribution."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.rows
    ncols = 3 if varied else 2
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.6))
    ax = axes[0]
    for success, colour, label in ((True, "tab:green", "success"), (False, "tab:red", "failed")):
        sel = [r for r in rows if r["success"] == success]
        if sel:
            x = np.array([r["x0_m"] for r in sel])
            y = np.array([r["y0_m"] for r in sel])
            h = np.radians([r["heading0_deg"] for r in sel])
            ax.quiver(x, y, np.cos(h), np.sin(h), color=colour, scale=25, width=0.004, label=label)
    ref = result.summary
    ax.set_title(f"start postures ({ref['n_success']}/{ref['n']} succeed)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    finals = np.array(
        [r["final_position_error_m"] for r in rows if r["final_position_error_m"] is not None]
    )
    ax = axes[1]
    if finals.size:
        ax.hist(np.log10(np.maximum(finals, 1e-6)), bins=30, color="tab:blue")
    ax.axvline(math.log10(SUCCESS_POSITION_M), color="k", ls="--", label="success bound")
    ax.set_xlabel("log10 final position error (m)")
    ax.set_ylabel("runs")
    ax.legend(loc="best", fontsize=8)
    if varied:
        ax = axes[2]
        key = varied[0]
        xs = [r[key] for r in rows if r["final_position_error_m"] is not None]
        ax.scatter(
            xs,
            np.maximum(finals, 1e-6),
            c=[
                "tab:green" if r["success"] else "tab:red"
                for r in rows
                if r["final_position_error_m"] is not None
            ],
            s=10,
        )
        ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel("final position error (m)")
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- command line -----------------------------------------------------------------------------


def _progress_bar() -> Callable[[float], None]:
    """Returns a progress callback drawing on stderr (a bar on a terminal, else every 10 %)."""
    tty = sys.stderr.isatty()
    last = [-1]

    def show(fraction: float) -> None:
        if tty:
            filled = int(30 * fraction)
            sys.stderr.write(
                f"\rsweep [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:5.1f}%"
            )
            if fraction >= 1.0:
                sys.stderr.write("\n")
        elif int(10 * fraction) > last[0]:
            last[0] = int(10 * fraction)
            sys.stderr.write(f"sweep {100 * fraction:.0f}%\n")
        sys.stderr.flush()

    return show


def _int_arg(name: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            return int(text)
        except ValueError:
            raise ConfigError(name, f"must be an integer, got {text!r}") from None

    return parse


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Registers the ``sweep`` subcommand and returns its parser."""
    from twr.tracking import KINDS

    p = subparsers.add_parser(
        "sweep",
        help="Monte Carlo over start postures and scenario parameters",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    p.add_argument("scenario", help="built-in scenario or FILE.toml (the base of every run)")
    p.add_argument("--n", default="100", metavar="N", help="number of runs (default 100)")
    p.add_argument("--seed", default="0", metavar="S", help="seed of every draw (default 0)")
    p.add_argument(
        "--box", nargs=2, metavar=("X", "Y"), help="start box around TWR-B's start, m (any heading)"
    )
    p.add_argument(
        "--vary", action="append", default=[], metavar="FIELD=LOW:HIGH",
        help="dotted scenario field drawn uniformly per run (repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--out", default="sweep", metavar="DIR", help="output directory (default sweep/)"
    )
    p.add_argument(
        "--workers", default=None, metavar="W", help="worker processes (default all cores)"
    )
    p.add_argument(
        "--engine", choices=ENGINES, default="auto",
        help="auto: batches of ideal runs (compiled loops, worker processes), process pool "
        "for the rest (default); "
        "batch: the same, refusing a non-ideal scenario; pool: process pool only",
    )  # fmt: skip
    p.add_argument("--plant", choices=sc.PLANTS, default="mujoco")
    p.add_argument("--controller", choices=KINDS, help="override the scenario's controller.kind")
    p.add_argument("--duration", default=None, metavar="S", help="override the duration, s")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Runs the sweep from parsed arguments, prints the summary; returns 0."""
    n = _int_arg("--n")(args.n)
    seed = _int_arg("--seed")(args.seed)
    workers = None if args.workers is None else _int_arg("--workers")(args.workers)
    box = None
    if args.box is not None:
        try:
            box = [float(b) for b in args.box]
        except ValueError:
            raise ConfigError("--box", f"needs two numbers X Y in m, got {args.box}") from None
    base = sc.resolve(args.scenario)
    if args.controller is not None:
        base = base.with_controller(kind=args.controller)
    if args.duration is not None:
        try:
            duration = float(args.duration)
        except ValueError:
            raise ConfigError("--duration", f"must be a number, got {args.duration!r}") from None
        if not (math.isfinite(duration) and duration > 0):
            raise ConfigError("--duration", f"must be a finite number > 0 s, got {args.duration}")
        base = base.replace(duration=duration)
    result = run_sweep(
        base,
        n,
        seed,
        box,
        args.vary,
        args.out,
        workers,
        _progress_bar(),
        plant=args.plant,
        engine=getattr(args, "engine", "auto"),
    )
    print(format_summary(result))
    for path in result.files:
        print(f"wrote {path}")
    return 0
