"""twr.bench.tune (`twr bench tune`): the worked example of a search over the tracking
law's Q weights."""

import twr
from twr import config as sc
from twr.bench import tune
from twr.control.laws import PAPER_Q


def test_a_small_search_improves_on_the_papers_weights():
    # Nine 8 s runs of paper-1 on the balancing robot, where the paper's weights leave
    # centimetres of RMS error: the search must find weights at least 10 % better, a margin
    # no rounding of the simulation could fake.
    scenario = sc.resolve("paper-1").replace(duration=8.0)
    q, best, paper = tune.tune(scenario, iterations=2, population=4, seed=0, log=lambda _: None)
    assert q != tuple(PAPER_Q)
    assert best < 0.9 * paper
    # The reported cost is the simulation's, checked by an independent run.
    again = twr.simulate(scenario.with_controller(Q=q)).metrics["rms_position_error_m"]
    assert again == best
    assert twr.simulate(scenario).metrics["rms_position_error_m"] == paper
