"""The command line as a user meets it: exit status, one-line errors, outputs written."""

import fcntl
import json
import os
import pty
import signal
import struct
import subprocess
import sys
import termios
import time

import pytest

from twr.core.errors import ConfigError
from twr.core.io import check_outputs
from twr.core.jit import COMPILE_NOTICE
from twr.sim.metrics import METRIC_KEYS

TWR = [sys.executable, "-m", "twr"]


def twr(*args, cwd=None):
    return subprocess.run([*TWR, *args], capture_output=True, text=True, cwd=cwd, timeout=300)


def _bad_input(proc, field):
    """Exit 2, no traceback, the last line of stderr names ``field``; any line before it
    is the usage that a parse error prints first."""
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert field in lines[-1], proc.stderr
    if len(lines) > 1:
        assert lines[0].startswith("usage: "), proc.stderr
        assert all(line.startswith(" ") for line in lines[1:-1]), proc.stderr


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
    _bad_input(proc, field)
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
    _bad_input(proc, field)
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
    _bad_input(twr("bench", "perf", "--repeats", "x"), "--repeats")
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = twr("sweep", "paper-1", "--n", "2", "--out", str(blocker))
    _bad_input(proc, "--out")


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


# -- outputs: checked before any work, by one rule set ------------------------------------


def _kinematic_run(*args, duration="1"):
    return twr("run", "paper-1", "--plant", "kinematic", "--duration", duration, *args)


def test_an_output_that_cannot_be_created_stops_the_run_before_it_starts(tmp_path):
    ok = tmp_path / "ok.json"
    proc = _kinematic_run("--metrics", str(ok), "--log", "/proc/l.csv")
    _one_line_exit_2(proc, "--log")
    assert proc.stdout == ""  # no summary: nothing was run
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("option", "name"),
    [
        ("--plot", "out.jpg"),
        ("--log", "out.json"),
        ("--metrics", "out.csv"),
        ("--video", "out.avi"),
        ("--plot", "out"),
    ],  # fmt: skip
)
def test_an_output_name_must_end_in_its_format(tmp_path, option, name):
    _one_line_exit_2(_kinematic_run(option, str(tmp_path / name)), option)
    assert list(tmp_path.iterdir()) == []


def test_plots_are_written_in_the_format_of_their_suffix(tmp_path):
    svg, pdf = tmp_path / "p.svg", tmp_path / "b.PDF"
    assert _kinematic_run("--plot", str(svg)).returncode == 0
    assert b"<svg" in svg.read_bytes()[:1000]
    proc = twr("balance", "--duration", "0.2", "--plot", str(pdf))
    assert proc.returncode == 0, proc.stderr
    assert pdf.read_bytes()[:5] == b"%PDF-"


def test_distinct_outputs_need_distinct_paths(tmp_path):
    same = tmp_path / "x.json"
    _one_line_exit_2(_kinematic_run("--metrics", str(same), "--log", str(same)), "--log")
    # Two outputs of one format, one path spelled two ways: the second is named.
    with pytest.raises(ConfigError) as info:
        check_outputs(
            {"--a": tmp_path / "t.csv", "--b": f"{tmp_path}/./t.csv"},
            formats={"--a": (".csv",), "--b": (".csv",)},
        )
    assert info.value.field == "--b" and "same file as --a" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_only_regular_files_are_replaced(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    (tmp_path / "null.json").symlink_to(os.devnull)
    (tmp_path / "dir.png").mkdir()
    _one_line_exit_2(_kinematic_run("--log", str(fifo)), "--log")
    _one_line_exit_2(_kinematic_run("--metrics", str(tmp_path / "null.json")), "--metrics")
    _one_line_exit_2(_kinematic_run("--plot", str(tmp_path / "dir.png")), "--plot")
    old = tmp_path / "old.json"
    old.write_text("stale")
    assert _kinematic_run("--metrics", str(old)).returncode == 0
    assert json.loads(old.read_text())["scenario"] == "paper-1"


def test_paper_writes_only_into_an_existing_folder(tmp_path):
    existing = tmp_path / "file"
    existing.write_text("")
    _one_line_exit_2(twr("paper", "--out", str(existing)), "--out")
    missing = tmp_path / "new" / "figs"
    _one_line_exit_2(twr("paper", "--out", str(missing)), "--out")
    assert not (tmp_path / "new").exists()
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "fig5-paper-1-errors.png").mkdir()  # a folder where a figure goes
    proc = twr("paper", "--out", str(tmp_path / "figs"))
    _one_line_exit_2(proc, "--out")
    assert proc.stdout == ""


@pytest.mark.parametrize("option,value", [("--fps", "10"), ("--size", "320x240"),
                                          ("--quality", "high"), ("--camera", "top")])  # fmt: skip
def test_video_options_need_a_video(tmp_path, option, value):
    _one_line_exit_2(_kinematic_run("--metrics", str(tmp_path / "m.json"), option, value), option)
    assert list(tmp_path.iterdir()) == []


