"""``twr sweep``: its options and the command (docs/sweep.md); the sweep is
:func:`twr.sweep.run.run_sweep`."""

from __future__ import annotations

import argparse
from typing import Any

from twr.core.errors import ConfigError


def _parse(option: str, text: str, kind: type = int) -> Any:
    """Returns ``kind(text)``; raises ConfigError naming ``option`` if it is not one."""
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise ConfigError(option, f"must be {what}, got {text!r}") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Adds ``twr sweep``'s options and command to its parser."""
    from twr.config import PLANTS
    from twr.control.laws import KINDS
    from twr.sweep import options as o

    p.description = (
        "Monte Carlo over start postures of TWR-A and scenario parameters, on a "
        "local Dask cluster or a --scheduler's; writes sweep.csv (row by row), sweep.json, "
        "summary.json and sweep.png into --out, with failures/run-NNNN.toml for each failed "
        "run and worst/run-NNNN.toml for the worst that succeeded. See docs/sweep.md."
    )
    p.add_argument("scenario", help="built-in scenario or FILE.toml (the base of every run)")
    p.add_argument(
        "--n", default="100", metavar="N",
        help=f"number of runs, 1 to {o.MAX_RUNS:,}, and at most {o.MAX_SWEEP_STEPS:.0e} "
        "physics steps in all (default 100)",
    )  # fmt: skip
    p.add_argument(
        "--seed", default="0", metavar="S",
        help="seed of every draw; run I draws from numpy default_rng([S, I]), >= 0 (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--box", nargs=2, metavar=("X", "Y"),
        help=f"start TWR-A uniformly in an X m by Y m box centred on TWR-B's start, each 0 to "
        f"{o.MAX_BOX_M:g} m, heading uniform in [-180, 180) deg (default: the scenario's start)",
    )  # fmt: skip
    p.add_argument(
        "--vary", action="append", default=[], metavar="FIELD=LOW:HIGH",
        help="numeric scenario field drawn uniformly in [LOW, HIGH] per run, in the field's "
        "own unit (e.g. push.0.force_n=0:200, in N); integer and gridded fields are rounded "
        "to their grid (docs/sweep.md); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--out", default="sweep", metavar="DIR",
        help="output directory: sweep.csv, sweep.json, summary.json, sweep.png, and failures/ "
        "and worst/ when there are such runs (default sweep/)",
    )  # fmt: skip
    p.add_argument(
        "--resume", action="store_true",
        help="continue the interrupted sweep in --out; the command must be the same",
    )  # fmt: skip
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="Dask scheduler to run on, e.g. tcp://HOST:8786 (default: a local cluster)",
    )  # fmt: skip
    p.add_argument(
        "--workers", default=None, metavar="W",
        help=f"processes of the local cluster, one thread each, 1 to {o.WORKERS_PER_CORE} per "
        "core (default: all cores)",
    )  # fmt: skip
    p.add_argument(
        "--run-timeout", default=None, metavar="S",
        help=f"wall time a run may take, s, > 0 and <= {o.MAX_RUN_TIMEOUT_S:g}; a longer run "
        "is a failure row (default: none)",
    )  # fmt: skip
    p.add_argument(
        "--plant", choices=PLANTS, default="mujoco",
        help="mujoco: the balancing robot in MuJoCo; kinematic: ideal unicycle (default mujoco)",
    )  # fmt: skip
    p.add_argument(
        "--controller", choices=KINDS, help="tracking law of every run (default: the scenario's)"
    )
    p.add_argument(
        "--duration", default=None, metavar="S",
        help="duration of every run, s: > 0 within a scenario's bound on physics steps "
        f"(docs/scenario.md), and --n runs of it at most {o.MAX_SWEEP_STEPS:.0e} steps in all "
        "(default: the scenario's)",
    )  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the sweep from parsed arguments, prints the summary; returns 0."""
    from twr import config as sc
    from twr.core.io import progress_bar
    from twr.sweep.report import format_summary
    from twr.sweep.run import run_sweep

    n = _parse("--n", args.n)
    seed = _parse("--seed", args.seed)
    workers = None if args.workers is None else _parse("--workers", args.workers)
    timeout = None if args.run_timeout is None else _parse("--run-timeout", args.run_timeout, float)
    box = None if args.box is None else [_parse("--box", b, float) for b in args.box]
    doc = sc.to_dict(sc.resolve(args.scenario))
    if args.controller is not None:
        doc["controller"]["kind"] = args.controller
    if args.duration is not None:  # its bounds are the scenario's own
        doc["duration"] = _parse("--duration", args.duration, float)
    base = sc.from_dict(doc)
    bars: list = []  # made at the first report: a refused option draws no bar

    def progress(done: int, failed: int) -> None:
        if not bars:
            bars.append(progress_bar(n, "sweep", "run"))
            if bars[0] is not None:
                bars[0].update(done)  # a resumed sweep starts part-way
        bar = bars[0]
        if bar is not None:
            bar.set_postfix(failed=failed, refresh=False)
            bar.update(done - bar.n)

    try:
        result = run_sweep(
            base, n, seed, box, args.vary, args.out, workers, progress,
            plant=args.plant, scheduler=args.scheduler, run_timeout=timeout, resume=args.resume,
        )  # fmt: skip
    finally:
        if bars and bars[0] is not None:
            bars[0].close()
    print(format_summary(result))
    for path in result.files:
        print(f"wrote {path}")
    return 0
