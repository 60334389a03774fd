"""Why the lean for a ramp is not taken from every change of the speed reference (twr.shaping).

The linearized along-track cascade of ``twr.shaping.along_track_damping`` (the paper's
along-track gain, the shaper's lead, the inner LQR on the reduced model), with a lean
reference from the derivative of the shaped speed, filtered over Tf:
v_f' = (v_ref - v_f) / Tf, a = G (v_ref - v_f) / Tf, and the inner reference
(theta_a a, 0, v_ref, 0) with the torque tau_a a (twr.balance.acceleration_trim). Prints
the smallest damping ratio of the loop for lean gains G (1 = the model's own trim): the
shaper's acceleration reference is zero for small signals, which keeps G = 0.

Usage: .venv/bin/python scripts/bench_lean_derivative.py
"""

import math

import numpy as np

import twr
from twr.shaping import LEAD_RATIO, unstable_pole
from twr.sim import make_plant
from twr.tracking import lqr_gain


def damping(balance, gain: float, lean_gain: float, filter_s: float) -> float:
    """Returns the smallest damping ratio of the cascade, state (s, z_1, lead q, v_f)."""
    a, b, k, dt = balance.A, balance.B, balance.command_gain, balance.dt
    theta_a, tau_a = balance.trim
    zero = unstable_pole(a, dt)
    decay = math.exp(-LEAD_RATIO * zero * dt)
    n = 4
    size = n + 3
    unit = np.eye(size)
    v_ref = gain * LEAD_RATIO * unit[n] + (1.0 - LEAD_RATIO) * unit[n + 1]
    rate = (v_ref - unit[n + 2]) / filter_s  # the filtered derivative of v_ref
    accel = lean_gain * rate
    s_ref = np.zeros((n, size))
    s_ref[0], s_ref[2] = theta_a * accel, v_ref
    u = np.outer([1.0, 1.0], tau_a * accel) - k @ (unit[:n] - s_ref)
    m = np.zeros((size, size))
    m[:n] = a @ unit[:n] + b @ u
    m[n] = unit[n] - dt * unit[2]
    m[n + 1] = decay * unit[n + 1] + (1.0 - decay) * gain * unit[n]
    m[n + 2] = unit[n + 2] + dt * rate
    eig = np.linalg.eigvals(m)
    poles = np.log(eig[np.abs(eig) > 1e-12].astype(complex)) / dt
    poles = poles[np.abs(poles) > 1e-9]
    return float(np.min(-poles.real / np.abs(poles)))


def main() -> None:
    balance = make_plant("mujoco", twr.load_scenario("paper-1")).balance
    gain = -lqr_gain(1.0, 0.0)[0][0, 0]  # the paper's along-track gain, 1/s
    print(f"along-track gain {gain:.2f} 1/s; smallest damping ratio (negative: unstable)")
    print("G      " + "".join(f"Tf {t:g} s  " for t in (0.05, 0.1, 0.3)))
    for lean_gain in (0.0, 0.3, 0.6, 1.0):
        row = "".join(f"{damping(balance, gain, lean_gain, t):+9.3f}  " for t in (0.05, 0.1, 0.3))
        print(f"{lean_gain:<5g}  {row}")


if __name__ == "__main__":
    main()