def test_a_frame_beyond_the_size_range_names_the_range(tmp_path):
    proc = twr("run", "paper-1", "--video", str(tmp_path / "v.mp4"), "--size", "99998x99998")
    _one_line_exit_2(proc, "--size")
    assert "from 16 to 4096 pixels" in proc.stderr
    assert list(tmp_path.iterdir()) == []


# -- the program's life: pipes, signals, progress -----------------------------------------


def test_a_closed_stdout_ends_quietly_and_every_file_is_written(tmp_path):
    metrics = tmp_path / "m.json"
    proc = subprocess.Popen(
        [
            *TWR,
            "run",
            "paper-1",
            "--plant",
            "kinematic",
            "--duration",
            "2",
            "--metrics",
            str(metrics),
        ],  # fmt: skip
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # as `| head -0` would: every write to stdout is a broken pipe
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, err
    assert err == ""
    assert json.loads(metrics.read_text())["duration_s"] == pytest.approx(2.0)


def test_sigterm_during_a_video_removes_the_partial_file(tmp_path):
    video = tmp_path / "v.mp4"
    proc = subprocess.Popen(
        [*TWR, "run", "paper-1", "--duration", "20", "--video", str(video)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".*.part.mp4")) and proc.poll() is None:
        assert time.monotonic() < deadline, "no partial video appeared"
        time.sleep(0.05)
    assert proc.poll() is None, proc.stderr.read()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip() == "twr: terminated"
    assert list(tmp_path.iterdir()) == []


def _on_a_terminal(*args):
    """Runs twr with stderr on a pseudo-terminal; returns (exit status, what it drew)."""
    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    proc = subprocess.Popen([*TWR, *args], stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    drawn = b""
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:  # the terminal closed with the process
            break
        if not chunk:
            break
        drawn += chunk
    os.close(leader)
    return proc.wait(timeout=300), drawn.decode(errors="replace")


def test_progress_is_drawn_on_a_terminal_only():
    status, drawn = _on_a_terminal("run", "paper-1", "--plant", "kinematic", "--duration", "5")
    assert status == 0, drawn
    assert "simulating paper-1" in drawn and "100%" in drawn, drawn
    proc = _kinematic_run(duration="5")
    assert proc.returncode == 0 and proc.stderr == ""


def test_a_video_run_draws_one_bar_on_a_terminal(tmp_path):
    video = tmp_path / "v.mp4"
    status, drawn = _on_a_terminal("run", "paper-1", "--duration", "1", "--video", str(video))
    assert status == 0, drawn
    assert "rendering video: 100%" in drawn and "30/30" in drawn, drawn
    assert "simulating" not in drawn  # the video's bar stands for the run's


# -- the balance command ----------------------------------------------------------------


def test_balance_refuses_what_it_cannot_hold_or_write_before_computing():
    proc = twr("balance", "--duration", "1e7")
    _one_line_exit_2(proc, "--duration")
    assert "at most 12782 s at --rate 500 Hz" in proc.stderr
    # 1 GiB of three runs' samples at 500 Hz is 12782.6 s: the message states the largest
    # whole second allowed, so the next one is refused.
    proc = twr("balance", "--duration", "12783")
    _one_line_exit_2(proc, "--duration")
    proc = twr("balance", "--plot", "/nonexistent/s.png")
    _one_line_exit_2(proc, "--plot")
    assert proc.stdout == ""  # the table would come first, had anything been computed


def test_balance_reports_a_fall_as_a_fall_in_the_units_given():
    proc = twr("balance", "--v-step", "5", "--tilt", "12", "--duration", "2")
    assert proc.returncode == 0, proc.stderr
    rows = {line.split()[0]: line for line in proc.stdout.splitlines()[2:]}
    assert "FELL at" in rows["velocity"] and "pitch > 45 deg" in rows["velocity"]
    assert "inf" not in proc.stdout
    tilt = rows["tilt"].split()
    assert tilt[1:4] == ["12.000", "0.000", "deg"]
    assert tilt[8] == "12.00"  # the peak pitch is the start, in degrees


# -- the command's surface ----------------------------------------------------------------


def test_version_and_usage():
    from twr import __version__

    proc = twr("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"twr {__version__}"
    proc = twr("run", "paper-1", "--plant", "moon")
    _bad_input(proc, "--plant")
    assert proc.stderr.startswith("usage: twr run ") and len(proc.stderr.splitlines()) >= 2
    for args in ([], ["run"], ["balance"], ["paper"]):
        proc = twr(*args, "--help")
        assert proc.returncode == 0 and "DESIGN" not in proc.stdout


def test_every_option_of_every_command_has_help():
    import argparse

    from twr.cli import build_parser

    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name in ("run", "scenarios", "schema", "paper", "balance"):
        for action in sub.choices[name]._actions:
            assert action.help, f"twr {name} {action.option_strings or action.dest}"


def test_schema_prints_the_scenario_json_schema():
    from twr import config as scenario

    proc = twr("schema")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == scenario.json_schema()
    assert proc.stdout == json.dumps(scenario.json_schema(), indent=2) + "\n"


# -- the main job -------------------------------------------------------------------------

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_committed_media_metrics_leave_out_the_wall_clock():
    from twr.experiments.media import WALL_CLOCK_KEYS

    expected = tuple(k for k in METRIC_KEYS if k not in WALL_CLOCK_KEYS)
    media = os.path.join(ROOT, "media")
    names = [n for n in os.listdir(media) if n.endswith("-mujoco.json")]
    assert len(names) == 3
    for name in names:
        with open(os.path.join(media, name)) as f:
            assert tuple(json.load(f)) == expected, name


def test_main_job_checks_its_folder_before_any_work(tmp_path):
    script = os.path.join(ROOT, "scripts", "make_media.py")
    proc = subprocess.run(
        [sys.executable, script, "--out", str(tmp_path / "none")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    _one_line_exit_2(proc, "--out")
    assert proc.stdout == "" and not (tmp_path / "none").exists()


# -- warnings, lost tracking, cameras, models -------------------------------------------------

_TOO_FAST = """name = "too-fast"
duration = 3.0
[reference]
start = [0.0, 0.0, 0.0]
segments = [{ duration = 3.0, v = 3.0, w = 0.0 }]
[robot]
start = [0.0, 0.0, 0.0]
"""


def test_an_infeasible_reference_is_one_warning_line_and_a_lost_summary(tmp_path):
    toml = tmp_path / "fast.toml"
    toml.write_text(_TOO_FAST)
    proc = twr("run", str(toml))
    assert proc.returncode == 0, proc.stderr  # a lost robot is a result, not a failure
    assert "Traceback" not in proc.stderr
    # numba's compilation notice is a true line of its own when the cache is cold.
    lines = [line for line in proc.stderr.strip().splitlines() if line != COMPILE_NOTICE]
    warnings = [line for line in lines if line.startswith("twr: warning: ")]
    assert warnings and len(warnings) == len(lines), proc.stderr  # one line each, nothing else
    assert any("infeasible" in line and "v_max" in line for line in warnings), proc.stderr
    first = proc.stdout.splitlines()[0]
    assert "LOST at" in first and first.rstrip().endswith(" s"), proc.stdout


def test_a_tracking_run_is_not_lost(tmp_path):
    proc = _kinematic_run()
    assert proc.returncode == 0, proc.stderr
    assert "LOST" not in proc.stdout and proc.stderr == ""


def test_a_bad_camera_is_one_line_and_exit_2(tmp_path):
    video = tmp_path / "v.mp4"
    proc = twr("run", "paper-1", "--duration", "0.2", "--video", str(video), "--camera", "aerial")
    _one_line_exit_2(proc, "--camera")
    assert "chase, top, side" in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_top_camera_frames_both_robots_from_above(tmp_path):
    import imageio_ffmpeg
    import numpy as np

    from twr.viz.palette import ROBOT_A_RGB

    video = tmp_path / "top.mp4"
    proc = twr("run", "paper-2", "--duration", "1", "--video", str(video), "--camera", "top",
               "--size", "320x240")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    frames = imageio_ffmpeg.read_frames(str(video))
    w, h = next(frames)["size"]
    last = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in frames][-1].astype(float)
    # Seen from above A is a small orange rectangle (about 60 pixels at this zoom): the
    # orange within 90 levels of RGB distance, which the floor's blue is 200 from.
    orange = np.linalg.norm(last - 255 * np.asarray(ROBOT_A_RGB), axis=2) < 90
    assert orange.sum() > 15


def test_model_picks_the_robot_and_a_missing_one_is_named(tmp_path):
    proc = twr("run", "paper-1", "--plant", "mujoco", "--duration", "0.5", "--model", "mini",
               "--metrics", str(tmp_path / "mini.json"))  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    default = twr("run", "paper-1", "--plant", "mujoco", "--duration", "0.5",
                  "--metrics", str(tmp_path / "twr.json"))  # fmt: skip
    assert default.returncode == 0, default.stderr
    mini = json.loads((tmp_path / "mini.json").read_text())
    shipped = json.loads((tmp_path / "twr.json").read_text())
    assert mini["max_wheel_torque_nm"] != shipped["max_wheel_torque_nm"]  # another robot
    out = tmp_path / "m.json"
    _one_line_exit_2(twr("run", "paper-1", "--model", "no-such.xml", "--metrics", str(out)),
                     "--model")  # fmt: skip
    assert not out.exists()


def test_a_model_on_the_kinematic_plant_is_refused(tmp_path):
    # The kinematic plant never loads a model, so a broken one would pass unnoticed.
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='chassis'>")
    _one_line_exit_2(_kinematic_run("--model", str(broken)), "--model")


def test_a_scenario_s_model_on_the_kinematic_plant_is_one_warning(tmp_path):
    toml = tmp_path / "mini.toml"
    toml.write_text('name = "mini"\nduration = 0.5\n[robot]\nmodel = "mini"\n')
    proc = twr("run", str(toml), "--plant", "kinematic")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twr: warning: the kinematic plant ignores")
    assert "[robot] model" in lines[0]
