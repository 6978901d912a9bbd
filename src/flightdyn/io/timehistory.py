"""Time histories to CSV with a JSON sidecar of units and metadata, and back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .files import atomic_path, write_json


def write_time_history(result, csv_path: str | Path) -> tuple[Path, Path]:
    """Write ``result`` (a :class:`~flightdyn.simulate.TimeHistory`) as CSV (header
    ``time,<channels>``, SI) and ``<name>.json`` beside it; returns both paths."""
    csv_path = Path(csv_path)
    header = ",".join(("time",) + tuple(result.names))
    table = np.column_stack([result.time, result.data])
    with atomic_path(csv_path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.12g")
    sidecar = csv_path.with_suffix(".json")
    write_json(sidecar, {
        "format": "flightdyn time history 1",
        "csv": csv_path.name,
        "columns": [{"name": "time", "unit": "s"}]
                   + [{"name": n, "unit": u} for n, u in zip(result.names, result.units)],
        "status": result.status, "message": result.message,
        "samples": int(len(result.time)),
        "metadata": result.metadata,
    })
    return csv_path, sidecar


def read_time_history(csv_path: str | Path):
    """Read a CSV + sidecar pair written by :func:`write_time_history`."""
    from ..simulate import TimeHistory
    csv_path = Path(csv_path)
    meta = json.loads(csv_path.with_suffix(".json").read_text())
    table = np.loadtxt(csv_path, delimiter=",", skiprows=1, ndmin=2)
    cols = meta["columns"]
    return TimeHistory(table[:, 0], tuple(c["name"] for c in cols[1:]),
                       tuple(c["unit"] for c in cols[1:]), table[:, 1:], meta["metadata"],
                       meta["status"], meta["message"])
