"""Monte Carlo sweeps (issue 5): success over random starts, failures reproducible, no crash."""

import csv
import json
import os
import subprocess
import sys

import pytest

from twr import scenario as sc
from twr import sweep
from twr.errors import ConfigError
from twr.metrics import METRIC_KEYS

BASE = sc.BUILTIN["paper-1"][1].with_controller(kind="feedforward")


def test_50_random_starts_all_succeed(tmp_path):
    # The bound: 100 % success (no fall, final error <= 0.05 m) over 50 starts in a
    # 10 m x 10 m box, any heading. The 200-run sweep of BENCHMARKS.md measured 200/200,
    # worst final error 3.3e-5 m and worst settling 10.4 s of the 20 s (batch engine).
    result = sweep.run_sweep(BASE, 50, seed=0, box=(10.0, 10.0), out=tmp_path)
    assert result.summary["n"] == 50
    failed = [
        (f["run"], f["error"], f["final_position_error_m"]) for f in result.summary["failures"]
    ]
    assert result.success_rate == 1.0, failed
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert len(rows) == 50 and set(METRIC_KEYS) <= set(rows[0])
    assert {"run", "seed", "x0_m", "y0_m", "heading0_deg", "success", "error"} <= set(rows[0])
    xs = [float(r["x0_m"]) for r in rows]
    assert min(xs) >= 1.0 - 5.0 and max(xs) <= 1.0 + 5.0  # centred on TWR-B's start
    assert json.loads((tmp_path / "summary.json").read_text())["success_rate"] == 1.0
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_failures_are_rows_with_a_command_that_reproduces_them(tmp_path):
    # Pushes of 0-400 N for 0.1 s: above about 131 N the robot falls (test_faults), so of
    # six draws some fall; each failure gets a TOML that `twr run` reproduces exactly.
    doc = sc.to_dict(BASE)
    doc["duration"] = 12.0
    doc["push"] = [{"force_n": 10.0, "start_s": 3.0, "duration_s": 0.1}]
    base = sc.from_dict(doc)
    result = sweep.run_sweep(base, 6, seed=3, vary=["push[0].force_n=0:400"], out=tmp_path)
    failures = result.summary["failures"]
    assert 0 < len(failures) < 6, [r["push[0].force_n"] for r in result.rows]
    assert result.summary["engine"]["pool_runs"] == 6  # pushes are not batchable
    for f in failures:
        row = result.rows[f["run"]]
        assert row["fell"] and row["error"].startswith("fell")
        assert row["push[0].force_n"] > 131.0
    f = failures[0]
    assert f["command"] == sweep.reproduce_command(tmp_path, f["run"])
    metrics = tmp_path / "m.json"
    cmd = f["command"].split()[1:] + ["--metrics", str(metrics)]
    proc = subprocess.run([sys.executable, "-m", "twr", *cmd], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    alone = json.loads(metrics.read_text())
    row = result.rows[f["run"]]
    for key in ("fall_time_s", "max_position_error_m", "final_position_error_m", "max_pitch_deg"):
        assert alone[key] == row[key], key  # bit for bit: same document, same seed


_TIMING = ("wall_time_s", "realtime_factor")  # the batch reports its per-robot share


def _assert_same_rows(got: list[dict], expected: list[dict]) -> None:
    # Same columns in the same order, and the same values (test_batch.py: the batch
    # gives simulate()'s metrics bit for bit); only the wall times differ.
    assert [list(r) for r in got] == [list(r) for r in expected]
    for g, e in zip(got, expected, strict=True):
        for key, value in e.items():
            if key in _TIMING:
                continue
            assert g[key] == value, (e["run"], key)


def test_batch_engine_gives_the_pool_rows(tmp_path):
    base = BASE.replace(duration=10.0)
    seen = []
    kw = dict(seed=2, box=(10.0, 10.0), vary=["robot.speed=0:1.5"], workers=2)
    batch = sweep.run_sweep(base, 6, engine="batch", progress=seen.append, out=tmp_path, **kw)
    pool = sweep.run_sweep(base, 6, engine="pool", **kw)
    assert batch.summary["engine"] == {"requested": "batch", "batch_runs": 6, "pool_runs": 0}
    assert pool.summary["engine"] == {"requested": "pool", "batch_runs": 0, "pool_runs": 6}
    _assert_same_rows(batch.rows, pool.rows)
    assert any(r["success"] for r in pool.rows)
    assert seen and seen[-1] == 1.0 and seen == sorted(seen)
    rows = list(csv.DictReader((tmp_path / "sweep.csv").open()))
    assert [int(r["run"]) for r in rows] == list(range(6))


def test_batch_errors_are_rows_and_refused_chunks_go_to_the_pool(monkeypatch, tmp_path):
    from twr import batch as tb

    real = tb.run_batch

    def one_fails(scenarios, **kw):  # run 1, in whichever worker's part it lands
        runs = real(scenarios, **kw)
        return [
            tb.BatchRun(r.scenario, None, error="MuJoCo error: boom")
            if r.scenario.name.endswith("-run-0001")
            else r
            for r in runs
        ]

    base = BASE.replace(duration=3.0)
    monkeypatch.setattr(tb, "run_batch", one_fails)
    result = sweep.run_sweep(base, 3, seed=0, box=(2.0, 2.0), workers=2, out=tmp_path)
    bad = [r for r in result.rows if r["error"]]
    assert [r["run"] for r in bad] == [1] and bad[0]["error"] == "MuJoCo error: boom"
    assert not bad[0]["success"] and all(bad[0][k] is None for k in METRIC_KEYS)
    assert result.summary["n_error"] == 1 and (tmp_path / "failures" / "run-0001.toml").exists()

    def refuse(scenarios, **kw):
        raise ValueError("not batchable")

    monkeypatch.setattr(tb, "run_batch", refuse)
    fallback = sweep.run_sweep(base, 3, seed=0, box=(2.0, 2.0), workers=2)
    assert fallback.summary["engine"]["pool_runs"] == 3
    monkeypatch.setattr(tb, "run_batch", real)
    _assert_same_rows(fallback.rows, sweep.run_sweep(base, 3, seed=0, box=(2.0, 2.0)).rows)


def test_sweep_is_independent_of_the_number_of_workers():
    kw = dict(box=(4.0, 4.0), vary=["robot.speed=0:1"], plant="kinematic")
    one = sweep.run_sweep(BASE, 12, seed=5, workers=1, **kw).rows
    two = sweep.run_sweep(BASE, 12, seed=5, workers=2, **kw).rows
    strip = ("wall_time_s", "realtime_factor")
    assert [{k: v for k, v in r.items() if k not in strip} for r in one] == [
        {k: v for k, v in r.items() if k not in strip} for r in two
    ]
    other = sweep.run_sweep(BASE, 12, seed=6, workers=1, **kw).rows
    assert [r["x0_m"] for r in other] != [r["x0_m"] for r in one]


def _raise_on_some(scenario, **kw):
    if scenario.seed % 3 == 0:
        raise RuntimeError("boom")
    return _REAL_SIMULATE(scenario, **kw)


def _die_on_some(scenario, **kw):
    if scenario.seed % 2 == 0:
        os._exit(3)  # a worker killed outright (segfault, OOM)
    return _REAL_SIMULATE(scenario, **kw)


from twr import sim  # noqa: E402

_REAL_SIMULATE = sim.simulate


@pytest.mark.parametrize("patched,message", [(_raise_on_some, "RuntimeError: boom"),
                                             (_die_on_some, "worker process died")])  # fmt: skip
def test_exceptions_and_dead_workers_are_rows(monkeypatch, patched, message):
    # Forked workers inherit the patched twr.sim.simulate.
    monkeypatch.setattr(sim, "simulate", patched)
    result = sweep.run_sweep(BASE, 10, seed=1, box=(2.0, 2.0), workers=2, plant="kinematic")
    rows = result.rows
    assert [r["run"] for r in rows] == list(range(10))
    bad = [r for r in rows if r["error"]]
    assert bad and all(r["error"] == message and not r["success"] for r in bad)
    assert result.summary["n_error"] == len(bad)
    assert any(r["success"] for r in rows)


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
        ({"n": 5, "seed": -1}, "--seed"),
        ({"n": 5, "engine": "fast"}, "--engine"),
        ({"n": 5, "engine": "batch", "plant": "kinematic"}, "--engine"),
        ({"n": 5, "engine": "batch", "vary": ["mismatch.chassis_mass_scale=1:1.2"]}, "--engine"),
    ],
)
def test_bad_arguments(kwargs, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[")):
        sweep.run_sweep(BASE, **kwargs)
