"""The compiled inner loop (twr.compiled, _inner.c) against the Python loop it stands for.

The two are independent implementations of one algorithm (state read, fall checks,
command shaping, LQR/LQI, torques, physics steps). The C twin performs the same IEEE
double operations in the same order (compiled with -ffp-contract=off, no fast-math)
and calls the same libm functions (atan2, sin, cos; the square root is exact in
both), so the runs must be equal to the last bit: no tolerance. A wrong index, a
swapped wheel, a missed branch or a different rounding shows up here.
"""

import dataclasses
import math

import numpy as np
import pytest

from twr import compiled
from twr import scenario as sc
from twr.balance import BalanceController
from twr.balancing_plant import BalancingPlant
from twr.robot import DEFAULT_SCENE
from twr.sim import simulate


def _variant(name: str, **tables) -> sc.Scenario:
    data = sc.to_dict(sc.BUILTIN[name][1])
    for table, values in tables.items():
        data[table] = {**data.get(table, {}), **values}
    return sc.from_dict(data)


def _python_plant(scenario, monkeypatch) -> BalancingPlant:
    plant = BalancingPlant(scenario, inner_loop="python")
    assert plant.inner_loop == "python"
    return plant


def test_environment_switch_keeps_the_python_loop(monkeypatch):
    monkeypatch.setenv("TWR_COMPILED", "0")
    assert BalancingPlant(sc.BUILTIN["paper-1"][1]).inner_loop == "python"


def _compiled_plant(scenario) -> BalancingPlant:
    plant = BalancingPlant(scenario)
    # These machines have a C compiler: a build failure is a bug to see, not to skip.
    assert plant.inner_loop == "compiled", compiled.failure()
    return plant


def _same(va, vb) -> bool:
    both_nan = isinstance(va, float) and isinstance(vb, float) and math.isnan(va) and math.isnan(vb)
    return both_nan or va == vb


def _assert_same_run(a, b):
    assert a.log.keys() == b.log.keys()
    for key in a.log:
        np.testing.assert_array_equal(a.log[key], b.log[key], err_msg=key)
    for key in set(a.metrics) - {"wall_time_s", "realtime_factor"}:
        assert _same(a.metrics[key], b.metrics[key]), key
    assert a.extras["fall_reason"] == b.extras["fall_reason"]


@pytest.mark.parametrize(
    "scenario",
    [
        sc.BUILTIN["paper-1"][1],  # LQI with its reference model, turns
        sc.BUILTIN["paper-2"][1],  # large transient: the shaper's limits all bite
        _variant("paper-1", balance={"integral_weight": 0.0}),  # plain LQR
        _variant("paper-2", robot={"torque_limit": 0.6}),  # saturation, anti-windup
        _variant("paper-1", ground={"slope_deg": 4.0}),  # a simulated robot != nominal
    ],
    ids=["paper-1", "paper-2", "lqr", "saturating", "slope"],
)
def test_compiled_loop_runs_the_python_loop(scenario, monkeypatch):
    # Three ways, one run: the whole loop in C (simulate's default here), the Python
    # outer loop around the compiled inner loop (as when rendering), all in Python.
    closed = simulate(scenario, plant=_compiled_plant(scenario))
    _assert_same_run(closed, simulate(scenario, plant=_python_plant(scenario, monkeypatch)))
    _assert_same_run(closed, _python_outer_loop(scenario))


def _python_outer_loop(scenario, progress=None):
    """simulate() with the Python outer loop (an on_update callback asks for it) around
    the compiled inner loop."""
    plant = _compiled_plant(scenario)
    return simulate(scenario, plant=plant, progress=progress, on_update=lambda *_: None)


