"""Performance benchmarks of issue 6, measured in one process run on the shipped robot model.

Timings on a shared machine are noisy, so every figure is the median of several
repeats, and the closed-loop/bare-physics ratio is taken within each repeat (bare
physics and the closed-loop run back to back) before the median.

Rows of the table:

a. bare physics: ``mujoco.mj_step(m, d, nstep=N)`` with zero control, on
   ``models/scene.xml`` at the scenario's timestep, robot upright at rest (it stays
   on its unstable equilibrium: the same two wheel contacts as a balanced run);
a'. the physics alone along the closed loop's own motion: the torques of one
   ``paper-1`` run replayed open-loop with ``mujoco.rollout`` (what bounds b / a: a
   moving robot's step costs more than a robot at rest);
a0. a without MuJoCo's sensor stage, which twr's compiled loops skip (nothing in them
   reads a sensor), best of five readings alternating with a;
b. closed loop: :func:`twr.sim.simulate` of ``paper-1`` on the mujoco plant (inner
   loop 500 Hz, outer 100 Hz, 1 ms physics), physics steps per second of the loop
   (``wall_time_s`` of the metrics), and b / a;
c. batched sweep: ``twr.sweep.run_sweep('paper-1', 64, box=(1, 1))`` on all cores,
   physics steps per second (the steps of all runs over the sweep's wall time,
   process start-up of the pool included), bracketed by bare-physics measurements,
   and c / a (and c / a'); with the default engine (batches of compiled loops in
   worker processes) and with the process pool;
d. rendering throughput at 640x480, ``preview`` and ``high``
   (:func:`twr.render.render_fps`, without video encoding);
e. wall time of a 20 s ``paper-1`` run: the :func:`~twr.sim.simulate` call (plant
   construction included), the whole ``twr run`` process (imports included), and
   ``twr run --video`` with a preview MP4 at 30 fps; and the README's main job,
   ``bash scripts/main.sh`` writing to a temporary directory (its ``.venv`` made);
f. peak resident memory of a ``twr run paper-1`` process and of a 1000-run sweep
   process (parent and largest worker).

Run it with ``python scripts/bench.py`` or ``twr bench`` (``--help`` for options). It
prints the table and appends it, with the machine's description, to the checkout's
BENCHMARKS.md (``--append FILE`` elsewhere, ``--no-append`` not at all).
"""

from __future__ import annotations

import datetime
import importlib.util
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
from typing import Any

import numpy as np

_ROOT = Path(__file__).resolve().parents[2]
_SCENARIO = "paper-1"
_SIZE = (640, 480)
_GOALS = {  # issue 6
    "ratio": 0.5,  # b / a >=
    "sweep_ratio": 1.5,  # c / a >= (batched sweep on all cores)
    "run_s": 0.5,  # 20 s run without video, s <=
    "video_s": 15.0,  # with a preview MP4 at 30 fps, s <=
    "preview_fps": 60.0,  # >=
    "high_fps": 10.0,  # >=
}


def _median(values: Sequence[float]) -> float:
    return float(statistics.median(values))


def bare_steps_per_second(
    steps: int = 20000, timestep: float = 0.001, *, sensors: bool = True
) -> float:
    """Returns bare-physics steps/s: one ``mj_step(m, d, nstep=steps)`` with zero control.

    ``sensors=False`` turns MuJoCo's sensor stage off, as twr's compiled loops do.
    """
    import mujoco

    from twr.robot import Robot

    robot = Robot()
    robot.model.opt.timestep = timestep
    if not sensors:
        robot.model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    robot.reset()
    robot.data.ctrl[:] = 0.0
    t0 = time.perf_counter()
    mujoco.mj_step(robot.model, robot.data, nstep=steps)
    return steps / (time.perf_counter() - t0)


def closed_loop_run(scenario_name: str = _SCENARIO) -> tuple[float, float]:
    """Returns (physics steps/s of the loop, wall time of the whole simulate() call, s)."""
    from twr.balancing_plant import BalancingPlant
    from twr.scenario import resolve
    from twr.sim import simulate

    scenario = resolve(scenario_name)
    t0 = time.perf_counter()
    plant = BalancingPlant(scenario)  # model load and LQR design: not the loop's cost
    result = simulate(scenario, plant=plant)
    total = time.perf_counter() - t0
    steps = round(result.metrics["duration_s"] / scenario.simulation.timestep)
    # With a plant passed in, wall_time_s covers the loop alone.
    return steps / result.metrics["wall_time_s"], total


