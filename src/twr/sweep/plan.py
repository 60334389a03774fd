"""What a sweep's runs are made of: its plan, the fields it may vary, each run's draw.

A :class:`Plan` is the base scenario document, the run count, the seed, the start box
and the :class:`Vary` fields. Run ``i`` is :func:`draw_run` of the plan and ``i``: it
draws from ``numpy.random.default_rng([seed, i])`` alone, so a run depends on the plan
and its index only. :func:`twr.sweep.run.run_sweep` runs them.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import typing
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from twr import config as sc
from twr.config import FAULT_TABLES
from twr.core.errors import ConfigError
from twr.sim.metrics import METRIC_KEYS

_NOT_VARIABLE = {"name", "seed"}  # the sweep sets these itself
_KINEMATIC_IGNORES = ("push", *FAULT_TABLES)  # the tables the kinematic plant does not apply
_RATES = ("controller.rate_hz", "simulation.inner_rate_hz")


@dataclass(frozen=True)
class Vary:
    """A scenario field drawn uniformly in [low, high] for each run."""

    field: str
    low: float
    high: float


@dataclass(frozen=True)
class Plan:
    """What every run of a sweep is made from; with an index, a run (:func:`draw_run`)."""

    base: dict[str, Any]
    n: int
    seed: int
    box: tuple[float, float] | None
    vary: tuple[Vary, ...]
    plant: str
    run_timeout: float | None

    def canonical(self) -> dict[str, Any]:
        """Returns the command in the form ``sweep.json`` stores: what the rows depend on."""
        return {
            "scenario": self.base,
            "n": self.n,
            "seed": self.seed,
            "box_m": list(self.box) if self.box is not None else None,
            "vary": [[v.field, v.low, v.high] for v in self.vary],
            "plant": self.plant,
            "run_timeout_s": self.run_timeout,
        }

    @cached_property
    def sha256(self) -> str:
        """Returns the sha256 of :meth:`canonical` as sorted, compact JSON."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def columns(self) -> list[str]:
        """Returns the CSV columns, in order."""
        head = ["run", "seed", "x0_m", "y0_m", "heading0_deg"]
        return [*head, *(v.field for v in self.vary), "success", "error", *METRIC_KEYS]


# --- fields that can be varied ----------------------------------------------------------------


def parse_vary(text: str) -> Vary:
    """Returns the Vary of ``FIELD=LOW:HIGH`` (raises ConfigError naming ``--vary``)."""
    name, sep, bounds = text.partition("=")
    low_text, sep2, high_text = bounds.partition(":")
    if not sep or not sep2 or not name.strip():
        raise ConfigError("--vary", f"must be FIELD=LOW:HIGH, got {text!r}")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise ConfigError(
            f"--vary {name}", f"LOW and HIGH must be numbers, got {bounds!r}"
        ) from None
    return Vary(re.sub(r"\[(\d+)\]", r".\1", name.strip()), low, high)


def _numeric_kind(annotation: Any) -> str | None:
    """Returns "int" or "float" if a field's annotation admits that number, else None."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _numeric_kind(typing.get_args(annotation)[0])
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        kinds = {_numeric_kind(a) for a in typing.get_args(annotation)} - {None}
        return "float" if "float" in kinds else ("int" if kinds else None)
    if annotation is bool:
        return None
    if annotation is int:
        return "int"
    if annotation is float:
        return "float"
    return None


def field_kind(dotted: str) -> str:
    """Returns "int" or "float": the kind of number the scenario field ``dotted`` holds.

    ``dotted`` is a path of the scenario document: ``table.key``, ``push.I.key``,
    ``reference.segments.I.key``. Raises ConfigError naming ``--vary FIELD`` for a path
    that is not a numeric field.
    """
    option = f"--vary {dotted}"
    cls: Any = sc.Scenario
    tokens = dotted.split(".")
    i = 0
    while i < len(tokens):
        token = tokens[i]
        fields = {(f.alias or name): f for name, f in cls.model_fields.items()}
        if token not in fields or (i == 0 and token in _NOT_VARIABLE):
            known = ", ".join(k for k in fields if k not in _NOT_VARIABLE)
            where = ".".join(tokens[:i]) or "the scenario"
            raise ConfigError(option, f"unknown field {token!r} of {where}; fields: {known}")
        annotation = fields[token].annotation
        if typing.get_origin(annotation) is tuple:  # a list of tables, or a vector
            if i + 1 == len(tokens) or not tokens[i + 1].isdigit():
                raise ConfigError(option, f"{token} is a list: name an element, {token}.0.KEY")
            args = typing.get_args(annotation)
            annotation = args[0] if args[-1] is Ellipsis else args[int(tokens[i + 1]) % len(args)]
            i += 1
        if isinstance(annotation, type) and issubclass(annotation, sc.Table):
            cls = annotation
            i += 1
            continue
        kind = _numeric_kind(annotation)
        if kind is None or i + 1 != len(tokens):
            raise ConfigError(option, "is not a number; cannot be varied")
        return kind
    raise ConfigError(option, "is a table, not a number; name one of its fields")


def _set(doc: dict[str, Any], dotted: str, value: Any) -> None:
    """Sets the field ``dotted`` of a scenario document (raises ConfigError if absent)."""
    where: Any = doc
    tokens = dotted.split(".")
    for token in tokens[:-1]:
        if isinstance(where, list):
            index = int(token)
            if index >= len(where):
                raise ConfigError(
                    f"--vary {dotted}", f"the scenario has {len(where)} element(s) there; add one"
                )
            where = where[index]
        else:
            where = where.setdefault(token, {})
    if isinstance(where, list):
        where[int(tokens[-1])] = value
    else:
        where[tokens[-1]] = value


def _get(doc: dict[str, Any], dotted: str) -> Any:
    where: Any = doc
    for token in dotted.split("."):
        where = where[int(token)] if isinstance(where, list) else where.get(token)
    return where


def quantize(doc: dict[str, Any], dotted: str, value: float) -> float | int:
    """Returns ``value`` on the grid the field ``dotted`` of run ``doc`` allows.

    Integer fields (``sensors.encoder_counts``) are rounded; ``sensors.latency_ms`` is
    rounded to whole inner-loop periods (1000 / ``simulation.inner_rate_hz`` ms);
    ``controller.rate_hz`` and ``simulation.inner_rate_hz`` to rates whose period is a
    whole number (>= 1) of physics steps. Other fields are left as drawn.
    """
    if field_kind(dotted) == "int":
        return round(value)
    if dotted == "sensors.latency_ms":
        period_ms = 1000.0 / doc["simulation"]["inner_rate_hz"]
        return round(value / period_ms) * period_ms
    if dotted in _RATES:
        dt = doc["simulation"]["timestep"]
        return 1.0 / (max(1, round(1.0 / (value * dt))) * dt) if value > 0 else value
    return value


def _order(dotted: str) -> int:
    """Fields are set in this order, so that a grid is that of the run's own values."""
    if dotted == "simulation.timestep":
        return 0
    return 1 if dotted in _RATES else (3 if dotted == "sensors.latency_ms" else 2)


