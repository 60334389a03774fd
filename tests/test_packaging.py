"""The install: every dependency pinned by the lock, the robot models shipped in the package."""

import re
import tomllib
from pathlib import Path

from twr.model.files import model_path
from twr.model.robot import DEFAULT_SCENE

ROOT = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    """Returns the normalized project name of a requirement (PEP 503)."""
    name = re.match(r"[A-Za-z0-9._-]+", requirement).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


def test_lock_pins_every_dependency_exactly():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    wanted = {_name(r) for r in project["dependencies"]}
    wanted |= {_name(r) for r in project["optional-dependencies"]["dev"]}
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().splitlines():
        if line and not line.startswith((" ", "#")):
            name, _, version = line.partition("==")
            assert version, f"requirements.lock: {line!r} is not pinned with =="
            pins[_name(name)] = version
    missing = sorted(wanted - set(pins))
    assert not missing, f"not in requirements.lock (refresh it with pip-compile): {missing}"


def test_models_ship_in_the_package_as_plain_files():
    # MuJoCo resolves scene.xml's <include file="twr.xml"/> beside it, and faults.py edits
    # the XML of that folder: the models must be real files in a real directory.
    scene = model_path("scene.xml")
    assert scene == DEFAULT_SCENE and scene.is_file()
    assert (scene.parent / "twr.xml").is_file()
    assert scene.parent.name == "models"


def test_every_package_of_the_source_tree_is_in_the_wheel():
    # pyproject.toml lists the packages by name (the models come from outside src/): a
    # subpackage left out of the list is left out of the wheel, and an installed twr
    # fails on its first import of it.
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])  # fmt: skip
    src = ROOT / "src"
    found = {".".join(p.parent.relative_to(src).parts) for p in src.rglob("__init__.py")}
    assert found - listed == set(), f"not in pyproject.toml's packages: {sorted(found - listed)}"
