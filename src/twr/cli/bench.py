"""``twr bench``: its parser and the command; the benchmarks are :mod:`twr.bench`.

``twr bench NAME [options] [--write FILE.md]`` runs one benchmark and prints its section
of BENCHMARKS.md; ``--write`` also replaces that section in the file (checked before any
work: a Markdown file holding the section's markers). ``twr bench`` alone runs
``perf`` with its defaults, and ``twr bench --list`` names the benchmarks.
"""

from __future__ import annotations

import argparse
import os
import sys

from twr.bench import registry
from twr.bench.report import markers


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Adds ``twr bench``'s options and command to its parser."""
    p.description = (
        "Runs one benchmark and prints its section of BENCHMARKS.md (the command, "
        "the machine and versions, the figures); without NAME, the performance table "
        f"({registry.DEFAULT})."
    )
    p.add_argument("--list", action="store_true", help="name every benchmark, one line each")
    names = p.add_subparsers(dest="benchmark", metavar="NAME", title="benchmarks")
    for bench in registry.BENCHMARKS.values():
        q = names.add_parser(bench.name, help=bench.summary, description=bench.summary)
        for option in bench.options:
            if option.kind is bool:
                q.add_argument(
                    option.flag, action="store_true", default=None, help=option.help_text
                )
            else:
                metavar = "|".join(option.choices) or option.dest.upper()
                q.add_argument(
                    option.flag,
                    nargs="+" if option.many else None,
                    metavar=metavar,
                    help=option.help_text,
                )
        q.add_argument(
            "--write",
            metavar="FILE.md",
            help=f"also replace this benchmark's section of FILE.md, between its markers "
            f"{' and '.join(markers(bench.name))}",
        )
    p.set_defaults(func=command)


def _progress_log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def command(args: argparse.Namespace) -> int:
    """Runs ``twr bench``; returns the exit status."""
    from twr.bench import report

    if args.list:
        print(registry.listing())
        return 0
    bench = registry.get(args.benchmark or registry.DEFAULT)
    values = bench.values(lambda dest: getattr(args, dest, None))
    write = getattr(args, "write", None)
    target = report.check_target(write, bench.name) if write is not None else None
    # The figures are those of the twr command, MuJoCo's profiling timers off, here and in
    # every process a benchmark starts.
    os.environ.setdefault("TWR_MUJOCO_TIMERS", "0")
    log = _progress_log if sys.stderr.isatty() else (lambda line: None)
    body = bench.load().run(values, log)
    text = report.section(bench.name, bench.command(values, write), body, bench.packages)
    print(text)
    if target is not None:
        report.write_section(target, bench.name, text)
        print(f"wrote {target}")
    return 0
