"""Scenario files: defaults, every table, and refusal of bad input naming the field."""

import math
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

from twr import config as sc
from twr.control.laws import KINDS
from twr.core import reference as ref
from twr.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]

FULL = """
name = "full"
duration = 12.5
[reference]
start = [1.0, 2.0, 45.0]
segments = [{ duration = 3.0, v = 1.0, w = 0.0 }, { duration = 4.0, v = 0.5, w = 0.7874 }]
[robot]
start = [-5.0, 2.0, 90.0]
speed = 0.5
[controller]
kind = "scheduled"
Q = [1.0, 2.0, 3.0]
R = [4.0, 5.0]
v_max = "inf"
w_max = 2.5
[simulation]
timestep = 0.002
inner_rate_hz = 250.0
"""


def test_full_file_parses(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(FULL)
    s = sc.load(path)
    assert s.name == "full" and s.duration == 12.5
    assert s.reference.start[2] == pytest.approx(math.pi / 4)  # degrees in, radians inside
    assert s.reference.segments[1].w == 0.7874
    assert s.robot.start == pytest.approx((-5.0, 2.0, math.pi / 2))
    assert s.controller.kind == "scheduled" and math.isinf(s.controller.v_max)
    assert s.simulation.timestep == 0.002


def test_an_empty_document_in_code_is_all_defaults():
    # In code the defaults are a choice; an empty file is refused (tests/test_config_checks.py).
    assert sc.from_dict({}) == sc.Scenario()


@pytest.mark.parametrize(
    "shape,keys",
    [("line", {}), ("circle", {"radius": 2.0, "direction": "right"}), ("figure8", {"radius": 1.0})],
)
def test_shapes(shape, keys):
    s = sc.from_dict({"reference": {"shape": shape, "v": 0.8, **keys}})
    assert s.reference.shape == shape and s.reference.segments


@pytest.mark.parametrize(
    "doc,field",
    [
        ({"controller": {"kind": "pid"}}, "controller.kind"),
        ({"controller": {"gain": 3}}, "controller.gain"),
        ({"colour": "red"}, "colour"),
        ({"duration": -1.0}, "duration"),
        ({"robot": {"start": [math.nan, 1.0, 90.0]}}, "robot.start[0]"),
        ({"controller": {"R": [10.0, 0.0]}}, "controller.R"),
        ({"controller": {"Q": [1.0, -2.0, 3.0]}}, "controller.Q"),
        ({"controller": {"v_max": -2.0}}, "controller.v_max"),
        ({"robot": {"speed": math.inf}}, "robot.speed"),
        (
            {"reference": {"segments": [{"duration": 0.0, "v": 1.0}]}},
            "reference.segments[0].duration",
        ),
        ({"reference": {"segments": [{"duration": 1.0, "vv": 1.0}]}}, "reference.segments[0].vv"),
        ({"reference": {"shape": "spiral"}}, "reference.shape"),
        ({"reference": {"shape": "circle", "radius": 0.0}}, "reference.radius"),
        ({"controller": {"rate_hz": 300.0}}, "controller.rate_hz"),
        ({"robot": {"start": [1.0, 2.0]}}, "robot.start"),
        ({"robot": "fast"}, "robot"),
        (
            {"reference": {"segments": [{"duration": 1.0}, {"duration": -1.0}]}},
            "reference.segments[1].duration",
        ),  # fmt: skip
        ({"reference": {"shape": "circle", "v": 0.0}}, "reference.v"),
        ({"reference": {"shape": "line", "segments": []}}, "reference.shape"),
        ({"reference": {"radius": 2.0}}, "reference.radius"),  # a shape's key without a shape
        ({"reference": {"segments": []}}, "reference.segments"),
        ({"reference": {"periodic": 1}}, "reference.periodic"),
        ({"controller": {"v_max": "fast"}}, "controller.v_max"),
        ({"controller": {"v_max": math.nan}}, "controller.v_max"),
        ({"duration": "5"}, "duration"),
        ({"seed": True}, "seed"),
        ({"name": 3}, "name"),
        ({"push": [{"force_n": 1.0}, {"x": 1}]}, "push[1].x"),
        ({"sensors": {"encoder_counts": 3}}, "sensors.encoder_counts"),
        ({"simulation": {"timestep": 1e-300}}, "simulation.timestep"),
        ({"duration": 1e300}, "duration"),
    ],
)
def test_bad_input_names_the_field(doc, field):
    with pytest.raises(ConfigError) as info:
        sc.from_dict(doc)
    assert info.value.field == field
    assert str(info.value).startswith(field)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        sc.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = = 3")
    with pytest.raises(ConfigError, match="not valid TOML"):
        sc.load(bad)


def test_messages_say_what_is_allowed():
    def message(doc):
        with pytest.raises(ConfigError) as info:
            sc.from_dict(doc)
        return str(info.value)

    assert message({"mismatch": {"com_height_scale": 9.0}}) == (
        "mismatch.com_height_scale: must be in [0.2, 5], got 9.0"
    )
    kind = message({"controller": {"kind": "pid"}})
    assert kind.startswith("controller.kind: unknown value; allowed: ") and "got 'pid'" in kind
    assert all(repr(k) in kind for k in KINDS)
    assert message({"controller": {"gain": 3}}).endswith(
        "unknown key; known here: Q, R, gains, kind, preview_s, rate_hz, v_max, w_max"
    )
    assert "\n" not in message({"sensors": {"gyro_noise": 0.01}})  # one line for the CLI


def test_models_built_in_code_are_validated():
    with pytest.raises(ConfigError) as info:
        sc.Scenario(duration=-1.0)
    assert info.value.field == "duration"
    with pytest.raises(ConfigError) as info:
        sc.Scenario(reference={"segments": [{"duration": -1.0}]})
    assert info.value.field == "reference.segments[0].duration"
    with pytest.raises(ConfigError) as info:
        sc.ReferenceConfig(segments=(ref.Segment(-1.0, 1.0, 0.0),))
    assert info.value.field == "segments[0].duration"
    with pytest.raises(ConfigError) as info:
        sc.Scenario(sensors=sc.SensorsConfig(gyro_noise=0.01))
    assert info.value.field == "estimator.kind"


def test_replace_validates_again():
    base = sc.BUILTIN["paper-1"][1]
    with pytest.raises(ConfigError, match="^duration"):
        base.replace(duration=-2.0)
    with pytest.raises(ConfigError, match="^controller.kind"):
        base.with_controller(kind="pid")
    moved = base.replace(robot=base.robot.replace(start=(0.0, 0.0, 0.0)))
    assert moved.robot.start == (0.0, 0.0, 0.0) and moved.robot.speed == base.robot.speed
    assert base.robot.start == (1.0, 1.0, math.pi / 2)  # frozen: the original is unchanged
    with pytest.raises(Exception):  # noqa: B017 (pydantic's frozen-instance error)
        base.duration = 3.0
    circle = sc.ReferenceConfig(shape="circle", v=1.0, radius=2.0)
    faster = circle.replace(v=2.0)  # the segments of a shape follow its keys
    assert faster.segments == ref.circle_segments(v=2.0, radius=2.0)


def test_documented_shape_combinations_are_accepted():
    circle = sc.from_dict({"reference": {"shape": "circle", "periodic": True}}).reference
    assert circle.periodic and circle.segments == ref.circle_segments(v=1.0, radius=1.27)
    line = sc.from_dict({"reference": {"shape": "line", "radius": 3.0}}).reference
    assert line.segments == ref.line_segments(v=1.0) and not line.periodic
    eight = sc.from_dict({"reference": {"shape": "figure8", "v": 0.8, "radius": 1.5}}).reference
    assert eight.periodic  # a figure-eight repeats unless told otherwise
    assert not sc.from_dict(
        {"reference": {"shape": "figure8", "periodic": False}}
    ).reference.periodic
    right = sc.from_dict({"reference": {"shape": "circle", "direction": "right"}}).reference
    assert right.segments[0].w < 0.0


def test_builtins_keep_their_values():
    # The paper's reference (section IV, Fig. 4): 5 s straight, a 90-degree left turn of
    # radius 1.27 m rounded to 2 s, 13 s straight; every value exact.
    for name, robot_start in (("paper-1", (1.0, 1.0, math.pi / 2)),
                              ("paper-2", (-5.0, 2.0, math.pi / 2))):  # fmt: skip
        s = sc.BUILTIN[name][1]
        assert (s.name, s.duration, s.controller.kind) == (name, 20.0, "paper")
        assert s.reference.start == (1.0, 1.0, math.pi / 2) and not s.reference.periodic
        assert s.reference.segments == (
            ref.Segment(5.0, 1.0, 0.0),
            ref.Segment(2.0, 1.0, 1.0 / 1.27),
            ref.Segment(13.0, 1.0, 0.0),
        )
        assert s.robot.start == robot_start and s.robot.speed == 1.0
        assert s.controller == sc.ControllerConfig() and s.simulation == sc.SimulationConfig()
    f8 = sc.BUILTIN["figure8"][1]
    assert (f8.duration, f8.controller.kind, f8.robot.speed) == (30.0, "feedforward", 0.8)
    assert f8.reference.segments == ref.figure8_segments(v=0.8, radius=1.5)
    assert f8.reference.periodic and f8.reference.start == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("name", list(sc.BUILTIN))
def test_document_round_trip_is_bit_exact(tmp_path, name):
    s = sc.BUILTIN[name][1].replace(seed=3, pushes=(sc.PushConfig(force_n=1.0 / 3.0),))
    s = s.with_controller(v_max=math.inf)
    doc = sc.to_dict(s)
    again = sc.from_dict(doc)
    assert sc.to_dict(again) == doc
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml(doc))
    loaded = sc.load(path)
    assert loaded == again  # TOML keeps every float (repr) and "inf"
    assert loaded.reference.segments == s.reference.segments
    assert loaded.pushes[0].force_n == 1.0 / 3.0 and math.isinf(loaded.controller.v_max)
    # Headings go through degrees and back (two roundings): at most one ulp away.
    heading = s.robot.start[2]
    assert abs(loaded.robot.start[2] - heading) <= math.ulp(heading)


