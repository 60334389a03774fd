"""Paper-style figures: trajectories of A and B (Figs. 4, 6), posture errors (Figs. 5, 7)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never look for a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from twr.core.io import atomic_write  # noqa: E402
from twr.sim.run import RunResult  # noqa: E402


def _trajectory(ax, result: RunResult) -> None:
    log = result.log
    ax.plot(log["x_b"], log["y_b"], "-", color="tab:blue", lw=2.0, label="TWR-B (reference)")
    ax.plot(log["x_a"], log["y_a"], "--", color="tab:red", lw=1.5, label="TWR-A")
    ax.plot(log["x_b"][0], log["y_b"][0], "o", color="tab:blue")
    ax.plot(log["x_a"][0], log["y_a"][0], "s", color="tab:red")
    if result.metrics["fell"]:
        ax.plot(log["x_a"][-1], log["y_a"][-1], "x", color="k", ms=10, label="fall")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best", fontsize=8)


def _errors(axes, result: RunResult) -> None:
    log = result.log
    t = log["t"]
    axes[0].plot(t, log["e_x"], color="tab:blue")
    axes[0].set_ylabel("$x_e$ [m]")
    axes[1].plot(t, log["e_y"], color="tab:green")
    axes[1].set_ylabel("$y_e$ [m]")
    axes[2].plot(t, np.degrees(log["e_psi"]), color="tab:red")
    axes[2].set_ylabel(r"$\psi_e$ [deg]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.4)


def _title(result: RunResult) -> str:
    m = result.metrics
    return f"{m['scenario']} — {m['controller']} on {m['plant']}" + (
        f" (fell at {m['fall_time_s']:.2f} s)" if m["fell"] else ""
    )


# Metadata that would make two renderings of the same figure differ (a date) is left out,
# so that a figure is the same bytes every time on the same libraries.
_STABLE_METADATA = {"png": {}, "svg": {"Date": None}, "pdf": {"CreationDate": None}}


def save_figure(fig, path: str | Path, *, dpi: float = 110) -> None:
    """Writes ``fig`` atomically in the format of the name's suffix (.png, .svg or .pdf,
    as :data:`twr.core.io.FORMATS` accepts for ``--plot``) and closes it."""
    fmt = Path(path).suffix.lower().lstrip(".")
    try:
        if fmt not in _STABLE_METADATA:
            raise ValueError(f"a plot is written as .png, .svg or .pdf, not {path}")
        atomic_write(
            path, lambda f: fig.savefig(f, format=fmt, dpi=dpi, metadata=_STABLE_METADATA[fmt])
        )
    finally:
        plt.close(fig)


def plot_trajectory(result: RunResult, path: str | Path) -> None:
    """Writes the trajectories of TWR-A and TWR-B (as the paper's Figs. 4 and 6)."""
    fig, ax = plt.subplots(figsize=(6, 5.5), layout="constrained")
    _trajectory(ax, result)
    ax.set_title(_title(result), fontsize=10)
    save_figure(fig, path)


def plot_errors(result: RunResult, path: str | Path) -> None:
    """Writes the posture error B - A against time (as the paper's Figs. 5 and 7)."""
    fig, axes = plt.subplots(3, 1, figsize=(6, 6), sharex=True, layout="constrained")
    _errors(axes, result)
    axes[0].set_title(_title(result), fontsize=10)
    save_figure(fig, path)


def plot_run(result: RunResult, path: str | Path) -> None:
    """Writes a one-page summary: trajectories, posture errors, commands and pitch."""
    log = result.log
    t = log["t"]
    fig = plt.figure(figsize=(12, 7), layout="constrained")
    grid = fig.add_gridspec(4, 2)
    _trajectory(fig.add_subplot(grid[:, 0]), result)
    err_axes = [fig.add_subplot(grid[i, 1]) for i in range(3)]
    _errors(err_axes, result)
    err_axes[2].set_xlabel("")
    ax = fig.add_subplot(grid[3, 1], sharex=err_axes[0])
    ax.plot(t, log["v_cmd"], label="$v_a$ command [m/s]")
    ax.plot(t, log["w_cmd"], label="$w_a$ command [rad/s]")
    ax.plot(t, np.degrees(log["pitch"]) / 10.0, label="pitch [10 deg]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best", fontsize=7)
    fig.suptitle(_title(result), fontsize=11)
    save_figure(fig, path)
