/*
 * The balancing plant's inner loop in C: twr.balancing_plant.BalancingPlant.advance,
 * for every run without pushes or a state estimator, compiled on first use by
 * twr.compiled (issue 6: the Python per 500 Hz update cost as much as the physics).
 *
 * It is a line-by-line twin of the Python path, in the same floating-point order,
 * with the same libm calls, so that both give the same run to the last bit
 * (tests/test_compiled.py compares them):
 *
 *   Robot.balance_floats        -> balance_state()
 *   BalancingPlant._fallen      -> the checks in advance()
 *   CommandShaper.step          -> shape()
 *   BalanceController.step_one  -> balance_step()
 *   Robot.set_torques, step(n)  -> the end of advance()
 *
 * Parameters P and state S are flat double arrays. Their layout is defined once,
 * in twr.compiled, which passes every index to the compiler as a -D flag
 * (P_STEPS_PER_INNER, S_SHAPER_V, ...). P is read-only here; S holds everything the
 * loop carries between calls, and twr.compiled copies it back into the Python
 * objects after each call. twr_run_batch runs many robots' whole closed loops (one
 * MjData each, one model, the tracking law too) on POSIX threads for twr.batch.
 */
#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

enum { RUNNING = 0, FELL_NONFINITE = 1, FELL_PITCH = 2, FELL_WARNING = 3, MUJOCO_ERROR = 4 };

/*
 * MuJoCo's default error handler exits the process. Inside twr_advance and
 * twr_run_batch, errors jump back instead (the plant then raises
 * mujoco.FatalError, as the Python bindings do). The handler is installed once per
 * process and never removed: swapping a global per call races between threads. The
 * jump buffer is per thread; an error on a thread with none armed goes to the handler
 * that was there before, or, as MuJoCo's own default, ends the process.
 */
static _Thread_local jmp_buf* error_jump = NULL;
static _Thread_local char error_message[512];
static void (*outer_handler)(const char*) = NULL;
static pthread_once_t handler_once = PTHREAD_ONCE_INIT;

static void on_mujoco_error(const char* message) {
  strncpy(error_message, message, sizeof(error_message) - 1);
  error_message[sizeof(error_message) - 1] = '\0';
  if (error_jump) longjmp(*error_jump, 1);
  if (outer_handler) outer_handler(message);
  fprintf(stderr, "ERROR: %s\n", message);  /* MuJoCo's default: a fatal error */
  exit(EXIT_FAILURE);
}

static void install_handler(void) {
  outer_handler = mju_user_error;
  mju_user_error = on_mujoco_error;
}

const char* twr_error_message(void) { return error_message; }

/* min(max(x, lo), hi) with Python's semantics (a NaN x passes through, as there). */
static double clamp(double x, double lo, double hi) {
  double y = (lo > x) ? lo : x;
  return (hi < y) ? hi : y;
}

/* (pitch, pitch rate, forward velocity, yaw rate) from the chassis pose and rates. */
static void balance_state(const mjData* d, const double* P, double s[4]) {
  const mjtNum* r = d->xmat + (int)P[P_XMAT_ADR];
  const mjtNum* qv = d->qvel + (int)P[P_QVEL_ADR];
  double heading = atan2(r[3], r[0]);
  /* sqrt of the sum, not hypot: Python's math.hypot is not libm's (last-bit differences) */
  double pitch = atan2(-r[6], sqrt(r[7] * r[7] + r[8] * r[8]));
  double roll = atan2(r[7], r[8]);
  double vx = qv[0], vy = qv[1], wy = qv[4], wz = qv[5];
  double c = cos(roll), sn = sin(roll);
  s[0] = pitch;
  s[1] = c * wy - sn * wz;
  s[2] = cos(heading) * vx + sin(heading) * vy;
  s[3] = (sn * wy + c * wz) / cos(pitch);
}

