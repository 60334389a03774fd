"""Tests of the rendering layer (twr.viz): the MP4 decodes to the frames asked for, shows
the ghost, and never leaves a partial file behind.

The recorder is driven without the simulation loop: a fake plant holding a real
``Robot`` posed kinematically (``Robot.reset``) on the 10 ms grid of the outer loop.
Videos are read back with ``imageio_ffmpeg.read_frames`` (``mediapy.read_video``
fails with the shipped ffmpeg).
"""

from __future__ import annotations

import gc
import math
import threading
import time
import weakref
from types import SimpleNamespace

import imageio_ffmpeg
import mujoco
import numpy as np
import pytest

from twr.core.errors import ConfigError
from twr.model.robot import Robot
from twr.viz import encoder, floors, gl, overlay, settings, traces, video
from twr.viz.frames import FrameRenderer
from twr.viz.gl import RenderError
from twr.viz.settings import VideoSettings
from twr.viz.video import VideoRecorder

_UPDATE_DT = 0.01  # s, the simulation loop's default outer-loop period
_B_OFFSET = (0.8, 0.35)  # m, TWR-B ahead and to the left of A: inside the chase view


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


def _recorder(path, **kwargs) -> VideoRecorder:
    """Returns a recorder of the VideoSettings and recorder options in ``kwargs``; the test
    fails, saying so, if no GL backend exists."""
    kwargs.setdefault("progress", False)
    fields = {k: kwargs.pop(k) for k in ("fps", "size", "quality", "camera") if k in kwargs}
    try:
        return VideoRecorder(path, VideoSettings(**fields), **kwargs)
    except RenderError as exc:
        pytest.fail(f"no OpenGL backend (MUJOCO_GL=egl needs Mesa's EGL): {exc}")


def _drive(rec: VideoRecorder, robot: Robot, duration: float, update_dt: float = _UPDATE_DT):
    """Feeds ``rec`` a straight run at 0.5 m/s with TWR-B offset ahead, t on a grid."""
    plant = SimpleNamespace(robot=robot)
    n = round(duration / update_dt)
    for k in range(n + 1):
        t = round(k * update_dt, 9)  # as simulate() snaps t
        x = 0.5 * t
        robot.reset(x=x, y=0.0, heading=0.0, speed=0.5)
        rec.on_update(t, plant, np.array([x + _B_OFFSET[0], _B_OFFSET[1], 0.2]))


