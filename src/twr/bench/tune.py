"""``twr bench tune``: a cross-entropy search over the tracking law's Q weights, through
``twr.simulate``; a worked example of tuning a law with the public API.

The cost of a weight is the run's RMS position error (m; a fall or lost tracking costs
infinity). The search draws log10(Q) from a normal distribution that starts at the
paper's weights (eq. (53)) with :data:`SPREAD_DECADES` of spread, keeps the best quarter
of each population and refits the distribution to them; the paper's own weights are
evaluated first, so the best found is never worse. R stays the paper's: only the ratio
of Q to R matters to the gain.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from twr.bench import report
from twr.bench.registry import Log
from twr.core.errors import ConfigError

SPREAD_DECADES = 0.5
"""Standard deviation of the first population's log10(Q)."""

_SPREAD_FLOOR = 0.05  # decades added to each refit: the search never collapses to a point


def paper_q() -> tuple[float, float, float]:
    """Returns the paper's Q (eq. (53))."""
    from twr.control.laws import PAPER_Q  # the paper's weights, where the laws keep them

    return tuple(PAPER_Q)


def cost(scenario: Any, q: tuple[float, float, float]) -> float:
    """Returns the RMS position error (m) of ``scenario`` with the weights ``q``."""
    import twr

    m = twr.simulate(scenario.with_controller(Q=q)).metrics
    return math.inf if m["fell"] or m["tracking_lost"] else m["rms_position_error_m"]


def tune(scenario: Any, iterations: int, population: int, seed: int = 0, log: Log = print):
    """Returns (best Q, its cost, the paper's cost)."""
    rng = np.random.default_rng(seed)
    start = paper_q()
    mean, spread = np.log10(start), np.full(3, SPREAD_DECADES)
    paper = cost(scenario, start)
    best_q, best = start, paper
    elite = max(2, population // 4)
    for i in range(iterations):
        samples = rng.normal(mean, spread, size=(population, 3))
        costs = []
        for s in samples:
            q = tuple(float(v) for v in 10.0**s)
            c = cost(scenario, q)
            costs.append(c)
            if c < best:
                best_q, best = q, c
        order = np.argsort(costs)[:elite]
        mean, spread = samples[order].mean(axis=0), samples[order].std(axis=0) + _SPREAD_FLOOR
        log(f"iteration {i + 1}/{iterations}: best {best:.4f} m")
    return best_q, best, paper


def _scenario(o: SimpleNamespace) -> Any:
    import twr
    from twr.config import with_model  # a model name or path, as `twr run --model`

    def named(option: str, exc: ConfigError) -> ConfigError:
        return ConfigError(option, str(exc).removeprefix(f"{exc.field}: "))

    try:
        scenario = twr.load_scenario(o.scenario)
    except ConfigError as exc:
        raise named("--scenario", exc) from None
    if o.duration is not None:
        scenario = scenario.replace(duration=o.duration)
    if o.model is not None:
        try:
            scenario = with_model(scenario, o.model)
        except ConfigError as exc:
            raise named("--model", exc) from None
    return scenario


def run(o: SimpleNamespace, log: Log) -> str:
    """Returns the section's body: the paper's weights and the best found."""
    scenario = _scenario(o)
    q, best, paper = tune(scenario, o.iterations, o.population, o.seed, log)
    runs = 1 + o.iterations * o.population
    rows = [
        ("the paper's (eq. (53))", ", ".join(f"{v:g}" for v in paper_q()), f"{paper:.4g} m"),
        ("best found", ", ".join(f"{v:.4g}" for v in q), f"{best:.4g} m"),
    ]
    return (
        f"{scenario.name}, {scenario.duration:g} s on the balancing robot, {runs} runs; R the "
        "paper's.\n\n" + report.table(("Q", "weights", "RMS position error"), rows)
    )