/* The command shaper: lead, speed limit, slew on v; rate, rollover, slew on w. */
static void shape(const double* P, double* S, double v_cmd, double w_cmd) {
  double decay = P[P_LEAD_DECAY];
  double q = S[S_LEAD_STATE] = decay * S[S_LEAD_STATE] + (1.0 - decay) * v_cmd;
  v_cmd = q + (v_cmd - q) * P[P_LEAD_GAIN];
  v_cmd = clamp(v_cmd, -P[P_V_MAX], P[P_V_MAX]);
  S[S_SHAPER_V] += clamp(v_cmd - S[S_SHAPER_V], -P[P_DV], P[P_DV]);
  double speed = fabs(S[S_SHAPER_V]);
  double w_turn = P[P_LATERAL_ACCEL_MAX] / ((1e-6 > speed) ? 1e-6 : speed);
  double w_lim = (w_turn < P[P_W_MAX]) ? w_turn : P[P_W_MAX];
  w_cmd = clamp(w_cmd, -w_lim, w_lim);
  S[S_SHAPER_W] += clamp(w_cmd - S[S_SHAPER_W], -P[P_DW], P[P_DW]);
}

static double row_dot(const double* k, const double e[4]) {
  return k[0] * e[0] + k[1] * e[1] + k[2] * e[2] + k[3] * e[3];
}

/* The LQR, or the LQI with its reference model: (left, right) torques, N m. */
static void balance_step(const double* P, double* S, const double s[4], double v_ref,
                         double w_ref, double* left, double* right) {
  double limit = P[P_TORQUE_LIMIT];
  const double* k_left = P + P_K;
  const double* k_right = P + P_K + 4;
  double raw_left, raw_right;
  if (P[P_HAS_INTEGRAL] == 0.0) {
    double e[4] = {s[0], s[1], s[2] - v_ref, s[3] - w_ref};
    raw_left = -row_dot(k_left, e);
    raw_right = -row_dot(k_right, e);
  } else {
    double x_d[4], ul, ur;
    if (P[P_HAS_MODEL] == 0.0) {
      x_d[0] = 0.0, x_d[1] = 0.0, x_d[2] = v_ref, x_d[3] = w_ref;
      ul = 0.0, ur = 0.0;
    } else {
      double* model = S + S_MODEL_STATE;
      if (S[S_MODEL_STARTED] == 0.0) {  /* the model starts at the first state seen */
        for (int i = 0; i < 4; i++) model[i] = s[i];
        S[S_MODEL_STARTED] = 1.0;
      }
      for (int i = 0; i < 4; i++) x_d[i] = model[i];
      double m[4] = {x_d[0], x_d[1], x_d[2] - v_ref, x_d[3] - w_ref};
      ul = clamp(-row_dot(P + P_MODEL_K, m), -limit, limit);
      ur = clamp(-row_dot(P + P_MODEL_K + 4, m), -limit, limit);
      for (int i = 0; i < 4; i++) {  /* rows (a0 a1 a2 a3 b0 b1) of [A B] */
        const double* a = P + P_MODEL + 6 * i;
        model[i] = a[0] * x_d[0] + a[1] * x_d[1] + a[2] * x_d[2] + a[3] * x_d[3]
                   + a[4] * ul + a[5] * ur;
      }
    }
    double e[4] = {s[0] - x_d[0], s[1] - x_d[1], s[2] - x_d[2], s[3] - x_d[3]};
    double i_left = P[P_KI], i_right = P[P_KI + 1];
    double xi = S[S_INTEGRAL];
    raw_left = ul - row_dot(k_left, e) - i_left * xi;
    raw_right = ur - row_dot(k_right, e) - i_right * xi;
    /* Anti-windup: no integration that would push a saturated wheel further. */
    double inc = P[P_DT] * e[2];
    double pl = -i_left * inc, pr = -i_right * inc;
    if (!((raw_left >= limit && pl > 0.0) || (raw_left <= -limit && pl < 0.0)
          || (raw_right >= limit && pr > 0.0) || (raw_right <= -limit && pr < 0.0))) {
      double lim = P[P_INTEGRAL_LIMIT];
      S[S_INTEGRAL] = clamp(xi + inc, -lim, lim);
    }
  }
  S[S_SATURATED] = (fabs(raw_left) >= limit || fabs(raw_right) >= limit) ? 1.0 : 0.0;
  *left = clamp(raw_left, -limit, limit);
  *right = clamp(raw_right, -limit, limit);
}

static int has_warning(const mjData* d) {
  for (int i = 0; i < mjNWARNING; i++) {
    if (d->warning[i].number) return 1;
  }
  return 0;
}

/*
 * The integration states before the last two physics steps, for redo_steps(): before
 * each step its state goes to state[next] and next flips, so state[next ^ 1] is the
 * state before the last step and state[next] the one before the step before it.
 */
