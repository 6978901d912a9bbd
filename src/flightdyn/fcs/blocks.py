"""Block types: their file keys, their checks, and their lowering into the primitive
operations of :mod:`flightdyn.dynamics.fcs_kernel`.

Transfer functions are realized in controllable canonical form (scipy's ``tf2ss``);
discrete blocks are discretized at their sample period by zero-order hold or Tustin
(``scipy.signal.cont2discrete``), or given directly in z (``method = "z"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..dynamics import fcs_kernel as K
from ..errors import InputError
from .model import Block, Where

# type -> (required keys, optional keys) beyond name, type, input/inputs, sample_rate
KEYS = {
    "gain": (("gain",), ("schedule",)),
    "sum": ((), ("gains",)),
    "lti": ((), ("num", "den", "A", "B", "C", "D", "method")),
    "pid": ((), ("kp", "ki", "kd", "tau", "limits", "tracking_time")),
    "lead_lag": (("zero", "pole"), ("gain",)),
    "washout": (("tau",), ("gain",)),
    "lag": (("tau",), ("gain",)),
    "notch": (("wn",), ("zeta_zero", "zeta_pole")),
    "saturation": (("limits",), ()),
    "rate_limit": (("rate",), ()),
    "deadband": (("band",), ()),
    "switch": (("condition",), ("threshold",)),
    "table": (("breakpoints", "values"), ()),
    "product": ((), ()),
}
N_INPUTS = {"sum": None, "product": 2, "switch": 2}      # others: one input


@dataclass
class OpSpec:
    """One primitive operation before signal names become indices."""

    code: int
    out: str
    a: str | None = None
    b: str | None = None
    c: str | None = None
    count: int = 0                       # prog column b when it is a count, order or size
    params: list = field(default_factory=list)
    states: tuple[str, ...] = ()         # continuous states (appended to the airframe's)
    mem_names: tuple[str, ...] = ()      # discrete states (in the memory)
    n_mem: int = 0
    feed: tuple[str, ...] = ()           # signals read before the output is known
    extra_out: tuple[str, ...] = ()      # further signals written at out+1, out+2, ...
    sum_inputs: tuple[str, ...] = ()
    label: str = ""
    where: Where = Where()
    category: str = "block"
    channel: int = -1
    surface: int = -1
    period_steps: int = 0                # sampled operations: sample period in steps


def realize(num, den, where: Where, name: str):
    """(A, B, C, D) of a proper, finite transfer function num/den (descending powers)."""
    from scipy import signal
    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise InputError(f"block '{name}': the transfer function has non-finite "
                         "coefficients", file=where.file, key=where.key, line=where.line)
    num = np.trim_zeros(num, "f")
    den = np.trim_zeros(den, "f")
    if den.size == 0:
        raise InputError(f"block '{name}': the denominator is zero", file=where.file,
                         key=where.key, line=where.line)
    if num.size == 0:
        num = np.zeros(1)
    if num.size > den.size:
        raise InputError(f"block '{name}': improper transfer function (numerator degree "
                         f"{num.size - 1} > denominator degree {den.size - 1})",
                         file=where.file, key=where.key, line=where.line)
    if den.size == 1:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[-1] / den[0]]])
    a, b, c, d = signal.tf2ss(num, den)
    return a, b, c, d


def lti_from_control(system, where: Where) -> dict:
    """Parameters of an lti block from a python-control SISO system."""
    import control
    if system.ninputs != 1 or system.noutputs != 1:
        raise InputError("an lti block takes a SISO system")
    ss = control.ss(system)
    discrete = bool(ss.dt) and ss.dt is not True
    return {"A": np.asarray(ss.A, float), "B": np.asarray(ss.B, float),
            "C": np.asarray(ss.C, float), "D": np.asarray(ss.D, float),
            "method": "z" if discrete else "zoh"}


def lti_matrices(block: Block):
    """(A, B, C, D) of an lti-like block (continuous, or in z for method "z")."""
    p, t, w = block.params, block.type, block.where
    if t == "lti":
        if "A" in p:
            return p["A"], p["B"], p["C"], p["D"]
        return realize(p["num"], p["den"], w, block.name)
    k = p.get("gain", 1.0)
    if t == "lead_lag":     # k (s/z + 1)/(s/p + 1)
        return realize([k / p["zero"], k], [1.0 / p["pole"], 1.0], w, block.name)
    if t == "washout":      # k tau s/(tau s + 1)
        return realize([k * p["tau"], 0.0], [p["tau"], 1.0], w, block.name)
    if t == "lag":          # k/(tau s + 1)
        return realize([k], [p["tau"], 1.0], w, block.name)
    if t == "notch":        # (s^2 + 2 zz wn s + wn^2)/(s^2 + 2 zp wn s + wn^2)
        wn = p["wn"]
        return realize([1.0, 2 * p.get("zeta_zero", 0.0) * wn, wn * wn],
                       [1.0, 2 * p.get("zeta_pole", 0.7) * wn, wn * wn], w, block.name)
    raise ValueError(t)


# numeric parameters a block has when its file leaves them out (dispersions start there)
DEFAULTS = {"lead_lag": {"gain": 1.0}, "washout": {"gain": 1.0}, "lag": {"gain": 1.0},
            "notch": {"zeta_zero": 0.0, "zeta_pole": 0.7}, "pid": {"tau": 0.01},
            "switch": {"threshold": 0.0}}


def block_parameters(block: Block) -> dict:
    """Every number of a block by its dispersion name: scalars ("gain", "tau", ...,
    defaults included), elements of coefficient lists, pairs and matrices ("num[0]",
    "limits[1]", "A[0,1]")."""
    out = {}
    params = {**DEFAULTS.get(block.type, {}), **block.params}
    for key, value in params.items():
        if key == "schedule":
            continue
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[key] = float(value)
        elif isinstance(value, (tuple, list, np.ndarray)):
            arr = np.asarray(value, dtype=float)
            for index in np.ndindex(arr.shape):
                out[f"{key}[{','.join(str(i) for i in index)}]"] = float(arr[index])
    return out


def rebuild_block(block: Block, attr: str, value: float) -> Block:
    """The block with one numeric parameter changed (dispersions; names as
    :func:`block_parameters`), checked as its file would be."""
    from .model import indexed, with_element
    if attr not in block_parameters(block):
        raise KeyError(f"block '{block.name}' has no numeric parameter '{attr}'")
    base, index = indexed(attr)
    params = {**DEFAULTS.get(block.type, {}), **block.params}
    params[base] = with_element(params[base], index, value) if index else value
    if base in ("limits", "band") and not params[base][0] < params[base][1]:
        raise InputError(f"block '{block.name}': {attr} = {value:.6g} puts the lower "
                         f"{base} at or above the upper")
    if base == "breakpoints" and np.any(np.diff(params[base]) <= 0):
        raise InputError(f"block '{block.name}': {attr} = {value:.6g}: breakpoints must "
                         "increase")
    return replace(block, params=params)


def period_steps(rate: float, dt: float, where: Where, what: str) -> int:
    """Sample period 1/rate as a whole number of time steps, or a clear error."""
    period = 1.0 / rate
    m = round(period / dt)
    if m < 1 or abs(m * dt - period) > 1e-9 * period:
        raise InputError(f"{what}: the sample period {period:.6g} s is not a whole multiple "
                         f"of the time step dt = {dt:.6g} s", file=where.file,
                         key=f"{where.key}.sample_rate" if where.key else None,
                         line=where.at("sample_rate"))
    return m


def lower_block(block: Block, dt: float) -> list[OpSpec]:
    """The primitive operations of one block (the last one writes the block's signal)."""
    t, p, name, w = block.type, block.params, block.name, block.where
    first = block.inputs[0][0] if block.inputs else None
    sign = block.inputs[0][1] if block.inputs and t not in ("sum", "product", "switch") else 1.0
    if sign != 1.0 and t not in ("gain", "lti", "lead_lag", "washout", "lag", "notch"):
        raise InputError(f"block '{name}' ({t}): a negated input (\"-{first}\") is for gain "
                         "and linear blocks only; negate it in a gain or sum block",
                         file=w.file, key=f"{w.key}.input" if w.key else None,
                         line=w.at("input"))
    if t == "gain":
        if "schedule" in p:         # the scheduled gain, times the input's sign and "gain"
            s = p["schedule"]
            k_sig = f"{name}_gain"
            values = [sign * p.get("gain", 1.0) * v for v in s["values"]]
            return [OpSpec(K.OP_TABLE, k_sig, a=s["by"], count=len(s["breakpoints"]),
                           params=list(s["breakpoints"]) + values, feed=(s["by"],),
                           label=name, where=w),
                    OpSpec(K.OP_PRODUCT, name, a=first, b=k_sig, feed=(first, k_sig),
                           label=name, where=w)]
        return [OpSpec(K.OP_SUM, name, sum_inputs=(first,), count=1,
                       params=[block.inputs[0][1] * p["gain"]], feed=(first,), label=name,
                       where=w)]
    if t == "sum":
        names = tuple(s for s, _ in block.inputs)
        return [OpSpec(K.OP_SUM, name, sum_inputs=names, count=len(names),
                       params=[g for _, g in block.inputs], feed=names, label=name, where=w)]
    if t == "product":
        return [OpSpec(K.OP_PRODUCT, name, a=block.inputs[0][0], b=block.inputs[1][0],
                       feed=(block.inputs[0][0], block.inputs[1][0]), label=name, where=w)]
    if t in ("lti", "lead_lag", "washout", "lag", "notch"):
        a, b, c, d = (np.atleast_2d(np.asarray(m, float)) for m in lti_matrices(block))
        b, d = sign * b, sign * d                      # input = "-name"
        n = a.shape[0] if a.size else 0
        method = p.get("method", "zoh")
        if block.sample_rate > 0 or method == "z":
            if block.sample_rate <= 0:
                raise InputError(f"block '{name}': a discrete (method = \"z\") block needs "
                                 "a sample_rate", file=w.file, key=w.key, line=w.line)
            m = period_steps(block.sample_rate, dt, w, f"block '{name}'")
            if method != "z" and n:
                from scipy.signal import cont2discrete
                a, b, c, d, _ = cont2discrete((a, b, c, d), 1.0 / block.sample_rate,
                                              method="bilinear" if method == "tustin" else "zoh")
            params = [float(m)] + _flat(a, b, c, d, n)
            return [OpSpec(K.OP_DSS, name, a=first, count=n, params=params, n_mem=n + 1,
                           feed=(first,) if d[0, 0] != 0.0 else (), label=name, where=w,
                           period_steps=m,
                           mem_names=tuple(f"{name}.z{i + 1}" for i in range(n)))]
        if n == 0:
            return [OpSpec(K.OP_SUM, name, sum_inputs=(first,), count=1,
                           params=[float(d[0, 0])], feed=(first,), label=name, where=w)]
        return [OpSpec(K.OP_SS, name, a=first, count=n, params=_flat(a, b, c, d, n),
                       states=tuple(f"{name}.x{i + 1}" for i in range(n)),
                       feed=(first,) if d[0, 0] != 0.0 else (), label=name, where=w)]
    if t == "pid":
        kp, ki, kd = p.get("kp", 0.0), p.get("ki", 0.0), p.get("kd", 0.0)
        tau = p.get("tau", 0.01)
        lo, hi = p.get("limits", (-np.inf, np.inf))
        kt = 1.0 / p["tracking_time"] if p.get("tracking_time") else 0.0
        return [OpSpec(K.OP_PID, name, a=first, c=f"{name}_saturated",
                       params=[kp, ki, kd, tau, lo, hi, kt],
                       states=(f"{name}.integral", f"{name}.derivative"),
                       feed=(first,) if (kp or kd) else (), label=name, where=w)]
    if t == "saturation":
        lo, hi = p["limits"]
        return [OpSpec(K.OP_SAT, name, a=first, c=f"{name}_active", params=[lo, hi],
                       feed=(first,), label=name, where=w)]
    if t == "deadband":
        lo, hi = p["band"]
        return [OpSpec(K.OP_DEADBAND, name, a=first, params=[lo, hi], feed=(first,),
                       label=name, where=w)]
    if t == "rate_limit":
        m = period_steps(block.sample_rate, dt, w, f"block '{name}'") if block.sample_rate else 1
        return [OpSpec(K.OP_RATELIM, name, a=first, c=f"{name}_active", params=[p["rate"], m],
                       n_mem=1, feed=(first,), label=name, where=w, period_steps=m)]
    if t == "switch":
        cond = p["condition"]
        return [OpSpec(K.OP_SWITCH, name, a=block.inputs[0][0], b=block.inputs[1][0], c=cond,
                       params=[p.get("threshold", 0.0)],
                       feed=(block.inputs[0][0], block.inputs[1][0], cond), label=name, where=w)]
    if t == "table":
        return [OpSpec(K.OP_TABLE, name, a=first, count=len(p["breakpoints"]),
                       params=list(p["breakpoints"]) + list(p["values"]), feed=(first,),
                       label=name, where=w)]
    raise ValueError(t)


def _flat(a, b, c, d, n):
    if n == 0:
        return [float(d[0, 0])]
    return (list(np.asarray(a, float).ravel()) + list(np.asarray(b, float).ravel())
            + list(np.asarray(c, float).ravel()) + [float(d[0, 0])])


def lower_sensor(sensor, channel_index: int, dt: float, stream: int, *,
                 room: float | None = None, noisy: bool = False) -> list[OpSpec]:
    """true channel -> delay -> lag -> bias + noise -> sample-and-hold -> quantization.
    ``room`` (s): a delay stage that holds delays up to ``room`` whatever the sensor's own
    (even 0); ``noisy``: a noise stage even without noise or bias (so that a dispersed
    delay, noise or bias changes the parameters, never the program's layout)."""
    name, w = sensor.name, sensor.where
    stages = []
    if sensor.delay > 0 or room is not None:
        stages.append("delayed")
    if sensor.lag > 0:
        stages.append("lagged")
    if sensor.noise > 0 or sensor.bias != 0 or noisy:
        stages.append("noisy")
    if sensor.sample_rate > 0:
        stages.append("sampled")
    if sensor.quantization > 0:
        stages.append("quantized")
    names = [f"{name}_true"] + [f"{name}_{s}" for s in stages]
    names[-1] = name
    ops = [OpSpec(K.OP_CHANNEL, names[0], channel=channel_index, label=name, where=w,
                  category="sensor")]
    m = period_steps(sensor.sample_rate, dt, w, f"sensor '{name}'") if sensor.sample_rate else 1
    for k, stage in enumerate(stages):
        src, out = names[k], names[k + 1]
        if stage == "delayed":
            steps = sensor.delay / dt
            length = int(math.ceil(max(steps, (room or 0.0) / dt))) + 2
            ops.append(OpSpec(K.OP_DELAY, out, a=src, params=[steps, float(length)],
                              n_mem=length + 1, feed=(src,), label=name, where=w,
                              category="sensor"))
        elif stage == "lagged":
            tau = sensor.lag
            ops.append(OpSpec(K.OP_SS, out, a=src, count=1,
                              params=[-1.0 / tau, 1.0 / tau, 1.0, 0.0], states=(f"{name}.lag",),
                              label=name, where=w, category="sensor"))
        elif stage == "noisy":
            ops.append(OpSpec(K.OP_NOISE, out, a=src,
                              params=[sensor.noise, sensor.bias, float(m), float(stream)],
                              n_mem=1, feed=(src,), label=name, where=w, category="sensor"))
        elif stage == "sampled":
            ops.append(OpSpec(K.OP_SAMPLE, out, a=src, params=[float(m)], n_mem=1,
                              feed=(src,), label=name, where=w, category="sensor",
                              period_steps=m))
        else:
            ops.append(OpSpec(K.OP_QUANT, out, a=src, params=[sensor.quantization],
                              feed=(src,), label=name, where=w, category="sensor"))
    return ops


def lower_actuator(act, surface_index: int, limits) -> OpSpec:
    lo, hi = act.limits if act.limits is not None else limits
    k1, k2 = (act.wn, act.zeta) if act.order == 2 else (act.bandwidth, 0.0)
    states = ((f"{act.name}.position", f"{act.name}.rate") if act.order == 2 else
              ((f"{act.name}.position",) if act.order == 1 else ()))
    return OpSpec(K.OP_ACT, act.name, a=act.command, count=act.order, surface=surface_index,
                  params=[k1, k2, act.rate_limit, lo, hi], states=states,
                  feed=(act.command,) if act.order == 0 else (),
                  extra_out=(f"{act.name}_cmd", f"{act.name}_rate_limited",
                             f"{act.name}_position_limited"),
                  label=act.name, where=act.where, category="actuator")
