"""The local cluster's worker preload (Dask's ``preload``: imported by each worker
process as it starts, which then calls :func:`dask_setup`)."""

from __future__ import annotations

import contextlib
from typing import Any


def dask_setup(worker: Any) -> None:
    """Makes the worker ignore SIGINT, so that Ctrl-C at a terminal (which signals the
    whole process group) reaches the client alone, which then closes the cluster."""
    import signal

    with contextlib.suppress(ValueError):  # not the main thread: nothing to do
        signal.signal(signal.SIGINT, signal.SIG_IGN)
