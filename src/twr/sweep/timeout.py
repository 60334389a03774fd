"""A bound on one run's wall time that holds in any thread, as a Dask task's thread is."""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable
from typing import Any


class RunTimeout(Exception):
    """A run went on past ``--run-timeout``."""


def _set_async_exc(thread: int, exc: type[BaseException] | None) -> None:
    """Makes ``exc`` pending in ``thread``; None clears a pending one."""
    arg = ctypes.py_object(exc) if exc is not None else None  # None: NULL
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread), arg)


def call_with_timeout(fn: Callable[[], Any], timeout: float | None) -> Any:
    """Returns ``fn()``; raises RunTimeout if it runs longer than ``timeout`` s.

    A watchdog thread raises RunTimeout in the calling thread
    (``PyThreadState_SetAsyncExc``), which works in any thread, as a Dask worker's
    task thread is (a signal alarm reaches only a process's main thread). The
    exception lands at the run's next Python instruction: a run stuck inside one
    C call (a single ``mj_step``) is stopped when that call returns.
    """
    if timeout is None:
        return fn()
    thread = threading.get_ident()
    lock = threading.Lock()
    state = {"armed": True, "fired": False}

    def fire() -> None:
        with lock:
            if state["armed"]:
                state["armed"], state["fired"] = False, True
                _set_async_exc(thread, RunTimeout)

    timer = threading.Timer(timeout, fire)
    timer.daemon = True
    try:
        timer.start()
        try:
            return fn()
        finally:
            with lock:
                state["armed"] = False
                if state["fired"]:
                    _set_async_exc(thread, None)  # clears it if it has not landed yet
            timer.cancel()
    except RunTimeout:
        pass
    raise exceeded(timeout)


def exceeded(timeout: float) -> RunTimeout:
    """Returns the exception of a run that went on past ``timeout`` s."""
    return RunTimeout(f"run exceeded --run-timeout {timeout:g} s")
