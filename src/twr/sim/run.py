"""One run: a scenario, a plant and a tracking law, from the start to the metrics.

:func:`simulate` builds the plant and the law the scenario asks for (or takes the
caller's), warns about what cannot go well before it starts (a reference beyond the
robot's limits, a reference out of reach within the run), runs the outer loop
(:class:`twr.sim.outer.OuterLoop`) to the end or the fall, and returns the log and the
metrics.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twr.config import PLANTS, Scenario
from twr.control.feasibility import reference_violations as _violations
from twr.control.laws import KINDS, heading_gain_limit, make_controller
from twr.control.observation import Controller, ReferenceView, Shaper
from twr.control.reach import closest_shortfall
from twr.core import timing
from twr.core.errors import ConfigError, TwrWarning
from twr.core.kinematics import Array
from twr.sim.kinematic import KinematicPlant
from twr.sim.metrics import SETTLING_POSITION_M
from twr.sim.outer import OuterLoop
from twr.sim.plant import Plant
from twr.sim.runlog import LOG_COLUMNS, UNITS
from twr.sim.runlog import write_log_csv as _write_log


@dataclass
class RunResult:
    """A finished run.

    Attributes
    ----------
    scenario
        The scenario that ran.
    plant
        The plant's name (``"mujoco"``, ``"kinematic"``, ...).
    log
        One array per column of :data:`twr.sim.runlog.LOG_COLUMNS`, one row per outer
        update plus the final state; units in :attr:`units`.
    metrics
        The metrics JSON's keys (:data:`twr.sim.metrics.METRIC_KEYS`, docs/cli.md).
    extras
        ``fall_reason`` (text) and ``infeasible`` (the reference's violations, one line each).
    """

    scenario: Scenario
    plant: str
    log: dict[str, Array]
    metrics: dict[str, Any]
    extras: dict[str, Any] = field(default_factory=dict)

    units = {c: UNITS.get(c, "m") for c in LOG_COLUMNS}
    """The unit of each log column."""

    @property
    def fell(self) -> bool:
        """Returns whether the robot fell."""
        return bool(self.metrics["fell"])

    @property
    def verdict(self) -> str:
        """Returns the run's verdict: TRACKING, NOT CONVERGED, LOST or FELL."""
        return str(self.metrics["verdict"])


def make_plant(name: str, scenario: Scenario, *, shaper: Shaper | None = None) -> Plant:
    """Returns a fresh plant of that name (:data:`PLANTS`) for the scenario.

    ``shaper`` replaces the balancing plant's stock command shaper; the kinematic plant,
    which executes its commands exactly, takes none.
    """
    if name == "kinematic":
        if shaper is not None:
            raise ConfigError("shaper", "the kinematic plant executes commands exactly: no shaper")
        c = scenario.controller
        return KinematicPlant(scenario.simulation.timestep, v_max=c.v_max, w_max=c.w_max)
    if name == "mujoco":
        from twr.sim.balancing import BalancingPlant  # imports MuJoCo only when used

        if shaper is None:
            return BalancingPlant(scenario)
        return BalancingPlant(scenario, shaper=shaper)
    raise ConfigError("plant", f"unknown {name!r}; allowed: {', '.join(PLANTS)}")


def scenario_law(scenario: Scenario, plant: Plant) -> Controller:
    """Returns the scenario's tracking law (``[controller]``), fitted to ``plant``.

    A plant that cannot accelerate at will gives the braking bound; one with a response
    of its own (``response_delays``) gives the heading gain's limit; ``preview`` also
    takes the plant's response delays and, where the acceleration is limited, a window
    (``controller.preview_s``, or the time to reach ``v_max`` at the lean limit);
    ``lean`` the plant's acceleration limit and ``lean_model``.
    """
    c = scenario.controller
    limits = plant.limits
    period = timing.rate_steps(c.rate_hz, plant.timestep, "controller.rate_hz") * plant.timestep
    delays = plant.response_delays()
    speed_delay, yaw_delay = delays if delays is not None else (0.0, 0.0)
    heading_gain = heading_gain_limit(period, yaw_delay) if delays is not None else math.inf
    own = {}
    if c.kind == "preview":
        window = 0.0
        if math.isfinite(limits.accel_max):
            window = c.preview_s if c.preview_s is not None else c.v_max / limits.accel_max
        own = {"window": window, "speed_delay": speed_delay, "yaw_delay": yaw_delay}
    if c.kind == "lean":
        own = {"accel": limits.accel_max, "lean": plant.lean_model()}
    return make_controller(
        c.kind, Q=c.Q, R=c.R, gains=c.gains, braking_accel=limits.braking_accel,
        heading_gain_max=heading_gain, **own,
    )  # fmt: skip


def reference_violations(scenario: Scenario, plant: Plant, reference: Any) -> list[str]:
    """Returns what of the run's reference ``plant`` cannot follow, a line each (empty:
    feasible): speeds, turn rates, rollover and speed changes beyond its limits."""
    return _violations(reference, scenario.duration, plant.limits)


def warn_before_run(
    scenario: Scenario, plant: Plant, reference: Any, *, stacklevel: int = 2
) -> list[str]:
    """Warns, one :class:`TwrWarning` line each, of what cannot go well in the run; returns
    the reference's violations (:func:`reference_violations`).

    Besides the violations: the scenario's tables the plant does not apply
    (:meth:`twr.sim.plant.Plant.ignores`), and a reference that TWR-A cannot reach within
    the run from its start at all, even at ``v_max`` and the plant's acceleration limit
    (:mod:`twr.control.reach`), so that the run cannot converge whatever the law.
    """
    ignored = plant.ignores(scenario)
    if ignored:
        warnings.warn(
            f"the {plant.name} plant ignores {', '.join(ignored)}", TwrWarning,
            stacklevel=stacklevel + 1,
        )  # fmt: skip
    violations = reference_violations(scenario, plant, reference)
    for line in violations:
        warnings.warn(f"reference infeasible {line}", TwrWarning, stacklevel=stacklevel + 1)
    limits = plant.limits
    dt = plant.timestep
    per_update = timing.rate_steps(scenario.controller.rate_hz, dt, "controller.rate_hz")
    steps = timing.run_steps(scenario.duration, dt)
    times = (timing.grid_time(k, dt) for k in range(0, steps + 1, per_update))
    short, when = closest_shortfall(
        reference, scenario.robot.start, scenario.robot.speed, times,
        v_max=limits.v_max, accel=limits.accel_max,
    )  # fmt: skip
    if short > SETTLING_POSITION_M:
        warnings.warn(
            f"reference out of reach: TWR-A cannot get within {SETTLING_POSITION_M:g} m of "
            f"TWR-B within the {scenario.duration:g} s run even at v_max = {limits.v_max:g} m/s "
            f"(still {short:.3g} m short at {when:g} s); the run cannot converge",
            TwrWarning,
            stacklevel=stacklevel + 1,
        )
    return violations


def law_name(controller: Controller) -> str:
    """Returns the name the metrics give a law: a built-in's kind, else its class name."""
    return getattr(controller, "kind", "") or type(controller).__name__


def law_steps(controller: Controller, scenario: Scenario, timestep: float) -> int:
    """Returns the physics steps per call of the law: at its own ``rate_hz`` if it has one
    (honoured, or refused with a ConfigError naming it), else ``controller.rate_hz``."""
    rate = getattr(controller, "rate_hz", None)
    if rate is None:
        return timing.rate_steps(scenario.controller.rate_hz, timestep, "controller.rate_hz")
    field_name = f"{law_name(controller)}.rate_hz"
    if isinstance(rate, bool) or not isinstance(rate, int | float):
        raise ConfigError(field_name, f"must be a number of Hz, got {rate!r}")
    return timing.rate_steps(rate, timestep, field_name)


def checked_command(u: Any, name: str) -> tuple[float, float, float]:
    """Returns a law's return value as (v m/s, w rad/s, a m/s^2; a = 0 when it gives two),
    or raises a ConfigError naming the law if it is not two or three finite numbers."""
    try:
        values = tuple(float(x) for x in u)
    except (TypeError, ValueError):
        values = ()
    if len(values) not in (2, 3):
        raise ConfigError(
            "controller", f"{name}.command must return (v m/s, w rad/s[, a m/s^2]), got {u!r}"
        )
    if not all(math.isfinite(x) for x in values):
        raise ConfigError("controller", f"{name}.command returned a non-finite command {u!r}")
    return values if len(values) == 3 else (*values, 0.0)


def simulate(
    scenario: Scenario,
    *,
    plant: str | Plant = "mujoco",
    controller: str | Controller | None = None,
    shaper: Shaper | None = None,
    progress: Callable[[float], None] | None = None,
    on_update: Callable[[float, Plant, Array], None] | None = None,
) -> RunResult:
    """Runs the scenario to its end (or the robot's fall) and returns log and metrics.

    Parameters
    ----------
    plant
        ``"mujoco"`` (the balancing robot), ``"kinematic"`` (the ideal unicycle) or a
        :class:`twr.sim.plant.Plant`.
    controller
        The tracking law: None for the scenario's ``[controller]``, a built-in kind
        (``"preview"``; the scenario's other controller settings apply), or any object
        with ``command(obs) -> (v m/s, w rad/s)`` (:class:`twr.control.observation.
        Controller`; optional ``reset()`` and ``rate_hz``).
    shaper
        A command shaper of one's own for the balancing plant
        (:class:`twr.control.observation.Shaper`); None for the stock one.
    progress
        Called with the fraction done, about 100 times per run.
    on_update
        Called at each outer update with (t, plant, posture of B) of the update's log row,
        the plant in its state at ``t``, before it advances; used to render.
    """
    wall0 = time.perf_counter()  # the run's cost includes designing the plant's inner loop
    if isinstance(controller, str):
        if controller not in KINDS:
            raise ConfigError("controller", f"unknown {controller!r}; allowed: {', '.join(KINDS)}")
        scenario = scenario.with_controller(kind=controller)
        controller = None
    if controller is not None and not callable(getattr(controller, "command", None)):
        raise ConfigError("controller", "needs a method command(obs) -> (v, w)")
    if isinstance(plant, str):
        plant_obj = make_plant(plant, scenario, shaper=shaper)
    elif shaper is not None:
        raise ConfigError("shaper", "give the shaper to the plant you pass in, not to simulate")
    else:
        plant_obj = plant
    reference = scenario.reference.build()
    # The law first: a law that cannot be designed is an error, with no warnings before it.
    law = controller if controller is not None else scenario_law(scenario, plant_obj)
    violations = warn_before_run(scenario, plant_obj, reference)
    name = law_name(law)
    per_update = law_steps(law, scenario, plant_obj.timestep)
    plant_obj.reset(np.asarray(scenario.robot.start, dtype=float), scenario.robot.speed)
    reset = getattr(law, "reset", None)
    if callable(reset):
        reset()
    loop = OuterLoop(
        plant_obj, reference, duration=scenario.duration, steps_per_update=per_update
    )
    _run(loop, law, name, progress, on_update)
    wall = time.perf_counter() - wall0
    log = loop.log()
    metrics = loop.metrics(
        log, scenario=scenario.name, controller=name, wall=wall, feasible=not violations
    )
    extras = {"fall_reason": plant_obj.fall_reason, "infeasible": violations}
    return RunResult(
        scenario=scenario, plant=plant_obj.name, log=log, metrics=metrics, extras=extras
    )


def _run(
    loop: OuterLoop,
    law: Controller,
    name: str,
    progress: Callable[[float], None] | None,
    on_update: Callable[[float, Plant, Array], None] | None,
) -> None:
    """Runs the outer loop to the end or the fall.

    Where the plant offers it (:meth:`twr.sim.plant.Plant.compiled_run`: a built-in law
    on the balancing robot), the updates between progress reports run in one compiled
    call, unless ``on_update`` must see every update; any other law is called from
    Python at each update.
    """
    report_every = max(1, (len(loop.rows) - 1) // 100)
    stretch = loop.plant.compiled_run(loop, law) if on_update is None else None
    while True:
        if stretch is not None:  # to the next report (or the end), in one compiled call
            stretch.run((loop.k // report_every + 1) * report_every if progress else len(loop.rows))
            if not (loop.plant.fell or loop.step >= loop.total_steps):
                if progress is not None:
                    progress(loop.step / loop.total_steps)
                continue
        loop.observe()
        if on_update is not None:  # the state of this update's row, before the plant advances
            on_update(loop.t, loop.plant, np.array(loop.pb))
        if loop.done:
            loop.act((math.nan, math.nan))
            return
        v, w, a = checked_command(law.command(loop.observation()), name)
        loop.act((v, w), a)
        if progress is not None and loop.k % report_every == 0:
            progress(loop.step / loop.total_steps)


def write_log_csv(result: RunResult, path: str) -> None:
    """Writes the run log as CSV with a header naming each column and its unit."""
    _write_log(result.log, path)


__all__ = [
    "ReferenceView", "RunResult", "make_plant", "scenario_law", "simulate", "write_log_csv",
]  # fmt: skip
