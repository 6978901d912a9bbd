"""Aircraft files shipped with flightdyn (``src/flightdyn/data``), each citing its source."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).parent / "data"


def bundled_aircraft() -> dict[str, Path]:
    """Name -> path of every bundled aircraft file."""
    return {p.stem: p for p in sorted(DATA.glob("*.toml"))}


def resolve_aircraft(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else the bundled aircraft of that name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix:
        return path
    return bundled_aircraft().get(str(name_or_path), path)
