"""The sweep's task on MuJoCo's batch engine: a chunk of runs stepped together.

:func:`run_chunk_batched` is a chunk runner (:data:`twr.sweep.chunk.ChunkRunner`) that
gives the rows :func:`twr.sweep.chunk.run_chunk` gives, bit for bit but for the wall
times. The runs of a chunk that the batch takes (:func:`twr.sim.batch_runs.takes`: a
built-in law, the stock shaper, the true state) run as lanes of one
:class:`mujoco.batch.Batch` per robot model file (:func:`twr.sim.batch_runs.run_batched`),
on the worker's threads, shared among the tasks it runs at once; the others run alone,
one after another, as :func:`~twr.sweep.chunk.run_chunk` runs them: a run with an
estimator (which runs in Python at every inner update), a run on the kinematic plant, a
run whose scenario or plant does not build (its row is the error), and a run that MuJoCo
refused inside the batch (alone, it gives the row ``twr run`` gives).

Runs whose scenarios differ only in TWR-A's start and speed, the reference, the duration
and the seed (when no pose noise draws from it) share one plant and law, built once per
worker process, lent to one task at a time and kept for the next chunks
(:data:`TEMPLATES` of them, the latest used). A run
with ``[mismatch]`` or ``[ground]`` has its own model, which its lane runs on
(``Batch.set_models``). ``--run-timeout`` bounds a batched run's share of the batch's wall
time (each step's wall time split among the runs it advanced), which is about what the
run takes alone.
"""

from __future__ import annotations

import collections
import copy
import json
import threading
import time
import warnings
from typing import Any

from twr import config as sc
from twr.sweep import chunk
from twr.sweep.plan import Plan, draw_run
from twr.sweep.timeout import exceeded

TASK_TARGET_S = 4.0
"""Work per task the chunking aims at on the batch engine, s: enough runs per batch that
the batch's step from Python (a few microseconds per inner period) is small beside the
physics of its lanes."""

TEMPLATES = 8
"""Idle plants a worker process keeps for the next chunks' runs, the latest used."""

# What differs between runs that share a plant and a law: neither is built from these
# (the seed only draws pose noise, when the scenario has it, and an estimator's noise).
_PER_RUN = ("name", "seed", "duration", "reference")
_idle: collections.OrderedDict[str, list] = collections.OrderedDict()  # key -> [(plant, law)]
_lock = threading.Lock()  # a plant is lent to one task at a time


