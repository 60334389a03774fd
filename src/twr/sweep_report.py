"""What ``twr sweep`` makes of its rows: the success rule, the summary, the files, the plot."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twr import scenario as sc
from twr.metrics import METRIC_KEYS, SETTLING_POSITION_M

if TYPE_CHECKING:
    from twr.sweep import SweepResult

SUCCESS_POSITION_M = SETTLING_POSITION_M
"""A run succeeds if it neither falls nor raises and ends within this position error, m."""

OUTPUT_FILES = ("sweep.csv", "summary.json", "sweep.png")
"""The files a sweep writes in its folder, besides failures/run-NNNN.toml."""

_PERCENTILES = (50, 90, 95, 99)
_SUMMARY_METRICS = (
    "rms_position_error_m",
    "max_position_error_m",
    "final_position_error_m",
    "final_heading_error_deg",
    "max_pitch_deg",
)
_WORST = 10


def is_success(row: dict[str, Any]) -> bool:
    """Returns whether a row is a success (:data:`SUCCESS_POSITION_M`)."""
    final = row.get("final_position_error_m")
    return bool(
        not row["error"]
        and row.get("fell") is False
        and final is not None
        and final <= SUCCESS_POSITION_M
    )


def reproduce_command(out: Path | str, index: int) -> str:
    """Returns the ``twr run`` command that reproduces run ``index`` of a sweep in ``out``."""
    return f"twr run {Path(out) / 'failures' / f'run-{index:04d}.toml'} --plant mujoco"


def _percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    out = {f"p{p}": float(np.percentile(a, p)) for p in _PERCENTILES}
    out["max"] = float(a.max())
    return out


def summarize(
    rows: list[dict[str, Any]],
    *,
    base: sc.Scenario,
    plant: str,
    seed: int,
    box: tuple[float, float] | None,
    vary: dict[str, list[float]],
) -> dict[str, Any]:
    """Returns the summary of a sweep's rows (success rate, percentiles, worst runs).

    ``vary`` maps each varied field to its [low, high].
    """
    n = len(rows)
    ok = [r for r in rows if r["error"] == "" or r.get("fell") is not None]
    n_success = sum(r["success"] for r in rows)
    pct = {k: _percentiles([r[k] for r in ok if r.get(k) is not None]) for k in _SUMMARY_METRICS}
    pct["settling_time_s"] = _percentiles(
        [r["settling_time_s"] for r in ok if r.get("settling_time_s") is not None]
    )

    def badness(r: dict[str, Any]) -> tuple:
        final = r.get("final_position_error_m")
        return (r["success"], -(final if final is not None else math.inf))

    worst = sorted(rows, key=badness)[:_WORST]
    keys = ("run", "success", "error", "final_position_error_m", "x0_m", "y0_m", "heading0_deg")
    return {
        "scenario": base.name,
        "plant": plant,
        "controller": base.controller.kind,
        "duration_s": base.duration,
        "n": n,
        "seed": seed,
        "box_m": list(box) if box is not None else None,
        "vary": dict(vary),
        "success_criterion": f"no fall, no error, final_position_error_m <= {SUCCESS_POSITION_M}",
        "n_success": n_success,
        "success_rate": n_success / n if n else 0.0,
        "n_fell": sum(bool(r.get("fell")) for r in rows),
        "n_error": sum(r.get("fell") is None for r in rows),
        "n_never_settled": sum(r.get("settling_time_s") is None for r in rows),
        "percentiles": pct,
        "worst_runs": [{k: r.get(k) for k in keys} for r in worst],
        "failures": [
            {
                "run": r["run"],
                "error": r["error"],
                "final_position_error_m": r.get("final_position_error_m"),
            }
            for r in rows
            if not r["success"]
        ],
    }


def format_summary(result: SweepResult) -> str:
    """Returns the summary as text, with one reproduction command per failed run."""
    s = result.summary
    box = s["box_m"]
    start = f"box {box[0]:g} x {box[1]:g} m" if box is not None else "fixed start"
    lines = [
        f"sweep of {s['scenario']} ({s['controller']} on {s['plant']}, {s['duration_s']:g} s): "
        f"{s['n']} runs, seed {s['seed']}, {start}, vary {s['vary'] or 'nothing'}",
        f"  success {s['n_success']}/{s['n']} = {100 * s['success_rate']:.1f} % "
        f"({s['success_criterion']}); fell {s['n_fell']}, errors {s['n_error']}, "
        f"never settled {s['n_never_settled']}",
    ]
    for key, p in s["percentiles"].items():
        if p is not None:
            lines.append(
                f"  {key:<24} p50 {p['p50']:.4g}  p90 {p['p90']:.4g}  p95 {p['p95']:.4g}  "
                f"p99 {p['p99']:.4g}  max {p['max']:.4g}"
            )
    lines.append(f"  wall {s['wall_time_s']:.1f} s on {s['workers']} worker(s)")
    for f in s["failures"]:
        where = f"  -> {reproduce_command(result.out, f['run'])}" if result.out else ""
        err = f["error"] or f"final error {f['final_position_error_m']:.3f} m"
        lines.append(f"  FAILED run {f['run']:04d}: {err}{where}")
    return "\n".join(lines)


def write_outputs(result: SweepResult, docs: dict[int, dict], varied: list[str]) -> None:
    """Writes sweep.csv, failures/run-NNNN.toml (from ``docs``, by run), summary.json and
    sweep.png into ``result.out``, and lists the first three in ``result.files``."""
    from twr.io import atomic_write, write_json

    out = result.out
    assert out is not None
    out.mkdir(parents=True, exist_ok=True)
    columns = ["run", "seed", "x0_m", "y0_m", "heading0_deg", *varied, "success", "error"]
    columns += list(METRIC_KEYS)

    def write_csv(f) -> None:
        w = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(result.rows)

    csv_path, summary_path, plot_path = (out / name for name in OUTPUT_FILES)
    atomic_write(csv_path, write_csv, binary=False)
    failures = out / "failures"
    if failures.exists():
        for old in failures.glob("run-*.toml"):  # a previous sweep's failures are not ours
            old.unlink()
    for f in result.summary["failures"]:
        path = failures / f"run-{f['run']:04d}.toml"
        text = sc.to_toml(docs[f["run"]])
        atomic_write(path, lambda fh, text=text: fh.write(text), binary=False)
        f["toml"] = str(path)
        f["command"] = reproduce_command(out, f["run"])
    write_json(summary_path, _jsonable(result.summary))
    plot_sweep(result, plot_path, varied)
    result.files = [csv_path, summary_path, plot_path]


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def plot_sweep(result: SweepResult, path: Path, varied: list[str]) -> None:
    """Writes a PNG: start postures coloured by outcome, the final-error histogram and,
    with a varied field, the final error against the first one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    rows = result.rows
    ncols = 3 if varied else 2
    fig, axes = plt.subplots(1, ncols, figsize=(5.2 * ncols, 4.6))
    ax = axes[0]
    for success, colour, label in ((True, "tab:green", "success"), (False, "tab:red", "failed")):
        sel = [r for r in rows if r["success"] == success]
        if sel:
            x = np.array([r["x0_m"] for r in sel])
            y = np.array([r["y0_m"] for r in sel])
            h = np.radians([r["heading0_deg"] for r in sel])
            ax.quiver(x, y, np.cos(h), np.sin(h), color=colour, scale=25, width=0.004, label=label)
    s = result.summary
    ax.set_title(f"start postures ({s['n_success']}/{s['n']} succeed)")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    finished = [r for r in rows if r["final_position_error_m"] is not None]
    finals = np.maximum([r["final_position_error_m"] for r in finished], 1e-6)
    ax = axes[1]
    bound = math.log10(SUCCESS_POSITION_M)
    if finals.size:
        # Bins over the data and the bound: nearly equal errors still make a visible bar.
        logs = np.log10(finals)
        lo, hi = min(logs.min(), bound) - 0.1, max(logs.max(), bound) + 0.1
        ax.hist(logs, bins=np.linspace(lo, hi, 31), color="tab:blue")
    ax.axvline(bound, color="k", ls="--", label="success bound")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # the bars count runs
    ax.set_xlabel("log10 final position error (m)")
    ax.set_ylabel("runs")
    ax.legend(loc="best", fontsize=8)
    if varied:
        ax = axes[2]
        key = varied[0]
        colours = ["tab:green" if r["success"] else "tab:red" for r in finished]
        ax.scatter([r[key] for r in finished], finals, c=colours, s=10)
        ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel("final position error (m)")
    for a in axes:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
