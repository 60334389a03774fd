"""``twr bench sweep-memory``: the ``twr sweep`` client's memory against the number of runs.

Each sweep runs in a fresh process: paper-1 (feedforward) from start postures in a
10 m x 10 m box on the local Dask cluster, into a temporary folder. Reported per sweep:
its wall time and success rate, the client's largest resident memory while rows stream
in (sampled at each chunk written) and its peak over the whole sweep, the summary, the
TOML files and the plot included. A client whose memory grew with the runs would show it
between the rows.
"""

from __future__ import annotations

import tempfile
from types import SimpleNamespace

from twr.bench import process, report
from twr.bench.registry import Log

BOX_M = (10.0, 10.0)
GOAL_MB = 300.0
_MB_PER_MIB = 1.048576


def measure_here(runs: int, plant: str, duration: float, out: str) -> dict:
    """Runs the sweep in this process; returns its wall time s, success rate and the
    client's streaming and peak resident memory, MiB."""
    import twr
    from twr.sweep.run import run_sweep  # the sweep's entry point in Python

    scenario = twr.load_scenario("paper-1").with_controller(kind="feedforward")
    streaming = [0.0]

    def sample(done: int, failed: int) -> None:
        streaming[0] = max(streaming[0], process.own_rss_mib())

    summary = run_sweep(
        scenario.replace(duration=duration),
        runs,
        seed=0,
        box=BOX_M,
        out=out,
        plant=plant,
        progress=sample,
    ).summary
    return {
        "wall_s": summary["wall_time_s"],
        "success_rate": summary["success_rate"],
        "streaming_mib": streaming[0],
        "peak_mib": process.own_peak_rss_mib(),
    }


_CHILD = """
from twr.bench.process import print_child_json
from twr.bench.sweep_memory import measure_here
print_child_json(measure_here({runs}, {plant!r}, {duration!r}, {out!r}))
"""


def measure(runs: int, plant: str, duration: float) -> dict:
    """Returns :func:`measure_here` of a fresh process."""
    with tempfile.TemporaryDirectory() as out:
        code = _CHILD.format(runs=runs, plant=plant, duration=duration, out=out)
        return process.child_json(code)


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per sweep size."""
    rows = []
    for runs in o.runs:
        m = measure(runs, o.plant, o.duration)
        peak_mb = m["peak_mib"] * _MB_PER_MIB
        rows.append(
            (
                f"{runs:,}",
                f"{m['wall_s']:.1f} s",
                f"{100 * m['success_rate']:.1f} %",
                f"{m['streaming_mib']:.0f} MiB",
                f"{m['peak_mib']:.0f} MiB",
                f"<= {GOAL_MB:g} MB: {report.verdict(peak_mb <= GOAL_MB)}",
            )
        )
        log(f"{runs} runs: peak {m['peak_mib']:.0f} MiB")
    return (
        f"paper-1 (feedforward) on the {o.plant} plant, {o.duration:g} s runs, starts in a "
        f"{BOX_M[0]:g} m x {BOX_M[1]:g} m box; the client process's resident memory. Runs "
        "this short rarely converge from starts this far, hence the success rate: the "
        "figure here is the memory.\n\n"
        + report.table(
            ("runs", "wall", "success", "while streaming", "peak, with the summary", "goal (peak)"),
            rows,
        )
    )
