"""Trajectory files: the splines of a file against the closed forms of what was sampled,
paths relative to the scenario, and every bad file one line naming its row and column."""

import math
import subprocess
import sys

import numpy as np
import pytest

from twr import config as sc
from twr.config.trajectory import read_samples
from twr.core.errors import ConfigError

TWR = [sys.executable, "-m", "twr"]


def _write(folder, rows, header="t,x,y", name="path.csv"):
    text = header + "\n" + "\n".join(",".join(f"{v:.9f}" for v in row) for row in rows) + "\n"
    (folder / name).write_text(text)
    return folder / name


def _scenario(folder, csv_name, **reference):
    toml = folder / "run.toml"
    keys = "".join(f"{k} = {v}\n" for k, v in reference.items())
    toml.write_text(f'duration = 2.0\n[reference]\ntrajectory = "{csv_name}"\n{keys}')
    return toml


def test_a_sampled_circle_has_the_circles_speed_and_yaw_rate(tmp_path, monkeypatch):
    # 0.8 m/s on a 1.5 m circle, sampled at 50 Hz. The cubic spline's derivatives are
    # within O(h^3) and O(h^2) of the curve's (h = 0.02 s): 1e-6 m/s and 1e-4 rad/s away
    # from the not-a-knot ends, far under the 1e-4 asked.
    v, r = 0.8, 1.5
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    theta = v * t / r
    _write(tmp_path, np.column_stack([t, r * np.sin(theta), r * (1.0 - np.cos(theta))]))
    monkeypatch.chdir(tmp_path.parent)  # the path is the scenario file's, not the cwd's
    s = sc.load(_scenario(tmp_path, "path.csv"))
    reference = s.reference.build()
    for when in np.linspace(1.0, 9.0, 17):
        x, y, psi, v_b, w_b = reference.state(when)
        a = v * when / r
        assert (x, y) == pytest.approx((r * math.sin(a), r * (1 - math.cos(a))), abs=1e-6)
        assert v_b == pytest.approx(v, abs=1e-4) and w_b == pytest.approx(v / r, abs=1e-4)
        assert reference.acceleration(when) == pytest.approx(0.0, abs=1e-3)
    assert s.reference.start == pytest.approx((0.0, 0.0, 0.0), abs=1e-5)


def test_a_straight_line_with_a_heading_column_drives_backwards(tmp_path):
    # x = 1 - 0.5 t facing +x: TWR-B reverses at 0.5 m/s with no turn, exactly (a line
    # is a cubic: the spline reproduces it to rounding).
    t = np.arange(0.0, 4.0 + 1e-9, 0.1)
    rows = np.column_stack([t, 1.0 - 0.5 * t, np.zeros_like(t), np.zeros_like(t)])
    _write(tmp_path, rows, header="t,x,y,psi")
    reference = sc.load(_scenario(tmp_path, "path.csv")).reference.build()
    for when in (0.0, 1.3, 4.0):
        x, y, psi, v_b, w_b = reference.state(when)
        assert (x, y, psi) == pytest.approx((1.0 - 0.5 * when, 0.0, 0.0), abs=1e-9)
        assert (v_b, w_b) == pytest.approx((-0.5, 0.0), abs=1e-9)


def test_a_file_scenario_writes_back_as_its_file(tmp_path):
    t = np.arange(0.0, 2.0 + 1e-9, 0.1)
    _write(tmp_path, np.column_stack([t, t, 0 * t]))
    s = sc.load(_scenario(tmp_path, "path.csv", smoothing=0.001))
    doc = sc.to_dict(s)
    assert doc["reference"] == {"trajectory": str(tmp_path / "path.csv"), "smoothing": 0.001}
    assert sc.from_dict(doc).reference == s.reference


