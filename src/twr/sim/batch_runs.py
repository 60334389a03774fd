"""Runs of built-in laws on the balancing robot, many at once on MuJoCo's batch engine.

:func:`run_batched` runs scenarios as :func:`twr.sim.run.simulate` runs each alone with
its scenario's law, and returns what it would return: each run is prepared as
``simulate`` prepares it (the plant reset to the start, the outer loop, the compiled
run's per-update table, :class:`twr.sim.compiled.CompiledRun`), taken into a lane of a
:class:`twr.sim.batch.PlantBatch`, and the lanes run together to their ends
(:func:`twr.sim.batch.updates_due` between the batch's steps); each lane is then put back
into its plant for the run's last row and its metrics. A plant may serve several runs:
a lane holds all its run's state, so runs that differ only in their start, speed and
seed share one plant. The rows are those of the runs alone, bit for bit; only the wall
times differ (a run's is its own preparation and ending, and its share of the batch's
steps: the wall time of each step split among the runs it advanced).

:func:`takes` says which runs the batch can take: a built-in law on a balancing plant
whose inner loop steps compiled (the stock shaper, the true state: an estimator runs in
Python).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from twr.config import Scenario
from twr.core import jit
from twr.sim import batch
from twr.sim.balancing import BalancingPlant
from twr.sim.batch import PlantBatch, SimulationError, stacked, updates_due
from twr.sim.compiled import CompiledRun
from twr.sim.outer import OuterLoop
from twr.sim.run import RunResult, law_name, law_steps, warn_before_run


def takes(plant: object, law: object) -> bool:
    """Returns whether a run of ``law`` on ``plant`` can run batched: a balancing plant
    that steps compiled (:attr:`~twr.sim.balancing.BalancingPlant.steps_compiled`) and a
    built-in law (:meth:`twr.sim.compiled.CompiledRun.takes`)."""
    return isinstance(plant, BalancingPlant) and plant.steps_compiled and CompiledRun.takes(law)


@dataclass(frozen=True)
class Job:
    """A run for :func:`run_batched`: the scenario, the plant it runs on (its scenario's
    but for the start, speed and seed; reset here), its law (:func:`twr.sim.run.
    scenario_law` of the two, :func:`takes`), and the wall time already spent on it (s,
    such as building the plant), which its metrics include."""

    scenario: Scenario
    plant: object
    law: object
    spent: float = 0.0


@dataclass(frozen=True)
class Unfinished:
    """A run the batch did not finish: ``reason`` is ``"wall limit"`` or MuJoCo's error."""

    reason: str


class _Lane:
    """A run in its lane: what its end needs of its start. ``plans`` holds the per-update
    tables (:meth:`twr.sim.compiled.CompiledRun.plan_table`) made so far, by what they
    depend on: runs of one law on one reference share theirs."""

    def __init__(self, job: Job, plans: dict) -> None:
        wall0 = time.perf_counter()
        scenario, plant, law = job.scenario, job.plant, job.law
        self.job, self.name = job, law_name(law)
        self.reference = scenario.reference.build()
        self.violations = warn_before_run(scenario, plant, self.reference)
        self.per_update = law_steps(law, scenario, plant.timestep)
        self.reset()
        self.loop = OuterLoop(
            plant, self.reference, duration=scenario.duration, steps_per_update=self.per_update
        )
        key = (id(plant), id(law), scenario.duration, self.per_update, scenario.reference)
        if key not in plans:
            plans[key] = CompiledRun.plan_table(self.loop, law)
        self.run = CompiledRun(self.loop, law, plans[key])
        self.wall = job.spent + time.perf_counter() - wall0

    def reset(self) -> None:
        scenario, law = self.job.scenario, self.job.law
        self.job.plant.reset(np.asarray(scenario.robot.start, dtype=float), scenario.robot.speed)
        reset = getattr(law, "reset", None)
        if callable(reset):
            reset()

    def result(self, lanes: PlantBatch, i: int, share: float) -> RunResult:
        """Puts lane ``i`` back into the plant and returns the run's result, its wall time
        its own and ``share`` s of the batch's steps."""
        wall0 = time.perf_counter()
        scenario, plant, loop = self.job.scenario, self.job.plant, self.loop
        self.reset()  # the run's Python side as at its start; the lane holds the rest
        lanes.store(i, plant)
        k, step, until, event, status = (
            int(lanes.clock[i, column])
            for column in (batch.K, batch.STEP, batch.UNTIL, batch.EVENT, batch.STATUS)
        )
        self.run.moved_to(k, step, until, event, status)
        loop.observe()
        loop.act((math.nan, math.nan))
        wall = self.wall + share + time.perf_counter() - wall0
        log = loop.log()
        metrics = loop.metrics(
            log, scenario=scenario.name, controller=self.name, wall=wall,
            feasible=not self.violations,
        )  # fmt: skip
        extras = {"fall_reason": plant.fall_reason, "infeasible": self.violations}
        return RunResult(
            scenario=scenario, plant=plant.name, log=log, metrics=metrics, extras=extras
        )


