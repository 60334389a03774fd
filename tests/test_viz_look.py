"""What a viewer sees of the two robots: TWR-A reads orange in every camera and quality,
TWR-B's ghost where B is apart from A, and its marker always.

Hue is HSV's, in degrees: red 0, orange 30, yellow 60, violet about 285. TWR-A's colour
(:data:`~twr.viz.palette.ROBOT_A_RGB`) has hue 23; light scales its channels alike, which
keeps the hue, until a face lit by both the sun and the headlight clips its red channel,
which moves it towards yellow, to 34. The band 15-45 deg holds every such shade and holds
only hues nearer orange than red (0) or yellow (60). A translucent violet over A's orange
moves its hue to 0-2 deg: red, out of the band.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from twr.model.robot import Robot
from twr.viz.frames import FrameRenderer
from twr.viz.gl import RenderError
from twr.viz.palette import ROBOT_B_RGB
from twr.viz.settings import QUALITIES

_ORANGE_DEG = (15.0, 45.0)  # the hue band of orange (module docstring)


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot()


def _hue_deg(rgb: np.ndarray) -> np.ndarray:
    """Returns the HSV hue of (..., 3) RGB values, degrees in [0, 360)."""
    r, g, b = np.moveaxis(rgb.astype(float), -1, 0)
    high, low = np.max(rgb, axis=-1), np.min(rgb, axis=-1)
    span = np.where(high > low, high - low, 1.0)
    hue = np.where(
        high == r,
        ((g - b) / span) % 6.0,
        np.where(high == g, (b - r) / span + 2, (r - g) / span + 4),
    )
    return 60.0 * hue


def _render(robot, posture_b, *, camera, quality="preview", show_ghost=True):
    """Returns (the frame, the mask of A's body where nothing opaque hides it) of TWR-A at
    rest at the origin heading +x, TWR-B at ``posture_b``, at 320x240.

    The mask is the scene's segmentation with the ghost's opaque marker drawn and its
    translucent body not: the pixels of A as one sees it, through the ghost if in front."""
    robot.reset(x=0.0, y=0.0, heading=0.0)
    pa, pb = robot.posture(), np.asarray(posture_b, dtype=float)
    try:
        frames = FrameRenderer(
            robot.model,
            (320, 240),
            quality=quality,
            camera=camera,
            show_ghost=show_ghost,
            show_traces=False,
        )
    except RenderError as exc:
        pytest.fail(f"no OpenGL backend (MUJOCO_GL=egl needs Mesa's EGL): {exc}")
    try:
        rgb = frames.render(0.0, robot.data, pa, pb).copy()
        r = frames._renderer  # the same scene and camera, drawn again as geom ids
        r.update_scene(robot.data, camera=frames._cam)
        frames.decor.ghost.draw_marker(r.scene, pb)
        r.enable_segmentation_rendering()
        seg = r.render()
        r.disable_segmentation_rendering()
    finally:
        frames.close()
    body = mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_GEOM, "chassis_visual")
    # (object id, object type) per pixel: -1 for the sky and for decor (the marker).
    mask = (seg[:, :, 1] >= 0) & (seg[:, :, 0] == body)
    return rgb, mask


@pytest.mark.parametrize("quality", QUALITIES)
@pytest.mark.parametrize("camera", ["chase", "top", "side"])
@pytest.mark.parametrize(
    "posture_b",
    [(0.0, 0.0, 0.0), (1.5, 1.2, 0.0)],
    ids=["B on A", "B apart"],  # the ghost over A, as while tracking; and away from it
)
def test_robot_a_reads_orange(robot, quality, camera, posture_b):
    rgb, mask = _render(robot, posture_b, camera=camera, quality=quality)
    assert mask.sum() > 100, "the camera frames A's body"
    hue = _hue_deg(rgb[mask])
    orange = (hue >= _ORANGE_DEG[0]) & (hue <= _ORANGE_DEG[1])
    # 95 %: the body's edges blend with the floor behind them (multisampled in high).
    assert orange.mean() > 0.95, (
        f"{orange.mean():.0%} of A's pixels orange, median hue {np.median(hue):.1f} deg, "
        f"median RGB {np.median(rgb[mask], axis=0)}"
    )


def test_the_ghost_shows_where_b_is_apart_and_its_marker_always(robot):
    # B 0.15 m to A's left, seen from behind: the ghost's part beside A tints the floor
    # there by 18 % of (violet - floor), tens of levels on a few hundred pixels. On A,
    # it changes A's pixels by nothing: its surface lies inside A's.
    apart = (0.0, 0.15, 0.0)
    plain, a_mask = _render(robot, apart, camera="chase", show_ghost=False)
    ghost, _ = _render(robot, apart, camera="chase")
    changed = np.abs(ghost.astype(int) - plain.astype(int)).max(axis=2) > 15
    assert (changed & ~a_mask).sum() > 200, "the ghost shows beside A"
    on, on_mask = _render(robot, (0.0, 0.0, 0.0), camera="chase")
    bare, _ = _render(robot, (0.0, 0.0, 0.0), camera="chase", show_ghost=False)
    assert np.abs(on[on_mask].astype(int) - bare[on_mask].astype(int)).max() <= 2
    # The marker is opaque violet above the ghost: within 90 levels (RGB distance) as
    # the scene's light shades it.
    marker = np.linalg.norm(on.astype(float) - 255 * np.asarray(ROBOT_B_RGB), axis=2) < 90
    assert marker.sum() > 20, "the ghost's marker is drawn"
