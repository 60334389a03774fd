"""A video's settings and their checks: the one owner of the defaults and the ranges.

:class:`VideoSettings` holds a video's frame rate, frame size, quality and camera, with
the defaults of ``twr run --video``; :func:`video_settings` checks them against a run
(a frame is taken at an outer update, and the work is bounded) for the command line.

========== ============================== ==========================================
option     range                          why
========== ============================== ==========================================
fps        0 < fps <= the outer rate      a frame is taken at an outer update
size       even sides, 16 to 4096 pixels  yuv420p halves both sides; one h264
                                          macroblock to a DCI 4K side; and within
                                          the OpenGL framebuffer (:func:`check_frame_size`)
frames     at most :data:`MAX_FRAMES`     55 min of video at 30 fps
pixels     at most :data:`MAX_PIXELS`     that many frames of the default size
========== ============================== ==========================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from twr.core.errors import ConfigError
from twr.viz.camera import check_camera

QUALITIES = ("preview", "high")
"""Render qualities: ``preview`` turns shadows, reflections and multisampling off and
draws infinite floors on a coarse grid, without the horizon haze; ``high`` keeps the
model's visual defaults (shadows, reflections, 4x multisampling, haze), with infinite
floors drawn on a finer grid than MuJoCo's and a shadow map of the frame's larger side."""

SIDE_RANGE = (16, 4096)
"""The (least, largest) width or height of a frame, pixels."""

MAX_FRAMES = 100_000
"""The most frames a video may have."""


def check_quality(quality: str, field: str = "quality") -> str:
    """Returns ``quality`` if it is one of :data:`QUALITIES`; raises ConfigError otherwise."""
    if quality not in QUALITIES:
        raise ConfigError(field, f"must be one of {', '.join(QUALITIES)}, got {quality!r}")
    return quality


def check_fps(fps: float, field: str = "fps") -> float:
    """Returns ``fps`` as a float if it is a positive finite number; raises ConfigError."""
    if isinstance(fps, bool) or not (
        isinstance(fps, int | float) and math.isfinite(fps) and fps > 0
    ):
        raise ConfigError(field, f"must be a positive number of frames per second, got {fps!r}")
    return float(fps)


def check_size(size: Sequence[int], field: str = "size") -> tuple[int, int]:
    """Returns (width, height) if both sides are even and within :data:`SIDE_RANGE`;
    raises ConfigError naming ``field`` otherwise."""
    try:
        width, height = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be (width, height) in pixels, got {size!r}") from None
    low, high = SIDE_RANGE
    if not (low <= width <= high and low <= height <= high) or width % 2 or height % 2:
        raise ConfigError(
            field,
            f"width and height must be even, from {low} to {high} pixels, got {width}x{height}",
        )
    return width, height


def check_frame_size(size: Sequence[int], field: str = "size") -> tuple[int, int]:
    """Returns (width, height) if a frame of that size can be rendered and encoded here:
    :func:`check_size`, and each side within the off-screen framebuffer OpenGL allows.

    Raises
    ------
    ConfigError
        Naming ``field``, for a size out of range.
    twr.viz.gl.RenderError
        If no headless OpenGL backend works.
    """
    width, height = check_size(size, field)
    from twr.viz.gl import max_frame_side

    limit = max_frame_side()
    if width > limit or height > limit:
        raise ConfigError(
            field,
            f"{width}x{height} is larger than the offscreen framebuffer OpenGL allows here: "
            f"at most {limit} pixels a side (GL_MAX_RENDERBUFFER_SIZE; MuJoCo renders into "
            "a framebuffer of model.vis.global_.offwidth x offheight, set to the frame size)",
        )
    return width, height


def frame_count(duration: float, fps: float) -> int:
    """Returns the frames of a video of a ``duration`` s run: frames k with k / fps <
    duration, the first at t = 0."""
    return max(1, math.ceil(duration * fps - 1e-9))


@dataclasses.dataclass(frozen=True)
class VideoSettings:
    """A video's options, checked at construction (ConfigError naming the field).

    Attributes
    ----------
    fps : float
        Frames per second of simulated time (and of playback), > 0.
    size : (int, int)
        Frame (width, height), pixels: even, each within :data:`SIDE_RANGE`.
    quality : str
        One of :data:`QUALITIES`.
    camera : str
        One of :data:`twr.viz.camera.CAMERAS`.
    """

    fps: float = 30.0
    size: tuple[int, int] = (640, 480)
    quality: str = "preview"
    camera: str = "chase"

    def __post_init__(self) -> None:
        object.__setattr__(self, "fps", check_fps(self.fps))
        object.__setattr__(self, "size", check_size(self.size))
        check_quality(self.quality)
        check_camera(self.camera)


DEFAULT = VideoSettings()
"""The settings of ``twr run --video`` given no other video option."""

MAX_PIXELS = MAX_FRAMES * DEFAULT.size[0] * DEFAULT.size[1]
"""The most pixels a video may render and encode, all frames together: those of
:data:`MAX_FRAMES` frames of the default size."""


def video_settings(
    duration: float,
    outer_rate_hz: float,
    *,
    fps: float | None = None,
    size: Sequence[int] | None = None,
    quality: str | None = None,
    camera: str | None = None,
) -> VideoSettings:
    """Returns the settings of a video of a run, :data:`DEFAULT`'s where an option is None.

    The run lasts ``duration`` s and its outer loop updates at ``outer_rate_hz``. A frame
    is taken at an outer update, so ``fps`` is at most the outer rate; the video has at
    most :data:`MAX_FRAMES` frames and :data:`MAX_PIXELS` pixels; the frame fits the
    OpenGL framebuffer (:func:`check_frame_size`, which probes the GL backend).

    Raises
    ------
    ConfigError
        Naming the command line's option (``--fps``, ``--size``, ``--quality``,
        ``--camera``), with the estimate of the frames or pixels for a video too large.
    twr.viz.gl.RenderError
        If no headless OpenGL backend works.
    """
    given = {"fps": fps, "size": size, "quality": quality, "camera": camera}
    try:
        settings = dataclasses.replace(DEFAULT, **{k: v for k, v in given.items() if v is not None})
    except ConfigError as exc:
        raise ConfigError(f"--{exc.field}", str(exc).removeprefix(f"{exc.field}: ")) from None
    if settings.fps > outer_rate_hz:
        raise ConfigError(
            "--fps",
            f"{settings.fps:g} frames per second is more than the scenario's outer rate, "
            f"{outer_rate_hz:g} Hz (controller.rate_hz): a frame is taken at an outer update",
        )
    frames = frame_count(duration, settings.fps)
    if frames > MAX_FRAMES:
        raise ConfigError(
            "--fps",
            f"{frames:,} frames ({duration:g} s at {settings.fps:g} per second) is more than "
            f"a video's {MAX_FRAMES:,}: lower --fps or --duration",
        )
    width, height = settings.size
    pixels = frames * width * height
    if pixels > MAX_PIXELS:
        raise ConfigError(
            "--size",
            f"{frames:,} frames of {width}x{height} are {pixels / 1e9:.1f} gigapixels to render "
            f"and encode, more than a video's {MAX_PIXELS / 1e9:.1f} ({MAX_FRAMES:,} frames "
            f"of {DEFAULT.size[0]}x{DEFAULT.size[1]}): lower --size, --fps or --duration",
        )
    check_frame_size(settings.size, "--size")
    return settings
