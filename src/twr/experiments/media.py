"""The main job: reproduce the paper and write every media file (``scripts/make_media.py``).

Writes, into ``media/``:

- ``fig4``-``fig7``: the paper's figures on the kinematic plant (:mod:`twr.experiments.paper`);
- for each of :data:`MUJOCO_RUNS` on the balancing robot: an MP4, a one-page plot
  (trajectories, posture errors, commands and pitch) and the metrics JSON less
  :data:`WALL_CLOCK_KEYS`.

Every file is a function of the code and the pinned libraries alone, so that the job
run again leaves the committed ``media/`` byte for byte as it was; the wall-clock
figures, which differ on every run, are printed instead.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from twr import config as sc
from twr.core.errors import ConfigError
from twr.core.io import check_folder, check_outputs, write_json
from twr.experiments import paper
from twr.sim.run import simulate
from twr.viz.plots import plot_run

MUJOCO_RUNS = (("paper-1", "paper"), ("paper-2", "paper"), ("figure8", "feedforward"))
"""(built-in scenario, controller) pairs shown on the balancing robot."""

STILL = ("paper-2", "paper", 3.5)
"""(built-in scenario, controller, simulated time s) of the README's stills, one per camera
(``high`` quality, 640x480)."""

WALL_CLOCK_KEYS = ("wall_time_s", "realtime_factor")
"""Metrics that measure the machine, not the run: left out of the media JSONs."""


def _stem(out: Path, name: str, kind: str) -> Path:
    return out / f"{name}-{kind}-mujoco"


def _still_paths(out: Path) -> dict[str, Path]:
    from twr.viz.camera import CAMERAS

    return {camera: out / f"still-{camera}.png" for camera in CAMERAS}


def media_files(out: Path, *, video: bool = True) -> list[Path]:
    """Returns every file the main job writes into ``out``."""
    files = [out / name for name in paper.FIGURES]
    for name, kind in MUJOCO_RUNS:
        stem = _stem(out, name, kind)
        files += [stem.with_suffix(".json"), stem.with_suffix(".png")]
        files += [stem.with_suffix(".mp4")] if video else []
    return files + (list(_still_paths(out).values()) if video else [])


def make_stills(out: Path) -> list[Path]:
    """Renders :data:`STILL` from every camera into ``out``; returns the PNGs written."""
    from twr.viz.video import StillRecorder

    name, kind, at = STILL
    recorder = StillRecorder(_still_paths(out), at)
    try:
        simulate(sc.BUILTIN[name][1].with_controller(kind=kind), on_update=recorder.on_update)
    finally:
        recorder.close()
    return recorder.written


def make_mujoco_media(out: Path, *, video: bool = True) -> list[Path]:
    """Runs :data:`MUJOCO_RUNS` on the MuJoCo plant and writes MP4, PNG and JSON for each;
    the videos have the settings of ``twr run --video``
    (:func:`twr.viz.settings.video_settings`)."""
    written = []
    for name, kind in MUJOCO_RUNS:
        scenario = sc.BUILTIN[name][1].with_controller(kind=kind)
        stem = _stem(out, name, kind)
        recorder = None
        if video:
            from twr.viz.settings import video_settings
            from twr.viz.video import VideoRecorder

            settings = video_settings(scenario.duration, scenario.controller.rate_hz)
            recorder = VideoRecorder(stem.with_suffix(".mp4"), settings, duration=scenario.duration)
        try:
            result = simulate(scenario, plant="mujoco", on_update=recorder and recorder.on_update)
        except BaseException:
            if recorder:
                recorder.abort()
            raise
        m = result.metrics
        print(
            f"{name} ({kind}) on mujoco: rms {m['rms_position_error_m']:.4f} m, "
            f"max {m['max_position_error_m']:.4f} m, final {m['final_position_error_m']:.4f} m, "
            f"max pitch {m['max_pitch_deg']:.1f} deg, fell={m['fell']}; "
            f"wall {m['wall_time_s']:.1f} s",
            flush=True,
        )
        write_json(
            stem.with_suffix(".json"), {k: v for k, v in m.items() if k not in WALL_CLOCK_KEYS}
        )
        plot_run(result, stem.with_suffix(".png"))
        written += [stem.with_suffix(".json"), stem.with_suffix(".png")]
        if recorder:
            written.append(recorder.finish(result))
    return written


def main(argv: Sequence[str] = ()) -> int:
    """Writes the paper's Figs. 4-7 and the balancing robot's media into ``--out``."""
    parser = argparse.ArgumentParser(prog="make_media", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="media", help="existing output folder (default media)")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4s and stills")
    args = parser.parse_args(list(argv))
    try:
        out = check_folder("--out", args.out)
        check_outputs([("--out", path) for path in media_files(out, video=not args.no_video)])
    except ConfigError as exc:
        print(f"make_media: error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()

    print("== the paper's results on the kinematic plant ==", flush=True)
    results = paper.run_batches()
    print(paper.report(results))
    written = paper.write_figures(results, out)

    print("== the balancing robot in MuJoCo ==", flush=True)
    written += make_mujoco_media(out, video=not args.no_video)
    if not args.no_video:
        written += make_stills(out)
    for path in written:
        print(f"wrote {path}")
    print(f"main job done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
