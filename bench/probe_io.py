"""What the probe scripts (grid_probe.py, action_probe.py) share: a table cell over runs, and their two output files."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np


def cell(values: list[float], digits: int | None = 2) -> str:
    """Mean ± sample std by the report's :func:`ailo.stages.report.stats` (NaN: not measured; empty when none
    was). ``digits`` None: 0 decimals for means of 10 or more, else 2."""
    from ailo.stages.report import stats

    mean, std, _ = stats([x if np.isfinite(x) else None for x in values])
    if mean is None:
        return ""
    d = (0 if abs(mean) >= 10 else 2) if digits is None else digits
    return f"{mean:.{d}f}" + (f" ± {std:.{d}f}" if std is not None else "")


def write_probe(out: Path, name: str, md: str, rows: list[dict]) -> None:
    """``<name>.md`` and ``<name>.csv`` (one row per run) in ``out``: both land together, or neither."""
    from ailo.checkpoint import atomic_files

    with atomic_files(out) as tmp:
        (tmp / f"{name}.md").write_text(md)
        with open(tmp / f"{name}.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
