"""The ``twr`` command line (DESIGN.md).

Exit status: 0 the command completed (a fall is a result, not a failure),
2 bad input (one line on stderr naming the field), 1 internal error.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import sys
from collections.abc import Sequence

from twr.errors import ConfigError, TwrError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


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


def _progress(label: str):
    """Returns a progress callback that draws a bar on stderr when it is a terminal."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        filled = int(30 * fraction)
        sys.stderr.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {100 * fraction:5.1f}%")
        if fraction >= 1.0:
            sys.stderr.write("\n")
        sys.stderr.flush()

    return show


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from twr.scenario import BUILTIN

    for name, (description, _) in BUILTIN.items():
        print(f"{name:10s} {description}")
    return EXIT_OK


def _summary(metrics: dict, fall_reason: str = "") -> str:
    m = metrics
    status = f"FELL at {m['fall_time_s']:.2f} s ({fall_reason})" if m["fell"] else "no fall"
    settle = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:.2f} s"
    return (
        f"{m['scenario']}: {m['controller']} on {m['plant']}, {m['duration_s']:.2f} s simulated, "
        f"{status}\n"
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


def _cmd_run(args: argparse.Namespace) -> int:
    from twr import scenario as sc
    from twr.io import write_json
    from twr.sim import simulate, write_log_csv

    scenario = sc.resolve(args.scenario)
    if args.controller is not None:
        scenario = scenario.with_controller(kind=args.controller)
    if args.duration is not None:
        scenario = scenario.replace(duration=args.duration)
    named = {"--metrics": args.metrics, "--log": args.log, "--plot": args.plot,
             "--video": args.video}  # fmt: skip
    outputs = [p for p in named.values() if p]
    # Every output is checked before the run: a bad one must not cost a simulation, nor
    # leave the others written beside a failure.
    for option, path in named.items():
        if path:
            _check_output(option, path)
    if args.video and not args.video.lower().endswith(".mp4"):
        raise ConfigError(
            "--video", f"writes MP4: the file name must end in .mp4, got {args.video}"
        )
    if args.video:
        _check_video_args(args)

    recorder = None
    if args.video:
        from twr.render import VideoRecorder

        recorder = VideoRecorder(
            args.video,
            fps=args.fps,
            size=args.size,
            quality=args.quality,
            duration=scenario.duration,
        )
    try:
        result = simulate(
            scenario,
            plant=args.plant,
            # One progress bar at a time: the video's, when there is one.
            progress=None if recorder else _progress(f"simulating {scenario.name}"),
            on_update=recorder.on_update if recorder else None,
        )
    except BaseException:
        if recorder:
            recorder.abort()
        raise
    print(_summary(result.metrics, result.extras.get("fall_reason", "")))
    # Every requested output is written, fall or not.
    if args.metrics:
        write_json(args.metrics, result.metrics)
    if args.log:
        write_log_csv(result, args.log)
    if args.plot:
        from twr.plots import plot_run

        plot_run(result, args.plot)
    if recorder:
        recorder.finish(result)
    for path in outputs:
        print(f"wrote {path}")
    return EXIT_OK


def _check_output(option: str, path: str) -> None:
    """Raises ConfigError unless ``path`` can be written as a file."""
    full = os.path.abspath(path)
    parent = os.path.dirname(full)
    if os.path.isdir(full):
        raise ConfigError(option, f"is a directory, not a file: {path}")
    if not os.path.isdir(parent):
        raise ConfigError(option, f"directory does not exist: {parent}")
    if not os.access(parent, os.W_OK):
        raise ConfigError(option, f"directory is not writable: {parent}")


def _check_video_args(args: argparse.Namespace) -> None:
    if args.plant != "mujoco":
        raise ConfigError("--video", "needs --plant mujoco (the kinematic plant has no scene)")


def _cmd_paper(args: argparse.Namespace) -> int:
    from twr import paper

    results = paper.run_batches()
    print(paper.report(results))
    if not args.no_figures:
        for path in paper.write_figures(results, args.out):
            print(f"wrote {path}")
    return EXIT_OK


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WxH in pixels, got {text!r}") from None
    if w <= 0 or h <= 0 or w % 2 or h % 2:
        raise argparse.ArgumentTypeError(
            f"--size needs even positive width and height, got {text!r}"
        )
    return w, h


def build_parser() -> argparse.ArgumentParser:
    """Returns the argument parser of ``twr``."""
    from twr.scenario import PLANTS
    from twr.tracking import KINDS

    parser = _Parser(prog="twr", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("run", help="run a scenario (built-in name or TOML file)")
    p.add_argument("scenario", help="built-in scenario (see `twr scenarios`) or FILE.toml")
    p.add_argument("--plant", choices=PLANTS, default="mujoco")
    p.add_argument("--controller", choices=KINDS, help="override the scenario's controller.kind")
    p.add_argument("--duration", type=_float_arg("--duration", positive=True), help="s")
    p.add_argument("--metrics", metavar="FILE.json")
    p.add_argument("--log", metavar="FILE.csv")
    p.add_argument("--plot", metavar="FILE.png")
    p.add_argument("--video", metavar="FILE.mp4")
    p.add_argument("--fps", type=_float_arg("--fps", positive=True), default=30.0)
    p.add_argument("--size", type=_size, default=(640, 480), metavar="WxH")
    p.add_argument("--quality", choices=("preview", "high"), default="preview")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("scenarios", help="list the built-in scenarios")
    p.set_defaults(func=_cmd_scenarios)

    p = sub.add_parser("paper", help="reproduce the paper's gain, eigenvalues and Figs. 4-7")
    p.add_argument("--out", default="media", help="directory for the figures (default media/)")
    p.add_argument("--no-figures", action="store_true", help="print the comparison only")
    p.set_defaults(func=_cmd_paper)

    p = sub.add_parser(
        "bench",
        help="performance benchmarks (issue 6); `twr bench --help` for options",
        add_help=False,
    )
    p.set_defaults(func=lambda args: EXIT_OK)  # listed for help; main() hands it to twr.bench

    if importlib.util.find_spec("twr.balance_cmd") is not None:  # written with the robot model
        from twr import balance_cmd

        balance_cmd.add_parser(sub)
    if importlib.util.find_spec("twr.sweep") is not None:
        from twr import sweep

        sweep.add_parser(sub)
    return parser


def program_environment() -> None:
    """Sets what twr's programs (``twr``, ``scripts/*.py``) run with, for them and their
    children: MuJoCo's profiling timers off (:func:`twr.robot.mujoco_timers`), unless
    ``TWR_MUJOCO_TIMERS`` is set already. Calling :func:`main` from Python does not."""
    os.environ.setdefault("TWR_MUJOCO_TIMERS", "0")


def program() -> int:
    """The ``twr`` program (console script, ``python -m twr``): :func:`main` as a program."""
    program_environment()
    return main()


def main(argv: Sequence[str] | None = None) -> int:
    """Runs ``twr`` and returns its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["bench"]:  # its own options, parsed by twr.bench (argparse cannot pass them on)
        from twr import bench

        return bench.main(argv[1:])
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except TwrError as exc:
        print(f"twr: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("twr: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # an internal error: say so in one line, traceback on request
        if os.environ.get("TWR_DEBUG"):
            raise
        print(
            f"twr: internal error: {type(exc).__name__}: {exc} (set TWR_DEBUG=1 for a traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