def _read(path) -> tuple[dict, np.ndarray]:
    """Returns (ffmpeg metadata, frames as a (n, h, w, 3) uint8 array)."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in gen]
    return meta, np.stack(frames)


def test_one_second_decodes_to_30_frames_and_shows_the_ghost(tmp_path, robot, capsys):
    with_ghost = tmp_path / "ghost.mp4"
    rec = _recorder(with_ghost, fps=30.0, size=(320, 240), duration=1.0, progress=True)
    _drive(rec, robot, 1.0)
    assert not with_ghost.exists()  # nothing at the target before finish()
    assert rec.finish(SimpleNamespace(metrics={}, log={})) == with_ghost
    assert not rec.tmp_path.exists()
    # stderr is not a terminal under pytest: no progress is drawn (tests/test_cli.py
    # draws it on one).
    assert capsys.readouterr().err == ""

    meta, frames = _read(with_ghost)
    # Frames k/fps < 1 s, k = 0..29: exactly 30, whatever the codec does.
    assert frames.shape == (30, 240, 320, 3)
    assert meta["size"] == (320, 240)
    # A blank (or single-colour) frame has std 0; the checker floor, sky and text
    # give ~30 grey levels; 10 leaves room for darker scenes but not for blank ones.
    assert frames.reshape(30, -1).std(axis=1).min() > 10.0
    # Under 100 kB per second of video: the 2 MB budget of a 20 s 640x480 clip,
    # at a quarter of the pixels, with a 4x margin (measured: about 10 kB here).
    assert with_ghost.stat().st_size < 100_000

    without = tmp_path / "plain.mp4"
    rec = _recorder(without, fps=30.0, size=(320, 240), duration=1.0, show_ghost=False)
    _drive(rec, robot, 1.0)
    rec.finish()
    _, plain = _read(without)
    assert plain.shape == frames.shape
    # Same run, same encoder: only the ghost differs. Compression noise between the
    # two encodes stays well under 40 grey levels; the translucent ghost over the
    # floor changes 0.7 % of each frame (measured) by more than that; two encodes of
    # one run give 0 %. 0.3 % (230 px) fails if the ghost vanishes or shrinks 2x.
    changed = (np.abs(frames.astype(int) - plain.astype(int)).max(axis=3) > 40).mean(axis=(1, 2))
    assert changed.min() > 0.003


def test_640x480_file_has_that_size(tmp_path, robot):
    path = tmp_path / "big.mp4"
    rec = _recorder(path, fps=30.0, size=(640, 480), duration=0.2)
    _drive(rec, robot, 0.2)
    rec.finish()
    meta, frames = _read(path)
    assert meta["size"] == (640, 480)
    assert frames.shape == (6, 480, 640, 3)  # k/30 < 0.2 s: k = 0..5


def test_frames_follow_simulated_time_not_updates(tmp_path, robot):
    # Updates every 40 ms are coarser than the 33 ms frame period: each crossed frame
    # time still gets a frame (repeated), so the clip lasts as long as the run.
    path = tmp_path / "coarse.mp4"
    rec = _recorder(path, fps=30.0, size=(160, 120), duration=1.0, show_traces=False)
    _drive(rec, robot, 1.0, update_dt=0.04)
    rec.finish()
    assert rec.frames_written == 30
    _, frames = _read(path)
    assert len(frames) == 30


def test_abort_leaves_no_file(tmp_path, robot):
    path = tmp_path / "aborted.mp4"
    rec = _recorder(path, fps=30.0, size=(160, 120), duration=1.0)
    _drive(rec, robot, 0.3)
    deadline = time.monotonic() + 30.0  # ffmpeg starts on the feed's thread
    while not rec.tmp_path.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert rec.tmp_path.exists()  # frames were being streamed to the temporary file
    rec.abort()
    assert list(tmp_path.iterdir()) == []


def test_encoder_failure_is_raised_and_leaves_no_file(tmp_path, robot, monkeypatch):
    # ffmpeg's pipe breaks at the third frame, on the feed's thread, with a queue of
    # two frames: the error reaches the caller (from on_update or finish), the queue
    # never blocks it, and neither the video nor its partial file is left.
    monkeypatch.setattr(encoder, "_QUEUE_BYTES", 1)
    path = tmp_path / "broken.mp4"
    rec = _recorder(path, fps=30.0, size=(160, 120), duration=1.0)
    open_writer = encoder.open_video_writer

    def failing_writer(*args):
        writer, written = open_writer(*args), []

        def add_image(frame):
            time.sleep(0.05)  # slower than the renderer: the queue is full when it breaks
            if len(written) == 2:
                raise BrokenPipeError("ffmpeg exited")
            written.append(frame)

        writer.add_image = add_image
        return writer

    monkeypatch.setattr(encoder, "open_video_writer", failing_writer)

    def run():
        with rec:  # aborts on an exception, as the CLI does
            _drive(rec, robot, 1.0)
            rec.finish()

    assert isinstance(_within(60.0, run), BrokenPipeError)  # and the recorder did not block
    assert list(tmp_path.iterdir()) == []


def test_encoder_failing_as_it_ends_is_raised_and_leaves_no_file(tmp_path, robot, monkeypatch):
    # ffmpeg can fail as it finishes the file (a full disk, a Ctrl-C that reached it):
    # finish() must raise that error, not wait for ever, and leave no file behind.
    path = tmp_path / "unfinished.mp4"
    rec = _recorder(path, fps=30.0, size=(160, 120), duration=0.5)
    open_writer = encoder.open_video_writer

    def writer_failing_at_close(*args):
        writer = open_writer(*args)
        close = writer.close

        def failing_close():
            close()
            raise RuntimeError("ffmpeg exited with status 1")

        writer.close = failing_close
        return writer

    monkeypatch.setattr(encoder, "open_video_writer", writer_failing_at_close)

    def run():
        _drive(rec, robot, 0.5)
        rec.finish()

    error = _within(60.0, run)  # and finish() did not wait for ever
    assert isinstance(error, RuntimeError) and str(error) == "ffmpeg exited with status 1"
    assert list(tmp_path.iterdir()) == []


def _watch(rec: VideoRecorder) -> tuple[threading.Thread, list]:
    """Returns (its feed's thread, a list that gets True when ``rec`` is collected)."""
    collected: list = []
    weakref.finalize(rec, collected.append, True)
    return rec._writer._thread, collected


def _assert_collected(watch: tuple[threading.Thread, list], directory) -> None:
    """Checks that the watched recorder was collected, its feed's thread ended and
    ``directory`` was left empty."""
    feed_thread, collected = watch
    gc.collect()
    assert collected == [True]
    feed_thread.join(timeout=30.0)
    assert not feed_thread.is_alive()
    assert list(directory.iterdir()) == []


def test_dropped_recorder_is_collected_and_deletes_its_partial_file(tmp_path, robot):
    # A recorder that is neither finished nor aborted (an error between the run and
    # finish()) must still be collected: its __del__ ends the feed's thread and ffmpeg
    # and deletes the partial file. The feed's thread must not keep the recorder alive.
    rec = _recorder(tmp_path / "dropped.mp4", fps=30.0, size=(160, 120), duration=1.0)
    _drive(rec, robot, 0.3)
    watch = _watch(rec)
    del rec  # the last reference
    _assert_collected(watch, tmp_path)


def test_no_backend_raises_render_error_naming_the_backends(monkeypatch):
    def broken(backend: str) -> type:
        raise ImportError(f"lib{backend} not found")

    monkeypatch.setattr(gl, "_working_backend", None)
    monkeypatch.setattr(gl, "_gl_context_class", broken)
    with pytest.raises(RenderError, match="egl: libegl not found.*osmesa: libosmesa not found"):
        gl._probe_backend()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"size": (321, 240)}, "size"),
        ({"size": (8, 240)}, "size"),
        ({"size": (4098, 240)}, "size"),
        ({"fps": 0.0}, "fps"),
        ({"fps": math.nan}, "fps"),
        ({"quality": "ultra"}, "quality"),
        ({"camera": "front"}, "camera"),
    ],
)
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ConfigError) as info:
        VideoSettings(**kwargs)
    assert info.value.field == field


