"""Closed-loop linear models and stability margins of an aircraft with its FCS.

The closed loop is the exact composition of the airframe's explicit linear model (body
axes, exact kinematics: the exported ``linearize --form explicit --axes body --kinematics
exact`` model, so its direct feedthrough D' from the surfaces to the accelerometer enters
exactly) with the small-signal form of every packed FCS operation at the trim operating
point.  Signals are unknowns of one linear system ``s = S_x x + S_s s + S_w w`` solved
exactly (a singular system is an algebraic loop).  Pure delays are Pade approximants of
order ``pade_order``; an FCS with discrete parts gives a discrete closed loop at their
sample period (the continuous part discretized exactly by zero-order hold, the discrete
parts updated in the kernel's order).

Margins (:func:`margins`) break one loop at a time (an actuator's surface, or a sensor's
output) with all others closed: gain and phase margins by python-control's
``stability_margins``, the delay margin PM/omega_gc, and the balanced (skew 0) disk margin
of Seiler, Packard & Gahinet (2020), "An introduction to disk margins", IEEE Control
Systems 40(5), by python-control's ``disk_margins``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics import fcs_kernel as K
from ..dynamics.state import CONTROL_NAMES, N_STATE, OUTPUT_NAMES
from ..errors import InputError, closest
from ..linear.model import LinearModel
from .program import Program, build, command_values, initialize

G0 = 9.80665
_A_STATES = ("x", "u", "y", "v", "z", "w", "phi", "p", "theta", "q", "psi", "r")
_IX = {s: i for i, s in enumerate(_A_STATES)}


def airframe_model(source) -> LinearModel:
    """The explicit airframe model the closed loop is built on (body axes, exact kinematics)
    of a TrimPoint or a Derivatives set."""
    from ..linear import Derivatives, descriptor_model, dimensional_derivatives
    d = source if isinstance(source, Derivatives) else dimensional_derivatives(source)
    return descriptor_model(d, axes="body", kinematics="exact").explicit()


def channel_rows(model: LinearModel, channel: str):
    """(c, d): the perturbation of output channel ``channel`` = c . x + d . u of the explicit
    body-axis model (x its states, u its inputs), linearized at its reference."""
    n, m = len(model.states), len(model.inputs)
    c, d = np.zeros(n), np.zeros(m)
    ref = model.derivatives.reference
    u0, v0, w0 = ref.u0, ref.v0, ref.w0
    vt = math.sqrt(u0 * u0 + v0 * v0 + w0 * w0)
    A, B = model.A, model.B
    if channel in ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi"):
        c[_IX[channel]] = 1.0
    elif channel in ("x_e", "y_e"):
        c[_IX[channel[0]]] = 1.0
    elif channel == "h":
        c[_IX["z"]] = -1.0
    elif channel in ("a_x", "a_y", "a_z"):
        k = model.outputs.index(channel)
        c, d = model.C[k].copy(), model.D[k].copy()
    elif channel in CONTROL_NAMES:
        if channel in model.inputs:
            d[model.inputs.index(channel)] = 1.0
    elif channel in ("Vt", "qbar", "mach"):
        c[[_IX["u"], _IX["v"], _IX["w"]]] = np.array([u0, v0, w0]) / vt
        if channel == "qbar":
            c *= 2.0 * ref.qbar / vt              # d(rho V^2/2) = rho V dV (frozen density)
        elif channel == "mach":
            c *= ref.mach / vt
    elif channel in ("alpha", "alphadot"):
        uw2 = u0 * u0 + w0 * w0
        row = np.zeros(n)
        row[_IX["u"]], row[_IX["w"]] = -w0 / uw2, u0 / uw2
        if channel == "alpha":
            c = row
        else:
            c, d = row @ A, row @ B
    elif channel in ("beta", "betadot"):
        row = np.zeros(n)
        cb = math.sqrt(1.0 - (v0 / vt) ** 2)
        row[[_IX["u"], _IX["v"], _IX["w"]]] = (np.array([0.0, 1.0, 0.0]) / vt
                                               - v0 * np.array([u0, v0, w0]) / vt ** 3) / cb
        if channel == "beta":
            c = row
        else:
            c, d = row @ A, row @ B
    elif channel in ("alpha_nb", "beta_nb"):
        xn, yn, zn = model.derivatives.sensors.nose_boom
        dv = np.zeros((3, n))                       # v + omega x r_nb
        dv[0, _IX["u"]], dv[1, _IX["v"]], dv[2, _IX["w"]] = 1.0, 1.0, 1.0
        dv[0, _IX["q"]], dv[0, _IX["r"]] = zn, -yn
        dv[1, _IX["r"]], dv[1, _IX["p"]] = xn, -zn
        dv[2, _IX["p"]], dv[2, _IX["q"]] = yn, -xn
        if channel == "alpha_nb":
            uw2 = u0 * u0 + w0 * w0
            c = (u0 * dv[2] - w0 * dv[0]) / uw2
        else:
            cb = math.sqrt(1.0 - (v0 / vt) ** 2)
            c = (dv[1] / vt - v0 * (u0 * dv[0] + v0 * dv[1] + w0 * dv[2]) / vt ** 3) / cb
    elif channel == "n_z":                          # -(a_z - y_a pdot + x_a qdot)/g0 at the CG
        xa, ya, _ = model.derivatives.sensors.accelerometer
        k = model.outputs.index("a_z")
        c = -(model.C[k] - ya * A[_IX["p"]] + xa * A[_IX["q"]]) / G0
        d = -(model.D[k] - ya * B[_IX["p"]] + xa * B[_IX["q"]]) / G0
    elif channel == "gamma":                        # asin(hdot/Vt), hdot = -zdot
        hdot0 = u0 * math.sin(ref.theta0) - w0 * math.cos(ref.theta0)   # wings level
        row_h = -A[_IX["z"]]
        vrow = np.zeros(n)
        vrow[[_IX["u"], _IX["v"], _IX["w"]]] = np.array([u0, v0, w0]) / vt
        g0 = math.asin(max(-1.0, min(1.0, hdot0 / vt)))
        c = (row_h - math.sin(g0) * vrow) / (vt * math.cos(g0))
        d = -B[_IX["z"]] / (vt * math.cos(g0))
    else:
        raise InputError(f"channel '{channel}' has no linear model row")
    return c, d


@dataclass
class _Parts:
    """The linear equations of airframe + FCS before they are solved (module docstring)."""

    Axx: np.ndarray
    Axs: np.ndarray
    Axw: np.ndarray
    Ssx: np.ndarray
    Sss: np.ndarray
    Ssw: np.ndarray
    Ssh: np.ndarray
    states: list
    inputs: list
    signals: list
    held: list           # (op, input signal index, h index)
    airframe: LinearModel
    surf0: int           # index of the first surface virtual signal


def _parts(program: Program, airframe: LinearModel, sig0, *, pade_order: int,
           discrete: bool) -> _Parts:
    F = program.F
    n_air = len(airframe.states)
    n_sig = program.n_signals
    surf0 = n_sig
    ns = n_sig + 4
    fcs_states = list(program.states)
    pade = []                                # delays of 0 (dispersed ones) pass through
    for op, (pf, _, _) in zip(program.ops, program.offsets):
        if op.code == K.OP_DELAY and F[pf] > 0.0:
            pade.append(op)
    n_pade = pade_order * len(pade)
    nx = n_air + len(fcs_states) + n_pade
    commands = list(program.commands)
    surfaces = [s for s in CONTROL_NAMES if s in airframe.inputs]
    inputs = commands + surfaces
    nw = len(inputs)
    held_ops = [op for op in program.ops
                if op.code in (K.OP_DSS, K.OP_SAMPLE)
                or (op.code == K.OP_RATELIM and op.period_steps > 1)]
    if held_ops and not discrete:
        raise InputError("the FCS has discrete parts: its closed loop is a discrete-time model")
    nh = len(held_ops)
    Axx, Axs, Axw = np.zeros((nx, nx)), np.zeros((nx, ns)), np.zeros((nx, nw))
    Ssx, Sss, Ssw, Ssh = np.zeros((ns, nx)), np.zeros((ns, ns)), np.zeros((ns, nw)), np.zeros((ns, nh))
    Axx[:n_air, :n_air] = airframe.A
    for j, s in enumerate(airframe.inputs):
        Axs[:n_air, surf0 + CONTROL_NAMES.index(s)] = airframe.B[:, j]
    acts = {op.surface: op for op in program.ops if op.code == K.OP_ACT}
    idx = {name: i for i, name in enumerate(program.signals)}
    for c, s in enumerate(CONTROL_NAMES):
        if c in acts:
            Sss[surf0 + c, idx[acts[c].out]] = 1.0
        elif s in surfaces:
            Ssw[surf0 + c, len(commands) + surfaces.index(s)] = 1.0
    x_off = n_air - N_STATE                 # program state offsets ps count from 12
    pade_at = n_air + len(fcs_states)
    states = list(airframe.states) + fcs_states
    held = []
    for op, (pf, ps, _) in zip(program.ops, program.offsets):
        code = op.code
        if code == K.OP_AIRFRAME:
            continue
        out = idx[op.out]
        a = idx[op.a] if op.a is not None else -1
        ps = ps + x_off
        if code == K.OP_COMMAND:
            Ssw[out, op.count] = 1.0
        elif code == K.OP_CHANNEL:
            cx, cd = channel_rows(airframe, OUTPUT_NAMES[op.channel])
            Ssx[out, :n_air] = cx
            for j, s in enumerate(airframe.inputs):
                Sss[out, surf0 + CONTROL_NAMES.index(s)] += cd[j]
        elif code == K.OP_SUM:
            for j, name in enumerate(op.sum_inputs):
                Sss[out, idx[name]] += F[pf + j]
        elif code == K.OP_PRODUCT:
            b = idx[op.b]
            Sss[out, a] += sig0[b]
            Sss[out, b] += sig0[a]
        elif code == K.OP_TABLE:
            n = op.count
            bp, val = F[pf:pf + n], F[pf + n:pf + 2 * n]
            u = sig0[a]
            j = int(np.searchsorted(bp, u, side="right")) - 1
            if 0 <= j < n - 1 and bp[0] < u < bp[-1]:
                Sss[out, a] = (val[j + 1] - val[j]) / (bp[j + 1] - bp[j])
        elif code == K.OP_SS:
            n = op.count
            A = F[pf:pf + n * n].reshape(n, n)
            B = F[pf + n * n:pf + n * n + n]
            C = F[pf + n * n + n:pf + n * n + 2 * n]
            Axx[ps:ps + n, ps:ps + n] = A
            Axs[ps:ps + n, a] = B
            Ssx[out, ps:ps + n] = C
            Sss[out, a] += F[pf + n * n + 2 * n]
        elif code == K.OP_PID:
            kp, ki, kd, tau, lo, hi = F[pf:pf + 6]
            v = sig0[out]
            free = lo < v < hi
            Axs[ps, a] = ki if free else 0.0
            Axx[ps + 1, ps + 1] = -1.0 / tau
            Axs[ps + 1, a] = 1.0 / tau
            if free:
                Sss[out, a] = kp + kd / tau
                Ssx[out, ps] = 1.0
                Ssx[out, ps + 1] = -kd / tau
        elif code == K.OP_SAT:
            if F[pf] < sig0[a] < F[pf + 1]:
                Sss[out, a] = 1.0
        elif code == K.OP_DEADBAND:
            if sig0[a] > F[pf + 1] or sig0[a] < F[pf]:
                Sss[out, a] = 1.0
        elif code == K.OP_SWITCH:
            chosen = a if sig0[idx[op.c]] >= F[pf] else idx[op.b]
            Sss[out, chosen] = 1.0
        elif code in (K.OP_NOISE, K.OP_QUANT) or (code == K.OP_RATELIM
                                                  and op.period_steps <= 1) or (
                code == K.OP_DELAY and F[pf] == 0.0):
            Sss[out, a] = 1.0
        elif code == K.OP_DELAY:
            import control
            num, den = control.pade(F[pf] * program.dt, pade_order)
            from .blocks import realize
            pa, pb, pc, pd = realize(num, den, op.where, op.label)
            k = pade_at
            n = pa.shape[0]
            Axx[k:k + n, k:k + n] = pa
            Axs[k:k + n, a] = pb[:, 0]
            Ssx[out, k:k + n] = pc[0]
            Sss[out, a] += pd[0, 0]
            states.extend(f"{op.label}.pade{i + 1}" for i in range(n))
            pade_at += n
        elif code in (K.OP_DSS, K.OP_SAMPLE, K.OP_RATELIM):
            h = len(held)
            held.append((op, a, h))
            Ssh[out, h] = 1.0
        elif code == K.OP_ACT:
            wcol = len(commands) + surfaces.index(CONTROL_NAMES[op.surface]) \
                if CONTROL_NAMES[op.surface] in surfaces else None
            cmd = out + 1
            Sss[cmd, a] = 1.0
            if wcol is not None:
                Ssw[cmd, wcol] = 1.0
            lo, hi = F[pf + 3], F[pf + 4]
            inside = lo < sig0[out] < hi
            if op.count == 0:
                if inside:
                    Sss[out, cmd] = 1.0
            elif op.count == 1:
                bw = F[pf]
                Axx[ps, ps] = -bw
                Axs[ps, cmd] = bw if inside else 0.0
                Ssx[out, ps] = 1.0
            else:
                wn, zeta = F[pf], F[pf + 1]
                Axx[ps, ps + 1] = 1.0
                Axx[ps + 1, ps] = -wn * wn
                Axx[ps + 1, ps + 1] = -2.0 * zeta * wn
                Axs[ps + 1, cmd] = wn * wn if inside else 0.0
                Ssx[out, ps] = 1.0
    return _Parts(Axx, Axs, Axw, Ssx, Sss, Ssw, Ssh, states, inputs,
                  list(program.signals) + [f"surface_{s}" for s in CONTROL_NAMES], held,
                  airframe, surf0)


def _solve(parts: _Parts):
    """(A, B, Bh, Sx, Sw, Sh): x' = A x + B w + Bh h, signals s = Sx x + Sw w + Sh h."""
    ns = parts.Sss.shape[0]
    M = np.eye(ns) - parts.Sss
    if np.linalg.cond(M) > 1e12:
        raise InputError("the closed loop has an algebraic loop (direct feedthrough around "
                         "a loop with no state in it)")
    Sx = np.linalg.solve(M, parts.Ssx)
    Sw = np.linalg.solve(M, parts.Ssw)
    Sh = np.linalg.solve(M, parts.Ssh)
    A = parts.Axx + parts.Axs @ Sx
    B = parts.Axw + parts.Axs @ Sw
    Bh = parts.Axs @ Sh
    return A, B, Bh, Sx, Sw, Sh


