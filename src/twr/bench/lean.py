"""``twr bench lean``: what the shaper's acceleration reference buys where the speed changes.

The stock command shaper slews the speed reference at the plant's lean-limited
acceleration and, with it, feeds the balance loop an acceleration reference, so that the
robot leans as the slew starts rather than once a speed error has built. Each case runs
on the balancing robot as shipped, and again with the acceleration reference off (the
shaper's ``ramp_time = inf``, its documented setting for none), everything else the same.
"""

from __future__ import annotations

import math
import warnings
from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log

CASES = (
    ("reversal-turn", "feedforward"),
    ("reversal", "feedforward"),
    ("speed-steps", "preview"),
    ("stop-go", "preview"),
)
"""(scenario, law) of the references with speed changes."""


def metrics(name: str, kind: str, acceleration_reference: bool) -> dict:
    """Returns the metrics of the case, with or without the shaper's acceleration reference."""
    import twr

    scenario = twr.load_scenario(name).with_controller(kind=kind)
    plant = twr.make_plant("mujoco", scenario)
    if not acceleration_reference:
        plant.shaper.ramp_time = math.inf
    return twr.simulate(scenario, plant=plant).metrics


def _cell(m: dict) -> str:
    if m["fell"]:
        return f"fell at {m['fall_time_s']:.2f} s"
    return (
        f"{m['rms_position_error_m']:.3f} / {m['max_position_error_m']:.3f} m, "
        f"{m['max_pitch_deg']:.1f} deg"
    )


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per case, without and with the reference."""
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # their speed steps exceed the slew on purpose
        for name, kind in CASES:
            without, shipped = (metrics(name, kind, on) for on in (False, True))
            rows.append((name, kind, _cell(without), _cell(shipped)))
            log(f"{name} {kind} done")
    return "Position error RMS / max, and the largest pitch.\n\n" + report.table(
        ("scenario", "law", "without the acceleration reference", "with it (as shipped)"), rows
    )