def test_a_bad_duration_names_it(tmp_path):
    with pytest.raises(ConfigError) as info:
        VideoRecorder(tmp_path / "x.mp4", duration=-1.0)
    assert info.value.field == "duration"


def test_frame_larger_than_the_framebuffer_limit_names_it(tmp_path, monkeypatch):
    try:
        limit = gl.max_frame_side()
    except RenderError as exc:
        pytest.fail(f"no OpenGL backend (MUJOCO_GL=egl needs Mesa's EGL): {exc}")
    assert limit >= 640  # the default frame fits
    monkeypatch.setattr(gl, "_max_frame_side", 256)
    with pytest.raises(ConfigError) as info:
        VideoRecorder(tmp_path / "x.mp4", VideoSettings(size=(258, 240)), progress=False)
    assert info.value.field == "size"
    assert "at most 256 pixels" in str(info.value) and "GL_MAX_RENDERBUFFER_SIZE" in str(info.value)
    with pytest.raises(ConfigError) as info:
        settings.check_frame_size((256, 258), "--size")
    assert info.value.field == "--size"
    assert settings.check_frame_size((256, 256)) == (256, 256)
    assert list(tmp_path.iterdir()) == []


def test_text_lines_share_a_height_and_widths_follow_the_characters():
    one, three = overlay.text_mask("1", scale=2), overlay.text_mask("1.5", scale=2)
    assert one.shape[0] == three.shape[0] == overlay.text_mask("Ag|", scale=2).shape[0]
    assert three.shape[1] == pytest.approx(3 * one.shape[1], abs=1)  # monospaced
    assert overlay.text_mask("1", scale=4).shape[0] > 1.8 * one.shape[0]
    assert 0.0 <= one.min() and one.max() == 1.0  # coverage, fully inked somewhere
    # Digits are distinct: a font that drew them alike would make numbers unreadable.
    digits = {overlay.text_mask(str(d)).tobytes() for d in range(10)}
    assert len(digits) == 10


