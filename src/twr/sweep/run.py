"""``twr sweep``: Monte Carlo over initial postures of TWR-A and scenario parameters, on Dask.

Each run is the base scenario with

- TWR-A's start drawn uniformly in a ``--box X Y`` (m) centred on TWR-B's start,
  with a uniform heading in [-180, 180) deg (the initial speed stays the base's);
- each ``--vary FIELD=LOW:HIGH`` drawn uniformly in [LOW, HIGH] (``FIELD`` a dotted
  scenario field such as ``mismatch.chassis_mass_scale`` or ``push.0.force_n``), then
  put on the field's grid (:func:`twr.sweep.plan.quantize`);
- its own ``seed`` (for sensor noise).

Run ``i`` draws from ``numpy.random.default_rng([seed, i])`` alone
(:func:`twr.sweep.plan.draw_run`),
so its row depends on the sweep seed and its index, never on the cluster, the worker
count or the chunking. The runs go to a Dask cluster as tasks of contiguous runs
(:func:`run_chunk`); each run is :func:`run_row`, which never raises: a fall, an
exception or a run longer than ``--run-timeout`` is a row with its reason.

The client keeps a bounded window of tasks in flight and appends each finished
chunk's rows to ``sweep.csv`` in run order (flushed and fsync'd per chunk), so that
the CSV is always the runs 0..k-1, whole; ``--resume`` continues from there once
``sweep.json`` shows the command is the same. A worker that dies has its tasks run
again elsewhere by the scheduler; a row whose run was written already is not written
again. See docs/sweep.md.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import ctypes
import json
import logging
import math
import multiprocessing as mp
import os
import re
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from twr import config as sc
from twr.core.errors import ConfigError
from twr.sim.metrics import METRIC_KEYS
from twr.sweep.plan import Plan, Vary, check_vary, draw_run, parse_vary
from twr.sweep.report import OUTPUT_FILES, format_summary, is_success, read_rows, write_outputs

STATE_FILE = "sweep.json"
"""Beside sweep.csv: the sweep's command in canonical form and its sha256 (``--resume``)."""

TASK_OVERHEAD_S = 0.010
"""What one task costs a worker on a local cluster, s: 8-17 ms measured by
scripts/bench_dask.py on 2 busy cores (trivial tasks, the sweep's window in flight;
the client and scheduler share the cores with the workers)."""

TASK_TARGET_S = 50 * TASK_OVERHEAD_S
"""Work per task the chunking aims at, s: the task overhead stays near 2 %."""

CONNECT_TIMEOUT_S = 5.0
"""How long ``--scheduler`` may take to answer."""

WORKER_WAIT_S = 60.0
"""How long a ``--scheduler`` cluster may take to have its first worker."""

_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
_FORK = "fork" in mp.get_all_start_methods()


@dataclass
class SweepResult:
    """A finished sweep: its summary and where it was written; rows are read from its CSV."""

    summary: dict[str, Any]
    out: Path
    files: list[Path] = field(default_factory=list)
    _keep: Any = None  # the temporary folder of a sweep run without ``out``

    @cached_property
    def rows(self) -> list[dict[str, Any]]:
        """Returns every row, in run order (all at once: for small sweeps and tests)."""
        return list(read_rows(self.out / "sweep.csv"))

    @property
    def success_rate(self) -> float:
        """Returns the share of successful runs."""
        return float(self.summary["success_rate"])


# --- other checks -----------------------------------------------------------------------------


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


def _check_timeout(timeout: float | None) -> float | None:
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError("--run-timeout", f"must be a number of seconds > 0, got {timeout!r}")
    return None if timeout is None else float(timeout)


def _check_scheduler(address: str | None) -> str | None:
    if address is not None and not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", address):
        raise ConfigError(
            "--scheduler", f"must be an address such as tcp://HOST:8786, got {address!r}"
        )
    return address


def _check_out_dir(out: Path) -> None:
    """Raises ConfigError naming ``--out`` unless the sweep can write its files there
    (``out`` is made if its parent folder exists). Checked before any run."""
    from twr.core.io import check_folder, check_outputs

    if not out.exists():
        check_folder("--out", out.parent)
        return
    check_folder("--out", out)
    check_outputs([("--out", out / name) for name in (*OUTPUT_FILES, STATE_FILE)])


