"""``twr bench perf``: the performance table, measured in one process on the shipped robot.

Timings on a shared machine are noisy, so every figure is the median of repeats, and
each ratio is taken within one repeat (its two sides back to back) before the median.

Rows of the table (goals in :data:`GOALS`):

a. bare physics, the robot at rest (:func:`twr.bench.physics.bare_steps_per_second`);
a'. bare physics along the closed loop's own motion: the run's wheel torques replayed
    open-loop by ``mujoco.rollout`` (:func:`twr.bench.physics.replay_steps_per_second`);
b. the closed loop: ``twr.simulate`` of a 20 s ``paper-1`` on a plant built beforehand,
   after warm-up, b / a' (and b / a);
b1. the first run of a fresh ``twr run paper-1`` process, at the wall time it reports
    (``wall_time_s``, its plant's design and numba's start included), over a';
b2. a user's law in Python that stands still (paper-1, TWR-A starting at rest), b / a'
    against the replay of its own run;
a2. one bare-physics process per core, all at once, over one alone: the ceiling of c / a;
c. a sweep of ``--sweep-runs`` paper-1 runs on every core (``run_sweep(..., box=(1, 1))``
   on a local Dask cluster), physics steps of all runs over its wall time, the cluster's
   start included, over a measured around it;
v. ``--envs`` environments of ``gymnasium.make_vec("twr/Tracking-v0")``, physics
   steps/s over a (:mod:`twr.bench.env_steps`);
d. a 20 s ``paper-1`` ``twr.simulate()`` after warm-up, plant construction included;
e. the whole ``twr run paper-1`` process, warm cache; e0. ``twr --version``;
f. the first use of the control kernels with an empty numba cache (a fresh process);
g. peak resident memory of a ``twr run paper-1`` process;
h. rendering throughput at 640x480, ``preview`` and ``high`` (:mod:`twr.bench.render`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from types import SimpleNamespace

from twr.bench import physics, process, report
from twr.bench.registry import Log

SCENARIO = "paper-1"

GOALS = {
    "loop_ratio": 0.90,  # b / a' >=
    "first_run_ratio": 0.75,  # b1 >=
    "user_law_ratio": 0.6,  # b2 >=
    "sweep_ratio": 1.6,  # c / a >=
    "vector_env_ratio": 1.3,  # v / a >=
    "simulate_s": 0.3,  # d <=
    "cli_s": 0.8,  # e <=
    "version_s": 0.25,  # e0 <=
    "compile_s": 15.0,  # f <=
    "rss_mb": 200.0,  # g <=
    "preview_fps": 60.0,  # h >=
    "high_fps": 10.0,  # h >=
}

_MB_PER_MIB = 1.048576


class StandStill:
    """A user's tracking law in Python: it commands TWR-A to stay where it is."""

    def command(self, obs) -> tuple[float, float]:
        """Returns (0 m/s, 0 rad/s), whatever it observes."""
        return 0.0, 0.0


def stand_still_scenario():
    """Returns the run of row b2: paper-1 with TWR-A starting at rest."""
    import twr

    scenario = twr.load_scenario(SCENARIO)
    return scenario.replace(robot=scenario.robot.replace(speed=0.0))


def _steps(metrics: dict, scenario) -> int:
    """Returns the physics steps of a run from its metrics (or sweep row)."""
    from twr.core import timing

    return timing.nearest_steps(metrics["duration_s"], scenario.simulation.timestep)


def _at_least(value: float, goal: float, unit: str = "") -> str:
    return f">= {goal:g}{unit}: {report.verdict(value >= goal)}"


def _at_most(value: float, goal: float, unit: str = "") -> str:
    return f"<= {goal:g}{unit}: {report.verdict(value <= goal)}"


def _loop_rows(repeats: int, log: Log) -> list[tuple[str, str, str]]:
    """Rows a, a', b, b1 and b2: every ratio paired within a repeat."""
    import twr

    scenario, at_rest = twr.load_scenario(SCENARIO), stand_still_scenario()
    bare, replay, loop, first, still_replay, still = [], [], [], [], [], []
    for i in range(repeats):
        bare.append(physics.bare_steps_per_second())
        replay.append(physics.replay_steps_per_second(scenario))
        loop.append(physics.closed_loop_steps_per_second(scenario))
        metrics = process.reported_run(SCENARIO)
        first.append(_steps(metrics, scenario) / metrics["wall_time_s"])
        still_replay.append(physics.replay_steps_per_second(at_rest, StandStill()))
        still.append(physics.closed_loop_steps_per_second(at_rest, StandStill()))
        log(
            f"repeat {i + 1}/{repeats}: a {bare[-1]:,.0f}, a' {replay[-1]:,.0f}, "
            f"b {loop[-1]:,.0f}, first run {first[-1]:,.0f}, stand-still {still[-1]:,.0f} (its a' "
            f"{still_replay[-1]:,.0f}) steps/s"
        )
    b_ratio = report.paired_ratios(loop, replay)
    first_ratio = report.paired_ratios(first, replay)
    still_ratio = report.paired_ratios(still, still_replay)
    med = report.median
    return [
        ("a. bare `mj_step`, robot at rest", f"{med(bare):,.0f} steps/s", ""),
        (
            "a'. bare physics along the run's motion (`mujoco.rollout`)",
            f"{med(replay):,.0f} steps/s",
            "",
        ),
        (
            f"b. closed loop, 20 s {SCENARIO} in-process after warm-up: b / a'",
            f"{report.ratio_text(b_ratio)} (b {med(loop):,.0f} steps/s; b / a "
            f"{report.ratio_text(report.paired_ratios(loop, bare))})",
            _at_least(med(b_ratio), GOALS["loop_ratio"]),
        ),
        (
            f"b1. first run of a `twr run {SCENARIO}` process, as it reports it: over a'",
            f"{report.ratio_text(first_ratio)} ({med(first):,.0f} steps/s)",
            _at_least(med(first_ratio), GOALS["first_run_ratio"]),
        ),
        (
            "b2. a Python user law (stand still, from rest): b / a' of its own run",
            f"{report.ratio_text(still_ratio)} ({med(still):,.0f} steps/s)",
            _at_least(med(still_ratio), GOALS["user_law_ratio"]),
        ),
    ]


