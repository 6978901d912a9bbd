"""A flight control system in a campaign: its dispersible parameters, each sample's packed
parameters, its noise seed, and the per-sample linear metrics (closed-loop modes and loop
margins) that criteria can judge (docs/montecarlo.md, "Flight control").

Every sample flies the campaign's one packed program (:mod:`flightdyn.fcs.program`): a
dispersion changes the program's parameters ``F``, never its layout, so all samples of a
chunk go through the closed-loop batch kernel together.  Dispersed delays get a buffer long
enough for the longest draw, and a dispersed noise or bias a noise stage, in the nominal
program too (a delay of 0 and a noise of 0 pass the signal through exactly).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from ..dynamics.state import OUTPUT_NAMES, OUTPUT_UNITS
from ..errors import FlightdynError, InputError
from .dispersions import U_MAX
from .parameters import Parameter

PREFIX = "fcs."
_DIMENSION_OF_UNIT = {"m/s": "speed", "rad/s": "rate", "rad": "angle", "m": "length"}
# block parameter -> (dimension of its unit strings, SI unit)
_BLOCK_FIELDS = {"gain": ("", "1"), "kp": ("", "1"), "ki": ("", "1/s"), "kd": ("", "s"),
                 "tau": ("time", "s"), "tracking_time": ("time", "s"), "zero": ("rate", "rad/s"),
                 "pole": ("rate", "rad/s"), "wn": ("rate", "rad/s"), "zeta_zero": ("", "1"),
                 "zeta_pole": ("", "1"), "rate": ("rate", "rad/s"), "threshold": ("", "1")}
POSITIVE = ("lag", "bandwidth", "wn", "rate_limit", "tau", "tracking_time", "rate", "zero",
            "pole", "quantization")
NONNEGATIVE = ("delay", "noise", "zeta", "zeta_zero", "zeta_pole")

MODE_METRICS = ("short_period_wn", "short_period_zeta", "dutch_roll_wn", "dutch_roll_zeta")
MARGIN_METRICS = ("gain_margin_db", "phase_margin_deg", "delay_margin", "disk_margin")
LINEAR_GROUPS = ("modes", "margins")
_LINEAR_UNITS = {"wn": ("rate", "rad/s"), "zeta": ("", "1"), "gain_margin_db": ("", "dB"),
                 "phase_margin_deg": ("", "deg"), "delay_margin": ("time", "s"),
                 "disk_margin": ("", "1")}


def fcs_parameters(fcs) -> dict[str, Parameter]:
    """Every dispersible parameter of ``fcs``: ``fcs.<sensor>.lag`` (when it has a lag),
    ``.delay``, ``.noise``, ``.bias``, ``.quantization`` (when quantized);
    ``fcs.act_<surface>.bandwidth`` or ``.wn`` and ``.zeta``, ``.rate_limit`` (when
    limited), ``.limits[0]`` and ``.limits[1]`` (when the file gives its limits);
    ``fcs.<block>.<parameter>`` for each number of a block (gain, tau, zero, pole, kp, ki,
    kd, ..., defaults included) and each element of its coefficient lists, pairs and
    matrices (``num[0]``, ``den[1]``, ``A[0,1]``, ``limits[0]``, ``band[1]``,
    ``values[2]``)."""
    from ..fcs.blocks import block_parameters
    out = {}

    def add(name, dim, unit):
        out[PREFIX + name] = Parameter(PREFIX + name, dim, unit)

    for s in fcs.sensors:
        unit = OUTPUT_UNITS[OUTPUT_NAMES.index(s.channel)]
        dim = _DIMENSION_OF_UNIT.get(unit, "")
        if s.lag > 0:
            add(f"{s.name}.lag", "time", "s")
        add(f"{s.name}.delay", "time", "s")
        add(f"{s.name}.noise", dim, unit)
        add(f"{s.name}.bias", dim, unit)
        if s.quantization > 0:
            add(f"{s.name}.quantization", dim, unit)
    for a in fcs.actuators:
        rate = ("", "1/s") if a.surface == "dT" else ("rate", "rad/s")
        position = ("", "1") if a.surface == "dT" else ("angle", "rad")
        if a.order == 1:
            add(f"{a.name}.bandwidth", "rate", "rad/s")
        elif a.order == 2:
            add(f"{a.name}.wn", "rate", "rad/s")
            add(f"{a.name}.zeta", "", "1")
        if math.isfinite(a.rate_limit):
            add(f"{a.name}.rate_limit", *rate)
        if a.limits is not None:
            add(f"{a.name}.limits[0]", *position)
            add(f"{a.name}.limits[1]", *position)
    for b in fcs.blocks:
        for key in block_parameters(b):
            add(f"{b.name}.{key}", *_BLOCK_FIELDS.get(key, ("", "")))
    return out


def not_dispersible(fcs, name: str) -> str:
    """Why ``name`` (fcs.ELEMENT.FIELD) is no dispersible parameter of ``fcs`` (for the
    message at load)."""
    from ..errors import closest
    element, _, field = name[len(PREFIX):].partition(".")
    sensors = {s.name: s for s in fcs.sensors}
    actuators = {a.name: a for a in fcs.actuators}
    blocks = {b.name: b for b in fcs.blocks}
    commands = {c.name for c in fcs.commands}
    known = list(sensors) + list(actuators) + list(blocks)
    if element in commands:
        return f"'{element}' is a command: it has no parameters (drive it with [run] inputs)"
    if element not in known:
        return f"the FCS has no sensor, block or actuator '{element}'{closest(element, known)}"
    if field == "sample_rate":
        return (f"'{name}': sample rates cannot be dispersed (the sample period must stay a "
                "whole number of time steps, and it sets the program's discrete layout)")
    if field in ("name", "channel", "surface", "command", "type", "input", "inputs",
                 "condition", "method", "schedule"):
        return f"'{name}' is not a number"
    if element in sensors and field in ("lag", "quantization"):
        return (f"sensor '{element}' has no {field}: dispersing one would add a stage (give "
                f"it a nonzero {field} in the FCS file)")
    if element in actuators:
        a = actuators[element]
        if field == "rate_limit":
            return (f"actuator '{element}' has no rate limit (give rate_limit in the FCS file "
                    "to disperse it)")
        if field.startswith("limits"):
            return (f"actuator '{element}' has no limits of its own (it uses the aircraft's "
                    "control limits): give limits = [lower, upper] in the FCS file to "
                    "disperse them, as limits[0] and limits[1]" if a.limits is None else
                    f"'{name}': the limits are limits[0] (lower) and limits[1] (upper)")
        if field in ("bandwidth", "wn", "zeta"):
            return (f"actuator '{element}' is of order {a.order}: its dynamics are "
                    + {0: "ideal (no parameters)", 1: "bandwidth",
                       2: "wn and zeta"}[a.order])
    if element in blocks:
        from ..fcs.blocks import block_parameters
        b = blocks[element]
        if b.params.get("schedule") is not None and field.startswith(("values", "breakpoints")):
            return (f"the schedule of gain block '{element}' is dispersed through "
                    f"'{element}.gain', which multiplies every scheduled value")
        own = list(block_parameters(b))
        return (f"block '{element}' ({b.type}) has no number '{field}'{closest(field, own)}; "
                f"its numbers are {', '.join(own) if own else 'none'}")
    return f"'{name}' is not a dispersible FCS parameter"


def nominal_fcs_value(fcs, name: str) -> float:
    from ..fcs.blocks import block_parameters
    from ..fcs.model import indexed
    element, _, field = name[len(PREFIX):].partition(".")
    for item in fcs.sensors + fcs.actuators:
        if item.name == element:
            base, index = indexed(field)
            value = getattr(item, base)
            return float(value[index[0]] if index else value)
    return block_parameters(fcs.block(element))[field]


def layout(fcs, dispersions) -> dict:
    """The build options (:func:`flightdyn.fcs.program.build`) that hold every sample of
    ``dispersions``: room for the longest delay a draw can give, noise stages for the
    dispersed noise and bias."""
    room, noisy = {}, []
    for d in dispersions:
        if not d.name.startswith(PREFIX):
            continue
        element, _, field = d.name[len(PREFIX):].partition(".")
        if field == "delay":
            nominal = nominal_fcs_value(fcs, d.name)
            extremes = d.values(nominal, d.distribution.from_uniform(np.array([2.0 ** -54,
                                                                               U_MAX])))
            room[element] = max(nominal, float(np.max(extremes)))
        elif field in ("noise", "bias"):
            noisy.append(element)
    return {"delay_room": room, "noisy": tuple(dict.fromkeys(noisy))}


def value_problem(name: str, value: float) -> str:
    """Why a sample's value of FCS parameter ``name`` cannot fly ('' when it can)."""
    field = name.rpartition(".")[2]
    if not math.isfinite(value):
        return f"{name} = {value:.6g} is not finite"
    if field in POSITIVE and not value > 0.0:
        return f"{name} = {value:.6g} is not positive"
    if field in NONNEGATIVE and not value >= 0.0:
        return f"{name} = {value:.6g} is negative"
    return ""


