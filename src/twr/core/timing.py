"""Time on the physics grid: the one answer to "how many physics steps make this period".

Every rate of a run (the outer tracking loop, the inner balance loop, a law's own rate,
a push's start and length, the run's duration) is turned into whole physics steps
here, so that all of them agree on where the grid lies.
"""

from __future__ import annotations

import math

from twr.core.errors import ConfigError

_RTOL = 1e-6  # a period within this share of a whole number of steps is that number


def steps_in(period: float, timestep: float, field: str = "period") -> int:
    """Returns the whole number of physics steps of ``timestep`` s in ``period`` s.

    Raises
    ------
    ConfigError
        Naming ``field``, if ``period`` is not a positive whole number of steps.
    """
    period, timestep = float(period), float(timestep)
    if not (math.isfinite(period) and period > 0.0 and math.isfinite(timestep) and timestep > 0):
        raise ConfigError(field, f"must be a positive finite period, got {period:g} s")
    n = round(period / timestep)
    if n < 1 or abs(period / timestep - n) > _RTOL * max(1, n):
        raise ConfigError(
            field, f"period {period:g} s must be a whole number of physics steps of {timestep:g} s"
        )
    return n


def rate_steps(rate_hz: float, timestep: float, field: str = "rate_hz") -> int:
    """Returns the physics steps per period of a loop running at ``rate_hz``."""
    rate = float(rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise ConfigError(field, f"must be a positive finite rate in Hz, got {rate_hz!r}")
    try:
        return steps_in(1.0 / rate, timestep, field)
    except ConfigError:
        raise ConfigError(
            field,
            f"period must be a whole number of physics steps of {timestep:g} s, got {rate:g} Hz",
        ) from None


def nearest_steps(duration: float, timestep: float) -> int:
    """Returns the physics steps nearest to ``duration`` s (0 for a duration under half a step).

    For times that need not lie on the grid, such as a push's start: it starts at the
    step nearest to it.
    """
    return round(float(duration) / float(timestep))


def run_steps(duration: float, timestep: float) -> int:
    """Returns the physics steps of a run of ``duration`` s (at least one)."""
    return max(1, nearest_steps(duration, timestep))


def update_grid(duration: float, timestep: float, rate_hz: float) -> tuple[int, int, int]:
    """Returns (physics steps per outer update, physics steps of the run, outer updates).

    The last update may be shorter than the others when the duration is not a whole
    number of outer periods.
    """
    per_update = rate_steps(rate_hz, timestep, "controller.rate_hz")
    total = run_steps(duration, timestep)
    return per_update, total, -(-total // per_update)  # ceiling


def grid_time(steps: int, timestep: float) -> float:
    """Returns the time of physics step ``steps``, s, rounded so that segment ends land on it."""
    return round(steps * timestep, 9)
