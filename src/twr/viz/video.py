"""Videos and stills of a run, from the frames of :class:`twr.viz.render.FrameRenderer`.

A :class:`VideoRecorder` is handed to :func:`twr.sim.loop.simulate` as ``on_update``.
It renders a frame each time the *simulated* time crosses the next frame time
``k / fps`` (the first at t = 0) and streams the frames to ffmpeg (h264, yuv420p)
through :class:`mediapy.VideoWriter`, from a thread of its own. The video goes to a
temporary file beside the target that only :meth:`VideoRecorder.finish` renames into
place. A :class:`StillRecorder` saves the frame of one time as PNGs.
"""

from __future__ import annotations

import copy
import functools
import math
import os
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from twr.core.errors import ConfigError
from twr.core.io import progress_bar
from twr.viz.render import (
    FrameRenderer,
    _check_size,
    check_camera,
    check_frame_size,
    check_quality,
    overlay_lines,
    robot_of,
)

_CRF = {"preview": 28, "high": 22}  # h264 constant rate factor: higher is smaller
_PRESET = {"preview": "veryfast", "high": "medium"}  # x264 speed / size trade-off


def _open_video_writer(path: Path, size: tuple[int, int], fps: float, quality: str) -> Any:
    """Starts ffmpeg writing h264 (yuv420p) to ``path``; returns the open mediapy writer."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    width, height = size
    writer = mediapy.VideoWriter(
        path,
        (height, width),
        codec="h264",
        fps=fps,
        crf=_CRF[quality],
        encoded_format="yuv420p",
        # One encoder thread: x264's default (1.5 per core) competes with llvmpipe,
        # which renders on every core.
        ffmpeg_args=[
            *("-preset", _PRESET[quality], "-threads", "1"),
            *("-movflags", "+faststart"),
        ],
    )
    writer.__enter__()
    return writer


# -- the encoder feed -------------------------------------------------------------------------

_QUEUE_BYTES = 64 * 2**20  # frames waiting for the encoder, at most (64 MiB: 72 at 640x480)


class _FrameFeed:
    """Feeds frames to ffmpeg from a thread of its own, so that rendering goes on meanwhile.

    The thread opens the writer (``open_writer()``: ffmpeg starts) and writes each frame
    in turn: a write waits whenever ffmpeg's input is full, which would otherwise stall
    the render loop. At most ``_QUEUE_BYTES`` of
    frames wait. An error of the thread (no ffmpeg, a broken pipe, ffmpeg failing as
    it ends) is raised by the next :meth:`add` or by :meth:`close`; the thread takes
    frames until the end marker whatever happens, so neither :meth:`add` nor
    :meth:`close` nor :meth:`abort` is left waiting on a full queue. Frames are not
    copied: the caller hands each one over and does not touch it again.

    Nothing the thread holds leads back to the :class:`VideoRecorder`: it opens the writer
    from plain values, drops ``open_writer`` once called, and the caller gets a copy of
    its error (the original's traceback would take the caller's frames). So a recorder
    dropped without ``finish`` or ``abort`` is still collected, and its ``__del__`` ends
    this thread and deletes its partial file, after an error too.
    """

    _END = None

    def __init__(self, open_writer: Callable[[], Any], frame_bytes: int) -> None:
        self._queue: queue.Queue = queue.Queue(maxsize=max(2, _QUEUE_BYTES // frame_bytes))
        self._error: BaseException | None = None
        self._discard = False
        self._stop = False  # set by abort() on this thread itself: nobody waits on it then
        self._opener = [open_writer]  # taken by the thread
        self._thread = threading.Thread(target=self._run, name="twr-video-feed", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        writer = None
        ended = False
        try:
            writer = self._opener.pop()()
            while True:
                if self._stop:
                    ended = True
                    break
                frame = self._queue.get()
                if frame is self._END:
                    ended = True
                    break
                if not self._discard:
                    writer.add_image(frame)
            finishing, writer = writer, None
            finishing.close()  # ffmpeg finishes the file; it may fail here too
        except BaseException as exc:  # kept for the caller
            self._error = exc
        finally:
            if writer is not None:  # stopped by an error: end ffmpeg, report the first error
                try:
                    writer.close()
                except BaseException:  # anything: the drain below must run
                    pass
        if not ended:  # never leave add(), close() or abort() waiting on a full queue
            while self._queue.get() is not self._END:
                pass

    def _raise_error(self) -> None:
        """Raises a copy of the thread's error, caused by it. The error itself is never
        raised here: raising it would hang the caller's frames (and so the recorder) on
        its traceback, which the thread holds while it drains."""
        error = self._error
        try:
            fresh = copy.copy(error)
        except Exception:
            fresh = None
        if type(fresh) is not type(error):
            fresh = RuntimeError(f"video encoder failed: {error!r}")
        raise fresh.with_traceback(None) from error

    def add(self, frame: np.ndarray) -> None:
        """Queues a frame; raises the feed's error, if it stopped on one."""
        if self._error is not None:
            self._raise_error()
        self._queue.put(frame)

    def close(self) -> None:
        """Waits for every queued frame to be encoded and ffmpeg to end; raises the feed's
        error, if any."""
        self._queue.put(self._END)
        self._thread.join()
        if self._error is not None:
            self._raise_error()

    def abort(self) -> None:
        """Drops the frames still queued and ends ffmpeg; errors are not raised."""
        self._discard = True
        if threading.current_thread() is self._thread:  # a recorder collected here
            self._stop = True  # the thread ends at its next frame; it cannot join itself
        elif self._thread.is_alive():
            self._queue.put(self._END)
            self._thread.join()


