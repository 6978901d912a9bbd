"""Aerodynamics, propulsion and mass properties from DAVE-ML (AIAA S-119) files
(format: docs/daveml.md).

The model's standard input variables (trueAirspeed, angleOfAttack, bodyAngularRate_Roll,
elevatorDeflection, powerLeverAngle, ...) are fed from flightdyn's channels through an
input map (overridable per aircraft, with a sign: ``aileronDeflection = "-da"``), in the
units each variable declares; its outputs (aeroBodyForceCoefficient_X, ...,
thrustBodyForce_X) come back through an output map.  The model runs in the flight kernels
as a flat program (:mod:`flightdyn.daveml.kernel`), so it flies in simulate, batch and
Monte Carlo at kernel speed and is complex-step differentiable.  Each file's checkData is
verified when it is loaded: a failing shot is an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..daveml import kernel as dk
from ..daveml.model import DaveModel, read_daveml
from ..daveml.program import CheckReport, Program, run_checks
from ..daveml.units import si_factor
from ..errors import InputError, closest
from .base import AXES_CODES, BODY_COEFFICIENTS, COEFFICIENTS, AeroCoefficients, AeroModel

KIND_DAVEML = 4

# S-119 standard input name -> flightdyn channel (docs/daveml.md); a leading '-' flips sign
DEFAULT_INPUTS = {
    "trueAirspeed": "vt", "angleOfAttack": "alpha", "angleOfSideslip": "beta",
    "bodyAngularRate_Roll": "p", "bodyAngularRate_Pitch": "q", "bodyAngularRate_Yaw": "r",
    "aileronDeflection": "da", "elevatorDeflection": "de", "rudderDeflection": "dr",
    "powerLeverAngle": "throttle", "throttlePosition": "throttle", "mach": "mach",
    "airDensity": "rho", "dynamicPressure": "qbar", "altitudeMSL": "h",
    "speedOfSound": "a",
}
BODY_OUTPUTS = {"Cx": "aeroBodyForceCoefficient_X", "Cy": "aeroBodyForceCoefficient_Y",
                "Cz": "aeroBodyForceCoefficient_Z", "Cl": "aeroBodyMomentCoefficient_Roll",
                "Cm": "aeroBodyMomentCoefficient_Pitch", "Cn": "aeroBodyMomentCoefficient_Yaw"}
WIND_OUTPUTS = {"CD": "totalCoefficientOfDrag", "CY": "aeroBodyForceCoefficient_Y",
                "CL": "totalCoefficientOfLift", "Cl": "aeroBodyMomentCoefficient_Roll",
                "Cm": "aeroBodyMomentCoefficient_Pitch", "Cn": "aeroBodyMomentCoefficient_Yaw"}
THRUST_OUTPUT = "thrustBodyForce_X"
_GEOMETRY = (("S", "referenceWingArea", "m2"), ("b", "referenceWingSpan", "m"),
             ("cbar", "referenceWingChord", "m"))
_MASS = {"mass": ("totalMass", "kg"), "ixx": ("bodyMomentOfInertia_Roll", "kgm2"),
         "iyy": ("bodyMomentOfInertia_Pitch", "kgm2"), "izz": ("bodyMomentOfInertia_Yaw", "kgm2"),
         "ixz": ("bodyProductOfInertia_ZX", "kgm2")}
_ZERO_PRODUCTS = ("bodyProductOfInertia_XY", "bodyProductOfInertia_YZ")
CM_OUTPUTS = ("bodyPositionOfCmWrtMrc_X", "bodyPositionOfCmWrtMrc_Y", "bodyPositionOfCmWrtMrc_Z")


def load_checked(path: str | Path) -> tuple[DaveModel, CheckReport]:
    """Read a DAVE-ML file and verify its checkData; a failing shot is an InputError."""
    model = read_daveml(path)
    report = run_checks(model)
    for shot in report.shots:
        bad = [v for v in shot.values if not v.ok]
        if bad:
            v = bad[0]
            raise InputError(f"checkData case '{shot.name}' fails: {v.name} = {v.got:.12g} "
                             f"{v.units}, the file expects {v.expected:.12g} +- {v.tol:g}"
                             + (f" ({len(bad) - 1} more outputs fail)" if len(bad) > 1 else ""),
                             file=str(path), line=shot.line)
    return model, report


def _si(model: DaveModel, varid: str) -> float:
    """SI factor of a variable's units."""
    v = model.variable(varid)
    f = si_factor(v.units)
    if f is None:
        raise model.error(v.line, f"variable {v.name!r} is in {v.units!r}, a unit flightdyn "
                                  "does not know")
    return f


