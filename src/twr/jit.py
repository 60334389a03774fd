"""The one place that compiles: numba's ``njit`` with an on-disk cache.

The inner control functions (command shaping, the LQI, the state read and the fall
checks) are plain Python on floats and small arrays, decorated with :func:`njit`.
numba compiles each on its first call and caches the machine code beside the source
(or in its user-wide cache where that is not writable), keyed on the source file, so
an edited function is compiled again on its next use with no extra step.

``NUMBA_DISABLE_JIT=1`` runs the same functions as ordinary Python: slower, with
results equal within rounding (``tests/test_kernel.py``). :data:`ENGINE` names the
mode, and every run's metrics record it.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable

import numba

ENGINE = "python" if numba.config.DISABLE_JIT else "jit"
"""``"jit"`` when the control functions run compiled, ``"python"`` under NUMBA_DISABLE_JIT=1."""

_NOTICE_AFTER_S = 1.0  # loading cached code takes a fraction of this; compiling, seconds


def njit(function: Callable) -> Callable:
    """Returns ``function`` compiled by numba (no Python objects inside), cached on disk."""
    return numba.njit(cache=True, nogil=True)(function)


def warm_up(compile_all: Callable[[], None]) -> None:
    """Calls ``compile_all`` (which calls each kernel once); says so on stderr if it compiles.

    Loading cached code is quick; compiling is not, so a notice appears only when the
    call is still running after a second.
    """
    if ENGINE != "jit":
        compile_all()
        return
    notice = threading.Timer(
        _NOTICE_AFTER_S,
        lambda: print("twr: compiling the control kernel, once...", file=sys.stderr, flush=True),
    )
    notice.daemon = True
    notice.start()
    try:
        compile_all()
    finally:
        notice.cancel()
