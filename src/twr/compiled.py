"""The closed loop compiled: C twins of the Python paths (issue 6).

At 500 Hz the Python inner loop (state read, command shaping, LQI, fall checks)
cost about as much as the physics it drives. ``_inner.c`` does the same
arithmetic, in the same floating-point order, and calls ``mj_step`` itself, so one
ctypes call covers a whole outer period (:meth:`InnerLoop.advance`). It also twins
the outer loop of :func:`twr.sim.simulate` with the tracking law's float path, so
that a whole run, or a batch of runs, is one call (:meth:`InnerLoop.run_closed`,
:meth:`BatchLoop.run_closed`). :class:`InnerLoop` is the bridge: it packs the
plant's constants into a parameter array once, carries the loop's state in a second
array, and copies that state back into the Python objects after every call, so that
the plant, the shaper and the balance controller always read as if the Python path
had run (tests/test_compiled.py checks that all paths give the same run).
The constants are packed when the loop is built: a plant whose gains, limits or
shaper are changed afterwards must call ``BalancingPlant.rebuild_inner_loop()``.

The C source is compiled on first use with the system C compiler (``$CC`` or
``cc``) against the headers and library of the installed ``mujoco`` wheel, and the
shared library is kept in a cache directory (``$TWR_CACHE_DIR``, else
``$XDG_CACHE_HOME/twr`` or ``~/.cache/twr``, else a per-user directory under the
system's temp dir) under a name that hashes the source, the compiler and flags, the
mujoco version and the platform; a cached file that does not load is built again.
Without a compiler, or with ``TWR_COMPILED=0``, :func:`load` returns None and the
plant keeps its Python loop (same results, the closed loop about 2x slower); the
reason is printed once on stderr.
"""

from __future__ import annotations

import ctypes
import glob
import hashlib
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

import mujoco
import numpy as np

from twr.sim import LOG_COLUMNS

_SOURCE = Path(__file__).with_name("_inner.c")

# Layout of the parameter array P and the state array S: (name, length). The C
# source knows them only as the -D P_<NAME> / S_<NAME> offsets built from these.
_PARAMS = (
    ("steps_per_inner", 1),
    ("xmat_adr", 1),  # offset of the chassis rotation matrix in data.xmat
    ("qpos_adr", 1),  # offset of the free joint's position in data.qpos
    ("qvel_adr", 1),  # offset of the free joint's velocity in data.qvel
    ("ctrl_left", 1),
    ("ctrl_right", 1),
    ("gear_left", 1),
    ("gear_right", 1),
    ("pitch_limit", 1),  # rad
    ("lead_decay", 1),
    ("lead_gain", 1),
    ("v_max", 1),
    ("w_max", 1),
    ("dv", 1),  # slew per inner update, m/s
    ("dw", 1),  # rad/s
    ("lateral_accel_max", 1),
    ("torque_limit", 1),
    ("has_integral", 1),
    ("has_model", 1),
    ("dt", 1),  # inner period, s
    ("integral_limit", 1),
    ("k", 8),  # LQR gain rows (left, right)
    ("ki", 2),
    ("model", 24),  # reference model rows [A B], 4 x 6
    ("model_k", 8),  # reference model gain rows
)
_STATE = (
    ("shaper_v", 1),
    ("shaper_w", 1),
    ("lead_state", 1),
    ("integral", 1),
    ("model_started", 1),
    ("model_state", 4),
    ("saturated", 1),
    ("torque_left", 1),
    ("torque_right", 1),
    ("peak_pitch", 1),
    ("peak_torque", 1),
    ("steps_until_inner", 1),
    ("physics_steps", 1),
    ("inner_updates", 1),
    ("saturated_updates", 1),
    ("fall_pitch", 1),
)


# The tracking law of the closed loop (run_closed in _inner.c): constants L, and one
# table row T per outer update.
_LAW = (
    ("kind", 1),  # LAW_LINEAR (u = u_q - K z) or LAW_KANAYAMA
    ("v_max", 1),  # m/s
    ("w_max", 1),  # rad/s
    ("accel_max", 1),  # m/s^2, inf for no bound on the along-track correction
    ("gains", 3),  # Kanayama's (K_x, K_y, K_theta)
)
_TABLE = (
    ("xb", 1),  # TWR-B's posture: m, m, rad
    ("yb", 1),
    ("psib", 1),
    ("vb", 1),  # TWR-B's velocities: m/s, rad/s
    ("wb", 1),
    ("vq", 1),  # the linear laws' u_q: m/s, rad/s
    ("wq", 1),
    ("k", 6),  # and their gain K, rows (v, w)
)
LAW_LINEAR, LAW_KANAYAMA = 0, 1
# The closed loop writes rows of twr.sim.LOG_COLUMNS (offsets C_<NAME>), or a choice of them.
_LOG = {name: i for i, name in enumerate(LOG_COLUMNS)}


