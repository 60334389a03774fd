"""Figures of whole processes: wall time of a command, the first run as ``twr run`` reports
it, the first use of the control kernels with an empty numba cache, peak memory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

TWR = (sys.executable, "-m", "twr")
"""The ``twr`` command as the benchmarks run it: this interpreter, ``-m twr``."""


def wall_seconds(args: Sequence[str], env: dict[str, str] | None = None) -> float:
    """Returns the wall time of the process ``args``, s (it must exit with status 0)."""
    t0 = time.perf_counter()
    subprocess.run(list(args), check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def reported_run(scenario: str) -> dict:
    """Returns the metrics of a fresh ``twr run SCENARIO --metrics`` process (its
    ``wall_time_s`` is what ``twr run`` reports)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "metrics.json"
        subprocess.run(
            [*TWR, "run", scenario, "--metrics", str(path)], check=True, capture_output=True
        )
        return json.loads(path.read_text())


def _child_figure(code: str, key: str, env: dict[str, str] | None = None) -> str:
    """Returns what a ``python -c code`` child prints after ``key`` on a line of its stderr
    (its stdout is the command's own)."""
    err = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env
    ).stderr
    return next(ln.split(maxsplit=1)[1] for ln in err.splitlines() if ln.startswith(key + " "))


def child_json(code: str) -> dict:
    """Returns the JSON a ``python -c code`` child prints on a ``CHILD_JSON`` line of its
    stderr (:func:`print_child_json`)."""
    return json.loads(_child_figure(code, "CHILD_JSON"))


def print_child_json(data: dict) -> None:
    """Prints ``data`` for the parent's :func:`child_json`."""
    print("CHILD_JSON", json.dumps(data), file=sys.stderr)


_FIRST_USE = """
import sys, time, twr
t0 = time.perf_counter()
twr.make_plant("mujoco", twr.load_scenario("paper-1"))
print("FIRST_USE_S", time.perf_counter() - t0, file=sys.stderr)
"""


def first_use_seconds() -> float:
    """Returns the time to build the first balancing plant of a process with an empty
    numba cache, s: the control kernels compiled from nothing."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        return float(_child_figure(_FIRST_USE, "FIRST_USE_S", env))


_FIRST_CALL = """
import sys, time
from twr.bench.probe import probe
t0 = time.perf_counter()
probe(1.0)
print("FIRST_CALL_S", time.perf_counter() - t0, file=sys.stderr)
"""


def first_compiled_call_seconds() -> float:
    """Returns the first call of a compiled function in a fresh process, its machine code
    already cached, s: what numba costs a process before any kernel runs."""
    _child_figure(_FIRST_CALL, "FIRST_CALL_S")  # fills the cache if it was empty
    return float(_child_figure(_FIRST_CALL, "FIRST_CALL_S"))


def own_rss_mib() -> float:
    """Returns this process's resident memory now, MiB (/proc/self/statm)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def own_peak_rss_mib() -> float:
    """Returns this process's peak resident memory, MiB (VmHWM of /proc/self/status)."""
    try:
        with open("/proc/self/status") as f:
            return int(next(ln.split()[1] for ln in f if ln.startswith("VmHWM:"))) / 1024
    except (OSError, StopIteration):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


_PEAK_RSS = """
import sys
from twr.bench.process import own_peak_rss_mib
from twr.cli import main
status = main(["run", {scenario!r}])
print("PEAK_MiB", own_peak_rss_mib(), file=sys.stderr)
sys.exit(status)
"""


def peak_rss_mib(scenario: str) -> float:
    """Returns the peak resident memory of a fresh ``twr run SCENARIO`` process, MiB."""
    return float(_child_figure(_PEAK_RSS.format(scenario=scenario), "PEAK_MiB"))
