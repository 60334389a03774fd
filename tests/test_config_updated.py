"""Changing a frozen scenario in code: ``updated`` with dotted field paths."""

import math

import pytest

from twr import config as sc
from twr.core import reference as ref
from twr.core.errors import ConfigError

PAPER = sc.BUILTIN["paper-1"][1]


def test_the_readme_example():
    fast = PAPER.updated({"controller.kind": "preview", "duration": 5.0})
    assert (fast.controller.kind, fast.duration) == ("preview", 5.0)
    assert (PAPER.controller.kind, PAPER.duration) == ("paper", 20.0)  # frozen, unchanged
    # The same scenario as the file with those two keys changed.
    doc = sc.to_dict(PAPER)
    doc["controller"]["kind"], doc["duration"] = "preview", 5.0
    assert fast == sc.from_dict(doc)


def test_paths_reach_every_depth():
    base = PAPER.updated({"push": ({"force_n": 1.0}, {"force_n": 2.0})})
    s = base.updated(
        {
            "push[1].force_n": 5.0,
            "push.0.start_s": 2.0,
            "reference.segments[1].v": 0.5,
            "robot.start": (0.0, 0.0, math.pi),  # radians: values as in code
            "sensors.gyro_noise": 0.01,
            "estimator.kind": "kalman",
            "controller.Q[1]": 50.0,
        }
    )
    assert [p.force_n for p in s.pushes] == [1.0, 5.0] and s.pushes[0].start_s == 2.0
    assert s.reference.segments[1] == ref.Segment(2.0, 0.5, 1.0 / 1.27)
    assert s.reference.segments[0] == PAPER.reference.segments[0]
    assert s.robot.start == (0.0, 0.0, math.pi) and s.robot.speed == PAPER.robot.speed
    assert (s.sensors.gyro_noise, s.estimator.kind) == (0.01, "kalman")
    assert s.controller.Q == (300.0, 50.0, 100.0)  # the paper's Q with one weight changed
    # Attribute names work as well as a file's keys.
    assert base.updated({"pushes[0].force_n": 3.0}).pushes[0].force_n == 3.0


def test_with_controller_and_replace_agree_with_updated():
    assert PAPER.with_controller(kind="kanayama") == PAPER.updated({"controller.kind": "kanayama"})
    assert PAPER.replace(duration=3.0) == PAPER.updated({"duration": 3.0})


@pytest.mark.parametrize(
    "changes,field",
    [
        ({"controller.kind": "pid"}, "controller.kind"),
        ({"controller.gain": 1.0}, "controller.gain"),
        ({"colour": "red"}, "colour"),
        ({"duration.x": 1.0}, "duration.x"),
        ({"push[0].force_n": 1.0}, "push[0]"),  # paper-1 has no push
        ({"reference.segments[1].duration": -1.0}, "reference.segments[1].duration"),
        ({"reference.segments.x": 1.0}, "reference.segments.x"),
        ({"controller.v_max": 0.5}, "robot.speed"),  # a check between tables
        ({"duration": 30.0, "push": ({"start_s": 35.0},)}, "push[0].start_s"),
        ({"controller": {}, "controller.kind": "preview"}, "controller"),
        ({"controller.R": (1.0, -1.0)}, "controller.R"),
        ({"controller.R[1]": 0.0}, "controller.R"),  # the law's check, on the whole R
        ({"controller.Q[3]": 1.0}, "controller.Q[3]"),
        ({"controller.Q[0].x": 1.0}, "controller.Q[0].x"),
    ],
)
def test_a_bad_path_or_value_names_the_field(changes, field):
    with pytest.raises(ConfigError) as info:
        PAPER.updated(changes)
    assert info.value.field == field
    assert "\n" not in str(info.value)


def test_a_shape_follows_its_keys():
    circle = PAPER.updated({"reference": sc.ReferenceConfig(shape="circle", v=1.0, radius=2.0)})
    faster = circle.updated({"reference.v": 2.0})
    assert faster.reference.segments == ref.circle_segments(v=2.0, radius=2.0)
