"""Where a 20 s paper-1 run's time goes: physics, the inner loop's own cost, the outer loop.

Usage: .venv/bin/python scripts/bench_loop_cost.py [REPEATS]   (BENCHMARKS.md, "Performance")

Wraps the plant's ``advance`` and ``mujoco.mj_step`` with clocks (which add a few
hundred ns per call) and prints, per run: the whole ``twr.simulate`` call, the time in
``mj_step``, the inner loop's own time (``advance`` less ``mj_step``) and the outer
loop's (the rest), and the first use of a compiled function in a fresh process.
"""

import subprocess
import sys
import time

import mujoco

import twr
from twr.sim.balancing import BalancingPlant

_FIRST_CALL = """
import time, numpy as np
from twr.model.robot import chassis_euler
t = time.perf_counter(); chassis_euler(np.eye(3).ravel()); print(time.perf_counter() - t)
"""


def main(repeats: int) -> None:
    scenario = twr.load_scenario("paper-1")
    clock, step = time.perf_counter, mujoco.mj_step
    for _ in range(repeats):
        plant = BalancingPlant(scenario)
        advance, spent = plant.advance, [0.0, 0.0]

        def timed_advance(v, w, n, advance=advance, spent=spent):
            t = clock()
            advance(v, w, n)
            spent[0] += clock() - t

        def timed_step(model, data, n=1, spent=spent):
            t = clock()
            step(model, data, n)
            spent[1] += clock() - t

        plant.advance, mujoco.mj_step = timed_advance, timed_step
        try:
            t = clock()
            twr.simulate(scenario, plant=plant)
            total = clock() - t
        finally:
            mujoco.mj_step = step
        inner, physics = spent[0] - spent[1], spent[1]
        print(
            f"simulate {1e3 * total:.0f} ms: mj_step {1e3 * physics:.0f} ms, inner loop "
            f"{1e3 * inner:.0f} ms, outer loop {1e3 * (total - spent[0]):.0f} ms"
        )
    first = subprocess.run([sys.executable, "-c", _FIRST_CALL], capture_output=True, text=True)
    print(f"first compiled call of a process (cached code): {1e3 * float(first.stdout):.0f} ms")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
