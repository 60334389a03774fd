"""Thousands of scenario files, valid and not, through the real command line.

Each file is drawn by hypothesis: a scenario document of plausible values (which may
still break a rule between keys), then perhaps a few mutations (a wrong type, a number
out of range or not finite, an unknown key, a table that is not one), then perhaps a
change to its text (a byte-order mark, a cut, garbage, nothing, bytes that are not
UTF-8). Each goes through ``twr run FILE --plant kinematic`` in this process, and must
end in one of two ways:

- exit 0, finite metrics in the JSON, and nothing on stderr but ``twr: warning:`` lines;
- exit 2, exactly one line on stderr (``twr: error: FIELD: ...``), no metrics written.

Never exit 1 (an internal error: a traceback with TWR_DEBUG) and never a Python warning.
The seed is fixed (``derandomize``) and no verdict depends on time (``deadline=None``).
"""

import contextlib
import functools
import io
import json
import math
import warnings
from collections import Counter

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twr import config as sc
from twr.cli import app, main
from twr.control.laws import KINDS
from twr.core.errors import TwrWarning

EXAMPLES = 2000  # the bad-input contract: thousands of files, in well under a minute

# --- plausible values, key by key --------------------------------------------------------------

_SMALL = st.floats(-10.0, 10.0, allow_nan=False)
_POSTURE = st.lists(st.floats(-10.0, 10.0) | st.floats(-360.0, 360.0), min_size=3, max_size=3)


def _positive(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False)


_SEGMENT = st.fixed_dictionaries(
    {}, optional={"duration": _positive(0.01, 10.0), "v": _SMALL, "w": _SMALL}
)
_REFERENCE = st.one_of(
    st.fixed_dictionaries(
        {}, optional={"start": _POSTURE, "segments": st.lists(_SEGMENT, min_size=1, max_size=3)}
    ),
    st.fixed_dictionaries(
        {"shape": st.sampled_from(["line", "circle", "figure8"])},
        optional={
            "v": st.floats(-2.0, 2.0),
            "radius": _positive(0.1, 5.0),
            "direction": st.sampled_from(["left", "right"]),
            "periodic": st.booleans(),
        },
    ),
)
_TABLES = {
    "reference": _REFERENCE,
    "robot": st.fixed_dictionaries(
        {},
        optional={
            "start": _POSTURE,
            "speed": st.floats(-2.0, 2.0),
            "torque_limit": _positive(0.1, 5.0),
            "model": st.sampled_from(["twr", "mini", "missing.xml", "new\nline.xml"]),
        },
    ),
    "controller": st.fixed_dictionaries(
        {},
        optional={
            "kind": st.sampled_from(KINDS),
            "Q": st.lists(st.floats(0.0, 1e3), min_size=3, max_size=3),
            "R": st.lists(_positive(0.01, 100.0), min_size=2, max_size=2),
            "gains": st.lists(_positive(0.1, 50.0), min_size=3, max_size=3),
            "v_max": _positive(0.5, 5.0) | st.just("inf"),
            "w_max": _positive(0.5, 5.0) | st.just("inf"),
            "rate_hz": st.sampled_from([100.0, 50.0, 200.0, 250.0, 300.0, 1000.0]),
            "preview_s": _positive(0.1, 10.0),
        },
    ),
    "simulation": st.fixed_dictionaries(
        {},
        optional={
            "timestep": st.sampled_from([0.001, 0.002, 0.0005, 0.005, 0.0007]),
            "inner_rate_hz": st.sampled_from([500.0, 250.0, 1000.0]),
            "pitch_limit_deg": _positive(10.0, 80.0),
        },
    ),
    "push": st.lists(
        st.fixed_dictionaries(
            {},
            optional={
                "force_n": st.floats(0.0, 50.0),
                "start_s": st.floats(0.0, 0.06),
                "duration_s": _positive(0.001, 1.0),
                "direction_deg": st.floats(-180.0, 180.0),
                "frame": st.sampled_from(["robot", "world"]),
            },
        ),
        max_size=2,
    ),
    "sensors": st.fixed_dictionaries(
        {},
        optional={
            "gyro_noise": st.floats(0.0, 0.1),
            "encoder_counts": st.sampled_from([0, 4, 8, 1024]),
            "latency_ms": st.sampled_from([0.0, 2.0, 3.0, 10.0]),
            "pose_noise_m": st.floats(0.0, 0.1),
        },
    ),
    "estimator": st.fixed_dictionaries(
        {},
        optional={
            "kind": st.sampled_from(["true", "complementary", "kalman"]),
            "tau_s": _positive(0.01, 1.0),
        },
    ),
    "mismatch": st.fixed_dictionaries(
        {},
        optional={
            "chassis_mass_scale": _positive(0.2, 5.0),
            "com_height_scale": _positive(0.2, 5.0),
        },
    ),
    "ground": st.fixed_dictionaries(
        {},
        optional={"slope_deg": st.floats(-45.0, 45.0), "friction": _positive(0.1, 2.0)},
    ),
    "balance": st.fixed_dictionaries({}, optional={"integral_weight": st.floats(0.0, 100.0)}),
}
_TOP = {
    "name": st.text(st.characters(blacklist_categories=("Cs",)), max_size=8),
    "duration": _positive(0.001, 60.0),
    "seed": st.integers(0, 2**31),
}
DOCUMENT = st.fixed_dictionaries({}, optional={**_TOP, **_TABLES})

