"""Bounded work for videos: the settings' ranges and the refusal, before the run, of a video
too large, with its estimate in one line naming the option."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from twr import config as sc
from twr.core.errors import ConfigError
from twr.viz import settings
from twr.viz.settings import DEFAULT, MAX_FRAMES, MAX_PIXELS, VideoSettings, video_settings

TWR = [sys.executable, "-m", "twr"]


def test_no_options_give_the_defaults():
    # The defaults documented in docs/cli.md: 30 fps, 640x480, preview, chase.
    assert video_settings(20.0, 100.0) == DEFAULT == VideoSettings(30.0, (640, 480), "preview")
    assert DEFAULT.camera == "chase"
    given = video_settings(2.0, 100.0, fps=100.0, size=(320, 240), quality="high", camera="top")
    assert given == VideoSettings(100.0, (320, 240), "high", "top")


def test_a_frame_rate_above_the_outer_rate_is_refused_with_the_rate():
    # A frame is taken at an outer update: more frames than updates would repeat them.
    with pytest.raises(ConfigError) as info:
        video_settings(1.0, 100.0, fps=100.5)
    assert info.value.field == "--fps" and "100 Hz (controller.rate_hz)" in str(info.value)
    assert video_settings(1.0, 100.0, fps=100.0).fps == 100.0
    assert video_settings(1.0, 50.0, fps=50.0).fps == 50.0


def test_the_frame_count_is_the_frames_before_the_end():
    # Frames k with k / fps < duration: ceil(duration fps), at least the first at t = 0.
    for duration, fps in [(1.0, 30.0), (0.2, 30.0), (2.05, 10.0), (0.001, 30.0), (7.0, 3.0)]:
        assert settings.frame_count(duration, fps) == max(1, math.ceil(duration * fps - 1e-9))
    assert settings.frame_count(1.0, 30.0) == 30  # 0, 1/30, ... 29/30 s


def test_too_many_frames_are_refused_with_the_count():
    # 5000 s at 30 fps: 150,000 frames, over the most a video may have.
    with pytest.raises(ConfigError) as info:
        video_settings(5000.0, 100.0)
    assert info.value.field == "--fps"
    assert "150,000 frames (5000 s at 30 per second)" in str(info.value)
    assert f"{MAX_FRAMES:,}" in str(info.value)
    assert video_settings(MAX_FRAMES / 25.0, 100.0, fps=25.0).fps == 25.0  # the most, exactly


def test_too_many_pixels_are_refused_with_the_estimate():
    # 100 s at 30 fps of 4096x4096: 3,000 frames, 50.3 gigapixels, over the pixels of the
    # longest video of the default size.
    with pytest.raises(ConfigError) as info:
        video_settings(100.0, 100.0, size=(4096, 4096))
    assert info.value.field == "--size"
    assert "3,000 frames of 4096x4096 are 50.3 gigapixels" in str(info.value)
    assert MAX_PIXELS == MAX_FRAMES * 640 * 480


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"size": (15, 240)}, "--size"),
        ({"size": (4098, 240)}, "--size"),
        ({"size": (321, 240)}, "--size"),
        ({"fps": -1.0}, "--fps"),
        ({"fps": math.inf}, "--fps"),
        ({"quality": "ultra"}, "--quality"),
        ({"camera": "front"}, "--camera"),
    ],
)
def test_a_bad_option_names_the_option(options, field):
    with pytest.raises(ConfigError) as info:
        video_settings(1.0, 100.0, **options)
    assert info.value.field == field


def test_the_command_refuses_an_absurd_frame_rate_before_the_run(tmp_path):
    # The frame rate of a video that once ran silently for minutes: refused in one line,
    # naming --fps and the outer rate, and nothing written.
    video = tmp_path / "v.mp4"
    proc = subprocess.run(
        [*TWR, "run", "paper-1", "--video", str(video), "--fps", "1e9", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twr: error: --fps: "), proc.stderr
    assert "1e+09 frames per second" in lines[0] and "100 Hz" in lines[0]
    assert proc.stdout == "" and list(tmp_path.iterdir()) == []


def test_the_scenarios_own_rate_bounds_the_frame_rate(tmp_path):
    # A scenario whose outer loop runs at 20 Hz cannot give a 30 fps video.
    toml = tmp_path / "slow.toml"
    toml.write_text("duration = 1.0\n[controller]\nrate_hz = 20.0\n")
    proc = subprocess.run(
        [*TWR, "run", str(toml), "--video", str(tmp_path / "v.mp4")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2, proc.stderr
    assert "--fps: 30 frames per second" in proc.stderr and "20 Hz" in proc.stderr
    assert sc.resolve(str(toml)).controller.rate_hz == 20.0
