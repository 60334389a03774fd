"""Monte Carlo sweeps on a local Dask cluster: success over random starts, rows that depend
on the seed and the run's index alone, failures as rows, resuming, --vary's grids."""

import csv
import json
import math
import os
import subprocess
import sys
import threading

import pytest

from twr import config as sc
from twr.core.errors import ConfigError
from twr.sim import run as sim
from twr.sim.metrics import METRIC_KEYS
from twr.sweep import chunk, options, timeout
from twr.sweep import plan as sweep_plan
from twr.sweep import run as sweep
from twr.sweep.report import format_summary, reproduce_command, wilson_interval


def _base(**top) -> sc.Scenario:
    """paper-1 with the feedforward law and the given top-level fields, via its dict form."""
    doc = sc.to_dict(sc.resolve("paper-1"))
    doc["controller"]["kind"] = "feedforward"
    doc.update(top)
    return sc.from_dict(doc)


BASE = _base()
_TIMING = ("wall_time_s", "realtime_factor")  # the only values that vary between runs


def _without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in _TIMING} for r in rows]


def _plan(base: sc.Scenario, n: int, seed: int, **kw) -> sweep_plan.Plan:
    vary = tuple(sweep_plan.parse_vary(v) for v in kw.pop("vary", ()))
    return sweep_plan.Plan(sc.to_dict(base), n, seed, kw.pop("box", None), vary, **kw)


def test_50_random_starts_all_succeed(tmp_path):
    # 50 starts in a 10 m x 10 m box, any heading, all succeed (no fall, final error
    # <= 0.05 m), run 42 among them: it starts 6.2 m from TWR-B facing away (136 deg),
    # where the law's yaw demand saturates the wheels (tests/test_sim_mujoco.py).
    result = sweep.run_sweep(BASE, 50, seed=0, box=(10.0, 10.0), out=tmp_path)
    assert result.summary["n"] == 50
    assert result.summary["failures"] == []
    # Wilson's 95 % interval for 50 successes of 50, in closed form.
    z, n = 1.959963984540054, 50
    centre = (1.0 + z * z / (2 * n)) / (1.0 + z * z / n)
    half = z / (1.0 + z * z / n) * math.sqrt(z * z / (4 * n * n))
    low, high = result.summary["success_rate_ci95"]
    assert low == pytest.approx(centre - half, abs=1e-9)
    assert high == pytest.approx(min(1.0, centre + half), abs=1e-9)
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 50 and set(METRIC_KEYS) <= set(rows[0])
    assert {"run", "seed", "x0_m", "y0_m", "heading0_deg", "success", "error"} <= set(rows[0])
    assert [int(r["run"]) for r in rows] == list(range(50))
    xs = [float(r["x0_m"]) for r in rows]
    assert min(xs) >= 1.0 - 5.0 and max(xs) <= 1.0 + 5.0  # centred on TWR-B's start
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["success_rate"] == 1.0
    worst = summary["worst_runs"]
    assert len(worst) == 10 and worst[0]["final_position_error_m"] == max(
        float(r["final_position_error_m"]) for r in rows
    )
    assert all(os.path.isfile(w["toml"]) for w in worst)  # each reproducible alone
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"
    assert not (tmp_path / "failures").exists()  # made only for a failed run


