"""Inner-loop state estimation from a simulated IMU and wheel encoders.

The balance law needs the reduced state :data:`twr.model.robot.BALANCE_STATE` = (pitch
rad, pitch rate rad/s, forward velocity m/s, yaw rate rad/s). A real robot does not know
it: it has a gyro and an accelerometer on the chassis (the ``imu`` site) and an
encoder on each wheel (angle relative to the chassis), which the plant reads with
their imperfections (:class:`twr.sim.sensors.SensorReader`). The estimators here turn
those measurements into a state estimate with the NOMINAL robot's parameters (rolling
radius, track width, linear model), never the simulated robot's: a mismatched robot is
misread exactly as a real one would be.

Measurement vector (SI, chassis frame): :data:`MEASUREMENT`.

Two estimators, both pure arithmetic of ``dt`` (no MuJoCo):

``complementary``
    pitch :math:`\\hat\\theta \\leftarrow \\alpha(\\hat\\theta + \\omega_y\\,dt)
    + (1-\\alpha)\\,\\operatorname{atan2}(-a_x, a_z)`, :math:`\\alpha = \\tau/(\\tau+dt)`;
    pitch rate :math:`\\omega_y`; forward velocity from the encoder increments
    plus the pitch rate (the encoders turn with the chassis), low-passed with
    :data:`VELOCITY_TAU`; yaw rate :math:`\\omega_z / \\cos\\hat\\theta`.
``kalman``
    a steady-state Kalman filter on the nominal discrete model of the balance
    loop (the same ``A, B`` its LQR was designed on) augmented with the wheel
    travel ``p`` (m) and heading change ``psi`` (rad), so that the quantized
    encoder ANGLES, not their noisy differences, are the measurements:
    ``r phi_mean = p - r theta`` and ``r (phi_r - phi_l) / b = psi``.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from twr.core.errors import ConfigError, DesignError

MEASUREMENT = (
    "gyro_x", "gyro_y", "gyro_z",  # rad/s, chassis frame
    "accel_x", "accel_y", "accel_z",  # m/s^2, specific force, chassis frame
    "left_wheel_angle", "right_wheel_angle",  # rad, relative to the chassis
)  # fmt: skip
"""Order of the measurement vector the estimators take (:class:`twr.sim.sensors.SensorReader`)."""

GYRO, ACCEL, ENCODERS = slice(0, 3), slice(3, 6), slice(6, 8)
"""Slices of :data:`MEASUREMENT`: the gyro, the accelerometer and the two encoders."""

VELOCITY_TAU = 0.02
"""Time constant of the complementary filter's velocity low-pass, s: it smooths the
quantization steps of encoder counts differenced at the inner rate while staying short
against the rise of the speed loop, so that the loop barely sees its lag."""

# Kalman process noise, std per inner update of each augmented state: what the
# nominal linear model does not know (pushes, slope, contact slip, mismatch).
_KF_PROCESS_STD = (1e-4, 0.05, 0.01, 0.05, 1e-4, 1e-4)  # rad, rad/s, m/s, rad/s, m, rad
_ACC_TILT_STD = 0.02
"""Std of the acceleration-corrected accelerometer tilt as a pitch measurement, rad:
what the nominal model's acceleration misses (tyre slip, pushes, mismatch)."""
_FLOOR_STD = 1e-4  # smallest measurement std, keeps the filter well posed with ideal sensors


def accel_pitch(accel: np.ndarray) -> float:
    """Returns the pitch the specific force would have at rest, rad (gravity only)."""
    return math.atan2(-accel[0], accel[2])