def run_batched(
    jobs: Sequence[Job], nthread: int = 1, wall_limit: float | None = None
) -> list[RunResult | Unfinished]:
    """Runs the jobs on one batch of ``nthread`` threads; returns each run's result, or
    :class:`Unfinished` for a run still going when its share of the batch's wall time
    passed ``wall_limit`` s, or whose physics MuJoCo refused (the others go on).

    The plants' models must share one layout (:class:`twr.sim.batch.PlantBatch`).
    """
    lanes = PlantBatch([job.plant for job in jobs], nthread)
    runs, plans = [], {}
    for i, job in enumerate(jobs):
        lane = _Lane(job, plans)  # resets the plant: its lane is loaded before another run's reset
        plant = job.plant
        lanes.load(
            i, plant, until=plant.until_inner, event=plant.world.next_event,
            k_end=len(lane.run.table), total=lane.loop.total_steps, per_update=lane.per_update,
        )  # fmt: skip
        runs.append(lane)
    lanes.forward()
    codes, gains, braking, heading = zip(*(job.law.kernel_inputs for job in jobs), strict=True)
    limits = [(job.plant.limits.v_max, job.plant.limits.w_max) for job in jobs]
    rows = stacked([lane.loop.rows for lane in runs])
    outer = (
        lanes.qpos, np.array(codes, np.int64), stacked(gains), np.array(braking),
        np.array(heading), np.array(limits), stacked([lane.run.table for lane in runs]),
        np.array([job.plant.pose_noisy for job in jobs]), rows,
    )  # fmt: skip
    idle = np.zeros(lanes.n, np.bool_)  # no lane moves: numba compiles (or loads) the kernel
    jit.warm_up(
        lambda: updates_due(*lanes.views, lanes.clock, lanes.command, idle, lanes.ids, 0, *outer)
    )
    shares, unfinished = _drive(lanes, outer, wall_limit)
    results: list[RunResult | Unfinished] = []
    for i, lane in enumerate(runs):
        if i in unfinished:
            results.append(unfinished[i])
            continue
        lane.loop.rows[:] = rows[i, : len(lane.loop.rows)]
        results.append(lane.result(lanes, i, shares[i]))
    return results


def _drive(
    lanes: PlantBatch, outer: tuple, wall_limit: float | None
) -> tuple[np.ndarray, dict[int, Unfinished]]:
    """Runs the lanes to their ends; returns each lane's share of the wall time (s) and
    the lanes that did not finish."""
    active = np.ones(lanes.n, np.bool_)
    going = np.arange(lanes.n)  # the lanes the last step advanced
    shares = np.zeros(lanes.n)
    share = 0.0  # wall time per lane going so far, s: the same for every one of them
    unfinished: dict[int, Unfinished] = {}
    stepped = 0
    while len(going):
        t0 = time.perf_counter()
        fewest, count = updates_due(
            *lanes.views, lanes.clock, lanes.command, active, lanes.ids, stepped, *outer
        )  # fmt: skip
        if count < len(going):  # some lanes ended at this step
            shares[going[~active[going]]] = share
            going = lanes.ids[:count].copy()
            if count == 0:
                break
        try:
            lanes.step(count, fewest)
        except SimulationError as exc:
            for i in exc.ids:
                unfinished[int(i)] = Unfinished(f"MuJoCo error: {lanes.error(int(i))}")
            active[exc.ids] = False
        stepped = fewest
        share += (time.perf_counter() - t0) / count
        if wall_limit is not None and share > wall_limit:
            for i in going:
                unfinished.setdefault(int(i), Unfinished("wall limit"))
            active[going] = False
    return shares, unfinished