def test_failures_are_rows_with_a_command_that_reproduces_them(tmp_path):
    # Pushes of 0-400 N for 0.1 s: above about 131 N the robot falls (test_faults), so of
    # eight draws some fall; each failure gets a TOML that `twr run` reproduces exactly.
    base = _base(duration=12.0, push=[{"force_n": 10.0, "start_s": 3.0, "duration_s": 0.1}])
    seen = []
    result = sweep.run_sweep(
        base,
        8,
        seed=3,
        vary=["push.0.force_n=0:400"],
        out=tmp_path,
        progress=lambda done, failed: seen.append((done, failed)),
    )
    failures = result.summary["failures"]
    assert seen[0] == (0, 0) and seen[-1] == (8, len(failures)) and seen == sorted(seen)
    assert 0 < len(failures) < 8, [r["push.0.force_n"] for r in result.rows]
    for f in failures:
        row = result.rows[f["run"]]
        assert row["fell"] and row["error"].startswith("fell")
        assert row["push.0.force_n"] > 131.0
    f = failures[0]
    assert f["command"] == reproduce_command(tmp_path, f["run"])
    metrics = tmp_path / "m.json"
    cmd = f["command"].split()[1:] + ["--metrics", str(metrics)]
    proc = subprocess.run([sys.executable, "-m", "twr", *cmd], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    alone = json.loads(metrics.read_text())
    row = result.rows[f["run"]]
    for key in ("fall_time_s", "max_position_error_m", "final_position_error_m", "max_pitch_deg"):
        assert alone[key] == row[key], key  # bit for bit: same document, same seed


@pytest.mark.parametrize(
    "plant,n,duration", [("kinematic", 12, 20.0), ("mujoco", 4, 3.0)]
)  # fmt: skip
def test_rows_depend_on_the_seed_and_the_index_alone(plant, n, duration, tmp_path):
    # Run i draws from default_rng([seed, i]) and is deterministic given its document,
    # so the sweep on one worker, on two, and each run computed alone in this process
    # (no Dask, one chunk per run) give the same rows bit for bit, as read back from
    # the CSV, column order included; only the wall times differ.
    base = _base(duration=duration)
    kw = dict(box=(4.0, 4.0), vary=["robot.speed=0:1"], plant=plant)
    one = sweep.run_sweep(base, n, seed=5, workers=1, out=tmp_path / "one", **kw).rows
    two = sweep.run_sweep(base, n, seed=5, workers=2, out=tmp_path / "two", **kw).rows
    plan = _plan(base, n, 5, run_timeout=None, **kw)
    alone = [chunk.run_chunk(plan, i, i + 1)[0] for i in reversed(range(n))][::-1]
    assert [list(r) for r in one] == [list(r) for r in two] == [plan.columns] * n
    assert _without_timing(one) == _without_timing(two)
    assert _without_timing(one) == _without_timing([{k: r[k] for k in plan.columns} for r in alone])
    assert [r["run"] for r in two] == list(range(n))
    assert all(r["fell"] is not None for r in one)  # runs compared, not error rows
    other = sweep.run_sweep(base, n, seed=6, workers=1, **kw).rows
    assert [r["x0_m"] for r in other] != [r["x0_m"] for r in one]


def test_run_row_is_one_run_as_data():
    doc = sc.to_dict(_base(duration=2.0))
    row = chunk.run_row(doc, "kinematic", 7, {"robot.speed": 0.0})
    assert row["run"] == 7 and row["seed"] == doc["seed"] and row["robot.speed"] == 0.0
    assert set(METRIC_KEYS) <= set(row) and row["error"] == ""
    expected = sim.simulate(sc.from_dict(doc), plant="kinematic").metrics
    assert {k: row[k] for k in METRIC_KEYS if k not in _TIMING} == {
        k: v for k, v in expected.items() if k not in _TIMING
    }
    doc["controller"]["kind"] = "nothing"  # a document that does not parse is a failed row
    bad = chunk.run_row(doc, "kinematic")
    assert bad["error"].startswith("ConfigError") and not bad["success"]
    assert all(bad[k] is None for k in METRIC_KEYS)


def _raise_on_some(scenario, **kw):
    if scenario.seed % 3 == 0:
        raise RuntimeError("boom\nsecond line")
    return _REAL_SIMULATE(scenario, **kw)


_REAL_SIMULATE = sim.simulate


def test_exceptions_are_rows(monkeypatch, tmp_path):
    # The local cluster's workers are forked from this process when it starts, so
    # they run the patched twr.sim.run.simulate.
    monkeypatch.setattr(sim, "simulate", _raise_on_some)
    result = sweep.run_sweep(
        BASE, 10, seed=1, box=(2.0, 2.0), workers=2, plant="kinematic", out=tmp_path
    )
    rows = result.rows
    assert [r["run"] for r in rows] == list(range(10))
    bad = [r for r in rows if r["error"]]
    assert bad and all(r["error"] == "RuntimeError: boom second line" for r in bad)
    assert all(not r["success"] and all(r[k] is None for k in METRIC_KEYS) for r in bad)
    assert [r["seed"] % 3 == 0 for r in rows] == [bool(r["error"]) for r in rows]
    assert result.summary["n_error"] == len(bad)
    tomls = sorted(p.name for p in (tmp_path / "failures").iterdir())
    assert tomls == [f"run-{r['run']:04d}.toml" for r in bad]


def _die_in_run_1(scenario, **kw):
    if scenario.name.endswith("-run-0001"):
        os._exit(3)  # the worker killed outright (a crash in C, out of memory)
    return _REAL_SIMULATE(scenario, **kw)


def test_a_run_that_kills_every_worker_it_meets_is_a_row(monkeypatch, tmp_path):
    # The scheduler gives a task whose workers died to another worker, up to Dask's
    # allowed-failures (3); then the client runs the task's runs one by one, and the
    # run that still kills its worker is a row. The other runs are not lost.
    monkeypatch.setattr(sim, "simulate", _die_in_run_1)  # inherited by the forked workers
    rows = sweep.run_sweep(BASE.replace(duration=1.0), 4, workers=2, plant="kinematic").rows
    assert [r["run"] for r in rows] == [0, 1, 2, 3]
    assert rows[1]["error"].startswith("worker lost: KilledWorker") and not rows[1]["success"]
    assert all(r["error"] == "" and r["engine"] for r in rows if r["run"] != 1)


def test_a_run_past_its_timeout_is_a_row(tmp_path):
    # A 100 s MuJoCo run takes seconds of wall time; 0.3 s stops it, whichever worker
    # thread runs it (a run that went on would end as a row without an error), and the
    # sweep goes on.
    base = _base(duration=100.0)
    result = sweep.run_sweep(base, 2, run_timeout=0.3, workers=2, out=tmp_path)
    for r in result.rows:
        assert r["error"] == "timeout: run exceeded --run-timeout 0.3 s" and not r["success"]
        assert all(r[k] is None for k in METRIC_KEYS)


def test_the_watchdog_raises_in_its_thread_and_never_later():
    # A busy loop in a thread that is not the main one (as a Dask task's) is stopped;
    # and calls that end about when their watchdog fires either return or raise
    # inside call_with_timeout, never afterwards.
    errors = []

    def spin():
        try:
            timeout.call_with_timeout(lambda: [None for _ in iter(int, 1)], 0.05)
        except timeout.RunTimeout as exc:
            errors.append(exc)

    thread = threading.Thread(target=spin)
    thread.start()
    thread.join(5.0)
    assert not thread.is_alive() and len(errors) == 1

    def work():
        return sum(range(2000))

    outcomes = set()
    for _ in range(300):
        try:
            outcomes.add(timeout.call_with_timeout(work, 2e-5))
        except timeout.RunTimeout:
            outcomes.add("timeout")
        sum(range(20000))  # where a late exception would land
    assert outcomes <= {sum(range(2000)), "timeout"}


def test_resume_continues_from_the_csv_and_refuses_another_command(tmp_path):
    # A complete sweep, then the same CSV cut after run 2 with a torn fourth line (as an
    # interruption leaves it): --resume writes the same file again, but for wall times.
    kw = dict(box=(4.0, 4.0), plant="kinematic", vary=["robot.speed=0:1"])
    base = _base(duration=2.0)
    whole = sweep.run_sweep(base, 7, seed=2, out=tmp_path, **kw).rows
    path = tmp_path / "sweep.csv"
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:4]) + lines[4][:10])
    seen = []
    resumed = sweep.run_sweep(
        base, 7, seed=2, out=tmp_path, resume=True, progress=lambda d, f: seen.append(d), **kw
    )
    assert seen[0] == 3 and seen[-1] == 7
    assert resumed.summary["resumed_at"] == 3
    assert _without_timing(resumed.rows) == _without_timing(whole)
    assert [r["wall_time_s"] for r in resumed.rows[:3]] == [r["wall_time_s"] for r in whole[:3]]
    before = path.read_bytes()
    for other in (dict(seed=3), dict(vary=["robot.speed=0:2"])):
        with pytest.raises(ConfigError, match="--resume: .* records another command"):
            sweep.run_sweep(base, 7, out=tmp_path, resume=True, **{"seed": 2, **kw, **other})
    assert path.read_bytes() == before
    with pytest.raises(ConfigError, match="--resume: no interrupted sweep"):
        sweep.run_sweep(base, 7, out=tmp_path / "new", resume=True, **kw)


