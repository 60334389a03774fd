"""What :func:`twr.sweep.run.run_sweep` returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from twr.sweep.store import CSV_FILE, read_rows


@dataclass
class SweepResult:
    """A finished sweep: its summary and where it was written; rows are read from its CSV."""

    summary: dict[str, Any]
    out: Path
    files: list[Path] = field(default_factory=list)
    _keep: Any = None  # the temporary folder of a sweep run without ``out``

    @cached_property
    def rows(self) -> list[dict[str, Any]]:
        """Returns every row, in run order (all at once: for small sweeps and tests)."""
        return list(read_rows(self.out / CSV_FILE))

    @property
    def success_rate(self) -> float:
        """Returns the share of successful runs."""
        return float(self.summary["success_rate"])
