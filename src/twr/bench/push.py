"""``twr bench push``: the largest push paper-1 (feedforward) survives, by direction.

A push of :data:`PUSH_S` on the chassis centre of mass at :data:`PUSH_AT_S` (the last
straight leg), in the robot frame (0 deg from behind, 90 deg from the right), in a run
cut at :data:`DURATION_S`; the force is bisected between one the robot survives and one
it falls at until they are ``--resolution`` apart.
"""

from __future__ import annotations

from collections.abc import Callable
from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log

PUSH_AT_S = 10.0
PUSH_S = 0.1
DURATION_S = 14.0
MAX_FORCE_N = 400.0
"""The bisection's upper end, N: a push the robot cannot survive from any direction."""


def fell(force_n: float, direction_deg: float) -> bool:
    """Returns whether paper-1 (feedforward) falls under that push."""
    import twr

    push = {
        "force_n": force_n,
        "start_s": PUSH_AT_S,
        "duration_s": PUSH_S,
        "direction_deg": direction_deg,
    }
    scenario = twr.load_scenario("paper-1").with_controller(kind="feedforward")
    return twr.simulate(scenario.replace(duration=DURATION_S, push=[push])).fell


def bisect(falls: Callable[[float], bool], low: float, high: float, resolution: float):
    """Returns (survived, fell): forces ``resolution`` apart or less, ``falls`` false at the
    first and true at the second, found by bisecting [low, high].

    Raises
    ------
    ValueError
        If ``falls(low)`` or not ``falls(high)``: the interval holds no threshold.
    """
    if falls(low) or not falls(high):
        raise ValueError(
            f"no threshold in [{low:g}, {high:g}] N: it must survive at the "
            "low end and fall at the high end"
        )
    while high - low > resolution:
        mid = 0.5 * (low + high)
        low, high = (low, mid) if falls(mid) else (mid, high)
    return low, high


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per direction."""
    rows, width = [], 0.0
    for direction in o.directions:
        survived, falls_at = bisect(
            lambda f, d=direction: fell(f, d), 0.0, MAX_FORCE_N, o.resolution
        )
        width = falls_at - survived
        rows.append(
            (
                f"{direction:g} deg",
                f"{survived:.2f} N",
                f"{falls_at:.2f} N",
                f"{PUSH_S * survived:.1f} N s",
            )
        )
        log(f"{direction:g} deg: survives {survived:.2f} N")
    return (
        f"paper-1 with `feedforward`, {DURATION_S:g} s; a {PUSH_S:g} s push on the chassis "
        f"centre of mass at t = {PUSH_AT_S:g} s, robot frame (0 deg from behind, 90 deg from "
        f"the right), force bisected to {width:.2f} N.\n\n"
        + report.table(("direction", "survives", "falls at", "largest impulse"), rows)
    )
