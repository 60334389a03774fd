"""The text overlay of a run: what it says (:func:`overlay_lines`) and its drawing in Pillow.

The videos burn the lines into each frame (:func:`draw_text`); the live viewer shows
the same lines drawn on a panel of their own (:func:`text_panel`), so both read alike,
in the same font and colours.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from twr.core.kinematics import wrap_angle
from twr.viz.palette import ROBOT_A_RGB, ROBOT_B_RGB, label_rgb

Line = tuple[str, tuple[int, int, int]]
"""One overlay line: its text and its 0-255 RGB colour."""

_TEXT_PX = 8  # font size at scale 1, pixels
_ROWS_PER_SCALE = 240  # frame rows per step of the text's scale
_MARGIN = 3  # the panel's distance from the frame's top-left corner, pixels per scale
_WHITE = (255, 255, 255)
_DARKEN = (2, 5)  # the panel behind the text: the pixels times 2 / 5 (60 % darker)


def text_scale(height: int) -> int:
    """Returns the overlay's scale on a frame ``height`` pixels high: its text is
    ``8 x scale`` pixels, 16 at 480 rows."""
    return max(1, height // _ROWS_PER_SCALE)


def panel_origin(scale: int) -> tuple[int, int]:
    """Returns the (row, column) of the overlay panel's top-left corner on a frame."""
    return _MARGIN * scale, _MARGIN * scale


def overlay_lines(t: float, pa: np.ndarray, pb: np.ndarray, pitch: float) -> list[Line]:
    """Returns the overlay's lines at simulated time ``t`` s for TWR-A at posture ``pa``
    (pitched ``pitch`` rad) and TWR-B at ``pb``: time, position error, heading error,
    pitch, and the legend in the robots' colours."""
    e_pos = float(np.hypot(pb[0] - pa[0], pb[1] - pa[1]))  # TWR-B minus TWR-A, eq. (6)
    e_psi_deg = math.degrees(wrap_angle(float(pb[2] - pa[2])))
    return [
        (f"t          {t:7.2f} s", _WHITE),
        (f"pos error  {e_pos:7.3f} m", _WHITE),
        (f"hdg error  {e_psi_deg:+7.1f} deg", _WHITE),
        (f"pitch      {math.degrees(pitch):+7.1f} deg", _WHITE),
        ("A  robot", label_rgb(ROBOT_A_RGB)),
        ("B  reference", label_rgb(ROBOT_B_RGB)),
    ]


@functools.lru_cache(maxsize=8)
def _font(scale: int) -> Any:
    """Returns DejaVu Sans Mono at ``_TEXT_PX * scale`` pixels: monospaced, so that the
    overlay's numbers line up, and shipped with matplotlib, so it is the same font (and
    the same pixels) wherever twr is installed."""
    import matplotlib
    from PIL import ImageFont

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
    return ImageFont.truetype(str(path), _TEXT_PX * scale)


@functools.lru_cache(maxsize=1024)
def _glyph(char: str, scale: int) -> np.ndarray:
    """Returns the coverage of one character in its cell of the monospaced font."""
    from PIL import Image, ImageDraw

    font = _font(scale)
    ascent, descent = font.getmetrics()
    cell = math.ceil(font.getlength("0"))  # every character's advance, rounded up
    image = Image.new("L", (cell, ascent + descent), 0)
    ImageDraw.Draw(image).text((0, 0), char, font=font, fill=255)
    glyph = np.asarray(image, dtype=np.float32) / 255.0
    glyph.setflags(write=False)
    return glyph


def text_mask(text: str, scale: int = 2) -> np.ndarray:
    """Returns the coverage of ``text`` drawn by Pillow, a float array in [0, 1].

    Every line of one ``scale`` has the same height (the font's ascent plus descent);
    each character takes one cell of the monospaced font (its advance, rounded up to
    whole pixels), so a line is its characters' cells side by side, each drawn once
    and kept: the overlay's numbers change every frame, its characters do not.
    """
    glyphs = [_glyph(char, scale) for char in text]
    if not glyphs:
        return np.zeros((_glyph(" ", scale).shape[0], 0), dtype=np.float32)
    return np.hstack(glyphs)


@functools.lru_cache(maxsize=1024)
def _text_layer(
    text: str, scale: int, color: tuple[int, int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Returns (256 - coverage, colour x coverage + 128) of a line, (h, w, 3) uint16 each:
    the line blended onto pixels p is (p (256 - a) + c a + 128) >> 8, in integers."""
    alpha = np.rint(text_mask(text, scale) * 256.0).astype(np.uint16)[:, :, None]
    keep = np.repeat(256 - alpha, 3, axis=2)
    ink = np.asarray(color, dtype=np.uint16) * alpha + 128
    keep.setflags(write=False)
    ink.setflags(write=False)
    return keep, ink


def _layers(lines: Sequence[Line], scale: int) -> list[tuple[np.ndarray, np.ndarray]]:
    # Cached: most lines (legend, labels) repeat from frame to frame.
    return [_text_layer(text, scale, tuple(color)) for text, color in lines]


def panel_size(lines: Sequence[Line], scale: int = 2) -> tuple[int, int]:
    """Returns the (height, width) in pixels of the panel that :func:`draw_text` darkens."""
    layers = _layers(lines, scale)
    if not layers:
        return 0, 0
    pad, spacing = 2 * scale, scale
    line_h = layers[0][0].shape[0]
    height = len(layers) * line_h + (len(layers) - 1) * spacing + 2 * pad
    return height, max(keep.shape[1] for keep, _ in layers) + 2 * pad


def draw_text(
    image: np.ndarray,
    lines: Sequence[Line],
    *,
    scale: int = 2,
    origin: tuple[int, int] = (6, 6),
) -> None:
    """Burns ``(text, rgb)`` lines into ``image`` in place, on a darkened panel whose
    top-left corner is at pixel ``origin`` (row, column)."""
    layers = _layers(lines, scale)
    if not layers:
        return
    pad, spacing = 2 * scale, scale
    line_h = layers[0][0].shape[0]
    panel_h, panel_w = panel_size(lines, scale)
    r0, c0 = origin
    r1, c1 = min(image.shape[0], r0 + panel_h), min(image.shape[1], c0 + panel_w)
    if r1 <= r0 or c1 <= c0:
        return
    panel = image[r0:r1, c0:c1]
    panel[:] = (panel.astype(np.uint16) * _DARKEN[0] // _DARKEN[1]).astype(np.uint8)
    for i, (keep, ink) in enumerate(layers):
        top = r0 + pad + i * (line_h + spacing)
        left = c0 + pad
        h = max(0, min(keep.shape[0], image.shape[0] - top))
        w = max(0, min(keep.shape[1], image.shape[1] - left))
        region = image[top : top + h, left : left + w]
        region[:] = (region * keep[:h, :w] + ink[:h, :w]) >> 8


def text_panel(
    lines: Sequence[Line], *, scale: int = 2, background: tuple[int, int, int] = (0, 0, 0)
) -> np.ndarray:
    """Returns the lines drawn as by :func:`draw_text` on a panel of their own, a
    (height, width, 3) uint8 image over ``background`` (the live viewer's overlay)."""
    height, width = panel_size(lines, scale)
    image = np.empty((height, width, 3), dtype=np.uint8)
    image[:] = background
    draw_text(image, lines, scale=scale, origin=(0, 0))
    return image
