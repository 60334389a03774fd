"""The robot model files: the shipped ones and the resolution of a ``[robot] model`` value.

The shipped models are the package data of ``twr.models`` (the repository's ``models/``
folder, which an editable install maps onto that package). Either way they are plain
files in a real directory, so MJCF includes relative to the scene resolve.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SHIPPED_MODELS = ("twr", "mini")
"""Robot models shipped in ``models/`` that ``[robot] model`` may name without a path."""


def model_path(name: str) -> Path:
    """Returns the path of the shipped model file ``name`` (e.g. ``"scene.xml"``)."""
    return Path(str(resources.files("twr.models") / name))


def model_file(value: str | Path, base: str | Path | None = None) -> Path:
    """Returns the absolute path of a ``[robot] model`` value.

    ``value`` is a shipped model's name (:data:`SHIPPED_MODELS`) or a file path, relative
    to ``base`` (default: the working directory).

    Raises
    ------
    ValueError
        There is no such file.
    """
    text = str(value)
    if text in SHIPPED_MODELS:
        return model_path(f"{text}.xml")
    path = Path(text).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    path = path.resolve()
    if not path.is_file():
        # quoted with escapes if it holds a character that would break a one-line message
        shown = str(path) if str(path).isprintable() else repr(str(path))
        shipped = ", ".join(SHIPPED_MODELS)
        raise ValueError(f"no model file {shown} (nor a shipped model: {shipped})")
    return path
