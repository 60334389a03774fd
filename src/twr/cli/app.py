"""The ``twr`` command line: runs, the paper's numbers, the balance loop, sweeps, benchmarks.

Exit status: 0 the command completed (a fall is a result, not a failure),
2 bad input (one line on stderr naming the option or field; a parse error prints
the usage first), 1 internal error, 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM). Every output is checked before any work (:func:`twr.core.io.check_outputs`).
The contract is ``docs/cli.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from typing import Any

from twr.core.errors import ConfigError, Terminated, TwrError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM

_VIDEO_OPTIONS = ("fps", "size", "quality", "camera")
"""The options of ``twr run`` that apply to a video (their defaults: twr.viz.settings)."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are the usage, one line naming the problem, and
    exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def version() -> str:
    """Returns the installed version of twr (the package's own when not installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("twr")
    except PackageNotFoundError:
        from twr import __version__

        return __version__


def _float_arg(name: str, *, positive: bool = False):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(value) or (positive and value <= 0):
            raise argparse.ArgumentTypeError(
                f"{name} must be a finite number{' > 0' if positive else ''}, got {text!r}"
            )
        return value

    return parse


@contextlib.contextmanager
def _progress(label: str) -> Iterator[Any]:
    """Yields a ``progress(fraction)`` callback drawing a bar on stderr when it is a
    terminal, else None; the bar is closed on leaving."""
    from twr.core.io import progress_bar

    bar = progress_bar(100.0, label, "%")
    if bar is None:
        yield None
        return
    bar.bar_format = "{desc} {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"

    def show(fraction: float) -> None:
        bar.update(100.0 * min(fraction, 1.0) - bar.n)

    try:
        yield show
    finally:
        bar.close()


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from twr.config import BUILTIN

    for name, (description, _) in BUILTIN.items():
        print(f"{name:10s} {description}")
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    from twr import config as scenario

    print(json.dumps(scenario.json_schema(), indent=2))
    return EXIT_OK


def _verdict_text(m: dict, fall_reason: str) -> str:
    """Returns the run's verdict in words: the one word of the metrics, and when or why."""
    verdict = m["verdict"]
    if verdict == "FELL":
        return f"FELL at {m['fall_time_s']:.2f} s ({fall_reason})"
    if verdict == "LOST":
        return f"LOST at {m['tracking_lost_time_s']:.2f} s"
    if verdict == "TRACKING":
        return f"TRACKING (settled at {m['settling_time_s']:.2f} s)"
    return (
        f"NOT CONVERGED (final error {m['final_position_error_m']:.3g} m, "
        f"{m['final_heading_error_deg']:.3g} deg)"
    )


def _summary(metrics: dict, fall_reason: str = "") -> str:
    m = metrics
    settle = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:.2f} s"
    return (
        f"{m['scenario']}: {m['controller']} on {m['plant']}, {m['duration_s']:.2f} s simulated: "
        f"{_verdict_text(m, fall_reason)}\n"
        f"  position error  rms {m['rms_position_error_m']:.4f} m"
        f"  max {m['max_position_error_m']:.4f} m  final {m['final_position_error_m']:.4f} m\n"
        f"  heading error   max {m['max_heading_error_deg']:.3f} deg  "
        f"final {m['final_heading_error_deg']:.3f} deg   settling {settle}\n"
        f"  max pitch {m['max_pitch_deg']:.2f} deg  max torque {m['max_wheel_torque_nm']:.3f} N m"
        f"  saturated {100 * m['torque_saturation_fraction']:.1f} %"
        f"  commands |v| <= {m['max_command_v_mps']:.3f} m/s"
        f"  |w| <= {m['max_command_w_radps']:.3f} rad/s\n"
        f"  wall {m['wall_time_s']:.3f} s  ({m['realtime_factor']:.1f}x real time)"
    )


def _video_options(args: argparse.Namespace, scenario: Any) -> Any:
    """Returns the video's settings (:func:`twr.viz.settings.video_settings`), None
    without ``--video``; refuses video options without it."""
    if not args.video:
        for name in _VIDEO_OPTIONS:
            if getattr(args, name) is not None:
                raise ConfigError(f"--{name}", "applies to a video: give --video FILE.mp4 too")
        return None
    if args.plant != "mujoco":
        raise ConfigError("--video", "needs --plant mujoco (the kinematic plant has no scene)")
    from twr.viz.settings import video_settings

    options = {name: getattr(args, name) for name in _VIDEO_OPTIONS}
    return video_settings(scenario.duration, scenario.controller.rate_hz, **options)


