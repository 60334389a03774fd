"""The ``twr`` subcommands: where each lives and its one line of help.

Only the subcommand being run is loaded (with what it needs): ``twr --version``, ``twr
--help`` and ``twr scenarios`` read this table and load nothing of the simulation.
"""

from __future__ import annotations

from typing import NamedTuple


class Command(NamedTuple):
    """A subcommand: the module of its options and command, its adder's name, its help."""

    module: str
    adder: str
    help: str


COMMANDS = {
    "run": Command("twr.cli.run", "add_run", "run a scenario (built-in name or TOML file)"),
    "view": Command(
        "twr.cli.run", "add_view",
        "watch a run live in MuJoCo's viewer (needs a display; Space pauses)",
    ),
    "scenarios": Command("twr.cli.info", "add_scenarios", "list the built-in scenarios"),
    "schema": Command(
        "twr.cli.info", "add_schema",
        "print the JSON Schema of scenario files (TOML tables as JSON objects)",
    ),
    "paper": Command(
        "twr.cli.info", "add_paper", "reproduce the paper's gain, eigenvalues and Figs. 4-7"
    ),
    "balance": Command(
        "twr.cli.balance", "add_arguments",
        "step responses of the inner balance loop on the MuJoCo robot",
    ),
    "sweep": Command(
        "twr.cli.sweep", "add_arguments",
        "Monte Carlo over start postures and scenario parameters, on a Dask cluster",
    ),
    "bench": Command(
        "twr.cli.bench", "add_arguments",
        "benchmarks: `twr bench --list` names them, `twr bench NAME` runs one",
    ),
}  # fmt: skip
"""The subcommands, in the order ``twr --help`` lists them."""
