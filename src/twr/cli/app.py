"""The ``twr`` command line: runs, the paper's numbers, the balance loop, sweeps, benchmarks.

Exit status: 0 the command completed (a fall is a result, not a failure),
2 bad input (one line on stderr naming the option or field; a parse error prints
the usage first), 1 internal error, 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM). Every output is checked before any work (:func:`twr.core.io.check_outputs`).
The contract is ``docs/cli.md``. The subcommands are :data:`twr.cli.commands.COMMANDS`;
only the one being run is loaded.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

from twr.cli.commands import COMMANDS
from twr.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    Parser,
    warning_lines,
)
from twr.core.errors import Terminated, TwrError


def version() -> str:
    """Returns the installed version of twr (the package's own when not installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("twr")
    except PackageNotFoundError:
        from twr import __version__

        return __version__


class _Version(argparse.Action):
    """``--version``: the version is looked up only when asked for."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kw: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, help="show the version and exit", **kw)

    def __call__(self, parser: argparse.ArgumentParser, *_: Any) -> None:
        print(f"twr {version()}")
        parser.exit()


_ALL = object()  # build_parser's default: every subcommand with its options


def build_parser(command: str | None | object = _ALL) -> argparse.ArgumentParser:
    """Returns the argument parser of ``twr``.

    ``command`` names the one subcommand whose options are added (its module loaded);
    the others are listed with their help only. By default all of them are complete.
    """
    parser = Parser(
        prog="twr",
        description="Trajectory tracking of a two-wheeled balancing robot (Uddin, Harno and "
        "Caesarendra, IAENG 2021): the paper's law on an ideal unicycle and on a balancing "
        "robot in MuJoCo.",
        epilog="Exit status: 0 done (a fall is a result), 1 internal error, 2 bad input "
        "(nothing written), 130 interrupted, 143 terminated. The contract: docs/cli.md.",
    )
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name, spec in COMMANDS.items():
        p = sub.add_parser(name, help=spec.help, description=f"twr {name}: {spec.help}.")
        if command is _ALL or command == name:
            getattr(importlib.import_module(spec.module), spec.adder)(p)
    return parser


def _command_of(argv: Sequence[str]) -> str | None:
    """Returns the subcommand ``argv`` names (its first word that is not an option)."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


class _QuietStdout:
    """Standard output that a closed reader (``twr run ... | head -1``) cannot break.

    On the first broken pipe the file descriptor is pointed at the null device: the
    command carries on and writes every file it was asked for, its remaining output
    goes nowhere, and Python's flush at exit finds nothing to complain about.
    """

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def _closed_pipe(self) -> None:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, self._stream.fileno())
        finally:
            os.close(null)

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._closed_pipe()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._closed_pipe()
            self._stream.flush()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _terminate(signum: int, frame: Any) -> None:
    """SIGTERM: unwinds the main thread as Ctrl-C does, so that partial files are removed.

    A child process (a sweep's worker) that inherited the handler dies of the signal
    as it would without it: its parent does the cleaning up.
    """
    if os.getpid() != _program_pid:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGTERM)
        return
    raise Terminated()


_program_pid = -1


def program_environment() -> None:
    """Sets what twr's programs (``twr``, ``scripts/*.py``) run with.

    For them and their children: MuJoCo's profiling timers off
    (:func:`twr.model.robot.mujoco_timers`), unless ``TWR_MUJOCO_TIMERS`` is set already. For
    the program itself: SIGTERM ends it as Ctrl-C does (every partial file removed), and
    a closed standard output ends its printing quietly. Calling :func:`main` from Python
    does none of this.
    """
    global _program_pid
    os.environ.setdefault("TWR_MUJOCO_TIMERS", "0")
    _program_pid = os.getpid()
    signal.signal(signal.SIGTERM, _terminate)
    if not isinstance(sys.stdout, _QuietStdout) and sys.stdout is not None:
        sys.stdout = _QuietStdout(sys.stdout)


def program() -> int:
    """The ``twr`` program (console script, ``python -m twr``): :func:`main` as a program."""
    program_environment()
    code = main()
    viewer = sys.modules.get("twr.viz.viewer")
    if viewer is not None and viewer.window_was_opened():
        # After a viewer window, the interpreter's own teardown can crash (GLFW's and
        # Mesa's exit handlers under Xvfb) after every output is written: end without it.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    """Runs ``twr`` and returns its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(_command_of(argv))
        args = parser.parse_args(argv)
        with warning_lines():
            return args.func(args)
    except TwrError as exc:
        print(f"twr: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Terminated:
        print("twr: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("twr: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # an internal error: say so in one line, traceback on request
        if os.environ.get("TWR_DEBUG"):
            raise
        print(
            f"twr: internal error: {type(exc).__name__}: {exc} (set TWR_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(program())
