"""Disturbance files (TOML) -> :class:`~flightdyn.disturbances.Disturbances`
(format: docs/disturbances.md).  Read with the one shared TOML reader; every error names
the file, the line and the key."""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..aircraft.loader import read_toml
from ..aircraft.schema import Section, key_lines
from ..errors import InputError, closest
from .model import (GUST_AXES, GUST_FRAMES, GUST_SHAPES, INTENSITIES, SHEAR_MODELS,
                    TURBULENCE_MODELS, Disturbances, Gust, Shear, Turbulence, Wind)

TABLES = ("atmosphere", "wind", "shear", "turbulence", "gust")
COMPONENTS = ("north", "east", "down")   # a [shear] table of the wind's NED components


def load_disturbances(path: str | Path) -> Disturbances:
    """Read and check a disturbance file; raises :class:`InputError` on any problem."""
    data, text = read_toml(path, what="disturbance file")
    return parse_disturbances(data, text, str(path))


def parse_disturbances(data: dict, text: str, file: str, prefix: str = "") -> Disturbances:
    """A disturbance table already parsed (``prefix`` is its dotted name when embedded in
    another file, e.g. a dispersion file's ``[disturbances]``)."""
    lines = _gust_lines(text, key_lines(text), prefix)
    for key in data:
        if key not in TABLES:
            raise InputError(f"unknown table [{prefix}{key}]{closest(key, TABLES)}; tables are "
                             f"{', '.join(TABLES)}", file=file, key=f"{prefix}{key}",
                             line=lines.get(f"{prefix}{key}"))
    atm = _table(data, "atmosphere", file, lines, prefix)
    offset = 0.0
    if atm is not None:
        atm.check_unknown(("temperature_offset",))
        offset = atm.number("temperature_offset", default=0.0, dimension="temperature")
        if not -80.0 <= offset <= 80.0:
            raise atm.error("temperature_offset", f"'temperature_offset' must be within "
                                                  f"+-80 K, got {atm.data['temperature_offset']!r}")
    shear = _shear(_table(data, "shear", file, lines, prefix))
    wind = _wind(_table(data, "wind", file, lines, prefix), shear)
    turbulence = _turbulence(_table(data, "turbulence", file, lines, prefix))
    gusts = _gusts(data.get("gust"), file, lines, prefix)
    return Disturbances(offset, wind, shear, turbulence, gusts, source=file)


def embedded_or_file(data: dict, section: Section, text: str) -> Disturbances | None:
    """The air of a file that may hold it (a scenario, a dispersion file): an embedded
    [disturbances] table (this file format's tables) or ``disturbances = FILE`` in
    ``section`` (relative to the file), not both; None: still standard air."""
    embedded = data.get("disturbances")
    path = section.string("disturbances")
    if embedded is not None and path is not None:
        raise section.error("disturbances", f"give [{section.name}] disturbances = FILE or a "
                                            "[disturbances] table, not both")
    if embedded is not None:
        if not isinstance(embedded, dict):
            raise InputError("'disturbances' must be a table", file=section.file,
                             key="disturbances")
        return parse_disturbances(embedded, text or "", section.file, prefix="disturbances.")
    if path is not None:
        return load_disturbances(Path(section.file).parent / path)
    return None


def _table(data, key, file, lines, prefix) -> Section | None:
    if key not in data:
        return None
    return Section(data[key], f"{prefix}{key}", file=file, lines=lines)


def _wind(s: Section | None, shear: Shear) -> Wind:
    if s is None:
        return Wind()
    s.check_unknown(("speed", "from", "vertical"))
    if shear.components:
        given = [key for key in ("speed", "from", "vertical") if s.has(key)]
        if given:
            raise s.error(given[0], "the [shear] table gives the wind's north, east and "
                                    "down components at each height; [wind] then gives "
                                    "nothing")
    if shear.model == "table" and s.has("speed"):
        raise s.error("speed", "the [shear] table gives the wind speed at each height; "
                               "give only 'from' (and 'vertical') in [wind]")
    speed = s.number("speed", default=0.0, dimension="speed", nonnegative=True)
    direction = s.number("from", default=0.0, dimension="angle")
    vertical = s.number("vertical", default=0.0, dimension="speed")
    return Wind(speed if shear.model != "table" else 1.0, direction, vertical)


