"""What ``twr sweep`` makes of its rows: the success rule, the summary, the files, the plot."""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from twr import config as sc
from twr.sim.metrics import SETTLING_POSITION_M
from twr.sweep.store import CSV_FILE, read_rows

if TYPE_CHECKING:
    from twr.sweep.plan import Plan
    from twr.sweep.result import SweepResult

SUCCESS_POSITION_M = SETTLING_POSITION_M
"""A run succeeds if it neither falls nor raises and ends within this position error, m."""

OUTPUT_FILES = (CSV_FILE, "summary.json", "sweep.png")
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
_LISTED = 20  # failures listed in the printed summary; summary.json has them all


def is_success(row: dict[str, Any]) -> bool:
    """Returns whether a row is a success (:data:`SUCCESS_POSITION_M`)."""
    final = row.get("final_position_error_m")
    return bool(
        not row["error"]
        and row.get("fell") is False
        and final is not None
        and final <= SUCCESS_POSITION_M
    )


def reproduce_command(out: Path | str, index: int, plant: str = "mujoco") -> str:
    """Returns the ``twr run`` command that reproduces failed run ``index`` of sweep ``out``."""
    return f"twr run {Path(out) / 'failures' / f'run-{index:04d}.toml'} --plant {plant}"


_Z95 = 1.959963984540054  # two-sided 95 % normal quantile


