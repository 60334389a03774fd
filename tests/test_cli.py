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


@pytest.mark.parametrize(
    "toml,field",
    [
        ("[sensors]\ngyro_noise = -0.1\n", "sensors.gyro_noise"),
        ("[sensors]\naccel_noise = nan\n", "sensors.accel_noise"),
        ("[sensors]\nencoder_counts = 10.5\n", "sensors.encoder_counts"),
        ('[sensors]\nlatency_ms = 3.0\n[estimator]\nkind = "kalman"\n', "sensors.latency_ms"),
        ("[sensors]\nbias = 1.0\n", "sensors.bias"),
        ("[sensors]\ngyro_noise = 0.01\n", "estimator.kind"),
        ('[estimator]\nkind = "ekf"\n', "estimator.kind"),
        ("[ground]\nslope_deg = 50.0\n", "ground.slope_deg"),
        ("[ground]\nfriction = 0.0\n", "ground.friction"),
        ("[mismatch]\nchassis_mass_scale = 0.0\n", "mismatch.chassis_mass_scale"),
        ("[mismatch]\ncom_height_scale = 9.0\n", "mismatch.com_height_scale"),
        ("[[push]]\nforce_n = -5.0\n", "push[0].force_n"),
        ("[[push]]\nduration_s = 0.0\n", "push[0].duration_s"),
        ('[[push]]\nframe = "body"\n', "push[0].frame"),
        ("seed = -1\n", "seed"),
        ("seed = 1.5\n", "seed"),
        ("[balance]\nintegral_weight = -1.0\n", "balance.integral_weight"),
    ],
)
def test_bad_robustness_fields_one_line_exit_2(tmp_path, toml, field):
    (tmp_path / "s.toml").write_text(toml)
    proc = twr("run", str(tmp_path / "s.toml"), "--plant", "kinematic")
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "args,field",
    [
        (["--n", "0"], "--n"),
        (["--n", "many"], "--n"),
        (["--box", "10", "-1"], "--box"),
        (["--vary", "mismatch.nothing=0:1"], "--vary mismatch.nothing"),
        (["--vary", "ground.slope_deg"], "--vary"),
        (["--seed", "-3"], "--seed"),
    ],
)
def test_bad_sweep_arguments_one_line_exit_2(tmp_path, args, field):
    proc = twr("sweep", "paper-1", "--plant", "kinematic", "--out", str(tmp_path / "o"), *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    assert not (tmp_path / "o").exists()


def _one_line_exit_2(proc, field):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], proc.stderr


def test_outputs_are_checked_before_the_run(tmp_path):
    # A directory where a file should go is refused before simulating, and the other,
    # valid output is not written beside the failure.
    good = tmp_path / "log.csv"
    proc = twr("run", "paper-1", "--plant", "kinematic", "--log", str(good),
               "--metrics", str(tmp_path))  # fmt: skip
    _one_line_exit_2(proc, "--metrics")
    assert not good.exists()
    _one_line_exit_2(twr("run", "paper-1", "--video", str(tmp_path / "v.avi")), "--video")


def test_unreadable_and_absurd_scenarios(tmp_path):
    latin = tmp_path / "latin1.toml"
    latin.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    _one_line_exit_2(twr("run", str(latin), "--plant", "kinematic"), "scenario")
    _one_line_exit_2(twr("run", str(tmp_path), "--plant", "kinematic"), "scenario")
    proc = twr("run", "paper-1", "--plant", "kinematic", "--duration", "1e300")
    _one_line_exit_2(proc, "duration")
    tiny = tmp_path / "tiny.toml"
    tiny.write_text("[simulation]\ntimestep = 1e-300\n")
    _one_line_exit_2(twr("run", str(tiny), "--plant", "kinematic"), "simulation.timestep")


def test_bench_and_sweep_refuse_bad_options_at_once(tmp_path):
    _one_line_exit_2(twr("bench", "--repeats", "x"), "--repeats")
    blocker = tmp_path / "file"
    blocker.write_text("")
    # The table's file is checked before minutes of benchmarks, not after.
    _one_line_exit_2(twr("bench", "--append", str(blocker / "x.md")), "--append")
    proc = twr("sweep", "paper-1", "--n", "2", "--out", str(blocker))
    _one_line_exit_2(proc, "--out")


def test_short_video_run_writes_every_output(tmp_path):
    # A 0.1 s run ends before mediapy (which imports matplotlib.pyplot) could finish
    # importing on a second thread; the plot then used matplotlib while it was half
    # imported and the run failed. Each output must come out whole, and nothing else.
    video, plot = tmp_path / "v.mp4", tmp_path / "p.png"
    proc = twr("run", "paper-1", "--duration", "0.1", "--video", str(video), "--plot", str(plot))
    assert proc.returncode == 0, proc.stderr
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert video.read_bytes()[4:8] == b"ftyp"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.png", "v.mp4"]