typedef struct {
  mjtNum* state[2];
  int next;
  long taken;
} step_log;

static void log_step(const mjModel* m, const mjData* d, step_log* log) {
  mj_getState(m, d, log->state[log->next], mjSTATE_INTEGRATION);
  log->next ^= 1;
  log->taken++;
}

/*
 * Runs `steps` physics steps with the outer command (v m/s, w rad/s) held, the inner
 * loop updating every P[P_STEPS_PER_INNER] steps. Returns RUNNING, or why the robot
 * fell (S[S_FALL_PITCH] then holds the pitch that was seen, rad), or MUJOCO_ERROR
 * (the message from twr_error_message(), on the same thread). Threads may call it at
 * once for different robots (different d and S).
 */
static int advance(const mjModel* m, mjData* d, const double* P, double* S, double v, double w,
                   int steps, step_log* pre) {
  int per_inner = (int)P[P_STEPS_PER_INNER];
  int until_inner = (int)S[S_STEPS_UNTIL_INNER];
  int status = RUNNING;
  while (steps > 0) {
    if (until_inner == 0) {
      double s[4];
      balance_state(d, P, s);
      double pitch = s[0];
      S[S_FALL_PITCH] = pitch;
      if (!isfinite(pitch + s[1] + s[2] + s[3])) {
        status = FELL_NONFINITE;
        break;
      }
      if (fabs(pitch) > P[P_PITCH_LIMIT]) {
        status = FELL_PITCH;
        break;
      }
      if (fabs(pitch) > S[S_PEAK_PITCH]) S[S_PEAK_PITCH] = fabs(pitch);
      shape(P, S, v, w);
      double left, right;
      balance_step(P, S, s, S[S_SHAPER_V], S[S_SHAPER_W], &left, &right);
      S[S_TORQUE_LEFT] = left, S[S_TORQUE_RIGHT] = right;
      double peak = (fabs(right) > fabs(left)) ? fabs(right) : fabs(left);
      if (peak > S[S_PEAK_TORQUE]) S[S_PEAK_TORQUE] = peak;
      S[S_INNER_UPDATES] += 1.0;
      S[S_SATURATED_UPDATES] += S[S_SATURATED];
      d->ctrl[(int)P[P_CTRL_LEFT]] = left / P[P_GEAR_LEFT];
      d->ctrl[(int)P[P_CTRL_RIGHT]] = right / P[P_GEAR_RIGHT];
      until_inner = per_inner;
    }
    int n = (steps < until_inner) ? steps : until_inner;
    for (int i = 0; i < n; i++) {
      if (pre) log_step(m, d, pre);  /* for redo_steps */
      mj_step(m, d);
    }
    S[S_PHYSICS_STEPS] += n;
    steps -= n;
    until_inner -= n;
    if (has_warning(d)) {
      status = FELL_WARNING;
      break;
    }
  }
  S[S_STEPS_UNTIL_INNER] = until_inner;
  return status;
}

/*
 * advance() with MuJoCo errors caught: MUJOCO_ERROR, the message in error_message.
 * `pre`, if not NULL, logs the integration state before each physics step.
 */
static int advance_guarded(const mjModel* m, mjData* d, const double* P, double* S, double v,
                           double w, int steps, step_log* pre) {
  jmp_buf jump;
  volatile int status = MUJOCO_ERROR;
  error_jump = &jump;
  if (!setjmp(jump)) status = advance(m, d, P, S, v, w, steps, pre);
  error_jump = NULL;
  return status;
}

int twr_advance(const mjModel* m, mjData* d, const double* P, double* S, double v, double w,
                int steps) {
  pthread_once(&handler_once, install_handler);
  return advance_guarded(m, d, P, S, v, w, steps, NULL);
}

/* The reduced state the loop sees, for tests: (pitch, pitch rate, forward v, yaw rate). */
void twr_balance_state(const mjData* d, const double* P, double* out) {
  balance_state(d, P, out);
}

#define TWR_MESSAGE 256  /* bytes per robot for a MuJoCo error message */

/*
 * The outer loop of twr.sim.simulate for a batch of ideal runs (twr.batch): the
 * tracking law of TrackingController._command_single, in the same floating-point
 * order with the same libm calls, so that a batch run and a single run give the same
 * run to the last bit (tests/test_batch.py, tests/test_compiled.py). Law constants L (layout L_* from
 * twr.compiled); per robot a table of (n_updates + 1) rows of T_SIZE values, one row
 * per outer update: TWR-B's posture and velocities, and for the linear laws the
 * feedforward u_q and the gain K of u = u_q - K z (eq. 32), so that the fixed-point,
 * feedforward and scheduled laws are one loop here.
 */