def _offsets(layout: tuple[tuple[str, int], ...]) -> tuple[dict[str, int], int]:
    offsets, n = {}, 0
    for name, length in layout:
        offsets[name] = n
        n += length
    return offsets, n


_P, _NP = _offsets(_PARAMS)
_S, _NS = _offsets(_STATE)
_L, _NL = _offsets(_LAW)
_T, _NT = _offsets(_TABLE)

# Status codes of twr_advance (the enum at the top of _inner.c).
FELL_NONFINITE = 1
FELL_PITCH = 2
FELL_WARNING = 3
MUJOCO_ERROR = 4

_FLAGS = ("-O2", "-fPIC", "-shared", "-pthread", "-ffp-contract=off", "-std=c11")

_library: ctypes.CDLL | None = None
_failure: str | None = None


def _defines() -> list[str]:
    return (
        [f"-DP_{k.upper()}={v}" for k, v in _P.items()]
        + [f"-DS_{k.upper()}={v}" for k, v in _S.items()]
        + [f"-DS_SIZE={_NS}"]
        + [f"-DL_{k.upper()}={v}" for k, v in _L.items()]
        + [f"-DT_{k.upper()}={v}" for k, v in _T.items()]
        + [f"-DT_SIZE={_NT}"]
        + [f"-DC_{k.upper()}={v}" for k, v in _LOG.items()]
        + [f"-DC_SIZE={len(_LOG)}"]
    )


def _cache_dirs() -> list[Path]:
    """Returns where the library may be kept, in order of preference."""
    if os.environ.get("TWR_CACHE_DIR"):
        return [Path(os.environ["TWR_CACHE_DIR"])]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    # An unwritable home still leaves a per-user directory under the system temp dir.
    return [Path(base) / "twr", Path(tempfile.gettempdir()) / f"twr-{os.getuid()}"]


def mujoco_library_path() -> str:
    """Returns the path of the ``libmujoco`` that the ``mujoco`` wheel loads."""
    here = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    if not found:
        raise OSError(f"no libmujoco.so in {here}")
    return found[0]


def _compile(compiler: list[str], command: list[str], lib: str, target: Path) -> None:
    """Compiles ``_inner.c`` to ``target`` atomically; raises OSError on failure."""
    target.parent.mkdir(parents=True, exist_ok=True)
    # Build beside the target and rename: concurrent processes never load half a file.
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=target.parent)
    os.close(fd)
    try:
        link = [f"-L{os.path.dirname(lib)}", f"-l:{os.path.basename(lib)}"]
        link += [f"-Wl,-rpath,{os.path.dirname(lib)}", "-lm", "-lpthread"]
        done = subprocess.run(
            [*compiler, *command, str(_SOURCE), "-o", tmp, *link],
            capture_output=True,
            text=True,
            timeout=120,
        )
        if done.returncode != 0:
            first = (done.stderr.strip().splitlines() or ["?"])[0]
            raise OSError(f"{os.path.basename(compiler[0])} failed: {first}")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o755 & ~umask)  # mkstemp makes it 0600: others could not load it
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _bind(library: ctypes.CDLL) -> ctypes.CDLL:
    fn = library.twr_advance
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_double, ctypes.c_double, ctypes.c_int]
    pointer, integer = ctypes.c_void_p, ctypes.c_int
    one = library.twr_run_closed
    one.restype = integer
    one.argtypes = [pointer] * 6 + [integer] * 4 + [pointer, integer, pointer, pointer]
    many = library.twr_run_batch
    many.restype = integer
    many.argtypes = [pointer] * 6 + [integer] * 4 + [pointer, integer] + [pointer] * 4
    many.argtypes += [integer]
    library.twr_error_message.restype = ctypes.c_char_p
    library.twr_error_message.argtypes = []
    library.twr_balance_state.restype = None
    library.twr_balance_state.argtypes = [ctypes.c_void_p] * 3
    return library