@pytest.mark.parametrize("kind", ["paper", "feedforward", "scheduled", "kanayama"])
def test_the_c_tracking_law_is_the_python_law(kind):
    # Each law from a start a few metres off, askew (paper-1's turns for the
    # scheduled gains), and from behind facing away: the heading error near pi.
    base = _variant("paper-1", controller={"kind": kind}).replace(duration=8.0)
    for start in ((-2.0, 3.5, math.radians(-60.0)), (3.0, -1.0, math.radians(150.0))):
        scenario = base.replace(robot=dataclasses.replace(base.robot, start=start))
        _assert_same_run(simulate(scenario, plant=_compiled_plant(scenario)),
                         _python_outer_loop(scenario))  # fmt: skip


def test_compiled_loop_reports_the_same_fall(monkeypatch):
    # 0.25 N m per wheel cannot catch the paper-2 start: the robot falls mid-run.
    scenario = _variant("paper-2", robot={"torque_limit": 0.25})
    a = simulate(scenario, plant=_compiled_plant(scenario))
    b = simulate(scenario, plant=_python_plant(scenario, monkeypatch))
    assert a.metrics["fell"] and "pitch" in a.extras["fall_reason"]
    _assert_same_run(a, b)


def test_a_fall_between_two_c_calls_and_the_progress_are_the_python_loops():
    # A 1 s run has 100 outer updates, so with progress the C loop is called once per
    # update and the fall is always seen at the end of a call: the next call must only
    # log the last row. The progress reports must be the Python loop's too.
    base = _variant("paper-1", simulation={"pitch_limit_deg": 3.0}).replace(duration=1.0)
    scenario = base.replace(robot=dataclasses.replace(base.robot, start=(-2.0, 3.5, -1.0)))
    seen_c, seen_python = [], []
    a = simulate(scenario, plant=_compiled_plant(scenario), progress=seen_c.append)
    b = _python_outer_loop(scenario, progress=seen_python.append)
    assert a.metrics["fell"] and 0.0 < a.metrics["fall_time_s"] < 1.0
    _assert_same_run(a, b)
    assert seen_c == seen_python and len(seen_c) > 3


