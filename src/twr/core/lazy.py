"""A package's public names, each loaded from its module on first use (PEP 562).

A package that re-exports names from its modules would import them all, and everything
they import, when any one of its modules is imported: ``twr --version`` would pay for
MuJoCo and numba. :func:`exports` gives the package a module ``__getattr__`` that imports
the owner of a name when the name is first asked for, and a ``__dir__`` that lists them.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def exports(
    package: str, owners: Mapping[str, str], also: Iterable[str] = ()
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Returns ``(__getattr__, __dir__)`` for ``package``: ``owners`` maps each public name
    to the module that defines it; ``also`` names the package's own public names."""
    public = sorted({*owners, *also})

    def __getattr__(name: str) -> Any:
        if name in owners:
            return getattr(importlib.import_module(owners[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return public

    return __getattr__, __dir__
