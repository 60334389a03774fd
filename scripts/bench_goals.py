"""The goals for references users give, measured on the balancing robot (BENCHMARKS.md).

Prints the Markdown table of BENCHMARKS.md's "Against the goals" from the built-in
scenarios. Heading "after converging" is the largest heading error once the position
error first fell below 5 cm; "after 5 s" is the largest position error from t = 5 s on.

Usage: .venv/bin/python scripts/bench_goals.py
"""

import functools
import warnings

import numpy as np

import twr
from twr import config as sc
from twr.control.laws import KINDS
from twr.control.shaping import LEAN_ACCEL
from twr.experiments.media import preview_bound


@functools.cache  # each (scenario, law) is run once, for its row and for the last one
def run(name: str, kind: str):
    return twr.simulate(twr.load_scenario(name).with_controller(kind=kind))


def position_error(result) -> np.ndarray:
    return np.hypot(result.log["e_x"], result.log["e_y"])


def heading_after_converging(result) -> float:
    first = int(np.argmax(position_error(result) < 0.05))
    return float(np.max(np.abs(np.degrees(result.log["e_psi"][first:]))))


def max_after(result, t: float) -> float:
    return float(np.max(position_error(result)[result.log["t"] >= t]))


def met(ok: bool) -> str:
    return "met" if ok else "MISSED"


def main() -> None:
    warnings.simplefilter("ignore")  # the feasibility warnings are the table's own column
    rows = ["| goal | measured |", "|---|---|"]

    parts, ok = [], True
    for name in ("reversal", "reversal-turn"):
        r = run(name, "feedforward")
        rms, heading = r.metrics["rms_position_error_m"], heading_after_converging(r)
        ok &= rms <= 0.50 and heading <= 45.0
        parts.append(f"{name} {heading:.0f} deg, {rms:.3f} m")
    rows.append(
        "| reversal, feedforward: no turning round (<= 45 deg after converging), "
        f"RMS <= 0.50 m | {'; '.join(parts)}: {met(ok)} |"
    )

    parts, ok = [], True
    for name in ("reversal", "reversal-turn"):
        m = run(name, "preview").metrics
        rms, final = m["rms_position_error_m"], m["final_position_error_m"]
        ok &= rms <= 0.25 and final <= 0.02
        parts.append(f"{name} {rms:.3f} m, final {final:.4f} m")
    rows.append(
        f"| reversal, preview: RMS <= 0.25 m, final <= 2 cm | {'; '.join(parts)}: {met(ok)} |"
    )

    pv, ff = run("stop-go", "preview").metrics, run("stop-go", "feedforward").metrics
    bound = preview_bound(sc.BUILTIN["stop-go"][1], LEAN_ACCEL)
    rows.append(
        f"| stop-and-go, preview: max <= 0.25 m | {pv['max_position_error_m']:.3f} m "
        f"(feedforward {ff['max_position_error_m']:.3f} m; bound {bound:.3f} m): "
        f"{met(pv['max_position_error_m'] <= 0.25)} |"
    )

    pv, ff = run("speed-steps", "preview"), run("speed-steps", "feedforward")
    rms, late = pv.metrics["rms_position_error_m"], max_after(pv, 5.0)
    rows.append(
        "| speed steps, preview: RMS <= 0.37 m, max after the first 5 s <= 0.25 m "
        f"| RMS {rms:.3f} m, max after 5 s {late:.3f} m (feedforward {max_after(ff, 5.0):.3f} m):"
        f" {met(rms <= 0.37 and late <= 0.25)} |"
    )

    worst = run("paper-1", "preview").metrics["max_position_error_m"]
    rows.append(
        f"| paper-1, preview: max <= 3.5 mm | {1e3 * worst:.1f} mm: {met(worst <= 3.5e-3)} |"
    )
    worst = run("circle", "preview").metrics["max_position_error_m"]
    rows.append(
        f"| steady circle 0.6 m/s, 1 rad/s, preview: max <= 6 mm | {1e3 * worst:.1f} mm: "
        f"{met(worst <= 6e-3)} |"
    )
    r = run("figure8", "feedforward")
    final = r.metrics["final_position_error_m"]
    rows.append(
        f"| figure-eight, feedforward: steady offset <= 0.5 mm | {1e3 * final:.2f} mm final "
        f"(max after 5 s {1e3 * max_after(r, 5.0):.1f} mm, at the lobe switches): "
        f"{met(final <= 5e-4)} |"
    )

    fell, lost = [], []
    for name in sc.BUILTIN:
        for kind in KINDS:
            m = run(name, kind).metrics
            if m["fell"]:
                fell.append(f"{name} {kind}")
            if m["tracking_lost"]:
                lost.append(f"{name} {kind}")
    rows.append(
        "| no law falls or loses tracking on a feasible reference | falls: "
        f"{', '.join(fell) or 'none'}; lost: {', '.join(lost) or 'none'} |"
    )
    print("\n".join(rows))


if __name__ == "__main__":
    main()
