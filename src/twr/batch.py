"""Many ideal scenarios at once: ``mujoco.batch`` physics, controllers vectorized across robots.

:func:`twr.sim.simulate` with :class:`~twr.balancing_plant.BalancingPlant` pays a
Python loop per robot that costs about as much as its physics (issue 6). Here N
robots share one loop: :class:`mujoco.batch.Batch` steps them on C threads, and
the tracking law, the command shaper and the balance LQR run once per outer /
inner update on arrays with a leading batch axis, so the Python cost is shared
by N robots.

The semantics are those of ``simulate(scenario, plant="mujoco")``, update by
update: the same nominal robot, balance gain and command limits, the same reset,
outer (``controller.rate_hz``), inner (``simulation.inner_rate_hz``) and physics
timing, the same fall rules (pitch beyond the limit or a non-finite state at an
inner update, a MuJoCo warning after a physics call) and the same log rows, of
which only the columns :func:`twr.metrics.compute` reads are kept. A fallen robot
is frozen (no longer stepped); its log ends at the next outer update, as in the
sequential loop. Pitch and heading come from the chassis rotation ``xmat`` as in
:class:`twr.robot.Robot` (one substep behind ``qpos`` after a step, as with
``mj_step``), the rates from the free joint's ``qvel``. The batch's physics is
bit-identical to one ``MjData`` per robot (``mujoco.batch``'s contract); the
controllers' array paths differ from their float paths only in the last bits of
numpy's vectorized trigonometry and matrix products (``tests/test_batch.py``).

Only *ideal* scenarios qualify (:func:`ideal_reason`, then the plant itself must
choose its plain inner loop): no pushes, the true state in the inner loop, no
pose noise, the nominal robot on flat ground. The balance integrator (LQI), if
the plant has one, keeps its state per robot here. The scenarios of one batch
must share everything but the names, robot start and speed, reference and seed
(:func:`batch_key`). Anything else raises ``ValueError``, so that the caller
falls back to :func:`twr.sim.simulate`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mjb

from twr import metrics as met
from twr.balancing_plant import BalancingPlant
from twr.errors import ConfigError
from twr.kinematics import Array, posture_error, wrap_angle
from twr.robot import CHASSIS_BODY, MOTORS, ROOT_JOINT
from twr.scenario import Scenario
from twr.sim import tracking_controller

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # what a batch row holds
_NUMBER = 1  # index of the count in a batch's (nsim, mjNWARN, 2) warning array

# Log columns kept per robot and outer update: what twr.metrics.compute reads.
_E_X, _E_Y, _E_PSI, _PITCH, _TAU_L, _TAU_R, _V_CMD, _W_CMD = range(8)
_N_COLUMNS = 8


@dataclass
class BatchRun:
    """One robot of a batch: its metrics (None after a MuJoCo error) and why it stopped."""

    scenario: Scenario
    metrics: dict[str, Any] | None
    fall_reason: str = ""
    error: str = ""  # a MuJoCo error, as the sequential run would have raised


def ideal_reason(scenario: Scenario) -> str:
    """Returns why ``scenario`` cannot run in a batch, or ``""`` if it can."""
    s = scenario
    if s.pushes:
        return "pushes"
    if s.estimator.kind != "true":
        return f"estimator {s.estimator.kind!r}"
    if s.sensors.pose_noisy:
        return "pose noise"
    if not s.mismatch.nominal:
        return "model mismatch"
    if not s.ground.flat:
        return "ground not flat"
    return ""


def batch_key(scenario: Scenario) -> Scenario:
    """Returns what the scenarios of one batch must share, as a hashable scenario.

    Everything but the name, the seed (unused by an ideal run), the reference and
    TWR-A's start posture and speed.
    """
    robot = dataclasses.replace(scenario.robot, start=(0.0, 0.0, 0.0), speed=0.0)
    return dataclasses.replace(
        scenario, name="", seed=0, reference=type(scenario.reference)(), robot=robot
    )


def simulate_batch(scenarios: Sequence[Scenario], *, nthread: int | None = None) -> list[dict]:
    """Returns the metrics of each scenario, as :func:`twr.sim.simulate` on the mujoco plant.

    Parameters
    ----------
    scenarios
        Ideal scenarios with one :func:`batch_key`.
    nthread
        Physics threads; default all cores.

    Raises
    ------
    ValueError
        A scenario is not ideal, or the scenarios differ in more than their
        starts, speeds and references.
    RuntimeError
        MuJoCo raised an error in a simulation (``simulate`` would have raised).
    """
    runs = run_batch(scenarios, nthread=nthread)
    for run in runs:
        if run.error:
            raise RuntimeError(f"{run.scenario.name}: {run.error}")
    return [run.metrics for run in runs]


def run_batch(scenarios: Sequence[Scenario], *, nthread: int | None = None) -> list[BatchRun]:
    """Returns the :class:`BatchRun` of each scenario (see :func:`simulate_batch`).

    A MuJoCo error in one simulation is that run's ``error``, not an exception.
    """
    wall0 = time.perf_counter()
    scenarios = list(scenarios)
    _check(scenarios)
    loop = _BatchLoop(scenarios, nthread)
    loop.run()
    wall = time.perf_counter() - wall0
    return loop.results(wall)


def _check(scenarios: list[Scenario]) -> None:
    if not scenarios:
        raise ValueError("simulate_batch needs at least one scenario")
    key = batch_key(scenarios[0])
    for s in scenarios:
        reason = ideal_reason(s)
        if reason:
            raise ValueError(f"{s.name}: not an ideal scenario ({reason}); use twr.sim.simulate")
        if batch_key(s) != key:
            raise ValueError(
                f"{s.name}: differs from {scenarios[0].name} in more than the robot start, "
                "speed and reference; batch scenarios of one batch_key together"
            )
    c = scenarios[0].controller
    if not (math.isfinite(c.v_max) and math.isfinite(c.w_max)):
        raise ConfigError(
            "controller.v_max" if not math.isfinite(c.v_max) else "controller.w_max",
            "inf is allowed only on the kinematic plant; the balancing robot needs a limit",
        )


class _BatchLoop:
    """The loop of :func:`twr.sim.simulate` and ``BalancingPlant.advance`` over N robots."""

    def __init__(self, scenarios: list[Scenario], nthread: int | None):
        self.scenarios = scenarios
        first = scenarios[0]
        sim, c = first.simulation, first.controller
        n = self.n = len(scenarios)
        # The plant of the first scenario designs what every robot of the batch shares:
        # nominal robot, balance gain, command limits and shaper, exactly as simulate().
        plant = BalancingPlant(first)
        if plant.advance.__func__ is not BalancingPlant.advance or plant.robot is not plant.nominal:
            raise ValueError(f"{first.name}: the plant runs its robust loop; use twr.sim.simulate")
        self.balance = plant.balance
        # An integrator (LQI) keeps state per robot: held here, swapped in around each step.
        self.has_integrator = getattr(plant.balance, "K_i", None) is not None
        self.limits = plant.limits
        self.controller = tracking_controller(first, accel_max=self.limits.braking_accel)
        shaper = plant.shaper
        self.dv, self.dw = shaper.steps  # slews per inner update
        # The speed channel's lead (decay 0, gain 1: none).
        self.lead_decay, self.lead_gain = shaper.lead
        self.dt = sim.timestep
        self.steps_per_inner = plant.steps_per_inner
        self.pitch_limit = plant.pitch_limit
        self.steps_per_update = round(1.0 / (c.rate_hz * sim.timestep))
        self.total_steps = max(1, round(first.duration / sim.timestep))
        self.n_updates = -(-self.total_steps // self.steps_per_update)  # integer ceiling

        # Physics: each row reset exactly as BalancingPlant.reset resets its robot.
        robot = plant.robot
        model = robot.model
        threads = 0 if nthread is None else int(nthread)
        self.batch = batch = mjb.Batch(model, n, threads)
        row = np.zeros(mujoco.mj_stateSize(model, _STATE))
        if row.size != batch.nstate:
            raise RuntimeError("mujoco.batch rows are not mjSTATE_INTEGRATION states")
        for i, s in enumerate(scenarios):
            plant.reset(np.asarray(s.robot.start, dtype=float), s.robot.speed)
            mujoco.mj_getState(model, robot.data, row, _STATE)
            batch.state[i] = row
        root = batch.joint(ROOT_JOINT)
        self.root_qpos = root.qpos  # (n, 7): x, y, z, quaternion
        self.root_qvel = root.qvel  # (n, 6): world linear velocity, chassis-frame rates
        self.xmat = batch.body(CHASSIS_BODY).xmat  # (n, 9), refreshed by every call
        self.ctrl = batch.bind("ctrl")
        self.time = batch.bind("time")
        self.warning = batch.warning
        actuators = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in MOTORS]
        self.actuators = np.array(actuators)  # (left, right), as Robot.set_torques
        self.gears = model.actuator_gear[actuators, 0].copy()
        # The chassis rotation of the reset state (Robot.reset ends with mj_forward).
        batch.forward(stage=mujoco.mjtStage.mjSTAGE_POS)

        self.shaped_v = np.array([float(s.robot.speed) for s in scenarios])
        self.shaped_w = np.zeros(n)
        self.lead_state = self.shaped_v.copy()  # CommandShaper.reset: at rest in the lead
        self.integral = np.zeros(n)  # BalanceController.reset
        self.model_state: Array | None = None
        self.torques = np.zeros((n, 2))
        self.command = np.full((n, 2), np.nan)
        self.live = np.ones(n, dtype=bool)  # not fallen, not failed
        self.fall_time = np.full(n, np.nan)
        self.steps_done = 0  # physics steps since the start, shared by the live robots
        self.peak_pitch = np.zeros(n)  # rad, as BalancingPlant.peak_pitch
        self.peak_torque = np.zeros(n)  # N m, as BalancingPlant.peak_torque
        self.fall_reason = [""] * n
        self.error = [""] * n
        self.inner_updates = np.zeros(n, dtype=np.int64)
        self.saturated_updates = np.zeros(n, dtype=np.int64)
        self.log = np.full((n, self.n_updates + 1, _N_COLUMNS), np.nan)
        self.end = np.full(n, -1)  # index of each robot's last log row
        self._reference_tables()

    def _reference_tables(self) -> None:
        """Tabulates TWR-B's posture and velocities at the outer updates, per distinct reference."""
        spu, total = self.steps_per_update, self.total_steps
        steps = [min(k * spu, total) for k in range(self.n_updates + 1)]
        # Snapped to the step grid exactly as simulate() does.
        self.t = np.array([round(step * self.dt, 9) for step in steps])
        tables: dict[Any, tuple[Array, Array]] = {}
        which = []
        for s in self.scenarios:
            if s.reference not in tables:
                ref = s.reference.build()
                tables[s.reference] = (
                    np.array([ref.posture(t) for t in self.t.tolist()]),
                    np.array([ref.velocity(t) for t in self.t.tolist()]),
                )
            which.append(s.reference)
        self.ref_posture = np.stack([tables[r][0] for r in which], axis=1)  # (k, n, 3)
        self.ref_velocity = np.stack([tables[r][1] for r in which], axis=1)  # (k, n, 2)

    # -- reading the robots (Robot.posture and Robot._balance_floats, vectorized) ----------

    def posture(self) -> Array:
        """Returns (n, 3) axle-midpoint postures, heading in (-pi, pi], as Robot.posture."""
        xm = self.xmat
        heading = np.arctan2(xm[:, 3], xm[:, 0])  # ZYX heading from the chassis rotation
        heading = wrap_angle(heading)  # arctan2 gives [-pi, pi]; -pi becomes pi
        out = np.empty((self.n, 3))
        out[:, :2] = self.root_qpos[:, :2]
        out[:, 2] = heading
        return out

    def pitch(self) -> Array:
        """Returns the (n,) chassis pitches, rad, as Robot.pitch."""
        xm = self.xmat
        return np.arctan2(-xm[:, 6], np.hypot(xm[:, 7], xm[:, 8]))

    def balance_state(self, idx: slice | Array) -> Array:
        """Returns the (m, 4) reduced states of robots ``idx``, order twr.robot.BALANCE_STATE."""
        xm = self.xmat[idx]
        qv = self.root_qvel[idx]
        r00, r10, r20, r21, r22 = xm[:, 0], xm[:, 3], xm[:, 6], xm[:, 7], xm[:, 8]
        heading = np.arctan2(r10, r00)
        pitch = np.arctan2(-r20, np.hypot(r21, r22))
        roll = np.arctan2(r21, r22)
        vx, vy, wy, wz = qv[:, 0], qv[:, 1], qv[:, 4], qv[:, 5]
        c, s = np.cos(roll), np.sin(roll)
        out = np.empty((len(pitch), 4))
        out[:, 0] = pitch
        out[:, 1] = c * wy - s * wz  # pitch' from the chassis-frame rates
        out[:, 2] = np.cos(heading) * vx + np.sin(heading) * vy
        out[:, 3] = (s * wy + c * wz) / np.cos(pitch)  # heading'
        return out

    # -- the loop -----------------------------------------------------------------------------

    def _live_index(self) -> slice | Array:
        return slice(None) if self.live.all() else np.flatnonzero(self.live)

    def run(self) -> None:
        spu, total = self.steps_per_update, self.total_steps
        steps_until_inner = 0
        for k in range(self.n_updates + 1):
            step = min(k * spu, total)
            done = step >= total
            open_rows = self.end < 0
            if not open_rows.any():
                break
            pa = self.posture()
            pb = self.ref_posture[k]
            self.command[:] = np.nan
            if not done and self.live.any():
                idx = self._live_index()
                vb, wb = self.ref_velocity[k, idx, 0], self.ref_velocity[k, idx, 1]
                self.command[idx] = self.controller.command(pa[idx], pb[idx], vb, wb)
            self._record(k, pa, pb, self.pitch(), open_rows)
            closing = open_rows & (~self.live | done)
            self.end[closing] = k
            if done:
                break
            steps = min(spu, total - step)
            while steps > 0 and self.live.any():
                if steps_until_inner == 0:
                    self._inner_update()
                    steps_until_inner = self.steps_per_inner
                    if not self.live.any():
                        break
                n = min(steps, steps_until_inner)
                self._physics(n)
                steps -= n
                steps_until_inner -= n

    def _record(self, k: int, pa: Array, pb: Array, pitch: Array, rows: Array) -> None:
        e_psi = wrap_angle(pb[:, 2] - pa[:, 2])  # B - A, eqs. (6)-(7)
        values = np.column_stack(
            [
                pb[:, 0] - pa[:, 0],
                pb[:, 1] - pa[:, 1],
                e_psi,
                pitch,
                self.torques,
                self.command,
            ]
        )
        self.log[rows, k] = values[rows]

    def _inner_update(self) -> None:
        idx = self._live_index()
        s = self.balance_state(idx)
        # One reduction each in the common case; the per-robot verdicts only on a fall.
        if not np.isfinite(s).all() or np.abs(s[:, 0]).max() > self.pitch_limit:
            ids = np.arange(self.n)[idx]
            bad = ~np.isfinite(s).all(axis=1)
            tilted = ~bad & (np.abs(s[:, 0]) > self.pitch_limit)
            for j in np.flatnonzero(bad).tolist():
                self._fall(int(ids[j]), "non-finite state")
            for j in np.flatnonzero(tilted).tolist():
                deg = math.degrees(float(s[j, 0]))
                self._fall(int(ids[j]), f"pitch {deg:.1f} deg beyond the limit")
            keep = ~(bad | tilted)
            idx, s = ids[keep], s[keep]
            if not len(idx):
                return
        self.peak_pitch[idx] = np.maximum(self.peak_pitch[idx], np.abs(s[:, 0]))
        v_ref, w_ref = self._shape(idx, self.command[idx, 0], self.command[idx, 1])
        tau = self._balance_step(idx, s, v_ref, w_ref)
        self.peak_torque[idx] = np.maximum(self.peak_torque[idx], np.abs(tau).max(axis=1))
        self.inner_updates[idx] += 1
        self.saturated_updates[idx] += self.balance.saturated
        self.torques[idx] = tau
        self.ctrl[idx, self.actuators] = tau / self.gears  # Robot.set_torques

    def _balance_step(self, idx: slice | Array, s: Array, v_ref: Array, w_ref: Array) -> Array:
        """Returns the torques of robots ``idx``: BalanceController.step's array path."""
        balance = self.balance
        if not self.has_integrator:
            return balance.step(s, v_ref, w_ref)
        balance.integral = self.integral[idx]
        balance.model_state = None if self.model_state is None else self.model_state[idx]
        tau = balance.step(s, v_ref, w_ref)
        self.integral[idx] = balance.integral
        if balance.model_state is not None:
            if self.model_state is None:
                self.model_state = np.zeros((self.n, 4))
            self.model_state[idx] = balance.model_state
        return tau

    def _shape(self, idx: slice | Array, v_cmd: Array, w_cmd: Array) -> tuple[Array, Array]:
        """Returns CommandShaper.step of robots ``idx``, vectorized: lead, slew, w bounded.

        ``min(max(x, lo), hi)`` as ``np.minimum(np.maximum(...))``: the same for
        finite values, and twice as fast as ``np.clip`` on small arrays.
        """
        lim = self.limits
        lo, hi = np.maximum, np.minimum
        v = self.shaped_v[idx]
        w = self.shaped_w[idx]
        q = self.lead_decay * self.lead_state[idx] + (1.0 - self.lead_decay) * v_cmd
        self.lead_state[idx] = q
        v_cmd = q + (v_cmd - q) * self.lead_gain
        v_cmd = hi(lo(v_cmd, -lim.v_max), lim.v_max)
        v = v + hi(lo(v_cmd - v, -self.dv), self.dv)
        # Lateral acceleration v w bounded: the robot would roll over sideways first.
        w_turn = lim.lateral_accel_max / lo(np.abs(v), 1e-6)
        w_lim = hi(lim.w_max, w_turn)
        w_cmd = hi(lo(w_cmd, -w_lim), w_lim)
        w = w + hi(lo(w_cmd - w, -self.dw), self.dw)
        self.shaped_v[idx] = v
        self.shaped_w[idx] = w
        return v, w

    def _physics(self, nstep: int) -> None:
        ids = None if self.live.all() else np.flatnonzero(self.live).astype(np.int32)
        try:
            self.batch.step(ids, nstep=nstep)
        except mjb.SimulationError as exc:
            self.steps_done += nstep
            for i in exc.ids.tolist():
                self.error[i] = f"MuJoCo error: {self.batch.error(i)}"
                self.live[i] = False
                self.fall_time[i] = self._clock()
        else:
            self.steps_done += nstep
        counts = self.warning[:, :, _NUMBER]
        if not counts.any():
            return
        warned = self.live & counts.any(axis=1)
        for i in np.flatnonzero(warned).tolist():
            names = [mujoco.mjtWarning(w).name for w in np.flatnonzero(counts[i]).tolist()]
            self._fall(i, "MuJoCo warning: " + ", ".join(names))

    def _clock(self) -> float:
        """Returns the simulated time, s, from the step count (as BalancingPlant's clock:
        MuJoCo may reset a failed simulation's data.time)."""
        return round(self.steps_done * self.dt, 9)

    def _fall(self, i: int, reason: str) -> None:
        self.live[i] = False
        self.fall_time[i] = self._clock()
        self.fall_reason[i] = reason

    # -- results ------------------------------------------------------------------------------

    def _end_at_fall(self, i: int, t: Array, rows: Array) -> tuple[Array, Array]:
        """Returns the log of fallen robot ``i`` with its last row moved to the fall time,
        as twr.sim.simulate logs it (the robot is frozen from the fall on)."""
        k = self.end[i]
        fall = float(self.fall_time[i])
        pb_grid = self.ref_posture[k, i]
        last = rows[-1]
        pa = pb_grid - last[[_E_X, _E_Y, _E_PSI]]  # the error is B - A
        pb = self.scenarios[i].reference.build().posture(fall)
        t, rows = t.copy(), rows.copy()
        t[-1] = fall
        rows[-1, [_E_X, _E_Y, _E_PSI]] = posture_error(pa, pb)
        return t, rows

    def results(self, wall: float) -> list[BatchRun]:
        """Returns the runs; each robot's wall time is its share of the batch's."""
        share = wall / self.n
        out = []
        for i, s in enumerate(self.scenarios):
            if self.error[i]:
                out.append(BatchRun(s, None, error=self.error[i]))
                continue
            rows = self.log[i, : self.end[i] + 1]
            t = self.t[: self.end[i] + 1]
            if self.fall_reason[i]:
                t, rows = self._end_at_fall(i, t, rows)
            log = {
                "t": t,
                "e_x": rows[:, _E_X],
                "e_y": rows[:, _E_Y],
                "e_psi": rows[:, _E_PSI],
                "pitch": rows[:, _PITCH],
                "torque_left": rows[:, _TAU_L],
                "torque_right": rows[:, _TAU_R],
                "v_cmd": rows[:, _V_CMD],
                "w_cmd": rows[:, _W_CMD],
            }
            fell = bool(self.fall_reason[i])
            inner = int(self.inner_updates[i])
            metrics = met.compute(
                log,
                scenario=s.name,
                plant="mujoco",
                controller=self.controller.kind,
                fell=fell,
                fall_time_s=float(self.fall_time[i]) if fell else None,
                saturation_fraction=self.saturated_updates[i] / inner if inner else 0.0,
                wall_time_s=share,
                peak_pitch_rad=float(self.peak_pitch[i]),
                peak_torque_nm=float(self.peak_torque[i]),
            )
            out.append(BatchRun(s, metrics, fall_reason=self.fall_reason[i]))
        return out