def test_every_numeric_field_can_be_varied_on_its_grid():
    base = _base(push=[{"force_n": 10.0, "start_s": 3.0, "duration_s": 0.1}]).replace(
        estimator=sc.EstimatorConfig(kind="complementary")
    )
    fields = [
        "robot.torque_limit=0.5:2",  # absent from the base: the model's limit
        "ground.friction=0.3:1.2",  # absent from the base too
        "push.0.force_n=0:50",
        "push[0].direction_deg=-90:90",
        "sensors.latency_ms=0:9",  # whole inner periods of 2 ms
        "sensors.encoder_counts=100:2000",
        "simulation.inner_rate_hz=200:500",  # periods of whole 1 ms steps
        "reference.segments.1.w=0.5:1",
        "controller.v_max=1:3",
    ]
    plan = _plan(base, 30, 0, vary=fields, plant="mujoco", run_timeout=None)
    sweep_plan.check_vary(plan.base, plan.vary, "mujoco")
    for i in range(30):
        doc, drawn = sweep_plan.draw_run(plan, i)
        scenario = sc.from_dict(doc)  # each draw a valid scenario
        period_ms = 1000.0 / scenario.simulation.inner_rate_hz
        assert (
            abs(
                drawn["sensors.latency_ms"] / period_ms
                - round(drawn["sensors.latency_ms"] / period_ms)
            )
            < 1e-9
        )
        assert isinstance(drawn["sensors.encoder_counts"], int)
        steps = 1.0 / (drawn["simulation.inner_rate_hz"] * 0.001)
        assert abs(steps - round(steps)) < 1e-9
        assert scenario.robot.torque_limit == drawn["robot.torque_limit"]
        assert scenario.pushes[0].force_n == drawn["push.0.force_n"]
        assert scenario.ground.friction == drawn["ground.friction"]
    assert sweep_plan.draw_run(plan, 4) == sweep_plan.draw_run(plan, 4)  # index alone