@dataclass(frozen=True, eq=False)
class ProgramBlock:
    """A DAVE-ML program bound to flightdyn's channels (the P block the kernels read)."""

    model: DaveModel
    inputs: Mapping          # S-119 name or varID -> channel expression ("de", "-da", ...)
    outputs: tuple           # six variable names or None, in the block's output order
    force_axes: str = "body"
    moment_axes: str = "body"
    cm_wrt_mrc: tuple = (0.0, 0.0, 0.0)     # m, body axes; nonzero moves the moments
    where: str = ""                           # the map's table, for messages

    def __post_init__(self):
        object.__setattr__(self, "_packed", self._pack())

    def _pack(self) -> np.ndarray:
        m = self.model
        names = [o for o in self.outputs if o is not None]
        program = Program(m, names)
        triples, air = [], False
        for v in m.inputs:
            if v.varid not in program.reg:
                continue
            expr = self.inputs.get(v.name, self.inputs.get(v.varid))
            if expr is None:
                if v.initial is not None:
                    continue                 # held at its initialValue
                raise m.error(v.line, f"input {v.name!r} ({v.units}) is not fed by any "
                                      f"flightdyn channel: map it in {self.where} "
                                      f"(channels: {', '.join(dk.CHANNELS)}) or give it an "
                                      "initialValue")
            sign, chan = (-1.0, expr[1:]) if expr.startswith("-") else (1.0, expr)
            if chan not in dk.CHANNELS:
                raise InputError(f"{self.where}: input {v.name!r} = {expr!r}: unknown channel "
                                 f"{chan!r}{closest(chan, dk.CHANNELS)} (channels: "
                                 f"{', '.join(dk.CHANNELS)})")
            air = air or chan in ("h", "a")
            triples += [program.reg[v.varid], dk.CHANNELS.index(chan),
                        sign / _si(m, v.varid)]
        k = np.zeros(dk.B_HEADER)
        k[dk.B_FORCE] = AXES_CODES[self.force_axes]
        k[dk.B_MOMENT] = AXES_CODES[self.moment_axes]
        k[dk.B_NIN] = len(triples) // 3
        k[dk.B_IN] = dk.B_HEADER
        k[dk.B_PROGRAM] = dk.B_HEADER + len(triples)
        k[dk.B_AIR] = float(air)
        for i, name in enumerate(self.outputs):
            k[dk.B_OUT + i] = -1.0 if name is None else program.reg[m.variable(name).varid]
            k[dk.B_SCALE + i] = 1.0 if name is None else _si(m, name)
        if any(x != 0.0 for x in self.cm_wrt_mrc):
            k[dk.B_TRANSFER] = 1.0
            k[dk.B_CM:dk.B_CM + 3] = self.cm_wrt_mrc
        k[dk.B_REGS] = dk.B_HEADER + len(triples) + len(program.packed)
        regs = np.concatenate([np.nan_to_num(np.array(program.init), nan=0.0),
                               np.zeros(dk.N_CHANNEL_REGS)])     # then the channel area
        return np.concatenate([k, np.array(triples, dtype=float), program.packed, regs])

    def kernel_params(self) -> np.ndarray:
        return self._packed.copy()


