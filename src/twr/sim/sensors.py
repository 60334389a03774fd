"""What the controllers measure of the simulated robot, made real.

- :class:`SensorReader`: the IMU and wheel encoders the state estimators
  (:mod:`twr.control.estimator`) read, in the order of
  :data:`twr.control.estimator.MEASUREMENT`, with noise, quantization and latency;
- :class:`PoseNoise`: the noise on the posture the tracking law sees.

MuJoCo's own MJCF sensor ``noise`` is not applied by ``mj_step``, so the noise is added
here, from the run's generator.
"""

from __future__ import annotations

import math
from collections import deque

import mujoco
import numpy as np

from twr.config import SensorsConfig
from twr.control.estimator import ACCEL, ENCODERS, GYRO, MEASUREMENT
from twr.core.errors import ConfigError
from twr.core.kinematics import Array, wrap_angle
from twr.model.contract import SENSORS


class SensorReader:
    """The IMU and encoders of the simulated robot, with the scenario's imperfections.

    Parameters
    ----------
    model, data
        The MuJoCo model and data of the simulated robot (``robot.model``, ``robot.data``).
    sensors
        Noise (std per sample), encoder counts per revolution, latency.
    dt
        Inner-loop period, s (the latency is a whole number of these).
    rng
        The run's random generator (seeded from the scenario's ``seed``).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        sensors: SensorsConfig,
        dt: float,
        rng: np.random.Generator,
    ):
        idx = []
        for name in SENSORS:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if i < 0:
                raise ConfigError("sensors", f"the model has no sensor named '{name}'")
            adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
            idx.extend(range(adr, adr + dim))
        if len(idx) != len(MEASUREMENT):
            raise ConfigError("sensors", "imu_gyro and imu_accel must be 3-axis sensors")
        self._idx = np.array(idx)
        self._data = data
        self._rng = rng
        self._std = np.zeros(len(MEASUREMENT))
        self._std[GYRO] = sensors.gyro_noise
        self._std[ACCEL] = sensors.accel_noise
        self._noisy = bool(np.any(self._std > 0))
        counts = sensors.encoder_counts
        self._quantum = 2.0 * math.pi / counts if counts else 0.0
        self.delay = round(sensors.latency_ms * 1e-3 / dt)
        self._buffer: deque[np.ndarray] = deque(maxlen=self.delay + 1)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forgets the latency buffer (call after the robot is reset); optionally a new rng."""
        self._buffer.clear()
        if rng is not None:
            self._rng = rng

    def read(self) -> np.ndarray:
        """Returns the measurement (:data:`MEASUREMENT`) of ``delay`` periods ago."""
        z = self._data.sensordata[self._idx]  # fancy indexing copies
        if self._noisy:
            z += self._std * self._rng.standard_normal(len(MEASUREMENT))
        if self._quantum:
            z[ENCODERS] = np.floor(z[ENCODERS] / self._quantum) * self._quantum
        self._buffer.append(z)
        return self._buffer[0]  # until the buffer fills, the oldest reading there is


class PoseNoise:
    """White noise on the posture the tracking law sees: ``(x, y)`` m and heading (rad).

    Parameters
    ----------
    sensors
        Its ``pose_noise_m`` and ``pose_noise_deg`` (standard deviations).
    """

    def __init__(self, sensors: SensorsConfig):
        self._sensors = sensors
        self._std = np.array(
            [sensors.pose_noise_m, sensors.pose_noise_m, math.radians(sensors.pose_noise_deg)]
        )

    @property
    def noisy(self) -> bool:
        """Returns whether :meth:`measure` adds any noise."""
        return self._sensors.pose_noisy

    def draws(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Returns the noise of ``n`` measurements, (n, 3) in (m, m, rad), drawn from ``rng``
        as ``n`` calls of :meth:`measure` would draw it (zeros when not noisy)."""
        if not self.noisy:
            return np.zeros((n, 3))
        return self._std * rng.standard_normal((n, 3))

    def measure(self, true: Array, rng: np.random.Generator) -> Array:
        """Returns the ``true`` posture plus the noise drawn from ``rng``, heading wrapped."""
        if not self.noisy:
            return true
        p = true + self._std * rng.standard_normal(3)
        p[2] = wrap_angle(p[2])
        return p
