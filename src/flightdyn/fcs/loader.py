"""FCS TOML files -> :class:`~flightdyn.fcs.model.Fcs` (format: docs/fcs.md).

Every error names the file, the entry's key (``fcs.block[2].den``) and its line.  Checks
here are those of the file alone (keys, types, units, signs, duplicate and unknown names,
proper finite transfer functions); those that need an aircraft and a time step (channels,
algebraic loops, sample periods) are made when the FCS is packed
(:func:`flightdyn.fcs.program.build`), with the same kind of message.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..aircraft.loader import read_toml
from ..aircraft.schema import Section
from ..dynamics.state import OUTPUT_NAMES, OUTPUT_UNITS
from ..errors import InputError, closest
from ..units import parse_quantity
from .blocks import KEYS, N_INPUTS, lti_matrices, realize
from .model import BLOCK_TYPES, SURFACES, Actuator, Block, Command, Fcs, Sensor, Where

GROUPS = ("command", "sensor", "block", "actuator")
_DIMENSION_OF_UNIT = {"rad": "angle", "rad/s": "rate", "m/s": "speed", "m": "length", "s": "time"}


def _entry_lines(text: str) -> dict[str, int]:
    """Lines of keys in array-of-tables entries: 'fcs.block[2].gain' -> line."""
    lines: dict[str, int] = {}
    table, counts = "", {}
    header = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.\-]+)\s*\]\]?\s*(#.*)?$")
    assign = re.compile(r"^\s*([A-Za-z0-9_\-]+)\s*=")
    for n, line in enumerate(text.splitlines(), start=1):
        m = header.match(line)
        if m:
            name = m.group(2)
            if m.group(1) == "[[":
                counts[name] = counts.get(name, 0) + 1
                name = f"{name}[{counts[name]}]"
            table = name
            lines.setdefault(table, n)
            continue
        m = assign.match(line)
        if m:
            lines.setdefault(f"{table}.{m.group(1)}" if table else m.group(1), n)
    return lines


def load_fcs(path: str | Path) -> Fcs:
    """Read and check an FCS file, or the bundled FCS of that name (``"navion_yaw_damper"``,
    as the CLI's ``--fcs`` takes it)."""
    path = Path(path)
    if not path.exists() and not path.suffix:
        from ..bundled import bundled_fcs
        path = bundled_fcs().get(str(path), path)
    data, text = read_toml(path, what="FCS file")
    lines = _entry_lines(text)
    root = Section(data, "", file=str(path), lines=lines)
    for key in data:
        if key != "fcs":
            raise root.error(key, f"unknown table [{key}]; an FCS file holds [fcs]")
    if "fcs" not in data:
        raise InputError("missing table [fcs]", file=str(path))
    top = Section(data["fcs"], "fcs", file=str(path), lines=lines)
    top.check_unknown(("name", "notes") + GROUPS)
    name = top.string("name", default=path.stem)
    top.string("notes")
    entries = {}
    for group in GROUPS:
        raw = data["fcs"].get(group, [])
        if not isinstance(raw, list):
            raise top.error(group, f"'{group}' must be an array of tables [[fcs.{group}]]")
        entries[group] = [Section(e, f"fcs.{group}[{k + 1}]", file=str(path), lines=lines)
                          for k, e in enumerate(raw)]
    commands = [_command(s) for s in entries["command"]]
    sensors = [_sensor(s) for s in entries["sensor"]]
    blocks = [_block(s) for s in entries["block"]]
    actuators = [_actuator(s) for s in entries["actuator"]]
    sensors += _schedule_sensors(blocks, commands, sensors)
    _check_unique(commands, sensors, blocks, actuators)
    return Fcs(name, tuple(commands), tuple(sensors), tuple(blocks), tuple(actuators),
               path=str(path))


def _where(sec: Section, key: str | None = None) -> Where:
    dotted = f"{sec.name}.{key}" if key else sec.name
    prefix = sec.name + "."
    keys = tuple((k[len(prefix):], n) for k, n in sec.lines.items() if k.startswith(prefix))
    return Where(sec.file, sec.name, sec.lines.get(dotted, sec.lines.get(sec.name)), keys)


def _name(sec: Section) -> str:
    name = sec.string("name", required=True)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise sec.error("name", f"'{name}' is not a valid signal name (letters, digits, _)")
    return name


def frequency(sec: Section, key: str) -> float:
    """An optional ``key`` = "100Hz" (or a number in Hz), > 0; 0.0 when absent."""
    return _quantity(sec, key, "frequency", default=0.0, positive=True)


def _quantity(sec: Section, key: str, dimension: str | None, *, default=None,
              nonnegative=False, positive=False):
    """A number (SI) or a string with a unit of ``dimension`` (None: any unit)."""
    if key not in sec.data:
        return default
    value = sec.data[key]
    sec.used.add(key)
    if isinstance(value, str) and value.strip().lower().endswith("hz") and dimension == "frequency":
        try:
            v = float(value.strip()[:-2])
        except ValueError:
            raise sec.error(key, f"cannot read '{key}' = {value!r}: expected e.g. \"100Hz\"") from None
    elif isinstance(value, str) and dimension in (None, "frequency"):
        v = None
        for dim in ("angle", "rate", "time", "length", "speed"):
            try:
                v = parse_quantity(value, dim, what=f"'{key}'")
                break
            except InputError:
                continue
        if v is None:
            raise sec.error(key, f"cannot read '{key}' = {value!r}: expected a number or a "
                                 "number with a unit (deg, deg/s, s, ft, Hz ...)")
    else:
        v = sec.convert(key, value, dimension or "")
    if not math.isfinite(v):
        raise sec.error(key, f"'{key}' must be finite, got {value!r}")
    if positive and not v > 0:
        raise sec.error(key, f"'{key}' must be > 0, got {value!r}")
    if nonnegative and not v >= 0:
        raise sec.error(key, f"'{key}' must be >= 0, got {value!r}")
    return v


def _command(sec: Section) -> Command:
    sec.check_unknown(("name", "trim", "unit"))
    name = _name(sec)
    trim = sec.data.get("trim", 0.0)
    sec.used.add("trim")
    if isinstance(trim, str):
        if trim not in OUTPUT_NAMES:
            raise sec.error("trim", f"command '{name}': trim channel '{trim}' is not an output "
                                    f"channel{closest(trim, OUTPUT_NAMES)}")
    else:
        trim = sec.convert("trim", trim, "")
    unit = sec.string("unit", default=OUTPUT_UNITS[OUTPUT_NAMES.index(trim)]
                      if isinstance(trim, str) else "")
    return Command(name, trim, unit, _where(sec))


def _sensor(sec: Section) -> Sensor:
    sec.check_unknown(("name", "channel", "lag", "delay", "noise", "bias", "sample_rate",
                       "quantization"))
    name = _name(sec)
    channel = sec.string("channel", required=True)
    if channel not in OUTPUT_NAMES:
        raise sec.error("channel", f"sensor '{name}': unknown channel '{channel}'"
                                   f"{closest(channel, OUTPUT_NAMES)}; channels are "
                                   f"{', '.join(OUTPUT_NAMES)}")
    dim = _DIMENSION_OF_UNIT.get(OUTPUT_UNITS[OUTPUT_NAMES.index(channel)], "")
    return Sensor(name, channel,
                  lag=_quantity(sec, "lag", "time", default=0.0, nonnegative=True),
                  delay=_quantity(sec, "delay", "time", default=0.0, nonnegative=True),
                  noise=_quantity(sec, "noise", dim, default=0.0, nonnegative=True),
                  bias=_quantity(sec, "bias", dim, default=0.0),
                  sample_rate=_quantity(sec, "sample_rate", "frequency", default=0.0,
                                        positive=True),
                  quantization=_quantity(sec, "quantization", dim, default=0.0,
                                         nonnegative=True),
                  where=_where(sec))


def _inputs(sec: Section, name: str, btype: str):
    n = N_INPUTS.get(btype, 1)
    if btype in ("sum", "product", "switch"):
        raw = sec.data.get("inputs")
        sec.used.add("inputs")
        if not isinstance(raw, list) or not raw or not all(isinstance(r, str) for r in raw):
            raise sec.error("inputs", f"block '{name}' ({btype}) needs inputs = [\"a\", "
                                      "\"-b\", ...]")
        if n is not None and len(raw) != n:
            raise sec.error("inputs", f"block '{name}' ({btype}) takes {n} inputs, got "
                                      f"{len(raw)}")
        gains = sec.data.get("gains") if btype == "sum" else None
        if gains is not None:
            sec.used.add("gains")
            if not isinstance(gains, list) or len(gains) != len(raw):
                raise sec.error("gains", f"'gains' must list one number per input")
        out = []
        for k, r in enumerate(raw):
            sign = -1.0 if r.startswith("-") else 1.0
            g = sign * (sec.convert("gains", gains[k], "") if gains is not None else 1.0)
            out.append((r.lstrip("+-").strip(), g))
        return tuple(out)
    if "inputs" in sec.data:
        raise sec.error("inputs", f"block '{name}' ({btype}) has one input: use input = \"...\"")
    raw = sec.string("input", required=True)
    sign = -1.0 if raw.startswith("-") else 1.0
    return ((raw.lstrip("+-").strip(), sign),)


def _coefficients(sec, key):
    value = sec.data.get(key)
    sec.used.add(key)
    if not isinstance(value, list) or not value:
        raise sec.error(key, f"'{key}' must be a list of numbers")
    try:
        arr = np.array([float(v) for v in value], dtype=float)
    except (TypeError, ValueError):
        raise sec.error(key, f"'{key}' must be a list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise sec.error(key, f"'{key}' holds non-finite values")
    return arr


def _matrix(sec, key):
    value = sec.data.get(key)
    sec.used.add(key)
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise sec.error(key, f"'{key}' must be a matrix (list of rows)") from None
    if not np.all(np.isfinite(arr)):
        raise sec.error(key, f"'{key}' holds non-finite values")
    return np.atleast_2d(arr)


def _pair(sec, key, name):
    value = sec.data.get(key)
    sec.used.add(key)
    if not isinstance(value, list) or len(value) != 2:
        raise sec.error(key, f"'{key}' must be [lower, upper]")
    sub = Section({"v0": value[0], "v1": value[1]}, sec.name, file=sec.file, lines=sec.lines)
    lo, hi = (_quantity(sub, k, None) for k in ("v0", "v1"))
    if not lo < hi:
        raise sec.error(key, f"block '{name}': '{key}' lower must be below upper, got {value!r}")
    return lo, hi


def _block(sec: Section) -> Block:
    name = _name(sec)
    btype = sec.string("type", required=True)
    if btype not in BLOCK_TYPES:
        raise sec.error("type", f"block '{name}': unknown type '{btype}'{closest(btype, BLOCK_TYPES)}"
                                f"; types are {', '.join(BLOCK_TYPES)}")
    required, optional = KEYS[btype]
    sec.check_unknown(("name", "type", "input", "inputs", "sample_rate") + required + optional)
    for key in required:
        if key not in sec.data:
            raise sec.error(None, f"block '{name}' ({btype}) needs '{key}'")
    inputs = _inputs(sec, name, btype)
    p: dict = {}
    time_keys = ("tau", "tracking_time")
    for key in required + optional:
        if key not in sec.data or key in ("gains",):
            continue
        if key in ("num", "den", "breakpoints", "values"):
            p[key] = _coefficients(sec, key)
        elif key in ("A", "B", "C", "D"):
            p[key] = _matrix(sec, key)
        elif key in ("limits", "band"):
            p[key] = _pair(sec, key, name)
        elif key in ("method", "condition"):
            p[key] = sec.string(key, choices=("zoh", "tustin", "z") if key == "method" else None)
        elif key == "gain" and isinstance(sec.data[key], dict):
            p["schedule"] = _schedule(sec, name)
            p["gain"] = 1.0
        elif key in time_keys:
            p[key] = _quantity(sec, key, "time", positive=True)
        elif key in ("zero", "pole", "wn"):
            p[key] = _quantity(sec, key, "rate", positive=True)
        elif key == "rate":
            p[key] = _quantity(sec, key, None, positive=True)
        else:
            p[key] = _quantity(sec, key, None)
    if btype == "lti":
        if ("num" in p) == ("A" in p):
            raise sec.error(None, f"block '{name}' (lti) needs num and den, or A, B, C, D")
        if "num" in p and "den" not in p:
            raise sec.error("den", f"block '{name}' (lti) needs den")
        if "A" in p:
            for k in ("B", "C", "D"):
                if k not in p:
                    raise sec.error(None, f"block '{name}' (lti) needs {k}")
            n = p["A"].shape[0]
            if p["A"].shape != (n, n) or p["B"].shape != (n, 1) or p["C"].shape != (1, n) \
                    or p["D"].shape != (1, 1):
                raise sec.error("A", f"block '{name}': A, B, C, D must be n x n, n x 1, 1 x n, "
                                     "1 x 1 (a SISO block)")
    if btype == "table" and (len(p["breakpoints"]) != len(p["values"])
                             or np.any(np.diff(p["breakpoints"]) <= 0)):
        raise sec.error("breakpoints", f"block '{name}': breakpoints must increase and match "
                                       "the values in number")
    rate = _quantity(sec, "sample_rate", "frequency", default=0.0, positive=True)
    block = Block(name, btype, inputs, p, rate, _where(sec))
    if btype in ("lti", "lead_lag", "washout", "lag", "notch"):
        w = _where(sec, "den" if "den" in p else None)
        try:
            lti_matrices(Block(name, btype, inputs, p, rate, w))
        except InputError as exc:
            raise InputError(exc.reason, file=sec.file, key=f"{sec.name}.den" if "den" in p
                             else sec.name, line=w.line) from None
    return block


def _schedule(sec, name):
    table = Section(sec.data["gain"], f"{sec.name}.gain", file=sec.file, lines=sec.lines)
    table.check_unknown(("by", "breakpoints", "values"))
    by = table.string("by", required=True)
    bp = _coefficients(table, "breakpoints")
    values = _coefficients(table, "values")
    if len(bp) != len(values) or np.any(np.diff(bp) <= 0):
        raise sec.error("gain", f"block '{name}': the schedule's breakpoints must increase and "
                                "match its values in number")
    return {"by": by, "breakpoints": bp, "values": values}


def _schedule_sensors(blocks, commands, sensors):
    """A schedule by an output channel (not a signal) reads the channel directly."""
    names = {c.name for c in commands} | {s.name for s in sensors} | {b.name for b in blocks}
    extra = []
    for k, b in enumerate(blocks):
        s = b.params.get("schedule")
        if s and s["by"] not in names:
            if s["by"] not in OUTPUT_NAMES:
                raise InputError(f"block '{b.name}': schedule by unknown signal or channel "
                                 f"'{s['by']}'{closest(s['by'], sorted(names) + list(OUTPUT_NAMES))}",
                                 file=b.where.file, key=f"{b.where.key}.gain", line=b.where.line)
            sensor = Sensor(f"{b.name}_by", s["by"], where=b.where)
            extra.append(sensor)
            blocks[k] = Block(b.name, b.type, b.inputs,
                              {**b.params, "schedule": {**s, "by": sensor.name}},
                              b.sample_rate, b.where)
    return extra


def _actuator(sec: Section) -> Actuator:
    sec.check_unknown(("surface", "command", "bandwidth", "wn", "zeta", "rate_limit", "limits"))
    surface = sec.string("surface", required=True, choices=SURFACES)
    command = sec.string("command", required=True)
    bandwidth = _quantity(sec, "bandwidth", "rate", default=0.0, positive=True)
    wn = _quantity(sec, "wn", "rate", default=0.0, positive=True)
    zeta = _quantity(sec, "zeta", None, default=0.0 if not wn else 0.7, positive=bool(wn))
    if bandwidth and wn:
        raise sec.error("wn", "give bandwidth (first order) or wn and zeta (second order), "
                              "not both")
    rate = _quantity(sec, "rate_limit", None, default=math.inf, positive=True)
    if math.isfinite(rate) and not (bandwidth or wn):
        raise sec.error("rate_limit", "a rate limit needs actuator dynamics: give bandwidth "
                                      "or wn")
    limits = _pair(sec, "limits", f"act_{surface}") if "limits" in sec.data else None
    return Actuator(surface, command, bandwidth, wn, zeta, rate, limits, _where(sec))


def _check_unique(commands, sensors, blocks, actuators):
    seen: dict[str, Where] = {}
    for item in list(commands) + list(sensors) + list(blocks):
        if item.name in seen:
            first = seen[item.name]
            w = item.where
            raise InputError(f"duplicate name '{item.name}' (first defined at line "
                             f"{first.at('name')})", file=w.file, key=f"{w.key}.name",
                             line=w.at("name"))
        seen[item.name] = item.where
    surfaces: dict[str, Where] = {}
    for a in actuators:
        if a.surface in surfaces:
            raise InputError(f"two actuators drive surface '{a.surface}'", file=a.where.file,
                             key=f"{a.where.key}.surface", line=a.where.at("surface"))
        surfaces[a.surface] = a.where
        if a.command not in seen:
            raise InputError(f"actuator '{a.surface}': unknown command signal '{a.command}'"
                             f"{closest(a.command, seen)}; signals are {', '.join(seen)}",
                             file=a.where.file, key=f"{a.where.key}.command",
                             line=a.where.at("command"))
    for b in blocks:
        key = "inputs" if b.type in ("sum", "product", "switch") else "input"
        for s, _ in b.inputs:
            if s not in seen:
                raise InputError(f"block '{b.name}': unknown signal '{s}'{closest(s, seen)}; "
                                 f"signals are {', '.join(seen)}", file=b.where.file,
                                 key=f"{b.where.key}.{key}", line=b.where.at(key))
        cond = b.params.get("condition")
        if cond is not None and cond not in seen:
            raise InputError(f"block '{b.name}': unknown condition signal '{cond}'"
                             f"{closest(cond, seen)}", file=b.where.file,
                             key=f"{b.where.key}.condition", line=b.where.at("condition"))
