"""The paper's published numbers, and their reproduction on the kinematic plant."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from twr import config as sc
from twr.control.laws import PAPER_DESIGN_POINT, PAPER_Q, PAPER_R, lqr_gain
from twr.sim.run import RunResult, simulate

PUBLISHED_K = np.array([[-5.4772, 0.0, 0.0], [0.0, -22.3607, -12.0300]])
"""The gain of eq. (54)."""

PUBLISHED_EIGENVALUES = np.array([-5.4772, -9.7325, -2.2975])
"""The closed-loop eigenvalues printed under eq. (54)."""

PUBLISHED_AMPLITUDES = {"x_e_m": 0.025, "y_e_m": 0.034, "psi_e_deg": 3.0}
"""Error amplitudes of the first batch, section IV ("approximately")."""

CONTINUOUS_RATE_HZ = 1000.0
"""Outer-loop rate used to stand for the paper's continuous-time law, Hz."""


def paper_scenario(name: str) -> sc.Scenario:
    """Returns the built-in scenario as the paper ran it: no velocity limits, the
    published law, and a 1 kHz outer loop in place of its continuous-time one."""
    return sc.BUILTIN[name][1].with_controller(
        kind="paper", v_max=math.inf, w_max=math.inf, rate_hz=CONTINUOUS_RATE_HZ
    )


def design() -> tuple[np.ndarray, np.ndarray]:
    """Returns K and the closed-loop eigenvalues at the paper's design point."""
    return lqr_gain(*PAPER_DESIGN_POINT, PAPER_Q, PAPER_R)


def run_batches() -> dict[str, RunResult]:
    """Runs both of the paper's simulation batches on the kinematic plant."""
    return {
        name: simulate(paper_scenario(name), plant="kinematic") for name in ("paper-1", "paper-2")
    }


def report(results: dict[str, RunResult]) -> str:
    """Returns the side-by-side comparison with the published values, as text."""
    k, eig = design()
    lines = ["Gain K, eq. (54): computed | published"]
    for row, pub in zip(k, PUBLISHED_K, strict=True):
        lines.append(
            "  ["
            + " ".join(f"{x:9.4f}" for x in row)
            + " ] | ["
            + " ".join(f"{x:9.4f}" for x in pub)
            + " ]"
        )
    order = np.argsort(-np.abs(PUBLISHED_EIGENVALUES))
    eig_sorted = sorted(eig.real, key=lambda x: -abs(x))
    lines.append("Closed-loop eigenvalues: computed | published")
    for e, p in zip(eig_sorted, PUBLISHED_EIGENVALUES[order], strict=True):
        lines.append(f"  {e:9.4f} | {p:9.4f}")
    m = results["paper-1"].metrics
    lines.append(
        "paper-1 error amplitudes (kinematic plant, 1 kHz): computed | published (approx.)"
    )
    lines.append(
        f"  max |x_e|   {m['max_abs_error_x_m']:.4f} m   | {PUBLISHED_AMPLITUDES['x_e_m']:.3f} m"
    )
    lines.append(
        f"  max |y_e|   {m['max_abs_error_y_m']:.4f} m   | {PUBLISHED_AMPLITUDES['y_e_m']:.3f} m"
    )
    lines.append(
        f"  max |psi_e| {m['max_heading_error_deg']:.3f} deg "
        f"| {PUBLISHED_AMPLITUDES['psi_e_deg']:.1f} deg"
    )
    m2 = results["paper-2"].metrics
    lines.append(
        f"paper-2: final position error {m2['final_position_error_m']:.2e} m, "
        f"settled at {m2['settling_time_s']} s (published: converges, no oscillation)"
    )
    return "\n".join(lines)


FIGURES = {
    "fig4-paper-1-trajectory.png": ("paper-1", "trajectory"),
    "fig5-paper-1-errors.png": ("paper-1", "errors"),
    "fig6-paper-2-trajectory.png": ("paper-2", "trajectory"),
    "fig7-paper-2-errors.png": ("paper-2", "errors"),
}
"""File name of each of the paper's Figs. 4-7 -> (batch, what it plots)."""


def write_figures(results: dict[str, RunResult], out: str | Path) -> list[Path]:
    """Writes the equivalents of the paper's Figs. 4-7 (:data:`FIGURES`) as PNG files in
    the existing folder ``out``; returns their paths."""
    from twr.viz.plots import plot_errors, plot_trajectory

    plot = {"trajectory": plot_trajectory, "errors": plot_errors}
    written = []
    for name, (batch, kind) in FIGURES.items():
        path = Path(out) / name
        plot[kind](results[batch], path)
        written.append(path)
    return written