def _sweep_rows(runs: int, log: Log) -> list[tuple[str, str, str]]:
    """Rows a2 and c: the cores together, and a sweep on all of them."""
    import twr
    from twr.sweep.run import run_sweep  # the sweep's entry point in Python

    scenario = twr.load_scenario(SCENARIO)
    a_before = physics.bare_steps_per_second(60000)
    t0 = time.perf_counter()
    result = run_sweep(scenario, runs, seed=0, box=(1.0, 1.0))
    wall = time.perf_counter() - t0
    a = 0.5 * (a_before + physics.bare_steps_per_second(60000))
    steps = sum(_steps(r, scenario) for r in result.rows if r["duration_s"] is not None)
    c = steps / wall
    log(f"sweep: c {c:,.0f} steps/s, wall {wall:.1f} s, a {a:,.0f} steps/s")
    scaling = physics.parallel_bare_scaling()
    cores = os.cpu_count() or 1
    return [
        (f"a2. bare `mj_step` on {cores} processes at once / on one", f"{scaling:.2f}", ""),
        (
            f"c. sweep of {runs} {SCENARIO} runs, {cores} cores, cluster start included: c / a",
            f"{c / a:.2f} (c {c:,.0f} steps/s; {wall:.1f} s)",
            f"{_at_least(c / a, GOALS['sweep_ratio'])} (ceiling a2)",
        ),
    ]


def _vector_env_row(envs: int, repeats: int, log: Log) -> tuple[str, str, str]:
    """Row v: a vector environment's physics steps/s over bare, paired per repeat."""
    from twr.bench.env_steps import VECTOR_STEPS, VectorRun

    vector = VectorRun(envs)
    try:
        vector.steps_per_second(10)  # warm-up
        bare, rates = [], []
        for _ in range(repeats):
            bare.append(physics.bare_steps_per_second())
            rates.append(vector.steps_per_second())
    finally:
        vector.close()
    ratios = report.paired_ratios(rates, bare)
    log(f"vector env: {report.median(rates):,.0f} steps/s")
    return (
        f"v. vector env, {envs} envs ({vector.mode}), {VECTOR_STEPS} steps: physics steps/s / a",
        f"{report.ratio_text(ratios)} ({report.median(rates):,.0f} steps/s)",
        _at_least(report.median(ratios), GOALS["vector_env_ratio"]),
    )


def _simulate_wall() -> float:
    import twr

    scenario = twr.load_scenario(SCENARIO)
    t0 = time.perf_counter()
    twr.simulate(scenario)
    return time.perf_counter() - t0


def _median_of(repeats: int, measure: Callable[[], float]) -> float:
    return report.median([measure() for _ in range(repeats)])


def _process_rows(repeats: int) -> list[tuple[str, str, str]]:
    """Rows d, e, e0, f and g."""
    d = _median_of(repeats, _simulate_wall)
    e = _median_of(repeats, lambda: process.wall_seconds([*process.TWR, "run", SCENARIO]))
    e0 = _median_of(repeats, lambda: process.wall_seconds([*process.TWR, "--version"]))
    f = process.first_use_seconds()
    g = process.peak_rss_mib(SCENARIO) * _MB_PER_MIB
    return [
        (
            f"d. 20 s {SCENARIO} `twr.simulate()` after warm-up",
            f"{d:.3f} s",
            _at_most(d, GOALS["simulate_s"], " s"),
        ),
        (
            f"e. `twr run {SCENARIO}` process, warm cache",
            f"{e:.2f} s",
            _at_most(e, GOALS["cli_s"], " s"),
        ),
        ("e0. `twr --version` process", f"{e0:.2f} s", _at_most(e0, GOALS["version_s"], " s")),
        (
            "f. first use, empty numba cache (plant construction)",
            f"{f:.1f} s",
            _at_most(f, GOALS["compile_s"], " s"),
        ),
        (
            f"g. peak RSS of `twr run {SCENARIO}`",
            f"{g:.0f} MB",
            _at_most(g, GOALS["rss_mb"], " MB"),
        ),
    ]


def _render_rows() -> list[tuple[str, str, str]]:
    """Rows h: frames per second of the video pipeline."""
    from twr.bench.render import render_fps

    rows = []
    for quality in ("preview", "high"):
        fps = render_fps(quality, (640, 480))
        rows.append(
            (
                f"h. rendering 640x480, {quality}",
                f"{fps:.1f} frames/s",
                _at_least(fps, GOALS[f"{quality}_fps"], " frames/s"),
            )
        )
    return rows


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: the table of every figure against its goal."""
    _simulate_wall()  # warm-up: imports, the kernels' cache, the first run's allocations
    rows = _loop_rows(o.repeats, log)
    if o.sweep_runs > 0:
        rows += _sweep_rows(o.sweep_runs, log)
    if o.envs > 0:
        rows.append(_vector_env_row(o.envs, o.repeats, log))
    rows += _process_rows(o.repeats)
    if not o.no_render:
        rows += _render_rows()
    return (
        f"Medians of {o.repeats} repeats; each ratio is the median of ratios measured back "
        "to back (range in brackets). a: bare `mj_step` of the robot at rest; a': bare physics "
        "along the same run's motion.\n\n" + report.table(("figure", "measured", "goal"), rows)
    )