def sample_program(program, fcs, aircraft, dt, values: dict, options: dict):
    """The packed program of one sample (``values``: FCS parameter name -> value), with the
    campaign program's layout; raises FlightdynError when the values cannot fly."""
    from ..fcs.program import build
    for name, v in values.items():
        problem = value_problem(name, v)
        if problem:
            raise FlightdynError(problem)
    changed = fcs.with_values({n[len(PREFIX):]: v for n, v in values.items()})
    own = build(changed, aircraft, dt, **options)
    if (own.prog.shape != program.prog.shape or np.any(own.prog != program.prog)
            or own.n_mem != program.n_mem or own.F.shape != program.F.shape):
        raise FlightdynError("the dispersed FCS does not keep the nominal program's layout")
    return own


def noise_seed(campaign_seed: int, index: int) -> int:
    """The FCS sensor-noise seed of sample ``index`` (below 2^53): a function of the
    campaign seed and the sample only."""
    text = f"flightdyn fcs noise {campaign_seed} {index}".encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 11


def program_hash(program) -> str:
    digest = hashlib.sha256(program.prog.tobytes())
    digest.update(program.args.tobytes())
    digest.update(np.asarray(program.F, float).tobytes())
    digest.update(repr(program.signals).encode())
    return digest.hexdigest()[:16]


