"""The README's Python example runs as printed, and its look-ahead law beats feedforward."""

import re
from pathlib import Path

import twr

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> dict:
    text = README.read_text()
    section = text[text.index("## Use from Python") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    return namespace


def test_the_look_ahead_law_of_the_readme_beats_feedforward_on_stop_and_go(capsys):
    # stop-go: 0.8 m/s, a 3 s stop, then on again in a turn, on the balancing robot. Its
    # speed follows its command about half a second late (the mean delay of its speed
    # response), so feedforward, which answers the stop as it comes, overshoots it by
    # that lag times 0.8 m/s plus its braking distance. Braking that lag early removes
    # the first term, the larger: on the largest position error the look-ahead law is
    # better than half of feedforward's. It is not luck: the run is deterministic, and
    # the same law not looking ahead (ahead = 0) stays above half of feedforward's
    # error, so reading the reference ahead is what wins, not the law's gains.
    namespace = _example()
    feedforward, mine = namespace["result"].metrics, namespace["mine"].metrics
    assert mine["controller"] == "LookAhead" and feedforward["controller"] == "feedforward"
    assert not mine["fell"] and mine["max_position_error_m"] < 0.5 * feedforward[
        "max_position_error_m"
    ]
    blind = twr.simulate(namespace["scenario"], controller=namespace["LookAhead"](ahead=0.0))
    assert blind.metrics["max_position_error_m"] > 0.5 * feedforward["max_position_error_m"]
    assert namespace["shorter"].duration == 10.0
    assert namespace["shorter"].controller.kind == "preview"
    assert "LookAhead" in capsys.readouterr().out