def _check(value, schema, defs, path="doc"):
    """Checks ``value`` against the subset of JSON Schema that json_schema() uses."""
    if "$ref" in schema:
        return _check(value, defs[schema["$ref"].rsplit("/", 1)[-1]], defs, path)
    if "anyOf" in schema:
        errors = [e for b in schema["anyOf"] for e in _check(value, b, defs, path)]
        return [] if len(errors) < len(schema["anyOf"]) else errors
    types = {"object": dict, "array": list, "string": str, "boolean": bool,
             "integer": int, "number": (int, float)}  # fmt: skip
    kind = schema.get("type")
    if kind and (not isinstance(value, types[kind]) or (kind != "boolean" and value is True)):
        return [f"{path}: not {kind}"]
    if "enum" in schema and value not in schema["enum"] or value != schema.get("const", value):
        return [f"{path}: {value!r} not allowed"]
    errors = []
    if kind == "number" or kind == "integer":
        bounds = {"minimum": value >= schema.get("minimum", -math.inf),
                  "maximum": value <= schema.get("maximum", math.inf),
                  "exclusiveMinimum": value > schema.get("exclusiveMinimum", -math.inf),
                  "exclusiveMaximum": value < schema.get("exclusiveMaximum", math.inf)}  # fmt: skip
        errors += [f"{path}: {value} breaks {k}" for k, ok in bounds.items() if not ok]
    if kind == "object":
        props = schema.get("properties", {})
        if schema.get("additionalProperties") is False:
            errors += [f"{path}.{k}: not allowed" for k in value if k not in props]
        for k, v in value.items():
            if k in props:
                errors += _check(v, props[k], defs, f"{path}.{k}")
    if kind == "array":
        if not schema.get("minItems", 0) <= len(value) <= schema.get("maxItems", math.inf):
            errors.append(f"{path}: {len(value)} items")
        items = schema.get("prefixItems") or [schema.get("items", {})] * len(value)
        for i, (v, s) in enumerate(zip(value, items, strict=False)):
            errors += _check(v, s, defs, f"{path}[{i}]")
    return errors


