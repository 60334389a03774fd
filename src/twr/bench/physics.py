"""Physics steps per second: of MuJoCo alone on the shipped robot, and of a closed loop.

- :func:`bare_steps_per_second`: ``mujoco.mj_step(m, d, nstep=n)`` with zero control on
  ``models/scene.xml`` at 1 ms, the robot upright at rest ("a");
- :func:`replay_steps_per_second`: the wheel torques of one closed-loop run replayed
  open-loop by ``mujoco.rollout`` from the run's initial state ("a'"): a balancing,
  driving robot costs the contact solver more than one at rest, so a run against its own
  replay is what the controller and the loop cost;
- :func:`parallel_bare_scaling`: one bare process per core, all at once, over one alone
  ("a2"): what the cores give together, the ceiling of any sweep against "a";
- :func:`closed_loop_steps_per_second`: ``twr.simulate`` of a run on a plant built
  beforehand ("b"), so that its figure and a' cover the same steps and nothing else.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np


def bare_steps_per_second(steps: int = 20000) -> float:
    """Returns bare-physics steps/s: one ``mj_step(m, d, nstep=steps)`` with zero control."""
    import mujoco

    from twr.model.robot import Robot  # the shipped scene, by the model layer's loader

    robot = Robot()
    robot.model.opt.timestep = 0.001
    robot.reset()
    robot.data.ctrl[:] = 0.0
    t0 = time.perf_counter()
    mujoco.mj_step(robot.model, robot.data, nstep=steps)
    return steps / (time.perf_counter() - t0)


def recorded_run(scenario: Any, controller: Any = None) -> tuple[Any, np.ndarray, np.ndarray, Any]:
    """Runs ``twr.simulate`` on a balancing plant, recording what MuJoCo was given.

    Returns
    -------
    tuple
        (the plant, the full physics state before the first step, the motor controls of
        every physics step (steps, actuators), the full physics state after the last).

    The plant's stock shaper is replaced by a subclass that only calls it, which the plant
    runs from Python (the same arithmetic, so the same run), so that the world's steps
    are seen from Python: the controls are recorded before each call of
    :meth:`twr.sim.world.World.step`, and :func:`replay_steps_per_second` checks that the
    replay ends where the run did.
    """
    import mujoco

    import twr
    from twr.control.shaping import CommandShaper

    class Recorded(CommandShaper):  # runs in Python: its step is not the stock one
        def step(self, v_cmd: float, w_cmd: float) -> tuple[float, float]:
            return super().step(v_cmd, w_cmd)

    plant = twr.make_plant("mujoco", scenario)
    stock = plant.shaper
    plant.shaper = Recorded(
        stock.limits, stock.dt, lead_zero=stock.lead_zero, lead_ratio=stock.lead_ratio,
        ramp_time=stock.ramp_time,
    )  # fmt: skip
    m, d = plant.robot.model, plant.robot.data
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(m, kind))
    controls: list[np.ndarray] = []
    world = plant.world
    step = world.step

    def recording_step(n: int) -> None:
        if not controls:
            mujoco.mj_getState(m, d, start, kind)
        controls.extend([d.ctrl.copy()] * int(n))
        step(n)

    world.step = recording_step
    try:
        twr.simulate(scenario, plant=plant, controller=controller)
    finally:
        del world.step
    end = np.zeros_like(start)
    mujoco.mj_getState(m, d, end, kind)
    return plant, start, np.array(controls), end


def replay_steps_per_second(scenario: Any, controller: Any = None, repeats: int = 3) -> float:
    """Returns steps/s of the physics alone along one run of ``scenario`` (best of
    ``repeats`` replays).

    Raises
    ------
    RuntimeError
        If the open-loop replay does not end where the run ended (the physics is
        deterministic, so the recording missed a step or a control).
    """
    import mujoco
    from mujoco import rollout

    plant, start, controls, end = recorded_run(scenario, controller)
    m = plant.robot.model
    ctrl = controls[None]
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        states, _ = rollout.rollout(m, mujoco.MjData(m), start[None], ctrl)
        best = min(best, time.perf_counter() - t0)
    if not np.allclose(states[0, -1], end, rtol=0.0, atol=1e-9):
        raise RuntimeError("the open-loop replay left the closed-loop trajectory")
    return ctrl.shape[1] / best


_BARE = """
from twr.bench.physics import bare_steps_per_second
print(bare_steps_per_second(100000))
"""


def parallel_bare_scaling(processes: int | None = None) -> float:
    """Returns bare steps/s of ``processes`` (default: one per core) bare-physics processes
    at once over one process alone."""

    def run(n: int) -> float:
        procs = [
            subprocess.Popen([sys.executable, "-c", _BARE], stdout=subprocess.PIPE, text=True)
            for _ in range(n)
        ]
        return sum(float(p.communicate()[0]) for p in procs)

    return run(processes or os.cpu_count() or 1) / run(1)


def closed_loop_steps_per_second(scenario: Any, controller: Any = None) -> float:
    """Returns physics steps/s of ``twr.simulate(scenario)`` on a balancing plant built
    beforehand (its design is not timed), with the scenario's law or ``controller``."""
    import twr
    from twr.core import timing

    plant = twr.make_plant("mujoco", scenario)
    t0 = time.perf_counter()
    result = twr.simulate(scenario, plant=plant, controller=controller)
    wall = time.perf_counter() - t0
    return timing.nearest_steps(result.metrics["duration_s"], scenario.simulation.timestep) / wall