def _build() -> ctypes.CDLL:
    """Compiles ``_inner.c`` (unless cached) and loads it; raises OSError on failure."""
    compiler = shlex.split(os.environ.get("CC", "cc"))
    if not compiler or shutil.which(compiler[0]) is None:
        raise OSError(f"no C compiler ({' '.join(compiler) or 'cc'}) on PATH")
    compiler[0] = str(shutil.which(compiler[0]))
    include = os.path.join(os.path.dirname(mujoco.__file__), "include")
    lib = mujoco_library_path()
    command = [*_FLAGS, *_defines(), f"-I{include}"]
    parts = [_SOURCE.read_bytes(), " ".join(compiler + command), mujoco.__version__, lib]
    parts += [platform.machine(), platform.platform()]
    key = hashlib.sha256(
        b"\0".join(p if isinstance(p, bytes) else p.encode() for p in parts)
    ).hexdigest()[:16]
    errors = []
    for directory in _cache_dirs():
        target = directory / f"twr_inner_{key}.so"
        try:
            if target.exists():
                try:
                    return _bind(ctypes.CDLL(str(target)))
                except OSError:  # a broken or foreign file: build it again
                    target.unlink()
            _compile(compiler, command, lib, target)
            return _bind(ctypes.CDLL(str(target)))
        except OSError as exc:
            errors.append(f"{directory}: {exc}")
    raise OSError("; ".join(errors))


def load() -> ctypes.CDLL | None:
    """Returns the compiled inner loop, or None (with the reason printed once) if unavailable."""
    global _library, _failure
    if os.environ.get("TWR_COMPILED", "1").strip() == "0":
        return None
    if _library is None and _failure is None:
        try:
            _library = _build()
        except (OSError, subprocess.SubprocessError) as exc:
            _failure = str(exc)
            print(f"twr: inner loop runs in Python (slower): {_failure}", file=sys.stderr)
    return _library


def failure() -> str | None:
    """Returns why the compiled loop could not be loaded, or None."""
    return _failure


def _pack(params: dict[str, object], layout: tuple[tuple[str, int], ...] = _PARAMS) -> np.ndarray:
    """Returns the flat array of a layout (default: the parameters P) from a dict of
    every name of the layout."""
    offsets, size = _offsets(layout)
    missing = set(offsets) - set(params)
    if missing:
        raise ValueError(f"compiled inner loop: parameters missing: {sorted(missing)}")
    p = np.zeros(size)
    for name, length in layout:
        values = np.ravel(np.asarray(params[name], dtype=float))
        if values.size != length:
            raise ValueError(f"compiled inner loop: {name} has {values.size} values, not {length}")
        p[offsets[name] : offsets[name] + length] = values
    return p


def column_map(columns: Iterable[str]) -> np.ndarray:
    """Returns, for each of twr.sim.LOG_COLUMNS, its index among ``columns`` or -1."""
    columns = list(columns)
    unknown = set(columns) - set(_LOG)
    if unknown:
        raise ValueError(f"compiled closed loop: no log columns {sorted(unknown)}")
    return np.array([columns.index(c) if c in columns else -1 for c in LOG_COLUMNS], np.intc)


def law_table(columns: dict[str, object], rows: int) -> np.ndarray:
    """Returns a tracking-law table for :meth:`BatchLoop.run_closed`: ``rows`` rows of
    the table layout, from a dict mapping each name to an array of ``rows`` values
    (``k``: ``rows`` x 6)."""
    table = np.zeros((rows, _NT))
    for name, length in _TABLE:
        values = np.asarray(columns[name], dtype=float).reshape(rows, length)
        table[:, _T[name] : _T[name] + length] = values
    return table


def _fill_state(row: np.ndarray, values: dict[str, object]) -> None:
    row[:] = 0.0
    values = dict(values)
    model = values.pop("model_state", None)
    if model is not None:
        row[_S["model_started"]] = 1.0
        row[_S["model_state"] : _S["model_state"] + 4] = np.asarray(model, dtype=float)
    for name, value in values.items():
        row[_S[name]] = float(value)  # KeyError names an unknown field


