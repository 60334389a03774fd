"""Former home of the run; the names below are :mod:`twr.sim.run`'s and :mod:`twr.sim.outer`'s."""

from twr.sim.outer import OuterLoop
from twr.sim.plant import Plant
from twr.sim.run import (
    RunResult,
    make_plant,
    reference_violations,
    scenario_law,
    simulate,
    write_log_csv,
)


def tracking_controller(scenario, plant=None, reference=None):
    """Returns :func:`twr.sim.run.scenario_law` for ``plant`` (default: the kinematic one)."""
    return scenario_law(scenario, plant if plant is not None else make_plant("kinematic", scenario))


__all__ = [
    "OuterLoop", "Plant", "RunResult", "make_plant", "reference_violations", "scenario_law",
    "simulate", "tracking_controller", "write_log_csv",
]  # fmt: skip
