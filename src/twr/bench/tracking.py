"""``twr bench tracking``: every built-in scenario under every built-in law, on both plants.

Each scenario runs once per law for its own duration on the balancing robot (MuJoCo) and
on the kinematic plant (the ideal unicycle, the paper's oracle). A cell gives the
balancing robot's max / RMS position error (TWR-B minus TWR-A, eqs. 6-7) and, unless the
run's verdict is TRACKING (:data:`twr.sim.metrics.VERDICTS`), that verdict. "bound" is
:func:`twr.control.reach.speed_step_bound` of the scenario's largest speed step at the
robot's lean-limited acceleration: the least along-track error any robot so limited can
keep, even knowing the step is coming.
"""

from __future__ import annotations

import warnings
from types import SimpleNamespace

from twr.bench import report
from twr.bench.registry import Log


def _cell(metrics: dict) -> str:
    cell = f"{metrics['max_position_error_m']:.4f} / {metrics['rms_position_error_m']:.4f}"
    return cell if metrics["verdict"] == "TRACKING" else f"{cell} {metrics['verdict']}"


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: one row per scenario, one column per law."""
    import twr
    from twr.control.reach import speed_step_bound
    from twr.core.errors import TwrWarning

    rows = []
    with warnings.catch_warnings():  # an infeasible reference is the table's business
        warnings.simplefilter("ignore", TwrWarning)
        for name in twr.BUILTIN:
            base = twr.load_scenario(name)
            plant = twr.make_plant("mujoco", base)
            bound = speed_step_bound(base.reference.build(), base.duration,
                                     plant.limits.accel_max)  # fmt: skip
            oracle = twr.simulate(base.with_controller(kind="feedforward"), plant="kinematic")
            cells = [_cell(twr.simulate(base.with_controller(kind=k)).metrics) for k in twr.KINDS]
            rows.append((name, f"{base.duration:g}", f"{bound:.3f}",
                         f"{oracle.metrics['max_position_error_m']:.4f}", *cells))  # fmt: skip
            log(f"{name}: every law done")
    return (
        "Balancing robot, max / RMS position error, m, and the verdict where it is not "
        "TRACKING; the kinematic oracle is `feedforward` on the ideal unicycle (its error is "
        "the start's gap closing). Laws in `docs/reference.md` and the README.\n\n"
        + report.table(("scenario", "s", "bound m", "oracle max m", *twr.KINDS), rows)
    )
