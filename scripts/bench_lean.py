"""What the lean limit costs on the references with speed changes (BENCHMARKS.md).

The shaper slews the speed reference at the lean-limited acceleration g tan(8 deg)
(``twr.control.limits.lean_accel``). Here the slew of each run's shaper is scaled by a factor
(the tracking laws' braking bound and preview window stay those of the limit), to show how
much of each along-track error is that limit's. The first block runs the limit as it is
without the shaper's acceleration reference (``ramp_time = inf``): the robot then leans
only once a speed error has built.

Usage: .venv/bin/python scripts/bench_lean.py
"""

import dataclasses
import math
import warnings

import twr
from twr.control.limits import lean_accel
from twr.model.robot import load_robot
from twr.sim.loop import make_plant

CASES = (
    ("reversal-turn", "feedforward"),
    ("reversal", "feedforward"),
    ("speed-steps", "preview"),
    ("stop-go", "preview"),
)
FACTORS = (1.0, 1.3, 1.6)


def main() -> None:
    warnings.simplefilter("ignore")  # the feasibility warnings judge the unscaled limit
    gravity = load_robot().gravity  # every case runs the shipped robot
    for factor, ramp in ((1.0, False), *((f, True) for f in FACTORS)):
        accel = factor * lean_accel(gravity)
        angle = math.degrees(math.atan(accel / gravity))
        label = "" if ramp else ", no acceleration reference"
        print(f"slew x{factor:g}: {accel:.2f} m/s^2 = g tan {angle:.1f} deg{label}")
        for name, kind in CASES:
            scenario = twr.load_scenario(name).with_controller(kind=kind)
            plant = make_plant("mujoco", scenario)
            limits = plant.shaper.limits
            plant.shaper.limits = dataclasses.replace(limits, accel_max=factor * limits.accel_max)
            # The trim leans in full up to the lean of the (scaled) largest acceleration.
            plant.balance.trim_pitch_limit = factor * plant.balance.trim_pitch_limit
            if not ramp:
                plant.shaper.ramp_time = math.inf
            m = twr.simulate(scenario, plant=plant).metrics
            print(
                f"  {name} {kind}: rms {m['rms_position_error_m']:.3f} m, "
                f"max {m['max_position_error_m']:.3f} m, max pitch {m['max_pitch_deg']:.1f} deg, "
                f"fell {m['fell']}"
            )


if __name__ == "__main__":
    main()