class ComplementaryEstimator:
    """Complementary pitch filter plus encoder odometry (module docstring).

    Parameters
    ----------
    dt : float
        Update period, s.
    tau : float
        Pitch crossover time constant, s: below 1/tau the accelerometer, above the gyro.
    wheel_radius, track_width : float
        Nominal rolling radius and track width, m.
    gravity : float
        The model's gravity, m/s^2.
    imu_height : float
        Height of the IMU above the axle, m.
    """

    def __init__(
        self,
        *,
        dt: float,
        tau: float,
        wheel_radius: float,
        track_width: float,
        gravity: float,
        imu_height: float = 0.0,
    ):
        self.dt = dt
        self._g = gravity
        self._tau = tau
        self._alpha = tau / (tau + dt)
        self._beta = VELOCITY_TAU / (VELOCITY_TAU + dt)
        self._r = wheel_radius
        self._b = track_width
        self._l = imu_height
        self.reset()

    def reset(self, speed: float = 0.0) -> None:
        """Starts upright at ``speed`` m/s."""
        self._pitch = 0.0
        self._v = speed
        self._v_slow = speed
        self._rate_slow = 0.0
        self._last_mean_angle: float | None = None

    def update(self, z: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """Returns the estimated BALANCE_STATE from measurement ``z`` (torques unused)."""
        gx, gy, gz = z[GYRO]
        a = self._alpha
        mean_angle = 0.5 * (z[6] + z[7])
        if self._last_mean_angle is not None:
            # The encoders turn relative to the chassis: add the chassis pitch rate back.
            v_raw = self._r * ((mean_angle - self._last_mean_angle) / self.dt + gy)
            self._v = self._beta * self._v + (1.0 - self._beta) * v_raw
        self._last_mean_angle = mean_angle
        # The accelerometer also feels the forward acceleration and the IMU's lever arm,
        # f_x = a + l theta'' - g theta: low-passed at tau, LPF(a) = (v - LPF(v)) / tau,
        # so the correction needs no differentiation of the noisy encoder speed.
        self._v_slow = a * self._v_slow + (1.0 - a) * self._v
        self._rate_slow = a * self._rate_slow + (1.0 - a) * gy
        self._pitch = a * (self._pitch + gy * self.dt) + (1.0 - a) * accel_pitch(z[ACCEL])
        correction = ((self._v - self._v_slow) + self._l * (gy - self._rate_slow)) / (
            self._g * self._tau
        )
        pitch = self._pitch + correction
        return np.array([pitch, gy, self._v, gz / math.cos(pitch)])


class KalmanEstimator:
    """Steady-state Kalman filter on the nominal balance model (module docstring).

    Parameters
    ----------
    A, B : arrays (4, 4), (4, 2)
        Nominal discrete model of the balance loop over ``dt`` (the ``A, B`` of its design,
        :class:`twr.control.lqi.BalanceDesign`).
    dt : float
        Update period, s.
    gyro_noise, accel_noise : float
        Std of the gyro (rad/s) and accelerometer (m/s^2) noise per sample.
    encoder_counts : int
        Encoder counts per wheel revolution (0: ideal angles).
    wheel_radius, track_width : float
        Nominal rolling radius and track width, m.
    gravity : float
        The model's gravity, m/s^2.
    imu_height : float
        Height of the IMU above the axle, m.
    """

    def __init__(
        self,
        A: np.ndarray,  # noqa: N803
        B: np.ndarray,  # noqa: N803
        *,
        dt: float,
        gyro_noise: float,
        accel_noise: float,
        encoder_counts: int,
        wheel_radius: float,
        track_width: float,
        gravity: float,
        imu_height: float = 0.0,
    ):
        r, b = wheel_radius, track_width
        self._r, self._b, self._l, self._dt, self._g = r, b, imu_height, dt, gravity
        a = np.eye(6)
        a[:4, :4] = A
        a[4, 2] = dt  # p' = v
        a[5, 3] = dt  # psi' = yaw rate
        bb = np.zeros((6, 2))
        bb[:4] = B
        h = np.zeros((5, 6))
        h[0, 0] = 1.0  # accelerometer tilt -> pitch
        h[1, 1] = 1.0  # gyro y -> pitch rate
        h[2, 3] = 1.0  # gyro z -> yaw rate (upright)
        h[3, [4, 0]] = (1.0, -r)  # r * mean relative wheel angle = p - r theta
        h[4, 5] = 1.0  # r * (phi_r - phi_l) / b = psi
        quantum = 2.0 * math.pi / encoder_counts if encoder_counts else 0.0
        enc_std = r * quantum / math.sqrt(12.0)  # uniform quantization error
        std = np.array(
            [
                math.hypot(_ACC_TILT_STD, accel_noise / gravity),
                gyro_noise,
                gyro_noise,
                enc_std / math.sqrt(2.0),  # mean of two encoders
                enc_std * math.sqrt(2.0) / b,
            ]
        )
        rk = np.diag(np.maximum(std, _FLOOR_STD) ** 2)
        qk = np.diag(np.square(_KF_PROCESS_STD))
        try:
            p = scipy.linalg.solve_discrete_are(a.T, h.T, qk, rk)  # a priori covariance
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise DesignError(f"Kalman filter has no steady state ({exc})") from None
        self.gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + rk)
        rho = float(np.max(np.abs(np.linalg.eigvals((np.eye(6) - self.gain @ h) @ a))))
        if not rho < 1.0:
            raise DesignError(f"Kalman filter unstable (spectral radius {rho:.6f})")
        self._a, self._bb, self._h = a, bb, h
        self.reset()

    def reset(self, speed: float = 0.0) -> None:
        """Starts upright at ``speed`` m/s, at zero travel and heading change."""
        self._x = np.array([0.0, 0.0, speed, 0.0, 0.0, 0.0])
        self._started = False

    def update(self, z: np.ndarray, torques: np.ndarray) -> np.ndarray:
        """Returns the estimated BALANCE_STATE from ``z`` and the torques held since the last."""
        accel_lean = 0.0
        if self._started:
            prior = self._a @ self._x + self._bb @ torques
            # The accelerometer feels the model's forward and lever-arm accelerations too.
            dv, dq = (prior[2] - self._x[2]) / self._dt, (prior[1] - self._x[1]) / self._dt
            accel_lean = (dv + self._l * dq) / self._g
            self._x = prior
        self._started = True
        y = np.array(
            [
                accel_pitch(z[ACCEL]) + accel_lean,
                z[1],
                z[2],
                self._r * 0.5 * (z[6] + z[7]),
                self._r * (z[7] - z[6]) / self._b,
            ]
        )
        self._x = self._x + self.gain @ (y - self._h @ self._x)
        return self._x[:4].copy()


def make_estimator(
    kind: str,
    *,
    tau: float,
    gyro_noise: float,
    accel_noise: float,
    encoder_counts: int,
    A: np.ndarray,  # noqa: N803
    B: np.ndarray,  # noqa: N803
    dt: float,
    wheel_radius: float,
    track_width: float,
    gravity: float,
    imu_height: float = 0.0,
) -> ComplementaryEstimator | KalmanEstimator:
    """Returns the estimator ``kind`` (``complementary`` or ``kalman``) on the nominal robot."""
    robot = {"wheel_radius": wheel_radius, "track_width": track_width, "gravity": gravity,
             "imu_height": imu_height}  # fmt: skip
    if kind == "complementary":
        return ComplementaryEstimator(dt=dt, tau=tau, **robot)
    if kind == "kalman":
        noise = {"gyro_noise": gyro_noise, "accel_noise": accel_noise,
                 "encoder_counts": encoder_counts}  # fmt: skip
        return KalmanEstimator(A, B, dt=dt, **noise, **robot)
    raise ConfigError("estimator.kind", f"{kind!r} has no estimator")