@dataclass
class ClosedLoop:
    """The closed-loop model (a :class:`LinearModel`; ``dt`` > 0 when discrete) with the
    program and operating point it came from."""

    model: LinearModel
    program: Program
    airframe: LinearModel
    signals0: np.ndarray
    pade_order: int
    dt: float = 0.0

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.model.A)


def _operating_point(source, fcs, dt):
    """(program, start signals) at the trim; for a Derivatives set, a rigid body stands in
    for the airframe (state-derived channels exact, accelerations not: docs/fcs.md)."""
    from ..dynamics.plant import Plant
    from ..simulate_fcs import trim_outputs
    from ..trim import TrimPoint
    if isinstance(source, TrimPoint):
        aircraft, x0, c0 = source.aircraft, source.state, source.controls
        plant = Plant(aircraft, gravity=source.gravity)
    else:
        from ..aero.base import NoAero
        from ..aircraft import Aircraft, Geometry, MassProperties, Propulsion
        ref = source.reference
        m = ref.mass
        aircraft = Aircraft(source.name or "linear model",
                            MassProperties(m.mass, m.ixx, m.iyy, m.izz, m.ixz),
                            Geometry(1.0, 1.0, 1.0), NoAero(), Propulsion())
        body = ref.rotation_to("body").T @ np.array([ref.u0, ref.v0, ref.w0]) \
            if ref.axes != "body" else np.array([ref.u0, ref.v0, ref.w0])
        x0 = np.zeros(12)
        x0[:3] = body
        x0[7] = ref.theta0 if ref.axes == "body" else ref.theta0 + 0.0
        x0[11] = ref.altitude or 0.0
        c0 = np.zeros(4)
        plant = Plant(aircraft)
    program = fcs if isinstance(fcs, Program) else build(fcs, aircraft, dt)
    cmds = command_values(program, trim_outputs(plant, x0, c0))
    start = initialize(program, plant.P, x0, c0, cmds)
    return program, start


