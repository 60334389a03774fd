"""The `twr bench` runner: the registry, the options, the sections of BENCHMARKS.md and
the command line. Nothing here times anything."""

import importlib
import importlib.metadata
import re
import shlex
import sys

import pytest

from twr.bench import registry, report
from twr.cli import build_parser, main
from twr.core.errors import ConfigError

_DOC = """# Benchmarks

Text the lead wrote.

<!-- twr bench push: begin -->
old push figures
<!-- twr bench push: end -->

More text.

<!-- twr bench tune: begin -->
old tune figures
<!-- twr bench tune: end -->
"""


# -- the registry ---------------------------------------------------------------------------


@pytest.mark.parametrize("bench", registry.BENCHMARKS.values(), ids=registry.BENCHMARKS)
def test_every_registered_benchmark_is_a_module_with_run(bench):
    module = importlib.import_module(bench.module)
    assert module.__name__.startswith("twr.bench.")
    assert callable(module.run)
    assert module.__doc__ and f"twr bench {bench.name}" in module.__doc__


def test_the_options_of_a_benchmark_have_distinct_flags_and_are_not_write():
    for bench in registry.BENCHMARKS.values():
        flags = [o.flag for o in bench.options]
        assert len(set(flags)) == len(flags), bench.name
        assert "--write" not in flags and "--list" not in flags, bench.name


@pytest.mark.parametrize("bench", registry.BENCHMARKS.values(), ids=registry.BENCHMARKS)
def test_the_command_a_section_shows_runs_the_same_benchmark(bench):
    # The command in a section's heading, parsed by the real command line, gives back the
    # benchmark and every value it ran with: the heading says what was measured.
    values = bench.values()
    words = shlex.split(bench.command(values, "my B.md"))
    assert words[:3] == ["twr", "bench", bench.name]
    args = build_parser().parse_args(words[1:])
    assert args.benchmark == bench.name and args.write == "my B.md"
    assert bench.values(lambda dest: getattr(args, dest)) == values


def test_an_option_converts_and_bounds_its_text():
    runs = registry.Option("--runs", int, 16, "runs", 1, 100)
    assert runs.value(None) == 16
    assert runs.value("7") == 7
    for text, why in (("x", "an integer"), ("1.5", "an integer"), ("0", "[1, 100]"),
                      ("101", "[1, 100]")):  # fmt: skip
        with pytest.raises(ConfigError, match=f"^--runs: must be .*{re.escape(why)}") as exc:
            runs.value(text)
        assert exc.value.field == "--runs"
    angles = registry.Option("--directions", float, (0.0,), "deg", -360.0, 360.0, many=True)
    assert angles.value(["90", "-45.5"]) == (90.0, -45.5)
    with pytest.raises(ConfigError, match="^--directions: must be finite"):
        angles.value(["nan"])
    plant = registry.Option("--plant", str, "kinematic", "plant", choices=("kinematic", "mujoco"))
    with pytest.raises(ConfigError, match="^--plant: must be one of kinematic, mujoco"):
        plant.value("unicycle")
    assert registry.Option("--no-render", bool, False, "skip").value(True) is True


def test_the_help_states_the_bounds_and_default_the_option_holds():
    runs = registry.Option("--runs", int, 16, "runs of the sweep", 1, 100)
    assert runs.help_text == "runs of the sweep (1 to 100; default 16)"
    seed = registry.Option("--seed", int, 0, "seed", 0)
    assert seed.help_text == "seed (>= 0; default 0)"


def test_get_names_the_benchmarks_when_asked_for_another():
    assert registry.get("perf").module == "twr.bench.perf"
    with pytest.raises(ConfigError, match="^NAME: no benchmark 'speed'; choose from perf, "):
        registry.get("speed")


# -- sections -------------------------------------------------------------------------------


def test_a_section_replaces_its_own_markers_and_nothing_else():
    new = report.section("push", "twr bench push", "| a |\n|---|\n| 1 |\n")
    once = report.replace_section(_DOC, "push", new)
    assert "old push figures" not in once and new in once
    before, after = (
        _DOC.split("<!-- twr bench push: begin -->")[0],
        _DOC.split("<!-- twr bench push: end -->")[1],
    )
    assert once.startswith(before) and once.endswith(after)  # every other byte kept
    # Replaced, never appended: running it again gives the same file.
    assert report.replace_section(once, "push", new) == once
    assert once.count("<!-- twr bench push: begin -->") == 1


@pytest.mark.parametrize(
    "text, why",
    [
        ("no markers\n", "needs one"),
        (_DOC + "<!-- twr bench push: begin -->\n", "needs one"),
        ("<!-- twr bench push: end -->\n<!-- twr bench push: begin -->\n", "before"),
    ],
)
def test_a_file_without_exactly_one_ordered_pair_of_markers_is_refused(text, why):
    with pytest.raises(ValueError, match=why):
        report.replace_section(text, "push", "new")


def test_a_section_is_headed_by_its_command_the_machine_and_the_versions():
    import mujoco
    import numba
    import numpy

    text = report.section("tune", "twr bench tune --seed 0", "body", ("gymnasium",))
    lines = text.splitlines()
    assert lines[0] == "<!-- twr bench tune: begin -->"
    assert lines[-1] == "<!-- twr bench tune: end -->"
    assert lines[1] == "Command: `twr bench tune --seed 0`"
    machine = lines[3]
    # versions as the packages themselves report them
    for name, module in (("mujoco", mujoco), ("numba", numba), ("numpy", numpy)):
        assert f"{name} {module.__version__}" in machine
    assert f"gymnasium {importlib.metadata.version('gymnasium')}" in machine
    assert f"Python {sys.version.split()[0]}" in machine
    assert "body" in lines


