"""``twr bench robustness``: paper-1 (feedforward) on a robot that is not the one the
controllers were designed on, and on slopes.

The balance and tracking laws are designed on the nominal model; the ``[mismatch]`` table
changes the simulated robot only, and ``[ground]`` tilts the floor. The slopes run with
the inner loop's integral action off (``balance.integral_weight = 0``, a proportional
LQR) and at the shipped weight, since the integral is what holds a slope.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from twr.bench import report
from twr.bench.registry import Log

MISMATCHES = (
    {"chassis_mass_scale": 0.8},
    {"chassis_mass_scale": 1.2},
    {"com_height_scale": 0.8},
    {"com_height_scale": 1.2},
    {"chassis_mass_scale": 1.2, "com_height_scale": 1.2},
    {"chassis_mass_scale": 0.8, "com_height_scale": 0.8},
    {"wheel_radius_scale": 0.9},
)
"""The simulated robots, as ``[mismatch]`` tables."""

SLOPE_DEG = 5.0
UPHILL_DEG = (0.0, 45.0, 90.0, 180.0)
"""Directions that climb, deg CCW from the world's +x (`ground.slope_direction_deg`)."""


def metrics(**tables: Any) -> dict:
    """Returns the metrics of paper-1 (feedforward) with the given scenario tables."""
    import twr

    scenario = twr.load_scenario("paper-1").with_controller(kind="feedforward")
    return twr.simulate(scenario.replace(**tables)).metrics


def _shipped_integral_weight() -> float:
    import twr

    return twr.load_scenario("paper-1").balance.integral_weight


def _outcome(m: dict, what: str) -> str:
    return f"fell at {m['fall_time_s']:.2f} s" if m["fell"] else what


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: the mismatch table and the slope table."""
    rows = []
    for mismatch in MISMATCHES:
        m = metrics(mismatch=mismatch)
        change = ", ".join(
            f"{k.removesuffix('_scale').replace('_', ' ')} x{v:g}" for k, v in mismatch.items()
        )
        rows.append(
            (
                change,
                _outcome(m, "no"),
                f"{m['final_position_error_m']:.4f} m",
                f"{m['max_position_error_m']:.4f} m",
                f"{m['max_pitch_deg']:.2f} deg",
            )
        )
        log(f"{change} done")
    weights = (0.0, _shipped_integral_weight())
    slope_rows = []
    for uphill in UPHILL_DEG:
        cells = []
        for weight in weights:
            m = metrics(
                ground={"slope_deg": SLOPE_DEG, "slope_direction_deg": uphill},
                balance={"integral_weight": weight},
            )
            cells.append(
                _outcome(
                    m, f"{m['final_position_error_m']:.4f} / {m['max_position_error_m']:.3f} m"
                )
            )
        slope_rows.append((f"{uphill:g} deg", *cells))
        log(f"slope uphill {uphill:g} deg done")
    return (
        "Simulated robot against the nominal one (fell, final and max position error, max "
        "pitch):\n\n"
        + report.table(("simulated robot", "fell", "final error", "max error", "max pitch"), rows)
        + f"\n\nA {SLOPE_DEG:g} deg slope, final / max position error:\n\n"
        + report.table(
            (
                "uphill direction",
                *(
                    f"integral_weight {w:g}"
                    + (" (proportional LQR)" if w == 0 else " (shipped LQI)")
                    for w in weights
                ),
            ),
            slope_rows,
        )
    )