class InnerLoop:
    """One robot's compiled inner loop: parameters packed once, state carried in an array.

    ``params`` maps every name of the parameter layout to a float or an array of its
    length. The caller (:class:`~twr.balancing_plant.BalancingPlant`) owns the
    loop's state: it sets it with :meth:`set_state` and gets it back from
    :meth:`advance` as a tuple in :data:`STATE_FIELDS` order.
    """

    def __init__(
        self,
        params: dict[str, object],
        model: mujoco.MjModel,
        data: mujoco.MjData,
        library: ctypes.CDLL,
    ):
        self._params = p = _pack(params)
        self._state = np.zeros(_NS)
        # The arrays and MjData live as long as this object: their addresses stay valid.
        self._model, self._data = model, data
        self._library = library
        self._call = library.twr_advance
        self._args = (model._address, data._address, p.ctypes.data, self._state.ctypes.data)

    def set_state(self, **values: object) -> None:
        """Sets the loop state by field name (``model_state``: 4 values or None); others 0."""
        _fill_state(self._state, values)

    def advance(self, v: float, w: float, steps: int) -> tuple[int, list[float]]:
        """Runs ``steps`` physics steps; returns (status, state in :data:`STATE_FIELDS` order).

        Status 0: running; :data:`MUJOCO_ERROR`: MuJoCo stopped on an error
        (:meth:`error_message`; the caller raises ``mujoco.FatalError`` as
        ``mujoco.mj_step`` does); otherwise :func:`fall_reason` tells why the robot fell.
        The state is returned in every case.
        """
        status = self._call(*self._args, v, w, steps)
        return status, self._state.tolist()

    def run_closed(
        self,
        law: dict[str, object],
        table: np.ndarray,
        updates: tuple[int, int],
        steps_per_update: int,
        total_steps: int,
        log: np.ndarray,
        status: int = 0,
    ) -> tuple[int, int, list[float]]:
        """Runs outer updates ``updates[0] <= k < updates[1]`` of the whole closed loop in C.

        ``law`` maps the names of the law layout to values, ``table`` is a
        :func:`law_table` with a row
        for each of these updates, ``log`` a C-contiguous (all updates,
        len(LOG_COLUMNS)) array whose rows k are filled (all but the time ``t``);
        ``status`` is 0, or that of a fall in an earlier call (the robot then only gets
        its last row). Returns (status as
        :meth:`advance`'s, index of the last row if the run ended or -1, state as
        :meth:`advance`'s).
        """
        first, last = int(updates[0]), int(updates[1])
        # Held in locals: C reads them through pointers during the call.
        law_array = _pack(law, _LAW)
        table = np.ascontiguousarray(table, dtype=np.float64)
        if table.shape != (last - first, _NT):
            raise ValueError("compiled closed loop: the table is not of its layout")
        if not 0 <= first <= last <= log.shape[0]:
            raise ValueError("compiled closed loop: updates beyond the log")
        full_rows = log.shape[1:] == (len(LOG_COLUMNS),) and log.dtype == np.float64
        if not (full_rows and log.flags.c_contiguous):
            raise ValueError("compiled closed loop: the log needs C-contiguous rows of doubles")
        status_in = ctypes.c_int(status)
        end = self._library.twr_run_closed(
            *self._args,
            law_array.ctypes.data,
            table.ctypes.data,
            first,
            last,
            int(steps_per_update),
            int(total_steps),
            _ALL_COLUMNS.ctypes.data,
            len(LOG_COLUMNS),
            log.ctypes.data,
            ctypes.byref(status_in),
        )
        return status_in.value, end, self._state.tolist()

    def error_message(self) -> str:
        """Returns the MuJoCo error of the last :meth:`advance` on this thread."""
        return self._library.twr_error_message().decode(errors="replace")

    def balance_state(self) -> tuple[float, float, float, float]:
        """Returns the reduced state as the C loop reads it (for tests)."""
        out = np.zeros(4)
        self._library.twr_balance_state(
            self._data._address, self._params.ctypes.data, out.ctypes.data
        )
        return tuple(out.tolist())


STATE_FIELDS = tuple(
    name if length == 1 else f"{name}[{i}]" for name, length in _STATE for i in range(length)
)


