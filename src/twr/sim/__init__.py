"""The simulation: the plant interface, the outer loop, the two plants, the world's faults,
the sensors, the run log and the metrics.

``from twr.sim import simulate, RunResult, make_plant, Plant`` (loaded on first use, so
that importing a module of this package costs only what that module needs).
"""

from __future__ import annotations

from twr.core.lazy import exports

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


__getattr__, __dir__ = exports("twr.sim", _EXPORTS)