@dataclass(frozen=True, eq=False)
class DavemlAero(AeroModel):
    """Aerodynamic coefficients from a DAVE-ML model (one flat program in the kernels).

    ``block`` binds the model to flightdyn's channels; ``checks`` holds the check-data
    reports of the files it was built from (the aero file, and the mass file when the
    moment reference came from it)."""

    block: ProgramBlock = None
    checks: tuple = ()
    kernel_kind = KIND_DAVEML

    @property
    def force_axes(self) -> str:
        return self.block.force_axes

    @property
    def moment_axes(self) -> str:
        return self.block.moment_axes

    def kernel_params(self) -> np.ndarray:
        return self.block.kernel_params()

    def with_cg_shift(self, d) -> "DavemlAero":
        """The model with the CG moved by d (m, body axes, x forward): the moments are
        taken about the new CG (a campaign's ``cg.*`` dispersions)."""
        b = self.block
        if b.force_axes != "body":
            raise ValueError(f"{self.describe()}: moving the CG needs body-axis forces")
        cm = tuple(c + float(x) for c, x in zip(b.cm_wrt_mrc, d))
        block = ProgramBlock(b.model, b.inputs, b.outputs, b.force_axes, b.moment_axes, cm,
                             b.where)
        return DavemlAero(block=block, checks=self.checks)

    def evaluate(self, *, alpha, beta, vt, p, q, r, controls, rho, mach, b, cbar):
        c, ca, cb = dk.daveml_coefficients(self.block._packed, 0, alpha, beta, vt, p, q, r,
                                           controls[0], controls[1], controls[2], b, cbar,
                                           rho, mach)
        return AeroCoefficients(np.array(c), np.array(ca), np.array(cb))

    def describe(self) -> str:
        m = self.block.model
        return (f"DAVE-ML {Path(m.path).name} ({m.name}{', ' + m.version if m.version else ''}"
                f"; {len(m.variables)} variables, {len(m.functions)} tables, "
                f"{sum(len(r.shots) for r in self.checks)} check cases passed)")


@dataclass(frozen=True, eq=False)
class DavemlPropulsion:
    """Thrust along +x body from a DAVE-ML propulsion model (its thrustBodyForce_X)."""

    block: ProgramBlock
    checks: tuple = ()

    def kernel_params(self) -> np.ndarray:
        return self.block.kernel_params()

    def thrust(self, *, rho: float, vt: float, throttle: float) -> float:
        return float(dk.daveml_thrust(self.block._packed, 0, rho, vt, throttle))


# ---------------------------------------------------------------------------------------
# Aircraft-file tables

def _file(sec, key, required=True) -> Path | None:
    name = sec.string(key, required=required)
    if name is None:
        return None
    path = Path(sec.file).parent / name
    if not path.exists():
        raise sec.error(key, f"DAVE-ML file not found: {path}")
    return path


def _map(sec, key, defaults: Mapping) -> dict:
    out = dict(defaults)
    sub = sec.sub(key)
    if sub is not None:
        for k in sub.data:
            out[k] = sub.string(k)
    return out


def _inputs_values(sec, model: DaveModel) -> dict:
    """[... .inputs]: fixed values of a file's inputs (in the variable's own units)."""
    sub = sec.sub("inputs")
    values = {}
    if sub is not None:
        for k in sub.data:
            v = model.variable(k)
            if v is None or not v.is_input:
                names = [x.name for x in model.inputs]
                raise sub.error(k, f"{k!r} is not an input of {Path(model.path).name} "
                                   f"(inputs: {', '.join(names)}){closest(k, names)}")
            values[k] = sub.number(k)
    return values


def mass_outputs(sec) -> tuple[dict, tuple, CheckReport]:
    """Evaluate the [mass] daveml file: (name -> SI value, CM wrt MRC in m, report)."""
    path = _file(sec, "daveml")
    model, report = load_checked(path)
    values = _inputs_values(sec, model)
    wanted = [n for n, _ in _MASS.values()] + list(_ZERO_PRODUCTS) + list(CM_OUTPUTS)
    present = [n for n in wanted if model.variable(n) is not None]
    got = Program(model, present).evaluate(values)

    def si(name, default=None):
        v = model.variable(name)
        if v is None:
            if default is None:
                raise InputError(f"the mass file has no {name!r} output (S-119 name)",
                                 file=str(path))
            return default
        return float(np.real(got[v.varid])) * _si(model, name)

    out = {k: si(n, 0.0 if k == "ixz" else None) for k, (n, _) in _MASS.items()}
    for name in _ZERO_PRODUCTS:
        if si(name, 0.0) != 0.0:
            raise InputError(f"{name} = {si(name, 0.0):.6g} kg m^2: flightdyn's equations "
                             "assume a symmetric aircraft (Ixy = Iyz = 0)", file=str(path))
    cm = tuple(si(n, 0.0) for n in CM_OUTPUTS)
    return out, cm, report


def load_daveml_mass(sec):
    """``[mass] daveml = "FILE"`` (+ ``[mass.inputs]``): mass properties from DAVE-ML."""
    from ..aircraft.model import MassProperties
    sec.check_unknown(("daveml", "inputs"))
    v, _, _ = mass_outputs(sec)
    return MassProperties(v["mass"], v["ixx"], v["iyy"], v["izz"], v["ixz"])