def closed_loop(source, fcs, *, dt: float = 0.01, pade_order: int = 6) -> ClosedLoop:
    """The closed-loop linear model of ``source`` (a TrimPoint, or a Derivatives set such as
    a ``[linear_model]`` file's) with ``fcs`` (an Fcs, packed for time step ``dt``, which
    sets the sample periods; or a packed Program).  States: airframe first, then actuator,
    sensor and control-law states (and Pade delay states); inputs: the commands, then the
    surfaces; outputs: the airframe's (u ... a_z), then every FCS signal."""
    airframe = airframe_model(source)
    program, start = _operating_point(source, fcs, dt)
    periods = program.sampled_periods()
    if len(periods) > 1:
        raise InputError("the FCS runs at several sample rates; its closed-loop linear model "
                         "needs one")
    parts = _parts(program, airframe, start.signals, pade_order=pade_order,
                   discrete=bool(periods))
    A, B, Bh, Sx, Sw, Sh = _solve(parts)
    n_air = len(airframe.states)
    cat = {"actuator": 0, "sensor": 1}
    order = list(range(n_air)) + sorted(range(n_air, len(parts.states)),
                                        key=lambda i: (cat.get(_category(program, i - n_air), 2), i))
    n_sig = program.n_signals
    air_out_x = np.hstack([airframe.C, np.zeros((airframe.C.shape[0],
                                                 len(parts.states) - n_air))])
    surf_rows = [parts.surf0 + CONTROL_NAMES.index(s) for s in airframe.inputs]
    if not periods:
        C = np.vstack([air_out_x + airframe.D @ Sx[surf_rows], Sx[:n_sig]])
        D = np.vstack([airframe.D @ Sw[surf_rows], Sw[:n_sig]])
        states = parts.states
        model_dt = 0.0
    else:
        A, B, C, D, states, model_dt = _discrete(program, parts, airframe, A, B, Bh, Sx, Sw,
                                                 Sh, surf_rows, air_out_x, periods.pop())
        order = order + list(range(len(parts.states), len(states)))
    A, B, C = A[np.ix_(order, order)], B[order], C[:, order]
    states = [states[i] for i in order]
    units = list(airframe.state_units) + [""] * (len(states) - n_air)
    input_units = [program.signal_units[program.signal(c)] for c in program.commands] + [
        airframe.input_units[airframe.inputs.index(s)] for s in parts.inputs[len(program.commands):]]
    model = LinearModel(np.eye(len(states)), A, B, C, np.zeros_like(C), D,
                        states=tuple(states), state_units=tuple(units),
                        inputs=tuple(parts.inputs), input_units=tuple(input_units),
                        outputs=tuple(airframe.outputs) + program.signals,
                        output_units=tuple(airframe.output_units) + program.signal_units,
                        form="explicit" if not model_dt else "discrete explicit", axes="body",
                        kinematics="exact", derivatives=airframe.derivatives,
                        metadata={"fcs": program.fcs.name, "closed_loop": True,
                                  "dt": model_dt, "pade_order": pade_order})
    return ClosedLoop(model, program, airframe, start.signals, pade_order, model_dt)


def _category(program, i):
    return program.state_category[i] if i < len(program.state_category) else "delay"


@dataclass
class _Sampled:
    """One sample period T of the sampled-data loop, state (x, z) just before an instant:
    x+ = Phi x + Gw w + Gh h over the period; at the instant each held element takes its
    input u = Ux x + Uw w + Uh h (kernel order: later elements see earlier new outputs)
    and gives h = Gz z + Gu u, z+ = Az z + Bz u."""

    T: float
    Phi: np.ndarray
    Gw: np.ndarray
    Gh: np.ndarray
    Ux: np.ndarray
    Uw: np.ndarray
    Uh: np.ndarray
    Gz: np.ndarray
    Gu: np.ndarray
    Az: np.ndarray
    Bz: np.ndarray
    z_names: list
    held_names: list


