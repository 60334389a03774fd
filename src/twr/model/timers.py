"""MuJoCo's per-stage profiling timers, a process-wide switch.

MuJoCo's C library times nothing by default; its Python bindings install a clock
callback (``mjcb_time``) at import, so that ``MjData.timer`` fills. On this small model
the clock calls cost a noticeable share of every physics step, and twr reads no timer.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco

_default_timer: int | None = None  # the bindings' mjcb_time, kept to restore it
_setting_read = False


def mujoco_timers(enabled: bool) -> None:
    """Turns MuJoCo's per-stage profiling timers (``MjData.timer``) on or off, process-wide.

    The physics is the same either way; off, ``data.timer`` stays 0. ``enabled=True``
    puts the bindings' clock callback back.

    The first :class:`twr.model.robot.Robot` of a process turns them off if the
    environment has ``TWR_MUJOCO_TIMERS=0`` (and leaves them on if the library cannot be
    reached), which twr's programs set for themselves and their child processes
    (:func:`twr.cli.program_environment`; ``TWR_MUJOCO_TIMERS=1 twr ...`` keeps them); as
    a library twr leaves them alone unless asked.

    Raises
    ------
    OSError
        The ``libmujoco`` shared library of the bindings was not found.
    """
    global _default_timer
    callback = ctypes.c_void_p.in_dll(ctypes.CDLL(mujoco_library_path()), "mjcb_time")
    if _default_timer is None:
        _default_timer = callback.value or 0
    callback.value = (_default_timer or None) if enabled else None


def mujoco_library_path() -> str:
    """Returns the path of the ``libmujoco`` that the ``mujoco`` wheel loads."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    if not found:
        raise OSError(f"no libmujoco.so in {here}")
    return found[0]


def apply_timer_setting() -> None:
    """Applies ``TWR_MUJOCO_TIMERS=0`` from the environment, once per process."""
    global _setting_read
    if not _setting_read:
        _setting_read = True
        if os.environ.get("TWR_MUJOCO_TIMERS", "").strip() == "0":
            try:
                mujoco_timers(False)
            except (OSError, ValueError):  # no libmujoco.so to reach: timers stay on, no harm
                pass
