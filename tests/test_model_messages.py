"""MuJoCo's messages through twr: load errors as one line, warnings without a log file."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from twr import config as sc
from twr.core.errors import ModelError
from twr.model import messages
from twr.model.files import model_path
from twr.model.robot import Robot, load_robot
from twr.sim.balancing import BalancingPlant

TWR_XML = model_path("twr.xml").read_text()


def _line_of(text: str, part: str) -> int:
    """Returns the 1-based line of ``text`` on which ``part`` starts."""
    return text[: text.index(part)].count("\n") + 1


# -- a file MuJoCo cannot read: one line, with the line and what is wrong --------------------

_UNCLOSED = "<mujoco>\n  <worldbody>\n    <body>\n  </worldbody>\n</mujoco>\n"
_SITE = '<site name="imu" pos="0 0 0.1" size="0.01"/>'
_GYRO = '<gyro name="imu_gyro" site="imu"/>'
_MOTOR = '<joint name="left_wheel" class="wheel"/>'
_BROKEN_FILES = [
    # what, file text, the line MuJoCo names, what it says is wrong
    ("not XML", "hello, this is not XML\n", 1, "text outside any element"),
    ("unclosed tag", _UNCLOSED, 3, "element 'body': not closed"),
    (
        "unknown element",
        TWR_XML.replace(_GYRO, '<gyroscope name="imu_gyro" site="imu"/>'),
        _line_of(TWR_XML, _GYRO),
        "element 'gyroscope': Schema violation: unrecognized element",
    ),
    (
        "bad attribute",
        TWR_XML.replace(_SITE, '<site name="imu" pos="0 0 0.1" colour="red"/>'),
        _line_of(TWR_XML, _SITE),
        "element 'site': Schema violation: unrecognized attribute: 'colour'",
    ),
    (
        "bad attribute value",
        TWR_XML.replace(_SITE, '<site name="imu" pos="0 0 0.1" size="small"/>'),
        _line_of(TWR_XML, _SITE),
        "element 'site': bad format in attribute 'size'",
    ),
    (
        "unquoted attribute",
        TWR_XML.replace(_SITE, '<site name="imu" pos="0 0 0.1" size=0.01/>'),
        _line_of(TWR_XML, _SITE),
        "element 'site': a malformed attribute",
    ),
    (
        "compile error",  # the motor of a wheel without a joint: MuJoCo names the motor
        TWR_XML.replace(_MOTOR, ""),
        _line_of(TWR_XML, '<motor name="left_motor"'),
        "element 'left_motor': unknown transmission target 'left_wheel'",
    ),
]


@pytest.mark.parametrize(
    ("what", "text", "line", "wrong"), _BROKEN_FILES, ids=[b[0] for b in _BROKEN_FILES]
)
def test_a_file_mujoco_cannot_read_is_one_line_with_the_line_and_what_is_wrong(
    tmp_path, what, text, line, wrong
):
    path = tmp_path / "robot.xml"
    path.write_text(text)
    for load in (load_robot, Robot):  # a robot file on the stage, and a scene as it is
        with pytest.raises(ModelError) as info:
            load(path)
        message = str(info.value)
        assert message.startswith(f"{path}: cannot "), message
        assert f"line {line}, " in message or f"line {line}: " in message, message
        assert wrong in message and "\n" not in message, message


def test_an_empty_file_says_so(tmp_path):
    path = tmp_path / "robot.xml"
    path.write_text("")
    with pytest.raises(ModelError, match=r"cannot load: ParseXML: empty file"):
        load_robot(path)


def test_the_command_line_names_the_line_of_a_file_that_is_not_xml(tmp_path):
    (tmp_path / "notxml.xml").write_text("hello, this is not XML\n")
    done = subprocess.run(
        [sys.executable, "-m", "twr", "run", "paper-1", "--model", "notxml.xml"],
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot load: line 1: text outside any element" in lines[0]


# -- MuJoCo's warnings: counted, logged, never written into the working folder ---------------


def test_a_diverging_run_falls_naming_the_warning_and_writes_no_file(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)  # MuJoCo's default log file is relative to the working folder
    plant = BalancingPlant(sc.resolve("paper-1"))
    plant.reset(np.zeros(3), 1e6)  # a start at 1e6 m/s: the physics diverges at once
    with caplog.at_level(logging.WARNING, logger=messages.LOGGER.name):
        plant.advance(0.0, 0.0, 100)
    assert plant.fell and "mjWARN_BADQACC" in plant.fall_reason, plant.fall_reason
    assert any(
        "MuJoCo warning: Nan, Inf or huge value in QACC" in r.message for r in caplog.records
    )
    assert list(tmp_path.iterdir()) == []


def test_a_warning_for_mujocos_default_handler_writes_no_file(tmp_path, monkeypatch, capfd):
    # Without twr's warning handler a message goes to MuJoCo's default handler, as the
    # errors of MuJoCo's own threads do: it may print, but it writes no log file.
    monkeypatch.chdir(tmp_path)
    robot = Robot()
    ours = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(None)
    try:
        robot.reset(speed=1e6)
        robot.step(10)
    finally:
        mujoco.set_mju_user_warning(ours)
    assert "mjWARN_BADQACC" in robot.warnings()
    assert "Nan, Inf or huge value in QACC" in capfd.readouterr().err
    assert list(tmp_path.iterdir()) == []


_DIVERGE = (
    "from twr.model.robot import Robot\n"
    "robot = Robot()\n"
    "robot.reset(speed=1e6)\n"
    "robot.step(10)\n"
    "print(sorted(robot.warnings()))\n"
)


def _run_in(folder: Path, code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=folder, timeout=120
    )


def test_the_first_robot_of_a_process_routes_mujocos_warnings_to_logging(tmp_path):
    done = _run_in(tmp_path, _DIVERGE)
    assert done.returncode == 0, done.stderr
    assert "mjWARN_BADQACC" in done.stdout
    lines = done.stderr.strip().splitlines()  # Python's last-resort handler: one line each
    assert lines and all(line.startswith("MuJoCo warning: ") for line in lines), done.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_warning_handler_of_the_users_own_is_kept(tmp_path):
    mine = (
        "import mujoco\n"
        "seen = []\n"
        "mujoco.set_mju_user_warning(seen.append)\n"
        + _DIVERGE
        + "assert any('QACC' in text for text in seen), seen\n"
    )
    done = _run_in(tmp_path, mine)
    assert done.returncode == 0, done.stderr
    assert "mjWARN_BADQACC" in done.stdout and done.stderr == ""
    assert list(tmp_path.iterdir()) == []