def _sampled(program, parts, A, B, Bh, Sx, Sw, Sh, m) -> _Sampled:
    from scipy.linalg import expm
    T = m * program.dt
    nx, nw, nh = A.shape[0], B.shape[1], Bh.shape[1]
    big = np.zeros((nx + nw + nh, nx + nw + nh))
    big[:nx, :nx], big[:nx, nx:nx + nw], big[:nx, nx + nw:] = A, B, Bh
    E = expm(big * T)
    F = program.F
    z_names, blocks = [], []
    for op, a, h in parts.held:
        pf = program.offsets[program.ops.index(op)][0]
        if op.code == K.OP_DSS:
            n = op.count
            base = pf + 1
            Ad = F[base:base + n * n].reshape(n, n)
            Bd = F[base + n * n:base + n * n + n].reshape(n, 1)
            Cd = F[base + n * n + n:base + n * n + 2 * n].reshape(1, n)
            Dd = F[base + n * n + 2 * n]
            z_names.extend(op.mem_names)
        else:
            Ad, Bd, Cd, Dd = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0
        blocks.append((Ad, Bd, Cd, Dd, a))
    nz = len(z_names)
    rows = [b[4] for b in blocks]
    Gz, Gu = np.zeros((nh, nz)), np.zeros((nh, nh))
    Az, Bz = np.zeros((nz, nz)), np.zeros((nz, nh))
    k = 0
    for j, (Ad, Bd, Cd, Dd, _) in enumerate(blocks):
        n = Ad.shape[0]
        Gz[j, k:k + n] = Cd[0]
        Gu[j, j] = Dd
        Az[k:k + n, k:k + n] = Ad
        Bz[k:k + n, j] = Bd[:, 0]
        k += n
    return _Sampled(T, E[:nx, :nx], E[:nx, nx:nx + nw], E[:nx, nx + nw:], Sx[rows], Sw[rows],
                    Sh[rows], Gz, Gu, Az, Bz, z_names, [op.out for op, _, _ in parts.held])


def _held(sd: _Sampled, cut: int | None = None):
    """The held outputs at an instant, h = Hx x + Hz z + Hw w (+ hv v): with ``cut`` = j,
    the consumers of element j's output see an injection v instead; then also the value
    y = yx x + yz z + yw w + yv v that element j computes (the loop's return)."""
    nh = sd.Gu.shape[0]
    E = np.eye(nh) - sd.Gu @ sd.Uh
    R = np.hstack([sd.Gu @ sd.Ux, sd.Gz, sd.Gu @ sd.Uw, np.zeros((nh, 1))])
    if cut is not None:
        E[cut] = 0.0
        E[cut, cut] = 1.0
        R[cut] = 0.0
        R[cut, -1] = 1.0
    H = np.linalg.solve(E, R) if nh else R
    nx, nz = sd.Ux.shape[1], sd.Gz.shape[1]
    Hx, Hz, Hw, hv = H[:, :nx], H[:, nx:nx + nz], H[:, nx + nz:-1], H[:, -1]
    if cut is None:
        return Hx, Hz, Hw, hv, None
    g, uh = sd.Gu[cut], sd.Uh
    y = (g @ (sd.Ux + uh @ Hx), sd.Gz[cut] + g @ uh @ Hz, g @ (sd.Uw + uh @ Hw), g @ uh @ hv)
    return Hx, Hz, Hw, hv, y


def _sampled_update(sd: _Sampled, Hx, Hz, Hw, hv):
    """(Ad, Bd, bv): [x, z]+ = Ad [x, z] + Bd w + bv v over one sample period."""
    Ad = np.block([[sd.Phi + sd.Gh @ Hx, sd.Gh @ Hz],
                   [sd.Bz @ (sd.Ux + sd.Uh @ Hx), sd.Az + sd.Bz @ sd.Uh @ Hz]])
    Bd = np.vstack([sd.Gw + sd.Gh @ Hw, sd.Bz @ (sd.Uw + sd.Uh @ Hw)])
    bv = np.concatenate([sd.Gh @ hv, sd.Bz @ sd.Uh @ hv])
    return Ad, Bd, bv


def _discrete(program, parts, airframe, A, B, Bh, Sx, Sw, Sh, surf_rows, air_out_x, m):
    """Sampled-data closed loop at T = m dt: state [x, z] just before a sample instant."""
    sd = _sampled(program, parts, A, B, Bh, Sx, Sw, Sh, m)
    Hx, Hz, Hw, hv, _ = _held(sd)
    Ad_cl, Bd_cl, _ = _sampled_update(sd, Hx, Hz, Hw, hv)
    n_sig = program.n_signals
    sx, sz, sw = Sx + Sh @ Hx, Sh @ Hz, Sw + Sh @ Hw
    C_air = np.hstack([air_out_x + airframe.D @ sx[surf_rows], airframe.D @ sz[surf_rows]])
    C = np.vstack([C_air, np.hstack([sx[:n_sig], sz[:n_sig]])])
    D = np.vstack([airframe.D @ sw[surf_rows], sw[:n_sig]])
    return Ad_cl, Bd_cl, C, D, parts.states + sd.z_names, sd.T


# ---------------------------------------------------------------------------------------
# Margins
@dataclass(frozen=True)
class LoopMargins:
    """Margins of one broken loop (SI frequencies in rad/s, delay in s).  ``broken_at`` is
    the signal the loop was cut at (for a sampled-data loop, the held output of a sampled
    element); ``sample_period`` is 0 for a continuous-time loop, else the discrete loop's T."""

    break_: str
    kind: str
    gain_margin_db: float
    gain_margin_frequency: float
    phase_margin_deg: float
    phase_margin_frequency: float
    delay_margin: float
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    loop: object = None
    broken_at: str = ""
    sample_period: float = 0.0

    def as_dict(self) -> dict:
        def clean(v):
            return None if v is None or not math.isfinite(v) else float(v)
        return {"break": self.break_, "kind": self.kind,
                "broken_at": self.broken_at or self.break_,
                "domain": "discrete" if self.sample_period else "continuous",
                "sample_period": self.sample_period or None,
                "gain_margin_db": clean(self.gain_margin_db),
                "gain_margin_frequency": clean(self.gain_margin_frequency),
                "phase_margin_deg": clean(self.phase_margin_deg),
                "phase_margin_frequency": clean(self.phase_margin_frequency),
                "delay_margin": clean(self.delay_margin), "disk_margin": clean(self.disk_margin),
                "disk_gain_margin_db": clean(self.disk_gain_margin_db),
                "disk_phase_margin_deg": clean(self.disk_phase_margin_deg)}


def loop_transfer(cl: ClosedLoop, signal: str):
    """python-control StateSpace of the loop transfer L = -T at ``signal`` (a surface name
    or any FCS signal): the loop cut there, all other loops closed, T the return from an
    injection at the cut to the signal.  For a sampled-data closed loop (``cl.dt``) L is
    discrete-time at T = ``cl.dt``, cut at a held signal (:func:`break_point`)."""
    return _loop(cl, signal)[0]


