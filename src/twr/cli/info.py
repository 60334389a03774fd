"""``twr scenarios``, ``twr schema`` and ``twr paper``: what twr knows, and the paper's numbers."""

from __future__ import annotations

import argparse
import json

from twr.cli.common import EXIT_OK


def add_scenarios(p: argparse.ArgumentParser) -> None:
    """Adds ``twr scenarios``'s command to its parser."""
    p.set_defaults(func=scenarios)


def scenarios(args: argparse.Namespace) -> int:
    """Lists the built-in scenarios, a line each: name and description."""
    from twr.config.catalog import catalog

    for name, description in catalog():
        print(f"{name:13s} {description}")
    return EXIT_OK


def add_schema(p: argparse.ArgumentParser) -> None:
    """Adds ``twr schema``'s command to its parser."""
    p.set_defaults(func=schema)


def schema(args: argparse.Namespace) -> int:
    """Prints the JSON Schema of scenario files."""
    from twr import config

    print(json.dumps(config.json_schema(), indent=2))
    return EXIT_OK


def add_paper(p: argparse.ArgumentParser) -> None:
    """Adds ``twr paper``'s options and command to its parser."""
    p.add_argument(
        "--out",
        default="media",
        metavar="DIR",
        help="existing folder for the four figures' PNGs (default media)",
    )
    p.add_argument("--no-figures", action="store_true", help="print the comparison only")
    p.set_defaults(func=paper)


def paper(args: argparse.Namespace) -> int:
    """Prints the paper's gain, eigenvalues and amplitudes beside ours; writes Figs. 4-7."""
    from twr.core.io import check_folder, check_outputs
    from twr.experiments import paper as reproduction

    if not args.no_figures:
        folder = check_folder("--out", args.out)
        check_outputs([("--out", folder / name) for name in reproduction.FIGURES])
    results = reproduction.run_batches()
    print(reproduction.report(results))
    if not args.no_figures:
        for path in reproduction.write_figures(results, args.out):
            print(f"wrote {path}")
    return EXIT_OK