def test_draw_text_inks_its_colour_on_a_darkened_panel():
    image = np.full((60, 200, 3), 200, dtype=np.uint8)
    overlay.draw_text(image, [("pos 0.123 m", (255, 0, 0))], scale=1, origin=(2, 2))
    assert image[0, 0].tolist() == [200, 200, 200]  # outside the panel
    assert image[3, 3].tolist() == [80, 80, 80]  # the panel's margin: 60 % darker
    red = (image[..., 0] > 200) & (image[..., 1] < 50)
    assert 20 < red.sum() < 1000  # the text, in its colour


def _distance_to_polyline(p, points) -> float:
    segments = zip(points[:-1], points[1:], strict=True)
    return min(traces._off_segment(p[0], p[1], *a, *b) for a, b in segments)


def test_trace_is_the_path_within_its_tolerance_with_few_vertices():
    # A straight run is one segment per traces.RUN points; a circle of radius R drawn
    # by chords within a tolerance e needs chords of length ~ sqrt(8 R e) (sagitta
    # L^2 / 8R = e): the trace must keep every sampled point within e and use about
    # that many vertices.
    line = traces.Trace()
    for k in range(400):  # 8 m at 2 cm
        line.add(0.02 * k, 0.5)
    assert line.points[0] == (0.0, 0.5) and line.points[-1] == (0.02 * 399, 0.5)
    assert all(y == 0.5 for _, y in line.points) and len(line.points) <= 400 / traces.RUN + 2

    radius, circle = 1.27, traces.Trace()
    angles = np.arange(0.0, 2.0 * math.pi, 0.02 / radius)
    samples = [(radius * math.cos(a), radius * math.sin(a)) for a in angles]
    for x, y in samples:
        circle.add(x, y)
    assert max(_distance_to_polyline(p, circle.points) for p in samples) <= traces.TOLERANCE
    chords = 2 * math.pi * radius / math.sqrt(8 * radius * traces.TOLERANCE)  # ~56
    assert len(circle.points) < 1.5 * chords + 2 < len(samples) / 4


@pytest.mark.parametrize("quality", settings.QUALITIES)
def test_frame_sized_buffer_renders_the_pixels_of_the_model_sized_one(robot, quality):
    # FrameRenderer sizes its offscreen buffer to the frame (faster on llvmpipe) instead
    # of the model's 1280x720; the frames must stay the same, pixel for pixel, shadows
    # and multisampling included. The reference frame comes from the same renderer with
    # its buffer swapped for one of the model's size.
    def frames(renderer: FrameRenderer) -> list[np.ndarray]:
        out = []
        for k in range(3):
            t = 0.4 * k
            robot.reset(x=math.cos(t), y=math.sin(t), heading=t + math.pi / 2)
            pa = robot.posture()
            pb = np.array([pa[0] + 0.5, pa[1] + 0.3, pa[2]])
            renderer.add_trace_points(pa, pb)
            out.append(renderer.render(t, robot.data, pa, pb, [("t", (255, 255, 255))]).copy())
        return out

    small = FrameRenderer(robot.model, (320, 240), quality=quality)
    big = FrameRenderer(robot.model, (320, 240), quality=quality)
    try:
        assert (small._model.vis.global_.offwidth, small._model.vis.global_.offheight) == (320, 240)
        model = big._model
        model.vis.global_.offwidth, model.vis.global_.offheight = 1280, 720
        big._renderer.close()
        big._renderer = gl.make_renderer(model, 240, 320)
        for got, expected in zip(frames(small), frames(big), strict=True):
            assert np.array_equal(got, expected)
    finally:
        small.close()
        big.close()