# ---------------------------------------------------------------------------------------
# Linear metrics

def linear_metric_names(program, groups, sensors: bool) -> tuple[str, ...]:
    """The linear metric columns: closed-loop short-period and Dutch-roll frequency and
    damping (``modes``); per break B ``gain_margin_db_B``, ``phase_margin_deg_B``,
    ``delay_margin_B``, ``disk_margin_B`` and, without a suffix, the smallest over the
    breaks (``margins``)."""
    names = list(MODE_METRICS) if "modes" in groups else []
    if "margins" in groups:
        names += list(MARGIN_METRICS)
        for b in breaks(program, sensors):
            names += [f"{m}_{b}" for m in MARGIN_METRICS]
    return tuple(names)


def breaks(program, sensors: bool) -> tuple[str, ...]:
    from ..dynamics.state import CONTROL_NAMES
    from ..dynamics import fcs_kernel as K
    out = [CONTROL_NAMES[op.surface] for op in program.ops if op.code == K.OP_ACT]
    if sensors:
        out += [s.name for s in program.fcs.sensors]
    return tuple(out)


def linear_unit(name: str) -> tuple[str, str]:
    """(dimension of its unit strings, unit) of a linear metric."""
    for key in ("gain_margin_db", "phase_margin_deg", "delay_margin", "disk_margin"):
        if name.startswith(key):
            return _LINEAR_UNITS[key]
    return _LINEAR_UNITS[name.rpartition("_")[2]]


def linear_metrics(tp, program, dt: float, groups, sensors: bool) -> dict[str, float]:
    """The linear metrics of one sample at its trim ``tp`` with its packed ``program``
    (:mod:`flightdyn.fcs.linear`: the exact closed loop, its named modes, the margins of
    each broken loop)."""
    with np.errstate(all="ignore"):       # Pade polynomials of short delays overflow harmlessly
        return _linear_metrics(tp, program, dt, groups, sensors)


def _linear_metrics(tp, program, dt, groups, sensors):
    from ..fcs.linear import closed_loop, closed_loop_modes, margins
    cl = closed_loop(tp, program, dt=dt)
    out = {}
    if "modes" in groups:
        found = {m.name: m for m in closed_loop_modes(cl)}
        for mode in ("short_period", "dutch_roll"):
            m = found.get(mode)
            out[f"{mode}_wn"] = float(m.wn) if m is not None else math.nan
            out[f"{mode}_zeta"] = float(m.zeta) if m is not None else math.nan
    if "margins" in groups:
        loops = margins(cl, sensors=sensors)
        for key in MARGIN_METRICS:
            values = [float(getattr(m, key)) for m in loops]
            for m, v in zip(loops, values):
                out[f"{key}_{m.break_}"] = v
            out[key] = min(values) if values else math.nan
    return out


def check_linear(tp, program, dt, groups, sensors, where: str) -> None:
    """The nominal sample's linear metrics, computed once: an FCS they do not apply to
    (several sample rates; a sampled-data loop whose actuator is not driven by one held
    signal) is a user error at load, not a column of NaN."""
    try:
        linear_metrics(tp, program, dt, groups, sensors)
    except InputError as exc:
        raise InputError(f"[linear]: {exc.reason}", file=where) from None


__all__ = ["LINEAR_GROUPS", "fcs_parameters", "layout", "linear_metric_names",
           "linear_metrics", "noise_seed", "sample_program"]
