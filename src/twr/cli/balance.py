"""``twr balance``: the command line of the inner loop's step responses
(:mod:`twr.experiments.steps`)."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Adds ``twr balance``'s options and command to its parser."""
    p.add_argument(
        "--tilt",
        type=float,
        default=10.0,
        metavar="DEG",
        help="initial pitch of the tilt run, degrees, within the fall pitch (default 10)",
    )
    p.add_argument(
        "--v-step",
        type=float,
        default=1.0,
        metavar="M/S",
        help="forward-velocity step, m/s (default 1.0)",
    )
    p.add_argument(
        "--w-step",
        type=float,
        default=0.8,
        metavar="RAD/S",
        help="yaw-rate step, rad/s (default 0.8)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=5.0,
        metavar="S",
        help="length of each run, simulated seconds (default 5; bounded by memory)",
    )
    p.add_argument(
        "--rate", type=float, default=500.0, metavar="HZ", help="inner-loop rate, Hz (default 500)"
    )
    p.add_argument(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="write a plot of the runs: responses, pitch, torques (.png, .svg or .pdf)",
    )
    p.add_argument(
        "--model",
        metavar="PATH.xml",
        default=None,
        help="robot MJCF to run (models/README.md, the model contract) or a shipped model's "
        "name (mini, twr); default: twr",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs the three step responses, prints the table, plots if asked; returns 0."""
    from twr.config import model_file
    from twr.core.errors import ConfigError
    from twr.core.io import check_outputs
    from twr.experiments import steps
    from twr.model.robot import load_robot

    check_outputs({"--plot": args.plot})
    steps.check(args.tilt, args.v_step, args.w_step, args.duration, args.rate)
    robot = None
    if args.model is not None:
        try:
            robot = load_robot(model_file(args.model))
        except ValueError as exc:
            raise ConfigError("--model", str(exc)) from None
    responses = steps.run_balance(
        tilt_deg=args.tilt,
        v_step=args.v_step,
        w_step=args.w_step,
        duration=args.duration,
        rate_hz=args.rate,
        robot=robot,
    )
    print(steps.format_table(responses))
    if args.plot:
        steps.plot_responses(responses, args.plot)
        print(f"wrote {args.plot}")
    return 0
