"""The Dask cluster a sweep runs on: a scheduler's workers, or a local cluster of
single-threaded worker processes forked warm from this one where the platform can."""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import warnings
from collections.abc import Callable, Iterator
from typing import Any

from twr.core.errors import ConfigError
from twr.sweep import worker as _worker

CONNECT_TIMEOUT_S = 5.0
"""How long ``--scheduler`` may take to answer."""

WORKER_WAIT_S = 60.0
"""How long a ``--scheduler`` cluster may take to have its first worker."""

THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""What a local worker's numerical libraries run with: one thread, one run per core."""

_FORK = "fork" in mp.get_all_start_methods()


@contextlib.contextmanager
def client(
    scheduler: str | None, workers: int, warm_up: Callable[[], None] | None = None
) -> Iterator[Any]:
    """Yields a Dask client: of ``scheduler``, or of a local cluster of ``workers``
    processes of one thread each.

    Where the platform can fork, the local workers are forked from this process after
    ``warm_up()``, so that they inherit what it loaded; elsewhere they are spawned with
    :data:`THREAD_ENV`. Raises ConfigError naming ``--scheduler`` if the scheduler does
    not answer within :data:`CONNECT_TIMEOUT_S` or has no worker within
    :data:`WORKER_WAIT_S`.
    """
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # a lost worker is handled by the sweep, not printed
    try:
        if scheduler is None:
            with _local(workers, warm_up) as c:
                yield c
        else:
            with _remote(scheduler) as c:
                yield c
    finally:
        quiet.setLevel(level)


@contextlib.contextmanager
def _remote(scheduler: str) -> Iterator[Any]:
    from distributed import Client

    try:
        c = Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            "--scheduler", f"cannot reach {scheduler} within {CONNECT_TIMEOUT_S:g} s: {exc}"
        ) from None
    with c:
        try:
            c.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except TimeoutError:
            raise ConfigError(
                "--scheduler", f"{scheduler} has no worker after {WORKER_WAIT_S:g} s"
            ) from None
        yield c


@contextlib.contextmanager
def _local(workers: int, warm_up: Callable[[], None] | None) -> Iterator[Any]:
    import dask
    from distributed import Client, LocalCluster

    if _FORK and warm_up is not None:
        warm_up()
    method = "fork" if _FORK else "spawn"
    saved = {k: os.environ.get(k) for k in THREAD_ENV}
    os.environ.update(THREAD_ENV)  # for spawned workers' BLAS, read as it loads
    try:
        with (
            # for the cluster's life: a worker restarted after a death is forked too
            dask.config.set({"distributed.worker.multiprocessing-method": method}),
            warnings.catch_warnings(),
        ):
            # another program's dashboard on the default port: this cluster has none
            warnings.filterwarnings("ignore", "Port .* is already in use")
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=logging.CRITICAL,
                env=dict(THREAD_ENV),
                preload=[_worker.__name__],
            )
            with cluster, Client(cluster) as c:
                yield c
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