enum { LAW_LINEAR = 0, LAW_KANAYAMA = 1 };

static const double PI = 3.141592653589793;  /* math.pi */

/* Python's float a % b (CPython's float_rem; numpy's np.mod does the same). */
static double py_mod(double a, double b) {
  double mod = fmod(a, b);
  if (mod != 0.0) {
    if ((b < 0.0) != (mod < 0.0)) mod += b;
  } else {
    mod = copysign(0.0, b);
  }
  return mod;
}

/* twr.kinematics.wrap_angle_float: to (-pi, pi]. */
static double wrap_angle(double a) { return PI - py_mod(PI - a, 2.0 * PI); }

/* (x m, y m, heading rad in (-pi, pi]) of the axle midpoint, as Robot.posture. */
static void read_posture(const mjData* d, const double* P, double out[3]) {
  const mjtNum* r = d->xmat + (int)P[P_XMAT_ADR];
  const mjtNum* q = d->qpos + (int)P[P_QPOS_ADR];
  out[0] = q[0];
  out[1] = q[1];
  out[2] = wrap_angle(atan2(r[3], r[0]));
}

/* TrackingController._command_single: the limited command (v m/s, w rad/s). */
static void track(const double* L, const double* row, const double a[3], double* v_out,
                  double* w_out) {
  double ex = row[T_XB] - a[0], ey = row[T_YB] - a[1];  /* posture_error_floats */
  double epsi = wrap_angle(row[T_PSIB] - a[2]);
  double c = cos(a[2]), s = sin(a[2]);  /* body_error_floats */
  double z0 = c * ex + s * ey, z1 = -s * ex + c * ey, z2 = epsi;
  double v, w, v_ff;
  double vb = row[T_VB], wb = row[T_WB];
  if (L[L_KIND] == LAW_KANAYAMA) {
    double kx = L[L_GAINS], ky = L[L_GAINS + 1], kth = L[L_GAINS + 2];
    v = vb * cos(z2) + kx * z0;
    w = wb + vb * (ky * z1 + kth * sin(z2));
    v_ff = vb * cos(z2) + kx * 0.0;  /* the law with z0 = 0 */
  } else {  /* _minus_k_z */
    const double* k = row + T_K;
    double vq = row[T_VQ], wq = row[T_WQ];
    v = vq - (k[0] * z0 + k[1] * z1 + k[2] * z2);
    w = wq - (k[3] * z0 + k[4] * z1 + k[5] * z2);
    v_ff = vq - (k[0] * 0.0 + k[1] * z1 + k[2] * z2);
  }
  if (isfinite(L[L_ACCEL_MAX])) {
    double bound = sqrt(2.0 * L[L_ACCEL_MAX] * fabs(z0));
    v = v_ff + clamp(v - v_ff, -bound, bound);
  }
  *v_out = clamp(v, -L[L_V_MAX], L[L_V_MAX]);
  *w_out = clamp(w, -L[L_W_MAX], L[L_W_MAX]);
}

/*
 * Outer updates k_first <= k < k_last of one robot's run, as the loop of
 * twr.sim.simulate: at update k (physics step min(k * spu, total)) the posture is read,
 * the command computed unless the run is done or the robot has fallen, the log row
 * written, and the robot advanced one outer period; `table` holds the rows of these
 * updates only (row k - k_first for update k). A fallen robot gets one more row and
 * stops. The row has the columns of twr.sim.LOG_COLUMNS (C_* offsets; the time
 * C_T is left to the caller, who snaps it to the step grid in Python); column c goes
 * to out[cols[c]] of a row of `width` values, or nowhere if cols[c] < 0. Returns the
 * index of the last row if the run ended, else -1 (call again from k_last);
 * *status as twr_advance's (MUJOCO_ERROR: the message in `message`).
 */
