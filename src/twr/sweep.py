"""``twr sweep``: Monte Carlo over initial postures of TWR-A and scenario parameters.

Each run is the base scenario with

- TWR-A's start drawn uniformly in a ``--box X Y`` (m) centred on TWR-B's start,
  with a uniform heading in [-180, 180) deg (the initial speed stays the base's);
- each ``--vary FIELD=LOW:HIGH`` drawn uniformly in [LOW, HIGH] (``FIELD`` a
  dotted scenario field such as ``mismatch.chassis_mass_scale`` or
  ``push[0].force_n``; integer fields are rounded);
- its own ``seed`` (for sensor noise).

Everything a run needs is drawn in the parent from ``numpy.random.default_rng(seed)``
before the run starts, so the rows do not depend on the number of workers.

Each run is one call of :func:`run_row` on the run's scenario document, which
returns its row; a run that falls, or raises, is a row with its reason. The runs go
in chunks to a pool of worker processes (``--workers``; 1 runs them in this process),
which return rows, never logs. A worker that dies marks its chunk's runs as errors
and the pool is rebuilt.

Outputs in ``--out DIR``: ``sweep.csv`` (one row per run: start posture, varied
values, seed, success, error and every metrics key), ``summary.json``,
``sweep.png`` and ``failures/run-NNNN.toml`` for every failed run, which
``twr run DIR/failures/run-NNNN.toml --plant mujoco`` reproduces alone.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import functools
import itertools
import math
import multiprocessing as mp
import os
import re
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
from twr.metrics import METRIC_KEYS
from twr.sweep_report import OUTPUT_FILES, format_summary, is_success, summarize, write_outputs

_FIELD = re.compile(
    r"^(?:(?P<list>push)\[(?P<index>\d+)\]\.|(?P<table>[a-z_]+)\.)?(?P<key>[A-Za-z_]+)$"
)
_NOT_VARIABLE = {"name", "seed"}  # the sweep sets these itself
# Workers forked from the parent inherit its imports and what its warm-up built (they
# start in milliseconds); where fork is not offered, the platform's default.
_FORK = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None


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


def _leaf(doc: dict[str, Any], dotted: str) -> tuple[dict, str]:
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
    if not _is_number(value):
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


def _check_int(option: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(option, f"must be an integer >= {low}, got {value!r}")
    return value


def _check_box(box: Sequence[float] | None) -> tuple[float, float] | None:
    if box is None:
        return None
    if len(box) != 2:
        raise ConfigError("--box", f"needs two sizes X Y in m, got {list(box)}")
    x, y = (float(b) for b in box)
    if not all(math.isfinite(b) and b >= 0.0 for b in (x, y)):
        raise ConfigError("--box", f"needs two finite sizes >= 0 m, got {list(box)}")
    return x, y


def _check_out_dir(out: Path) -> None:
    """Raises ConfigError naming ``--out`` unless the sweep can write its files there
    (``out`` is made if its parent folder exists). Checked before any run: a sweep
    must not be lost to its output folder."""
    from twr.io import check_folder, check_outputs

    if not out.exists():
        check_folder("--out", out.parent)
        return
    check_folder("--out", out)
    check_outputs([("--out", out / name) for name in OUTPUT_FILES])


# --- the runs ---------------------------------------------------------------------------------

Run = tuple[int, dict[str, Any], dict[str, Any]]
"""(index, scenario document, drawn values) of one run."""


def _draw_runs(
    base_doc: dict[str, Any],
    n: int,
    seed: int,
    box: tuple[float, float] | None,
    vary: list[Vary],
) -> Iterator[Run]:
    """Yields each run, in order, all drawn from one generator seeded with ``seed``."""
    rng = np.random.default_rng(seed)
    ref_x, ref_y = base_doc["reference"]["start"][:2]
    for i in range(n):
        doc = copy.deepcopy(base_doc)
        drawn: dict[str, Any] = {}
        if box is not None:
            x = ref_x + float(rng.uniform(-0.5, 0.5)) * box[0]
            y = ref_y + float(rng.uniform(-0.5, 0.5)) * box[1]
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
    error: str = "",
) -> dict[str, Any]:
    """Returns the row of one run from its metrics, or from its error (metrics None)."""
    x0, y0, h0 = doc["robot"]["start"]
    row: dict[str, Any] = {"run": index, "seed": doc["seed"], "x0_m": x0, "y0_m": y0}
    row["heading0_deg"] = h0
    row.update(drawn)
    row["error"] = error
    row.update(metrics if metrics is not None else {k: None for k in METRIC_KEYS})
    row["success"] = is_success(row)
    return row


def run_row(
    doc: dict[str, Any], plant: str, index: int = 0, drawn: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Runs one scenario document on ``plant`` and returns its row; never raises.

    The row is flat: ``run`` (``index``), ``seed``, the start posture, the ``drawn``
    values, ``error`` ("" or why the run failed: ``fell: REASON`` or the exception),
    every key of :data:`twr.metrics.METRIC_KEYS` (None if the run raised) and
    ``success``.
    """
    from twr import sim  # at call time: the command line starts without the simulator

    drawn = drawn or {}
    try:
        result = sim.simulate(sc.from_dict(doc), plant=plant)
    except Exception as exc:  # a failed run is a result of the sweep, not its end
        return _row(index, doc, drawn, None, f"{type(exc).__name__}: {exc}")
    m = result.metrics
    reason = result.extras.get("fall_reason", "")
    error = (f"fell: {reason}" if reason else "fell") if m["fell"] else ""
    return _row(index, doc, drawn, m, error)


