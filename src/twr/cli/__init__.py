"""The `twr` command line (docs/cli.md)."""

from twr.cli.app import build_parser, main, program, program_environment, version

__all__ = ["build_parser", "main", "program", "program_environment", "version"]
