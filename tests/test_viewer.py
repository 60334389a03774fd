"""Tests of ``twr view`` as a person sees it: a real GLFW window on an X server (Xvfb).

The viewer runs under ``xvfb-run`` with ``MUJOCO_GL=glfw`` (GLX on Mesa's llvmpipe);
its ``--screenshot`` is the window read back from the X server. Without ``xvfb-run``
these tests fail, saying so: CI installs it (``.ci/run``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from twr.experiments.media import WALL_CLOCK_KEYS
from twr.viz.overlay import overlay_lines, panel_origin, panel_size, text_scale
from twr.viz.palette import ROBOT_A_RGB, ROBOT_B_RGB, label_rgb

TWR = [sys.executable, "-m", "twr"]
# 24-bit colour: xvfb-run's default screen (640x480x8) has no visual GLX can draw on.
XVFB = ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24"]


def _xvfb() -> list[str]:
    if shutil.which("xvfb-run") is None:
        pytest.fail("xvfb-run is not installed: apt-get install -y xvfb (.ci/run does)")
    return XVFB


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(extra)
    return env


def _view(folder, *args: str) -> subprocess.CompletedProcess:
    """Runs ``twr view ARGS`` under Xvfb in ``folder``; fails the test unless it ends with 0."""
    proc = subprocess.run(
        [*_xvfb(), *TWR, "view", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=_env(MUJOCO_GL="glfw"),
        cwd=folder,
    )
    assert proc.returncode == 0, proc.stderr
    return proc


def _near(image: np.ndarray, rgb: tuple[float, ...], radius: float) -> np.ndarray:
    return np.linalg.norm(image - 255.0 * np.asarray(rgb), axis=2) < radius


def _hue_deg(rgb: np.ndarray) -> np.ndarray:
    """Returns the HSV hue of (n, 3) RGB values, degrees in [0, 360)."""
    import colorsys

    return np.array([360.0 * colorsys.rgb_to_hsv(*(c / 255.0))[0] for c in rgb])


def _panel_box(image: np.ndarray) -> tuple[slice, slice]:
    """Returns the rows and columns of the overlay's panel in a window's screenshot: its
    place and size on a frame of that height, as the videos draw it."""
    scale = text_scale(image.shape[0])
    top, left = panel_origin(scale)
    height, width = panel_size(overlay_lines(0.0, np.zeros(3), np.zeros(3), 0.0), scale)
    return slice(top, top + height), slice(left, left + width)


def _scene(image: np.ndarray) -> np.ndarray:
    """Returns the screenshot with the overlay's panel blacked out: the robots alone."""
    scene = image.copy()
    scene[_panel_box(image)] = 0.0
    return scene


@pytest.fixture(scope="module")
def viewed(tmp_path_factory):
    """``twr view paper-1`` for 2 s at 4x real time, with a screenshot and its metrics."""
    folder = tmp_path_factory.mktemp("view")
    shot, metrics = folder / "s.png", folder / "view.json"
    args = ["paper-1", "--duration", "2", "--speed", "4"]
    proc = _view(folder, *args, "--screenshot", str(shot), "--metrics", str(metrics))
    return folder, shot, metrics, proc


def test_the_screenshot_shows_robot_a_against_the_floor_and_the_ghost(viewed):
    _, shot, _, _ = viewed
    image = _scene(np.asarray(Image.open(shot).convert("RGB"), dtype=float))
    assert image.shape[0] > 200 and image.shape[1] > 200
    # A's orange is the only red in the window, the overlay's panel aside: red over
    # green and blue by 50 levels or more (orange: 127; red or salmon too). The floor
    # and sky are blue over red, the ghost's violet blue over red too. A covers about
    # 10,000 pixels of the 853x682 window at 3 m.
    red = image[:, :, 0] - np.maximum(image[:, :, 1], image[:, :, 2])
    a_pixels = red > 50
    assert a_pixels.sum() > 2000, "robot A's orange is in the window"
    # And it reads orange, not red, with the ghost over it (paper-1 starts A on B and
    # tracks it within centimetres): hue 15-45 deg, tests/test_viz_look.py's band, on
    # 90 % of those pixels (the rest: edges blending with the floor, and where B's
    # upright ghost shows beside the leaning A).
    hue = _hue_deg(image[a_pixels])
    assert np.mean((hue >= 15.0) & (hue <= 45.0)) > 0.9, np.median(hue)
    floor = np.median(image.reshape(-1, 3), axis=0)  # most of the window is floor
    assert np.linalg.norm(floor - 255.0 * np.asarray(ROBOT_A_RGB)) > 150, floor
    # The ghost's opaque marker above A: violet within 80 levels (RGB distance) as the
    # viewer shades it, about 200 pixels of its 20-pixel disc.
    assert _near(image, ROBOT_B_RGB, 80).sum() > 100, "the ghost's violet is in the window"
    # The tracking camera keeps A near the middle of the window.
    rows, cols = np.nonzero(a_pixels)
    h, w = a_pixels.shape
    assert abs(np.median(cols) - w / 2) < w / 4 and abs(np.median(rows) - h / 2) < h / 3


