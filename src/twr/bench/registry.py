"""Every benchmark of ``twr bench``, registered in one place: its name, its one-line summary,
the module that runs it and its options.

A benchmark is a module of :mod:`twr.bench` with ``run(options, log) -> str``: it takes
the options as attributes (``options.repeats``), calls ``log`` with progress lines and
returns its section of BENCHMARKS.md in Markdown (a table and what its columns mean).
The module is imported only when its benchmark runs: listing the benchmarks or
building the command line imports nothing but this module.

Options are declared here, not with argparse types: the command line hands over the
text, and :meth:`Option.value` turns it into the value or raises a one-line
:class:`~twr.core.errors.ConfigError` naming the option. Every option that scales the
work is bounded.
"""

from __future__ import annotations

import importlib
import math
import shlex
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType, SimpleNamespace
from typing import Any

from twr.core.errors import ConfigError

Log = Callable[[str], None]
"""A progress callback: one line of text, without its newline."""


def _number(value: float) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Option:
    """One option of a benchmark.

    Parameters
    ----------
    flag
        ``--name``; the attribute is the name with ``-`` as ``_``.
    kind
        ``int``, ``float`` or ``str``, or ``bool`` for a flag that takes no value.
    default
        The value when the option is not given (None: not given at all).
    help
        The help text.
    low, high
        Inclusive bounds of a number (and of every number of a list).
    choices
        The values a ``str`` option may take.
    many
        Whether it takes one or more values (a tuple).
    """

    flag: str
    kind: type
    default: Any
    help: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    many: bool = False

    @property
    def help_text(self) -> str:
        """Returns the help text with the option's bounds and default."""
        notes = []
        if self.low is not None:
            notes.append(
                f"{_number(self.low)} to {_number(self.high)}"
                if self.high is not None
                else f">= {_number(self.low)}"
            )
        if self.default is not None and self.kind is not bool:
            notes.append("default " + " ".join(self.words(self.default)[1:]))
        return f"{self.help} ({'; '.join(notes)})" if notes else self.help

    @property
    def dest(self) -> str:
        """Returns the attribute name of the option's value."""
        return self.flag.removeprefix("--").replace("-", "_")

    def value(self, raw: Any) -> Any:
        """Returns the option's value from the command line's text (None: not given).

        Raises
        ------
        ConfigError
            Naming the option, if a value is not of its kind or out of its bounds.
        """
        if raw is None:
            return self.default
        if self.kind is bool:
            return bool(raw)
        if self.many:
            return tuple(self._one(text) for text in raw)
        return self._one(raw)

    def _one(self, text: str) -> Any:
        if self.kind is str:
            if self.choices and text not in self.choices:
                raise ConfigError(
                    self.flag, f"must be one of {', '.join(self.choices)}, got {text!r}"
                )
            return text
        try:
            number = self.kind(text)
        except ValueError:
            what = "an integer" if self.kind is int else "a number"
            raise ConfigError(self.flag, f"must be {what}, got {text!r}") from None
        if not math.isfinite(number):
            raise ConfigError(self.flag, f"must be finite, got {text!r}")
        low = -math.inf if self.low is None else self.low
        high = math.inf if self.high is None else self.high
        if not low <= number <= high:
            raise ConfigError(self.flag, f"must be in [{low:g}, {high:g}], got {text!r}")
        return number

    def words(self, value: Any) -> list[str]:
        """Returns the command-line words that give ``value`` (none for an unset option)."""
        if value is None or value is False:
            return []
        if self.kind is bool:
            return [self.flag]
        values = value if self.many else (value,)
        return [self.flag, *(_number(v) if isinstance(v, float | int) else v for v in values)]


@dataclass(frozen=True)
class Benchmark:
    """A benchmark: its name on the command line, what it measures, where and how."""

    name: str
    summary: str
    module: str
    options: tuple[Option, ...] = ()
    packages: tuple[str, ...] = ()
    """Distributions besides the common ones whose versions head its section."""

    def values(self, raw: Callable[[str], Any] = lambda dest: None) -> SimpleNamespace:
        """Returns every option's value, ``raw(dest)`` being its text (None: not given)."""
        return SimpleNamespace(**{o.dest: o.value(raw(o.dest)) for o in self.options})

    def command(self, values: SimpleNamespace, write: str | None = None) -> str:
        """Returns the ``twr bench`` command that runs it with ``values``, every option spelled
        out (so that its section says what it measured), and ``--write`` if given."""
        words = ["twr", "bench", self.name]
        for option in self.options:
            words += option.words(getattr(values, option.dest))
        if write is not None:
            words += ["--write", write]
        return shlex.join(words)

    def load(self) -> ModuleType:
        """Returns the benchmark's module (imported now)."""
        return importlib.import_module(self.module)


_REPEATS = 100  # the most repeats of any timed figure
_RUNS = 10_000  # the most runs of any benchmark's sweep
_ENVS = 1024  # the most environments of a vector environment


def _repeats(default: int, what: str) -> Option:
    return Option("--repeats", int, default, f"repeats of each {what}, median taken", 1, _REPEATS)