def test_summary_text_names_the_start_and_the_ranges():
    base = _base(duration=1.0)
    fixed = format_summary(sweep.run_sweep(base, 1, plant="kinematic"))
    assert "fixed start" in fixed and "None" not in fixed
    boxed = format_summary(
        sweep.run_sweep(base, 2, box=(4, 2.5), vary=["robot.speed=0:1"], plant="kinematic")
    )
    assert "box 4 x 2.5 m" in boxed and "robot.speed in [0, 1]" in boxed and "95 % CI" in boxed


def test_wilson_interval():
    # Values of the Wilson score interval at 95 % (Newcombe 1998, table I: 15/148
    # -> 0.0624-0.1605; 0/20 -> 0-0.1611).
    assert [round(x, 4) for x in wilson_interval(15, 148)] == [0.0624, 0.1605]
    assert [round(x, 4) for x in wilson_interval(0, 20)] == [0.0, 0.1611]


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"n": 0}, "--n"),
        ({"n": 5, "box": (-1.0, 2.0)}, "--box"),
        ({"n": 5, "box": (1.0,)}, "--box"),
        ({"n": 5, "vary": ["mismatch.nothing=0:1"]}, "--vary mismatch.nothing"),
        ({"n": 5, "vary": ["mismatch.chassis_mass_scale=1.2:0.8"]}, "--vary"),
        ({"n": 5, "vary": ["ground.slope_deg=0:60"]}, "ground.slope_deg"),
        ({"n": 5, "vary": ["controller.kind=0:1"]}, "--vary controller.kind: is not a number"),
        ({"n": 5, "vary": ["estimator=0:1"]}, "--vary estimator: is a table"),
        ({"n": 5, "vary": ["seed=0:1"]}, "--vary seed"),
        ({"n": 5, "vary": ["push.0.force_n=0:1"]}, "--vary push.0.force_n"),
        ({"n": 5, "vary": ["sensors.encoder_counts=0:100"]}, "--vary sensors.encoder_counts"),
        ({"n": 5, "vary": ["robot.speed=0:1", "robot.speed=0:2"]}, "--vary robot.speed"),
        ({"n": 5, "vary": ["ground.friction=0.5:1"], "plant": "kinematic"}, "ground.friction"),
        ({"n": 5, "vary": ["push.0.force_n=0:1"], "plant": "kinematic"}, "push.0.force_n"),
        ({"n": 5, "seed": -1}, "--seed"),
        ({"n": 5, "workers": 0}, "--workers"),
        ({"n": 5, "workers": 2, "scheduler": "tcp://127.0.0.1:1"}, "--workers"),
        ({"n": 5, "scheduler": "127.0.0.1:8786"}, "--scheduler"),
        ({"n": 5, "run_timeout": 0.0}, "--run-timeout"),
        ({"n": 5, "run_timeout": options.MAX_RUN_TIMEOUT_S * 1.01}, "--run-timeout"),
        ({"n": options.MAX_RUNS + 1}, "--n"),
        ({"n": 5, "box": (1.0, options.MAX_BOX_M * 1.01)}, "--box"),
        ({"n": 5, "workers": options.WORKERS_PER_CORE * (os.cpu_count() or 1) + 1}, "--workers"),
        ({"n": 5, "plant": "real"}, "--plant"),
    ],
)
def test_bad_arguments(kwargs, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace(".", r"\.")):
        sweep.run_sweep(BASE, **kwargs)


