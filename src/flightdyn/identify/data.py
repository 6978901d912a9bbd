"""Flight data in: maneuvers as uniformly sampled, named SI channels.

Sources: a :class:`~flightdyn.simulate.TimeHistory`, a CSV file (header row of channel names;
units from a JSON sidecar as ``simulate -o`` writes it, or ``name [unit]`` headers; SI
otherwise), or a Parquet file (units as field metadata, as flightdyn writes them).  A channel
map renames the file's columns to flightdyn's channels (``OUTPUT_NAMES``, plus the angular
accelerations ``pdot``, ``qdot``, ``rdot`` where an instrument measures them); every maneuver
is checked (times strictly increasing, no NaN unless dropped) and resampled to one rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..dynamics.state import OUTPUT_NAMES, OUTPUT_UNITS
from ..errors import InputError, closest
from ..units import DEG, FT, KT

ANGULAR_ACCELERATIONS = ("pdot", "qdot", "rdot")
CHANNELS = OUTPUT_NAMES + ANGULAR_ACCELERATIONS
CHANNEL_UNITS = dict(zip(CHANNELS, OUTPUT_UNITS + ("rad/s^2",) * 3))
# unit -> (SI unit, factor to SI) for the units flight data arrive in
_UNIT_FACTORS = {
    "m": ("m", 1.0), "ft": ("m", FT), "km": ("m", 1000.0),
    "m/s": ("m/s", 1.0), "ft/s": ("m/s", FT), "kt": ("m/s", KT), "kts": ("m/s", KT),
    "rad": ("rad", 1.0), "deg": ("rad", DEG),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", DEG),
    "rad/s^2": ("rad/s^2", 1.0), "deg/s^2": ("rad/s^2", DEG),
    "m/s^2": ("m/s^2", 1.0), "ft/s^2": ("m/s^2", FT), "g": ("m/s^2", 9.80665),
    "pa": ("Pa", 1.0), "1": ("1", 1.0), "": ("", 1.0),
}


@dataclass(frozen=True)
class FlightData:
    """One maneuver: ``time`` (s, uniform) and named channels (SI, :data:`CHANNEL_UNITS`).

    ``data["q"]`` reads a channel; ``source`` names where it came from (messages);
    ``notes`` records what was done to it (samples dropped, resampling)."""

    time: np.ndarray
    channels: Mapping[str, np.ndarray]
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.channels[name]
        except KeyError:
            raise InputError(f"{self.source}: no channel '{name}'"
                             f"{closest(name, self.channels)}; channels are "
                             f"{', '.join(self.channels)}") from None

    def has(self, name: str) -> bool:
        return name in self.channels

    @property
    def dt(self) -> float:
        return float(self.time[1] - self.time[0])

    @property
    def n(self) -> int:
        return len(self.time)

    def require(self, names, why: str) -> None:
        """Raise naming every channel of ``names`` this maneuver lacks."""
        missing = [n for n in names if n not in self.channels]
        if missing:
            raise InputError(f"{self.source}: missing channel(s) {', '.join(missing)} "
                             f"({why}); the data hold {', '.join(self.channels) or 'none'}")

    def interval(self, start: float, stop: float) -> "FlightData":
        """The samples with start <= t <= stop."""
        keep = (self.time >= start - 1e-9) & (self.time <= stop + 1e-9)
        return FlightData(self.time[keep], {k: v[keep] for k, v in self.channels.items()},
                          self.source, self.notes)


def from_time_history(result, source: str = "simulation") -> FlightData:
    """A :class:`~flightdyn.simulate.TimeHistory` (SI already) as flight data."""
    return make_flight_data(result.time, dict(zip(result.names, result.data.T)), source=source)


def make_flight_data(time, channels: Mapping[str, np.ndarray], *, source: str = "data",
                     rate: float | None = None, drop_nan: bool = False) -> FlightData:
    """Check and resample SI channels: times strictly increasing (the first offending sample
    is named), NaN samples reported (``drop_nan=True`` drops those rows and interpolates
    across them), resampled to ``rate`` (Hz; default: the data's own rate, which must then be
    uniform to 1e-6 of a step or is resampled to its median)."""
    t = np.asarray(time, dtype=float)
    chans = {k: np.asarray(v, dtype=float) for k, v in channels.items()}
    notes = []
    if t.ndim != 1 or len(t) < 3:
        raise InputError(f"{source}: a maneuver needs at least 3 samples, got {t.size}")
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        raise InputError(f"{source}: the time column holds NaN or infinite values "
                         f"(first at sample {int(np.argmax(bad_t))})")
    step = np.diff(t)
    if np.any(step <= 0):
        k = int(np.argmax(step <= 0)) + 1
        kind = "duplicate" if step[k - 1] == 0 else "non-monotonic"
        raise InputError(f"{source}: {kind} time at sample {k} (t = {t[k]:.6g} s after "
                         f"t = {t[k - 1]:.6g} s): times must increase strictly")
    nan_rows = np.zeros(len(t), bool)
    report = []
    for name, v in chans.items():
        bad = ~np.isfinite(v)
        if bad.any():
            nan_rows |= bad
            report.append(f"{name} ({int(bad.sum())}, first at t = {t[np.argmax(bad)]:.6g} s)")
    if report:
        if not drop_nan:
            raise InputError(f"{source}: NaN or infinite samples in {', '.join(report)}; "
                             "drop them with drop_nan=True (CLI: --drop-nan)")
        keep = ~nan_rows
        if keep.sum() < 3:
            raise InputError(f"{source}: fewer than 3 samples left after dropping NaN rows")
        t = t[keep]
        chans = {k: v[keep] for k, v in chans.items()}
        notes.append(f"dropped {int(nan_rows.sum())} samples with NaN in "
                     f"{', '.join(report)}, interpolated across them")
    step = np.diff(t)
    dt_med = float(np.median(step))
    if rate is not None:
        if not rate > 0:
            raise InputError(f"{source}: the resampling rate must be > 0 Hz, got {rate!r}")
        new_dt = 1.0 / rate
    elif np.max(np.abs(step - dt_med)) > 1e-6 * dt_med or report:
        new_dt = dt_med
    else:
        return FlightData(t, chans, source, tuple(notes))
    n = int(np.floor((t[-1] - t[0]) / new_dt + 1e-9)) + 1
    grid = t[0] + np.arange(n) * new_dt
    chans = {k: np.interp(grid, t, v) for k, v in chans.items()}
    notes.append(f"resampled to {1.0 / new_dt:.6g} Hz")
    return FlightData(grid, chans, source, tuple(notes))


def read_flight_data(path, *, channel_map: Mapping[str, str] | None = None,
                     rate: float | None = None, drop_nan: bool = False) -> FlightData:
    """Read a CSV (``.csv``) or Parquet (``.parquet``) maneuver; ``channel_map`` renames the
    file's columns ({"ALPHA_VANE": "alpha_nb"}); units are converted to SI."""
    path = Path(path)
    if not path.exists():
        raise InputError("flight data file not found", file=str(path))
    if path.suffix.lower() in (".parquet", ".pq"):
        names, units, columns = _read_parquet(path)
    else:
        names, units, columns = _read_csv(path)
    mapping = dict(channel_map or {})
    unknown_map = [k for k in mapping if k not in names]
    if unknown_map:
        raise InputError(f"channel map names column(s) {', '.join(unknown_map)} that the file "
                         f"does not have; columns are {', '.join(names)}", file=str(path))
    time_name = next((n for n in names if mapping.get(n, n) in ("time", "t")), None)
    if time_name is None:
        raise InputError(f"no time column ('time' or 't'); columns are {', '.join(names)}",
                         file=str(path))
    time = columns[time_name] * _factor(units.get(time_name, "s"), "s", time_name, path)
    chans = {}
    for name in names:
        if name == time_name:
            continue
        target = mapping.get(name, name)
        if target not in CHANNELS:
            continue                          # other columns are carried by nobody
        chans[target] = columns[name] * _factor(units.get(name, ""), CHANNEL_UNITS[target],
                                                name, path)
    return make_flight_data(time, chans, source=str(path), rate=rate, drop_nan=drop_nan)


def _factor(unit: str, si: str, column: str, path) -> float:
    if unit == si or (not unit and si != "s"):
        return 1.0
    if not unit:
        return 1.0
    key = unit.strip().lower()
    if key not in _UNIT_FACTORS or _UNIT_FACTORS[key][0].lower() != si.lower():
        raise InputError(f"column '{column}' has unit '{unit}', which is not a unit of {si}",
                         file=str(path))
    return _UNIT_FACTORS[key][1]


def _read_csv(path: Path):
    from ..userfiles import UserCsv
    table = UserCsv(path, what="flight data CSV")
    names = table.names
    units = {n: u for n, u in zip(names, table.units) if u}
    units.update(table.sidecar_units())
    arr = table.values(blank=np.nan)
    return names, units, {name: arr[:, j] for j, name in enumerate(names)}


def _read_parquet(path: Path):
    from ..io.parquet import read_table, units_of
    table = read_table(path)
    units = {k: v for k, v in units_of(path).items() if v}
    names = list(table.column_names)
    return names, units, {n: np.asarray(table.column(n).to_numpy(zero_copy_only=False),
                                        dtype=float) for n in names}
