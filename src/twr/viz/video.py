"""Videos and stills of a run, from the frames of :class:`twr.viz.frames.FrameRenderer`.

A :class:`VideoRecorder` is handed to :func:`twr.sim.run.simulate` as ``on_update``.
It renders a frame each time the *simulated* time crosses the next frame time
``k / fps`` (the first at t = 0) and streams the frames to ffmpeg
(:mod:`twr.viz.encoder`). The video goes to a temporary file beside the target that
only :meth:`VideoRecorder.finish` renames into place. A :class:`StillRecorder` saves the
frame of one time as PNGs.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twr.core.errors import ConfigError
from twr.core.io import progress_bar
from twr.viz import encoder
from twr.viz.camera import check_camera
from twr.viz.frames import FrameRenderer, robot_of
from twr.viz.overlay import overlay_lines
from twr.viz.settings import DEFAULT, VideoSettings, check_frame_size, check_quality, frame_count

if TYPE_CHECKING:
    from twr.model.robot import Robot
    from twr.sim.plant import Plant

# -- the recorder -----------------------------------------------------------------------------


class VideoRecorder:
    """Renders a run to an MP4, one frame per ``1 / fps`` s of simulated time.

    Parameters
    ----------
    path : str or Path
        Target ``.mp4`` file. Written only by :meth:`finish` (an atomic rename of a
        temporary file beside it); :meth:`abort` deletes the temporary file.
    settings : VideoSettings
        Frame rate, frame size, quality (``preview``: no shadows, reflections,
        multisampling or haze, crf 28; ``high``: the model's visual defaults, crf 22)
        and camera (:class:`twr.viz.settings.VideoSettings`).
    duration : float, optional
        Simulated duration of the run, s: frames ``k`` with ``k / fps < duration``
        are written (so a 1 s run at 30 fps gives 30 frames) and the progress shows
        frames done / expected. Without it every crossed frame time is written.
    show_ghost, show_traces : bool
        Draw TWR-B's translucent ghost; draw both robots' paths.
    progress : bool
        Show a progress bar (frames done / expected) on stderr when it is a terminal.

    Notes
    -----
    ``on_update(t, plant, posture_b)`` draws the plant's :attr:`~twr.sim.plant.Plant.robot`;
    a plant without one (the kinematic plant) is drawn by posing a private robot at its
    :meth:`~twr.sim.plant.Plant.posture` (:func:`twr.viz.frames.robot_of`).
    ``finish(result)`` needs nothing from ``result``.

    Raises
    ------
    ConfigError
        Bad duration, or a frame size OpenGL cannot render here.
    RenderError
        No headless OpenGL backend (raised at construction, before a run is spent).
    """

    def __init__(
        self,
        path: str | Path,
        settings: VideoSettings = DEFAULT,
        duration: float | None = None,
        *,
        show_ghost: bool = True,
        show_traces: bool = True,
        progress: bool = True,
    ) -> None:
        if duration is not None and not (math.isfinite(duration) and duration > 0):
            raise ConfigError("duration", f"must be positive and finite, got {duration!r}")
        self.path = Path(path)
        self.settings = settings
        self.duration = duration
        self._options: dict[str, Any] = {
            "quality": settings.quality,
            "camera": settings.camera,
            "show_ghost": show_ghost,
            "show_traces": show_traces,
        }
        self.tmp_path = self.path.with_name(f".{self.path.name}.{os.getpid()}.part.mp4")
        self.expected_frames = None if duration is None else frame_count(duration, settings.fps)
        self.frames_written = 0
        self._next_frame = 0
        self._frames: FrameRenderer | None = None
        self._gl_thread: int | None = None  # the thread _frames' GL context is current on
        self._writer: encoder.FrameFeed | None = None
        self._shadow_robot: Robot | None = None
        self._closed = False
        self._show_progress = progress
        self._bar: Any = None  # made at the first frame, on a terminal only
        check_frame_size(settings.size)  # probes the GL backend: RenderError before a run

    # -- the callback ---------------------------------------------------------------------

    def on_update(self, t: float, plant: Plant, posture_b: np.ndarray) -> None:
        """Records the state at simulated time ``t`` s; writes the frames due by then."""
        if self._closed:
            raise RuntimeError("VideoRecorder.on_update after finish() or abort()")
        robot = self._robot_of(plant)
        pa = np.asarray(robot.posture(), dtype=float)
        pb = np.asarray(posture_b, dtype=float)
        if self._frames is None:
            self._frames = FrameRenderer(robot.model, self.settings.size, **self._options)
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
            settings = self.settings
            opener = functools.partial(
                encoder.open_video_writer,
                self.tmp_path,
                settings.size,
                settings.fps,
                settings.quality,
            )
            self._writer = encoder.FrameFeed(opener, frame.nbytes)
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
        return t >= k / self.settings.fps - 1e-9  # t is on a rounded grid: tolerate its last bit

    def _robot_of(self, plant: Plant) -> Robot:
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

    Handed to :func:`twr.sim.run.simulate` as ``on_update``, like :class:`VideoRecorder`:
    the traces and the following cameras advance at every outer update, so a still
    shows what that time's video frame would. ``paths`` maps a camera of
    :data:`twr.viz.camera.CAMERAS` to its PNG; each is written whole
    (:func:`twr.core.io.atomic_write`).
    """

    def __init__(
        self,
        paths: dict[str, str | Path],
        at: float,
        size: tuple[int, int] = DEFAULT.size,
        quality: str = "high",
    ) -> None:
        for camera in paths:
            check_camera(camera)
        check_quality(quality)
        self.paths = {camera: Path(path) for camera, path in paths.items()}
        self.at, self.size, self.quality = float(at), check_frame_size(size), quality
        self.written: list[Path] = []
        self._frames: dict[str, FrameRenderer] = {}
        self._shadow: Robot | None = None

    def on_update(self, t: float, plant: Plant, posture_b: np.ndarray) -> None:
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