# --- one run ----------------------------------------------------------------------------------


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
    row["error"] = " ".join(error.split())  # one CSV line per row
    row.update(metrics if metrics is not None else dict.fromkeys(METRIC_KEYS))
    row["success"] = is_success(row)
    return row


class RunTimeout(Exception):
    """A run went on past ``--run-timeout``."""


def _set_async_exc(thread: int, exc: type[BaseException] | None) -> None:
    """Makes ``exc`` pending in ``thread``; None clears a pending one."""
    arg = ctypes.py_object(exc) if exc is not None else None  # None: NULL
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread), arg)


def call_with_timeout(fn: Callable[[], Any], timeout: float | None) -> Any:
    """Returns ``fn()``; raises RunTimeout if it runs longer than ``timeout`` s.

    A watchdog thread raises RunTimeout in the calling thread
    (``PyThreadState_SetAsyncExc``), which works in any thread, as a Dask worker's
    task thread is (a signal alarm reaches only a process's main thread). The
    exception lands at the run's next Python instruction: a run stuck inside one
    C call (a single ``mj_step``) is stopped when that call returns.
    """
    if timeout is None:
        return fn()
    thread = threading.get_ident()
    lock = threading.Lock()
    state = {"armed": True, "fired": False}

    def fire() -> None:
        with lock:
            if state["armed"]:
                state["armed"], state["fired"] = False, True
                _set_async_exc(thread, RunTimeout)

    timer = threading.Timer(timeout, fire)
    timer.daemon = True
    try:
        timer.start()
        try:
            return fn()
        finally:
            with lock:
                state["armed"] = False
                if state["fired"]:
                    _set_async_exc(thread, None)  # clears it if it has not landed yet
            timer.cancel()
    except RunTimeout:
        pass
    raise RunTimeout(f"run exceeded --run-timeout {timeout:g} s")


