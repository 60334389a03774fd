"""What a worker runs: one run as a row, and a chunk of consecutive runs as a sweep's task.

A chunk runner is any module-level function with the signature of :func:`run_chunk`,
``(plan, start, stop) -> rows of runs start .. stop - 1``, that never raises for a run:
Dask sends it to the workers by reference (its module and name), so the workers import
it from this package. :func:`twr.sweep.stream.stream` takes the runner to use.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable
from typing import Any

from twr import config as sc
from twr.sim.metrics import METRIC_KEYS
from twr.sweep.plan import Plan, draw_run
from twr.sweep.report import is_success
from twr.sweep.timeout import RunTimeout, call_with_timeout

ChunkRunner = Callable[[Plan, int, int], list[dict[str, Any]]]
"""``(plan, start, stop) -> rows``: the rows of runs ``start`` .. ``stop - 1``, in order."""


def row(
    index: int,
    doc: dict[str, Any],
    drawn: dict[str, Any],
    metrics: dict[str, Any] | None,
    error: str = "",
) -> dict[str, Any]:
    """Returns the row of one run from its metrics, or from its error (metrics None)."""
    x0, y0, h0 = doc["robot"]["start"]
    out: dict[str, Any] = {"run": index, "seed": doc["seed"], "x0_m": x0, "y0_m": y0}
    out["heading0_deg"] = h0
    out.update(drawn)
    out["error"] = " ".join(error.split())  # one CSV line per row
    out.update(metrics if metrics is not None else dict.fromkeys(METRIC_KEYS))
    out["success"] = is_success(out)
    return out


def failed_row(plan: Plan, index: int, error: str) -> dict[str, Any]:
    """Returns the row of run ``index`` of ``plan`` that did not finish, for ``error``."""
    doc, drawn = draw_run(plan, index)
    return row(index, doc, drawn, None, error)


def run_row(
    doc: dict[str, Any],
    plant: str,
    index: int = 0,
    drawn: dict[str, Any] | None = None,
    timeout: float | None = None,
) -> dict[str, Any]:
    """Runs one scenario document on ``plant`` and returns its row; never raises.

    The row is flat: ``run`` (``index``), ``seed``, the start posture, the ``drawn``
    values, ``error`` ("" or why the run failed: ``fell: REASON``, ``timeout: ...`` or
    the exception), every key of :data:`twr.sim.metrics.METRIC_KEYS` (None if the run did
    not finish) and ``success``. ``timeout`` (s) bounds the run's wall time.
    """
    from twr.sim import run as sim  # at call time: the command line starts without the simulator

    drawn = drawn or {}
    try:
        result = call_with_timeout(lambda: sim.simulate(sc.from_dict(doc), plant=plant), timeout)
    except RunTimeout as exc:
        return row(index, doc, drawn, None, f"timeout: {exc}")
    except Exception as exc:  # a failed run is a result of the sweep, not its end
        return row(index, doc, drawn, None, f"{type(exc).__name__}: {exc}")
    return result_row(index, doc, drawn, result)


def result_row(index: int, doc: dict[str, Any], drawn: dict[str, Any], result: Any) -> dict:
    """Returns the row of a finished run from its :class:`twr.sim.run.RunResult`: its
    metrics, and a fall as its error (``fell: REASON``)."""
    m = result.metrics
    reason = result.extras.get("fall_reason", "")
    error = (f"fell: {reason}" if reason else "fell") if m["fell"] else ""
    return row(index, doc, drawn, m, error)


def run_chunk(plan: Plan, start: int, stop: int) -> list[dict[str, Any]]:
    """The sweep's task: returns the rows of runs ``start`` .. ``stop - 1``, one at a time."""
    from twr.core.errors import TwrWarning

    rows = []
    with warnings.catch_warnings():  # a run's warnings are its row's business
        warnings.simplefilter("ignore", TwrWarning)
        for i in range(start, stop):
            doc, drawn = draw_run(plan, i)
            rows.append(run_row(doc, plan.plant, i, drawn, plan.run_timeout))
    return rows


def warm_up(plan: Plan) -> None:
    """Builds the base's plant here, so that workers forked from this process inherit
    the modules and compiled code :func:`run_chunk` needs instead of each loading them."""
    from twr.sim import run as sim

    with contextlib.suppress(Exception):  # the runs meet it again and report it
        sim.make_plant(plan.plant, sc.from_dict(plan.base))
