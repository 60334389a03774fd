"""``twr bench loop-cost``: where a 20 s paper-1 run's time goes.

Three timings of the same run, back to back in each repeat, all on a plant built
beforehand:

- compiled: ``twr.simulate`` with the scenario's built-in law, the whole outer loop in
  one compiled call (:mod:`twr.sim.compiled`);
- Python loop: the same with an ``on_update`` callback that does nothing, which keeps the
  outer loop in Python (the law called at every update) while each period's inner loop
  and physics stay one compiled call;
- physics: the run's own motor controls replayed open-loop by ``mujoco.rollout``
  (:func:`twr.bench.physics.replay_steps_per_second`): what MuJoCo alone costs.

Below the table: the first call of a compiled function in a fresh process
(:func:`twr.bench.process.first_compiled_call_seconds`).
"""

from __future__ import annotations

import time
from types import SimpleNamespace
from typing import Any

from twr.bench import process, report
from twr.bench.physics import replay_steps_per_second
from twr.bench.registry import Log

SCENARIO = "paper-1"


def timed(scenario: Any, plant: Any, **kw: Any) -> float:
    """Returns the wall time, s, of one ``twr.simulate`` of ``scenario`` on ``plant``."""
    import twr

    t = time.perf_counter()
    twr.simulate(scenario, plant=plant, **kw)
    return time.perf_counter() - t


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: a row per run, and the first compiled call."""
    import twr

    scenario = twr.load_scenario(SCENARIO)
    plant = twr.make_plant("mujoco", scenario)
    steps = round(scenario.duration / scenario.simulation.timestep)

    def nothing(*_: Any) -> None:
        pass

    timed(scenario, plant)  # warm-up: imports, the kernels' cache
    rows = []
    for i in range(o.repeats):
        compiled = timed(scenario, plant)
        stepped = timed(scenario, plant, on_update=nothing)
        physics = steps / replay_steps_per_second(scenario, repeats=1)
        rows.append(
            (
                i + 1,
                f"{1e3 * compiled:.0f}",
                f"{1e3 * stepped:.0f}",
                f"{1e3 * physics:.0f}",
                f"{physics / compiled:.2f}",
                f"{physics / stepped:.2f}",
            )
        )
        log(f"run {i + 1}/{o.repeats}: {1e3 * compiled:.0f} ms")
    first = process.first_compiled_call_seconds()
    return (
        f"20 s {SCENARIO} on a plant built beforehand, ms; physics / run is the share of "
        "the run's time MuJoCo itself takes.\n\n"
        + report.table(
            (
                "run",
                "compiled",
                "Python loop",
                "physics (replay)",
                "physics / compiled",
                "physics / Python loop",
            ),
            rows,
        )
        + f"\n\nFirst call of a compiled function in a fresh process, its code cached: "
        f"{1e3 * first:.0f} ms."
    )