def _loop(cl: ClosedLoop, signal: str):
    """(L, the signal cut)."""
    import control
    program = cl.program
    parts = _parts(program, cl.airframe, cl.signals0, pade_order=cl.pade_order,
                   discrete=bool(cl.dt))
    if cl.dt:
        return _sampled_loop(cl, parts, signal)
    if signal in CONTROL_NAMES:
        k = parts.surf0 + CONTROL_NAMES.index(signal)
    elif signal in program.signals:
        k = program.signal(signal)
    else:
        raise InputError(f"no loop to break at '{signal}'{closest(signal, program.signals)}")
    col_x, col_s = parts.Axs[:, k].copy(), parts.Sss[:, k].copy()
    parts.Axs[:, k] = 0.0
    parts.Sss[:, k] = 0.0
    parts.Axw = np.column_stack([parts.Axw, col_x])
    parts.Ssw = np.column_stack([parts.Ssw, col_s])
    A, B, _, Sx, Sw, _ = _solve(parts)
    b, c = B[:, -1], Sx[k]
    keep = _structural(A, b, c)
    L = -control.ss(A[np.ix_(keep, keep)], b[keep, None], c[None, keep], Sw[k:k + 1, -1:])
    return L, signal


def _sampled_loop(cl, parts, signal):
    """The discrete-time loop transfer of a sampled-data closed loop, cut at the held
    output of a sampled element (the only places where the loop is a discrete-time system:
    the injection is held over the period like the output it replaces)."""
    import control
    A, B, Bh, Sx, Sw, Sh = _solve(parts)
    sd = _sampled(cl.program, parts, A, B, Bh, Sx, Sw, Sh,
                  next(iter(cl.program.sampled_periods())))
    j = _held_index(cl, parts, sd, Sx, Sh, signal)
    Hx, Hz, Hw, hv, (yx, yz, _, yv) = _held(sd, cut=j)
    Ad, _, bv = _sampled_update(sd, Hx, Hz, Hw, hv)
    c = np.concatenate([yx, yz])
    keep = _structural(Ad, bv, c)
    L = -control.ss(Ad[np.ix_(keep, keep)], bv[keep, None], c[None, keep], [[yv]], sd.T)
    return L, sd.held_names[j]


def _held_index(cl, parts, sd, Sx, Sh, signal) -> int:
    """Which held signal a requested break of a sampled-data loop cuts: the signal itself
    when it is held; for a surface, the one held signal that (through static elements only)
    drives its actuator and no other; for a sensor, its sample-and-hold."""
    program = cl.program
    held = sd.held_names
    where = f"a sampled-data closed loop (sampled at {1.0 / sd.T:.6g} Hz)"
    if signal in held:
        return held.index(signal)
    if signal in CONTROL_NAMES:
        acts = {CONTROL_NAMES[op.surface]: program.signal(op.out) + 1
                for op in program.ops if op.code == K.OP_ACT}
        if signal not in acts:
            raise InputError(f"no actuator drives surface '{signal}'")
        cmd = acts[signal]
        scale = max(1.0, float(np.abs(Sx).max(initial=0.0)))
        drivers = [i for i in range(len(held)) if Sh[cmd, i] != 0.0]
        if np.any(np.abs(Sx[cmd]) > 1e-12 * scale) or len(drivers) != 1:
            why = ("its command depends on continuous-time signals, not only on one held "
                   "(sampled) signal" if len(drivers) <= 1 else
                   f"its command depends on several held signals ({', '.join(held[i] for i in drivers)})")
            raise InputError(f"the loop at actuator '{signal}' is not a discrete-time loop in "
                             f"{where}: {why}; break it at a held signal instead "
                             f"(held signals: {', '.join(held)})")
        j = drivers[0]
        others = [s for s, c in acts.items() if s != signal and Sh[c, j] != 0.0]
        if others:
            raise InputError(f"the held signal '{held[j]}' that drives actuator '{signal}' "
                             f"also drives {', '.join(others)}: a cut there breaks those loops "
                             "too; break at a held signal of one loop only")
        return j
    sensors = {s.name for s in program.fcs.sensors}
    if signal in sensors:
        for op in program.ops:
            if op.code == K.OP_SAMPLE and op.label == signal:
                return held.index(op.out)
        raise InputError(f"sensor '{signal}' is continuous-time (no sample_rate) in {where}: "
                         "the loop cut there is not a discrete-time system; break at a held "
                         f"signal instead (held signals: {', '.join(held)})")
    if signal in program.signals:
        raise InputError(f"signal '{signal}' is continuous-time in {where}: the loop cut "
                         "there is not a discrete-time system; break at a held signal instead "
                         f"(held signals: {', '.join(held)})")
    raise InputError(f"no loop to break at '{signal}'{closest(signal, program.signals)}")


def _structural(A, b, c):
    """States both reachable from b and seen by c through the nonzero pattern of A: the
    others cannot affect the transfer, so dropping them is exact (it keeps margins fast)."""
    nz = A != 0.0
    reach = set(np.flatnonzero(b != 0.0))
    frontier = list(reach)
    while frontier:
        j = frontier.pop()
        for i in np.flatnonzero(nz[:, j]):
            if i not in reach:
                reach.add(i)
                frontier.append(i)
    seen = set(np.flatnonzero(c != 0.0))
    frontier = list(seen)
    while frontier:
        i = frontier.pop()
        for j in np.flatnonzero(nz[i, :]):
            if j not in seen:
                seen.add(j)
                frontier.append(j)
    return sorted(reach & seen)


def loop_margins(L, name: str, kind: str, omega=None, broken_at: str = "") -> LoopMargins:
    """Gain, phase, delay and balanced disk margins of loop transfer ``L`` (continuous, or
    discrete-time with sampling time ``L.dt``: frequencies are then in rad/s up to the
    Nyquist frequency pi/T, on z = exp(j omega T)).

    The gain margin and its frequency are python-control's ``stability_margins`` (for a
    discrete loop also the crossing at the Nyquist frequency, where L is real: there
    python-control finds none); the phase margin is the smallest angular distance of
    L(j omega_gc) from -1 over every gain crossing (python-control's per-crossing values
    folded into [0, 180] deg), and the delay margin the smallest added phase lag that
    reaches -1, divided by its crossing frequency (seconds of continuous delay)."""
    import control
    T = _sampling_time(L)
    with np.errstate(invalid="ignore", divide="ignore"):
        if T:
            gms, pms, wpcs, wgcs = _sampled_crossings(L, T)
        else:
            gms, pms, _, wpcs, wgcs, _ = control.stability_margins(L, returnall=True)
        gms, wpcs = np.atleast_1d(gms), np.atleast_1d(wpcs)
        gm_db, w_gm = math.inf, math.nan
        if gms.size and not np.isinf(gms).all():      # python-control's choice: |log GM| least
            k = int(np.argmin(np.abs(np.log(gms))))
            gm_db, w_gm = 20.0 * math.log10(gms[k]), float(wpcs[k])
    pm, w_pm, delay = math.inf, math.nan, math.inf
    for p_i, w_i in zip(np.atleast_1d(pms), np.atleast_1d(wgcs)):
        if not (math.isfinite(p_i) and math.isfinite(w_i)):
            continue
        lag = p_i % 360.0                     # phase lag that brings L(j w_i) onto -1
        folded = min(lag, 360.0 - lag)
        if folded < pm:
            pm, w_pm = folded, float(w_i)
        if w_i > 0:
            delay = min(delay, math.radians(lag) / w_i)
    alpha = disk_margin(L, omega)
    dgm = (1.0 + alpha / 2.0) / (1.0 - alpha / 2.0) if alpha < 2.0 else math.inf
    dpm = math.degrees(2.0 * math.atan(alpha / 2.0))
    return LoopMargins(name, kind, gm_db, w_gm, pm, w_pm, delay, alpha,
                       20.0 * math.log10(dgm) if math.isfinite(dgm) else math.inf, dpm, L,
                       broken_at or name, T)