@pytest.mark.parametrize("case", ["end", "fall", "fall between calls"])
def test_the_c_loop_leaves_the_data_as_the_python_loop_does(case):
    # The whole loop in C skips MuJoCo's sensor stage in calls of 32 steps or more and
    # runs its last physics step again with it on. The data after the run, sensor
    # readings and warning counts included, must be what the Python outer loop (sensors
    # on at every step) leaves, to the last bit, at the end of a run, at a fall, and at
    # a fall seen between two C calls; and the model's flags must be as they were.
    # Every case makes calls of 50 steps or more (one per 1 % of the run; a 1 s run at
    # a 25 Hz outer rate, one per 40-step update).
    base = sc.BUILTIN["paper-1"][1].replace(duration=5.0)
    progress = None
    if case == "fall":
        base = _variant("paper-2", robot={"torque_limit": 0.25})
    elif case == "fall between calls":
        base = _variant(
            "paper-1", simulation={"pitch_limit_deg": 3.0}, controller={"rate_hz": 25.0}
        ).replace(duration=1.0)
        base = base.replace(robot=dataclasses.replace(base.robot, start=(-2.0, 3.5, -1.0)))
        progress = [].append
    plants = [_compiled_plant(base), _compiled_plant(base)]
    flags = plants[0].robot.model.opt.disableflags
    runs = [simulate(base, plant=plants[0], progress=progress)]
    runs.append(simulate(base, plant=plants[1], progress=progress, on_update=lambda *_: None))
    assert runs[0].metrics["fell"] == (case != "end")
    _assert_same_run(*runs)
    assert plants[0].robot.model.opt.disableflags == flags
    a, b = (p.robot.data for p in plants)
    assert a.sensordata.size > 0 and np.any(a.sensordata != 0.0)
    for field in ("qpos", "qvel", "qacc", "qacc_warmstart", "ctrl", "sensordata", "xpos"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert a.time == b.time
    assert [w.number for w in a.warning] == [w.number for w in b.warning]


_ERROR_CALLBACK = """
#include <mujoco/mujoco.h>
double twr_test_error_time = 1e9;
void twr_test_control(const mjModel* m, mjData* d) {
  if (d->time >= twr_test_error_time) mju_error("injected error at %g s", d->time);
}
"""


@pytest.mark.parametrize("error_time", [1.9995, 2.0105], ids=["first step of a call", "mid-call"])
def test_a_mujoco_error_in_a_c_run_leaves_the_python_loops_data(tmp_path, error_time):
    # A MuJoCo error in the C loop (here raised by a control callback at a given time)
    # must raise as in the Python loop and leave the same data, sensor readings
    # included: the C loop runs the failing step again with the sensor stage on, after
    # the step before it if that was in the same call (for the acceleration sensors,
    # which the failing step does not reach). A 5 s run makes 50-step calls; the step
    # from t = 2.000 s starts one (its clock reads just under 2 after 2000 additions of
    # 1 ms), the one from 2.011 s is inside one.
    import ctypes
    import os
    import subprocess

    import mujoco

    source = tmp_path / "callback.c"
    source.write_text(_ERROR_CALLBACK)
    library = tmp_path / "callback.so"
    include = os.path.join(os.path.dirname(mujoco.__file__), "include")
    libmujoco = compiled.mujoco_library_path()
    folder, name = os.path.split(libmujoco)
    command = ["cc", "-shared", "-fPIC", f"-I{include}", str(source), "-o", str(library)]
    command += [f"-L{folder}", f"-l:{name}", f"-Wl,-rpath,{folder}"]
    subprocess.run(command, check=True)
    callback = ctypes.CDLL(str(library))
    when = ctypes.c_double.in_dll(callback, "twr_test_error_time")
    hook = ctypes.c_void_p.in_dll(ctypes.CDLL(libmujoco), "mjcb_control")
    control = ctypes.cast(callback.twr_test_control, ctypes.c_void_p).value
    scenario = sc.BUILTIN["paper-1"][1].replace(duration=5.0)
    plants = [_compiled_plant(scenario), _compiled_plant(scenario)]
    for plant, on_update in zip(plants, (None, lambda *_: None), strict=True):
        hook.value, when.value = control, error_time
        try:
            with pytest.raises(mujoco.FatalError, match="injected error"):
                simulate(scenario, plant=plant, on_update=on_update)
        finally:
            hook.value, when.value = None, 1e9
    a, b = (p.robot.data for p in plants)
    assert plants[0].robot.model.opt.disableflags == plants[1].robot.model.opt.disableflags
    for field in ("qpos", "qvel", "qacc", "ctrl", "sensordata", "xpos", "cacc", "cfrc_ext"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert a.time == b.time
    assert [w.number for w in a.warning] == [w.number for w in b.warning]


def test_compiled_loop_without_reference_model(monkeypatch):
    # The textbook LQI (x_d = s_ref, u_d = 0) is a branch no built-in plant uses.
    scenario = sc.BUILTIN["paper-1"][1]
    runs = []
    for plant in (_compiled_plant(scenario), _python_plant(scenario, monkeypatch)):
        b = plant.balance
        plant.balance = BalanceController(
            b.K, rate_hz=b.rate_hz, torque_limit=b.torque_limit, K_i=b.K_i,
            integral_limit=b.integral_limit,
        )  # fmt: skip
        plant.rebuild_inner_loop()  # the compiled loop packs its constants when built
        runs.append(simulate(scenario, plant=plant))
    _assert_same_run(*runs)


def test_compiled_state_reads_back_into_the_python_objects(monkeypatch):
    # After each call the shaper, the balance controller and the plant read as if the
    # Python loop had run: compare them after one outer period of both.
    scenario = sc.BUILTIN["paper-2"][1]
    plants = (_compiled_plant(scenario), _python_plant(scenario, monkeypatch))
    for plant in plants:
        plant.reset(np.array(scenario.robot.start), scenario.robot.speed)
        plant.advance(0.8, 0.5, 7)  # 7 steps: ends between two inner updates
    a, b = plants
    assert (a.shaper.v, a.shaper.w) == (b.shaper.v, b.shaper.w)
    assert a.balance.integral == b.balance.integral
    assert a.balance.model_state == b.balance.model_state
    assert a.readings() == b.readings()
    assert a.steps_per_inner == b.steps_per_inner
    assert a._steps_until_inner == b._steps_until_inner == 1
    assert a.saturation_fraction() == b.saturation_fraction()


def test_state_fields_match_the_layout():
    # The plant unpacks the state tuple positionally: its length must be the layout's.
    assert len(compiled.STATE_FIELDS) == 19
    assert compiled.STATE_FIELDS[0] == "shaper_v" and compiled.STATE_FIELDS[-1] == "fall_pitch"
    assert compiled.fall_reason(2, math.radians(31.0)) == "pitch 31.0 deg beyond the limit"


def test_parameters_are_checked():
    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    with pytest.raises(ValueError, match="parameters missing"):
        compiled.InnerLoop({}, plant.robot.model, plant.robot.data, compiled.load())


def test_a_mujoco_error_raises_as_mj_step_does_and_the_process_goes_on():
    # MuJoCo's default handler exits the process; inside the compiled loop an error must
    # come back as mujoco.FatalError, as from mujoco.mj_step. A 4 kB arena cannot hold
    # the wheel contacts (mj_stackAlloc fails on the first step).
    import mujoco

    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    spec = mujoco.MjSpec.from_file(str(DEFAULT_SCENE))
    spec.memory = 4000
    model = spec.compile()
    data = mujoco.MjData(model)
    loop = compiled.InnerLoop(plant.inner_loop_params(), model, data, compiled.load())
    loop.set_state()
    status, _ = loop.advance(0.0, 0.0, 10)
    assert status == compiled.MUJOCO_ERROR and "stack" in loop.error_message()
    # The bindings' own handling still raises, and the plant still runs.
    with pytest.raises(mujoco.FatalError):
        mujoco.mj_step(model, data)
    run = simulate(sc.BUILTIN["paper-1"][1], plant=plant)
    assert not run.metrics["fell"]


_THREADS_THEN_ERROR = """
import ctypes, glob, os, sys, threading
import mujoco
from twr import scenario as sc
from twr.balancing_plant import BalancingPlant
from twr.sim import simulate

scenario = sc.BUILTIN["paper-1"][1].replace(duration=1.0)
plants = [BalancingPlant(scenario) for _ in range(2)]
assert all(p.inner_loop == "compiled" for p in plants)
threads = [threading.Thread(target=simulate, args=(scenario,), kwargs={"plant": p}) for p in plants]
for t in threads:
    t.start()
for t in threads:
    t.join()
print("runs done", flush=True)
lib = ctypes.CDLL(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))[0])
lib.mju_error(b"raised outside twr")  # no twr jump armed: MuJoCo's default, exit 1
print("not reached", flush=True)
"""


def test_compiled_runs_on_two_threads_leave_mujoco_errors_fatal():
    # The error handler is installed once, never swapped per call: two threads running
    # compiled loops at once cannot leave a stale handler behind (which made a later
    # MuJoCo error recurse until the process crashed with a segfault, status -11).
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-c", _THREADS_THEN_ERROR], capture_output=True, text=True, timeout=120
    )
    assert "runs done" in done.stdout and "not reached" not in done.stdout
    assert done.returncode == 1, done.stderr
    assert "raised outside twr" in done.stderr


def test_a_non_finite_command_falls_alike(monkeypatch):
    # NaN reaches the torques: MuJoCo flags bad controls, or the state goes non-finite.
    scenario = sc.BUILTIN["paper-1"][1]
    plants = (_compiled_plant(scenario), _python_plant(scenario, monkeypatch))
    for plant in plants:
        plant.reset(np.array(scenario.robot.start), scenario.robot.speed)
        plant.advance(1.0, 0.0, 37)
        plant.advance(math.nan, 0.0, 200)
    a, b = plants
    assert a.fell and a.fall_reason == b.fall_reason and a.fall_time == b.fall_time
    assert np.array_equal(a.robot.data.qpos, b.robot.data.qpos, equal_nan=True)


def test_the_c_loop_reads_the_state_as_the_robot_does():
    # Random chassis poses with roll and pitch up to 0.3 rad and any heading, random
    # rates: the C state read must equal Robot.balance_floats bit for bit (a libm or
    # CPython function that rounds differently, such as hypot, would show here).
    import mujoco

    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    robot, loop = plant.robot, plant._compiled
    rng = np.random.default_rng(3)
    m, d = robot.model, robot.data
    for _ in range(2000):
        roll, pitch = rng.uniform(-0.3, 0.3, 2)
        heading = rng.uniform(-math.pi, math.pi)
        quat = np.zeros(4)
        mujoco.mju_euler2Quat(quat, np.array([roll, pitch, heading]), "XYZ")
        d.qpos[robot.root_qposadr + 3 : robot.root_qposadr + 7] = quat
        d.qvel[:] = rng.normal(0.0, 2.0, m.nv)
        mujoco.mj_kinematics(m, d)
        assert loop.balance_state() == robot.balance_floats()


def test_without_a_compiler_the_run_goes_on_in_python(tmp_path):
    # A fresh process, an empty cache and no compiler: one line says why, the run still
    # completes (exit 0) with the same metrics as the compiled loop gives.
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "CC": str(tmp_path / "no-such-cc"), "TWR_CACHE_DIR": str(tmp_path)}
    metrics = tmp_path / "m.json"
    command = ["run", "paper-1", "--duration", "2", "--metrics", str(metrics)]
    done = subprocess.run(
        [sys.executable, "-m", "twr", *command],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    notes = [line for line in done.stderr.splitlines() if "inner loop runs in Python" in line]
    assert len(notes) == 1 and "no C compiler" in notes[0]
    python = json.loads(metrics.read_text())
    scenario = sc.BUILTIN["paper-1"][1].replace(duration=2.0)
    ours = simulate(scenario, plant=_compiled_plant(scenario)).metrics
    key = "final_position_error_m"
    assert python[key] == ours[key]


def test_the_cache_is_readable_by_others_and_a_broken_file_is_built_again(tmp_path):
    # Each build in a fresh process (a loaded library must not be overwritten in place).
    import os
    import stat
    import subprocess
    import sys

    env = {**os.environ, "TWR_CACHE_DIR": str(tmp_path)}
    build = [sys.executable, "-c", "from twr import compiled; assert compiled.load()"]
    done = subprocess.run(build, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    (target,) = tmp_path.glob("twr_inner_*.so")
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o755 & ~umask
    target.write_bytes(b"not a shared library")
    done = subprocess.run(build, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "runs in Python" not in done.stderr, done.stderr
    assert target.read_bytes()[:4] == b"\x7fELF"


def test_a_closed_batch_robot_with_a_mujoco_error_stops_alone():
    # Both robots on a model with a 4 kB arena, too small for the wheel contacts: robot
    # 1 fails on its first step, robot 0 starts 1 m up (no contact in 10 steps) and runs
    # its 2 outer periods. Each gets its own status and message, the batch call itself
    # returns, and the failed robot gets one more log row, without a command.
    import mujoco

    plant = _compiled_plant(sc.BUILTIN["paper-1"][1])
    spec = mujoco.MjSpec.from_file(str(DEFAULT_SCENE))
    spec.memory = 4000
    model = spec.compile()
    datas = [mujoco.MjData(model) for _ in range(2)]
    datas[0].qpos[2] = 1.0
    batch = compiled.BatchLoop(plant.inner_loop_params(), model, datas, compiled.load(), 2)
    law = {"kind": compiled.LAW_LINEAR, "v_max": 1.0, "w_max": 1.0, "accel_max": math.inf}
    law["gains"] = (0.0, 0.0, 0.0)
    rows = 3
    zeros = np.zeros(rows)
    columns = {name: zeros for name in ("xb", "yb", "psib", "vb", "wb", "vq", "wq")}
    table = compiled.law_table({**columns, "k": np.zeros((rows, 6))}, rows)
    log, end = batch.run_closed(
        law, [table, table], n_updates=2, steps_per_update=5, total_steps=10,
        columns=("v_cmd", "w_cmd"),
    )  # fmt: skip
    assert batch.status.tolist() == [0, compiled.MUJOCO_ERROR]
    assert batch.message(0) == "" and "stack" in batch.message(1)
    assert end.tolist() == [2, 1]
    assert batch.column("physics_steps").tolist() == [10.0, 0.0]
    assert np.isnan(log[1, 1]).all() and np.isnan(log[1, 2]).all()
    assert log[0, :2].tolist() == [[0.0, 0.0], [0.0, 0.0]]  # u_q - K z with K = 0
    assert np.isnan(log[0, 2]).all()  # the final row: the run is done


def test_a_run_in_c_returns_to_python_between_calls(monkeypatch):
    # Without a progress callback too, the C loop runs in slices of ~1 % of the run, so
    # that Ctrl-C (a KeyboardInterrupt between two calls) stops a long run at once.
    scenario = sc.BUILTIN["paper-1"][1]
    plant = _compiled_plant(scenario)
    run_closed, calls = plant.run_closed, []

    def interrupted(*args, **kwargs):
        calls.append(args[2])  # the updates of this call
        if len(calls) == 3:
            raise KeyboardInterrupt
        return run_closed(*args, **kwargs)

    monkeypatch.setattr(plant, "run_closed", interrupted)
    with pytest.raises(KeyboardInterrupt):
        simulate(scenario, plant=plant)
    assert calls == [(0, 20), (20, 40), (40, 60)]  # 2000 updates of 10 ms: 1 % each


def test_a_subclassed_law_runs_in_the_python_loop(monkeypatch):
    # The C loop twins the four laws of twr.tracking only: a subclass that changes the
    # law must be run as written, not as its parent's C twin. The run starts on the
    # reference, so feedforward's first command is v_b; the subclass halves it.
    from twr import sim, tracking

    class Halved(tracking.FeedforwardController):
        def _command_single(self, a, b, v_b, w_b):
            v, w = super()._command_single(a, b, v_b, w_b)
            return 0.5 * v, w

    scenario = _variant("paper-1", controller={"kind": "feedforward"}).replace(duration=3.0)
    plain = simulate(scenario, plant=_compiled_plant(scenario)).log["v_cmd"][0]
    made = sim.tracking_controller

    def halved(*args, **kwargs):
        c = made(*args, **kwargs)
        return Halved(Q=c.Q, R=c.R, v_max=c.v_max, w_max=c.w_max, accel_max=c.accel_max)

    monkeypatch.setattr(sim, "tracking_controller", halved)
    run = simulate(scenario, plant=_compiled_plant(scenario))
    assert plain > 0.5 and run.log["v_cmd"][0] == 0.5 * plain


def test_a_replaced_advance_is_called_by_simulate():
    # Code that wraps plant.advance (to log, to disturb) keeps the Python loop.
    scenario = sc.BUILTIN["paper-1"][1].replace(duration=1.0)
    plant = _compiled_plant(scenario)
    calls, advance = [], plant.advance

    def counted(v, w, steps):
        calls.append(steps)
        advance(v, w, steps)

    plant.advance = counted
    simulate(scenario, plant=plant)
    assert len(calls) == 100  # one per outer update of 10 ms
