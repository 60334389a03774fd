"""``twr run`` and ``twr view``: one scenario, its summary and outputs, or its live window."""

from __future__ import annotations

import argparse
import contextlib
import sys
from typing import Any

from twr.cli.common import EXIT_BAD_INPUT, EXIT_OK, float_arg, progress, summary
from twr.core.errors import ConfigError

_VIDEO_OPTIONS = ("fps", "size", "quality", "camera")
"""The options of ``twr run`` that apply to a video (their defaults: twr.viz.settings)."""


def _shared_options(p: argparse.ArgumentParser) -> None:
    """Adds the options ``twr run`` and ``twr view`` share."""
    from twr.config import PLANTS
    from twr.control.laws import KINDS

    p.add_argument("scenario", help="built-in scenario (see `twr scenarios`) or FILE.toml")
    p.add_argument(
        "--plant",
        choices=PLANTS,
        default="mujoco",
        help="mujoco: the balancing robot; kinematic: the paper's ideal unicycle "
        "(default mujoco)",
    )
    p.add_argument("--controller", choices=KINDS, help="override the scenario's controller.kind")
    p.add_argument(
        "--duration",
        type=float_arg("--duration", positive=True),
        metavar="S",
        help="override the scenario's duration, simulated seconds, from one physics step",
    )
    p.add_argument(
        "--model",
        metavar="PATH",
        help="robot MJCF file (or a shipped model: twr, mini) instead of the scenario's",
    )
    p.add_argument("--metrics", metavar="FILE.json", help="write the run's metrics as JSON")


def _size(text: str) -> tuple[int, int]:
    """Parses ``WxH``; its range is checked with the other video options."""
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must be WxH in pixels, got {text!r}") from None
    return w, h


def add_run(p: argparse.ArgumentParser) -> None:
    """Adds ``twr run``'s options and command to its parser."""
    from twr.viz.camera import CAMERAS
    from twr.viz.settings import DEFAULT, QUALITIES, SIDE_RANGE

    _shared_options(p)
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
        type=float_arg("--fps", positive=True),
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
    p.set_defaults(func=run)


def add_view(p: argparse.ArgumentParser) -> None:
    """Adds ``twr view``'s options and command to its parser."""
    from twr.viz.camera import CAMERAS
    from twr.viz.settings import DEFAULT

    _shared_options(p)
    p.add_argument(
        "--speed",
        type=float_arg("--speed", positive=True),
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
    p.set_defaults(func=view)


def scenario_of(args: argparse.Namespace) -> Any:
    """Returns the scenario of ``twr run`` or ``twr view``, with its options applied."""
    from twr import config

    scenario = config.resolve(args.scenario)
    if args.model is not None and args.plant != "mujoco":
        raise ConfigError(
            "--model", "applies to the balancing robot (--plant mujoco): the kinematic plant "
            "has no model"
        )
    if args.model is not None:
        try:
            scenario = config.with_model(scenario, args.model)
        except ConfigError as exc:  # robot.model's message, named by the option given
            raise ConfigError("--model", str(exc).removeprefix(f"{exc.field}: ")) from None
    if args.controller is not None:
        scenario = scenario.with_controller(kind=args.controller)
    if args.duration is not None:
        try:
            scenario = scenario.replace(duration=args.duration)
        except ConfigError as exc:  # the duration's message, named by the option given
            if exc.field != "duration":
                raise
            raise ConfigError("--duration", str(exc).removeprefix(f"{exc.field}: ")) from None
    return scenario


def video_options(args: argparse.Namespace, scenario: Any) -> Any:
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


def run(args: argparse.Namespace) -> int:
    """``twr run``: one run, its summary, and the outputs asked for, fall or not."""
    from twr.core.io import check_outputs, write_json

    # Every output is checked before the run: a bad one must not cost a simulation, nor
    # leave the others written beside a failure.
    outputs = check_outputs(
        {"--metrics": args.metrics, "--log": args.log, "--plot": args.plot, "--video": args.video}
    )
    scenario = scenario_of(args)
    video = video_options(args, scenario)

    from twr.sim.run import simulate, write_log_csv

    recorder = None
    if video is not None:
        from twr.viz.video import VideoRecorder

        recorder = VideoRecorder(args.video, video, duration=scenario.duration)
    try:
        # One progress bar at a time: the video's, when there is one.
        bar = contextlib.nullcontext() if recorder else progress(f"simulating {scenario.name}")
        with bar as show:
            result = simulate(
                scenario,
                plant=args.plant,
                progress=show,
                on_update=recorder.on_update if recorder else None,
            )
        print(summary(result.metrics, result.extras.get("fall_reason", "")))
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


def view(args: argparse.Namespace) -> int:
    """``twr view``: the run in MuJoCo's viewer window, paced at ``--speed``."""
    from twr.core.io import check_outputs, write_json

    outputs = check_outputs(
        {"--screenshot": args.screenshot, "--metrics": args.metrics},
        formats={"--screenshot": (".png",)},
    )
    from twr.viz.camera import check_camera

    check_camera(args.camera, "--camera")
    scenario = scenario_of(args)
    from twr.viz.viewer import LiveView, NoDisplay, WindowClosed, check_display

    try:
        check_display()
    except NoDisplay as exc:
        print(f"twr view: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from twr.sim.run import simulate

    window = LiveView(speed=args.speed, screenshot=args.screenshot, camera=args.camera)
    try:
        result = simulate(scenario, plant=args.plant, on_update=window.on_update)
        print(summary(result.metrics, result.extras.get("fall_reason", "")))
        window.finish()
        if args.metrics:
            write_json(args.metrics, result.metrics)
    except WindowClosed:
        print("twr view: the window was closed before the run ended", file=sys.stderr)
        return EXIT_OK
    finally:
        window.close()
    for _, path in outputs:
        print(f"wrote {path}")
    return EXIT_OK
