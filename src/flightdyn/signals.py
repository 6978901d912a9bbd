"""Control input signals added to the trim controls: step, pulse, doublet, 3-2-1-1,
frequency sweep, Schroeder-phased orthogonal multisines, and a CSV time series.

Every signal is a small value object with ``value(t) -> array`` (vectorised, SI) and the
times where it jumps (``breakpoints``), which the adaptive integrator steps onto exactly.
``parse_signal("doublet:de:amp=2deg,start=1,width=1")`` builds one from the CLI syntax.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .dynamics.state import CONTROL_NAMES
from .errors import InputError, closest
from .units import parse_assignments, parse_quantity


@dataclass(frozen=True)
class Signal:
    channel: str

    def value(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def breakpoints(self) -> tuple[float, ...]:
        return ()

    def channels(self) -> dict[str, "Signal"]:
        return {self.channel: self}


@dataclass(frozen=True)
class Step(Signal):
    amp: float = 0.0
    start: float = 0.0

    def value(self, t):
        return np.where(np.asarray(t) >= self.start, self.amp, 0.0)

    def breakpoints(self):
        return (self.start,)


@dataclass(frozen=True)
class Pulse(Signal):
    amp: float = 0.0
    start: float = 0.0
    width: float = 1.0

    def value(self, t):
        t = np.asarray(t)
        return np.where((t >= self.start) & (t < self.start + self.width), self.amp, 0.0)

    def breakpoints(self):
        return (self.start, self.start + self.width)


@dataclass(frozen=True)
class Multistep(Signal):
    """Piecewise-constant sequence: ``pattern`` gives each segment's length (in units of
    ``width``) and sign: doublet = (1, -1), 3-2-1-1 = (3, -2, 1, -1)."""

    amp: float = 0.0
    start: float = 0.0
    width: float = 1.0
    pattern: tuple[int, ...] = (1, -1)

    def _edges(self):
        edges = [self.start]
        for seg in self.pattern:
            edges.append(edges[-1] + abs(seg) * self.width)
        return edges

    def value(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        edges = self._edges()
        for seg, lo, hi in zip(self.pattern, edges[:-1], edges[1:]):
            out = np.where((t >= lo) & (t < hi), self.amp if seg > 0 else -self.amp, out)
        return out

    def breakpoints(self):
        return tuple(self._edges())


@dataclass(frozen=True)
class Sweep(Signal):
    """Frequency sweep amp sin(phase) from f0 to f1 (Hz) over ``duration`` s, linear or
    logarithmic in frequency, starting at ``start``; zero outside."""

    amp: float = 0.0
    start: float = 0.0
    duration: float = 10.0
    f0: float = 0.1
    f1: float = 2.0
    log: bool = False

    def value(self, t):
        tau = np.asarray(t, dtype=float) - self.start
        inside = (tau >= 0.0) & (tau < self.duration)
        tau = np.clip(tau, 0.0, self.duration)
        if self.log and self.f1 != self.f0:      # (f0 = f1: the constant-frequency limit)
            k = (self.f1 / self.f0) ** (1.0 / self.duration)
            phase = 2 * np.pi * self.f0 * (k**tau - 1.0) / np.log(k)
        else:
            phase = 2 * np.pi * (self.f0 * tau + 0.5 * (self.f1 - self.f0) / self.duration * tau**2)
        return np.where(inside, self.amp * np.sin(phase), 0.0)

    def breakpoints(self):
        return (self.start, self.start + self.duration)


@dataclass(frozen=True)
class Multisine(Signal):
    """sum_k a_k sin(2 pi k (t - start)/duration + phi_k) over harmonics k of 1/duration,
    inside [start, start + duration); zero outside.  Built by :func:`design_multisines`."""

    start: float = 0.0
    duration: float = 10.0
    harmonics: tuple[int, ...] = ()
    amplitudes: tuple[float, ...] = ()
    phases: tuple[float, ...] = ()

    def value(self, t):
        tau = np.asarray(t, dtype=float) - self.start
        inside = (tau >= 0.0) & (tau < self.duration)
        w = 2 * np.pi * np.asarray(self.harmonics, float) / self.duration
        arg = np.multiply.outer(tau, w) + np.asarray(self.phases)
        return np.where(inside, np.sin(arg) @ np.asarray(self.amplitudes), 0.0)

    def breakpoints(self):
        return (self.start, self.start + self.duration)


@dataclass(frozen=True)
class MultisineSet:
    """Mutually orthogonal multisines on several controls (one :class:`Multisine` each:
    no two share a harmonic, so over the record they are orthogonal)."""

    signals: tuple[Multisine, ...]

    def channels(self):
        return {s.channel: s for s in self.signals}

    def breakpoints(self):
        return tuple(b for s in self.signals for b in s.breakpoints())


def relative_peak_factor(u) -> float:
    """(max u - min u) / (2 sqrt(2) rms(u)): 1 for a single sinusoid (Morelli 2003)."""
    u = np.asarray(u, float)
    return float((u.max() - u.min()) / (2.0 * np.sqrt(2.0 * np.mean(u * u))))


def design_multisines(channels, *, duration: float, band: tuple[float, float],
                      amplitude, start: float = 0.0, rate: float = 100.0) -> MultisineSet:
    """Orthogonal, Schroeder-phased multisines (Morelli, "Multiple input design for
    real-time parameter estimation in the frequency domain", 2003): the harmonics k/T of
    ``band`` (Hz) are dealt to the ``channels`` in turn, each signal starts from Schroeder's
    phases phi_k = -pi k'(k' - 1)/K (flat power spectrum), the phases are then optimized for
    the lowest relative peak factor on the ``rate`` (Hz) grid, each signal is shifted in
    time to start at a zero crossing, and scaled to the peak ``amplitude`` (one value, or
    one per channel)."""
    from scipy.optimize import minimize
    channels = list(channels)
    if not channels:
        raise InputError("multisine design needs at least one control")
    for c in channels:
        if c not in CONTROL_NAMES:
            raise InputError(f"unknown control '{c}'{closest(c, CONTROL_NAMES)}; use one of "
                             f"{', '.join(CONTROL_NAMES)}")
    if len(set(channels)) != len(channels):
        raise InputError("a control is listed twice in the multisine design")
    if not (duration > 0 and rate > 0):
        raise InputError("multisine duration and rate must be > 0")
    amps = list(amplitude) if np.ndim(amplitude) else [float(amplitude)] * len(channels)
    if len(amps) != len(channels):
        raise InputError(f"give one amplitude or one per control ({len(channels)})")
    lo, hi = band
    k_all = np.arange(max(1, int(np.ceil(lo * duration - 1e-9))),
                      int(np.floor(hi * duration + 1e-9)) + 1)
    k_all = k_all[k_all / duration < 0.5 * rate]
    if len(k_all) < 2 * len(channels):
        raise InputError(f"the band {lo}-{hi} Hz holds {len(k_all)} harmonics of 1/T = "
                         f"{1.0 / duration:.4g} Hz: fewer than two per control; widen the band "
                         "or lengthen the record")
    n = int(round(duration * rate))
    tau = np.arange(n) / rate
    signals = []
    for j, (c, amp) in enumerate(zip(channels, amps)):
        ks = k_all[j::len(channels)]
        count = len(ks)
        w = 2 * np.pi * ks / duration
        basis = np.multiply.outer(tau, w)
        coarse = np.multiply.outer(np.linspace(0.0, duration, min(n, 16 * int(ks[-1])),
                                               endpoint=False), w)     # for the optimizer
        phases = -np.pi * np.arange(1, count + 1) * np.arange(count) / count   # Schroeder

        def peak(ph, basis=coarse):    # smooth surrogate of the peak (a 16-norm), gradient
            arg = basis + ph
            u = np.sin(arg).sum(axis=1)
            norm = np.mean(u ** 16) ** (1.0 / 16)
            return norm, (u ** 15 @ np.cos(arg)) / len(u) * norm ** -15

        best = minimize(peak, phases, jac=True, method="BFGS", options={"maxiter": 200}).x
        u = np.sin(basis + best).sum(axis=1)
        if relative_peak_factor(u) > relative_peak_factor(np.sin(basis + phases).sum(axis=1)):
            best = phases
            u = np.sin(basis + best).sum(axis=1)
        # start at an upward zero crossing: shift time by tau0 (phases + w tau0)
        crossings = np.nonzero((u[:-1] <= 0) & (u[1:] > 0))[0]
        if len(crossings):
            i = crossings[0]
            tau0 = tau[i] + (tau[i + 1] - tau[i]) * (-u[i]) / (u[i + 1] - u[i])
            best = best + w * tau0
        best = np.mod(best, 2 * np.pi)
        u = np.sin(basis + best).sum(axis=1)
        scale = amp / np.max(np.abs(u))
        signals.append(Multisine(c, start=start, duration=duration,
                                 harmonics=tuple(int(k) for k in ks),
                                 amplitudes=(scale,) * count, phases=tuple(best.tolist())))
    return MultisineSet(tuple(signals))


@dataclass(frozen=True)
class TimeSeries(Signal):
    """Linear interpolation of samples (time, value); zero before the first sample and
    after the last.  ``absolute``: the values are the control itself, not an increment on
    the start (trim) control; inside the samples' time span they replace it."""

    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    absolute: bool = False

    def value(self, t):
        return np.interp(np.asarray(t, dtype=float), self.times, self.values, left=0.0, right=0.0)

    def covers(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return (t >= self.times[0]) & (t <= self.times[-1])

    def breakpoints(self):
        return (self.times[0], self.times[-1]) if self.times else ()


MODES = ("increment", "absolute")
TIME_HISTORY_FORMAT = "flightdyn time history 1"


@dataclass(frozen=True)
class CsvInput:
    """Several TimeSeries read from one CSV file: a ``time`` column (s) and columns named
    after controls (da, de, dr, dT), optionally with a unit: ``de [deg]``.  ``mode`` says
    whether the columns are increments on the trim controls or absolute controls;
    ``ignored`` names the other columns of the file."""

    path: str
    series: tuple[TimeSeries, ...] = field(default=())
    mode: str = "increment"
    ignored: tuple[str, ...] = ()

    def channels(self):
        return {s.channel: s for s in self.series}

    def breakpoints(self):
        return tuple(b for s in self.series for b in s.breakpoints())

    def __repr__(self):
        used = ", ".join(s.channel for s in self.series)
        return (f"csv:file={self.path},mode={self.mode} (columns {used}"
                + (f"; {len(self.ignored)} other columns ignored" if self.ignored else "")
                + ")")


def _is_time_history(path: Path) -> bool:
    """Whether ``path`` is a flightdyn time history (``simulate -o``): its JSON sidecar."""
    from .userfiles import read_sidecar
    try:
        meta = read_sidecar(path)
    except InputError:
        return False
    return isinstance(meta, dict) and meta.get("format") == TIME_HISTORY_FORMAT


def read_csv_input(path: str | Path, *, mode: str | None = None,
                   channels: tuple[str, ...] | None = None) -> CsvInput:
    """Control inputs from a CSV file.  Columns other than ``time`` and the controls are
    ignored (a ``simulate -o`` CSV replays as it is); ``channels`` picks some controls.
    ``mode`` defaults to "increment", and to "absolute" for a flightdyn time history
    (whose control columns are the controls flown)."""
    path = Path(path)
    if mode is None:
        mode = "absolute" if _is_time_history(path) else "increment"
    if mode not in MODES:
        raise InputError(f"mode must be 'increment' or 'absolute', got '{mode}'", file=str(path))
    from .userfiles import UserCsv
    table = UserCsv(path, what="input CSV", rows_needed="at least one data row")
    names, units = table.names, table.units
    if names[0] not in ("time", "t"):
        raise InputError(f"first CSV column must be 'time', got '{names[0]}'", file=str(path), line=1)
    wanted = tuple(channels) if channels else CONTROL_NAMES
    for name in wanted:
        if name not in CONTROL_NAMES:
            raise InputError(f"unknown control '{name}' in channels"
                             f"{closest(name, CONTROL_NAMES)}; controls are {', '.join(CONTROL_NAMES)}", file=str(path))
        if channels and name not in names:
            raise InputError(f"no column '{name}'; the file has {', '.join(names[1:])}",
                             file=str(path), line=1)
    used = [j for j, n in enumerate(names) if j > 0 and n in wanted]
    if not used:
        raise InputError(f"no control column (da, de, dr, dT) among {', '.join(names[1:])}"
                         f"{closest(names[1], CONTROL_NAMES) if len(names) == 2 else ''}",
                         file=str(path), line=1)
    arr = table.values([0] + used)
    if not len(arr):
        raise InputError("input CSV has a header but no data rows", file=str(path))
    if not np.all(np.isfinite(arr)):
        raise InputError("CSV holds NaN or infinite values", file=str(path))
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise InputError("the time column must increase strictly", file=str(path))
    series = []
    for k, j in enumerate(used, start=1):
        name, unit = names[j], units[j]
        factor = 1.0
        if unit:
            factor = parse_quantity(f"1{unit}", "" if name == "dT" else "angle",
                                    what=f"unit of column '{name}'")
        series.append(TimeSeries(name, tuple(arr[:, 0]), tuple(arr[:, k] * factor),
                                 absolute=mode == "absolute"))
    ignored = tuple(n for j, n in enumerate(names) if j > 0 and j not in used)
    return CsvInput(str(path), tuple(series), mode, ignored)


_KINDS = {"step": ("amp", "start"), "pulse": ("amp", "start", "width"),
          "doublet": ("amp", "start", "width"), "3211": ("amp", "start", "width"),
          "3-2-1-1": ("amp", "start", "width"),
          "sweep": ("amp", "start", "duration", "f0", "f1", "log"),
          "multisine": ("amp", "start", "duration", "f0", "f1", "rate"),
          "csv": ("file", "mode", "channels")}


def parse_signal(text: str, commands: dict[str, str] | None = None):
    """Parse ``KIND:CHANNEL:key=value,...`` (``csv:file=PATH[,mode=increment|absolute]
    [,channels=de+dT]`` for a CSV time series).  ``commands`` maps the FCS command names
    that may be driven besides the controls to the dimension of their amplitude ("angle",
    "rate", ... or "" for any unit)."""
    commands = commands or {}
    parts = text.split(":", 2)
    kind = parts[0].strip().lower()
    if kind not in _KINDS:
        raise InputError(f"--input '{text}': unknown signal '{kind}'{closest(kind, _KINDS)}; "
                         f"use one of {', '.join(_KINDS)}")
    if kind == "csv":
        args = parse_assignments(parts[-1] if len(parts) > 1 else "", _KINDS[kind],
                                 what=f"--input '{text}'")
        if "file" not in args:
            raise InputError(f"--input '{text}': csv needs file=PATH")
        picked = tuple(c.strip() for c in args["channels"].split("+")) if "channels" in args \
            else None
        return read_csv_input(args["file"], mode=args.get("mode"), channels=picked)
    if len(parts) < 3:
        raise InputError(f"--input '{text}': expected KIND:CHANNEL:key=value,..., e.g. "
                         "doublet:de:amp=2deg,start=1,width=1")
    channel = parts[1].strip()
    if kind == "multisine":
        return _parse_multisine(text, channel.split("+"), parts[2])
    valid = CONTROL_NAMES + tuple(commands)
    if channel not in valid:
        raise InputError(f"--input '{text}': unknown control '{channel}'"
                         f"{closest(channel, valid)}; use one of {', '.join(valid)}")
    args = parse_assignments(parts[2], _KINDS[kind], what=f"--input '{text}'")
    dim = commands.get(channel, "" if channel == "dT" else "angle")
    q = {}
    for key, raw in args.items():
        dimension = {"amp": dim, "start": "time", "width": "time", "duration": "time",
                     "f0": "", "f1": "", "log": ""}[key]
        if key == "log":
            q[key] = raw.lower() in ("1", "true", "yes")
            continue
        q[key] = parse_quantity(raw, dimension, what=f"{key} in --input '{text}'")
    if "amp" not in q:
        raise InputError(f"--input '{text}': amp= is required")
    for key in ("width", "duration", "f0", "f1"):
        if key in q and not q[key] > 0:
            raise InputError(f"--input '{text}': {key} must be > 0")
    if kind == "step":
        return Step(channel, **q)
    if kind == "pulse":
        return Pulse(channel, **q)
    if kind == "doublet":
        return Multistep(channel, pattern=(1, -1), **q)
    if kind in ("3211", "3-2-1-1"):
        return Multistep(channel, pattern=(3, -2, 1, -1), **q)
    return Sweep(channel, **q)


def _parse_multisine(text, channels, assignments):
    """``multisine:de+da+dr:amp=2deg,duration=20,f0=0.1,f1=2[,start=0,rate=100]``."""
    args = parse_assignments(assignments, _KINDS["multisine"], what=f"--input '{text}'")
    for key in ("amp", "duration", "f1"):
        if key not in args:
            raise InputError(f"--input '{text}': {key}= is required")
    dims = {"amp": "angle", "start": "time", "duration": "time", "f0": "", "f1": "",
            "rate": ""}
    if "dT" in channels and "amp" in args:
        dims["amp"] = ""
    q = {k: parse_quantity(v, dims[k], what=f"{k} in --input '{text}'") for k, v in args.items()}
    return design_multisines([c.strip() for c in channels], duration=q["duration"],
                             band=(q.get("f0", 0.0), q["f1"]), amplitude=q["amp"],
                             start=q.get("start", 0.0), rate=q.get("rate", 100.0))
