"""The options of a sweep, checked before any run: each check raises
:class:`twr.core.errors.ConfigError` naming the option, in one line."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from twr.core.errors import ConfigError


def check_int(option: str, value: Any, low: int, high: int | None = None) -> int:
    """Returns ``value``; raises ConfigError naming ``option`` unless it is an integer in
    [low, high] (no upper bound if ``high`` is None)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(option, f"must be an integer >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ConfigError(option, f"must be an integer <= {high:,}, got {value:,}")
    return value


def check_box(box: Sequence[float] | None) -> tuple[float, float] | None:
    """Returns ``--box`` as (X, Y) m, or None."""
    if box is None:
        return None
    if len(box) != 2:
        raise ConfigError("--box", f"needs two sizes X Y in m, got {list(box)}")
    x, y = (float(b) for b in box)
    if not all(math.isfinite(b) and b >= 0.0 for b in (x, y)):
        raise ConfigError("--box", f"needs two finite sizes >= 0 m, got {list(box)}")
    return x, y


def check_timeout(timeout: float | None) -> float | None:
    """Returns ``--run-timeout`` in s, or None."""
    if timeout is None:
        return None
    if not (math.isfinite(timeout) and timeout > 0):
        raise ConfigError("--run-timeout", f"must be a number of seconds > 0, got {timeout!r}")
    return float(timeout)


def check_scheduler(address: str | None) -> str | None:
    """Returns the ``--scheduler`` address, or None."""
    if address is not None and not re.fullmatch(r"(tcp|tls|inproc|ucx)://\S+", address):
        raise ConfigError(
            "--scheduler", f"must be an address such as tcp://HOST:8786, got {address!r}"
        )
    return address


def check_workers(workers: int | None, scheduler: str | None) -> int:
    """Returns the local cluster's worker processes: ``workers``, or every core if None."""
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers", "sizes the local cluster; a --scheduler has its own workers")
    if workers is None:
        return os.cpu_count() or 1
    return check_int("--workers", workers, 1)


def check_out_dir(out: Path, files: Sequence[str]) -> None:
    """Raises ConfigError naming ``--out`` unless the sweep can write ``files`` there
    (``out`` is made if its parent folder exists). Checked before any run."""
    from twr.core.io import check_folder, check_outputs

    if not out.exists():
        check_folder("--out", out.parent)
        return
    check_folder("--out", out)
    check_outputs([("--out", out / name) for name in files])
