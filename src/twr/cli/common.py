"""What the ``twr`` subcommands share: exit statuses, the parser's errors, option types,
progress, warnings as lines, and a run's summary."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
from collections.abc import Iterator
from typing import Any

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT = 0, 1, 2
EXIT_INTERRUPTED, EXIT_TERMINATED = 128 + signal.SIGINT, 128 + signal.SIGTERM


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are the usage, one line naming the problem, and
    exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_BAD_INPUT)


def float_arg(name: str, *, positive: bool = False):
    """Returns an argparse type: a finite number (> 0 if ``positive``), named in its error."""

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
def progress(label: str) -> Iterator[Any]:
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


@contextlib.contextmanager
def warning_lines() -> Iterator[None]:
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


def verdict_text(m: dict, fall_reason: str) -> str:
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


def summary(metrics: dict, fall_reason: str = "") -> str:
    """Returns a run's summary: the verdict on its first line, then the figures."""
    m = metrics
    settle = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:.2f} s"
    return (
        f"{m['scenario']}: {m['controller']} on {m['plant']}, {m['duration_s']:.2f} s simulated: "
        f"{verdict_text(m, fall_reason)}\n"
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
