"""twr: trajectory tracking of a two-wheeled balancing robot.

Reproduces Uddin, Harno and Caesarendra, "Vector-Based Modeling and Trajectory
Tracking Control of Autonomous Two-Wheeled Robot" (IAENG 2021) on an ideal
unicycle and on a balancing robot simulated in MuJoCo.

Use from Python::

    import twr

    scenario = twr.load_scenario("paper-1")       # a built-in name or a TOML path
    result = twr.simulate(scenario, plant="mujoco")
    result.metrics["max_position_error_m"], result.log["e_x"]

``simulate(scenario, controller="preview")`` runs a built-in law instead of the
scenario's, and ``simulate(..., controller=obj)`` any object with ``command(obs) ->
(v, w)`` (:class:`twr.control.observation.Observation`: the time, both postures,
TWR-B's velocities and its whole trajectory). Every public name is listed in
``twr.__all__``.

Importing twr registers the Gymnasium environment ``twr/Tracking-v0``
(:class:`twr.env.tracking.TrackingEnv`, and for ``gymnasium.make_vec`` the vector
environment :class:`twr.env.vector.TrackingVectorEnv`; docs/env.md) without importing
Gymnasium, which costs far more than the rest of ``import twr``: at once if Gymnasium
is already imported, else as Gymnasium's own import ends.
"""

import sys as _sys

from twr.core import lazy as _lazy

__version__ = "0.1.0"

ENV_ID = "twr/Tracking-v0"
"""Gymnasium id of :class:`twr.env.tracking.TrackingEnv` (``gymnasium.make(twr.ENV_ID)``)."""


def _register_env() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="twr.env.tracking:TrackingEnv",
            vector_entry_point="twr.env.vector:TrackingVectorEnv",
        )


class _RegisterOnGymnasiumImport:
    """A ``sys.meta_path`` finder that, once, has Gymnasium's import end in
    :func:`_register_env`; it finds nothing itself."""

    @classmethod
    def find_spec(cls, name, path=None, target=None):
        if name != "gymnasium":
            return None
        _sys.meta_path.remove(cls)
        from importlib.util import find_spec

        spec = find_spec(name)
        loader = getattr(spec, "loader", None)
        if loader is not None and hasattr(loader, "exec_module"):
            exec_module = loader.exec_module

            def exec_and_register(module):
                exec_module(module)
                _register_env()

            loader.exec_module = exec_and_register
        return spec


if "gymnasium" in _sys.modules:
    _register_env()
elif _RegisterOnGymnasiumImport not in _sys.meta_path:
    _sys.meta_path.insert(0, _RegisterOnGymnasiumImport)

_EXPORTS = {
    # a run
    "simulate": "twr.sim.run",
    "RunResult": "twr.sim.run",
    "make_plant": "twr.sim.run",
    "scenario_law": "twr.sim.run",
    "write_log_csv": "twr.sim.run",
    # scenarios
    "Scenario": "twr.config",
    "BUILTIN": "twr.config",
    # what a law sees, and the interfaces to plug in
    "Observation": "twr.control.observation",
    "Controller": "twr.control.observation",
    "Shaper": "twr.control.observation",
    "ReferenceView": "twr.control.observation",
    "Plant": "twr.sim.plant",
    # the built-in pieces, to subclass or tune
    "KINDS": "twr.control.laws",
    "make_controller": "twr.control.laws",
    "CommandShaper": "twr.control.shaping",
    "CommandLimits": "twr.control.limits",
    "KinematicPlant": "twr.sim.kinematic",
    "BalancingPlant": "twr.sim.balancing",
    "Reference": "twr.core.reference",
    # the log and the metrics
    "LOG_COLUMNS": "twr.sim.runlog",
    "UNITS": "twr.sim.runlog",
    "METRIC_KEYS": "twr.sim.metrics",
    "VERDICTS": "twr.sim.metrics",
    # errors
    "TwrError": "twr.core.errors",
    "ConfigError": "twr.core.errors",
    "ModelError": "twr.core.errors",
    "TwrWarning": "twr.core.errors",
}
"""Public names: each is loaded from its module on first use, so ``import twr`` stays cheap."""

__all__ = sorted(["ENV_ID", "__version__", "load_scenario", *_EXPORTS])


def load_scenario(name_or_path: str):
    """Returns the scenario of a built-in name (``twr scenarios``) or a TOML file's path.

    Raises :class:`twr.core.errors.ConfigError` naming the field of a bad file. A scenario
    is frozen: change it with ``scenario.replace(duration=5.0)`` or
    ``scenario.with_controller(kind="preview")``, which validate again.
    """
    from twr.config import resolve

    return resolve(str(name_or_path))


__getattr__, __dir__ = _lazy.exports("twr", _EXPORTS, __all__)
