"""Largest 0.1 s push survived while tracking paper-1 (feedforward) (BENCHMARKS.md).

Usage: .venv/bin/python scripts/bench_push.py [DIRECTION_DEG ...]

Pushes the chassis COM at t = 10 s (the last straight leg) for 0.1 s, in the robot
frame (0 = from behind), and bisects the force between survival and fall to 0.5 N.
"""

import sys

from twr import config as sc
from twr.sim.loop import simulate


def fell(force_n: float, direction_deg: float) -> bool:
    """Returns whether paper-1 with that push falls."""
    doc = sc.to_dict(sc.BUILTIN["paper-1"][1])
    doc["controller"]["kind"] = "feedforward"
    doc["duration"] = 14.0
    doc["push"] = [
        {"force_n": force_n, "start_s": 10.0, "duration_s": 0.1, "direction_deg": direction_deg}
    ]
    return simulate(sc.from_dict(doc)).metrics["fell"]


def main() -> None:
    for direction in [float(a) for a in sys.argv[1:]] or [0.0, 180.0, 90.0]:
        lo, hi = 0.0, 400.0
        assert fell(hi, direction) and not fell(lo, direction)
        while hi - lo > 0.5:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if fell(mid, direction) else (mid, hi)
        print(
            f"direction {direction:g} deg: survives {lo:.2f} N ({0.1 * lo:.2f} N s), "
            f"falls at {hi:.2f} N"
        )


if __name__ == "__main__":
    main()
