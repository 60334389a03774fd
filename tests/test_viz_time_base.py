"""One time base: the figures a video's overlay draws, those the live viewer shows and the
log's row agree at each frame's time.

One run of paper-2 (TWR-A starts 5 m from TWR-B and closes on it: errors and pitch change
by several units of their last printed digit in one outer period) feeds a
:class:`~twr.viz.video.VideoRecorder` and a :class:`~twr.viz.viewer.LiveView` at once. The
viewer draws into a stand-in for MuJoCo's window (no display needed); what is compared is
the overlay's lines as each one hands them to its drawing, not pixels.
"""

from __future__ import annotations

import contextlib
import math
import re

import mujoco
import mujoco.viewer
import numpy as np
import pytest

from twr import config as sc
from twr.sim.run import simulate
from twr.viz import frames, viewer
from twr.viz.gl import RenderError
from twr.viz.settings import VideoSettings
from twr.viz.video import VideoRecorder

_FPS = 10.0  # frames per second: every tenth outer update of the 100 Hz loop
_DURATION = 2.0  # s


class _Window:
    """What LiveView uses of MuJoCo's passive viewer handle, without a window."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=2000)
        self.viewport = mujoco.MjrRect(0, 0, 640, 480)

    def is_running(self) -> bool:
        return True

    def lock(self):
        return contextlib.nullcontext()

    def sync(self) -> None:
        pass

    def set_images(self, images) -> None:
        pass

    def set_texts(self, texts) -> None:
        pass

    def close(self) -> None:
        pass


def _figures(lines) -> tuple[float, float, float, float]:
    """Returns (t s, position error m, heading error deg, pitch deg) read from the text."""
    text = [line for line, _ in lines]
    (t,) = re.findall(r"^t\s+(\S+) s$", text[0])
    (pos,) = re.findall(r"^pos error\s+(\S+) m$", text[1])
    (hdg,) = re.findall(r"^hdg error\s+(\S+) deg$", text[2])
    (pitch,) = re.findall(r"^pitch\s+(\S+) deg$", text[3])
    return float(t), float(pos), float(hdg), float(pitch)


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """Returns (the run's log, the video's figures, the viewer's figures), one per frame."""
    video_lines, view_lines = [], []
    patch = pytest.MonkeyPatch()
    draw_text, text_panel = frames.draw_text, viewer.text_panel

    def drawing_text(image, lines, **kw):
        video_lines.append(list(lines))
        draw_text(image, lines, **kw)

    def drawing_panel(lines, **kw):
        view_lines.append(list(lines))
        return text_panel(lines, **kw)

    patch.setattr(frames, "draw_text", drawing_text)
    patch.setattr(viewer, "text_panel", drawing_panel)
    patch.setattr(viewer, "_SYNC_PERIOD", 0.0)  # the window shows every update
    patch.setattr(mujoco.viewer, "launch_passive", lambda model, data, **kw: _Window(model))
    scenario = sc.resolve("paper-2").replace(duration=_DURATION)
    path = tmp_path_factory.mktemp("time") / "v.mp4"
    try:
        rec = VideoRecorder(path, VideoSettings(fps=_FPS, size=(160, 120)), _DURATION)
    except RenderError as exc:
        pytest.fail(f"no OpenGL backend (MUJOCO_GL=egl needs Mesa's EGL): {exc}")
    view = viewer.LiveView(speed=1e9)

    def both(t, plant, posture_b):
        rec.on_update(t, plant, posture_b)
        view.on_update(t, plant, posture_b)

    try:
        result = simulate(scenario, on_update=both)
        rec.finish(result)
        view.finish()
    finally:
        patch.undo()
    return result.log, [_figures(x) for x in video_lines], [_figures(x) for x in view_lines]


def _assert_agree(log, figures) -> None:
    # Each figure is the log's value printed to its last digit: within half a unit of it
    # (0.0005 m, 0.05 deg), with a margin for the binary rounding of the printed decimal.
    # Off by one outer period, the position error is off by about v / 100 Hz = 10 mm.
    e_pos = np.hypot(log["e_x"], log["e_y"])
    for t, pos, hdg, pitch in figures:
        (row,) = np.flatnonzero(np.abs(log["t"] - t) < 0.004)  # rows are 10 ms apart
        assert pos == pytest.approx(e_pos[row], abs=0.0005 + 1e-9), t
        assert hdg == pytest.approx(math.degrees(log["e_psi"][row]), abs=0.05 + 1e-9), t
        assert pitch == pytest.approx(math.degrees(log["pitch"][row]), abs=0.05 + 1e-9), t


def test_the_videos_overlay_draws_the_log_row_of_each_frames_time(drawn):
    log, video, _ = drawn
    # Frame k at k / fps s, on the outer grid: 20 frames, at 0.0, 0.1, ... 1.9 s.
    assert [t for t, *_ in video] == pytest.approx([k / _FPS for k in range(20)], abs=1e-9)
    # The errors move: a test of the time base, not of constants.
    assert np.ptp([pos for _, pos, *_ in video]) > 1.0
    _assert_agree(log, video)


def test_the_viewers_overlay_shows_the_log_row_of_each_update(drawn):
    log, _, view = drawn
    # Every update of the run, and the last state once more at the end.
    assert len(view) == len(log["t"]) + 1
    _assert_agree(log, view)
