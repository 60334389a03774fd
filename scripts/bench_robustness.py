"""Model mismatch and 5 deg slope runs of paper-1 (feedforward) (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_robustness.py
"""

from twr import config as sc
from twr.sim.loop import simulate

MISMATCHES = (
    {"chassis_mass_scale": 0.8},
    {"chassis_mass_scale": 1.2},
    {"com_height_scale": 0.8},
    {"com_height_scale": 1.2},
    {"chassis_mass_scale": 1.2, "com_height_scale": 1.2},
    {"chassis_mass_scale": 0.8, "com_height_scale": 0.8},
    {"wheel_radius_scale": 0.9},
)


def run(**tables) -> dict:
    """Returns the metrics of paper-1 (feedforward) with the given optional tables."""
    doc = sc.to_dict(sc.BUILTIN["paper-1"][1])
    doc["controller"]["kind"] = "feedforward"
    doc.update(tables)
    return simulate(sc.from_dict(doc)).metrics


def main() -> None:
    for mismatch in MISMATCHES:
        m = run(mismatch=mismatch)
        print(f"{mismatch}: fell={m['fell']} final {m['final_position_error_m']:.4f} m "
              f"max pitch {m['max_pitch_deg']:.2f} deg")  # fmt: skip
    for weight in (0.0, 10.0):
        for direction in (0.0, 45.0, 90.0, 180.0):
            ground = {"slope_deg": 5.0, "slope_direction_deg": direction}
            m = run(ground=ground, balance={"integral_weight": weight})
            print(
                f"slope 5 deg uphill {direction:g} deg, integral_weight {weight:g}: "
                f"fell={m['fell']} final {m['final_position_error_m']:.4f} m "
                f"max {m['max_position_error_m']:.4f} m pitch {m['max_pitch_deg']:.1f} deg"
            )


if __name__ == "__main__":
    main()