def test_the_shipped_figure_eight_is_the_lemniscate_at_1_m_s():
    # The lemniscate of Bernoulli of half-width a = 3 m, (x^2 + y^2)^2 = a^2 (x^2 - y^2):
    # every sample within the file's 1e-6 m rounding of it (the residual over its gradient
    # is the distance), 1 m/s along it (1e-6 m at both ends of a 0.02 m chord is 1e-4 of
    # the speed; a chord falls short of the arc by under 2e-5), the samples 50 Hz apart
    # and covering the run.
    scenario = sc.BUILTIN["figure8-csv"][1]
    samples = read_samples(scenario.reference.trajectory)
    t, x, y = (np.array(a) for a in (samples.t, samples.x, samples.y))
    a2, r2 = 9.0, x**2 + y**2
    residual = r2**2 - a2 * (x**2 - y**2)
    gradient = np.hypot(4.0 * x * r2 - 2.0 * a2 * x, 4.0 * y * r2 + 2.0 * a2 * y)
    assert np.all(np.abs(residual) <= 1e-6 * gradient + 1e-12)
    speeds = np.hypot(np.diff(x), np.diff(y)) / np.diff(t)
    np.testing.assert_allclose(speeds, 1.0, atol=1e-4)
    assert np.allclose(np.diff(t), 0.02) and t[-1] >= scenario.duration


_GOOD = ["0,0,0", "0.1,0.1,0", "0.2,0.2,0", "0.3,0.3,0"]


def _rows(*changes):
    rows = list(_GOOD)
    for index, row in changes:
        rows[index] = row
    return rows


@pytest.mark.parametrize(
    ("header", "rows", "where"),
    [
        ("t,x,y", _rows((3, "0.15,0.3,0")), "row 5, column t"),  # unsorted
        ("t,x,y", _rows((2, "0.1,0.2,0")), "row 4, column t"),  # repeated
        ("t,x,y", _rows((1, "0.1,nan,0")), "row 3, column x"),
        ("t,x,y", _GOOD[:3], "row 4, column t"),  # 3 samples
        ("t,x,y", _rows((2, "0.2,5.2,0"), (3, "0.3,5.3,0")), "row 4, columns x and y"),  # jump
        ("t,x", ["0,0", "1,1", "2,2", "3,3"], "row 1 (the header): column y"),  # missing
        ("t,x,z", _GOOD, "row 1 (the header), column 3"),  # bad header
        ("0,0,0", _GOOD, "row 1 (the header), column 1"),  # no header
        ("t,x,y", _rows((1, "0.1,abc,0")), "row 3, column x"),
        ("t,x,y", _rows((1, "0.1,0.1")), "row 3, column y"),
    ],
)
def test_a_bad_file_is_one_line_naming_row_and_column_and_exit_2(tmp_path, header, rows, where):
    (tmp_path / "bad.csv").write_text(header + "\n" + "\n".join(rows) + "\n")
    toml = _scenario(tmp_path, "bad.csv")
    out = tmp_path / "m.json"
    proc = subprocess.run(
        [*TWR, "run", str(toml), "--plant", "kinematic", "--metrics", str(out)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert lines[0].startswith("twr: error: reference.trajectory: bad.csv " + where), lines[0]
    assert not out.exists()


def test_keys_of_another_kind_and_two_kinds_are_refused(tmp_path):
    t = np.arange(0.0, 1.0 + 1e-9, 0.1)
    _write(tmp_path, np.column_stack([t, t, 0 * t]))
    path = str(tmp_path / "path.csv")
    for reference, field in [
        ({"trajectory": path, "start": [0.0, 0.0, 0.0]}, "reference.start"),
        ({"trajectory": path, "speed": 1.0}, "reference.speed"),
        ({"trajectory": path, "waypoints": [[0, 0], [1, 0]]}, "reference.trajectory"),
        ({"smoothing": 0.1}, "reference.smoothing"),
    ]:
        with pytest.raises(ConfigError) as err:
            sc.from_dict({"reference": reference})
        assert err.value.field == field, err.value
