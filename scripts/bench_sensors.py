"""Tracking error of paper-1 (feedforward) on estimated states, with latency and pose noise.

Usage: .venv/bin/python scripts/bench_sensors.py   (BENCHMARKS.md, "Sensors and estimators")
"""

import twr
from twr import config as sc

MEMS = {"gyro_noise": 0.005, "accel_noise": 0.05, "encoder_counts": 1024}
"""Consumer MEMS IMU and encoders: rad/s and m/s^2 white per 500 Hz sample, counts/rev."""

CASES = (
    ("true state", {}),
    ("kalman", {"sensors": MEMS, "estimator": {"kind": "kalman"}}),
    ("complementary", {"sensors": MEMS, "estimator": {"kind": "complementary"}}),
    (
        "kalman, 4 ms latency",
        {"sensors": {**MEMS, "latency_ms": 4.0}, "estimator": {"kind": "kalman"}},
    ),
    (
        "kalman, 10 ms latency",
        {"sensors": {**MEMS, "latency_ms": 10.0}, "estimator": {"kind": "kalman"}},
    ),
    ("true state, 5 mm pose noise", {"sensors": {"pose_noise_m": 0.005}}),
)


def main() -> None:
    for label, tables in CASES:
        doc = sc.to_dict(twr.load_scenario("paper-1"))
        doc["controller"]["kind"] = "feedforward"
        doc.update(tables)
        m = twr.simulate(sc.from_dict(doc)).metrics
        print(f"{label}: " + ("falls" if m["fell"] else f"RMS {m['rms_position_error_m']:.5f} m"))


if __name__ == "__main__":
    main()
