"""The command line as a user meets it: exit status, one-line errors, outputs written."""

import json
import subprocess
import sys

import pytest

from twr.metrics import METRIC_KEYS


def twr(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "twr", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


@pytest.mark.parametrize(
    "args,toml,field",
    [
        (["--controller", "pid"], None, "--controller"),
        ([], "duration = 1.0\n[controller]\nfoo = 1\n", "controller.foo"),
        ([], "duration = -3.0\n", "duration"),
        ([], "[robot]\nstart = [nan, 1.0, 90.0]\n", "robot.start[0]"),
        ([], "[controller]\nR = [10.0, -1.0]\n", "controller.R"),
        (["--duration", "-2"], None, "--duration"),
        (["--duration", "nan"], None, "--duration"),
    ],
)
def test_bad_input_one_line_exit_2(tmp_path, args, toml, field):
    scenario = "paper-1"
    if toml is not None:
        scenario = str(tmp_path / "s.toml")
        (tmp_path / "s.toml").write_text(toml)
    out = tmp_path / "m.json"
    proc = twr("run", scenario, "--plant", "kinematic", "--metrics", str(out), *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists()  # nothing half-done left behind


def test_missing_file(tmp_path):
    proc = twr("run", str(tmp_path / "none.toml"), "--plant", "kinematic")
    assert proc.returncode == 2 and "scenario" in proc.stderr and "not found" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_run_writes_all_outputs(tmp_path):
    paths = {k: tmp_path / f"out.{k}" for k in ("json", "csv", "png")}
    proc = twr(
        "run",
        "paper-2",
        "--plant",
        "kinematic",
        "--controller",
        "feedforward",
        "--metrics",
        str(paths["json"]),
        "--log",
        str(paths["csv"]),
        "--plot",
        str(paths["png"]),
    )
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads(paths["json"].read_text())
    assert tuple(metrics) == METRIC_KEYS
    assert metrics["controller"] == "feedforward" and metrics["plant"] == "kinematic"
    header = paths["csv"].read_text().splitlines()[0]
    assert header.startswith("t [s],x_a [m]")
    assert paths["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_scenarios_and_paper(tmp_path):
    proc = twr("scenarios")
    assert proc.returncode == 0 and "paper-1" in proc.stdout and "paper-2" in proc.stdout
    proc = twr("paper", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "-22.3607" in proc.stdout
    assert len(list(tmp_path.glob("fig*.png"))) == 4
