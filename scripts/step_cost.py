"""Counts what one physics step of the shipped robot costs, for callgrind (issue 6).

Timings on this VM move by up to 30 % between readings; instruction counts do not.
First record the torques of one closed-loop paper-1 run (the physics the loop steps):

    python scripts/step_cost.py --record /tmp/replay.npz

then replay them, or step the robot at rest with zero control (the bench's a), under
callgrind, counting only inside ``mj_step``:

    valgrind --tool=callgrind --toggle-collect=mj_step \\
        python scripts/step_cost.py {--replay /tmp/replay.npz | --rest} [--no-sensors] [--islands]

``--no-sensors`` turns MuJoCo's sensor stage off (as twr's compiled loops do);
``--islands`` turns constraint islands back on (``models/twr.xml`` disables them).
Divide callgrind's "Collected" by ``--steps`` for instructions per step. The replay
prints the final state, so that two variants can be seen to step alike.
"""

from __future__ import annotations

import argparse
import sys

import mujoco
import numpy as np

from twr.cli import program_environment


def record(path: str) -> None:
    from twr.bench import record_run

    _, start, controls, _ = record_run("paper-1", mujoco.mjtState.mjSTATE_INTEGRATION)
    np.savez(path, start=start, ctrl=controls)
    print(f"recorded {len(controls)} steps to {path}")


def replay(path: str, steps: int, rest: bool, sensors: bool, islands: bool) -> None:
    from twr.robot import Robot

    robot = Robot()
    m, d = robot.model, robot.data
    if not sensors:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    if islands:
        m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    if rest:
        robot.reset()
        d.ctrl[:] = 0.0
        mujoco.mj_step(m, d, nstep=steps)
    else:
        saved = np.load(path)
        if steps > len(saved["ctrl"]):
            sys.exit(f"--steps: the recording has {len(saved['ctrl'])}")
        mujoco.mj_setState(m, d, saved["start"], mujoco.mjtState.mjSTATE_INTEGRATION)
        for ctrl in saved["ctrl"][:steps]:
            d.ctrl[:] = ctrl
            mujoco.mj_step(m, d)
    print("final qpos", d.qpos.tolist())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--record", metavar="NPZ", help="record a paper-1 run's torques")
    what.add_argument("--replay", metavar="NPZ", help="replay them")
    what.add_argument("--rest", action="store_true", help="the robot at rest, zero control")
    parser.add_argument("--no-sensors", action="store_true", help="sensor stage off")
    parser.add_argument("--islands", action="store_true", help="constraint islands on")
    parser.add_argument("--steps", type=int, default=5000, help="physics steps (default 5000)")
    args = parser.parse_args(argv)
    if args.record:
        record(args.record)
    else:
        replay(args.replay, args.steps, args.rest, not args.no_sensors, args.islands)
    return 0


if __name__ == "__main__":
    program_environment()  # as the twr command runs (MuJoCo's timers off)
    sys.exit(main(sys.argv[1:]))