def test_the_legend_has_the_videos_colours(viewed):
    # The overlay's panel at the window's top left, as a video frame has it: its legend's
    # "A" line in TWR-A's orange and its "B" line in TWR-B's violet, within 40 levels (RGB
    # distance: the text's anti-aliased edges blend into the panel, its cores do not).
    # MuJoCo's own overlay text is one colour, white, for every line.
    _, shot, _, _ = viewed
    image = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    panel = image[_panel_box(image)]
    for rgb in (ROBOT_A_RGB, ROBOT_B_RGB):
        label = np.asarray(label_rgb(rgb), dtype=float)
        inked = np.linalg.norm(panel - label, axis=2) < 40
        assert inked.sum() > 20, f"no pixel of the legend's {label} in the panel"


def test_a_viewed_run_has_the_metrics_of_twr_run(viewed, tmp_path):
    _, _, view_json, proc = viewed
    run_json = tmp_path / "run.json"
    run = subprocess.run(
        [*TWR, "run", "paper-1", "--duration", "2", "--metrics", str(run_json)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    seen, ran = json.loads(view_json.read_text()), json.loads(run_json.read_text())
    assert seen.keys() == ran.keys()
    for key in WALL_CLOCK_KEYS:
        seen.pop(key), ran.pop(key)
    assert seen == ran  # the same loop: equal to the last bit, not merely close
    assert "paper-1: paper on mujoco, 2.00 s simulated" in proc.stdout


def _unreachable_display() -> str:
    """Returns an X display name no server answers: no socket of that number, and above
    the numbers xvfb-run -a takes (from 99 up) for the other tests."""
    number = 5000
    while os.path.exists(f"/tmp/.X11-unix/X{number}") or os.path.exists(f"/tmp/.X{number}-lock"):
        number += 1
    return f":{number}"


@pytest.mark.parametrize("display", [None, "unreachable"])
def test_without_a_display_one_line_and_exit_2(tmp_path, display):
    # No DISPLAY at all, or one nobody answers (GLFW then fails to open it, and its own
    # warning must not come before twr's line).
    shot = tmp_path / "s.png"
    extra = {} if display is None else {"DISPLAY": _unreachable_display()}
    proc = subprocess.run(
        [*TWR, "view", "paper-1", "--duration", "1", "--screenshot", str(shot)],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(**extra),
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0] and "xvfb-run" in lines[0], proc.stderr
    assert not shot.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args,field",
    [
        (["--speed", "0"], "--speed"),
        (["--screenshot", "s.jpg"], "--screenshot"),
        (["--model", "no-such.xml"], "--model"),
        (["--camera", "front"], "--camera"),
    ],
)
def test_bad_view_options_one_line_exit_2(tmp_path, args, field):
    proc = subprocess.run(
        [*TWR, "view", "paper-1", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
        env=_env(DISPLAY=":99999"),  # never reached: options are checked first
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert field in proc.stderr.strip().splitlines()[-1], proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_top_camera_frames_both_robots(tmp_path):
    # paper-2 starts TWR-A about 6 m from TWR-B: the top camera frames both, so A's
    # orange and the ghost's violet marker are both in the window and far apart (at
    # 2 s, 3.3 m apart: a third of the window's width or more). The thresholds are those
    # of the chase screenshot's test, scaled down for robots seen from 7 m up.
    shot = tmp_path / "top.png"
    _view(
        tmp_path,
        "paper-2",
        "--duration",
        "2",
        "--speed",
        "4",
        "--camera",
        "top",
        "--screenshot",
        str(shot),
    )
    image = _scene(np.asarray(Image.open(shot).convert("RGB"), dtype=float))
    red = image[:, :, 0] - np.maximum(image[:, :, 1], image[:, :, 2])
    a_rows, a_cols = np.nonzero(red > 50)
    b_rows, b_cols = np.nonzero(_near(image, ROBOT_B_RGB, 80))
    assert a_cols.size > 200, "robot A's orange is in the window"
    assert b_cols.size > 20, "the ghost's violet is in the window"
    apart = np.hypot(np.median(a_cols) - np.median(b_cols), np.median(a_rows) - np.median(b_rows))
    assert apart > image.shape[1] / 3, apart
