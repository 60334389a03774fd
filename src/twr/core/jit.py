"""The one place that compiles: numba's ``njit`` with an on-disk cache.

The inner control functions (command shaping, the LQI, the state read and the fall
checks) are plain Python on floats and small arrays, decorated with :func:`njit`.
numba compiles each on its first call and caches the machine code beside the source
(or in its user-wide cache where that is not writable). numba keys a cached function on
its own file only, but a compiled kernel holds the code of every kernel it calls, from
whatever file: an edit to ``shape_command`` must recompile ``inner_update``. So the key
here holds what a kernel takes from outside its file as well (:func:`callee_stamp`):
an edited kernel, or an edited file of a kernel it calls, is compiled again on its
next use, with no extra step; editing any other module (a tracking law) is not.

``NUMBA_DISABLE_JIT=1`` runs the same functions as ordinary Python: slower, with
results equal within rounding (``tests/test_kernel.py``). :data:`ENGINE` names the
mode, and every run's metrics record it.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import sys
import types
from collections.abc import Callable
from pathlib import Path

import numba
import numba.extending
from numba.core import caching, event

ENGINE = "python" if numba.config.DISABLE_JIT else "jit"
"""``"jit"`` when the control functions run compiled, ``"python"`` under NUMBA_DISABLE_JIT=1."""

COMPILE_NOTICE = "twr: compiling the control kernels (once: the machine code is cached)..."
"""The line :func:`warm_up` writes on stderr when numba compiles, not when it loads the cache."""


@functools.cache
def _file_digest(path: str, mtime_ns: int, size: int) -> bytes:
    # mtime and size in the key: a file edited while the process runs is read again
    return hashlib.sha256(Path(path).read_bytes()).digest()


def _source_digest(function: Callable) -> bytes:
    path = inspect.getfile(function)
    stat = os.stat(path)
    return _file_digest(path, stat.st_mtime_ns, stat.st_size)


def _names(code: types.CodeType) -> set[str]:
    """Returns the global and attribute names that ``code`` and its nested code read."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def callee_stamp(function: Callable) -> str:
    """Returns a digest of what numba compiles into ``function`` from outside its file.

    That is the source file of every kernel it calls, directly or through other
    kernels (:func:`kernel_ready` helpers included), and the value of every number,
    string or tuple it reads as a global (numba freezes globals into the machine code).
    With the function's own file, which numba checks itself, this decides whether its
    cached code is current.
    """
    digest = hashlib.sha256()
    seen: set[int] = set()

    def visit(fn: Callable) -> None:
        seen.add(id(fn))
        names = _names(fn.__code__)
        namespace = fn.__globals__
        values = [(name, namespace[name]) for name in sorted(names) if name in namespace]
        for _, module in list(values):
            if isinstance(module, types.ModuleType):  # kernel.attribute of a module
                values += [(n, getattr(module, n)) for n in sorted(names) if hasattr(module, n)]
        for name, value in values:
            callee = getattr(value, "py_func", None)  # a numba dispatcher
            if callee is None and getattr(value, _KERNEL_READY, False):
                callee = value  # compiled into the caller from its own source
            if callee is not None and id(callee) not in seen:
                digest.update(_source_digest(callee))
                visit(callee)
            elif isinstance(value, (bool, int, float, str, tuple)):
                digest.update(f"{name}={value!r};".encode())

    visit(function)
    return digest.hexdigest()


class _CalleeStamped:
    """Adds :func:`callee_stamp` to a numba cache locator's freshness stamp."""

    def __init__(self, py_func: Callable, py_file: str) -> None:
        super().__init__(py_func, py_file)
        self._twr_function = py_func

    def get_source_stamp(self):
        return (super().get_source_stamp(), callee_stamp(self._twr_function))


def _stamped(locator: type) -> type:
    return type(f"Callee{locator.__name__}", (_CalleeStamped, locator), {})


class _CacheImpl(caching.CompileResultCacheImpl):
    # numba's own search order: NUMBA_CACHE_DIR, beside the source, the user-wide folder
    _locator_classes = [
        _stamped(caching.UserProvidedCacheLocator),
        _stamped(caching.InTreeCacheLocator),
        _stamped(caching.UserWideCacheLocator),
    ]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _CacheImpl


def njit(function: Callable | None = None, *, inline: bool = False) -> Callable:
    """Returns ``function`` compiled by numba (no Python objects inside), cached on disk.

    The cache entry is valid while the function's file, the files of the kernels it
    calls and the constants it reads are unchanged. ``@njit(inline=True)`` has numba
    write the function into each compiled caller instead of calling it: for small kernels
    called once per simulation step, where a call passes each array argument with two
    atomic reference-count updates that cost more than the function's own work.
    """
    if function is None:
        return lambda f: njit(f, inline=inline)
    options = {"inline": "always"} if inline else {}
    dispatcher = numba.njit(cache=True, nogil=True, **options)(function)
    if ENGINE == "jit":
        dispatcher._cache = _FunctionCache(function)  # numba's Dispatcher.enable_caching
    return dispatcher


class _CompileNotice(event.Listener):
    """Writes :data:`COMPILE_NOTICE` once, at the first compilation numba starts."""

    def __init__(self) -> None:
        self.shown = False

    def on_start(self, event: event.Event) -> None:
        if not self.shown:
            self.shown = True
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)

    def on_end(self, event: event.Event) -> None:
        pass


def kernel_ready(function: Callable) -> Callable:
    """Returns ``function`` unchanged, and lets compiled kernels call it (numba compiles
    the same source into each kernel that calls it). For small helpers that Python code
    calls too, on floats or on arrays, where a compiled dispatcher would only add cost."""
    setattr(function, _KERNEL_READY, True)
    return numba.extending.register_jitable(function)


_KERNEL_READY = "_twr_kernel_ready"


def warm_up(compile_all: Callable[[], None]) -> bool:
    """Calls ``compile_all`` (which calls each kernel once); returns whether numba compiled.

    Loading cached machine code is quick; compiling takes seconds, so when numba's cache
    misses (and only then: numba's own ``numba:compile`` event says so), :data:`COMPILE_NOTICE`
    is written on stderr as the compilation starts.
    """
    if ENGINE != "jit":
        compile_all()
        return False
    notice = _CompileNotice()
    with event.install_listener("numba:compile", notice):
        compile_all()
    return notice.shown