def _sampled_crossings(L, T):
    """(gain margins, phase margins (deg), phase- and gain-crossing frequencies) of a
    discrete loop: the crossings of |L| = 1 and of the negative real axis found on a
    log-spaced grid up to the Nyquist frequency and refined by Brent's method on the
    state-space response (python-control's polynomial crossings of a discrete loop with
    slow poles near z = 1 are not reliable), and the Nyquist point, where L is real."""
    from scipy.optimize import brentq
    response = _response(L)

    def at(w):
        return response(np.array([w]))[0]

    w = _frequency_grid(L, 4000)
    h = response(w)
    gain, phase, w_gain, w_phase = [], [], [], []
    mag = np.abs(h) - 1.0
    for i in np.flatnonzero(np.sign(mag[:-1]) * np.sign(mag[1:]) < 0):
        wc = brentq(lambda x: abs(at(x)) - 1.0, w[i], w[i + 1], xtol=1e-14, rtol=1e-13)
        w_gain.append(wc)
        phase.append(180.0 + math.degrees(np.angle(at(wc))))
    im = h.imag
    for i in np.flatnonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0):
        if h[i].real >= 0.0 and h[i + 1].real >= 0.0:
            continue
        wc = brentq(lambda x: at(x).imag, w[i], w[i + 1], xtol=1e-14, rtol=1e-13)
        if at(wc).real < 0.0:
            w_phase.append(wc)
            gain.append(-1.0 / at(wc).real)
    end = h[-1].real
    if end < 0.0:
        w_phase.append(w[-1])
        gain.append(-1.0 / end)
    return np.array(gain), np.array(phase), np.array(w_phase), np.array(w_gain)


def _sampling_time(L) -> float:
    dt = getattr(L, "dt", 0)
    return 0.0 if not dt or dt is True else float(dt)


def disk_margin(L, omega=None) -> float:
    """Balanced (skew 0) disk margin of a SISO loop, Seiler et al. (2020) eq. (9):
    alpha = 1 / max_omega |(1 - L)/(2 (1 + L))|, on a grid refined about its maximum."""
    from scipy.optimize import minimize_scalar
    omega = _frequency_grid(L) if omega is None else np.asarray(omega, float)
    response = _response(L)

    def size(w):
        ell = response(np.atleast_1d(w))
        return np.abs((1.0 - ell) / (2.0 * (1.0 + ell)))

    values = size(omega)
    k = int(np.argmax(values))
    best = values[k]
    if 0 < k < len(omega) - 1:
        lo, hi = math.log(omega[k - 1]), math.log(omega[k + 1])
        r = minimize_scalar(lambda t: -size(math.exp(t))[0], bounds=(lo, hi), method="bounded",
                            options={"xatol": 1e-10})
        best = max(best, -r.fun)
    return 1.0 / best if best > 0 else math.inf


def _response(L):
    """Frequency response of a SISO state-space loop, all frequencies in one batched solve
    (s = j omega, or z = exp(j omega T) for a discrete loop)."""
    A, B, C, D = (np.asarray(m, float) for m in (L.A, L.B, L.C, L.D))
    n = A.shape[0]
    T = _sampling_time(L)
    if not n:
        return lambda w: np.full(len(w), D[0, 0], dtype=complex)

    def response(w):
        s = np.exp(1j * w * T) if T else 1j * w
        M = s[:, None, None] * np.eye(n)[None] - A[None]
        x = np.linalg.solve(M, np.broadcast_to(B, (len(w), n, 1)))
        return D[0, 0] + (C[None] @ x)[:, 0, 0]
    return response


def _frequency_grid(L, n=400):
    """Log-spaced frequencies two decades either side of the loop's poles and zeros (for a
    discrete loop, of their s = ln(z)/T, and up to the Nyquist frequency pi/T)."""
    T = _sampling_time(L)
    with np.errstate(invalid="ignore", divide="ignore"):
        roots = np.concatenate([L.poles(), L.zeros()]) if L.nstates else np.ones(1)
        corners = np.abs(np.log(roots.astype(complex)) / T) if T and L.nstates else np.abs(roots)
    corners = corners[np.isfinite(corners) & (corners > 1e-9)]
    lo = max(1e-4, 0.01 * corners.min()) if corners.size else 1e-3
    hi = 100.0 * corners.max() if corners.size else 1e3
    if T:
        hi = math.pi / T
        lo = min(lo, 1e-3 * hi)
        grid = np.logspace(math.log10(lo), math.log10(hi), n)
        grid[-1] = hi                                  # the Nyquist point itself
        return grid
    return np.logspace(math.log10(lo), math.log10(hi), n)


def margins(cl: ClosedLoop, *, sensors: bool = False, at=()) -> list[LoopMargins]:
    """Margins at every actuator (kind "input"), at every sensor output with ``sensors``
    (kind "output"), and at each FCS signal named in ``at`` (kind "signal").  For a
    sampled-data closed loop each cut is at a held signal (:func:`loop_transfer`)."""
    breaks = [(CONTROL_NAMES[op.surface], "input") for op in cl.program.ops
              if op.code == K.OP_ACT]
    if sensors:
        breaks += [(s.name, "output") for s in cl.program.fcs.sensors]
    breaks += [(name, "signal") for name in at]
    out = []
    for name, kind in breaks:
        L, cut = _loop(cl, name)
        out.append(loop_margins(L, name, kind, broken_at=cut))
    return out


