"""The public API a control engineer uses: built-in laws by name, a law's rate, its return value."""

import math

import numpy as np
import pytest

import twr
from twr.core.errors import ConfigError


def _short(name="paper-1", duration=2.0):
    return twr.load_scenario(name).replace(duration=duration)


def test_a_built_in_law_is_chosen_by_name():
    # The name runs the same law as the scenario edited to that kind: bitwise the same log.
    scenario = _short()
    by_name = twr.simulate(scenario, plant="kinematic", controller="preview")
    edited = twr.simulate(scenario.with_controller(kind="preview"), plant="kinematic")
    assert by_name.metrics["controller"] == "preview"
    for column in twr.LOG_COLUMNS:
        np.testing.assert_array_equal(by_name.log[column], edited.log[column])


def test_an_unknown_law_name_is_one_config_error():
    with pytest.raises(ConfigError, match=r"^controller: unknown 'lqg'; allowed: paper"):
        twr.simulate(_short(), plant="kinematic", controller="lqg")


class _Counting:
    """Stands still and counts its calls, with the times it was called at."""

    def __init__(self, rate_hz=None):
        if rate_hz is not None:
            self.rate_hz = rate_hz
        self.times = []

    def command(self, obs):
        self.times.append(obs.t)
        return 0.0, 0.0


def test_a_law_s_own_rate_is_honoured():
    # 2 s at 50 Hz on a 1 ms step: a call every 20 steps, at t = 0, 0.02, ..., 1.98 s
    # (none at the end: the last row logs the final state). The log has a row per call.
    law = _Counting(rate_hz=50.0)
    result = twr.simulate(_short(), plant="kinematic", controller=law)
    assert len(law.times) == 100
    np.testing.assert_allclose(np.diff(law.times), 0.02, atol=1e-12)
    assert len(result.log["t"]) == 101


def test_a_law_without_a_rate_runs_at_the_scenario_s():
    law = _Counting()
    twr.simulate(_short(), plant="kinematic", controller=law)
    assert len(law.times) == 200  # controller.rate_hz = 100 Hz for 2 s


@pytest.mark.parametrize("rate", [333.0, 0.0, -5.0, math.inf, "fast"])
def test_a_rate_off_the_physics_grid_is_refused_naming_the_law(rate):
    # 333 Hz is 3.003 physics steps of 1 ms: not a whole number, so it cannot be honoured.
    with pytest.raises(ConfigError, match=r"^_Counting\.rate_hz: "):
        twr.simulate(_short(), plant="kinematic", controller=_Counting(rate_hz=rate))


class _Returning:
    def __init__(self, value):
        self.value = value

    def command(self, obs):
        return self.value


@pytest.mark.parametrize("value", [1.0, (1.0,), (1.0, 2.0, 3.0, 4.0), "vw", None, (math.nan, 0.0)])
def test_a_wrong_return_value_is_one_config_error_naming_the_law(value):
    with pytest.raises(ConfigError) as err:
        twr.simulate(_short(), plant="kinematic", controller=_Returning(value))
    text = str(err.value)
    assert text.startswith("controller: _Returning.command ") and "\n" not in text


def test_an_object_without_command_is_refused():
    with pytest.raises(ConfigError, match=r"^controller: needs a method command\(obs\)"):
        twr.simulate(_short(), plant="kinematic", controller=object())


class _LookAhead:
    """Reads the reference one second ahead: the observation carries all of it."""

    def __init__(self):
        self.seen = []

    def command(self, obs):
        self.seen.append((obs.t, obs.reference.state(obs.t + 1.0)))
        return obs.v_b, obs.w_b


def test_a_law_sees_the_time_and_the_reference_ahead():
    # The state it is shown one second ahead is the reference's own at that time.
    scenario = _short()
    law = _LookAhead()
    twr.simulate(scenario, plant="kinematic", controller=law)
    reference = scenario.reference.build()
    for t, ahead in law.seen[::37]:
        assert ahead == reference.state(t + 1.0)


def test_a_shaper_is_refused_on_the_kinematic_plant():
    with pytest.raises(ConfigError, match=r"^shaper: "):
        twr.simulate(_short(), plant="kinematic", shaper=object())


def test_every_public_name_resolves():
    for name in twr.__all__:
        assert getattr(twr, name) is not None, name