def test_json_schema_describes_the_file():
    schema = sc.json_schema()
    defs = schema["$defs"]
    for name in sc.BUILTIN:
        doc = sc.to_dict(sc.BUILTIN[name][1].with_controller(w_max=math.inf))
        assert _check(doc, schema, defs) == [], name
    full = sc.to_dict(sc.from_dict({"push": [{"force_n": 2.0}], "ground": {"friction": 0.8}}))
    assert _check(full, schema, defs) == []
    # The checker and the schema can fail: extra keys, ranges, kinds and shapes are refused.
    assert _check({"colour": "red"}, schema, defs)
    assert _check({"mismatch": {"com_height_scale": 9.0}}, schema, defs)
    assert _check({"controller": {"kind": "pid"}}, schema, defs)
    assert _check({"robot": {"start": [1.0, 2.0]}}, schema, defs)
    assert _check({"controller": {"v_max": "fast"}}, schema, defs)
    # A file's headings are degrees: the documented default is 90, not pi/2.
    assert defs["RobotConfig"]["properties"]["start"]["default"] == [1.0, 1.0, 90.0]
    objects = [schema, *defs.values()]
    assert all(o.get("additionalProperties") is False for o in objects)
    assert "push" in schema["properties"] and "pushes" not in schema["properties"]


def test_docs_are_current():
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "scenario_docs.py"), "--check"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr + " (regenerate with scripts/scenario_docs.py)"


@pytest.mark.parametrize("name", list(sc.BUILTIN))
def test_scenarios_pickle_and_hash(name):
    # Sweeps hand scenarios to worker processes; the derived segments must travel too.
    s = sc.BUILTIN[name][1]
    again = pickle.loads(pickle.dumps(s))
    assert again == s and hash(again) == hash(s)
    assert again.reference.segments == s.reference.segments
