"""The one place that compiles: numba's ``njit`` with an on-disk cache.

The inner control functions (command shaping, the LQI, the state read and the fall
checks) are plain Python on floats and small arrays, decorated with :func:`njit`.
numba compiles each on its first call and caches the machine code beside the source
(or in its user-wide cache where that is not writable). numba keys a cached function on
its own file only, but a compiled kernel holds the code of every kernel it calls, from
whatever file: an edit to ``shape_command`` must recompile ``inner_update``. So the key
here is the content of every module of the package as well (:func:`package_stamp`):
any edited file of ``twr`` recompiles the kernels on their next use, with no extra step.

``NUMBA_DISABLE_JIT=1`` runs the same functions as ordinary Python: slower, with
results equal within rounding (``tests/test_kernel.py``). :data:`ENGINE` names the
mode, and every run's metrics record it.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import numba
from numba.core import caching

ENGINE = "python" if numba.config.DISABLE_JIT else "jit"
"""``"jit"`` when the control functions run compiled, ``"python"`` under NUMBA_DISABLE_JIT=1."""

_NOTICE_AFTER_S = 1.0  # loading cached code takes a fraction of this; compiling, seconds


_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def _file_digest(path: Path, mtime_ns: int, size: int) -> bytes:
    # mtime and size in the key: a file edited while the process runs is read again
    return hashlib.sha256(path.read_bytes()).digest()


def package_stamp() -> str:
    """Returns a digest of the content of every module of the ``twr`` package."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.glob("*.py")):
        stat = path.stat()
        digest.update(path.name.encode())
        digest.update(_file_digest(path, stat.st_mtime_ns, stat.st_size))
    return digest.hexdigest()


class _PackageStamped:
    """Adds :func:`package_stamp` to a numba cache locator's freshness stamp."""

    def get_source_stamp(self):
        return (super().get_source_stamp(), package_stamp())


def _stamped(locator: type) -> type:
    return type(f"Package{locator.__name__}", (_PackageStamped, locator), {})


class _CacheImpl(caching.CompileResultCacheImpl):
    # numba's own search order: NUMBA_CACHE_DIR, beside the source, the user-wide folder
    _locator_classes = [
        _stamped(caching.UserProvidedCacheLocator),
        _stamped(caching.InTreeCacheLocator),
        _stamped(caching.UserWideCacheLocator),
    ]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _CacheImpl


def njit(function: Callable) -> Callable:
    """Returns ``function`` compiled by numba (no Python objects inside), cached on disk.

    The cache entry is valid while the function's file and every module of the package
    are unchanged.
    """
    dispatcher = numba.njit(cache=True, nogil=True)(function)
    if ENGINE == "jit":
        dispatcher._cache = _FunctionCache(function)  # numba's Dispatcher.enable_caching
    return dispatcher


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