def fall_reason(status: int, pitch: float = math.nan, warnings: Iterable[str] = ()) -> str:
    """Returns the fall message of a status (of either inner loop: both report falls so).

    ``pitch`` is the pitch seen, rad (:data:`FELL_PITCH`); ``warnings`` the names of
    the MuJoCo warnings raised (:data:`FELL_WARNING`).
    """
    if status == FELL_NONFINITE:
        return "non-finite state"
    if status == FELL_PITCH:
        return f"pitch {math.degrees(pitch):.1f} deg beyond the limit"
    if status == FELL_WARNING:
        return "MuJoCo warning: " + ", ".join(warnings)
    return f"compiled loop status {status}"


_ALL_COLUMNS = column_map(LOG_COLUMNS)

_MESSAGE = 256  # bytes per robot for a MuJoCo error message (TWR_MESSAGE in _inner.c)


class BatchLoop:
    """N robots of one model, each running its whole closed loop in C (twr.batch).

    Robot i has its own ``MjData`` and inner-loop state row (:meth:`set_state`,
    :meth:`column`); all share the parameters. :meth:`run_closed` runs the tracking
    law and the inner loop of every robot to its end, on C threads; afterwards
    :attr:`status` holds each robot's :meth:`InnerLoop.advance` status.
    """

    def __init__(
        self,
        params: dict[str, object],
        model: mujoco.MjModel,
        datas: list[mujoco.MjData],
        library: ctypes.CDLL,
        nthread: int,
    ):
        n = self.n = len(datas)
        self._params = _pack(params)
        self.state = np.zeros((n, _NS))
        self.status = np.zeros(n, dtype=np.intc)
        self._messages = ctypes.create_string_buffer(n * _MESSAGE)
        self._model, self._datas = model, datas  # kept alive: the C side holds addresses
        self._pointers = np.array([d._address for d in datas], dtype=np.uintp)
        self._library = library
        self._nthread = max(1, int(nthread))

    def column(self, name: str) -> np.ndarray:
        """Returns the (N,) view of one state field (a scalar field of the layout)."""
        return self.state[:, _S[name]]

    def set_state(self, i: int, **values: object) -> None:
        """Sets robot ``i``'s loop state, as :meth:`InnerLoop.set_state`."""
        _fill_state(self.state[i], values)

    def run_closed(
        self,
        law: dict[str, object],
        tables: list[np.ndarray],
        n_updates: int,
        steps_per_update: int,
        total_steps: int,
        columns: tuple[str, ...] = LOG_COLUMNS,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Runs every robot's whole closed loop in C: tracking law and inner loop.

        ``law`` maps the names of the law layout to values, ``tables[i]`` is robot
        i's :func:`law_table` of ``n_updates + 1`` rows. Returns the log, (N,
        n_updates + 1, len(columns)) of the chosen twr.sim.LOG_COLUMNS (``t`` is
        not filled), NaN beyond each robot's last row, and the index of each robot's
        last row. :attr:`status` tells which fell.
        """
        rows = n_updates + 1
        if len(tables) != self.n or any(t.shape != (rows, _NT) for t in tables):
            raise ValueError(f"compiled batch loop: needs {self.n} tables of {rows} rows")
        law_array = _pack(law, _LAW)
        tables = [np.ascontiguousarray(t, dtype=float) for t in tables]
        pointers = np.array([t.ctypes.data for t in tables], dtype=np.uintp)
        cols = column_map(columns)
        log = np.full((self.n, rows, len(columns)), np.nan)
        end = np.full(self.n, -1, dtype=np.intc)
        # _inner.c turns MuJoCo's sensor stage off while the batch steps (nothing reads
        # a batch robot's sensors) and restores the model's flags.
        done = self._library.twr_run_batch(
            self._model._address,
            self._pointers.ctypes.data,
            self._params.ctypes.data,
            self.state.ctypes.data,
            law_array.ctypes.data,
            pointers.ctypes.data,
            self.n,
            int(n_updates),
            int(steps_per_update),
            int(total_steps),
            cols.ctypes.data,
            len(columns),
            log.ctypes.data,
            end.ctypes.data,
            self.status.ctypes.data,
            self._messages,
            self._nthread,
        )
        if done != 0:
            raise RuntimeError("compiled batch loop: could not start its threads")
        return log, end

    def message(self, i: int) -> str:
        """Returns robot ``i``'s MuJoCo error message (status ``MUJOCO_ERROR``)."""
        raw = self._messages.raw[i * _MESSAGE : (i + 1) * _MESSAGE]
        return raw.split(b"\0", 1)[0].decode(errors="replace")