def record_run(
    scenario_name: str = _SCENARIO, kind: int | None = None
) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray]:
    """Runs ``scenario_name`` on the mujoco plant and returns what its physics stepped:
    (model, state before the first step, the control of every step (steps, nu), state
    after the last), states of MuJoCo's ``kind`` (default ``mjSTATE_FULLPHYSICS``)."""
    import mujoco

    from twr.balancing_plant import BalancingPlant
    from twr.scenario import resolve
    from twr.sim import simulate

    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS if kind is None else kind
    scenario = resolve(scenario_name)
    plant = BalancingPlant(scenario, inner_loop="python")  # its physics calls can be seen
    m, d = plant.robot.model, plant.robot.data
    start = np.zeros(mujoco.mj_stateSize(m, kind))
    controls: list[np.ndarray] = []

    def recording_step(n: int = 1) -> None:
        for _ in range(int(n)):
            if not controls:
                mujoco.mj_getState(m, d, start, kind)
            controls.append(d.ctrl.copy())
            mujoco.mj_step(m, d)

    plant.robot.step = recording_step  # type: ignore[method-assign]
    simulate(scenario, plant=plant)
    end = np.zeros_like(start)
    mujoco.mj_getState(m, d, end, kind)
    return m, start, np.array(controls), end


def moving_physics_steps_per_second(scenario_name: str = _SCENARIO) -> float:
    """Returns steps/s of the physics alone along the closed loop's own motion.

    a is the robot at rest, where MuJoCo's constraint solver needs no iteration; a
    driving, turning robot costs more per step. This replays the torques of one
    closed-loop run open-loop in C (``mujoco.rollout``, one thread, the same initial
    state): b could not beat it with a free controller. The replay must end where
    the run ended (the physics is deterministic), or it raises.
    """
    import mujoco
    from mujoco import rollout

    m, start, controls, end = record_run(scenario_name)
    ctrl = controls[None]
    replay = mujoco.MjData(m)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        states, _ = rollout.rollout(m, replay, start[None], ctrl)
        best = min(best, time.perf_counter() - t0)
    if not np.allclose(states[0, -1], end, rtol=0.0, atol=1e-9):
        raise RuntimeError("the open-loop replay left the closed-loop trajectory")
    return ctrl.shape[1] / best


def _process_wall(args: Sequence[str]) -> float:
    """Returns the wall time of a subprocess, s (it must succeed)."""
    t0 = time.perf_counter()
    subprocess.run(args, check=True, capture_output=True, cwd=_ROOT)
    return time.perf_counter() - t0


def _twr() -> list[str]:
    return [sys.executable, "-m", "twr"]


def own_peak_rss_mib() -> float:
    """Returns this process's peak resident memory, MiB (VmHWM).

    Not ``getrusage(RUSAGE_SELF)``: Linux carries ``ru_maxrss`` across ``exec``, so a
    process started from a larger one (the bench itself) would report that one's size.
    Falls back to it where ``/proc`` is missing.
    """
    try:
        with open("/proc/self/status") as f:
            return int(next(ln.split()[1] for ln in f if ln.startswith("VmHWM:"))) / 1024
    except (OSError, StopIteration):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


_PEAK_RSS = """
import sys
from twr.bench import own_peak_rss_mib
from twr.cli import main
status = main(["run", "paper-1", "--plant", "mujoco"])
print("PEAK_MiB", own_peak_rss_mib())
sys.exit(status)
"""


def peak_rss_mb() -> float:
    """Returns the peak resident memory of a fresh ``twr run paper-1`` process, MB."""
    out = subprocess.run(
        [sys.executable, "-c", _PEAK_RSS], check=True, capture_output=True, text=True, cwd=_ROOT
    ).stdout
    return float(next(ln.split()[1] for ln in out.splitlines() if ln.startswith("PEAK_MiB")))


_SWEEP_RSS = """
import sys
from twr.bench import memory_sweep
wall, success, parent, child = memory_sweep(int(sys.argv[1]))
print("SWEEP", wall, success, parent, child)
"""


