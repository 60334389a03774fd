"""The reference's own acceleration through the cascade: the laws feed it forward, the
shaper lets the ramp it describes pass its lead, and a smooth speed change leans from
its start."""

import numpy as np
import pytest

import twr
from twr.control.laws import make_controller
from twr.control.limits import CommandLimits
from twr.control.observation import Observation
from twr.control.shaping import CommandShaper, lead_coefficients
from twr.core import reference as ref
from twr.sim.run import make_plant

_LIMITS = CommandLimits(2.0, 3.0, 1.38, 0.69, 2.8, 200.0)


def test_a_fed_forward_ramp_passes_the_lead_and_an_unannounced_one_is_led():
    # A command ramping at a = 0.5 m/s^2, 0.2 m/s^2 under the slew. Announced (a_cmd = a)
    # the shaped reference is the ramp itself once the lead has settled (its pole's time
    # constant is 22 ms: 1 s is 45 of them); unannounced it runs ahead by the lead's
    # steady ramp lead, (g - 1) d a dt / (1 - d) of its discrete form.
    dt, zero, a = 0.002, 9.09, 0.5
    decay, gain = lead_coefficients(zero, 5.0, dt)
    for announced in (True, False):
        shaper = CommandShaper(_LIMITS, dt, lead_zero=zero)
        shaper.reset(0.3)
        for k in range(500):
            v_cmd = 0.3 + a * k * dt
            v_ref, _ = shaper.step(v_cmd, 0.0, a if announced else 0.0)
        lead = 0.0 if announced else (gain - 1.0) * decay * a * dt / (1.0 - decay)
        assert v_ref - v_cmd == pytest.approx(lead, abs=1e-12)
    # The continuous lead's (1 - 1/r) a / w_z, less the half step a sampled lag loses
    # (w_p dt / 2 = 4.5 % of it).
    assert lead == pytest.approx(0.8 * a / zero, rel=0.05)


def _ramp():
    return ref.Reference((0.0, 0.0, 0.0), (
        ref.Segment(1.0, 0.3, 0.2), ref.Segment(2.0, 0.3, 0.2, v_end=1.1),
    ))  # fmt: skip


@pytest.mark.parametrize("kind", ["feedforward", "scheduled", "kanayama", "lean"])
def test_laws_that_follow_the_reference_feed_its_acceleration(kind):
    # On the ramp (0.4 m/s^2, turning) each law's command carries the reference's
    # acceleration; the paper's law, whose u_q is fixed, carries none. (lean without a
    # lean model feeds its plan's acceleration as it is: the reference's, here.)
    r = _ramp()
    for t, a in ((0.5, 0.0), (1.5, 0.4), (2.9, 0.4), (4.0, 0.0)):
        x, y, psi, v, w = r.state(t)
        obs = Observation(t, (x, y, psi), (x, y, psi), v, w, r, r.acceleration(t))
        assert make_controller(kind).command(obs)[2] == pytest.approx(a, abs=1e-12)
        assert make_controller("paper").command(obs)[2] == 0.0


def test_a_smooth_speed_change_leans_from_its_start():
    # sine-speed: 1 - 0.5 cos(2 pi t / 4 s) m/s as ramps. Feedforward with the reference's
    # acceleration leans as each ramp begins and keeps within 3 cm after the first
    # period; told nothing of it (the same law, its acceleration zeroed) the robot
    # leans only once a speed error has built, more than 3 times further behind.
    scenario = twr.load_scenario("sine-speed").with_controller(kind="feedforward")
    plant = make_plant("mujoco", scenario)
    led = twr.simulate(scenario, plant=plant)

    class Unannounced:
        def __init__(self, law):
            self.law = law

        def command(self, obs):
            return self.law.command(obs)[:2]

    law = twr.scenario_law(scenario, make_plant("mujoco", scenario))
    late = twr.simulate(scenario, controller=Unannounced(law))

    def worst(result):
        error = np.hypot(result.log["e_x"], result.log["e_y"])
        return float(error[result.log["t"] >= 4.0].max())

    assert not led.fell and worst(led) <= 0.03 and worst(late) > 3 * worst(led)
