"""A benchmark's section of BENCHMARKS.md: its markers, its heading, its tables, and how it
replaces the section of the same name in a file.

A section is the text between ``<!-- twr bench NAME: begin -->`` and ``<!-- twr bench
NAME: end -->`` (the markers included). It starts with the command that measured it and
the machine and versions it was measured on; ``--write`` replaces that section, and
only it, so that the file stays a current reference rather than a diary.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from twr.core.errors import ConfigError

COMMON_PACKAGES = ("twr", "mujoco", "numba", "numpy")
"""The distributions whose versions head every section."""


def markers(name: str) -> tuple[str, str]:
    """Returns the (begin, end) markers of benchmark ``name``'s section."""
    return f"<!-- twr bench {name}: begin -->", f"<!-- twr bench {name}: end -->"


def _cpu() -> str:
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            names = [ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")]
    except OSError:
        names = []
    return names[0] if names else platform.processor() or "unknown CPU"


def _version(package: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine(packages: Sequence[str] = ()) -> str:
    """Returns one line: the machine, the Python and the versions of the common packages and
    of ``packages``, and today's date."""
    import datetime
    import platform

    names = dict.fromkeys((*COMMON_PACKAGES, *packages))
    versions = ", ".join(f"{p} {_version(p)}" for p in names)
    return (
        f"{platform.machine()}, {os.cpu_count()} cores, {_cpu()}; Python "
        f"{platform.python_version()}, {versions}; {datetime.date.today().isoformat()}"
    )


def section(name: str, command: str, body: str, packages: Sequence[str] = ()) -> str:
    """Returns benchmark ``name``'s section: markers, command, machine and ``body``."""
    begin, end = markers(name)
    return (
        f"{begin}\nCommand: `{command}`\n\nMachine: {machine(packages)}.\n\n{body.strip()}\n{end}"
    )


def _span(text: str, name: str) -> tuple[int, int] | str:
    """Returns (start of the begin marker, end of the end marker) of ``name``'s section in
    ``text``, or why there is none to replace."""
    begin, end = markers(name)
    if text.count(begin) != 1 or text.count(end) != 1:
        return f"needs one {begin} and one {end} line (the section it replaces)"
    start, stop = text.index(begin), text.index(end)
    if stop < start:
        return f"has {end} before {begin}"
    return start, stop + len(end)


def replace_section(text: str, name: str, new: str) -> str:
    """Returns ``text`` with the section of benchmark ``name`` replaced by ``new``.

    Raises
    ------
    ValueError
        If ``text`` does not hold that section's markers exactly once each, in order.
    """
    span = _span(text, name)
    if isinstance(span, str):
        raise ValueError(span)
    return text[: span[0]] + new + text[span[1] :]


def check_target(path: str | os.PathLike[str], name: str) -> Path:
    """Returns ``path`` as a Path, checked before any work: a Markdown file that can be
    replaced (:func:`twr.core.io.check_outputs`) and holds benchmark ``name``'s markers.

    Raises
    ------
    ConfigError
        Naming ``--write``, if it is not.
    """
    from twr.core.io import check_outputs

    [(_, file)] = check_outputs({"--write": path}, formats={"--write": (".md",)})
    if not file.is_file():
        raise ConfigError("--write", f"{file} does not exist: it replaces a section of a file")
    try:
        text = file.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("--write", f"cannot read {file}: {exc}") from None
    span = _span(text, name)
    if isinstance(span, str):
        raise ConfigError("--write", f"{file} {span}")
    return file


def write_section(path: Path, name: str, new: str) -> None:
    """Replaces benchmark ``name``'s section of the file ``path`` with ``new``, atomically.

    The file is read again here: an edit made to it while the benchmark ran is kept.
    """
    from twr.core.io import atomic_write

    text = replace_section(path.read_text(encoding="utf-8"), name, new)
    atomic_write(path, lambda f: f.write(text), binary=False)


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Returns a Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return "\n".join(lines)


def verdict(ok: bool) -> str:
    """Returns ``met`` or ``MISSED``."""
    return "met" if ok else "MISSED"


def median(values: Sequence[float]) -> float:
    """Returns the median of ``values``."""
    import statistics

    return float(statistics.median(values))


def paired_ratios(numerators: Sequence[float], denominators: Sequence[float]) -> list[float]:
    """Returns each numerator over the denominator measured with it.

    On a shared machine the speed moves between seconds, so a ratio is only taken between
    two figures measured back to back; the median of these is the figure to report, not
    the ratio of the medians.
    """
    if len(numerators) != len(denominators):
        raise ValueError("a paired ratio needs as many numerators as denominators")
    return [n / d for n, d in zip(numerators, denominators, strict=True)]


def ratio_text(ratios: Sequence[float]) -> str:
    """Returns ``median (range low-high)`` of paired ratios."""
    if len(ratios) == 1:
        return f"{ratios[0]:.3f}"
    return f"{median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})"
