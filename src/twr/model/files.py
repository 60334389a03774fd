"""The robot models shipped with the package (``models/`` of the repository).

A wheel carries them as the package data of ``twr.models``; an editable install maps
that package onto the repository's ``models/`` folder. Either way they are plain
files in a real directory, so MJCF includes relative to the scene resolve.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def model_path(name: str) -> Path:
    """Returns the path of the shipped model file ``name`` (e.g. ``"scene.xml"``)."""
    return Path(str(resources.files("twr.models") / name))