# -- the recorder -----------------------------------------------------------------------------


class VideoRecorder:
    """Renders a run to an MP4, one frame per ``1 / fps`` s of simulated time.

    Parameters
    ----------
    path : str or Path
        Target ``.mp4`` file. Written only by :meth:`finish` (an atomic rename of a
        temporary file beside it); :meth:`abort` deletes the temporary file.
    fps : float
        Frames per second of simulated time (and of playback), > 0.
    size : (int, int)
        Frame (width, height), pixels, positive and even.
    quality : str
        ``"preview"`` (fast: no shadows, reflections, multisampling or haze; crf 28) or
        ``"high"`` (the model's visual defaults; crf 22).
    duration : float, optional
        Simulated duration of the run, s: frames ``k`` with ``k / fps < duration``
        are written (so a 1 s run at 30 fps gives 30 frames) and the progress shows
        frames done / expected. Without it every crossed frame time is written.
    show_ghost, show_traces : bool
        Draw TWR-B's translucent ghost; draw both robots' paths.
    camera : str
        One of :data:`CAMERAS` or the name of a camera of the model (see
        :class:`FrameRenderer`).
    progress : bool
        Show a progress bar (frames done / expected) on stderr when it is a terminal.

    Notes
    -----
    ``on_update(t, plant, posture_b)`` reads ``plant.robot`` (a :class:`twr.model.robot.Robot`:
    ``model``, ``data``, ``posture()``, ``pitch()``). A plant without ``robot`` but
    with ``posture()`` (the kinematic plant) is drawn by posing a private robot.
    ``finish(result)`` needs nothing from ``result``.

    Raises
    ------
    ConfigError
        Bad fps, size or quality.
    RenderError
        No headless OpenGL backend (raised at construction, before a run is spent).
    """

    def __init__(
        self,
        path: str | Path,
        fps: float = 30.0,
        size: tuple[int, int] = (640, 480),
        quality: str = "preview",
        duration: float | None = None,
        *,
        show_ghost: bool = True,
        show_traces: bool = True,
        camera: str = "chase",
        progress: bool = True,
    ) -> None:
        if not (isinstance(fps, int | float) and math.isfinite(fps) and fps > 0):
            raise ConfigError("fps", f"must be a positive number, got {fps!r}")
        check_quality(quality)
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ConfigError("duration", f"must be positive and finite, got {duration!r}")
        self.path = Path(path)
        self.fps = float(fps)
        self.size = _check_size(size)
        self.quality = quality
        self.duration = duration
        self._options: dict[str, Any] = {
            "quality": quality,
            "camera": camera,
            "show_ghost": show_ghost,
            "show_traces": show_traces,
        }
        self.tmp_path = self.path.with_name(f".{self.path.name}.{os.getpid()}.part.mp4")
        self.expected_frames = (
            max(1, math.ceil(duration * self.fps - 1e-9)) if duration is not None else None
        )
        self.frames_written = 0
        self._next_frame = 0
        self._frames: FrameRenderer | None = None
        self._gl_thread: int | None = None  # the thread _frames' GL context is current on
        self._writer: Any = None
        self._shadow_robot: Any = None
        self._closed = False
        self._show_progress = progress
        self._bar: Any = None  # made at the first frame, on a terminal only
        check_frame_size(self.size)  # probes the GL backend: RenderError before a run

    # -- the callback ---------------------------------------------------------------------

    def on_update(self, t: float, plant: Any, posture_b: np.ndarray) -> None:
        """Records the state at simulated time ``t`` s; writes the frames due by then."""
        if self._closed:
            raise RuntimeError("VideoRecorder.on_update after finish() or abort()")
        robot = self._robot_of(plant)
        pa = np.asarray(robot.posture(), dtype=float)
        pb = np.asarray(posture_b, dtype=float)
        if self._frames is None:
            self._frames = FrameRenderer(robot.model, self.size, **self._options)
            self._gl_thread = threading.get_ident()
        self._frames.add_trace_points(pa, pb)
        due = 0
        while self._due(self._next_frame + due, t):
            due += 1
        if due == 0:
            return
        frame = self._frames.render(t, robot.data, pa, pb, overlay_lines(t, pa, pb, robot.pitch()))
        if self._writer is None:
            # Imported here, not on the feed's thread: mediapy imports matplotlib.pyplot,
            # and a matplotlib half imported there breaks the caller's own use of it
            # (twr.viz.plots after a short run).
            import imageio_ffmpeg  # noqa: F401
            import mediapy  # noqa: F401

            # The feed gets plain values, never this recorder: a thread of its own must
            # not keep it alive (nor drop it last, running __del__ there).
            opener = functools.partial(
                _open_video_writer, self.tmp_path, self.size, self.fps, self.quality
            )
            self._writer = _FrameFeed(opener, frame.nbytes)
        for _ in range(due):  # an update coarser than the frame rate repeats the frame
            self._writer.add(frame)
            self.frames_written += 1
        if self._bar is None and self._show_progress:
            self._bar = progress_bar(self.expected_frames, "rendering video", "frame")
            self._show_progress = self._bar is not None
        if self._bar is not None:
            self._bar.update(self.frames_written - self._bar.n)
        self._next_frame += due

    def _due(self, k: int, t: float) -> bool:
        if self.expected_frames is not None and k >= self.expected_frames:
            return False
        return t >= k / self.fps - 1e-9  # t is on a rounded grid: tolerate its last bit

    def _robot_of(self, plant: Any) -> Any:
        robot, self._shadow_robot = robot_of(plant, self._shadow_robot)
        return robot

    # -- ending -------------------------------------------------------------------------------

    def finish(self, result: Any = None) -> Path:
        """Closes the video and moves it to :attr:`path`; returns that path.

        ``result`` (the run's result) is accepted for the CLI and not needed.
        """
        del result
        if self._closed:
            raise RuntimeError("VideoRecorder.finish after finish() or abort()")
        if self._writer is None:
            self.abort()
            raise RuntimeError("no frame was rendered: on_update was never called")
        try:
            self._writer.close()
            self._writer = None
            os.replace(self.tmp_path, self.path)
        except BaseException:
            self.abort()
            raise
        self._release()
        return self.path

    def abort(self) -> None:
        """Stops recording and deletes the partial video; the target is left untouched."""
        if self._writer is not None:
            self._writer.abort()  # a broken ffmpeg pipe too: the file is deleted anyway
            self._writer = None
        self.tmp_path.unlink(missing_ok=True)
        self._release()

    def _release(self) -> None:
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._frames is not None:
            # Collected by the garbage collector on another thread, the GL context cannot be made
            # current there; mujoco's Renderer says so as it is finalized (ignored).
            if threading.get_ident() == self._gl_thread:
                self._frames.close()
            self._frames = None

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, exc_type: Any, *_: Any) -> None:
        if not self._closed and exc_type is not None:
            self.abort()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.abort()


