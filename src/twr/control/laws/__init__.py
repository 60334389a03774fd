"""Trajectory tracking controllers (the outer loop), paper section III.

Each controller maps an observation of both robots
(:class:`twr.control.observation.Observation`: the time, the postures ``(x m, y m, psi
rad)`` of TWR-A and TWR-B, TWR-B's velocities in m/s and rad/s and its whole
trajectory) to a velocity command ``(v_a, w_a)`` for TWR-A, through one method,

    ``command(obs) -> (v_a, w_a)`` or ``(v_a, w_a, a_a)``,

``a_a`` the acceleration (m/s^2) the command ramps at, which a balancing plant leans
for. That method is the whole interface the simulation loop uses, so any object that
has it (and, optionally, ``reset()``) is a tracking controller. None of them knows
about MuJoCo; they run at the outer rate, and the plant limits their command. The
built-in laws return three values: the laws whose ``u_q`` follows the reference feed
its acceleration (or their plan's) forward, ``paper`` none.

The built-in laws, named in :data:`KINDS` and built by :func:`make_controller`:

=========== ===================================================================
kind        law
=========== ===================================================================
paper       u = u_q - K z at the fixed point of eq. (52) (:mod:`.lqr`)
feedforward the paper's K with u_q = (v_b, w_b) of the reference
scheduled   feedforward with K designed at (v_b, 0)
kanayama    Kanayama et al. (1990), the paper's ref. [1] (:mod:`.kanayama`)
preview     feedforward of the reference's coming speed (:mod:`.preview`)
lean        feedforward of the reference planned at the lean limit, its lean
            started ahead (:mod:`.lean`)
=========== ===================================================================

Their arithmetic is numba kernels on floats and float64 arrays (:mod:`.base`: the
bounds shared by all of them and the call); the classes
(:mod:`.controllers`, :mod:`.preview`, :mod:`.lean`) design and pack their parameters
and plan what the kernel takes from the reference.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from twr.control.laws.base import TrackingController, heading_gain_limit
from twr.control.laws.controllers import (
    FeedforwardController,
    KanayamaController,
    PaperController,
    ScheduledController,
)
from twr.control.laws.kanayama import KANAYAMA_GAINS
from twr.control.laws.lean import LeanController, LeanModel, lean_model
from twr.control.laws.lqr import (
    PAPER_DESIGN_POINT,
    PAPER_Q,
    PAPER_R,
    check_weights,
    lqr_gain,
)
from twr.control.laws.preview import PreviewController
from twr.core.errors import ConfigError

__all__ = [
    "KANAYAMA_GAINS",
    "KINDS",
    "LeanModel",
    "PAPER_DESIGN_POINT",
    "PAPER_Q",
    "PAPER_R",
    "TrackingController",
    "check_weights",
    "heading_gain_limit",
    "lean_model",
    "lqr_gain",
    "make_controller",
]

_CLASSES = {
    "paper": PaperController,
    "feedforward": FeedforwardController,
    "scheduled": ScheduledController,
    "kanayama": KanayamaController,
    "preview": PreviewController,
    "lean": LeanController,
}

KINDS = tuple(_CLASSES)
"""Names of the tracking controllers."""


def make_controller(
    kind: str,
    *,
    Q: Sequence[float] = PAPER_Q,  # noqa: N803
    R: Sequence[float] = PAPER_R,  # noqa: N803
    gains: Sequence[float] = KANAYAMA_GAINS,
    braking_accel: float = math.inf,
    heading_gain_max: float = math.inf,
    window: float = 0.0,
    speed_delay: float = 0.0,
    yaw_delay: float = 0.0,
    accel: float = math.inf,
    lean: LeanModel | None = None,
) -> TrackingController:
    """Returns the tracking controller named ``kind`` (one of :data:`KINDS`).

    ``Q`` and ``R`` are the LQR laws' weights (checked whatever the kind), ``gains``
    Kanayama's; ``braking_accel`` (m/s^2) and ``heading_gain_max`` (1/s) are the bounds
    of :class:`TrackingController`; ``window``, ``speed_delay`` and ``yaw_delay`` (s)
    are :class:`~twr.control.laws.preview.PreviewController`'s own, ``accel`` (m/s^2)
    and ``lean`` :class:`~twr.control.laws.lean.LeanController`'s; other kinds ignore them.
    """
    if kind not in _CLASSES:
        raise ConfigError("controller.kind", f"unknown {kind!r}; allowed: {', '.join(KINDS)}")
    bounds = {"braking_accel": braking_accel, "heading_gain_max": heading_gain_max}
    if kind == "kanayama":
        # Q and R still validated: a bad value given is an error whatever the kind.
        check_weights(Q, R)
        return KanayamaController(gains=gains, **bounds)
    if kind == "preview":
        return PreviewController(
            Q=Q, R=R, window=window, speed_delay=speed_delay, yaw_delay=yaw_delay, **bounds
        )
    if kind == "lean":
        return LeanController(Q=Q, R=R, accel=accel, lean=lean, **bounds)
    return _CLASSES[kind](Q=Q, R=R, **bounds)