def test_the_target_file_is_checked_before_any_work(tmp_path):
    good = tmp_path / "B.md"
    good.write_text(_DOC)
    assert report.check_target(good, "push") == good
    cases = [
        (tmp_path / "missing.md", "does not exist"),
        (tmp_path / "B.txt", "must end in .md"),
        (good, "needs one <!-- twr bench perf: begin -->"),
    ]
    (tmp_path / "B.txt").write_text(_DOC)
    for path, why in cases:
        name = "perf" if path == good else "push"
        with pytest.raises(ConfigError, match=f"^--write: .*{why}"):
            report.check_target(path, name)
    folder = tmp_path / "dir.md"
    folder.mkdir()
    with pytest.raises(ConfigError, match="^--write: is a folder"):
        report.check_target(folder, "push")


def test_ratios_are_paired_before_the_median():
    # The machine's speed moves between repeats: each ratio divides figures measured
    # together. Paired, these are 2, 1 and 3 (median 2); the ratio of the medians is 4/3.
    ratios = report.paired_ratios([2.0, 4.0, 9.0], [1.0, 4.0, 3.0])
    assert ratios == [2.0, 1.0, 3.0]
    assert report.median(ratios) == 2.0
    assert report.ratio_text(ratios) == "2.000 (range 1.000-3.000)"
    with pytest.raises(ValueError):
        report.paired_ratios([1.0], [1.0, 2.0])


def test_a_table_has_a_cell_per_column_on_every_row():
    text = report.table(("a", "b"), [(1, "x"), (2.5, "y")])
    assert text.splitlines() == ["| a | b |", "|---|---|", "| 1 | x |", "| 2.5 | y |"]


# -- the command line -----------------------------------------------------------------------


def test_list_names_every_benchmark_in_order(capsys):
    assert main(["bench", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == list(registry.BENCHMARKS)
    for line, bench in zip(lines, registry.BENCHMARKS.values(), strict=True):
        assert line.endswith(bench.summary)


def test_a_bad_name_is_exit_2_with_one_line_naming_it(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "speed"])
    assert exit_.value.code == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert "NAME" in lines[-1] and "'speed'" in lines[-1] and "perf" in lines[-1]
    assert all(ln.startswith(("usage: ", " ")) for ln in lines[:-1])  # argparse's usage first
    assert out == ""


@pytest.mark.parametrize(
    "argv, field",
    [
        (["bench", "perf", "--repeats", "x"], "--repeats"),
        (["bench", "perf", "--repeats", "0"], "--repeats"),
        (["bench", "push", "--resolution", "inf"], "--resolution"),
        (["bench", "sweep-memory", "--runs", "1000", "0"], "--runs"),
        (["bench", "tune", "--scenario", "no-such-scenario"], "--scenario"),
    ],
)
def test_a_bad_option_is_one_line_exit_2_before_any_work(argv, field, capsys, monkeypatch):
    if argv[1] != "tune":  # tune's scenario is the first thing its run reads
        monkeypatch.setattr(registry.Benchmark, "load", lambda self: pytest.fail("it ran"))
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"twr: error: {field}: "), err


def test_write_needs_the_sections_markers_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(registry.Benchmark, "load", lambda self: pytest.fail("it ran"))
    target = tmp_path / "B.md"
    target.write_text(_DOC)
    assert main(["bench", "perf", "--write", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--write" in err[0] and "twr bench perf: begin" in err[0]
    assert target.read_text() == _DOC


def test_bench_alone_is_perf_with_its_defaults(monkeypatch, capsys):
    seen = {}

    class Fake:
        @staticmethod
        def run(values, log):
            seen["values"] = values
            return "| figure |\n|---|\n"

    def load(self):
        seen["name"] = self.name
        return Fake

    monkeypatch.setattr(registry.Benchmark, "load", load)
    assert main(["bench"]) == 0
    assert seen["name"] == "perf"
    assert seen["values"] == registry.BENCHMARKS["perf"].values()
    out = capsys.readouterr().out
    assert out.startswith("<!-- twr bench perf: begin -->\nCommand: `twr bench perf --repeats 5")


def test_a_small_tune_writes_its_section_and_keeps_the_rest(tmp_path, capsys):
    # The whole path of `twr bench NAME --write`, on the smallest search: 3 runs of 1 s.
    target = tmp_path / "B.md"
    target.write_text(_DOC)
    argv = ["bench", "tune", "--iterations", "1", "--population", "2", "--duration", "1",
            "--write", str(target)]  # fmt: skip
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "iteration" not in err  # progress only on a terminal
    text = target.read_text()
    assert "old tune figures" not in text and "old push figures" in text
    section = text[text.index("<!-- twr bench tune: begin -->") :]
    assert section.splitlines()[1] == (
        "Command: `twr bench tune --scenario paper-1 --iterations 1 --population 2 --seed 0 "
        f"--duration 1 --write {target}`"
    )
    assert "| best found |" in section
    assert section.split("<!-- twr bench tune: end -->")[0] in out