def memory_sweep(runs: int, out: str | None = None) -> tuple[float, float, float, float]:
    """Runs the memory sweep in this process: (wall s, success rate, own and largest
    worker's peak resident memory, MiB). Workers are forked (no exec): getrusage is right."""
    import resource

    from twr import scenario as sc
    from twr.sweep import run_sweep

    base = sc.BUILTIN["paper-1"][1].with_controller(kind="feedforward")
    result = run_sweep(base, runs, seed=0, box=(10.0, 10.0), out=out)
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    s = result.summary
    return s["wall_time_s"], s["success_rate"], own_peak_rss_mib(), child


def sweep_peak_rss_mib(runs: int = 1000) -> tuple[float, float, float, float]:
    """Returns (wall s, success rate, parent MiB, largest worker MiB) of a fresh sweep process.

    :func:`memory_sweep` (as ``scripts/bench_sweep_memory.py`` runs it): paper-1 with
    feedforward from starts in a 10 m x 10 m box, all cores.
    """
    out = subprocess.run(
        [sys.executable, "-c", _SWEEP_RSS, str(runs)],
        check=True,
        capture_output=True,
        text=True,
        cwd=_ROOT,
    ).stdout
    line = next(ln for ln in out.splitlines() if ln.startswith("SWEEP"))
    wall, success, parent, child = (float(v) for v in line.split()[1:])
    return wall, success, parent, child


def machine() -> str:
    """Returns a one-paragraph description of the machine and the software versions."""
    import mujoco

    cpu = "?"
    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return (
        f"{platform.machine()}, {os.cpu_count()} cores (`nproc`), CPU {cpu}, "
        f"Python {platform.python_version()}, mujoco {mujoco.__version__}, "
        f"{datetime.date.today().isoformat()}"
    )


def sweep_steps_per_second(runs: int = 64, engine: str = "auto") -> tuple[float, float]:
    """Returns (physics steps/s, wall s) of ``run_sweep('paper-1', runs, box=(1, 1))``."""
    from twr import sweep
    from twr.scenario import resolve

    dt = resolve(_SCENARIO).simulation.timestep
    t0 = time.perf_counter()
    result = sweep.run_sweep(_SCENARIO, runs, seed=0, box=(1.0, 1.0), engine=engine)
    wall = time.perf_counter() - t0
    steps = sum(round(r["duration_s"] / dt) for r in result.rows if r["duration_s"] is not None)
    return steps / wall, wall


def _sweep_row(
    runs: int = 64,
    moving: float = math.nan,
    repeats: int = 3,
    log: Callable[[str], None] = print,
) -> list[tuple[str, str, str]]:
    """Returns the rows of c: batched sweep (median of ``repeats``, each with a measured
    just before and after it) and process pool (once), each with c / a and c / a'."""
    label = f"c. sweep `run_sweep('{_SCENARIO}', {runs}, box=(1, 1))`, {os.cpu_count()} cores"
    if importlib.util.find_spec("twr.batch") is None:
        return [(label, "measured when `twr.batch` lands", "")]
    sweep_steps_per_second(2)  # warm-up: imports, caches
    rows = []
    for engine, name, times in (("auto", "batch engine", repeats), ("pool", "process pool", 1)):
        cs, walls, a_values, ratios = [], [], [], []
        for i in range(max(1, times)):
            a_before = bare_steps_per_second(steps=60000)
            c, wall = sweep_steps_per_second(runs, engine)
            a = 0.5 * (a_before + bare_steps_per_second(steps=60000))
            cs.append(c)
            walls.append(wall)
            a_values.append(a)
            ratios.append(c / a)
            log(
                f"sweep {name} {i + 1}/{times}: c {c:,.0f} steps/s in {wall:.1f} s, "
                f"a {a:,.0f} steps/s, c/a {c / a:.2f}"
            )
        c, ratio = _median(cs), _median(ratios)
        spread = f", range {min(ratios):.2f}-{max(ratios):.2f}" if len(ratios) > 1 else ""
        goal = _GOALS["sweep_ratio"]
        verdict = "met" if ratio >= goal else "MISSED"
        rows.append(
            (
                f"{label}, {name}" + (f" (median of {len(cs)})" if len(cs) > 1 else ""),
                f"{c:,.0f} steps/s ({_median(walls):.1f} s); c / a = {ratio:.2f}{spread} "
                f"(a {_median(a_values):,.0f}); c / a' = {c / moving:.2f}",
                f">= {goal}: {verdict}" if engine == "auto" else "",
            )
        )
    return rows