def _frames_on_a_circle(robot, steps: int, every: int, **options) -> np.ndarray:
    """Renders every ``every``-th of ``steps`` updates, 0.5 s apart, of TWR-A driving a
    4 m circle with TWR-B 0.6 m off (the camera moves and turns between frames)."""
    renderer = FrameRenderer(robot.model, (320, 240), **options)
    out = []
    try:
        for k in range(steps):
            t = 0.5 * k
            robot.reset(
                x=4 * math.cos(0.3 * t), y=4 * math.sin(0.3 * t), heading=0.3 * t + math.pi / 2
            )
            pa = robot.posture()
            pb = np.array([pa[0] + 0.5, pa[1] + 0.3, pa[2]])
            renderer.add_trace_points(pa, pb)
            if k % every == every - 1:
                out.append(renderer.render(t, robot.data, pa, pb).astype(int))
    finally:
        renderer.close()
    return np.array(out)


def test_preview_floor_renders_the_infinite_floor_within_a_few_levels(robot, monkeypatch):
    # Preview draws the infinite floor as a finite plane of the extent MuJoCo renders it
    # at, on 10 x 10 cells instead of 200 x 200 (floors.coarse_floors). The reference is the
    # infinite plane itself. Its texture must line up (a misaligned checker moves whole
    # squares: differences of 100+ levels on most of the floor), and the rest differs
    # only by the rounding of per-vertex lighting over larger triangles (1-3 levels)
    # and MuJoCo's horizon haze, which it draws above infinite planes alone (10 levels
    # at most, measured; faint at these chase-camera distances).
    def frames() -> np.ndarray:
        return _frames_on_a_circle(robot, 40, 4, quality="preview")

    coarse = frames()
    monkeypatch.setattr(floors, "coarse_floors", lambda model: None)
    infinite = frames()
    diff = np.abs(coarse - infinite).max(axis=-1)
    assert diff.max() <= 12
    assert np.mean(diff > 3) <= 0.01


@pytest.mark.parametrize("camera", ["chase", "top"])
def test_high_floor_renders_the_infinite_floor_with_its_haze(robot, monkeypatch, camera):
    # High draws the infinite floor as a finite plane on 100 x 100 cells, with a
    # zero-size plane beside it for MuJoCo's horizon haze, and leaves it out of the
    # shadow map (floors.prepare_floors). The reference is the infinite plane itself. Without
    # the haze, chase frames differ by up to 22 levels on 2 % of their pixels; seen
    # from above, the floor's per-vertex specular highlight differs by 7 levels at most
    # on this grid and by 19 on the preview's 10 x 10 cells (measured).
    def frames() -> np.ndarray:
        return _frames_on_a_circle(robot, 24, 6, quality="high", camera=camera)

    coarse = frames()
    monkeypatch.setattr(floors, "coarse_floors_keeping_haze", lambda model: frozenset())
    infinite = frames()
    diff = np.abs(coarse - infinite).max(axis=-1)
    assert diff.max() <= 10
    assert np.mean(diff > 3) <= (0.005 if camera == "chase" else 0.1)


def test_high_floor_left_out_of_the_shadow_map_changes_no_pixel(robot, monkeypatch):
    # The sun shines on the floor from above: the floor's own depth in the shadow map
    # shadows nothing. The robot stays within the map (1 m of the origin), its shadow
    # in view.
    def frames() -> list[np.ndarray]:
        renderer = FrameRenderer(robot.model, (320, 240), quality="high")
        out = []
        try:
            for k in range(3):
                t = 0.4 * k
                robot.reset(x=0.3 * math.cos(t), y=0.3 * math.sin(t), heading=t + math.pi / 2)
                pa = robot.posture()
                pb = np.array([pa[0] + 0.5, pa[1] + 0.3, pa[2]])
                renderer.add_trace_points(pa, pb)
                out.append(renderer.render(t, robot.data, pa, pb).copy())
        finally:
            renderer.close()
        return out

    left_out = frames()
    monkeypatch.setattr(floors, "_casts_onto_floor_only", lambda scene, geom: False)
    for got, expected in zip(left_out, frames(), strict=True):
        assert np.array_equal(got, expected)


