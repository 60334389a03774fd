"""Scenario files: defaults, every table, and refusal of bad input naming the field."""

import math

import pytest

from twr import scenario as sc
from twr.errors import ConfigError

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


def test_empty_file_is_all_defaults():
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
