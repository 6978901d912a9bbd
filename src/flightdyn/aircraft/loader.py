"""TOML aircraft files -> :class:`~flightdyn.aircraft.Aircraft` (format: docs/aircraft-format.md).

Units are converted once, here; everything after this is SI, body axes, and the source
document's control sign conventions.  Aerodynamic models register a loader for their
``[aero] model`` name with :func:`register_aero_loader`, so new models plug in without
touching this module.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from .model import (Aircraft, ControlLimits, DataCondition, Geometry, MassProperties,
                    Propulsion, Sensors)
from .schema import Section, key_lines

TOP_LEVEL = ("aircraft", "mass", "geometry", "propulsion", "sensors", "controls", "aero",
             "linear_model")

_AERO_LOADERS: dict[str, Callable] = {}
_TABLE_READERS: dict[str, Callable] = {}
_MODEL_FILE_READERS: dict[str, Callable] = {}
_INCREMENTS_READER: list[Callable] = []


def register_aero_loader(name: str, loader: Callable) -> None:
    """``loader(section: Section, context: dict) -> AeroModel`` for ``[aero] model = name``.
    ``context`` holds 'path' (the file's Path), 'mass', 'geometry', 'units' and 'head'
    (the :class:`FileHead`, for models that read other tables of the file)."""
    _AERO_LOADERS[name] = loader


def register_table_reader(name: str, reader: Callable) -> None:
    """``reader(head: FileHead, section: Section)`` checks and reads the top-level table
    ``[name]`` that a layer above this one owns (``[linear_model]``: :mod:`flightdyn.linear`);
    :func:`load_aircraft` runs it on files that hold the table, so ``validate`` covers it."""
    _TABLE_READERS[name] = reader


def register_model_file_reader(table: str, reader: Callable) -> None:
    """``reader(section: Section)`` builds [mass] (MassProperties) or [propulsion]
    (Propulsion) when the table names a model file (``daveml = "FILE"``)."""
    _MODEL_FILE_READERS[table] = reader


def register_increments_reader(reader: Callable) -> None:
    """``reader(section, context, aero) -> AeroModel`` reads ``[aero.increments]``
    (coefficient increments added to the model ``aero``; :mod:`flightdyn.aero.increments`)."""
    _INCREMENTS_READER[:] = [reader]


def _from_model_file(s: Section | None, table: str):
    if s is not None and s.has("daveml") and table in _MODEL_FILE_READERS:
        return _MODEL_FILE_READERS[table](s)
    return None


def read_toml(path: str | Path, *, what: str = "file") -> tuple[dict, str]:
    """(parsed TOML, its text); ``what`` names the kind of file in the messages."""
    from ..userfiles import read_user_text
    text = read_user_text(path, what=what)
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"malformed TOML: {exc}", file=str(path),
                         line=getattr(exc, "lineno", None)) from None
    except RecursionError:
        raise InputError("malformed TOML: values nested too deeply", file=str(path)) from None


class FileHead:
    """A flightdyn TOML file with its top-level table names checked and its [aircraft] table
    read (name, source, unit system); :meth:`section` hands out the other tables."""

    def __init__(self, path: str | Path):
        self.path = path = Path(path)
        self.data, text = read_toml(path)
        self.lines = key_lines(text)
        root = Section(self.data, "", file=str(path), lines=self.lines)
        for key in self.data:
            if key not in TOP_LEVEL:
                raise root.error(key, f"unknown table [{key}]{_hint(key)}")
        head = _section(self.data, "aircraft", path, self.lines, required=True)
        head.check_unknown(("name", "source", "units", "notes", "condition"))
        self.units = head.string("units", default="SI", choices=("SI", "US"))
        self.name = head.string("name", required=True)
        self.source = head.string("source", default="")
        head.string("notes")
        head.units = self.units
        self.condition = _data_condition(head.sub("condition"))

    def section(self, key: str, required: bool = False) -> Section | None:
        s = _section(self.data, key, self.path, self.lines, required=required)
        if s is not None:
            s.units = self.units
        return s

    def mass(self) -> MassProperties:
        return _mass(self.section("mass", True))

    def sensors(self) -> Sensors:
        return _sensors(self.section("sensors"))


def load_aircraft(path: str | Path) -> Aircraft:
    """Read, convert and check an aircraft file, or the bundled aircraft of that name
    (``load_aircraft("navion")``, as on the command line); raises InputError on any problem."""
    import flightdyn.aero  # noqa: F401  (registers the aerodynamic model loaders)
    from ..bundled import resolve_aircraft

    f = FileHead(resolve_aircraft(path))
    path, sec, units = f.path, f.section, f.units
    if "linear_model" in f.data and "geometry" not in f.data and "aero" not in f.data:
        raise InputError("this file holds a [linear_model] but no [geometry] and [aero]: it "
                         "is a linear model, not an aircraft for the nonlinear equations; read "
                         "it with flightdyn.load_linear_model (CLI: flightdyn modes / "
                         "linearize FILE)", file=str(path))
    mass = f.mass()
    aero_sec = sec("aero", True)
    model = aero_sec.string("model", required=True, choices=tuple(_AERO_LOADERS))
    # a body without aerodynamics needs no reference geometry (unit values, never used)
    geometry = (Geometry(1.0, 1.0, 1.0) if model == "none" and "geometry" not in f.data
                else _geometry(sec("geometry", True)))
    propulsion = _propulsion(sec("propulsion"), f.condition)
    sensors = f.sensors()
    limits = _limits(sec("controls"), propulsion)
    context = {"path": path, "mass": mass, "geometry": geometry, "units": units, "head": f}
    increments_sec = aero_sec.sub("increments") if aero_sec.has("increments") else None
    if increments_sec is not None:                 # the model's loader sees the rest
        aero_sec = Section({k: v for k, v in aero_sec.data.items() if k != "increments"},
                           aero_sec.name, file=aero_sec.file, lines=aero_sec.lines,
                           units=aero_sec.units)
    aero = _AERO_LOADERS[model](aero_sec, context)
    increments = (_INCREMENTS_READER[0](increments_sec, context, aero)
                  if increments_sec is not None else None)
    for key, reader in _TABLE_READERS.items():
        if key in f.data:
            reader(f, sec(key))
    return Aircraft(name=f.name, source=f.source, mass=mass, geometry=geometry, aero=aero,
                    propulsion=propulsion, sensors=sensors, limits=limits, path=str(path),
                    condition=f.condition, aero_increments=increments)


def validate_file(path: str | Path) -> Aircraft:
    """Run every check of :func:`load_aircraft` (the CLI's ``validate``)."""
    return load_aircraft(path)


def _hint(key):
    from ..errors import closest
    return closest(key, TOP_LEVEL)


def _section(data, key, path, lines, required=False):
    if key not in data:
        if required:
            raise InputError(f"missing required table [{key}]", file=str(path))
        return None
    return Section(data[key], key, file=str(path), lines=lines)


def _data_condition(s: Section | None) -> DataCondition | None:
    """``[aircraft.condition]``: the flight condition the data were taken at."""
    if s is None:
        return None
    s.check_unknown(("speed", "altitude", "weight"))
    weight = s.number("weight", dimension="force", positive=True)
    return DataCondition(speed=s.number("speed", required=True, dimension="speed",
                                        positive=True),
                         altitude=s.number("altitude", default=0.0, dimension="length"),
                         weight=weight)


def _mass(s: Section) -> MassProperties:
    from_file = _from_model_file(s, "mass")
    if from_file is not None:
        return from_file
    s.check_unknown(("mass", "weight", "Ixx", "Iyy", "Izz", "Ixz", "axes", "alpha_ref"))
    if s.has("mass") == s.has("weight"):
        raise s.error(None, "give exactly one of 'mass' and 'weight' in [mass]")
    if s.has("mass"):
        m = s.number("mass", dimension="mass", positive=True)
    else:
        from ..atmosphere import G0
        m = s.number("weight", dimension="force", positive=True) / G0
    ixx = s.number("Ixx", required=True, dimension="inertia", positive=True)
    iyy = s.number("Iyy", required=True, dimension="inertia", positive=True)
    izz = s.number("Izz", required=True, dimension="inertia", positive=True)
    ixz = s.number("Ixz", default=0.0, dimension="inertia")
    axes = s.string("axes", default="body", choices=("body", "stability"))
    if ixx * izz <= ixz * ixz:
        raise s.error("Ixz", f"inertia matrix is not positive definite: Ixx*Izz = "
                             f"{ixx * izz:.6g} <= Ixz^2 = {ixz * ixz:.6g}")
    inertia = np.array([[ixx, 0.0, -ixz], [0.0, iyy, 0.0], [-ixz, 0.0, izz]])
    if axes == "stability":
        a = s.number("alpha_ref", required=True, dimension="angle")
        # columns: stability axes expressed in body axes (rotation about y by alpha_ref)
        rot = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0],
                        [math.sin(a), 0.0, math.cos(a)]])
        inertia = rot @ inertia @ rot.T
        ixx, iyy, izz, ixz = inertia[0, 0], inertia[1, 1], inertia[2, 2], -inertia[0, 2]
    elif s.has("alpha_ref"):
        raise s.error("alpha_ref", "'alpha_ref' only applies with axes = \"stability\"")
    principal = np.linalg.eigvalsh(inertia)
    for i, (a_, b_, c_) in enumerate(((0, 1, 2), (1, 2, 0), (2, 0, 1))):
        if principal[a_] + principal[b_] < principal[c_] * (1.0 - 1e-12):
            raise s.error(None, "inertias violate the triangle inequality (each principal "
                                f"moment must not exceed the sum of the other two): "
                                f"principal moments {principal[0]:.6g}, {principal[1]:.6g}, "
                                f"{principal[2]:.6g} kg m^2")
    return MassProperties(m, float(ixx), float(iyy), float(izz), float(ixz))