# ---------------------------------------------------------------------------------------
# Closed-loop modes
def closed_loop_modes(cl: ClosedLoop):
    """The closed-loop modes, named by where they come from.

    The loop gain at the surfaces is taken from 0 (airframe and FCS decoupled: the
    airframe's own modes, named as :func:`flightdyn.linear.modes` names them, and the FCS's
    roots, named after their most participating FCS state, ``fcs:act_dr.position``) to 1
    (the closed loop), and each root is followed along the way (continuity: matched to the
    nearest root of the previous step, the step refined until every match is unambiguous),
    so a closed-loop root carries the name of the open-loop root it grew from, never the
    name of its rank.  Where continuity cannot tell (roots that coincide at gain 0, such as
    the position, heading and FCS integrators at 0, or a complex pair grown from two
    different real roots, or real roots that met, went round as a pair and split again),
    participation factors |w_i v_i| decide; and they have the last word where continuity
    misleads (:func:`_check_character`).  Roots from the airframe's integrators are ``altitude``,
    ``heading``, ``position_x``, ``position_y``.  A sampled-data closed loop (``cl.dt``)
    gives its roots z as s = ln(z)/T (roots at z = 0 have no s and are left out), named the
    same way.  Zero roots (s = 0) are left out, as :func:`flightdyn.linear.modes` does."""
    from ..linear.modes import _normalized
    parts = _parts(cl.program, cl.airframe, cl.signals0, pade_order=cl.pade_order,
                   discrete=bool(cl.dt))
    states = _parts_states(cl, parts)
    n_air = len(cl.airframe.states)
    system = _gain_family(cl, parts)
    lam0, origins, order, p0 = _open_loop_roots(cl, system(0.0), states, n_air)
    lam, vec, mixed = _follow(system, lam0, cl.dt)
    left = np.linalg.inv(vec).T
    part = np.abs(left * vec)
    part = part / part.sum(axis=0, keepdims=True)
    names = _resolve(lam0, origins, part, states)
    _unmix(names, mixed, p0, part)
    T = cl.dt
    with np.errstate(divide="ignore"):
        s_roots = np.log(lam.astype(complex)) / T if T else lam.astype(complex)
    vt0 = cl.airframe.derivatives.reference.vt
    found = []
    for k in range(len(lam)):
        s_k = s_roots[k]
        if s_k.imag < 0.0 or not np.isfinite(s_k) or abs(s_k) < 1e-12 or (
                T and abs(lam[k] - 1.0) < 1e-12):
            continue
        name = names[k]
        if s_k.imag > 0.0:
            partner = int(np.argmin(np.abs(lam - np.conj(lam[k]))))
            if partner != k and names[partner] != name:
                name = _pair_name(name, names[partner], origins, part[:, k], lam0,
                                  states)
        found.append([name, s_k, _normalized(vec[:, k], states, vt0), part[:, k]])
    _check_character(found, origins, states, n_air, p0)
    return _numbered([f[:3] for f in found], order)


def _check_character(found, origins, states, n_air, p0):
    """Participation has the last word on what continuity named.  For each airframe name,
    the signature is the participation of its open-loop root; when a root named after an
    FCS state, of the same kind (oscillatory or real) and mostly airframe motion (airframe
    share > 1/2), overlaps that signature more than the root continuity gave the name to
    (a Dutch roll branch that became an actuator-loop oscillation, a roll root that became
    a yaw-rate/washout one), the two exchange names, and the root the airframe name left
    is named after its most participating FCS state.  A root still named after an FCS state
    but nine tenths airframe motion is named after its family instead
    (``longitudinal_real``, ``lateral_oscillation``, ...)."""
    fcs_i = list(range(n_air, len(states)))
    signature = {}
    for k, (name, _) in enumerate(origins):
        if not name.startswith("fcs:") and name != "integrator":
            signature.setdefault(name, p0[:, k])
    for entry in found:
        name, lam, _, p = entry
        if name not in signature:
            continue
        sig = signature[name]
        rivals = [f for f in found if f[0].startswith("fcs:")
                  and (f[1].imag > 0) == (lam.imag > 0) and f[3][:n_air].sum() > 0.5]
        if not rivals or not fcs_i:
            continue
        best = max(rivals, key=lambda f: np.minimum(sig, f[3]).sum())
        if np.minimum(sig, best[3]).sum() > np.minimum(sig, p).sum():
            best[0] = name
            entry[0] = f"fcs:{states[fcs_i[int(np.argmax(p[fcs_i]))]]}"
    lon = [i for i in range(n_air) if states[i] in _LON or states[i] in ("x", "z")]
    for entry in found:          # grown from an FCS root, yet airframe motion almost only
        name, lam, _, p = entry
        if name.startswith("fcs:") and p[:n_air].sum() > 0.9:
            family = "longitudinal" if 2 * p[lon].sum() > p[:n_air].sum() else "lateral"
            entry[0] = f"{family}_{'oscillation' if lam.imag > 0 else 'real'}"


def _parts_states(cl, parts):
    if not cl.dt:
        return list(parts.states)
    return list(parts.states) + [n for op, _, _ in parts.held if op.code == K.OP_DSS
                                 for n in op.mem_names]


def _gain_family(cl, parts):
    """loop gain g -> the closed-loop state matrix (discrete: one sample period) with every
    surface at g times its actuator's position, in the state order of ``parts``."""
    from dataclasses import replace
    rows = slice(parts.surf0, parts.surf0 + len(CONTROL_NAMES))
    m = next(iter(cl.program.sampled_periods())) if cl.dt else 0

    def system(g):
        Sss = parts.Sss.copy()
        Sss[rows] *= g
        p = replace(parts, Sss=Sss)
        A, B, Bh, Sx, Sw, Sh = _solve(p)
        if not m:
            return A
        sd = _sampled(cl.program, p, A, B, Bh, Sx, Sw, Sh, m)
        return _sampled_update(sd, *_held(sd)[:4])[0]
    return system


_INTEGRATOR_NAMES = {"z": "altitude", "psi": "heading", "x": "position_x", "y": "position_y"}
_LON = ("u", "w", "q", "theta")
_LAT = ("v", "p", "r", "phi")


def _open_loop_roots(cl, M0, states, n_air):
    """The roots at loop gain 0 (block triangular: airframe, then FCS) and their origins:
    (name, indices of the states whose participation identifies it)."""
    from ..linear.modes import modes
    T = cl.dt
    lam_a, vec_a = np.linalg.eig(M0[:n_air, :n_air])
    lam_f, vec_f = np.linalg.eig(M0[n_air:, n_air:])
    named = modes(cl.airframe)
    lon = [i for i in range(n_air) if states[i] in _LON]
    lat = [i for i in range(n_air) if states[i] in _LAT]
    integrators = [i for i in range(n_air) if states[i] in _INTEGRATOR_NAMES]
    origins = []
    for z in lam_a:
        s_ = (np.log(complex(z)) / T if z != 0 else -np.inf) if T else complex(z)
        dist = [min(abs(s_ - m.eigenvalue), abs(s_ - np.conj(m.eigenvalue))) for m in named]
        k = int(np.argmin(dist)) if dist else -1
        if k >= 0 and dist[k] <= 1e-6 * (1.0 + abs(s_)) and abs(s_) > 1e-9:
            m = named[k]
            family = lon if m.name.startswith(("short_period", "phugoid")) else lat
            origins.append((m.name, family))
        else:
            origins.append(("integrator", integrators))
    left = np.linalg.inv(vec_f).T if lam_f.size else np.zeros((0, 0))
    part = np.abs(left * vec_f)
    for k in range(lam_f.size):
        j = n_air + int(np.argmax(part[:, k]))
        origins.append((f"fcs:{states[j]}", [j]))
    # participation at gain 0 (block triangular: each block's own, zero in the other)
    n = len(states)
    p0 = np.zeros((n, n))
    with np.errstate(all="ignore"):
        p0[:n_air, :n_air] = np.abs(np.linalg.inv(vec_a).T * vec_a)
    p0[n_air:, n_air:] = part
    p0 = np.nan_to_num(p0 / np.maximum(p0.sum(axis=0, keepdims=True), 1e-300))
    return np.concatenate([lam_a, lam_f]), origins, [m.name for m in named], p0


