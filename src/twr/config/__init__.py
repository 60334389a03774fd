"""Scenarios: typed, validated run descriptions, from TOML files or built in.

Every table of a scenario file is a pydantic model (a :class:`Table`); docs/scenario.md
lists every key with its unit, default and allowed range (generated from these models by
``scripts/scenario_docs.py``), and :func:`json_schema` gives the file's JSON Schema.
Every key has a default and unknown keys are errors. Bad input, whether read from a
file or built in code (``Scenario(duration=-1.0)``), raises
:class:`twr.core.errors.ConfigError` naming the field, e.g. ``reference.segments[1].duration``.

Units are SI, with one exception: headings (the third element of a start posture) are
degrees in files and radians in the models. A scenario is frozen; a changed copy, validated
again, comes from :meth:`Scenario.updated`:

.. code-block:: python

    from twr import config
    fast = config.resolve("paper-1").updated({"controller.kind": "preview", "duration": 5.0})

A file:

.. code-block:: toml

    name = "my-run"
    duration = 20.0                # s
    [reference]                    # TWR-B
    start = [1.0, 1.0, 90.0]       # x m, y m, heading deg
    segments = [{ duration = 3.0, v = 1.0, w = 0.0 }]   # s, m/s, rad/s
    # or: shape = "line" | "circle" | "figure8", v = m/s, radius = m, direction = "left"
    [robot]                        # TWR-A
    start = [-5.0, 2.0, 90.0]
    speed = 1.0                    # m/s
    [controller]
    kind = "paper"                 # paper | feedforward | scheduled | kanayama | preview
    v_max = 2.0                    # m/s, "inf" allowed
    [[push]]                       # any number of pushes on the chassis
    force_n = 20.0                 # N
    start_s = 8.0                  # s

The modules: :mod:`~twr.config.fields` (field types), :mod:`~twr.config.reference` and
:mod:`~twr.config.tables` (the tables), :mod:`~twr.config.scenario` (the scenario and its
checks between tables), :mod:`~twr.config.validation` (pydantic's errors as ConfigErrors),
:mod:`~twr.config.files` (TOML and the JSON Schema), :mod:`~twr.config.builtin`.
"""

from twr.core.lazy import exports

_EXPORTS = {
    "twr.config.builtin": ("BUILTIN", "resolve"),
    "twr.config.catalog": ("catalog",),
    "twr.config.fields": ("MAX_SPEED",),
    "twr.config.files": ("from_dict", "json_schema", "load", "to_dict", "to_toml", "with_model"),
    "twr.config.reference": ("PAPER_START", "PAPER_TURN_RADIUS", "ReferenceConfig"),
    "twr.config.scenario": ("FAULT_TABLES", "PLANTS", "Scenario", "ignored_tables"),
    "twr.config.table": ("Table",),
    "twr.config.tables": (
        "ESTIMATORS", "MAX_LATENCY_PERIODS", "MAX_SLOPE_DEG", "MIN_ENCODER_COUNTS",
        "PUSH_FRAMES", "SHIPPED_MODELS", "BalanceConfig", "ControllerConfig", "EstimatorConfig",
        "GroundConfig", "MismatchConfig", "PushConfig", "RobotConfig", "SensorsConfig",
        "SimulationConfig", "model_file",
    ),
    "twr.config.validation": ("range_text",),
}  # fmt: skip
_OWNER = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = sorted(_OWNER)


# Listing the built-ins (twr.config.catalog) must not load the schema and the numerics
# behind it.
__getattr__, __dir__ = exports("twr.config", _OWNER)