def _geometry(s: Section) -> Geometry:
    s.check_unknown(("S", "b", "cbar"))
    return Geometry(s.number("S", required=True, dimension="area", positive=True),
                    s.number("b", required=True, dimension="length", positive=True),
                    s.number("cbar", required=True, dimension="length", positive=True))


def _propulsion(s: Section | None, condition: DataCondition | None = None) -> Propulsion:
    if s is None:
        return Propulsion()
    from_file = _from_model_file(s, "propulsion")
    if from_file is not None:
        return from_file
    s.check_unknown(("max_thrust", "density_exponent", "speed_exponent", "reference_speed",
                     "h_eng", "CTx_u", "CTx_1", "CD_1"))
    exponent = s.number("speed_exponent", default=0.0)
    vref = s.number("reference_speed", default=0.0, dimension="speed", nonnegative=True)
    if s.has("CTx_u"):
        exponent, vref = _thrust_speed_exponent(s, exponent, vref, condition)
    p = Propulsion(max_thrust=s.number("max_thrust", default=0.0, dimension="force",
                                       nonnegative=True),
                   density_exponent=s.number("density_exponent", default=0.0),
                   speed_exponent=exponent, reference_speed=vref,
                   h_eng=s.number("h_eng", default=0.0, dimension="angular_momentum"))
    if p.speed_exponent != 0.0 and p.reference_speed <= 0.0:
        raise s.error("reference_speed", "'reference_speed' (> 0) is required when "
                                         "'speed_exponent' is not zero")
    return p