def _follow(system, lam0, T=0.0):
    """The roots (and right eigenvectors) of system(1) in the order of lam0, the roots of
    system(0), each followed by continuity in the loop gain: a step is accepted when each
    root's nearest successor is unambiguous (moved less than 0.3 of its distance to any
    other root), else halved; where it stays ambiguous (two roots of decoupled motions
    crossing on the real axis) the eigenvectors' continuity decides.  Distances are taken
    in s (s = ln(z)/T for a discrete system, whose slow roots crowd z = 1), and not between
    roots that coincided at gain 0 (participation names those, :func:`_resolve`)."""
    from scipy.optimize import linear_sum_assignment
    g, step, lam = 0.0, 1.0 / 64.0, lam0.astype(complex)
    vec = None
    group = list(range(len(lam)))                 # union-find of mixed identities

    def root(i):
        while group[i] != i:
            i = group[i]
        return i

    def oscillatory(values):
        return np.abs(values.imag) > 1e-9 * (1.0 + np.abs(values))

    def in_s(values):
        if not T:
            return values
        with np.errstate(divide="ignore"):
            return np.log(np.where(values == 0, 1e-300, values)) / T

    start = np.abs(lam0[:, None] - lam0[None, :]) <= 1e-8 * (1.0 + np.abs(lam0))[:, None]
    for _ in range(5000):
        if g >= 1.0:
            break
        g_new = min(1.0, g + step)
        new, new_vec = np.linalg.eig(system(g_new))
        old_s, new_s = in_s(lam), in_s(new)
        cost = np.abs(old_s[:, None] - new_s[None, :])
        scale = 1e-9 * (1.0 + np.abs(old_s))
        gaps = np.abs(old_s[:, None] - old_s[None, :])
        gaps[(gaps <= scale[:, None]) | start] = np.inf   # coincident: participation decides
        sep = gaps.min(axis=1)
        rows, cols = linear_sum_assignment(cost)
        ambiguous = np.any(cost[rows, cols] > np.maximum(0.3 * sep, scale))
        if ambiguous and step > 1e-4:
            step /= 2.0
            continue
        if ambiguous and vec is not None:
            similar = np.abs(vec.conj().T @ new_vec) / np.outer(
                np.linalg.norm(vec, axis=0), np.linalg.norm(new_vec, axis=0))
            rows, cols = linear_sum_assignment(cost / (sep[:, None] + scale[:, None])
                                               - 10.0 * similar)
        before, after = oscillatory(lam), oscillatory(new[cols])
        for i in np.flatnonzero(before & ~after):  # a pair splits onto the real axis: which
            j = int(np.argmin(np.abs(lam - np.conj(lam[i]))))   # real root is which is
            group[root(i)] = root(j)              # not continuity's to tell
        lam, vec, g = new[cols], new_vec[:, cols], g_new
        step = min(2.0 * step, 0.125)
    if vec is None:
        lam, vec = np.linalg.eig(system(1.0))
    mixed = {}
    for i in range(len(lam)):
        mixed.setdefault(root(i), []).append(i)
    return lam, vec, [m for m in mixed.values() if len(m) > 1]


def _resolve(lam0, origins, part, states):
    """Each root's name: its origin's; among roots that coincided at gain 0 with different
    origins (the integrators at 0), participation assigns the names (Hungarian)."""
    from scipy.optimize import linear_sum_assignment
    n = len(lam0)
    names = [o[0] for o in origins]
    done = set()
    for i in range(n):
        if i in done:
            continue
        group = [j for j in range(n) if abs(lam0[j] - lam0[i]) <= 1e-8 * (1.0 + abs(lam0[i]))]
        done.update(group)
        candidates = []
        for j in group:
            name, keys = origins[j]
            if name == "integrator":
                candidates.extend((_INTEGRATOR_NAMES[states[k]], [k]) for k in keys
                                  if (_INTEGRATOR_NAMES[states[k]], [k]) not in candidates)
            else:
                candidates.append((name, keys))
        if len({c[0] for c in candidates}) < 2:
            continue
        score = np.array([[part[keys, j].sum() for _, keys in candidates] for j in group])
        rows, cols = linear_sum_assignment(-score)
        for r, c in zip(rows, cols):
            names[group[r]] = candidates[c][0]
    return names


def _unmix(names, mixed, p0, part):
    """Roots that met on the real axis, went round as a complex pair and split again: their
    names go by participation, each to the root whose participation overlaps most with that
    of the open-loop root the name belongs to (sum of the smaller share, state by state)."""
    from scipy.optimize import linear_sum_assignment
    for members in mixed:
        if len({names[i] for i in members}) < 2:
            continue
        overlap = np.array([[np.minimum(p0[:, a], part[:, b]).sum() for b in members]
                            for a in members])
        rows, cols = linear_sum_assignment(-overlap)
        given = [names[i] for i in members]
        for r, c in zip(rows, cols):
            names[members[c]] = given[r]


def _pair_name(a, b, origins, p, lam0, states):
    """A complex pair grown from two roots named differently: both airframe roots (roll and
    spiral) give the joined name, faster first; else the name whose states participate
    more."""
    keys = {o[0]: o[1] for o in origins}
    keys.update({_INTEGRATOR_NAMES[states[k]]: [k] for name, ks in origins
                 if name == "integrator" for k in ks})
    airframe = [n for n in (a, b) if not n.startswith("fcs:")]
    if len(airframe) == 2:
        speed = {o[0]: abs(l) for o, l in zip(origins, lam0)}
        first, second = sorted((a, b), key=lambda n: -speed.get(n, 0.0))
        return f"{first}_{second}"
    return max((a, b), key=lambda n: p[keys.get(n, [])].sum() if n in keys else 0.0)


def _numbered(found, order):
    """Modes in the order airframe (as the open-loop list ``order``), integrators, FCS
    (fastest first); a name given to several modes (a Dutch roll split into two real roots)
    gets _1, _2, ... fastest first."""
    from ..linear.modes import _mode
    rank = {name: k for k, name in enumerate(order)}

    def key(e):
        name = e[0]
        group = 2 if name.startswith("fcs:") else (1 if name in _INTEGRATOR_NAMES.values() else 0)
        return (group, rank.get(name, len(rank)) if group == 0 else 0, -abs(e[1]))
    found = sorted(found, key=key)
    count = {}
    for name, _, _ in found:
        count[name] = count.get(name, 0) + 1
    seen, out = {}, []
    for name, lam, vector in found:
        if count[name] > 1:
            seen[name] = seen.get(name, 0) + 1
            name = f"{name}_{seen[name]}"
        out.append(_mode(name, lam, vector))
    return out