BENCHMARKS: dict[str, Benchmark] = {
    b.name: b
    for b in (
        Benchmark(
            "perf",
            "the performance table: the loop against bare physics, sweeps, a vector environment, "
            "start-up, memory, rendering, against their goals",
            "twr.bench.perf",
            (
                _repeats(5, "paired ratio and timed figure"),
                Option("--sweep-runs", int, 256, "paper-1 runs of the sweep figure, 0 to skip it",
                       0, _RUNS),
                Option("--envs", int, 64, "environments of the vector-environment figure, 0 to "
                       "skip it", 0, _ENVS),
                Option("--no-render", bool, False, "skip the rendering figures"),
            ),
            ("dask", "distributed", "gymnasium"),
        ),
        Benchmark(
            "loop-cost",
            "where a 20 s paper-1 run's time goes: physics, the inner loop, the outer loop",
            "twr.bench.loop_cost",
            (_repeats(3, "run"),),
        ),
        Benchmark(
            "tracking",
            "every built-in scenario under every built-in law, the balancing robot against the "
            "kinematic oracle",
            "twr.bench.tracking",
        ),
        Benchmark(
            "goals",
            "the tracking goals for references users give, on the balancing robot",
            "twr.bench.goals",
        ),
        Benchmark(
            "lean",
            "what the shaper's acceleration reference buys on the references with speed changes",
            "twr.bench.lean",
        ),
        Benchmark(
            "push",
            "the largest 0.1 s push paper-1 (feedforward) survives, by direction",
            "twr.bench.push",
            (
                Option("--directions", float, (0.0, 180.0, 90.0), "push directions in the robot "
                       "frame, deg, 0 from behind", -360.0, 360.0, many=True),
                Option("--resolution", float, 0.5, "bisect the force until survival and fall are "
                       "this close, N", 0.01, 100.0),
            ),
        ),
        Benchmark(
            "robustness",
            "paper-1 (feedforward) on a mismatched robot and on 5 deg slopes",
            "twr.bench.robustness",
        ),
        Benchmark(
            "sensors",
            "paper-1 (feedforward) on estimated states, with latency and pose noise",
            "twr.bench.sensors",
        ),
        Benchmark(
            "scaling",
            "the same sweep on 1, 2, ... local Dask workers",
            "twr.bench.scaling",
            (Option("--runs", int, 64, "paper-1 runs of each sweep", 1, _RUNS),),
            ("dask", "distributed"),
        ),
        Benchmark(
            "dask",
            "twr sweep on Dask: cluster start, task overhead, throughput, a killed worker",
            "twr.bench.dask_sweep",
            (
                Option("--runs", int, 16, "paper-1 runs of the throughput sweep", 1, _RUNS),
                _repeats(3, "back-to-back pair of the throughput"),
            ),
            ("dask", "distributed"),
        ),
        Benchmark(
            "sweep-memory",
            "the sweep client's memory against the number of runs, each sweep in a fresh process",
            "twr.bench.sweep_memory",
            (
                Option("--runs", int, (1000, 10000), "runs of each sweep", 1, 10 * _RUNS,
                       many=True),
                Option("--plant", str, "kinematic", "plant of the runs",
                       choices=("kinematic", "mujoco")),
                Option("--duration", float, 0.5, "simulated seconds of each run", 0.01, 20.0),
            ),
            ("dask", "distributed"),
        ),
        Benchmark(
            "worker-memory",
            "a sweep worker's memory over many runs on the batch engine",
            "twr.bench.worker_memory",
            (
                Option("--runs", int, 10000, "paper-1 runs of the sweep", 10, 10 * _RUNS),
                Option("--duration", float, 2.0, "simulated seconds of each run", 0.01, 20.0),
            ),
            ("dask", "distributed"),
        ),
        Benchmark(
            "env",
            "physics steps/s through twr/Tracking-v0, one environment and a vector of them",
            "twr.bench.env_steps",
            (
                _repeats(3, "figure"),
                Option("--envs", int, 64, "environments of the vector figure, 0 to skip it", 0,
                       _ENVS),
            ),
            ("gymnasium",),
        ),
        Benchmark(
            "tune",
            "a cross-entropy search over the tracking law's Q, through twr.simulate",
            "twr.bench.tune",
            (
                Option("--scenario", str, "paper-1", "built-in scenario or FILE.toml"),
                Option("--iterations", int, 6, "iterations of the search", 1, 100),
                Option("--population", int, 8, "weights tried per iteration", 2, 1000),
                Option("--seed", int, 0, "seed of the search", 0),
                Option("--duration", float, None, "override the scenario's duration, s", 0.01,
                       3600.0),
                Option("--model", str, None, "robot MJCF file or shipped model (twr, mini)"),
            ),
        ),
    )
}  # fmt: skip
"""The benchmarks by name, in the order ``twr bench --list`` gives them."""

DEFAULT = "perf"
"""The benchmark ``twr bench`` runs without a name."""


def get(name: str) -> Benchmark:
    """Returns the benchmark ``name``; raises ConfigError naming NAME if there is none."""
    try:
        return BENCHMARKS[name]
    except KeyError:
        raise ConfigError(
            "NAME", f"no benchmark {name!r}; choose from {', '.join(BENCHMARKS)}"
        ) from None


def listing() -> str:
    """Returns one line per benchmark: its name and its summary."""
    width = max(len(name) for name in BENCHMARKS)
    return "\n".join(f"{b.name:{width}s}  {b.summary}" for b in BENCHMARKS.values())
