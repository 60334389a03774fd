"""``twr bench``: the performance benchmark, measured in one process on the shipped robot.

Timings on a shared machine are noisy, so every figure is the median of repeats, and
each ratio is taken within one repeat (its two sides back to back) before the median.

Rows of the table (goals in :data:`GOALS`):

a. bare physics: ``mujoco.mj_step(m, d, nstep=20000)`` with zero control on
   ``models/scene.xml`` at 1 ms, the robot upright at rest;
a'. bare physics along the closed loop's own motion: the wheel torques of one 20 s
   ``paper-1`` run replayed open-loop by ``mujoco.rollout`` from the same state (a
   balancing, driving robot's step costs more than a robot at rest: more contact
   solver work), so b / a' is what the controller and the loop cost;
b. closed loop: :func:`twr.simulate` of a 20 s ``paper-1`` on a plant built
   beforehand, physics steps per second, and b / a, b / a' from paired repeats;
a2. one bare-physics process per core, all at once, over one alone: what the cores
    give together (c / a cannot exceed it times b / a');
c. sweep: ``twr.sweep.run.run_sweep("paper-1", runs, box=(1, 1))`` on every core (a
   local Dask cluster), physics steps of all runs per second with the cluster's
   start-up (a sweep of one run per worker, 0.01 s each) taken out, and c / a;
d. a 20 s ``paper-1`` ``twr.simulate()`` after warm-up, plant construction included;
e. the whole ``twr run paper-1`` process, warm cache;
f. the first use of the control kernel with an empty numba cache (a fresh process);
g. peak resident memory of a ``twr run paper-1`` process, MB;
h. rendering throughput at 640x480, ``preview`` and ``high`` (:func:`twr.viz.render.render_fps`,
   without encoding).

``twr bench`` prints the table; ``--write BENCHMARKS.md`` also replaces the section
between this module's markers in that file.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

_SCENARIO = "paper-1"
GOALS = {
    "loop_ratio": 0.7,  # b / a' >= (stretch 0.85)
    "sweep_ratio": 1.5,  # c / a >=
    "simulate_s": 0.3,  # d <=
    "cli_s": 1.5,  # e <=
    "compile_s": 15.0,  # f <=
    "rss_mb": 200.0,  # g <=
    "preview_fps": 60.0,  # h >=
    "high_fps": 10.0,  # h >=
}
BEGIN = "<!-- twr bench: begin -->"
END = "<!-- twr bench: end -->"


def _median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


def bare_steps_per_second(steps: int = 20000) -> float:
    """Returns bare-physics steps/s: one ``mj_step(m, d, nstep=steps)`` with zero control."""
    import mujoco

    from twr.model.robot import Robot

    robot = Robot()
    robot.model.opt.timestep = 0.001
    robot.reset()
    robot.data.ctrl[:] = 0.0
    t0 = time.perf_counter()
    mujoco.mj_step(robot.model, robot.data, nstep=steps)
    return steps / (time.perf_counter() - t0)


def replay_steps_per_second() -> float:
    """Returns steps/s of the physics alone along a closed-loop paper-1 run (a').

    Records the motor controls of every physics step of one run, then replays them
    open-loop with ``mujoco.rollout`` from the run's initial state; the replay must end
    where the run ended (the physics is deterministic), or this raises.
    """
    import mujoco
    from mujoco import rollout

    from twr.config import resolve
    from twr.sim.balancing import BalancingPlant
    from twr.sim.loop import simulate

    scenario = resolve(_SCENARIO)
    plant = BalancingPlant(scenario)
    m, d = plant.robot.model, plant.robot.data
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(m, kind))
    controls: list[np.ndarray] = []
    step = mujoco.mj_step

    def recording_step(model, data, n=1):
        if not controls:
            mujoco.mj_getState(model, data, start, kind)
        controls.extend([data.ctrl.copy()] * int(n))
        step(model, data, n)

    mujoco.mj_step = recording_step
    try:
        simulate(scenario, plant=plant)
    finally:
        mujoco.mj_step = step
    end = np.zeros_like(start)
    mujoco.mj_getState(m, d, end, kind)
    ctrl = np.array(controls)[None]
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        states, _ = rollout.rollout(m, mujoco.MjData(m), start[None], ctrl)
        best = min(best, time.perf_counter() - t0)
    if not np.allclose(states[0, -1], end, rtol=0.0, atol=1e-9):
        raise RuntimeError("the open-loop replay left the closed-loop trajectory")
    return ctrl.shape[1] / best


_BARE = """
from twr.bench.perf import bare_steps_per_second
print(bare_steps_per_second(100000))
"""


def parallel_bare_scaling() -> float:
    """Returns what the cores give together: bare steps/s of one ``mj_step`` process per
    core, all at once, over one process alone (the ceiling of c / a without a controller)."""

    def run(n: int) -> float:
        procs = [
            subprocess.Popen([sys.executable, "-c", _BARE], stdout=subprocess.PIPE, text=True)
            for _ in range(n)
        ]
        return sum(float(p.communicate()[0]) for p in procs)

    cores = os.cpu_count() or 1
    return run(cores) / run(1)


def closed_loop_steps_per_second() -> float:
    """Returns physics steps/s of a 20 s paper-1 run's loop (plant built beforehand)."""
    from twr.config import resolve
    from twr.sim.balancing import BalancingPlant
    from twr.sim.loop import simulate

    scenario = resolve(_SCENARIO)
    plant = BalancingPlant(scenario)
    t0 = time.perf_counter()
    result = simulate(scenario, plant=plant)
    wall = time.perf_counter() - t0
    return round(result.metrics["duration_s"] / scenario.simulation.timestep) / wall


def simulate_wall() -> float:
    """Returns the wall time of ``twr.simulate(paper-1)``, plant construction included, s."""
    import twr

    scenario = twr.load_scenario(_SCENARIO)
    t0 = time.perf_counter()
    twr.simulate(scenario)
    return time.perf_counter() - t0


def _sweep_steps(runs: int, duration: float | None = None) -> tuple[int, float]:
    from twr.config import resolve
    from twr.sweep import run as sweep

    base = resolve(_SCENARIO)
    if duration is not None:
        base = base.replace(duration=duration)
    t0 = time.perf_counter()
    result = sweep.run_sweep(base, runs, seed=0, box=(1.0, 1.0))
    wall = time.perf_counter() - t0
    dt = base.simulation.timestep
    steps = sum(round(r["duration_s"] / dt) for r in result.rows if r["duration_s"] is not None)
    return steps, wall


def sweep_steps_per_second(runs: int) -> tuple[float, float, float]:
    """Returns (physics steps/s without the pool's start-up, sweep wall s, start-up s)."""
    workers = os.cpu_count() or 1
    _, startup = _sweep_steps(workers, duration=0.01)
    steps, wall = _sweep_steps(runs)
    return steps / max(wall - startup, 1e-9), wall, startup


def _process_wall(args: Sequence[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


_FIRST_USE = """
import time, twr
from twr.sim.balancing import BalancingPlant
t0 = time.perf_counter()
BalancingPlant(twr.load_scenario("paper-1"))
print("FIRST_USE_S", time.perf_counter() - t0)
"""


def first_use_seconds() -> float:
    """Returns the time to build the first plant of a process with an empty numba cache, s."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", _FIRST_USE], check=True, capture_output=True, text=True, env=env
        ).stdout
    return float(next(ln.split()[1] for ln in out.splitlines() if ln.startswith("FIRST_USE_S")))


def own_peak_rss_mib() -> float:
    """Returns this process's peak resident memory, MiB (VmHWM of /proc/self/status)."""
    try:
        with open("/proc/self/status") as f:
            return int(next(ln.split()[1] for ln in f if ln.startswith("VmHWM:"))) / 1024
    except (OSError, StopIteration):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


_PEAK_RSS = """
import sys
from twr.bench.perf import own_peak_rss_mib
from twr.cli import main
status = main(["run", "paper-1"])
print("PEAK_MiB", own_peak_rss_mib(), file=sys.stderr)
sys.exit(status)
"""


def peak_rss_mb() -> float:
    """Returns the peak resident memory of a fresh ``twr run paper-1`` process, MiB."""
    err = subprocess.run(
        [sys.executable, "-c", _PEAK_RSS], check=True, capture_output=True, text=True
    ).stderr
    return float(next(ln.split()[1] for ln in err.splitlines() if ln.startswith("PEAK_MiB")))


def machine() -> str:
    """Returns a one-line description of the machine and the software versions."""
    import mujoco
    import numba
    import numpy

    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return (
        f"{platform.machine()}, {os.cpu_count()} cores, {cpu}; Python "
        f"{platform.python_version()}, mujoco {mujoco.__version__}, numba {numba.__version__}, "
        f"numpy {numpy.__version__}; {datetime.date.today().isoformat()}"
    )


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def run(
    repeats: int = 5, sweep_runs: int = 32, render: bool = True, log: Callable = print
) -> list[tuple[str, str, str]]:
    """Runs the benchmark; returns the table rows (what, figure, goal and status)."""
    twr_run = [sys.executable, "-m", "twr", "run", _SCENARIO]
    simulate_wall()  # warm-up: imports, kernel cache, the first run's allocations
    bare, replay, loop, ratios, replay_ratios = [], [], [], [], []
    for i in range(repeats):
        a = bare_steps_per_second()
        a_moving = replay_steps_per_second()
        b = closed_loop_steps_per_second()
        bare.append(a)
        replay.append(a_moving)
        loop.append(b)
        ratios.append(b / a)
        replay_ratios.append(b / a_moving)
        log(
            f"repeat {i + 1}/{repeats}: a {a:,.0f}, a' {a_moving:,.0f}, b {b:,.0f} steps/s; "
            f"b/a {b / a:.3f}, b/a' {b / a_moving:.3f}"
        )
    ratio = _median(replay_ratios)
    rows = [
        ("a. bare `mj_step`, robot at rest", f"{_median(bare):,.0f} steps/s", ""),
        ("a'. bare physics along the run's motion (`mujoco.rollout`)",
         f"{_median(replay):,.0f} steps/s", ""),
        (
            f"b. closed loop, 20 s {_SCENARIO}: b / a' (median of {repeats} pairs)",
            f"{ratio:.3f} (range {min(replay_ratios):.3f}-{max(replay_ratios):.3f}; "
            f"b {_median(loop):,.0f} steps/s; b / a {_median(ratios):.3f})",
            f">= {GOALS['loop_ratio']} (stretch 0.85): {_verdict(ratio >= GOALS['loop_ratio'])}",
        ),
    ]  # fmt: skip
    if sweep_runs > 0:
        a0 = bare_steps_per_second(60000)
        c, wall, startup = sweep_steps_per_second(sweep_runs)
        a = 0.5 * (a0 + bare_steps_per_second(60000))
        log(f"sweep: c {c:,.0f} steps/s, wall {wall:.1f} s, start-up {startup:.1f} s")
        scaling = parallel_bare_scaling()
        rows.append(
            (
                f"a2. bare `mj_step` on {os.cpu_count()} processes at once / on one",
                f"{scaling:.2f}",
                "",
            )
        )
        rows.append(
            (
                f"c. sweep of {sweep_runs} {_SCENARIO} runs, {os.cpu_count()} cores: c / a",
                f"{c / a:.2f} (c {c:,.0f} steps/s; {wall:.1f} s with {startup:.1f} s start-up)",
                f">= {GOALS['sweep_ratio']}: {_verdict(c / a >= GOALS['sweep_ratio'])}",
            )
        )
    d = _median([simulate_wall() for _ in range(repeats)])
    rows.append(
        (
            f"d. 20 s {_SCENARIO} `twr.simulate()` after warm-up (median of {repeats})",
            f"{d:.3f} s",
            f"<= {GOALS['simulate_s']} s: {_verdict(d <= GOALS['simulate_s'])}",
        )
    )
    e = _median([_process_wall(twr_run) for _ in range(repeats)])
    rows.append(
        (
            f"e. `twr run {_SCENARIO}` process, warm cache (median of {repeats})",
            f"{e:.2f} s",
            f"<= {GOALS['cli_s']} s: {_verdict(e <= GOALS['cli_s'])}",
        )
    )
    f = first_use_seconds()
    rows.append(
        (
            "f. first use, empty numba cache (plant construction)",
            f"{f:.1f} s",
            f"<= {GOALS['compile_s']} s: {_verdict(f <= GOALS['compile_s'])}",
        )
    )
    g = peak_rss_mb() * 1.048576  # MiB to MB
    rows.append(
        (
            f"g. peak RSS of `twr run {_SCENARIO}`",
            f"{g:.0f} MB",
            f"<= {GOALS['rss_mb']:.0f} MB: {_verdict(g <= GOALS['rss_mb'])}",
        )
    )
    if render:
        from twr.viz.render import render_fps

        for quality in ("preview", "high"):
            fps = render_fps(quality)
            goal = GOALS[f"{quality}_fps"]
            rows.append(
                (
                    f"h. rendering 640x480, {quality}",
                    f"{fps:.1f} frames/s",
                    f">= {goal:.0f} frames/s: {_verdict(fps >= goal)}",
                )
            )
    return rows


def table(rows: Sequence[tuple[str, str, str]]) -> str:
    """Returns the rows as a Markdown table."""
    lines = ["| figure | measured | goal |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def section(rows: Sequence[tuple[str, str, str]], command: str) -> str:
    """Returns the BENCHMARKS.md section of a run: machine, command and table."""
    return f"{BEGIN}\nMachine: {machine()}.\n\nCommand: `{command}`\n\n{table(rows)}\n{END}"


def write_section(path: Path, text: str) -> None:
    """Replaces the section between :data:`BEGIN` and :data:`END` of ``path`` with ``text``."""
    from twr.core.io import atomic_write

    old = path.read_text()
    if BEGIN not in old or END not in old:
        raise ValueError(f"{path} has no {BEGIN} ... {END} section to replace")
    head, rest = old.split(BEGIN, 1)
    new = head + text + rest.split(END, 1)[1]
    atomic_write(str(path), lambda f: f.write(new), binary=False)


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Adds ``twr bench`` and its options to the CLI's subcommands."""
    parser = subparsers.add_parser(
        "bench", help="performance benchmarks", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument(
        "--repeats", type=int, default=5, help="repeats of each timed figure (default 5)"
    )
    parser.add_argument(
        "--sweep-runs",
        type=int,
        default=32,
        help="runs of the sweep figure, 0 to skip it (default 32)",
    )
    parser.add_argument("--no-render", action="store_true", help="skip the rendering figures")
    parser.add_argument(
        "--write",
        metavar="FILE.md",
        type=Path,
        help="also replace the benchmark section of this Markdown file (BENCHMARKS.md)",
    )
    parser.set_defaults(func=command)
    return parser


def command(args: argparse.Namespace) -> int:
    """Runs ``twr bench``; returns the exit status."""
    from twr.core.errors import ConfigError

    if args.repeats < 1:
        raise ConfigError("--repeats", f"must be >= 1, got {args.repeats}")
    if args.sweep_runs < 0:
        raise ConfigError("--sweep-runs", f"must be >= 0, got {args.sweep_runs}")
    if args.write is not None:
        text = args.write.read_text() if args.write.is_file() else ""
        if BEGIN not in text or END not in text:
            raise ConfigError("--write", f"{args.write} has no {BEGIN} ... {END} section")
    os.environ.setdefault("TWR_MUJOCO_TIMERS", "0")
    rows = run(
        args.repeats, args.sweep_runs, not args.no_render, log=lambda s: print(s, file=sys.stderr)
    )
    used = f"twr bench --repeats {args.repeats} --sweep-runs {args.sweep_runs}"
    used += " --no-render" * args.no_render + (f" --write {args.write}" if args.write else "")
    text = section(rows, used)
    print(text)
    if args.write is not None:
        write_section(args.write, text)
    return 0