def _apply(doc: dict[str, Any], vary: Sequence[Vary], values: Sequence[float]) -> dict:
    drawn = {}
    for v, value in sorted(zip(vary, values, strict=True), key=lambda p: _order(p[0].field)):
        drawn[v.field] = quantize(doc, v.field, value)
        _set(doc, v.field, drawn[v.field])
    return {v.field: drawn[v.field] for v in vary}


def check_vary(base_doc: dict[str, Any], vary: Sequence[Vary], plant: str) -> None:
    """Raises ConfigError naming ``--vary FIELD`` unless every field can be varied on
    ``plant`` between its bounds: a numeric field given once, not of a table the plant
    ignores, with finite LOW <= HIGH whose ends, on their grid, make valid scenarios."""
    seen = set()
    for v in vary:
        option = f"--vary {v.field}"
        if v.field in seen:
            raise ConfigError(option, "given twice")
        seen.add(v.field)
        field_kind(v.field)
        if plant == "kinematic" and v.field.split(".")[0] in _KINEMATIC_IGNORES:
            table = v.field.split(".")[0]
            raise ConfigError(
                option, f"the kinematic plant ignores [{table}]; vary it with --plant mujoco"
            )
        if not (math.isfinite(v.low) and math.isfinite(v.high) and v.low <= v.high):
            raise ConfigError(option, f"needs finite LOW <= HIGH, got {v.low:g}:{v.high:g}")
        if v.field == "sensors.encoder_counts" and v.low < sc.MIN_ENCODER_COUNTS and v.high >= 0.5:
            raise ConfigError(
                option,
                f"must lie within 0:0 or at or above {sc.MIN_ENCODER_COUNTS} (fewer counts "
                f"are not a valid encoder), got {v.low:g}:{v.high:g}",
            )
        for bound in (v.low, v.high):  # both ends, on their grid, must make a valid scenario
            trial = copy.deepcopy(base_doc)
            _apply(trial, [v], [bound])
            try:
                sc.from_dict(trial)
            except ConfigError as exc:
                raise ConfigError(option, f"bound {bound:g} is invalid: {exc}") from None


def draw_run(plan: Plan, index: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """Returns (scenario document, drawn values) of run ``index``, drawn from
    ``default_rng([plan.seed, index])`` alone."""
    rng = np.random.default_rng([plan.seed, index])
    doc = copy.deepcopy(plan.base)
    if plan.box is not None:
        ref_x, ref_y = plan.base["reference"]["start"][:2]
        x = ref_x + float(rng.uniform(-0.5, 0.5)) * plan.box[0]
        y = ref_y + float(rng.uniform(-0.5, 0.5)) * plan.box[1]
        doc["robot"]["start"] = [x, y, float(rng.uniform(-180.0, 180.0))]
    values = [float(rng.uniform(v.low, v.high)) for v in plan.vary]
    drawn = _apply(doc, plan.vary, values)
    doc["seed"] = int(rng.integers(0, 2**31 - 1))
    doc["name"] = f"{plan.base['name']}-run-{index:04d}"
    return doc, drawn
