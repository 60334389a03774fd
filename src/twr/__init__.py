"""twr: trajectory tracking of a two-wheeled balancing robot.

Reproduces Uddin, Harno and Caesarendra, "Vector-Based Modeling and Trajectory
Tracking Control of Autonomous Two-Wheeled Robot" (IAENG 2021) on an ideal
unicycle and on a balancing robot simulated in MuJoCo.

Use from Python::

    import twr

    scenario = twr.load_scenario("paper-1")       # a built-in name or a TOML path
    result = twr.simulate(scenario, plant="mujoco")
    result.metrics["max_position_error_m"], result.log["e_x"]

``simulate(..., controller=obj)`` runs any object with
``command(posture_a, posture_b, v_b, w_b) -> (v, w)`` as the tracking law.

Importing twr registers the Gymnasium environment ``twr/Tracking-v0``
(:class:`twr.env.tracking.TrackingEnv`, docs/env.md) without importing Gymnasium, which
costs a hundred times the rest of ``import twr``: at once if Gymnasium is already
imported, else as Gymnasium's own import ends.
"""

import os as _os
import sys as _sys

# MuJoCo picks its GL backend when it is first imported: off-screen EGL unless told
# otherwise, so rendering works on a headless machine whatever imports mujoco first.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

ENV_ID = "twr/Tracking-v0"
"""Gymnasium id of :class:`twr.env.tracking.TrackingEnv` (``gymnasium.make(twr.ENV_ID)``)."""


def _register_env() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="twr.env.tracking:TrackingEnv")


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

__all__ = ["RunResult", "Scenario", "__version__", "load_scenario", "simulate"]


def load_scenario(name_or_path: str):
    """Returns the scenario of a built-in name (``twr scenarios``) or a TOML file's path.

    Raises :class:`twr.core.errors.ConfigError` naming the field of a bad file.
    """
    from twr.config import resolve

    return resolve(str(name_or_path))


def simulate(scenario, plant="mujoco", controller=None, **kwargs):
    """Runs ``scenario`` on ``plant`` (``"mujoco"`` or ``"kinematic"``) and returns a RunResult.

    ``controller`` is None for the scenario's own tracking law, or any object with
    ``command(posture_a, posture_b, v_b, w_b) -> (v, w)`` and optionally ``reset()``:
    postures ``(x m, y m, psi rad)``, velocities in m/s and rad/s. The result has
    ``.metrics`` (the metrics JSON keys) and ``.log`` (columns of the run log).
    Further keywords (``progress``, ``on_update``) go to :func:`twr.sim.loop.simulate`.
    """
    from twr.sim.loop import simulate as _simulate

    return _simulate(scenario, plant=plant, controller=controller, **kwargs)


def __getattr__(name: str):
    if name in ("RunResult", "Scenario"):
        from twr import config as scenario
        from twr.sim import loop as sim

        return {"RunResult": sim.RunResult, "Scenario": scenario.Scenario}[name]
    raise AttributeError(f"module 'twr' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
