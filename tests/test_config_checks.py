"""The checks of a scenario that no single key can make, and the inputs once silently run."""

import contextlib
import io
import json
import math
from pathlib import Path

import pytest

from twr import config as sc
from twr.cli.app import main
from twr.control.laws import check_weights
from twr.core.errors import ConfigError

PAPER = sc.BUILTIN["paper-1"][1]


def _run(tmp_path, text: bytes | str, *options: str) -> tuple[int, list[str], dict | None]:
    """Runs ``twr run FILE --plant kinematic`` in process; returns (status, stderr lines,
    metrics or None)."""
    path = tmp_path / "s.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "m.json"
    out.unlink(missing_ok=True)  # from an earlier run of the same test
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(path), "--plant", "kinematic", "--metrics", str(out), *options])
    metrics = json.loads(out.read_text()) if out.exists() else None
    return code, err.getvalue().splitlines(), metrics


def _refused(tmp_path, text, field, *options):
    """Asserts exit 2, one line naming ``field`` first, nothing written; returns the line."""
    code, lines, metrics = _run(tmp_path, text, *options)
    assert code == 2 and len(lines) == 1, lines
    assert lines[0].startswith(f"twr: error: {field}: "), lines
    assert metrics is None
    return lines[0]


@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n", b"\xef\xbb\xbf"])
def test_a_file_without_keys_is_refused(tmp_path, text):
    line = _refused(tmp_path, text, "scenario")
    assert "has no keys" in line


def test_a_byte_order_mark_is_accepted(tmp_path):
    text = 'name = "bom"\nduration = 0.5\n[robot]\nspeed = 0.5\n'
    code, lines, with_bom = _run(tmp_path, b"\xef\xbb\xbf" + text.encode())
    assert code == 0 and lines == []
    code, _, without = _run(tmp_path, text)
    assert code == 0
    timing = ("wall_time_s", "realtime_factor")  # the only values that differ between runs
    assert {k: v for k, v in with_bom.items() if k not in timing} == {
        k: v for k, v in without.items() if k not in timing
    }


def test_a_duration_under_one_physics_step_is_refused(tmp_path):
    _refused(tmp_path, "duration = 0.0001\n", "duration")
    _refused(tmp_path, 'name = "x"\n', "--duration", "--duration", "0.0001")
    _refused(tmp_path, "duration = 0.004\n[simulation]\ntimestep = 0.005\n", "duration")
    one = PAPER.replace(duration=0.001)  # exactly one step of 1 ms
    assert one.duration == one.simulation.timestep


def test_a_push_after_the_run_is_refused_on_the_final_scenario(tmp_path):
    push = "[[push]]\nforce_n = 10.0\nstart_s = 30.0\n"
    _refused(tmp_path, "duration = 5.0\n" + push, "push[0].start_s")
    # The file is valid, but --duration cuts the run before the push: the final scenario
    # is what is checked.
    code, _, _ = _run(tmp_path, "duration = 40.0\n" + push, "--duration", "30.5")
    assert code == 0
    line = _refused(tmp_path, "duration = 40.0\n" + push, "push[0].start_s", "--duration", "5")
    assert "end of the run at 5 s" in line
    # On the grid: a push that starts on the last physics step acts for one step.
    doc = {"duration": 5.0, "push": [{"force_n": 1.0, "start_s": 4.999}]}
    assert sc.from_dict(doc).pushes[0].start_s == 4.999
    with pytest.raises(ConfigError, match=r"^push\[1\]\.start_s"):
        sc.from_dict({"duration": 5.0, "push": [{"start_s": 1.0}, {"start_s": 5.0}]})


def test_the_start_speed_is_within_v_max(tmp_path):
    line = _refused(tmp_path, "[robot]\nspeed = 3.0\n", "robot.speed")
    assert "controller.v_max = 2 m/s" in line
    _refused(tmp_path, "[robot]\nspeed = -2.5\n", "robot.speed")  # backwards too
    assert sc.from_dict({"robot": {"speed": -2.0}}).robot.speed == -2.0  # the limit itself
    # Lowering v_max under the start speed names the speed, validated again.
    with pytest.raises(ConfigError, match=r"^robot\.speed"):
        PAPER.with_controller(v_max=0.5)
    faster = sc.from_dict({"robot": {"speed": 5.0}, "controller": {"v_max": "inf"}})
    assert faster.robot.speed == 5.0


def test_max_speed_is_the_speed_of_sound():
    # Its docstring: the speed of sound in air at 20 degC. The ideal gas gives
    # c = sqrt(gamma R T / M) for dry air; 0.5 m/s is the spread of published values
    # with humidity and the gas constants' rounding.
    c = math.sqrt(1.4 * 8.314462618 * 293.15 / 0.0289647)
    assert abs(sc.MAX_SPEED - c) < 0.5


@pytest.mark.parametrize(
    "text,field",
    [
        ("[robot]\nspeed = 1e6\n[controller]\nv_max = 'inf'\n", "robot.speed"),
        ("[reference]\nsegments = [{ duration = 1.0, v = 1e6 }]\n", "reference.segments[0].v"),
        ("[reference]\nsegments = [{ v = 1.0 }, { v = -400.0 }]\n", "reference.segments[1].v"),
        ('[reference]\nshape = "circle"\nv = 344.0\n', "reference.v"),
    ],
)
def test_speeds_beyond_any_robot_are_refused(tmp_path, text, field):
    line = _refused(tmp_path, text, field)
    assert "speed of sound" in line


