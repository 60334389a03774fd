"""``twr bench goals``: the tracking goals for references users give, on the balancing robot.

Every built-in scenario with every built-in law, each run once. "Heading after
converging" is the largest heading error once the position error first fell below
:data:`CONVERGED_M`; "max after 5 s" is the largest position error from t = 5 s on; the
bound is the least along-track error any robot held to the plant's acceleration limit
can keep on the scenario's largest speed step (:func:`twr.control.reach.speed_step_bound`).
"Best" is the best of every built-in law on that figure, named.

The goals of the reference kinds run the shipped examples of each kind (``sine-speed``,
``square``, ``rectangle``, ``figure8-csv``, with ``stop-go`` and ``speed-steps``), and
paper-1 on every shipped robot and on a low robot of the tests (:data:`LOW_ROBOT`, in a
checkout).
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from twr.bench import report
from twr.bench.registry import Log

CONVERGED_M = 0.05
"""Position error, m, below which a run counts as converged for its heading figure."""

LOW_ROBOT = Path(__file__).resolve().parents[3] / "tests" / "robots" / "lowcom.xml"
"""A robot whose centre of mass is 2.5 cm above its axle (a checkout's tests)."""


@functools.cache  # each (scenario, law, model) runs once, for its row and for the last one
def _run(name: str, kind: str, model: str | None = None) -> Any:
    import twr
    from twr.config import with_model

    scenario = twr.load_scenario(name).with_controller(kind=kind)
    return twr.simulate(with_model(scenario, model) if model else scenario)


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
    from twr.control.reach import speed_step_bound  # the tracking table's own bound

    scenario = twr.load_scenario(name)
    accel = twr.make_plant("mujoco", scenario).limits.accel_max
    return speed_step_bound(scenario.reference.build(), scenario.duration, accel)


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

    rows += _reference_rows(log)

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
            "no law falls, none but `paper` (forward only, as published) loses tracking",
            f"falls: {', '.join(fell) or 'none'}; lost: {', '.join(lost) or 'none'}: "
            + report.verdict(not fell and all(run.endswith(" paper") for run in lost)),
        )
    )
    return rows


def _best(name: str, figure: Any) -> tuple[float, str]:
    """Returns the best (least) ``figure(result)`` of every built-in law on ``name``."""
    import twr

    return min((figure(_run(name, kind)), kind) for kind in twr.KINDS)


def _max_error(result: Any) -> float:
    return float(result.metrics["max_position_error_m"])


def _reference_rows(log: Log) -> list[tuple[str, str]]:
    """Returns the rows of the goals of the reference kinds and the lean law."""
    met, rows = report.verdict, []
    ff = max_after(_run("sine-speed", "feedforward").log, 4.0)
    best, kind = _best("sine-speed", lambda r: max_after(r.log, 4.0))
    goal = "sine-speed (1 +- 0.5 m/s, 4 s period): feedforward max after 4 s <= 0.03 m, best"
    measured = f"feedforward {ff:.4f} m, best {best:.4f} m ({kind})"
    rows.append((f"{goal} <= 0.02 m", f"{measured}: {met(ff <= 0.03 and best <= 0.02)}"))

    worst, kind = _best("square", _max_error)
    rms = _run("square", kind).metrics["rms_position_error_m"]
    measured = f"{worst:.4f} m, RMS {rms:.4f} m ({kind})"
    ok = worst <= 0.03 and rms <= 0.01
    rows.append(
        ("square, turns on the spot: best max <= 0.03 m, RMS <= 0.01 m", f"{measured}: {met(ok)}")
    )

    for name, after, what in (("stop-go", 0.0, "max"), ("speed-steps", 5.0, "max after 5 s")):
        worst, kind = _best(name, lambda r, t=after: max_after(r.log, t))
        bound = _bound(name)
        measured = f"{worst:.3f} m ({kind}), {worst / bound:.2f} x the {bound:.3f} m bound"
        rows.append(
            (f"{name}: best {what} <= 1.5 x bound", f"{measured}: {met(worst <= 1.5 * bound)}")
        )

    for name, goal_m, what in (
        ("figure8-csv", 0.005, "CSV figure-eight at 1 m/s, 50 Hz"),
        ("rectangle", 0.01, "waypoint rectangle, 0.3 m corners, 0.8 m/s"),
    ):
        worst, kind = _best(name, _max_error)
        goal = f"{what} ({name}): best max <= {1e3 * goal_m:g} mm"
        rows.append((goal, f"{1e3 * worst:.1f} mm ({kind}): {met(worst <= goal_m)}"))
    log("reference kinds done")

    parts, ok = [], True
    models = ("twr", "mini") + ((str(LOW_ROBOT),) if LOW_ROBOT.exists() else ())
    for model in models:
        lean, ff = (_max_error(_run("paper-1", k, model)) for k in ("lean", "feedforward"))
        ok &= lean <= ff
        label = "low robot" if model == str(LOW_ROBOT) else model
        parts.append(f"{label} {1e3 * lean:.2f} mm (feedforward {1e3 * ff:.2f} mm)")
    goal = "paper-1: lean <= feedforward on every shipped robot and a low one"
    rows.append((goal, f"{'; '.join(parts)}: {met(ok)}"))

    rms = _run("reversal", "preview").metrics["rms_position_error_m"]
    worst = _max_error(_run("paper-1", "preview"))
    measured = f"{1e3 * worst:.1f} mm, {rms:.3f} m"
    goal = "kept: paper-1 preview <= 1 mm, reversal preview RMS <= 0.1 m"
    rows.append((goal, f"{measured}: {met(worst <= 1e-3 and rms <= 0.1)}"))
    log("robots done")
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