def _scenario(args: argparse.Namespace) -> Any:
    """Returns the scenario of ``twr run`` or ``twr view``, with its options applied."""
    from twr import config as sc

    scenario = sc.resolve(args.scenario)
    if args.model is not None and args.plant != "mujoco":
        raise ConfigError(
            "--model", "applies to the balancing robot (--plant mujoco): the kinematic plant "
            "has no model"
        )
    if args.model is not None:
        try:
            scenario = sc.with_model(scenario, args.model)
        except ConfigError as exc:  # robot.model's message, named by the option given
            raise ConfigError("--model", str(exc).removeprefix(f"{exc.field}: ")) from None
    if args.controller is not None:
        scenario = scenario.with_controller(kind=args.controller)
    if args.duration is not None:
        scenario = scenario.replace(duration=args.duration)
    return scenario


@contextlib.contextmanager
def _warning_lines() -> Iterator[None]:
    """Prints each :class:`~twr.core.errors.TwrWarning` as one line ``twr: warning: ...`` on
    stderr, as it is raised; other warnings are shown as Python shows them."""
    import warnings

    from twr.core.errors import TwrWarning

    with warnings.catch_warnings():
        shown = warnings.showwarning

        def show(message: Any, category: type, *rest: Any, **kw: Any) -> None:
            if issubclass(category, TwrWarning):
                print(f"twr: warning: {' '.join(str(message).split())}", file=sys.stderr)
            else:
                shown(message, category, *rest, **kw)

        warnings.showwarning = show
        yield