def run(
    *,
    repeats: int = 5,
    render: bool = True,
    video: bool = True,
    main_job: bool = True,
    sweep_runs: int = 1000,
    log: Callable[[str], None] = print,
) -> list[tuple[str, str, str]]:
    """Runs the benchmarks and returns the table rows (quantity, value, goal)."""
    ratios, a_values, b_values, sim_walls = [], [], [], []
    closed_loop_run()  # warm-up: imports, caches
    for i in range(repeats):
        # Bare physics just before and after the run, each about as long as the run's
        # loop, so that the load of other jobs on the machine hits both alike.
        a_before = bare_steps_per_second(steps=60000)
        b, wall = closed_loop_run()
        a = 0.5 * (a_before + bare_steps_per_second(steps=60000))
        a_values.append(a)
        b_values.append(b)
        ratios.append(b / a)
        sim_walls.append(wall)
        log(f"repeat {i + 1}/{repeats}: a {a:,.0f} steps/s, b {b:,.0f} steps/s, b/a {b / a:.3f}")
    ratio = _median(ratios)
    moving = moving_physics_steps_per_second()
    a_median = _median(a_values)
    log(f"moving physics: {moving:,.0f} steps/s ({moving / a_median:.2f} a)")
    # With and without the sensor stage, alternately, five readings each; the best of
    # each (the host's load only ever slows a reading down) and their ratio.
    pairs = [
        (bare_steps_per_second(steps=60000), bare_steps_per_second(steps=60000, sensors=False))
        for _ in range(5)
    ]
    sensorless = max(a0 for _, a0 in pairs)
    sensorless_ratio = sensorless / max(a for a, _ in pairs)
    from twr.balancing_plant import BalancingPlant
    from twr.scenario import resolve

    plant = BalancingPlant(resolve(_SCENARIO))
    loop = "whole loop in C" if plant.closed_loop_ready else f"{plant.inner_loop} inner loop"

    def ok(good: bool) -> str:
        return "met" if good else "MISSED"

    rows = [
        ("a. bare physics, mj_step nstep, zero ctrl", f"{a_median:,.0f} steps/s", ""),
        (
            "a'. physics alone along the closed loop's motion (rollout replay)",
            f"{moving:,.0f} steps/s = {moving / a_median:.2f} a: the bound of b / a",
            "",
        ),
        (
            f"b. closed loop, simulate() paper-1 ({loop})",
            f"{_median(b_values):,.0f} steps/s",
            "",
        ),
        (
            "b / a (median of per-repeat ratios)",
            f"{ratio:.2f} (range {min(ratios):.2f}-{max(ratios):.2f})",
            f">= {_GOALS['ratio']}: {ok(ratio >= _GOALS['ratio'])}",
        ),
        (
            "a0. bare physics without MuJoCo's sensor stage (as twr's compiled loops step)",
            f"{sensorless:,.0f} steps/s = {sensorless_ratio:.2f} a (best of 5 each, alternating)",
            "",
        ),
        *_sweep_row(moving=moving, repeats=repeats, log=log),
    ]
    if render:
        from twr.render import render_fps

        preview = _median([render_fps("preview", _SIZE, frames=60) for _ in range(3)])
        high = _median([render_fps("high", _SIZE, frames=20) for _ in range(3)])
        rows += [
            (
                "d. render fps 640x480 preview",
                f"{preview:.0f} fps",
                f">= {_GOALS['preview_fps']:.0f}: {ok(preview >= _GOALS['preview_fps'])}",
            ),
            (
                "d. render fps 640x480 high",
                f"{high:.1f} fps",
                f">= {_GOALS['high_fps']:.0f}: {ok(high >= _GOALS['high_fps'])}",
            ),
        ]
        log(f"render: preview {preview:.0f} fps, high {high:.1f} fps")
    sim_wall = _median(sim_walls)
    cli = _median([_process_wall([*_twr(), "run", _SCENARIO]) for _ in range(3)])
    rows += [
        (
            "e. 20 s paper-1, simulate() call (plant built)",
            f"{sim_wall:.2f} s",
            f"<= {_GOALS['run_s']}: {ok(sim_wall <= _GOALS['run_s'])}",
        ),
        ("e. 20 s paper-1, `twr run` process (imports too)", f"{cli:.2f} s", ""),
    ]
    if video:
        with tempfile.TemporaryDirectory() as tmp:
            mp4 = os.path.join(tmp, "bench.mp4")
            args = [*_twr(), "run", _SCENARIO, "--video", mp4, "--fps", "30"]
            walls = [_process_wall([*args, "--quality", "preview"]) for _ in range(2)]
        wall = _median(walls)
        rows.append(
            (
                "e. 20 s paper-1 + preview MP4 30 fps, `twr run` process",
                f"{wall:.1f} s",
                f"<= {_GOALS['video_s']:.0f}: {ok(wall <= _GOALS['video_s'])}",
            )
        )
        log(f"video run: {wall:.1f} s")
    if main_job:
        with tempfile.TemporaryDirectory() as tmp:  # media/ itself is left as committed
            log("main job: bash scripts/main.sh --out TMP (about a minute) ...")
            wall = _process_wall(["bash", str(_ROOT / "scripts" / "main.sh"), "--out", tmp])
        rows.append(
            (
                "e. README main job, `bash scripts/main.sh --out TMP` (.venv made)",
                f"{wall:.1f} s",
                "",
            )
        )
        log(f"main job: {wall:.1f} s")
    rows.append(("f. peak resident memory, `twr run paper-1`", f"{peak_rss_mb():.0f} MB", ""))
    if sweep_runs:
        log(f"sweep memory: {sweep_runs} runs in a fresh process (about a minute) ...")
        wall, success, parent, child = sweep_peak_rss_mib(sweep_runs)
        rows.append(
            (
                f"f. peak resident memory, {sweep_runs}-run sweep (paper-1 feedforward, 10 x 10 m)",
                f"parent {parent:.0f} MiB, largest worker {child:.0f} MiB "
                f"({wall:.0f} s, {100 * success:.0f} % success)",
                "",
            )
        )
    return rows