def _threads() -> int:
    """Returns the threads of the Dask worker running this task, shared among the tasks it
    runs at once (a worker of T threads runs up to T tasks): 1 outside a worker."""
    try:
        from distributed import get_worker

        state = get_worker().state
    except (ImportError, ValueError):
        return 1
    return max(1, int(state.nthreads) // max(1, int(state.executing_count)))


def _template_key(doc: dict[str, Any], scenario: sc.Scenario) -> str:
    """Returns what a run's plant and law depend on: its document but for its name,
    duration, reference, TWR-A's start and speed, and its seed unless pose noise draws
    from it."""
    key = copy.deepcopy(doc)
    for name in _PER_RUN:
        if name != "seed" or not scenario.sensors.pose_noisy:
            key.pop(name, None)
    key["robot"].pop("start", None)
    key["robot"].pop("speed", None)
    return json.dumps(key, sort_keys=True)


class _Templates:
    """The plants and laws a chunk's runs use, lent from the process's idle ones or built
    (and given back with :meth:`close`)."""

    def __init__(self) -> None:
        self._lent: dict[str, tuple[Any, Any]] = {}

    def get(self, doc: dict[str, Any], scenario: sc.Scenario) -> tuple[Any, Any, float] | None:
        """Returns (plant, law, seconds spent building them) for the run, None if the batch
        cannot take it; raises what building its plant raises."""
        from twr.sim.batch_runs import takes
        from twr.sim.run import make_plant, scenario_law

        key = _template_key(doc, scenario)
        if key in self._lent:
            plant, law = self._lent[key]
            return None if plant is None else (plant, law, 0.0)
        with _lock:
            idle = _idle.get(key)
            template = idle.pop() if idle else None
        spent = 0.0
        if template is None:
            wall0 = time.perf_counter()
            plant = make_plant("mujoco", scenario)
            law = scenario_law(scenario, plant)
            template = (plant, law) if takes(plant, law) else (None, None)
            spent = time.perf_counter() - wall0
        self._lent[key] = template
        plant, law = template
        return None if plant is None else (plant, law, spent)

    def close(self) -> None:
        """Gives the plants back, for the next chunks."""
        with _lock:
            for key, template in self._lent.items():
                _idle.setdefault(key, []).append(template)
                _idle.move_to_end(key)
            while sum(len(v) for v in _idle.values()) > TEMPLATES:
                oldest = next(iter(_idle))
                _idle[oldest].pop(0)
                if not _idle[oldest]:
                    del _idle[oldest]
        self._lent.clear()


def warm_up(plan: Plan) -> None:
    """Builds the plant of the plan's first run and runs it a step on the batch engine,
    so that workers forked from this process inherit that plant and the compiled batch
    kernels instead of each building and loading them."""
    if plan.plant != "mujoco":
        chunk.warm_up(plan)
        return
    import contextlib

    with contextlib.suppress(Exception):  # the runs meet it again and report it
        doc, _ = draw_run(plan, 0)
        doc["duration"] = doc["simulation"]["timestep"]
        run_chunk_batched(Plan(doc, 1, 0, None, (), plan.plant, None), 0, 1)


def run_chunk_batched(plan: Plan, start: int, stop: int) -> list[dict[str, Any]]:
    """The sweep's task on the batch engine: returns the rows of runs ``start`` ..
    ``stop - 1``, those the batch takes stepped together (module docstring)."""
    if plan.plant != "mujoco":
        return chunk.run_chunk(plan, start, stop)
    from twr.core.errors import TwrWarning
    from twr.sim.batch_runs import Job

    rows: dict[int, dict[str, Any]] = {}
    groups: dict[Any, list] = collections.defaultdict(list)  # robot model file -> runs
    templates = _Templates()
    with warnings.catch_warnings():  # a run's warnings are its row's business
        warnings.simplefilter("ignore", TwrWarning)
        for i in range(start, stop):
            doc, drawn = draw_run(plan, i)
            try:
                scenario = sc.from_dict(doc)
                template = templates.get(doc, scenario)
            except Exception:  # its row, made alone, tells why
                template = None
            if template is None:
                rows[i] = chunk.run_row(doc, plan.plant, i, drawn, plan.run_timeout)
                continue
            plant, law, spent = template
            groups[scenario.robot.model].append((i, doc, drawn, Job(scenario, plant, law, spent)))
        try:
            for runs in groups.values():
                rows.update(_run_group(plan, runs))
        finally:
            templates.close()
    return [rows[i] for i in range(start, stop)]


def _run_group(plan: Plan, runs: list) -> dict[int, dict[str, Any]]:
    """Returns the rows of runs on one robot model, run as one batch."""
    from twr.sim.batch_runs import Unfinished, run_batched

    try:
        results = run_batched([job for *_, job in runs], _threads(), plan.run_timeout)
    except Exception:  # the batch as a whole failed: each run alone says how it fares
        results = [None] * len(runs)
    rows = {}
    for (i, doc, drawn, _), result in zip(runs, results, strict=True):
        if isinstance(result, Unfinished) and result.reason == "wall limit":
            rows[i] = chunk.row(i, doc, drawn, None, f"timeout: {exceeded(plan.run_timeout)}")
        elif result is None or isinstance(result, Unfinished):
            rows[i] = chunk.run_row(doc, plan.plant, i, drawn, plan.run_timeout)
        else:
            rows[i] = chunk.result_row(i, doc, drawn, result)
    return rows
