"""Cross-entropy search over the tracking law's Q weights, through twr.simulate.

Usage: .venv/bin/python scripts/tune_q.py [--scenario paper-1] [--iterations 6]
       [--population 8] [--seed 0] [--duration S] [--model PATH]

The cost of a weight is the run's RMS position error (m; a fall or lost tracking
costs infinity). The search draws log10(Q) from a normal distribution that starts at
the paper's weights (eq. (53)) with 0.5 decades of spread, keeps the best quarter of
each population and refits the distribution to them; the paper's own weights are
evaluated first, so the best found is never worse. R stays the paper's: only the
ratio of Q to R matters to the gain. A worked example, not part of the package.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import twr
from twr import config as sc
from twr.control.laws import PAPER_Q


def cost(scenario: sc.Scenario, q: tuple[float, float, float]) -> float:
    """Returns the RMS position error (m) of ``scenario`` with the weights ``q``."""
    m = twr.simulate(scenario.with_controller(Q=q)).metrics
    return math.inf if m["fell"] or m["tracking_lost"] else m["rms_position_error_m"]


def tune(scenario: sc.Scenario, iterations: int, population: int, seed: int = 0):
    """Returns (best Q, its cost, the paper's cost)."""
    rng = np.random.default_rng(seed)
    mean, spread = np.log10(PAPER_Q), np.full(3, 0.5)
    paper = cost(scenario, PAPER_Q)
    best_q, best = tuple(PAPER_Q), paper
    elite = max(2, population // 4)
    for _ in range(iterations):
        samples = rng.normal(mean, spread, size=(population, 3))
        costs = []
        for s in samples:
            q = tuple(float(v) for v in 10.0**s)
            c = cost(scenario, q)
            costs.append(c)
            if c < best:
                best_q, best = q, c
        order = np.argsort(costs)[:elite]
        mean, spread = samples[order].mean(axis=0), samples[order].std(axis=0) + 0.05
    return best_q, best, paper


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper-1")
    p.add_argument("--iterations", type=int, default=6)
    p.add_argument("--population", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=None, help="override, s")
    p.add_argument("--model", default=None, help="robot MJCF or shipped model name")
    args = p.parse_args()
    scenario = twr.load_scenario(args.scenario)
    if args.duration is not None:
        scenario = scenario.replace(duration=args.duration)
    if args.model is not None:
        scenario = sc.with_model(scenario, args.model)
    q, best, paper = tune(scenario, args.iterations, args.population, args.seed)
    print(f"paper Q {PAPER_Q}: RMS position error {paper:.4f} m")
    print(f"best  Q ({q[0]:.4g}, {q[1]:.4g}, {q[2]:.4g}): {best:.4f} m")


if __name__ == "__main__":
    main()