def _shear(s: Section | None) -> Shear:
    if s is None:
        return Shear()
    s.check_unknown(("model", "reference_height", "ground_roughness", "exponent",
                     "ground_elevation", "heights", "speeds") + COMPONENTS)
    model = s.string("model", required=True, choices=SHEAR_MODELS)
    ground = s.number("ground_elevation", default=0.0, dimension="length")
    if model == "table":
        return _shear_table(s, ground)
    for key in ("heights", "speeds") + COMPONENTS:
        if s.has(key):
            raise s.error(key, f"'{key}' belongs to model = \"table\", not {model!r}")
    href = s.number("reference_height", default=6.096, dimension="length", positive=True)
    z0 = s.number("ground_roughness", default=0.15 * 0.3048, dimension="length",
                  positive=True)
    exponent = s.number("exponent", default=1.0 / 7.0, positive=True)
    if model == "log" and not href > z0:
        raise s.error("reference_height", f"the reference height ({href:g} m) must be above "
                                          f"the ground roughness z0 ({z0:g} m): the log law "
                                          "has no wind at or below z0")
    return Shear(model, href, exponent, z0, ground)


def _shear_table(s: Section, ground: float) -> Shear:
    """``model = "table"``: 'speeds' (along [wind] 'from', >= 0) or the components
    'north', 'east', 'down' (any of them, signed) at each of 'heights'."""
    heights = _list(s, "heights", "length")
    given = [key for key in COMPONENTS if s.has(key)]
    if given and s.has("speeds"):
        raise s.error(given[0], "give the table's 'speeds' or its components 'north', "
                                "'east', 'down', not both")
    columns = {key: _list(s, key, "speed") for key in (given or ["speeds"])}
    for key, values in columns.items():
        if len(heights) < 2 or len(heights) != len(values):
            raise s.error("heights", f"a shear table needs 'heights' and '{key}' of the "
                                     "same length, at least two points")
    if any(b <= a for a, b in zip(heights, heights[1:])):
        raise s.error("heights", "shear table 'heights' must increase strictly")
    if "speeds" in columns:
        if any(v < 0.0 for v in columns["speeds"]):
            raise s.error("speeds", "shear table 'speeds' must be >= 0 (a wind that changes "
                                    "sign or turns: give 'north', 'east', 'down')")
        return Shear("table", ground_elevation=ground, heights=tuple(heights),
                     speeds=tuple(columns["speeds"]))
    return Shear("table", ground_elevation=ground, heights=tuple(heights),
                 **{key: tuple(values) for key, values in columns.items()})


def _list(s: Section, key: str, dimension: str) -> list[float]:
    raw = s._raw(key, True, None)
    if not isinstance(raw, list):
        raise s.error(key, f"'{key}' must be a list, got {raw!r}")
    return [s.convert(key, v, dimension) for v in raw]