def _cmd_run(args: argparse.Namespace) -> int:
    from twr.core.io import check_outputs, write_json

    # Every output is checked before the run: a bad one must not cost a simulation, nor
    # leave the others written beside a failure.
    outputs = check_outputs(
        {"--metrics": args.metrics, "--log": args.log, "--plot": args.plot, "--video": args.video}
    )
    scenario = _scenario(args)
    video = _video_options(args, scenario)

    from twr.sim.loop import simulate, write_log_csv

    recorder = None
    if video is not None:
        from twr.viz.video import VideoRecorder

        recorder = VideoRecorder(args.video, video, duration=scenario.duration)
    try:
        # One progress bar at a time: the video's, when there is one.
        bar = contextlib.nullcontext() if recorder else _progress(f"simulating {scenario.name}")
        with bar as progress:
            result = simulate(
                scenario,
                plant=args.plant,
                progress=progress,
                on_update=recorder.on_update if recorder else None,
            )
        print(_summary(result.metrics, result.extras.get("fall_reason", "")))
        # Every requested output is written, fall or not.
        if args.metrics:
            write_json(args.metrics, result.metrics)
        if args.log:
            write_log_csv(result, args.log)
        if args.plot:
            from twr.viz.plots import plot_run

            plot_run(result, args.plot)
        if recorder:
            recorder.finish(result)
    except BaseException:
        if recorder:
            recorder.abort()  # the partial video goes, whatever stopped the command
        raise
    for _, path in outputs:
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_view(args: argparse.Namespace) -> int:
    from twr.core.io import check_outputs, write_json

    outputs = check_outputs(
        {"--screenshot": args.screenshot, "--metrics": args.metrics},
        formats={"--screenshot": (".png",)},
    )
    from twr.viz.camera import check_camera

    check_camera(args.camera, "--camera")
    scenario = _scenario(args)
    from twr.viz.viewer import LiveView, NoDisplay, WindowClosed, check_display

    try:
        check_display()
    except NoDisplay as exc:
        print(f"twr view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from twr.sim.loop import simulate

    view = LiveView(speed=args.speed, screenshot=args.screenshot, camera=args.camera)
    try:
        result = simulate(scenario, plant=args.plant, on_update=view.on_update)
        print(_summary(result.metrics, result.extras.get("fall_reason", "")))
        view.finish()
        if args.metrics:
            write_json(args.metrics, result.metrics)
    except WindowClosed:
        print("twr view: the window was closed before the run ended", file=sys.stderr)
        return EXIT_OK
    finally:
        view.close()
    for _, path in outputs:
        print(f"wrote {path}")
    return EXIT_OK


def _cmd_paper(args: argparse.Namespace) -> int:
    from twr.core.io import check_folder, check_outputs
    from twr.experiments import paper

    if not args.no_figures:
        folder = check_folder("--out", args.out)
        check_outputs([("--out", folder / name) for name in paper.FIGURES])
    results = paper.run_batches()
    print(paper.report(results))
    if not args.no_figures:
        for path in paper.write_figures(results, args.out):
            print(f"wrote {path}")
    return EXIT_OK


def _size(text: str) -> tuple[int, int]:
    """Parses ``WxH``; its range is checked with the other video options."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WxH in pixels, got {text!r}") from None
    return w, h


def build_parser() -> argparse.ArgumentParser:
    """Returns the argument parser of ``twr``."""
    from twr.config import PLANTS
    from twr.control.laws import KINDS
    from twr.viz.camera import CAMERAS
    from twr.viz.settings import DEFAULT, QUALITIES, SIDE_RANGE

    parser = _Parser(
        prog="twr",
        description="Trajectory tracking of a two-wheeled balancing robot (Uddin, Harno and "
        "Caesarendra, IAENG 2021): the paper's law on an ideal unicycle and on a balancing "
        "robot in MuJoCo.",
        epilog="Exit status: 0 done (a fall is a result), 1 internal error, 2 bad input "
        "(nothing written), 130 interrupted, 143 terminated. The contract: docs/cli.md.",
    )
    parser.add_argument("--version", action="version", version=f"twr {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def run_options(p: argparse.ArgumentParser) -> None:  # twr run's and twr view's
        p.add_argument("scenario", help="built-in scenario (see `twr scenarios`) or FILE.toml")
        p.add_argument(
            "--plant",
            choices=PLANTS,
            default="mujoco",
            help="mujoco: the balancing robot; kinematic: the paper's ideal unicycle "
            "(default mujoco)",
        )
        p.add_argument(
            "--controller", choices=KINDS, help="override the scenario's controller.kind"
        )
        p.add_argument(
            "--duration",
            type=_float_arg("--duration", positive=True),
            metavar="S",
            help="override the scenario's duration, simulated seconds",
        )
        p.add_argument(
            "--model",
            metavar="PATH",
            help="robot MJCF file (or a shipped model: twr, mini) instead of the scenario's",
        )
        p.add_argument("--metrics", metavar="FILE.json", help="write the run's metrics as JSON")

    p = sub.add_parser("run", help="run a scenario (built-in name or TOML file)")
    run_options(p)
    p.add_argument(
        "--log", metavar="FILE.csv", help="write the log, one row per outer-loop update, as CSV"
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        help="write a one-page plot: trajectories, errors, commands, pitch (.png, .svg or .pdf)",
    )
    p.add_argument("--video", metavar="FILE.mp4", help="render the run off-screen to an H.264 MP4")
    width, height = DEFAULT.size
    p.add_argument(
        "--fps",
        type=_float_arg("--fps", positive=True),
        metavar="HZ",
        help=f"video frames per simulated second, at most the scenario's outer rate "
        f"(controller.rate_hz) (default {DEFAULT.fps:g}; needs --video)",
    )
    p.add_argument(
        "--size",
        type=_size,
        metavar="WxH",
        help=f"video frame size, even pixels from {SIDE_RANGE[0]} to {SIDE_RANGE[1]} a side "
        f"(default {width}x{height}; needs --video)",
    )
    p.add_argument(
        "--quality",
        choices=QUALITIES,
        help="preview: no shadows, reflections or multisampling, fast; high: the model's "
        f"visuals (default {DEFAULT.quality}; needs --video)",
    )
    p.add_argument(
        "--camera",
        metavar="|".join(CAMERAS),
        help="chase: behind TWR-A; top: down on both robots, the paper's x-y view; side: "
        f"beside TWR-A (default {DEFAULT.camera}; needs --video)",
    )
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser(
        "view", help="watch a run live in MuJoCo's viewer (needs a display; Space pauses)"
    )
    run_options(p)
    p.add_argument(
        "--speed",
        type=_float_arg("--speed", positive=True),
        default=1.0,
        metavar="X",
        help="simulated seconds per wall-clock second (default 1: real time)",
    )
    p.add_argument(
        "--screenshot",
        metavar="FILE.png",
        help="after the run, save the window to this PNG and close it",
    )
    p.add_argument(
        "--camera",
        default=DEFAULT.camera,
        metavar="|".join(CAMERAS),
        help="chase: tracks TWR-A, turned and zoomed with the mouse; top: down on both "
        "robots, the paper's x-y view; side: beside TWR-A (top and side move the camera "
        "themselves; default chase)",
    )
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser(
        "schema", help="print the JSON Schema of scenario files (TOML tables as JSON objects)"
    )
    p.set_defaults(func=_cmd_schema)

    p = sub.add_parser("paper", help="reproduce the paper's gain, eigenvalues and Figs. 4-7")
    p.add_argument(
        "--out",
        default="media",
        metavar="DIR",
        help="existing folder for the four figures' PNGs (default media)",
    )
    p.add_argument("--no-figures", action="store_true", help="print the comparison only")
    p.set_defaults(func=_cmd_paper)

    from twr.cli import bench as bench_cmd

    bench_cmd.add_parser(sub)

    from twr.cli import balance

    balance.add_parser(sub)
    from twr.cli import sweep as sweep_cmd

    sweep_cmd.add_parser(sub)
    return parser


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
        parser = build_parser()
        args = parser.parse_args(argv)
        with _warning_lines():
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