def load_daveml_propulsion(sec):
    """``[propulsion] daveml = "FILE"`` (+ ``[propulsion.inputs]`` maps, ``h_eng``)."""
    from ..aircraft.model import Propulsion
    sec.check_unknown(("daveml", "inputs", "output", "h_eng"))
    path = _file(sec, "daveml")
    model, report = load_checked(path)
    out = sec.string("output", default=THRUST_OUTPUT)
    if model.variable(out) is None:
        raise sec.error("output", f"{Path(path).name} has no output {out!r}")
    block = ProgramBlock(model, _map(sec, "inputs", DEFAULT_INPUTS),
                         (out, None, None, None, None, None), where=f"[{sec.name}.inputs]")
    return Propulsion(h_eng=sec.number("h_eng", default=0.0, dimension="angular_momentum"),
                      model=DavemlPropulsion(block, (report,)))


AERO_SETTINGS = ("model", "file", "force_axes", "inputs", "outputs", "cm_wrt_mrc", "source")


def load_daveml_aero(sec, context) -> DavemlAero:
    """``[aero] model = "daveml"`` (format: docs/daveml.md)."""
    sec.check_unknown(AERO_SETTINGS)
    path = _file(sec, "file")
    model, report = load_checked(path)
    reports = [report]
    has = lambda name: model.variable(name) is not None      # noqa: E731
    auto = "body" if has(BODY_OUTPUTS["Cx"]) or not has(WIND_OUTPUTS["CL"]) else "wind"
    force_axes = sec.string("force_axes", default=auto, choices=("body", "wind"))
    defaults = BODY_OUTPUTS if force_axes == "body" else WIND_OUTPUTS
    names = BODY_COEFFICIENTS if force_axes == "body" else COEFFICIENTS
    omap = {k: v for k, v in defaults.items() if has(v)}
    sub = sec.sub("outputs")
    if sub is not None:
        sub.check_unknown(names)
        for k in sub.data:
            name = sub.string(k)
            if not has(name):
                outs = [v.name for v in model.outputs]
                raise sub.error(k, f"{Path(path).name} has no variable {name!r}"
                                   f"{closest(name, outs)} (outputs: {', '.join(outs)})")
            omap[k] = name
    if not omap:
        raise sec.error("file", f"{Path(path).name} has none of the S-119 coefficient "
                                f"outputs ({', '.join(defaults.values())}); map them in "
                                "[aero.outputs]")
    cm = (0.0, 0.0, 0.0)
    if sec.has("cm_wrt_mrc"):
        value = sec.data["cm_wrt_mrc"]
        sec.used.add("cm_wrt_mrc")
        if not isinstance(value, list) or len(value) != 3:
            raise sec.error("cm_wrt_mrc", "'cm_wrt_mrc' must be [x, y, z] (the CM relative to "
                                          "the moment reference centre, body axes)")
        cm = tuple(sec.convert("cm_wrt_mrc", x, "length") for x in value)
    else:
        head = context.get("head")
        mass = head.section("mass") if head is not None else None
        if mass is not None and mass.has("daveml"):
            _, cm, mass_report = mass_outputs(mass)
            reports.append(mass_report)
    if any(x != 0.0 for x in cm) and force_axes != "body":
        raise sec.error("force_axes", "moving the moments to the CM (cm_wrt_mrc) needs "
                                      "body-axis force coefficients")
    _check_geometry(sec, model, context["geometry"])
    block = ProgramBlock(model, _map(sec, "inputs", DEFAULT_INPUTS),
                         tuple(omap.get(n) for n in names), force_axes, "body", cm,
                         where=f"[{sec.name}.inputs]")
    return DavemlAero(block=block, checks=tuple(r for r in reports if r.shots))


def _check_geometry(sec, model, geometry):
    """The file's reference geometry, where it states one, must be the aircraft's."""
    present = [(k, n) for k, n, _ in _GEOMETRY if model.variable(n) is not None]
    if not present:
        return
    got = Program(model, [n for _, n in present]).evaluate()
    for key, name in present:
        value = float(np.real(got[model.variable(name).varid])) * _si(model, name)
        ours = getattr(geometry, key.lower() if key == "S" else key)
        if not math.isclose(value, ours, rel_tol=1e-6):
            raise sec.error("file", f"{Path(model.path).name} gives {name} = {value:.6g} (SI) "
                                    f"but [geometry] {key} = {ours:.6g}: the coefficients are "
                                    "referred to the file's geometry")
