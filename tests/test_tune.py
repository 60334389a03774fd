"""scripts/tune_q.py: the worked example of a search over the tracking law's Q weights."""

import importlib.util
from pathlib import Path

import twr
from twr import config as sc
from twr.control.laws import PAPER_Q

_SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "tune_q.py"


def _tune_q():
    spec = importlib.util.spec_from_file_location("tune_q", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_small_search_improves_on_the_papers_weights():
    # Nine 8 s runs of paper-1 on the balancing robot. The paper's weights leave 15 mm of
    # RMS error there; the search must find weights at least 10 % better (it finds 18 %
    # with this seed), a margin no rounding of the simulation could fake.
    scenario = sc.resolve("paper-1").replace(duration=8.0)
    q, best, paper = _tune_q().tune(scenario, iterations=2, population=4, seed=0)
    assert q != tuple(PAPER_Q)
    assert best < 0.9 * paper
    # The reported cost is the simulation's, checked by an independent run.
    again = twr.simulate(scenario.with_controller(Q=q)).metrics["rms_position_error_m"]
    assert again == best
    assert twr.simulate(scenario).metrics["rms_position_error_m"] == paper
