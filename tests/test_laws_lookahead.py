"""A look-ahead law written outside the package, as the README shows it, against feedforward."""

import math

import twr


class LookAhead:
    """A look-ahead law of your own: drive at the speed the reference will have
    ``ahead`` seconds from now, so that a robot that answers late brakes and starts early."""

    def __init__(self, ahead=0.5, gains=(2.0, 4.0, 4.0)):
        self.ahead = ahead  # s, about the balancing robot's speed lag
        self.k_x, self.k_y, self.k_psi = gains  # 1/s, 1/m^2, 1/s

    def command(self, obs):
        (xa, ya, pa), (xb, yb, pb) = obs.posture_a, obs.posture_b
        c, s = math.cos(pa), math.sin(pa)
        e_x = c * (xb - xa) + s * (yb - ya)  # along-track error, m
        e_y = -s * (xb - xa) + c * (yb - ya)  # cross-track error, m
        e_psi = math.atan2(math.sin(pb - pa), math.cos(pb - pa))  # heading error, rad
        v_ahead, _ = obs.reference.velocity(obs.t + self.ahead)  # m/s, `ahead` s from now
        v = v_ahead + self.k_x * e_x
        w = obs.w_b + obs.v_b * self.k_y * e_y + self.k_psi * math.sin(e_psi)
        return v, w


def test_a_look_ahead_law_of_your_own_beats_feedforward_on_stop_and_go():
    # stop-go: 0.8 m/s, a 3 s stop, then on again in a turn, on the balancing robot.
    # Its speed follows its command about half a second late (the mean delay of its
    # speed response), so feedforward, which answers the stop as it comes, overshoots
    # it by that lag times 0.8 m/s plus its braking distance. Braking that lag early
    # removes the first term, the larger: on the largest position error the look-ahead
    # law is several times better than feedforward (measured 0.064 m against 0.456 m;
    # 0.12 m or less for any look-ahead from 0.4 to 0.6 s). Half is the margin asked.
    # It is not luck: the run is deterministic, and the same law not looking ahead
    # (ahead = 0) stays above half of feedforward's error, so reading the reference
    # ahead is what wins, not the law's gains.
    scenario = twr.load_scenario("stop-go")
    ff = twr.simulate(scenario.with_controller(kind="feedforward"), plant="mujoco").metrics
    mine = twr.simulate(scenario, plant="mujoco", controller=LookAhead()).metrics
    blind = twr.simulate(scenario, plant="mujoco", controller=LookAhead(ahead=0.0)).metrics
    assert mine["controller"] == "LookAhead" and not mine["fell"]
    assert mine["max_position_error_m"] < 0.5 * ff["max_position_error_m"]
    assert blind["max_position_error_m"] > 0.5 * ff["max_position_error_m"]