# --- what can go wrong --------------------------------------------------------------------------

_MODELS = {
    "robot": sc.RobotConfig,
    "controller": sc.ControllerConfig,
    "simulation": sc.SimulationConfig,
    "reference": sc.ReferenceConfig,
    "sensors": sc.SensorsConfig,
    "ground": sc.GroundConfig,
}
_PATHS = [(key,) for key in _TOP] + [
    (table, key) for table, model in _MODELS.items() for key in model.model_fields
]
_BAD = st.one_of(
    st.floats(),  # nan, inf, huge, tiny, negative
    st.sampled_from([0.0, -1.0, 1e300, -1e300, 5e-324, 1e6, 343.5]),
    st.integers(-(2**63), 2**63 - 1),
    st.booleans(),
    st.text(max_size=6),
    st.lists(st.integers(-3, 3) | st.floats(), max_size=4),
    st.just({}),
    st.fixed_dictionaries({"x": st.integers()}),
)


@st.composite
def mutation(draw):
    """Returns a function that breaks a document in one way, in place."""
    kind = draw(st.sampled_from(["value", "value", "unknown key", "not a table"]))
    if kind == "value":
        path, value = draw(st.sampled_from(_PATHS)), draw(_BAD)

        def apply(doc):
            where = doc
            for key in path[:-1]:
                if not isinstance(where.get(key), dict):
                    where[key] = {}
                where = where[key]
            where[path[-1]] = value

    elif kind == "unknown key":
        table = draw(st.sampled_from([None, *_TABLES]))
        key = draw(st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=6))

        def apply(doc):
            where = doc if table is None else doc.setdefault(table, {})
            if isinstance(where, dict):
                where[key] = 1.0
            elif isinstance(where, list) and where and isinstance(where[0], dict):  # pushes
                where[0][key] = 1.0

    else:
        table, value = draw(st.sampled_from(list(_TABLES))), draw(_BAD)

        def apply(doc):
            doc[table] = value

    return apply


@st.composite
def scenario_file(draw) -> bytes:
    """Returns the bytes of a scenario file, valid or not."""
    doc = draw(DOCUMENT)
    for apply in draw(st.lists(mutation(), max_size=2)):
        apply(doc)
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):  # a value TOML cannot hold: write its repr instead
        text = f"x = {doc!r}\n"
    data = text.encode()
    change = draw(st.sampled_from(["none"] * 8 + ["bom", "cut", "garbage", "empty", "bytes"]))
    if change == "bom":
        data = b"\xef\xbb\xbf" + data
    elif change == "cut":
        data = data[: draw(st.integers(0, len(data)))]
    elif change == "garbage":
        data = draw(st.text(max_size=40)).encode("utf-8", "surrogatepass")
    elif change == "empty":
        data = b""
    elif change == "bytes":
        data = draw(st.binary(max_size=40))
    return data


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


_QUIET = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
"""Warnings Python does not show by default."""

def _wrong(code: int, lines: list[str], caught: list, out) -> str | None:
    """Returns what is wrong with a run's outcome, or None if it keeps the contract."""
    errors = [i for i, line in enumerate(lines) if line.startswith("twr: error: ")]
    shown = [w for w in caught if not issubclass(w.category, (TwrWarning, *_QUIET))]
    if shown:
        return f"a Python warning: {shown[0].category.__name__}: {shown[0].message}"
    if code not in (0, 2):
        return f"exit {code}"
    if code == 2:
        if out.exists():
            return "an output written on exit 2"
        return None if len(lines) == 1 and errors == [0] else "not one error line"
    if not all(line.startswith("twr: warning: ") for line in lines):
        return "stderr beyond warning lines"
    return None if _finite(json.loads(out.read_text())) else "metrics not finite"


def test_every_file_runs_or_is_one_line_exit_2(tmp_path, monkeypatch):
    path, out = tmp_path / "s.toml", tmp_path / "m.json"
    outcomes = Counter()
    # The parser is built once: it is the same for every file, and building it costs
    # more than refusing most of them.
    monkeypatch.setattr(app, "build_parser", functools.cache(app.build_parser))

    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )
    @given(data=scenario_file())
    def check(data):
        path.write_bytes(data)
        out.unlink(missing_ok=True)
        stderr = io.StringIO()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(stderr):
                code = main(["run", str(path), "--plant", "kinematic", "--duration", "0.05",
                             "--metrics", str(out)])  # fmt: skip
        lines = stderr.getvalue().splitlines()
        wrong = _wrong(code, lines, caught, out)
        assert wrong is None, (wrong, data, lines)
        outcomes[code] += 1

    check()
    # Both outcomes must be drawn often, or the property would hold of a narrower set
    # (every file refused, say).
    assert min(outcomes[0], outcomes[2]) >= EXAMPLES // 5, outcomes