static int run_closed(const mjModel* m, mjData* d, const double* P, double* S, const double* L,
                      const double* table, int k_first, int k_last, int spu, int total,
                      const int* cols, int width, double* log, int* status, char* message,
                      step_log* pre) {
  for (int k = k_first; k < k_last; k++) {
    int step = (k * spu < total) ? k * spu : total;
    int done = step >= total;
    const double* ref = table + (size_t)(k - k_first) * T_SIZE;
    double a[3], s[4], row[C_SIZE], v = NAN, w = NAN;
    read_posture(d, P, a);
    balance_state(d, P, s);
    if (!done && *status == RUNNING) track(L, ref, a, &v, &w);
    row[C_T] = NAN;
    row[C_X_A] = a[0], row[C_Y_A] = a[1], row[C_PSI_A] = a[2];
    row[C_X_B] = ref[T_XB], row[C_Y_B] = ref[T_YB], row[C_PSI_B] = ref[T_PSIB];
    row[C_V_B] = ref[T_VB], row[C_W_B] = ref[T_WB];
    row[C_V_CMD] = v, row[C_W_CMD] = w;
    row[C_V_A] = s[2], row[C_W_A] = s[3];
    row[C_E_X] = ref[T_XB] - a[0];  /* B - A, posture_error_floats */
    row[C_E_Y] = ref[T_YB] - a[1];
    row[C_E_PSI] = wrap_angle(ref[T_PSIB] - a[2]);
    row[C_PITCH] = s[0];
    row[C_TORQUE_LEFT] = S[S_TORQUE_LEFT], row[C_TORQUE_RIGHT] = S[S_TORQUE_RIGHT];
    double* out = log + (size_t)k * width;
    for (int c = 0; c < C_SIZE; c++) {
      if (cols[c] >= 0) out[cols[c]] = row[c];
    }
    if (done || *status != RUNNING) return k;
    int steps = (spu < total - step) ? spu : total - step;
    *status = advance_guarded(m, d, P, S, v, w, steps, pre);
    if (*status == MUJOCO_ERROR && message != error_message) {
      strncpy(message, error_message, TWR_MESSAGE - 1);
    }
  }
  return -1;
}

/*
 * The compiled loops read the state, never a sensor, and sensors feed nothing back: they
 * turn MuJoCo's sensor stage off while they step (the IMU accelerometer costs a second
 * Newton-Euler pass, 6 % of a driving step's instructions). Only the model's
 * disableflags is written, for the call, and restored before returning, so one model
 * must not be stepped by another caller meanwhile (twr never does).
 */
static void set_disableflags(const mjModel* m, int flags) {
  ((mjModel*)m)->opt.disableflags = flags;
}

static void sensor_stage_off(const mjModel* m) {
  set_disableflags(m, m->opt.disableflags | mjDSBL_SENSOR);
}

/* Steps once from `state` with the sensor stage on, keeping the warning counters. */
static void redo_step(const mjModel* m, mjData* d, const mjtNum* state) {
  mjWarningStat warnings[mjNWARNING];
  jmp_buf jump;
  memcpy(warnings, d->warning, sizeof(warnings));
  error_jump = &jump;
  if (!setjmp(jump)) {
    mj_setState(m, d, state, mjSTATE_INTEGRATION);
    mj_step(m, d);
  }
  error_jump = NULL;
  memcpy(d->warning, warnings, sizeof(warnings));
}

/*
 * Runs the last step of a call again from the state logged before it, with the sensor
 * stage on: the same step to the last bit (MuJoCo is deterministic), now with its sensor
 * readings; the warning counters are kept, not counted twice. A step that raised a
 * MuJoCo error raises it again at the same point; its acceleration-stage sensors are
 * then the step's before, which is run again first (a user's mjcb_control is called
 * once or twice more).
 */
static void redo_steps(const mjModel* m, mjData* d, const step_log* log, int failed) {
  const mjtNum* last = log->state[log->next ^ 1];
  if (failed && log->taken >= 2) redo_step(m, d, log->state[log->next]);
  redo_step(m, d, last);
}

/*
 * Calls shorter than this keep the sensor stage: the redo costs about a step a call and
 * skipping saves about 6 % a step (callgrind of simulate(paper-1): 1 s, calls of 10
 * steps, +3.8 %; 4 s, calls of 40 steps, -3.7 %).
 */
enum { SKIP_SENSORS_MIN_STEPS = 32 };

/*
 * run_closed for one robot on the caller's thread (a single run of twr.sim.simulate).
 *
 * The sensor stage is off (sensor_stage_off), as in the batch, but the data is left as
 * the Python loop leaves it: the last physics step of the call is run again from the
 * state logged before it, with the sensors on (redo_steps).
 */