def test_coarse_floors_leave_planes_they_cannot_line_up_infinite():
    # Only an infinite plane with no texture, or a uniform 2D texture repeated alike
    # along x and y, is made finite; its half-size covers MuJoCo's grid (1.05 zfar plus
    # a texture period, 2 / texrepeat m) and, textured, is an odd number of half-periods.
    xml = """
    <mujoco>
      <statistic extent="1"/>
      <visual><map zfar="50"/></visual>
      <asset>
        <texture name="c" type="2d" builtin="checker" width="8" height="8"/>
        <material name="uniform2" texture="c" texuniform="true" texrepeat="2 2"/>
        <material name="stretched" texture="c" texuniform="false"/>
        <material name="uneven" texture="c" texuniform="true" texrepeat="1 2"/>
        <material name="plain" rgba="1 0 0 1"/>
      </asset>
      <worldbody>
        <geom name="uniform2" type="plane" size="0 0 1" material="uniform2"/>
        <geom name="stretched" type="plane" size="0 0 1" material="stretched"/>
        <geom name="uneven" type="plane" size="0 0 1" material="uneven"/>
        <geom name="plain" type="plane" size="0 0 1" material="plain"/>
        <geom name="bare" type="plane" size="0 0 1"/>
        <geom name="finite" type="plane" size="3 4 1" material="uniform2"/>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    floors.coarse_floors(model)

    def size(name):
        return model.geom_size[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)]

    # 52.5 + 1 = 53.5 m, already 107 half-periods of 0.5 m: an odd number.
    np.testing.assert_allclose(size("uniform2"), [53.5, 53.5, 5.35])
    for name in ("stretched", "uneven"):
        np.testing.assert_array_equal(size(name), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(size("finite"), [3.0, 4.0, 1.0])
    # Untextured: no alignment needed, just MuJoCo's extent (plain's texrepeat is 1 1).
    np.testing.assert_allclose(size("plain")[:2], [54.5, 54.5])
    np.testing.assert_allclose(size("bare")[:2], [52.5 + 2.1 * 50 / 198] * 2)
    # A spotlight's pool is lit per vertex: its floor needs MuJoCo's fine grid.
    spot = mujoco.MjModel.from_xml_string(
        xml.replace("<worldbody>", '<worldbody><light type="spot" pos="0 0 3"/>')
    )
    sizes = spot.geom_size.copy()
    floors.coarse_floors(spot)
    np.testing.assert_array_equal(spot.geom_size, sizes)


class _FakeWriter:
    """A writer for _FrameFeed without ffmpeg: counts frames, fails as told."""

    def __init__(self, fail_at=None, close_error=None, on_frame=None):
        self.frames, self.closed = 0, False
        self.fail_at, self.close_error, self.on_frame = fail_at, close_error, on_frame

    def add_image(self, frame):
        if self.on_frame is not None:
            self.on_frame()
        if self.frames == self.fail_at:
            raise BrokenPipeError("ffmpeg exited")
        self.frames += 1

    def close(self):
        self.closed = True
        if self.close_error is not None:
            raise self.close_error


def _within(seconds, job):
    """Runs job() on a thread; returns the exception it raised (or None); fails if it
    blocks."""
    raised = []

    def run():
        try:
            job()
        except BaseException as exc:  # noqa: BLE001 - what the job raised is the result
            raised.append(exc)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout=seconds)
    assert not worker.is_alive(), "blocked"
    return raised[0] if raised else None


@pytest.mark.parametrize("close_error", [RuntimeError("ffmpeg status 1"), SystemExit(1)])
def test_feed_never_blocks_its_caller_after_an_error(close_error):
    # The writer breaks at the second frame and then fails as it closes, even with an
    # exception that is not an Exception: with a queue of two frames, the caller's next
    # frames, close() and abort() must all return, the first error raised to it.
    frame = np.zeros((4, 4, 3), np.uint8)
    # Slower than the caller: the queue is full, the caller waiting on it, when it breaks.
    writer = _FakeWriter(fail_at=1, close_error=close_error, on_frame=lambda: time.sleep(0.05))
    feed = encoder.FrameFeed(lambda: writer, frame_bytes=2**30)

    def feed_frames():
        for _ in range(20):
            feed.add(frame)

    assert isinstance(_within(30.0, feed_frames), BrokenPipeError)
    assert isinstance(_within(30.0, feed.close), BrokenPipeError)
    assert _within(30.0, feed.abort) is None
    assert writer.closed and not feed._thread.is_alive()


def test_recorder_dropped_after_an_encoder_error_is_collected(tmp_path, robot, monkeypatch):
    # After the feed fails, the caller catches the error and drops the recorder (as a
    # program that gives up on its video): the recorder must still be collected, and its
    # __del__ end the feed's thread and delete the partial file. The error the caller
    # got must not tie the recorder to the thread that holds the original.
    open_writer = encoder.open_video_writer

    def breaking_writer(*args):
        writer = open_writer(*args)
        writer.add_image = lambda frame: (_ for _ in ()).throw(BrokenPipeError("ffmpeg exited"))
        return writer

    monkeypatch.setattr(encoder, "open_video_writer", breaking_writer)
    rec = _recorder(tmp_path / "broken.mp4", fps=30.0, size=(160, 120), duration=1.0)
    with pytest.raises(BrokenPipeError):
        _drive(rec, robot, 1.0)
    watch = _watch(rec)
    del rec  # the last reference
    _assert_collected(watch, tmp_path)


# mujoco's Renderer, finalized by the same garbage collection on the feed's thread,
# reports that its GL context (current on this thread) cannot be made current there:
# expected, ignored.
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_recorder_collected_on_the_feeds_own_thread_ends_it(tmp_path, robot, monkeypatch):
    # A recorder in a reference cycle is freed by whichever thread runs the collector,
    # possibly the feed's own: its __del__ then cannot join that thread. It must still
    # end it and delete the partial file.
    open_writer = encoder.open_video_writer
    armed = threading.Event()

    def collecting_writer(*args):
        writer = open_writer(*args)
        add_image = writer.add_image

        def add_and_collect(frame):
            add_image(frame)
            if armed.is_set():
                armed.clear()
                gc.collect()  # on the feed's thread

        writer.add_image = add_and_collect
        return writer

    monkeypatch.setattr(encoder, "open_video_writer", collecting_writer)
    rec = _recorder(tmp_path / "cycle.mp4", fps=30.0, size=(160, 120), duration=2.0)
    rec.cycle = rec
    plant = SimpleNamespace(robot=robot)
    for k in range(31):  # 0.3 s: several frames, none of them the last
        t = round(k * _UPDATE_DT, 9)
        robot.reset(x=0.5 * t, y=0.0, heading=0.0, speed=0.5)
        rec.on_update(t, plant, np.array([0.5 * t + _B_OFFSET[0], _B_OFFSET[1], 0.2]))
    feed, ran_on = rec._writer, []
    original_del = video.VideoRecorder.__del__
    monkeypatch.setattr(
        video.VideoRecorder,
        "__del__",
        lambda self: (ran_on.append(threading.current_thread().name), original_del(self)),
    )
    gc.disable()  # only the feed's thread collects the cycle
    try:
        del rec
        armed.set()
        feed.add(np.zeros((120, 160, 3), np.uint8))  # its next frame collects
        feed._thread.join(timeout=30.0)
    finally:
        gc.enable()
    assert ran_on == ["twr-video-feed"]
    assert not feed._thread.is_alive()
    assert list(tmp_path.iterdir()) == []


# -- what a viewer sees: A against the floor (tests/test_viz_look.py: A orange, the ghost) ------


def _frame_and_ids(robot, posture_b, *, camera="chase", show_ghost=True):
    """Returns (the RGB frame, the geom id of each pixel of the same scene: -1 for
    decor) of FrameRenderer at 320x240, A at rest at the origin heading +x."""
    robot.reset(x=0.0, y=0.0, heading=0.0)
    pa = robot.posture()
    try:
        frames = FrameRenderer(
            robot.model, (320, 240), camera=camera, show_ghost=show_ghost, show_traces=False
        )
    except RenderError as exc:
        pytest.fail(f"no OpenGL backend (MUJOCO_GL=egl needs Mesa's EGL): {exc}")
    try:
        rgb = frames.render(0.0, robot.data, pa, np.asarray(posture_b, dtype=float))
        r = frames._renderer  # the scene just rendered, drawn again as geom ids
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
    finally:
        frames.close()
    # (object id, object type) per pixel: -1 for the sky and for decor geoms, which
    # have no id; the floor is geom 0, of a type MuJoCo's segmentation leaves at 0.
    ids = np.where(seg[:, :, 1] >= 0, seg[:, :, 0], -1)
    return rgb.astype(float), ids


def test_robot_a_stands_out_from_the_floor_in_a_chase_frame(robot):
    # TWR-B ahead and to the left: in the frame, nothing of it in front of A.
    rgb, ids = _frame_and_ids(robot, (1.5, 1.2, 0.0))
    body = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "chassis_visual")
    floor = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    a_mask = ids == body
    assert a_mask.sum() > 300, "the chase camera frames A's body"
    rows, cols = np.nonzero(a_mask)
    r0, r1, c0, c1 = rows.min() - 20, rows.max() + 20, cols.min() - 20, cols.max() + 20
    around = np.zeros_like(a_mask)
    around[max(0, r0) : r1, max(0, c0) : c1] = True
    floor_mask = around & (ids == floor)
    assert floor_mask.sum() > 500
    a_rgb = np.median(rgb[a_mask], axis=0)
    floor_rgb = np.median(rgb[floor_mask], axis=0)
    # A's shaded orange against the floor's blue-grey checker: about 190 levels apart
    # (RGB distance, 0-255). The blue body A had before (material "body", 0.25 0.45 0.75)
    # comes within 90 of the floor; 120 sits between and tolerates the shading of either.
    assert np.linalg.norm(a_rgb - floor_rgb) > 120, (a_rgb, floor_rgb)
    assert a_rgb[0] > a_rgb[2] + 80, f"A is orange, red over blue: {a_rgb}"


def test_stills_are_the_frames_of_their_time_from_each_camera(tmp_path):
    # A run's state at 1.0 s from two cameras: each PNG is that frame as FrameRenderer
    # renders it after the same updates (the same pixels: the same scene and camera
    # path), and the two cameras show different views.
    from PIL import Image

    from twr import config as sc
    from twr.sim.run import simulate

    scenario = sc.resolve("paper-2").replace(duration=1.5)
    paths = {"chase": tmp_path / "chase.png", "top": tmp_path / "top.png"}
    stills = video.StillRecorder(paths, at=1.0, size=(320, 240), quality="preview")
    reference, renderers = {}, {}

    def alongside(t, plant, posture_b):
        stills.on_update(t, plant, posture_b)
        robot = plant.robot
        pa, pb = np.asarray(robot.posture(), float), np.asarray(posture_b, float)
        if not renderers:
            renderers.update({c: FrameRenderer(robot.model, (320, 240), camera=c)
                              for c in paths})  # fmt: skip
        for c, r in renderers.items():
            r.add_trace_points(pa, pb)
            r.follow(t, pa, pb)
            if t >= 1.0 - 1e-9 and c not in reference:
                lines = overlay.overlay_lines(t, pa, pb, robot.pitch())
                reference[c] = r.render(t, robot.data, pa, pb, lines)

    try:
        simulate(scenario, on_update=alongside)
    finally:
        stills.close()
        for r in renderers.values():
            r.close()
    assert stills.written == list(paths.values())
    images = {c: np.asarray(Image.open(p).convert("RGB")) for c, p in paths.items()}
    for camera, image in images.items():
        assert image.shape == (240, 320, 3)
        np.testing.assert_array_equal(image, reference[camera])
    assert np.mean(np.abs(images["chase"].astype(int) - images["top"].astype(int))) > 10
    with pytest.raises(ConfigError, match="camera"):
        video.StillRecorder({"front": tmp_path / "x.png"}, at=1.0)