@pytest.mark.parametrize(
    "duration,n,vary",
    [
        (1e4, 10_001, []),  # 1e7 steps a run at 1 ms: 1.0001e11 steps
        (1.0, 20_000, ["duration=1:9000"]),  # the longest draw counts: 1.8e11
        (20.0, 600_000, ["simulation.timestep=0.0001:0.001"]),  # and the finest step: 1.2e11
    ],
)
def test_a_sweep_of_too_many_physics_steps_is_refused(duration, n, vary, tmp_path):
    with pytest.raises(ConfigError, match=r"^--n: .* physics steps .* more than 1e\+11"):
        sweep.run_sweep(BASE.replace(duration=duration), n, vary=vary, out=tmp_path / "o")
    assert not (tmp_path / "o").exists()
    # 10,000 runs of 1e7 steps are exactly the bound, and pass it.
    options.check_work(
        _plan(BASE.replace(duration=1e4), 10_000, 0, plant="mujoco", run_timeout=None)
    )


def test_the_kinematic_plant_refuses_to_vary_what_it_ignores():
    with pytest.raises(ConfigError, match=r"kinematic plant ignores \[sensors\]"):
        sweep.run_sweep(BASE, 2, vary=["sensors.gyro_noise=0:1"], plant="kinematic")


def test_unusable_out_is_refused_before_any_run(tmp_path, monkeypatch):
    runs = []
    monkeypatch.setattr(sim, "simulate", lambda *args, **kwargs: runs.append(args))
    blocker = tmp_path / "file"
    blocker.write_text("")
    (tmp_path / "taken" / "sweep.csv").mkdir(parents=True)
    for out in (blocker, tmp_path / "missing" / "out", tmp_path / "taken"):
        with pytest.raises(ConfigError, match="--out"):
            sweep.run_sweep(BASE, 2, out=out, workers=1, plant="kinematic")
    assert not runs and not (tmp_path / "missing").exists()
    assert sorted(p.name for p in (tmp_path / "taken").iterdir()) == ["sweep.csv"]


def test_a_folder_another_sweep_writes_is_refused(tmp_path):
    import fcntl

    (tmp_path / "sweep.csv").write_text("")
    with (tmp_path / "sweep.csv").open("a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        with pytest.raises(ConfigError, match="--out: another sweep is writing"):
            sweep.run_sweep(BASE, 1, out=tmp_path, workers=1, plant="kinematic")
