"""Monte Carlo sweeps: success over random starts, failures reproducible, no crash."""

import csv
import json
import os
import subprocess
import sys

import pytest

from twr import scenario as sc
from twr import sim, sweep
from twr.errors import ConfigError
from twr.metrics import METRIC_KEYS
from twr.sweep_report import format_summary, reproduce_command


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


def test_50_random_starts_all_succeed(tmp_path):
    # The bound: 100 % success (no fall, final error <= 0.05 m) over 50 starts in a
    # 10 m x 10 m box, any heading. BENCHMARKS.md's 200-run sweep measured 200/200,
    # worst final error 3.3e-5 m and worst settling 10.4 s of the 20 s.
    result = sweep.run_sweep(BASE, 50, seed=0, box=(10.0, 10.0), out=tmp_path)
    assert result.summary["n"] == 50
    failed = [
        (f["run"], f["error"], f["final_position_error_m"]) for f in result.summary["failures"]
    ]
    assert result.success_rate == 1.0, failed
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 50 and set(METRIC_KEYS) <= set(rows[0])
    assert {"run", "seed", "x0_m", "y0_m", "heading0_deg", "success", "error"} <= set(rows[0])
    assert [int(r["run"]) for r in rows] == list(range(50))
    xs = [float(r["x0_m"]) for r in rows]
    assert min(xs) >= 1.0 - 5.0 and max(xs) <= 1.0 + 5.0  # centred on TWR-B's start
    assert json.loads((tmp_path / "summary.json").read_text())["success_rate"] == 1.0
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_failures_are_rows_with_a_command_that_reproduces_them(tmp_path):
    # Pushes of 0-400 N for 0.1 s: above about 131 N the robot falls (test_faults), so of
    # six draws some fall; each failure gets a TOML that `twr run` reproduces exactly.
    base = _base(duration=12.0, push=[{"force_n": 10.0, "start_s": 3.0, "duration_s": 0.1}])
    seen = []
    result = sweep.run_sweep(
        base, 6, seed=3, vary=["push[0].force_n=0:400"], out=tmp_path, progress=seen.append
    )
    assert seen and seen[-1] == 1.0 and seen == sorted(seen)
    failures = result.summary["failures"]
    assert 0 < len(failures) < 6, [r["push[0].force_n"] for r in result.rows]
    for f in failures:
        row = result.rows[f["run"]]
        assert row["fell"] and row["error"].startswith("fell")
        assert row["push[0].force_n"] > 131.0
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
def test_rows_do_not_depend_on_the_number_of_workers(plant, n, duration):
    # Every draw is made in the parent and each run is deterministic given its document,
    # so one worker (in this process) and two (forked) must give the same rows bit for
    # bit, column order included; only the wall times differ.
    base = _base(duration=duration)
    kw = dict(box=(4.0, 4.0), vary=["robot.speed=0:1"], plant=plant)
    one = sweep.run_sweep(base, n, seed=5, workers=1, **kw)
    two = sweep.run_sweep(base, n, seed=5, workers=2, **kw)
    assert (one.summary["workers"], two.summary["workers"]) == (1, 2)
    assert [list(r) for r in one.rows] == [list(r) for r in two.rows]
    assert _without_timing(one.rows) == _without_timing(two.rows)
    assert [r["run"] for r in two.rows] == list(range(n))
    assert all(r["fell"] is not None for r in one.rows)  # runs compared, not error rows
    other = sweep.run_sweep(base, n, seed=6, workers=1, **kw).rows
    assert [r["x0_m"] for r in other] != [r["x0_m"] for r in one.rows]


def test_run_row_is_one_run_as_data():
    doc = sc.to_dict(_base(duration=2.0))
    row = sweep.run_row(doc, "kinematic", 7, {"robot.speed": 0.0})
    assert row["run"] == 7 and row["seed"] == doc["seed"] and row["robot.speed"] == 0.0
    assert set(METRIC_KEYS) <= set(row) and row["error"] == ""
    expected = sim.simulate(sc.from_dict(doc), plant="kinematic").metrics
    assert {k: row[k] for k in METRIC_KEYS if k not in _TIMING} == {
        k: v for k, v in expected.items() if k not in _TIMING
    }
    doc["controller"]["kind"] = "nothing"  # a document that does not parse is a failed row
    bad = sweep.run_row(doc, "kinematic")
    assert bad["error"].startswith("ConfigError") and not bad["success"]
    assert all(bad[k] is None for k in METRIC_KEYS)


def _raise_on_some(scenario, **kw):
    if scenario.seed % 3 == 0:
        raise RuntimeError("boom")
    return _REAL_SIMULATE(scenario, **kw)


def _die_on_some(scenario, **kw):
    if scenario.seed % 2 == 0:
        os._exit(3)  # a worker killed outright (segfault, OOM)
    return _REAL_SIMULATE(scenario, **kw)


_REAL_SIMULATE = sim.simulate


@pytest.mark.parametrize("patched,message", [(_raise_on_some, "RuntimeError: boom"),
                                             (_die_on_some, "worker process died")])  # fmt: skip
def test_exceptions_and_dead_workers_are_rows(monkeypatch, patched, message, tmp_path):
    # Forked workers inherit the patched twr.sim.simulate.
    monkeypatch.setattr(sim, "simulate", patched)
    result = sweep.run_sweep(
        BASE, 10, seed=1, box=(2.0, 2.0), workers=2, plant="kinematic", out=tmp_path
    )
    rows = result.rows
    assert [r["run"] for r in rows] == list(range(10))
    bad = [r for r in rows if r["error"]]
    assert bad and all(r["error"] == message and not r["success"] for r in bad)
    assert all(all(r[k] is None for k in METRIC_KEYS) for r in bad)
    assert result.summary["n_error"] == len(bad)
    assert any(r["success"] for r in rows)
    tomls = sorted(p.name for p in (tmp_path / "failures").iterdir())
    assert tomls == [f"run-{r['run']:04d}.toml" for r in bad]


def test_summary_text_names_the_start():
    base = _base(duration=1.0)
    fixed = format_summary(sweep.run_sweep(base, 1, plant="kinematic"))
    assert "fixed start" in fixed and "None" not in fixed
    boxed = format_summary(sweep.run_sweep(base, 1, box=(4, 2.5), plant="kinematic"))
    assert "box 4 x 2.5 m" in boxed


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"n": 0}, "--n"),
        ({"n": 5, "box": (-1.0, 2.0)}, "--box"),
        ({"n": 5, "box": (1.0,)}, "--box"),
        ({"n": 5, "vary": ["mismatch.nothing=0:1"]}, "--vary mismatch.nothing"),
        ({"n": 5, "vary": ["mismatch.chassis_mass_scale=1.2:0.8"]}, "--vary"),
        ({"n": 5, "vary": ["ground.slope_deg=0:60"]}, "ground.slope_deg"),
        ({"n": 5, "vary": ["controller.kind=0:1"]}, "--vary controller.kind"),
        ({"n": 5, "vary": ["push[0].force_n=0:1"]}, "--vary push[0].force_n"),
        ({"n": 5, "vary": ["robot.speed=0:1", "robot.speed=0:2"]}, "--vary robot.speed"),
        ({"n": 5, "seed": -1}, "--seed"),
        ({"n": 5, "workers": 0}, "--workers"),
        ({"n": 5, "plant": "real"}, "--plant"),
    ],
)
def test_bad_arguments(kwargs, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[")):
        sweep.run_sweep(BASE, **kwargs)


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
