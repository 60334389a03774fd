"""The video encoder: frames streamed to ffmpeg (h264, yuv420p) from a thread of its own.

:func:`open_video_writer` starts ffmpeg through :class:`mediapy.VideoWriter`;
:class:`FrameFeed` hands it frames from a thread of its own, so that rendering goes on
while ffmpeg encodes.
"""

from __future__ import annotations

import copy
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

_CRF = {"preview": 28, "high": 22}  # h264 constant rate factor: higher is smaller
_PRESET = {"preview": "veryfast", "high": "medium"}  # x264 speed / size trade-off


def open_video_writer(path: Path, size: tuple[int, int], fps: float, quality: str) -> Any:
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


_QUEUE_BYTES = 64 * 2**20  # frames waiting for the encoder, at most (64 MiB: 72 at 640x480)


class FrameFeed:
    """Feeds frames to ffmpeg from a thread of its own, so that rendering goes on meanwhile.

    The thread opens the writer (``open_writer()``: ffmpeg starts) and writes each frame
    in turn: a write waits whenever ffmpeg's input is full, which would otherwise stall
    the render loop. At most ``_QUEUE_BYTES`` of frames wait. An error of the thread (no
    ffmpeg, a broken pipe, ffmpeg failing as it ends) is raised by the next :meth:`add`
    or by :meth:`close`; the thread takes frames until the end marker whatever happens,
    so neither :meth:`add` nor :meth:`close` nor :meth:`abort` is left waiting on a full
    queue. Frames are not copied: the caller hands each one over and does not touch it
    again.

    Nothing the thread holds leads back to the recorder
    (:class:`twr.viz.video.VideoRecorder`): it opens the writer from plain values, drops
    ``open_writer`` once called, and the caller gets a copy of its error (the original's
    traceback would take the caller's frames). So a recorder dropped without ``finish``
    or ``abort`` is still collected, and its ``__del__`` ends this thread and deletes its
    partial file, after an error too.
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
