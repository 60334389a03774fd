"""``twr bench sensors``: paper-1 (feedforward) with the inner loop on estimated states,
with sensor latency, and with pose noise seen by the tracking law.

:data:`MEMS` is a consumer IMU and wheel encoders: white noise per inner-loop sample and
1024 counts per revolution.
"""

from __future__ import annotations

from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log

MEMS = {"gyro_noise": 0.005, "accel_noise": 0.05, "encoder_counts": 1024}
"""Gyro rad/s and accelerometer m/s^2 white noise per sample, encoder counts per revolution."""

TAU_S = 0.1
"""The complementary filter's crossover time constant, s."""

CASES = (
    ("true state", {}),
    ("`kalman`", {"sensors": MEMS, "estimator": {"kind": "kalman"}}),
    (
        f"`complementary` (tau {TAU_S:g} s)",
        {"sensors": MEMS, "estimator": {"kind": "complementary", "tau_s": TAU_S}},
    ),
    (
        "`kalman`, 4 ms latency",
        {"sensors": {**MEMS, "latency_ms": 4.0}, "estimator": {"kind": "kalman"}},
    ),
    (
        "`kalman`, 10 ms latency",
        {"sensors": {**MEMS, "latency_ms": 10.0}, "estimator": {"kind": "kalman"}},
    ),
    ("true state, 5 mm pose noise seen by the tracking law", {"sensors": {"pose_noise_m": 0.005}}),
)
"""(label, scenario tables) of each row."""


def metrics(tables: dict) -> dict:
    """Returns the metrics of paper-1 (feedforward) with the given scenario tables."""
    import twr

    scenario = twr.load_scenario("paper-1").with_controller(kind="feedforward")
    return twr.simulate(scenario.replace(**tables)).metrics


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per case."""
    rows = []
    for label, tables in CASES:
        m = metrics(tables)
        rows.append(
            (
                label,
                f"falls at {m['fall_time_s']:.2f} s"
                if m["fell"]
                else f"{m['rms_position_error_m']:.5f} m",
            )
        )
        log(f"{label} done")
    return (
        f"Gyro {MEMS['gyro_noise']:g} rad/s and accelerometer {MEMS['accel_noise']:g} m/s^2 "
        f"white per inner-loop sample, {MEMS['encoder_counts']}-count encoders.\n\n"
        + report.table(("inner loop on", "RMS position error"), rows)
    )