int twr_run_closed(const mjModel* m, mjData* d, const double* P, double* S, const double* L,
                   const double* table, int k_first, int k_last, int spu, int total,
                   const int* cols, int width, double* log, int* status) {
  pthread_once(&handler_once, install_handler);
  int flags = m->opt.disableflags;
  step_log steps = {{NULL, NULL}, 0, 0};
  /* Not with history buffers (delayed sensors), which a skipped stage would leave stale;
   * twr's model has none, and its LQR design (mjd_transitionFD) refuses delays anyway. */
  long planned = (long)(k_last - k_first) * spu;
  if (m->nsensor > 0 && m->nhistory == 0 && !(flags & mjDSBL_SENSOR) &&
      planned >= SKIP_SENSORS_MIN_STEPS) {
    size_t size = (size_t)mj_stateSize(m, mjSTATE_INTEGRATION);
    steps.state[0] = (mjtNum*)malloc(2 * size * sizeof(mjtNum));
    if (steps.state[0]) steps.state[1] = steps.state[0] + size;
  }
  step_log* pre = steps.state[0] ? &steps : NULL;
  if (pre) sensor_stage_off(m);
  int end = run_closed(m, d, P, S, L, table, k_first, k_last, spu, total, cols, width, log,
                       status, error_message, pre);
  set_disableflags(m, flags);
  if (pre && steps.taken > 0) redo_steps(m, d, &steps, *status == MUJOCO_ERROR);
  free(steps.state[0]);
  return end;
}

typedef struct {
  const mjModel* m;
  mjData** d;
  const double *P, *L;
  double* S;              /* n x S_SIZE */
  const double** tables;  /* n: each (n_updates + 1) x T_SIZE */
  int n_updates, spu, total, first, last;
  const int* cols;
  int width;
  double* log;            /* n x (n_updates + 1) x width */
  int *end, *status;
  char* messages;
} run_work;

static void* run_closed_block(void* arg) {
  const run_work* b = (const run_work*)arg;
  size_t rows = (size_t)b->n_updates + 1;
  for (int i = b->first; i < b->last; i++) {
    b->end[i] = run_closed(b->m, b->d[i], b->P, b->S + (size_t)i * S_SIZE, b->L, b->tables[i],
                           0, b->n_updates + 1, b->spu, b->total, b->cols, b->width,
                           b->log + (size_t)i * rows * b->width, &b->status[i],
                           b->messages + (size_t)i * TWR_MESSAGE, NULL);
  }
  return NULL;
}

/*
 * Runs n robots' whole runs (run_closed over every update), on `nthread` threads, each
 * a contiguous block of robots. Returns 0, or -1 if a thread could not start (its robots
 * were not run: the caller must not use the results).
 */
int twr_run_batch(const mjModel* m, mjData** d, const double* P, double* S, const double* L,
                  const double** tables, int n, int n_updates, int spu, int total,
                  const int* cols, int width, double* log, int* end, int* status,
                  char* messages, int nthread) {
  enum { MAX_THREADS = 64 };
  if (nthread < 1) nthread = 1;
  if (nthread > MAX_THREADS) nthread = MAX_THREADS;
  if (nthread > n) nthread = n > 0 ? n : 1;
  run_work work[MAX_THREADS];
  pthread_t threads[MAX_THREADS];
  int started = 0, failed = 0;
  pthread_once(&handler_once, install_handler);
  /* A batch robot's data is the batch's own: its sensors are never read, not even after. */
  int flags = m->opt.disableflags;
  sensor_stage_off(m);
  for (int t = 0; t < nthread; t++) {
    int first = (int)((long)n * t / nthread), last = (int)((long)n * (t + 1) / nthread);
    work[t] = (run_work){m, d, P, L, S, tables, n_updates, spu, total, first, last,
                         cols, width, log, end, status, messages};
  }
  for (int t = 1; t < nthread; t++) {
    if (pthread_create(&threads[t], NULL, run_closed_block, &work[t]) != 0) {
      failed = 1;
      break;
    }
    started = t;
  }
  run_closed_block(&work[0]);
  for (int t = 1; t <= started; t++) pthread_join(threads[t], NULL);
  set_disableflags(m, flags);
  return failed ? -1 : 0;
}
