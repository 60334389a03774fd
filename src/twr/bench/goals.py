"""``twr bench goals``: the tracking goals for references users give, on the balancing robot.

Every built-in scenario with every built-in law, each run once. "Heading after
converging" is the largest heading error once the position error first fell below
:data:`CONVERGED_M`; "max after 5 s" is the largest position error from t = 5 s on; the
bound is the least along-track error any robot held to the plant's acceleration limit
can keep on the scenario's largest speed step (``twr.experiments.media.preview_bound``).
"""

from __future__ import annotations

import functools
import warnings
from types import SimpleNamespace
from typing import Any

import numpy as np

from twr.bench import report
from twr.bench.registry import Log

CONVERGED_M = 0.05
"""Position error, m, below which a run counts as converged for its heading figure."""


@functools.cache  # each (scenario, law) runs once, for its row and for the last one
def _run(name: str, kind: str) -> Any:
    import twr

    return twr.simulate(twr.load_scenario(name).with_controller(kind=kind))


def position_error(log: dict[str, np.ndarray]) -> np.ndarray:
    """Returns |e_xy| of each row of a run's log, m."""
    return np.hypot(log["e_x"], log["e_y"])


def heading_after_converging(log: dict[str, np.ndarray]) -> float:
    """Returns the largest |heading error|, deg, from the first row with a position error
    below :data:`CONVERGED_M` on (from the start if it never gets there)."""
    first = int(np.argmax(position_error(log) < CONVERGED_M))
    return float(np.max(np.abs(np.degrees(log["e_psi"][first:]))))


def max_after(log: dict[str, np.ndarray], t: float) -> float:
    """Returns the largest position error from time ``t`` s on, m."""
    return float(np.max(position_error(log)[log["t"] >= t]))


def _bound(name: str) -> float:
    import twr
    from twr.experiments.media import preview_bound  # the tracking table's own bound

    scenario = twr.load_scenario(name)
    return preview_bound(scenario, twr.make_plant("mujoco", scenario).limits.accel_max)


def _rows(log: Log) -> list[tuple[str, str]]:
    import twr

    met = report.verdict
    rows = []

    parts, ok = [], True
    for name in ("reversal", "reversal-turn"):
        r = _run(name, "feedforward")
        rms, heading = r.metrics["rms_position_error_m"], heading_after_converging(r.log)
        ok &= rms <= 0.50 and heading <= 45.0
        parts.append(f"{name} {heading:.0f} deg, {rms:.3f} m")
    rows.append(
        (
            "reversal, feedforward: no turning round (<= 45 deg after converging), RMS <= 0.50 m",
            f"{'; '.join(parts)}: {met(ok)}",
        )
    )

    parts, ok = [], True
    for name in ("reversal", "reversal-turn"):
        m = _run(name, "preview").metrics
        rms, final = m["rms_position_error_m"], m["final_position_error_m"]
        ok &= rms <= 0.25 and final <= 0.02
        parts.append(f"{name} {rms:.3f} m, final {final:.4f} m")
    rows.append(
        ("reversal, preview: RMS <= 0.25 m, final <= 2 cm", f"{'; '.join(parts)}: {met(ok)}")
    )
    log("reversals done")

    pv, ff = _run("stop-go", "preview").metrics, _run("stop-go", "feedforward").metrics
    worst = pv["max_position_error_m"]
    rows.append(
        (
            "stop-and-go, preview: max <= 0.25 m",
            f"{worst:.3f} m (feedforward {ff['max_position_error_m']:.3f} m; bound "
            f"{_bound('stop-go'):.3f} m): {met(worst <= 0.25)}",
        )
    )

    pv, ff = _run("speed-steps", "preview"), _run("speed-steps", "feedforward")
    rms, late = pv.metrics["rms_position_error_m"], max_after(pv.log, 5.0)
    rows.append(
        (
            "speed steps, preview: RMS <= 0.37 m, max after the first 5 s <= 0.25 m",
            f"RMS {rms:.3f} m, max after 5 s {late:.3f} m (feedforward "
            f"{max_after(ff.log, 5.0):.3f} m): {met(rms <= 0.37 and late <= 0.25)}",
        )
    )

    worst = _run("paper-1", "preview").metrics["max_position_error_m"]
    rows.append(
        ("paper-1, preview: max <= 3.5 mm", f"{1e3 * worst:.1f} mm: {met(worst <= 3.5e-3)}")
    )
    worst = _run("circle", "preview").metrics["max_position_error_m"]
    rows.append(
        (
            "steady circle 0.6 m/s, 1 rad/s, preview: max <= 6 mm",
            f"{1e3 * worst:.1f} mm: {met(worst <= 6e-3)}",
        )
    )
    r = _run("figure8", "feedforward")
    final = r.metrics["final_position_error_m"]
    rows.append(
        (
            "figure-eight, feedforward: steady offset <= 0.5 mm",
            f"{1e3 * final:.2f} mm final (max after 5 s {1e3 * max_after(r.log, 5.0):.1f} mm, "
            f"at the lobe switches): {met(final <= 5e-4)}",
        )
    )
    log("single runs done")

    fell, lost = [], []
    for name in twr.BUILTIN:
        for kind in twr.KINDS:
            m = _run(name, kind).metrics
            if m["fell"]:
                fell.append(f"{name} {kind}")
            if m["tracking_lost"]:
                lost.append(f"{name} {kind}")
        log(f"{name}: every law done")
    rows.append(
        (
            "no law falls or loses tracking on a feasible reference",
            f"falls: {', '.join(fell) or 'none'}; lost: {', '.join(lost) or 'none'}",
        )
    )
    return rows


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: one row per goal, measured and met or MISSED."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the infeasible references warn at every run
        try:
            rows = _rows(log)
        finally:
            _run.cache_clear()
    return (
        f"Heading after converging: once the position error first fell below "
        f"{100 * CONVERGED_M:g} cm.\n\n" + report.table(("goal", "measured"), rows)
    )