def _run_chunk(chunk: list[Run], plant: str) -> list[dict[str, Any]]:
    return [run_row(doc, plant, i, drawn) for i, doc, drawn in chunk]


def _chunks(runs: Iterator[Run], size: int) -> Iterator[list[Run]]:
    return iter(lambda: list(itertools.islice(runs, size)), [])


def _warm_up(base: sc.Scenario, plant: str) -> None:
    """Builds the base's plant here, so that the forked workers inherit the modules and
    compiled code a plant needs instead of each loading them again."""
    from twr import sim

    with contextlib.suppress(Exception):  # the runs meet it again and report it
        sim.make_plant(plant, base)


def _pool_map(
    chunks: Iterator[list[Run]],
    plant: str,
    workers: int,
    collect: Callable[[list[dict[str, Any]], list[Run]], None],
) -> None:
    """Runs each chunk on a process pool, at most 2 chunks per worker in flight, and
    passes its rows to ``collect``; a chunk whose worker could not return is error rows."""

    def failed(chunk: list[Run], message: str) -> None:
        collect([_row(i, doc, drawn, None, message) for i, doc, drawn in chunk], chunk)

    job = functools.partial(_run_chunk, plant=plant)
    pending: dict = {}

    def fill(pool: ProcessPoolExecutor) -> None:
        for chunk in itertools.islice(chunks, 2 * workers - len(pending)):
            pending[pool.submit(job, chunk)] = chunk

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_FORK)
    try:
        fill(pool)
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                chunk = pending.pop(fut)
                try:
                    rows = fut.result()
                except BrokenProcessPool:
                    broken = True
                    failed(chunk, "worker process died")
                except Exception as exc:  # e.g. a result that could not be pickled
                    failed(chunk, f"{type(exc).__name__}: {exc}")
                else:
                    collect(rows, chunk)
            if broken:  # the pool is unusable: its other chunks are lost too; start again
                for chunk in pending.values():
                    failed(chunk, "worker process died")
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=_FORK)
            fill(pool)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# --- the sweep --------------------------------------------------------------------------------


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
        Worker processes; default all cores; 1 runs everything in this process.
    progress
        Called with the fraction of runs done.
    plant
        ``"mujoco"`` or ``"kinematic"``.
    """
    base = sc.resolve(scenario) if isinstance(scenario, str) else scenario
    _check_int("--n", n, 1)
    _check_int("--seed", seed, 0)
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
    workers = min(_check_int("--workers", workers, 1), n)
    out_dir = Path(out) if out is not None else None
    if out_dir is not None:
        _check_out_dir(out_dir)

    runs = _draw_runs(base_doc, n, seed, box_m, varies)
    docs: dict[int, dict] = {}  # only the failures' documents are kept, for their TOMLs
    rows: list[dict[str, Any]] = []

    def collect(chunk_rows: list[dict[str, Any]], chunk: list[Run]) -> None:
        for row, (i, doc, _) in zip(chunk_rows, chunk, strict=True):
            rows.append(row)
            if not row["success"]:
                docs[i] = doc
        if progress is not None:
            progress(len(rows) / n)

    wall0 = time.perf_counter()
    if workers == 1:
        for one in runs:
            collect(_run_chunk([one], plant), [one])
    else:
        _warm_up(base, plant)
        # Small chunks balance the workers; up to 8 runs a chunk keep the pool's
        # round trips few next to runs of a second or more.
        size = max(1, min(8, math.ceil(n / (4 * workers))))
        _pool_map(_chunks(runs, size), plant, workers, collect)
    wall = time.perf_counter() - wall0
    rows.sort(key=lambda r: r["run"])

    summary = summarize(
        rows,
        base=base,
        plant=plant,
        seed=seed,
        box=box_m,
        vary={v.field: [v.low, v.high] for v in varies},
    )
    summary["wall_time_s"] = wall
    summary["workers"] = workers
    result = SweepResult(rows=rows, summary=summary, out=out_dir)
    if out_dir is not None:
        write_outputs(result, docs, [v.field for v in varies])
    return result


# --- command line -----------------------------------------------------------------------------


def _parse(option: str, text: str, kind: type = int) -> Any:
    """Returns ``kind(text)``; raises ConfigError naming ``option`` if it is not one."""
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise ConfigError(option, f"must be {what}, got {text!r}") from None


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Registers the ``sweep`` subcommand and returns its parser."""
    from twr.tracking import KINDS

    p = subparsers.add_parser(
        "sweep",
        help="Monte Carlo over start postures and scenario parameters",
        description="Monte Carlo over start postures of TWR-A and scenario parameters; writes "
        "sweep.csv, summary.json, sweep.png and failures/run-NNNN.toml into --out.",
    )
    p.add_argument("scenario", help="built-in scenario or FILE.toml (the base of every run)")
    p.add_argument("--n", default="100", metavar="N", help="number of runs, > 0 (default 100)")
    p.add_argument(
        "--seed", default="0", metavar="S",
        help="seed of every draw (start postures, varied values, noise seeds), >= 0 (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--box", nargs=2, metavar=("X", "Y"),
        help="start TWR-A uniformly in an X m by Y m box centred on TWR-B's start, heading "
        "uniform in [-180, 180) deg (default: the scenario's start)",
    )  # fmt: skip
    p.add_argument(
        "--vary", action="append", default=[], metavar="FIELD=LOW:HIGH",
        help="dotted scenario field drawn uniformly in [LOW, HIGH] per run, in the field's "
        "own unit (e.g. push[0].force_n=0:200, in N); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--out", default="sweep", metavar="DIR",
        help="output directory: sweep.csv, summary.json, sweep.png, failures/ (default sweep/)",
    )  # fmt: skip
    p.add_argument(
        "--workers", default=None, metavar="W",
        help="worker processes, >= 1 (default: all cores; 1 runs in this process)",
    )  # fmt: skip
    p.add_argument(
        "--plant", choices=sc.PLANTS, default="mujoco",
        help="mujoco: the balancing robot in MuJoCo; kinematic: ideal unicycle (default mujoco)",
    )  # fmt: skip
    p.add_argument(
        "--controller", choices=KINDS, help="tracking law of every run (default: the scenario's)"
    )
    p.add_argument(
        "--duration", default=None, metavar="S",
        help="duration of every run, s, > 0 (default: the scenario's)",
    )  # fmt: skip
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Runs the sweep from parsed arguments, prints the summary; returns 0."""
    from twr.io import progress_bar

    n = _parse("--n", args.n)
    seed = _parse("--seed", args.seed)
    workers = None if args.workers is None else _parse("--workers", args.workers)
    box = None if args.box is None else [_parse("--box", b, float) for b in args.box]
    doc = sc.to_dict(sc.resolve(args.scenario))
    if args.controller is not None:
        doc["controller"]["kind"] = args.controller
    if args.duration is not None:  # its bounds are the scenario's own
        doc["duration"] = _parse("--duration", args.duration, float)
    base = sc.from_dict(doc)
    bars: list = []  # made at the first finished run: a refused option draws no bar

    def progress(done: float) -> None:
        if not bars:
            bars.append(progress_bar(n, "sweep", "run"))
        if bars[0] is not None:
            bars[0].update(round(done * n) - bars[0].n)

    try:
        result = run_sweep(
            base, n, seed, box, args.vary, args.out, workers, progress, plant=args.plant
        )
    finally:
        if bars and bars[0] is not None:
            bars[0].close()
    print(format_summary(result))
    for path in result.files:
        print(f"wrote {path}")
    return 0