def _thrust_speed_exponent(s: Section, exponent, vref, condition):
    """Roskam's thrust speed derivative CTx_u = d CTx / d(u/U1) and the trim thrust
    coefficient CTx_1 (= CD_1 in level flight) as the exponent of T ~ Vt^n: CTx = T/(qbar S)
    ~ Vt^(n - 2), so CTx_u = (n - 2) CTx_1 and n = 2 + CTx_u / CTx_1 (docs/aircraft-format.md)."""
    if s.has("speed_exponent"):
        raise s.error("CTx_u", "give 'CTx_u' (with 'CTx_1' or 'CD_1') or 'speed_exponent', "
                               "not both")
    if s.has("CTx_1") == s.has("CD_1"):
        raise s.error("CTx_u", "'CTx_u' needs exactly one of 'CTx_1' (the trim thrust "
                               "coefficient) and 'CD_1' (the trim drag coefficient, equal to "
                               "it in level flight)")
    key = "CTx_1" if s.has("CTx_1") else "CD_1"
    ctx1 = s.number(key, positive=True)
    if vref == 0.0:
        if condition is None:
            raise s.error("reference_speed", "'CTx_u' needs 'reference_speed' (the speed "
                                             "where thrust = max_thrust dT) or an "
                                             "[aircraft.condition] speed")
        vref = condition.speed
    return 2.0 + s.number("CTx_u") / ctx1, vref


def _sensors(s: Section | None) -> Sensors:
    if s is None:
        return Sensors()
    keys = ("x_a", "y_a", "z_a", "x_nb", "y_nb", "z_nb")
    s.check_unknown(keys)
    v = [s.number(k, default=0.0, dimension="length") for k in keys]
    return Sensors(tuple(v[:3]), tuple(v[3:]))


def _limits(s: Section | None, propulsion: Propulsion) -> ControlLimits:
    base = ControlLimits()
    if s is None:
        return base
    s.check_unknown(("da", "de", "dr", "dT"))
    lower, upper = list(base.lower), list(base.upper)
    for i, key in enumerate(("da", "de", "dr")):
        lo_hi = s.pair(key, dimension="angle")
        if lo_hi:
            lower[i], upper[i] = lo_hi
    dt = s.pair("dT")
    if dt:
        if dt[0] < 0.0 or dt[1] > 1.0:
            raise s.error("dT", f"throttle limits must lie within [0, 1], got {list(dt)}")
        lower[3], upper[3] = dt
    return ControlLimits(tuple(lower), tuple(upper))