class StillRecorder:
    """Saves the frame of a run at simulated time ``at`` s as PNGs, one per camera.

    Handed to :func:`twr.sim.loop.simulate` as ``on_update``, like :class:`VideoRecorder`:
    the traces and the following cameras advance at every outer update, so a still
    shows what that time's video frame would. ``paths`` maps a camera of
    :data:`CAMERAS` to its PNG; each is written whole (:func:`twr.core.io.atomic_write`).
    """

    def __init__(
        self,
        paths: dict[str, str | Path],
        at: float,
        size: tuple[int, int] = (640, 480),
        quality: str = "high",
    ) -> None:
        for camera in paths:
            check_camera(camera)
        check_quality(quality)
        self.paths = {camera: Path(path) for camera, path in paths.items()}
        self.at, self.size, self.quality = float(at), _check_size(size), quality
        self.written: list[Path] = []
        self._frames: dict[str, FrameRenderer] = {}
        self._shadow: Any = None

    def on_update(self, t: float, plant: Any, posture_b: np.ndarray) -> None:
        """Advances the traces and cameras to ``t`` s; saves the stills at the first
        update at or after :attr:`at`."""
        if self.written:
            return
        robot, self._shadow = robot_of(plant, self._shadow)
        pa = np.asarray(robot.posture(), dtype=float)
        pb = np.asarray(posture_b, dtype=float)
        if not self._frames:
            self._frames = {
                camera: FrameRenderer(robot.model, self.size, quality=self.quality, camera=camera)
                for camera in self.paths
            }
        for frames in self._frames.values():
            frames.add_trace_points(pa, pb)
            frames.follow(t, pa, pb)
        if t < self.at - 1e-9:  # t is on a rounded grid: tolerate its last bit
            return
        from PIL import Image

        from twr.core.io import atomic_write

        lines = overlay_lines(t, pa, pb, robot.pitch())
        for camera, frames in self._frames.items():
            image = Image.fromarray(frames.render(t, robot.data, pa, pb, lines))
            atomic_write(self.paths[camera], lambda f, im=image: im.save(f, format="PNG"))
            self.written.append(self.paths[camera])
        self.close()

    def close(self) -> None:
        """Frees the GL contexts."""
        for frames in self._frames.values():
            frames.close()
        self._frames = {}
