"""A compiled function that does next to nothing: its first call in a fresh process times
what numba costs before any kernel runs (:func:`twr.bench.process.first_compiled_call_seconds`)."""

from twr.core.jit import njit


@njit
def probe(x: float) -> float:
    """Returns ``x + 1``."""
    return x + 1.0