def wilson_interval(successes: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """Returns the Wilson score interval of a success rate (95 % by default)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def _percentiles(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    out = {f"p{p}": float(np.percentile(a, p)) for p in _PERCENTILES}
    out["max"] = float(a.max())
    return out


def summarize(
    rows: Iterable[dict[str, Any]],
    *,
    base: dict[str, Any],
    plant: str,
    seed: int,
    box: tuple[float, float] | None,
    vary: dict[str, list[float]],
) -> dict[str, Any]:
    """Returns the summary of a sweep's rows in one pass (success rate with its Wilson
    95 % interval, percentiles, the worst runs, the failures).

    ``base`` is the base scenario's document, ``vary`` maps each varied field to its
    [low, high]. Only the summarized metrics' values and the worst runs are kept.
    """
    n = n_success = n_fell = n_error = n_never = 0
    values: dict[str, list[float]] = {k: [] for k in (*_SUMMARY_METRICS, "settling_time_s")}
    drawn: dict[str, list[float]] = {k: [math.inf, -math.inf] for k in vary}
    worst: list[tuple] = []  # heap of the _WORST worst, the least bad on top
    failures = []
    keys = ("run", "success", "error", "final_position_error_m", "x0_m", "y0_m", "heading0_deg")
    for r in rows:
        n += 1
        n_success += r["success"]
        n_fell += bool(r.get("fell"))
        n_error += r.get("fell") is None
        n_never += r.get("settling_time_s") is None
        if r.get("fell") is not None:
            for k, vals in values.items():
                if r.get(k) is not None:
                    vals.append(r[k])
        for k, lohi in drawn.items():
            lohi[0], lohi[1] = min(lohi[0], r[k]), max(lohi[1], r[k])
        final = r.get("final_position_error_m")
        badness = (not r["success"], final if final is not None else math.inf, -r["run"])
        entry = (badness, {k: r.get(k) for k in keys})
        if len(worst) < _WORST:
            heapq.heappush(worst, entry)
        elif badness > worst[0][0]:
            heapq.heapreplace(worst, entry)
        if not r["success"]:
            failures.append({"run": r["run"], "error": r["error"], "final_position_error_m": final})
    low, high = wilson_interval(n_success, n)
    return {
        "scenario": base["name"],
        "plant": plant,
        "controller": base["controller"]["kind"],
        "duration_s": base["duration"],
        "n": n,
        "seed": seed,
        "box_m": list(box) if box is not None else None,
        "vary": dict(vary),
        "vary_drawn": {k: v if n else None for k, v in drawn.items()},
        "success_criterion": f"no fall, no error, final_position_error_m <= {SUCCESS_POSITION_M}",
        "n_success": n_success,
        "success_rate": n_success / n if n else 0.0,
        "success_rate_ci95": [low, high],
        "n_fell": n_fell,
        "n_error": n_error,
        "n_never_settled": n_never,
        "percentiles": {k: _percentiles(v) for k, v in values.items()},
        "worst_runs": [e[1] for e in sorted(worst, reverse=True)],
        "failures": failures,
    }


def format_summary(result: SweepResult) -> str:
    """Returns the summary as text, with one reproduction command per failed run."""
    s = result.summary
    box = s["box_m"]
    start = f"box {box[0]:g} x {box[1]:g} m" if box is not None else "fixed start"
    varied = ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in s["vary"].items())
    low, high = s["success_rate_ci95"]
    lines = [
        f"sweep of {s['scenario']} ({s['controller']} on {s['plant']}, {s['duration_s']:g} s): "
        f"{s['n']} runs, seed {s['seed']}, {start}, vary {varied or 'nothing'}",
        f"  success {s['n_success']}/{s['n']} = {100 * s['success_rate']:.1f} % "
        f"(95 % CI {100 * low:.1f}-{100 * high:.1f} %; {s['success_criterion']}); "
        f"fell {s['n_fell']}, errors {s['n_error']}, never settled {s['n_never_settled']}",
    ]
    for key, p in s["percentiles"].items():
        if p is not None:
            lines.append(
                f"  {key:<24} p50 {p['p50']:.4g}  p90 {p['p90']:.4g}  p95 {p['p95']:.4g}  "
                f"p99 {p['p99']:.4g}  max {p['max']:.4g}"
            )
    resumed = f", resumed at run {s['resumed_at']}" if s.get("resumed_at") is not None else ""
    lines.append(f"  wall {s['wall_time_s']:.1f} s on {s['workers']}{resumed}")
    for w in [w for w in s["worst_runs"] if w["success"]][:3]:
        final = w["final_position_error_m"]
        lines.append(f"  worst run {w['run']:04d}: final error {final:.3g} m  -> {w['command']}")
    for f in s["failures"][:_LISTED]:
        err = f["error"] or f"final error {f['final_position_error_m']:.3f} m"
        lines.append(f"  FAILED run {f['run']:04d}: {err}  -> {f['command']}")
    if len(s["failures"]) > _LISTED:
        lines.append(f"  ... {len(s['failures']) - _LISTED} more failures in summary.json")
    return "\n".join(lines)


def write_outputs(
    result: SweepResult,
    *,
    plan: Plan,
    doc_of: Callable[[int], dict[str, Any]],
    extra: dict[str, Any],
) -> None:
    """Reads ``result.out``'s sweep.csv back (streaming) and writes summary.json,
    sweep.png, failures/run-NNNN.toml for every failed run and worst/run-NNNN.toml
    for the worst runs that did not fail (documents from ``doc_of(run)``); sets
    ``result.summary`` (``extra`` added) and lists the CSV, summary and plot in
    ``result.files``."""
    from twr.core.io import atomic_write, write_json

    out = result.out
    csv_path, summary_path, plot_path = (out / name for name in OUTPUT_FILES)
    summary = summarize(
        read_rows(csv_path),
        base=plan.base,
        plant=plan.plant,
        seed=plan.seed,
        box=plan.box,
        vary={v.field: [v.low, v.high] for v in plan.vary},
    )
    summary.update(extra)
    for folder in ("failures", "worst"):
        if (out / folder).exists():
            for old in (out / folder).glob("run-*.toml"):  # a previous sweep's are not ours
                old.unlink()

    def write_toml(folder: str, entry: dict[str, Any]) -> None:
        path = out / folder / f"run-{entry['run']:04d}.toml"
        text = sc.to_toml(doc_of(entry["run"]))
        atomic_write(path, lambda fh: fh.write(text), binary=False)
        entry["toml"] = str(path)
        entry["command"] = f"twr run {path} --plant {plan.plant}"

    for f in summary["failures"]:
        write_toml("failures", f)
    commands = {f["run"]: f for f in summary["failures"]}
    for w in summary["worst_runs"]:
        if w["run"] in commands:
            w["toml"], w["command"] = commands[w["run"]]["toml"], commands[w["run"]]["command"]
        else:
            write_toml("worst", w)
    result.summary = summary
    write_json(summary_path, _jsonable(summary))
    plot_sweep(result, plot_path, [v.field for v in plan.vary])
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

    keep = ("success", "x0_m", "y0_m", "heading0_deg", "final_position_error_m", *varied[:1])
    rows = [{k: r[k] for k in keep} for r in read_rows(path.parent / CSV_FILE)]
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