def _turbulence(s: Section | None) -> Turbulence | None:
    if s is None:
        return None
    s.check_unknown(("model", "intensity", "sigma_u", "sigma_v", "sigma_w", "scale", "L_u",
                     "L_v", "L_w", "rotational", "seed", "wind_20ft"))
    model = s.string("model", default="dryden", choices=TURBULENCE_MODELS)
    sig_keys = ("sigma_u", "sigma_v", "sigma_w")
    given = [k for k in sig_keys if s.has(k)]
    intensity = None
    sigma = None
    if given:
        if s.has("intensity"):
            raise s.error("intensity", "give 'intensity' or sigma_u, sigma_v, sigma_w, not both")
        if len(given) != 3:
            missing = [k for k in sig_keys if k not in given][0]
            raise s.error(missing, f"missing '{missing}': give all of sigma_u, sigma_v, sigma_w")
        sigma = tuple(s.number(k, dimension="speed", nonnegative=True) for k in sig_keys)
    else:
        intensity = s.string("intensity", default="moderate", choices=INTENSITIES)
    scale = None
    raw_scale = s.data.get("scale", "auto")
    l_keys = ("L_u", "L_v", "L_w")
    if raw_scale != "auto":
        length = s.number("scale", dimension="length", positive=True)
        scale = (length, length, length)
    else:
        s.used.add("scale")
    if any(s.has(k) for k in l_keys):
        if "scale" in s.data and raw_scale != "auto":
            raise s.error("scale", "give 'scale' or L_u, L_v, L_w, not both")
        missing = [k for k in l_keys if not s.has(k)]
        if missing:
            raise s.error(missing[0], f"missing '{missing[0]}': give all of L_u, L_v, L_w")
        scale = tuple(s.number(k, dimension="length", positive=True) for k in l_keys)
    rotational = s.data.get("rotational", True)
    if not isinstance(rotational, bool):
        raise s.error("rotational", f"'rotational' must be true or false, got {rotational!r}")
    seed = s.data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**53:
        raise s.error("seed", f"'seed' must be an integer from 0 to 2^53, got {seed!r}")
    w20 = s.number("wind_20ft", dimension="speed", nonnegative=True)
    return Turbulence(model, intensity, sigma, scale, rotational, seed, w20)


def _gusts(raw, file: str, lines: dict, prefix: str) -> tuple[Gust, ...]:
    if raw is None:
        return ()
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list):
        raise InputError("'gust' must be an array of tables [[gust]]", file=file,
                         key=f"{prefix}gust", line=lines.get(f"{prefix}gust"))
    out = []
    for n, entry in enumerate(raw, start=1):
        s = Section(entry, f"{prefix}gust[{n}]", file=file, lines=lines)
        s.check_unknown(("axis", "amplitude", "length", "start", "frame", "shape", "end"))
        axis = s.string("axis", required=True, choices=GUST_AXES)
        frame = s.string("frame", default="body", choices=GUST_FRAMES)
        shape = s.string("shape", default="1-cos", choices=GUST_SHAPES)
        amplitude = s.number("amplitude", required=True, dimension="speed")
        length = s.number("length", required=True, dimension="length", positive=True)
        start = s.number("start", default=0.0, dimension="time", nonnegative=True)
        end = s.number("end", dimension="time")
        if end is not None:
            if shape != "ramp":
                raise s.error("end", "'end' belongs to shape = \"ramp\" (a 1-cos gust ends "
                                     "after 2 lengths)")
            if not end > start:
                raise s.error("end", f"the gust ends (end = {end:g} s) before it starts "
                                     f"(start = {start:g} s)")
        out.append(Gust(axis, amplitude, length, start, frame, shape, end))
    return tuple(out)


_GUST_HEADER = re.compile(r"^\s*\[\[\s*([A-Za-z0-9_.]+)\s*\]\]")
_ASSIGN = re.compile(r"^\s*([A-Za-z0-9_\-]+)\s*=")


def _gust_lines(text: str, lines: dict, prefix: str) -> dict:
    """``key_lines`` plus one entry per [[gust]] table: 'gust[n]' and 'gust[n].key'."""
    lines = dict(lines)
    count, inside = 0, False
    for n, line in enumerate(text.splitlines(), start=1):
        m = _GUST_HEADER.match(line)
        if m:
            inside = m.group(1) == f"{prefix}gust"
            if inside:
                count += 1
                lines[f"{prefix}gust[{count}]"] = n
            continue
        if line.lstrip().startswith("["):
            inside = False
            continue
        m = _ASSIGN.match(line)
        if inside and m:
            lines.setdefault(f"{prefix}gust[{count}].{m.group(1)}", n)
    return lines