def run_row(
    doc: dict[str, Any],
    plant: str,
    index: int = 0,
    drawn: dict[str, Any] | None = None,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Runs one scenario document on ``plant`` and returns its row; never raises.

    The row is flat: ``run`` (``index``), ``seed``, the start posture, the ``drawn``
    values, ``error`` ("" or why the run failed: ``fell: REASON``, ``timeout: ...`` or
    the exception), every key of :data:`twr.sim.metrics.METRIC_KEYS` (None if the run did
    not finish) and ``success``. ``timeout`` (s) bounds the run's wall time.
    """
    from twr.sim import loop as sim  # at call time: the command line starts without the simulator

    drawn = drawn or {}
    try:
        result = call_with_timeout(lambda: sim.simulate(sc.from_dict(doc), plant=plant), timeout)
    except RunTimeout as exc:
        return _row(index, doc, drawn, None, f"timeout: {exc}")
    except Exception as exc:  # a failed run is a result of the sweep, not its end
        return _row(index, doc, drawn, None, f"{type(exc).__name__}: {exc}")
    m = result.metrics
    reason = result.extras.get("fall_reason", "")
    error = (f"fell: {reason}" if reason else "fell") if m["fell"] else ""
    return _row(index, doc, drawn, m, error)


def run_chunk(plan: Plan, start: int, stop: int) -> list[dict[str, Any]]:
    """The sweep's task: returns the rows of runs ``start`` .. ``stop - 1``."""
    from twr.core.errors import TwrWarning

    rows = []
    with warnings.catch_warnings():  # a run's warnings are its row's business
        warnings.simplefilter("ignore", TwrWarning)
        for i in range(start, stop):
            doc, drawn = draw_run(plan, i)
            rows.append(run_row(doc, plan.plant, i, drawn, plan.run_timeout))
    return rows


# --- the cluster ------------------------------------------------------------------------------


def _warm_up(plan: Plan) -> None:
    """Builds the base's plant here, so that forked local workers inherit the modules
    and compiled code a plant needs instead of each loading them again."""
    from twr.sim import loop as sim

    with contextlib.suppress(Exception):  # the runs meet it again and report it
        sim.make_plant(plan.plant, sc.from_dict(plan.base))


def dask_setup(worker: Any) -> None:
    """Preloaded by the local cluster's workers: they ignore SIGINT, so that Ctrl-C at a
    terminal (which signals the whole process group) reaches the client alone, which
    then closes the cluster."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread: nothing to do
        signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int, plan: Plan) -> Iterator[Any]:
    """Yields a Dask client: of ``scheduler``, or of a local cluster of ``workers``
    processes of one thread each (forked from this one where the platform can)."""
    import dask
    from distributed import Client, LocalCluster

    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # a lost worker is handled here, not printed
    try:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    "--scheduler", f"cannot reach {scheduler} within {CONNECT_TIMEOUT_S:g} s: {exc}"
                ) from None
            with client:
                try:
                    client.wait_for_workers(1, timeout=WORKER_WAIT_S)
                except TimeoutError:
                    raise ConfigError(
                        "--scheduler", f"{scheduler} has no worker after {WORKER_WAIT_S:g} s"
                    ) from None
                yield client
            return
        workers = min(workers, plan.n)
        if _FORK:
            _warm_up(plan)
        method = "fork" if _FORK else "spawn"
        saved = {k: os.environ.get(k) for k in _THREAD_ENV}
        os.environ.update(_THREAD_ENV)  # for spawned workers' BLAS, read as it loads
        try:
            with (
                # for the cluster's life: a worker restarted after a death is forked too
                dask.config.set({"distributed.worker.multiprocessing-method": method}),
                warnings.catch_warnings(),
            ):
                # another program's dashboard on the default port: this cluster has none
                warnings.filterwarnings("ignore", "Port .* is already in use")
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                    env=dict(_THREAD_ENV),
                    preload=["twr.sweep.run"],  # dask_setup below
                )
                with cluster, Client(cluster) as client:
                    yield client
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    finally:
        quiet.setLevel(level)


# --- the sweep --------------------------------------------------------------------------------


class _Csv:
    """sweep.csv held for appending rows, locked against a second sweep in the same
    folder; each batch of rows is flushed and fsync'd."""

    def __init__(self, path: Path) -> None:
        import fcntl

        self._file = path.open("a", newline="", encoding="utf-8")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.close()
            raise ConfigError("--out", f"another sweep is writing {path}") from None
        self._writer: Any = None

    def start(self, columns: list[str], fresh: bool) -> None:
        """Begins writing rows of ``columns``: after a new header, or after the rows there."""
        self._writer = csv.DictWriter(
            self._file, fieldnames=columns, extrasaction="ignore", lineterminator="\n"
        )
        self._file.seek(0, os.SEEK_END)
        if fresh:
            self._file.truncate(0)
            self._writer.writeheader()
            self._sync()

    def write(self, rows: list[dict[str, Any]]) -> None:
        self._writer.writerows(rows)
        self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _resume_point(out: Path, plan: Plan, cut: bool = False) -> tuple[int, int]:
    """Returns (runs done, failures among them) of the interrupted sweep in ``out``
    (with ``cut``, after cutting a torn last line off its CSV); raises ConfigError
    naming ``--resume`` unless ``sweep.json`` records this very command."""
    state, path = out / STATE_FILE, out / "sweep.csv"
    if not state.is_file() or not path.is_file():
        raise ConfigError(
            "--resume", f"no interrupted sweep in {out} (needs {STATE_FILE} and sweep.csv)"
        )
    try:
        recorded = json.loads(state.read_text())["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("--resume", f"{state} is not a sweep's state file") from None
    if recorded != plan.sha256:
        raise ConfigError(
            "--resume",
            f"{state} records another command (sha256 {recorded[:12]}, this one "
            f"{plan.sha256[:12]}): same scenario, --n, --seed, --box, --vary, --plant, "
            "--controller, --duration and --run-timeout needed",
        )
    columns = plan.columns
    done = failed = 0
    good = 0  # bytes of whole, expected lines
    with path.open("rb") as f:
        header = f.readline()
        if header.decode("utf-8", "replace").rstrip("\n").split(",") != columns:
            raise ConfigError("--resume", f"{path} does not have this sweep's columns")
        good = len(header)
        for line in f:
            if not line.endswith(b"\n"):
                break  # torn by the interruption
            values = next(csv.reader([line.decode("utf-8", "replace")]))
            if len(values) != len(columns) or values[0] != str(done):
                break
            done += 1
            failed += values[columns.index("success")] != "True"
            good += len(line)
    if cut:
        with path.open("r+b") as f:
            f.truncate(good)
    return done, failed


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
        Directory for sweep.csv, sweep.json, the summary, plot and TOMLs; None: a
        temporary one, kept as long as the result.
    workers
        Processes of the local cluster, >= 1; default all cores. Not with ``scheduler``.
    progress
        Called with (runs done, failed runs so far) as rows are written.
    plant
        ``"mujoco"`` or ``"kinematic"``.
    scheduler
        Address of a Dask scheduler (``tcp://HOST:8786``) whose workers run the sweep.
    run_timeout
        Wall time a run may take, s; a longer run is a failure row. None: no bound.
    resume
        Continue the interrupted sweep in ``out`` (same command, see ``sweep.json``).
    """
    base = sc.resolve(scenario) if isinstance(scenario, str) else scenario
    _check_int("--n", n, 1)
    _check_int("--seed", seed, 0)
    box_m = _check_box(box)
    if plant not in sc.PLANTS:
        raise ConfigError("--plant", f"unknown {plant!r}; allowed: {', '.join(sc.PLANTS)}")
    base_doc = sc.to_dict(base)
    sc.from_dict(base_doc)  # the document form of the base must itself be valid
    varies = tuple(parse_vary(v) if isinstance(v, str) else v for v in vary)
    check_vary(base_doc, varies, plant)
    timeout = _check_timeout(run_timeout)
    scheduler = _check_scheduler(scheduler)
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers", "sizes the local cluster; a --scheduler has its own workers")
    workers = _check_int("--workers", os.cpu_count() or 1 if workers is None else workers, 1)
    plan = Plan(base_doc, n, seed, box_m, varies, plant, timeout)
    keep = None
    if out is None:
        if resume:
            raise ConfigError("--resume", "needs the --out folder of the interrupted sweep")
        import tempfile

        keep = tempfile.TemporaryDirectory(prefix="twr-sweep-")
        out = keep.name
    out_dir = Path(out)
    _check_out_dir(out_dir)
    done, failed = _resume_point(out_dir, plan) if resume else (0, 0)  # refused: no change
    wall0 = time.perf_counter()
    runs_left = contextlib.nullcontext() if done == n else _client(scheduler, workers, plan)
    with runs_left as client:  # connected before anything is written
        out_dir.mkdir(exist_ok=True)
        csv_file = _Csv(out_dir / "sweep.csv")
        try:
            if resume:
                done, failed = _resume_point(out_dir, plan, cut=True)
            else:
                from twr.core.io import write_json

                state = {"command": plan.canonical(), "sha256": plan.sha256}
                write_json(out_dir / STATE_FILE, state)
            csv_file.start(plan.columns, fresh=not resume)
            if progress is not None:
                progress(done, failed)
            if client is not None:
                _stream(client, plan, done, failed, csv_file, progress)
        finally:
            csv_file.close()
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


def _stream(
    client: Any,
    plan: Plan,
    done: int,
    failed: int,
    csv_file: _Csv,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Runs runs ``done`` .. ``plan.n - 1`` on ``client`` and appends their rows in run
    order: at most 2 tasks per worker thread of the cluster (asked at most once a
    second) in flight, finished chunks that wait for an earlier one held until it
    comes (the window bounds them too)."""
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
        return max(1, min(balanced, round(TASK_TARGET_S / max(run_s[0] / run_s[1], 1e-6))))

    def submit(start: int, stop: int) -> None:
        from twr.sweep.run import run_chunk  # by reference: the workers import it

        fut = client.submit(run_chunk, plan, start, stop, pure=False)
        in_flight[fut] = (start, stop)
        tasks.add(fut)

    def fill() -> None:
        nonlocal next_start, threads, asked
        if time.monotonic() - asked > 1.0:  # workers may join or leave
            threads, asked = max(1, sum(client.nthreads().values())), time.monotonic()
        while next_start < plan.n and len(in_flight) + len(held) < 2 * threads:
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
            doc, drawn = draw_run(plan, start)
            lost = type(exc).__name__ == "KilledWorker"
            why = "every worker that ran it died" if lost else str(exc)
            rows = [_row(start, doc, drawn, None, f"worker lost: {type(exc).__name__} ({why})")]
        fut.release()
        if start >= done:  # a run written already is not written again
            held[start] = rows
        while done in held:
            rows = held.pop(done)
            csv_file.write(rows)
            done += len(rows)
            failed += sum(not r["success"] for r in rows)
            for r in rows:
                if r.get("wall_time_s") is not None:
                    run_s[0] += r["wall_time_s"]
                    run_s[1] += 1
            if progress is not None:
                progress(done, failed)
        fill()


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
    from twr.control.laws import KINDS

    p = subparsers.add_parser(
        "sweep",
        help="Monte Carlo over start postures and scenario parameters, on a Dask cluster",
        description="Monte Carlo over start postures of TWR-A and scenario parameters, on a "
        "local Dask cluster or a --scheduler's; writes sweep.csv (row by row), sweep.json, "
        "summary.json, sweep.png, failures/run-NNNN.toml and worst/run-NNNN.toml into --out. "
        "See docs/sweep.md.",
    )
    p.add_argument("scenario", help="built-in scenario or FILE.toml (the base of every run)")
    p.add_argument("--n", default="100", metavar="N", help="number of runs, > 0 (default 100)")
    p.add_argument(
        "--seed", default="0", metavar="S",
        help="seed of every draw; run I draws from numpy default_rng([S, I]), >= 0 (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--box", nargs=2, metavar=("X", "Y"),
        help="start TWR-A uniformly in an X m by Y m box centred on TWR-B's start, heading "
        "uniform in [-180, 180) deg (default: the scenario's start)",
    )  # fmt: skip
    p.add_argument(
        "--vary", action="append", default=[], metavar="FIELD=LOW:HIGH",
        help="numeric scenario field drawn uniformly in [LOW, HIGH] per run, in the field's "
        "own unit (e.g. push.0.force_n=0:200, in N); integer and gridded fields are rounded "
        "to their grid (docs/sweep.md); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--out", default="sweep", metavar="DIR",
        help="output directory: sweep.csv, sweep.json, summary.json, sweep.png, failures/, "
        "worst/ (default sweep/)",
    )  # fmt: skip
    p.add_argument(
        "--resume", action="store_true",
        help="continue the interrupted sweep in --out; the command must be the same",
    )  # fmt: skip
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="Dask scheduler to run on, e.g. tcp://HOST:8786 (default: a local cluster)",
    )  # fmt: skip
    p.add_argument(
        "--workers", default=None, metavar="W",
        help="processes of the local cluster, one thread each, >= 1 (default: all cores)",
    )  # fmt: skip
    p.add_argument(
        "--run-timeout", default=None, metavar="S",
        help="wall time a run may take, s, > 0; a longer run is a failure row (default: none)",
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
    from twr.core.io import progress_bar

    n = _parse("--n", args.n)
    seed = _parse("--seed", args.seed)
    workers = None if args.workers is None else _parse("--workers", args.workers)
    timeout = None if args.run_timeout is None else _parse("--run-timeout", args.run_timeout, float)
    box = None if args.box is None else [_parse("--box", b, float) for b in args.box]
    doc = sc.to_dict(sc.resolve(args.scenario))
    if args.controller is not None:
        doc["controller"]["kind"] = args.controller
    if args.duration is not None:  # its bounds are the scenario's own
        doc["duration"] = _parse("--duration", args.duration, float)
    base = sc.from_dict(doc)
    bars: list = []  # made at the first report: a refused option draws no bar

    def progress(done: int, failed: int) -> None:
        if not bars:
            bars.append(progress_bar(n, "sweep", "run"))
            if bars[0] is not None:
                bars[0].update(done)  # a resumed sweep starts part-way
        bar = bars[0]
        if bar is not None:
            bar.set_postfix(failed=failed, refresh=False)
            bar.update(done - bar.n)

    try:
        result = run_sweep(
            base, n, seed, box, args.vary, args.out, workers, progress,
            plant=args.plant, scheduler=args.scheduler, run_timeout=timeout, resume=args.resume,
        )  # fmt: skip
    finally:
        if bars and bars[0] is not None:
            bars[0].close()
    print(format_summary(result))
    for path in result.files:
        print(f"wrote {path}")
    return 0
