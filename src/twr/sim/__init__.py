"""The simulation: the plant interface, the outer loop, the two plants, the world's faults,
the sensors, the run log and the metrics.

``from twr.sim import simulate, RunResult, make_plant, Plant`` (loaded on first use, so
that importing a module of this package costs only what that module needs).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "simulate": "twr.sim.run",
    "RunResult": "twr.sim.run",
    "make_plant": "twr.sim.run",
    "scenario_law": "twr.sim.run",
    "write_log_csv": "twr.sim.run",
    "OuterLoop": "twr.sim.outer",
    "Plant": "twr.sim.plant",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'twr.sim' has no attribute {name!r}")
