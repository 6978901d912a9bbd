"""Aircraft files shipped with flightdyn (``src/flightdyn/data``), each citing its source."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).parent / "data"


def bundled_aircraft() -> dict[str, Path]:
    """Name -> path of every bundled aircraft file."""
    return {p.stem: p for p in sorted(DATA.glob("*.toml"))}


def bundled_fcs() -> dict[str, Path]:
    """Name -> path of every bundled flight control system file."""
    return {p.stem: p for p in sorted((DATA / "fcs").glob("*.toml"))}


def bundled_law(name: str) -> Path | None:
    """The bundled DAVE-ML file of that file name (``F16_control.dml``, ``F16_gnc.dml``:
    the bundled F-16's control laws), or None."""
    found = sorted(DATA.glob(f"*/{name}")) if Path(name).name == name and name else []
    return found[0] if found and found[0].suffix == ".dml" else None


def resolve_aircraft(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else the bundled aircraft of that name; a name that is
    neither raises InputError listing the bundled aircraft."""
    path = Path(name_or_path)
    if path.exists() or path.suffix or len(path.parts) > 1:
        return path
    bundled = bundled_aircraft()
    if str(name_or_path) in bundled:
        return bundled[str(name_or_path)]
    from .errors import InputError, closest
    raise InputError(f"no file '{name_or_path}' and no bundled aircraft of that name"
                     f"{closest(str(name_or_path), bundled)}; bundled: "
                     f"{', '.join(bundled)} (flightdyn aircraft lists them)")