def table(rows: Sequence[tuple[str, str, str]]) -> str:
    """Returns the rows as a Markdown table."""
    lines = ["| quantity | value | goal |", "|---|---|---|"]
    lines += [f"| {q} | {v} | {g} |" for q, v, g in rows]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the benchmarks, prints the table and appends it to BENCHMARKS.md (or --append)."""
    from twr.cli import _Parser  # one-line errors, exit status 2, as every twr command

    parser = _Parser(prog="twr bench", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeats", type=int, default=5, help="closed-loop and sweep repeats (median)"
    )
    parser.add_argument("--no-render", action="store_true", help="skip the render fps rows")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4 run")
    parser.add_argument(
        "--no-main-job", action="store_true", help="skip timing the README main job (~1 min)"
    )
    parser.add_argument(
        "--sweep-runs",
        type=int,
        default=1000,
        help="runs of the sweep whose peak memory is measured (0 skips it; 1000: ~75 s)",
    )
    parser.add_argument(
        "--append",
        metavar="FILE.md",
        help="append the table to this file (default: the checkout's BENCHMARKS.md, if any)",
    )
    parser.add_argument("--no-append", action="store_true", help="print the table only")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.sweep_runs < 0:
        parser.error("--sweep-runs must be >= 0")
    target = _append_target(args.append, args.no_append)
    if target is not None and not _writable(target):  # checked before minutes of work
        parser.error(f"--append: cannot write to {target}")
    rows = run(
        repeats=args.repeats,
        render=not args.no_render,
        video=not args.no_video,
        main_job=not args.no_main_job,
        sweep_runs=args.sweep_runs,
    )
    command = "python scripts/bench.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = f"{table(rows)}\n\nMachine: {machine()}. Command: `{command.strip()}`.\n"
    print(text)
    if target is not None:
        stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
        with open(target, "a") as f:
            f.write(f"\n### `twr bench`, {stamp}\n\n{text}")
        print(f"appended to {target}")
    return 0


_LOG = _ROOT / "BENCHMARKS.md"


def _append_target(append: str | None, no_append: bool) -> Path | None:
    """Returns the file the table goes to: --append, else the checkout's BENCHMARKS.md."""
    if no_append:
        return None
    if append:
        return Path(append)
    return _LOG if _LOG.is_file() else None


def _writable(path: Path) -> bool:
    if path.exists():
        return path.is_file() and os.access(path, os.W_OK)
    return path.parent.is_dir() and os.access(path.parent, os.W_OK)


if __name__ == "__main__":
    sys.exit(main())