def test_speeds_beyond_this_robot_but_not_any_are_run_and_flagged(tmp_path):
    limit = {"reference": {"segments": [{"duration": 1.0, "v": sc.MAX_SPEED}]}}
    assert sc.from_dict(limit).reference.segments[0].v == sc.MAX_SPEED
    code, lines, metrics = _run(
        tmp_path, "[reference]\nsegments = [{ duration = 1.0, v = 3.0 }]\n", "--duration", "0.5"
    )
    assert code == 0 and metrics["reference_feasible"] is False
    assert len(lines) == 1 and lines[0].startswith("twr: warning: reference infeasible")


def test_rates_are_whole_physics_steps():
    # A loop's period is n physics steps (n >= 1): the rate 1 / (n dt) and no other.
    dt = 0.001
    for n in (1, 2, 3, 7, 10, 20):
        s = sc.from_dict({"controller": {"rate_hz": 1.0 / (n * dt)}})
        assert s.controller.rate_hz == 1.0 / (n * dt)
        sc.from_dict({"simulation": {"inner_rate_hz": 1.0 / (n * dt)}})
    for rate, field in ((1.0 / (2.5 * dt), "controller.rate_hz"), (2.0 / dt, "controller.rate_hz"),
                        (300.0, "simulation.inner_rate_hz")):  # fmt: skip
        table = field.split(".")[0]
        with pytest.raises(ConfigError, match=f"^{field}: period must be a whole number"):
            sc.from_dict({table: {field.split(".")[1]: rate}})


def test_latency_is_whole_inner_periods():
    def scenario(latency_ms):
        return sc.from_dict(
            {"sensors": {"latency_ms": latency_ms}, "estimator": {"kind": "complementary"}}
        )

    inner_ms = 2.0  # the default inner loop, 500 Hz
    for k in (1, 3, sc.MAX_LATENCY_PERIODS):
        assert scenario(k * inner_ms).sensors.latency_ms == k * inner_ms
    for latency in (1.0, 3.0, 1e-9, (sc.MAX_LATENCY_PERIODS + 1) * inner_ms):
        with pytest.raises(ConfigError, match="^sensors.latency_ms: must be a whole number"):
            scenario(latency)


def test_the_lqr_weights_are_checked_by_the_law_alone():
    # One owner: the table's message is the law's, named from the scenario.
    for q, r in (((1.0, -2.0, 3.0), (10.0, 1.0)), ((1.0, 2.0, 3.0), (10.0, 0.0))):
        with pytest.raises(ConfigError) as law:
            check_weights(q, r)
        with pytest.raises(ConfigError) as table:
            sc.from_dict({"controller": {"Q": list(q), "R": list(r)}})
        assert str(table.value) == str(law.value)
        with pytest.raises(ConfigError) as alone:
            sc.ControllerConfig(Q=q, R=r)
        assert f"controller.{alone.value.field}" == law.value.field


def test_the_documented_weight_ranges_are_the_laws():
    # The schema (and docs/scenario.md) say Q >= 0 and R > 0; the law must agree at
    # the boundaries, or the documentation is false.
    props = sc.json_schema()["$defs"]["ControllerConfig"]["properties"]
    assert all(item == {"minimum": 0.0, "type": "number"} for item in props["Q"]["prefixItems"])
    assert all(i == {"exclusiveMinimum": 0.0, "type": "number"} for i in props["R"]["prefixItems"])
    tiny = 5e-324
    check_weights((0.0, 0.0, 0.0), (tiny, tiny))
    with pytest.raises(ConfigError, match="^controller.Q"):
        check_weights((0.0, -tiny, 0.0), (1.0, 1.0))
    with pytest.raises(ConfigError, match="^controller.R"):
        check_weights((1.0, 1.0, 1.0), (1.0, 0.0))
    rows = Path(__file__).resolve().parents[1].joinpath("docs", "scenario.md").read_text()
    assert "| `Q` | `[300.0, 500.0, 100.0]` | 3 numbers, each >= 0 |" in rows
    assert "| `R` | `[10.0, 1.0]` | 2 numbers, each > 0 |" in rows


def test_a_message_is_one_line_whatever_the_names_in_it(tmp_path):
    line = _refused(tmp_path, '[robot]\nmodel = "a\\nb.xml"\n', "robot.model")
    assert "'" in line and "\\n" in line  # the name quoted, its newline escaped
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(tmp_path / "a\nb.toml"), "--plant", "kinematic"])
    assert code == 2 and len(err.getvalue().splitlines()) == 1, err.getvalue()


def test_ignored_tables_name_what_the_kinematic_plant_does_not_apply():
    assert sc.ignored_tables(PAPER) == []
    s = PAPER.updated({"push": ({"force_n": 1.0},), "ground.slope_deg": 5.0, "balance": {}})
    assert sc.ignored_tables(s) == ["[[push]]", "[ground]"]  # a table at its defaults is kept
    assert set(sc.FAULT_TABLES) <= set(type(PAPER).model_fields)
