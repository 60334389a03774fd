"""Output files: checked before any work, then written whole or not at all; progress bars.

Every command that writes files calls :func:`check_outputs` (and :func:`check_folder`
for a folder it writes into) before it computes anything, so that a bad output costs
no run and never leaves the other outputs written beside a failure. The rules:

- the folder that will hold the file exists and a file can be created in it (no
  command creates missing folders);
- the name ends in a suffix of its format (:data:`FORMATS`);
- distinct outputs have distinct paths;
- an existing path is a regular file, which is then replaced atomically; a folder,
  a device (``/dev/null``), a pipe or a socket is never written to.

Each violation is a :class:`~twr.core.errors.ConfigError` that names the option.
"""

from __future__ import annotations

import json
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

from twr.core.errors import ConfigError

FORMATS: dict[str, tuple[str, ...]] = {
    "--plot": (".png", ".svg", ".pdf"),
    "--log": (".csv",),
    "--metrics": (".json",),
    "--video": (".mp4",),
}
"""The file name suffixes each output option accepts (compared ignoring case)."""

PathLike = str | os.PathLike[str]


def _probe_folder(option: str, folder: Path) -> None:
    """Raises ConfigError unless a file can be created in ``folder`` (and removes it).

    Creating one is the only test that holds for every case: permissions, a read-only
    file system, and folders such as ``/proc`` that root may "write" by permission
    bits but where nothing can be created.
    """
    try:
        fd, probe = tempfile.mkstemp(prefix=".twr-check.", dir=folder)
    except OSError as exc:
        raise ConfigError(
            option, f"cannot create a file in {folder}: {exc.strerror or exc}"
        ) from None
    os.close(fd)
    os.unlink(probe)


def check_folder(option: str, path: PathLike) -> Path:
    """Returns ``path`` as a Path; raises ConfigError naming ``option`` unless it is an
    existing folder in which files can be created."""
    folder = Path(path)
    if str(path) == "":
        raise ConfigError(option, "needs a folder name, got an empty one")
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "folder does not exist"
        raise ConfigError(option, f"{what}: {path}")
    _probe_folder(option, folder)
    return folder


def _check_file(option: str, path: PathLike, suffixes: Sequence[str]) -> Path:
    text = os.fspath(path)
    if text == "":
        raise ConfigError(option, "needs a file name, got an empty one")
    file = Path(text)
    if suffixes and file.suffix.lower() not in suffixes:
        allowed = " or ".join(
            [", ".join(suffixes[:-1]), suffixes[-1]] if suffixes[1:] else suffixes
        )
        raise ConfigError(
            option, f"the file name must end in {allowed} (the format written), got {text}"
        )
    if os.path.lexists(file):
        try:
            mode = file.stat().st_mode
        except OSError as exc:  # a dangling link, or a folder we may not look into
            raise ConfigError(option, f"cannot use {text}: {exc.strerror or exc}") from None
        if stat.S_ISDIR(mode):
            raise ConfigError(option, f"is a folder, not a file: {text}")
        if not stat.S_ISREG(mode):
            raise ConfigError(option, f"is not a regular file (a device, pipe or socket): {text}")
    parent = file.parent
    if not parent.is_dir():
        raise ConfigError(option, f"folder does not exist: {parent}")
    _probe_folder(option, parent)
    return file


def check_outputs(
    outputs: Mapping[str, PathLike | None] | Iterable[tuple[str, PathLike | None]],
    *,
    formats: Mapping[str, Sequence[str]] | None = None,
) -> list[tuple[str, Path]]:
    """Checks the output files a command was asked for, before it does any work.

    Parameters
    ----------
    outputs
        Option name -> path, e.g. ``{"--metrics": "m.json", "--log": None}``, or (option,
        path) pairs when one option names several files; a None (option not given) is
        skipped.
    formats
        Option name -> accepted suffixes, for options not in :data:`FORMATS` (it takes
        precedence over them); an option in neither is not checked for a suffix.

    Returns
    -------
    list
        The (option, path) of every given output, in order.

    Raises
    ------
    ConfigError
        Naming the first option that breaks a rule of this module (see its docstring).
    """
    suffixes = {**FORMATS, **(formats or {})}
    pairs = outputs.items() if isinstance(outputs, Mapping) else outputs
    checked: list[tuple[str, Path]] = []
    seen: dict[str, str] = {}  # real path -> option
    for option, path in pairs:
        if path is None:
            continue
        file = _check_file(option, path, suffixes.get(option, ()))
        real = os.path.realpath(file)
        if real in seen:
            raise ConfigError(
                option, f"is the same file as {seen[real]} ({path}): each output needs its own"
            )
        seen[real] = option
        checked.append((option, file))
    return checked


def _umask_mode() -> int:
    """Returns the mode a newly created file gets here (0o666 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: PathLike, write: Callable[[IO], None], *, binary: bool = True) -> None:
    """Calls ``write`` on a temporary file beside ``path``, then renames it into place.

    A failure part-way leaves no file at ``path`` (nor the temporary one), so a
    half-written output is never passed off as complete.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
        os.chmod(tmp, _umask_mode())  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json(path: PathLike, data: Any) -> None:
    """Writes ``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    atomic_write(path, lambda f: f.write(text), binary=False)


def progress_bar(total: float | None, desc: str, unit: str) -> Any:
    """Returns a tqdm progress bar on stderr when stderr is a terminal, else None.

    Progress is for a person watching: in a log file or a pipe it is noise, so nothing
    is drawn there. The caller advances the bar (``update``) and closes it.
    """
    if not sys.stderr.isatty():
        return None
    from tqdm import tqdm  # only a terminal needs it

    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)
