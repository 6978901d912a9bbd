"""A flight control system as a flat program that one compiled kernel runs, and the
closed-loop RK4 step and runs (single and batch) that fly it with :func:`eom.dynamics`.

No code is generated per FCS file: :mod:`flightdyn.fcs.program` packs sensors, blocks and
actuators into primitive operations (rows of ``prog``: ``[code, out, a, b, c, pf, ps, pm]``,
signal indices ``out``/``a``/``b``/``c``, offsets into the float parameters ``F``, into the
state vector ``X`` and into the discrete memory ``mem``), ordered so that every operation
reads signals already computed.  One operation, ``OP_AIRFRAME``, evaluates the airframe
with the surfaces set so far; channel reads after it see the accelerometer, alphadot, ...

The closed-loop state is ``X = [the 12 airframe states, the FCS's continuous states]``,
integrated by one classical RK4 step.  Discrete parts (discrete blocks, sample-and-hold,
delays, noise, rate limiters) change only in the first stage of a step (``step >= 0``), and
only at their sample instants (every ``m`` steps); between instants they hold.  Evaluation
is two passes: outputs in program order, then the continuous state derivatives and the
discrete-state updates (which need every signal).

``mode``: 0 = an RK4 stage without updates, 1 = the first stage of step ``step`` (updates
the discrete memory), 2 = steady state (memory elements pass their input through; discrete
blocks write their state residual ``z+ - z`` into ``mres``), used to initialise at a trim.

Reference counts: numba counts the references to every array it holds, one atomic
increment and decrement for each array argument of a call and each array variable an
inlined kernel introduces; the whole-airframe ``fcs_eval`` and the step around it were more
than 90 % of a closed-loop step's 263 atomic operations, and those operations about 45 % of
its time.  The kernels of the step itself allocate nothing, so they are compiled without
reference counting (``NORC``: numba's ``_nrt=False``; an allocation there is a compile
error): the arrays they see belong to the caller (``cl_run``, ``cl_integrate_one``), which
holds them for the whole run.
"""

from __future__ import annotations

import numpy as np

from .._jit import bind_prange, kernel
from . import eom
from ..disturbances.kernels import air_buffers, air_step
from .batch import (O_ALPHA_NB, O_BETA_NB, O_GAMMA, O_GAMMA_AIR, O_GAMMA_I, O_GS, O_TRACK, O_UG,
                    N_OUTPUT, sample_outputs, sample_time)
from .integrators import STATUS_GIMBAL, STATUS_NONFINITE, STATUS_OK, attitude_status
from .state import N_CONTROL, N_STATE

bind_prange(globals())        # numba.prange once numba is loaded (the parallel loop)

(OP_AIRFRAME, OP_CHANNEL, OP_COMMAND, OP_SUM, OP_PRODUCT, OP_TABLE, OP_SS, OP_DSS, OP_PID,
 OP_SAT, OP_DEADBAND, OP_RATELIM, OP_SWITCH, OP_DELAY, OP_NOISE, OP_SAMPLE, OP_QUANT,
 OP_ACT) = range(18)
ROW = 8                          # prog columns: code, out, a, b, c, pf, ps, pm
F_LOWER, F_UPPER, F_NOSE_BOOM, F_GAMMA = 0, 4, 8, 9
F_HEAD = 10                      # first operation parameter
INF = np.inf
# numba compiles a kernel once for each literal value a caller passes, and fcs_eval holds
# the whole airframe.  The RK4 stages without updates (three calls in four) pass literal
# mode and step, so that their compile drops the update code; the first stage and the steady
# evaluation pass int64/bool values and share one compile (three compiles before: 8-10 %
# slower closed-loop runs with a single one).
MODE_UPDATE, MODE_STEADY, ZERO = np.int64(1), np.int64(2), np.int64(0)
YES = np.bool_(True)
NORC = {"_nrt": False}           # no reference counting: kernels that allocate nothing


@kernel
def _mix(z):
    """splitmix64 finaliser (Steele, Lea & Flood 2014): a well-mixed 64-bit hash."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@kernel
def gauss(seed, stream, count):
    """A standard normal number that depends only on (seed, stream, count): counter-based,
    so noise does not depend on how a campaign is split into chunks or workers."""
    key = _mix(np.uint64(seed) ^ _mix(np.uint64(stream) + _mix(np.uint64(count))))
    z1 = _mix(key)
    z2 = _mix(z1)
    u1 = (float(z1 >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    u2 = (float(z2 >> np.uint64(11)) + 0.5) * 1.1102230246251565e-16
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


@kernel
def _clip(v, lo, hi):
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@kernel(**NORC)
def direct_channel(ch, X, ctrl, P):
    """A channel that depends on the state and the air only, evaluated without the airframe
    (for the reads an ideal actuator needs before the surfaces are known).  ``ctrl`` is the
    stage's controls vector: the turbulence and gusts behind its four surfaces (the
    disturbance vector, :mod:`flightdyn.disturbances.kernels`) are the air the airframe
    sees in the same stage, so the air-data channels here are air-relative as
    :func:`~flightdyn.dynamics.batch.sample_outputs` makes them."""
    if ch < N_STATE:
        return X[ch]
    air = eom.the_air(X, ctrl, P)
    o = N_STATE + N_CONTROL
    if O_UG <= ch < O_UG + 9:                    # u_g ... r_g, wind_n, wind_e, wind_d
        for j in range(9):
            if ch == O_UG + j:
                return air[j]
    vt, alpha, beta, rho, qbar, mach = eom.air_data(X[0] - air[0], X[1] - air[1],
                                                    X[2] - air[2], X[11], P)
    if ch == o:
        return vt
    if ch == o + 1:
        return alpha
    if ch == o + 2:
        return beta
    if ch == O_ALPHA_NB or ch == O_BETA_NB:     # air-relative, at the boom
        pa, qa, ra = X[3] - air[3], X[4] - air[4], X[5] - air[5]
        xn, yn, zn = P[eom.P_XNB], P[eom.P_YNB], P[eom.P_ZNB]
        vx = X[0] - air[0] + (qa * zn - ra * yn)
        vy = X[1] - air[1] + (ra * xn - pa * zn)
        vz = X[2] - air[2] + (pa * yn - qa * xn)
        if ch == O_ALPHA_NB:
            return np.arctan2(vz, vx)
        return np.arcsin(vy / np.sqrt(vx * vx + vy * vy + vz * vz))
    if ch == o + 7:
        return qbar
    if ch == o + 8:
        return mach
    sth, cth = np.sin(X[7]), np.cos(X[7])
    sph, cph = np.sin(X[6]), np.cos(X[6])
    hdot = X[0] * sth - X[1] * cth * sph - X[2] * cth * cph          # (27)
    if ch == O_GAMMA:
        return np.arcsin(min(max(hdot / vt, -1.0), 1.0))
    if ch == O_GAMMA_AIR:
        return np.arcsin(min(max((hdot + air[8]) / vt, -1.0), 1.0))
    if O_GS <= ch <= O_GAMMA_I:                 # ground speed, track, inertial gamma: (25)-(26)
        sps, cps = np.sin(X[8]), np.cos(X[8])
        u, v, w = X[0], X[1], X[2]
        xn_dot = (u * cps * cth + v * (cps * sth * sph - sps * cph)
                  + w * (cps * sth * cph + sps * sph))
        ye_dot = (u * sps * cth + v * (sps * sth * sph + cps * cph)
                  + w * (sps * sth * cph - cps * sph))
        gs = np.sqrt(xn_dot * xn_dot + ye_dot * ye_dot)
        if ch == O_GS:
            return gs
        if ch == O_TRACK:
            return np.arctan2(ye_dot, xn_dot)
        return np.arctan2(hdot, gs)
    return np.nan


@kernel(**NORC)
def fcs_eval(X, Xdot, ext, surf, P, F, prog, args, mem, mres, sig, outv, aux, mode, step,
             frac, dt, seed, nose_boom, gamma):
    """Evaluate the FCS program and the airframe at state X and externals ``ext`` (surface
    bases then commands): every signal into ``sig``, the airframe outputs into ``outv``,
    dX/dt into ``Xdot`` (module docstring for ``mode``, ``step`` and ``frac``).  ``surf``
    is the airframe's controls vector: the four surfaces, set here, then in turbulence and
    gusts the stage's disturbance vector, which the caller fills."""
    for c in range(N_CONTROL):
        surf[c] = _clip(ext[c], F[F_LOWER + c], F[F_UPPER + c])
    airframe_done = False
    n_ops = prog.shape[0]
    update = mode == 1
    steady = mode == 2
    for i in range(n_ops):
        code, out, a, b, c = prog[i, 0], prog[i, 1], prog[i, 2], prog[i, 3], prog[i, 4]
        pf, ps, pm = prog[i, 5], prog[i, 6], prog[i, 7]
        if code == OP_AIRFRAME:
            eom.dynamics(X, surf, P, Xdot, aux)
            sample_outputs(X, surf, Xdot, aux, P, outv, nose_boom, gamma)
            airframe_done = True
        elif code == OP_CHANNEL:
            if airframe_done:
                sig[out] = outv[a]
            elif a < N_STATE:                 # here, not in the call: states cost nothing
                sig[out] = X[a]
            else:
                sig[out] = direct_channel(a, X, surf, P)
        elif code == OP_COMMAND:
            sig[out] = ext[N_CONTROL + a]
        elif code == OP_SUM:
            acc = 0.0
            for j in range(b):
                acc += F[pf + j] * sig[args[a + j]]
            sig[out] = acc
        elif code == OP_PRODUCT:
            sig[out] = sig[a] * sig[b]
        elif code == OP_TABLE:
            u = sig[a]
            if u <= F[pf]:
                sig[out] = F[pf + b]
            elif u >= F[pf + b - 1]:
                sig[out] = F[pf + 2 * b - 1]
            else:
                j = 0
                while F[pf + j + 1] < u:
                    j += 1
                w = (u - F[pf + j]) / (F[pf + j + 1] - F[pf + j])
                sig[out] = F[pf + b + j] + w * (F[pf + b + j + 1] - F[pf + b + j])
        elif code == OP_SS:                # y = C x + D u  (F: A, B, C, D, row-major)
            n = b
            oc = pf + n * n + n
            y = F[oc + n] * sig[a]
            for j in range(n):
                y += F[oc + j] * X[ps + j]
            sig[out] = y
        elif code == OP_DSS:               # F: m, Ad, Bd, Cd, Dd; mem: z (n), held y
            n = b
            if update or steady:
                m = int(F[pf])
                if steady or step % m == 0:
                    oc = pf + 1 + n * n + n
                    y = F[oc + n] * sig[a]
                    for j in range(n):
                        y += F[oc + j] * mem[pm + j]
                    if steady:
                        sig[out] = y
                    else:
                        mem[pm + n] = y
            if not steady:
                sig[out] = mem[pm + n]
        elif code == OP_PID:               # F: kp, ki, kd, tau, lo, hi, kt; X: integral, filter
            e = sig[a]
            v = F[pf] * e + X[ps] + F[pf + 2] * (e - X[ps + 1]) / F[pf + 3]
            sig[out] = _clip(v, F[pf + 4], F[pf + 5])
            if c >= 0:
                sig[c] = 1.0 if sig[out] != v else 0.0
        elif code == OP_SAT:
            u = sig[a]
            sig[out] = _clip(u, F[pf], F[pf + 1])
            if c >= 0:
                sig[c] = 1.0 if sig[out] != u else 0.0
        elif code == OP_DEADBAND:
            u = sig[a]
            if u > F[pf + 1]:
                sig[out] = u - F[pf + 1]
            elif u < F[pf]:
                sig[out] = u - F[pf]
            else:
                sig[out] = 0.0 * u
        elif code == OP_RATELIM:           # F: rate, m; mem: held output
            u = sig[a]
            if steady:
                mem[pm] = u
            elif update:
                m = int(F[pf + 1])
                if step % m == 0:
                    limit = F[pf] * m * dt
                    move = u - mem[pm]
                    mem[pm] += _clip(move, -limit, limit)
                    if c >= 0:
                        sig[c] = 1.0 if move > limit or move < -limit else 0.0
            sig[out] = mem[pm]
        elif code == OP_SWITCH:
            sig[out] = sig[a] if sig[c] >= F[pf] else sig[b]
        elif code == OP_DELAY:             # F: delay in steps, buffer length; mem: head, buffer
            u = sig[a]
            length = int(F[pf + 1])
            if steady:
                for j in range(length):
                    mem[pm + 1 + j] = u
                mem[pm] = 0.0
                sig[out] = u
            else:
                if update:
                    head = (int(mem[pm]) + 1) % length
                    mem[pm] = head
                    mem[pm + 1 + head] = u
                s = F[pf] - frac
                if s <= 0.0:
                    sig[out] = u
                else:
                    head = int(mem[pm])
                    i0 = int(np.floor(s))
                    w = s - i0
                    y0 = mem[pm + 1 + (head - i0 + length) % length]
                    y1 = mem[pm + 1 + (head - i0 - 1 + length) % length]
                    sig[out] = (1.0 - w) * y0 + w * y1
        elif code == OP_NOISE:             # F: sigma, bias, m, stream; mem: held noise
            if update and F[pf] != 0.0:
                m = int(F[pf + 2])
                if step % m == 0:
                    mem[pm] = F[pf] * gauss(seed, int(F[pf + 3]), step // m)
            if steady:
                sig[out] = sig[a] + F[pf + 1]
            else:
                sig[out] = sig[a] + F[pf + 1] + mem[pm]
        elif code == OP_SAMPLE:            # F: m; mem: held value
            if steady:
                mem[pm] = sig[a]
            elif update and step % int(F[pf]) == 0:
                mem[pm] = sig[a]
            sig[out] = mem[pm]
        elif code == OP_QUANT:
            sig[out] = F[pf] * np.floor(sig[a] / F[pf] + 0.5)
        elif code == OP_ACT:               # F: k1, k2, rate, lo, hi; b: order; c: surface
            lo, hi = F[pf + 3], F[pf + 4]
            if b == 0:                    # ideal: ordered after its command
                cmd = ext[c] + sig[a]
                sig[out + 1] = cmd
                y = _clip(cmd, lo, hi)
                sig[out + 2] = 0.0
                sig[out + 3] = 1.0 if cmd != y else 0.0
            else:                         # position from the state; command in pass two
                y = _clip(X[ps], lo, hi)
            sig[out] = y
            surf[c] = y
    # Second pass: continuous state derivatives and discrete-state updates.
    for i in range(n_ops):
        code, out, a, b, c = prog[i, 0], prog[i, 1], prog[i, 2], prog[i, 3], prog[i, 4]
        pf, ps, pm = prog[i, 5], prog[i, 6], prog[i, 7]
        if code == OP_SS:
            n = b
            u = sig[a]
            for r in range(n):
                d = F[pf + n * n + r] * u
                for j in range(n):
                    d += F[pf + r * n + j] * X[ps + j]
                Xdot[ps + r] = d
        elif code == OP_DSS:
            if update or steady:
                n = b
                m = int(F[pf])
                if steady or step % m == 0:
                    u = sig[a]
                    for r in range(n):
                        z = F[pf + 1 + n * n + r] * u
                        for j in range(n):
                            z += F[pf + 1 + r * n + j] * mem[pm + j]
                        if steady:
                            mres[pm + r] = z - mem[pm + r]
                        else:
                            mres[pm + r] = z
                    if not steady:
                        for r in range(n):
                            mem[pm + r] = mres[pm + r]
        elif code == OP_PID:
            e = sig[a]
            tau = F[pf + 3]
            Xdot[ps + 1] = (e - X[ps + 1]) / tau
            v = F[pf] * e + X[ps] + F[pf + 2] * (e - X[ps + 1]) / tau
            y = sig[out]
            di = F[pf + 1] * e
            if F[pf + 6] > 0.0:                       # back-calculation anti-windup
                di += F[pf + 6] * (y - v)
            elif (v > F[pf + 5] and di > 0.0) or (v < F[pf + 4] and di < 0.0):
                di = 0.0 * di                         # clamping: hold the integral
            Xdot[ps] = di
        elif code == OP_ACT and b > 0:
            lo, hi = F[pf + 3], F[pf + 4]
            raw = ext[c] + sig[a]
            sig[out + 1] = raw
            cmd = _clip(raw, lo, hi)
            sig[out + 3] = 1.0 if raw != cmd and (sig[out] <= lo or sig[out] >= hi) else 0.0
            rate = F[pf + 2]
            if b == 1:
                d = F[pf] * (cmd - X[ps])
                dl = _clip(d, -rate, rate)
                Xdot[ps] = dl
                sig[out + 2] = 1.0 if dl != d else 0.0
            else:                                     # x1' = v, x2' = wn^2 (cmd - x1) - 2 zeta wn v
                wn, zeta = F[pf], F[pf + 1]
                v = _clip(X[ps + 1], -rate, rate)
                acc = wn * wn * (cmd - X[ps]) - 2.0 * zeta * wn * v
                if (X[ps + 1] >= rate and acc > 0.0) or (X[ps + 1] <= -rate and acc < 0.0):
                    acc = 0.0 * acc
                Xdot[ps] = v
                Xdot[ps + 1] = acc
                sig[out + 2] = 1.0 if v != X[ps + 1] else 0.0


@kernel(**NORC)
def inputs_at(row, dt, base, chan, lo, hi, level, dense, gain, out):
    """Externals of one aircraft at control sample ``row`` (three per step): base (trim
    surfaces, command trim values) + active segments + gain * shared dense history."""
    t = sample_time(row, dt)
    n = out.shape[0]
    for c in range(n):
        out[c] = base[c]
    for m in range(chan.shape[0]):
        if chan[m] >= 0 and lo[m] <= t and t < hi[m]:
            out[chan[m]] += level[m]
    if dense.shape[0] > 1:
        for c in range(n):
            out[c] += gain[c] * dense[row, c]


@kernel(**NORC)
def cl_rk4_step(X, e0, eh, e1, P, F, prog, args, mem, mres, sig, outv, aux, S, dt,
                step, seed, nose_boom, gamma, k1, k2, k3, k4, tmp, out, sig_s, outv_s,
                nose_boom0, gamma0):
    """One closed-loop RK4 step: the first stage updates the discrete memory (step
    ``step``) and leaves that stage's signals in ``sig`` and airframe outputs in ``outv``
    (the later stages use the scratch ``sig_s``, ``outv_s``); ``nose_boom0`` and
    ``gamma0`` ask the first stage for the nose-boom and flight-path channels
    (:func:`~flightdyn.dynamics.batch.sample_outputs`), ``nose_boom`` and ``gamma`` the
    later ones.  The rows of ``S`` are the controls vectors of the stages at t_k,
    t_k + dt/2 and t_(k+1): the surfaces go there, behind them the disturbance vectors of
    those instants in turbulence and gusts (four entries each in steady air).  One 2-D
    array, not three: three array arguments made the still-air closed loop 10-13 % slower
    (docs/performance.md)."""
    n = X.shape[0]
    s0, sh, s1 = S[0], S[1], S[2]
    fcs_eval(X, k1, e0, s0, P, F, prog, args, mem, mres, sig, outv, aux, MODE_UPDATE, step, 0.0,
             dt, seed, nose_boom0, gamma0)
    for i in range(n):
        tmp[i] = X[i] + 0.5 * dt * k1[i]
    fcs_eval(tmp, k2, eh, sh, P, F, prog, args, mem, mres, sig_s, outv_s, aux, 0,
             -1, 0.5, dt, seed, nose_boom, gamma)
    for i in range(n):
        tmp[i] = X[i] + 0.5 * dt * k2[i]
    fcs_eval(tmp, k3, eh, sh, P, F, prog, args, mem, mres, sig_s, outv_s, aux, 0,
             -1, 0.5, dt, seed, nose_boom, gamma)
    for i in range(n):
        tmp[i] = X[i] + dt * k3[i]
    fcs_eval(tmp, k4, e1, s1, P, F, prog, args, mem, mres, sig_s, outv_s, aux, 0,
             -1, 1.0, dt, seed, nose_boom, gamma)
    for i in range(n):
        out[i] = X[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel(**NORC)
def _advance(X, nxt):
    """Take the step: X <- nxt; its status (gimbal lock, or a non-finite state)."""
    theta = X[7]
    for i in range(X.shape[0]):
        X[i] = nxt[i]
    if attitude_status(theta, X[7]) != STATUS_OK:
        return STATUS_GIMBAL
    for i in range(X.shape[0]):
        if not np.isfinite(X[i]):
            return STATUS_NONFINITE
    return STATUS_OK


@kernel
def cl_run(X0, ext, dist, P, F, prog, args, mem, dt, n_steps, save_every, step0, seed, n_sig,
           records):
    """Integrate ``n_steps`` closed-loop steps from X0 (``ext``: 3 rows per step plus the
    final one; ``dist`` the disturbance vectors of the same rows, turbulence and gusts,
    or no columns in steady air); every ``save_every``-th step's outputs (airframe
    channels, then every FCS signal) go into ``records``.  Returns (status, steps done,
    final X); ``mem`` is updated in place so that runs can be continued."""
    n = X0.shape[0]
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tmp, nxt = np.empty(n), np.empty(n)
    mres = np.empty(mem.shape[0])
    sig = np.zeros(n_sig)
    outv = np.empty(N_OUTPUT)
    sig_s = np.zeros(n_sig)
    outv_s = np.empty(N_OUTPUT)
    aux = np.empty(eom.N_AUX)
    nd = dist.shape[1]
    S = np.empty((3, N_CONTROL + nd))
    X = X0.copy()
    nose_boom, gamma = _fcs_reads_costly(prog)
    status = STATUS_OK
    done = n_steps
    for k in range(n_steps):
        j = step0 + k
        c = 3 * k
        for m in range(nd):
            S[0, N_CONTROL + m] = dist[c, m]
            S[1, N_CONTROL + m] = dist[c + 1, m]
            S[2, N_CONTROL + m] = dist[c + 2, m]
        cl_rk4_step(X, ext[c], ext[c + 1], ext[c + 2], P, F, prog, args, mem, mres, sig, outv,
                    aux, S, dt, j, seed, nose_boom, gamma, k1, k2, k3, k4, tmp, nxt,
                    sig_s, outv_s, YES, YES)
        if j % save_every == 0:
            _record(records[j // save_every], outv, sig)
        step_st = _advance(X, nxt)
        if step_st != STATUS_OK:
            status, done = step_st, k + 1
            break
    return status, done, X


@kernel
def cl_sample(X, e, d, P, F, prog, args, mem, dt, step, seed, n_sig, row):
    """The outputs at X (first stage of step ``step``: discrete memory updated there) in
    the disturbance vector ``d`` (no entries in steady air)."""
    n = X.shape[0]
    xdot = np.empty(n)
    sig = np.zeros(n_sig)
    outv = np.empty(N_OUTPUT)
    aux = np.empty(eom.N_AUX)
    surf = np.empty(N_CONTROL + d.shape[0])
    for m in range(d.shape[0]):
        surf[N_CONTROL + m] = d[m]
    mres = np.empty(mem.shape[0])
    fcs_eval(X, xdot, e, surf, P, F, prog, args, mem, mres, sig, outv, aux, MODE_UPDATE, step,
             0.0, dt, seed, YES, YES)
    _record(row, outv, sig)


@kernel
def fcs_steady(X, e, P, F, prog, args, mem, mres, sig, outv, xdot):
    """Steady-state evaluation (mode 2) for the trim initialisation."""
    aux = np.empty(eom.N_AUX)
    surf = np.empty(N_CONTROL)
    fcs_eval(X, xdot, e, surf, P, F, prog, args, mem, mres, sig, outv, aux, MODE_STEADY, ZERO,
             0.0, 1.0, ZERO, YES, YES)


@kernel(**NORC)
def _record(row, outv, sig):
    for j in range(N_OUTPUT):
        row[j] = outv[j]
    for j in range(sig.shape[0]):
        row[N_OUTPUT + j] = sig[j]


@kernel
def cl_integrate_one(i, X0, P, F, prog, args, mem0, base, chan, lo, hi, level, dense, gain,
                     dt, n_steps, seeds, n_sig, record_every, record_channels, tracked,
                     records, minimum, maximum, final, status, steps):
    """Aircraft i of a closed-loop batch (the batch kernel's bookkeeping, batch.py); in
    turbulence and gusts its air advances as in the open-loop batch, from the seed of its
    own air block (:func:`flightdyn.disturbances.kernels.air_step`)."""
    n = X0.shape[1]
    n_ext = base.shape[1]
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    tmp, nxt = np.empty(n), np.empty(n)
    mem = mem0[i].copy()
    mres = np.empty(mem.shape[0])
    sig = np.zeros(n_sig)
    outv = np.empty(N_OUTPUT)
    sig_s = np.zeros(n_sig)
    outv_s = np.empty(N_OUTPUT)
    aux = np.empty(eom.N_AUX)
    row = np.empty(N_OUTPUT + n_sig)
    e0, eh, e1 = np.empty(n_ext), np.empty(n_ext), np.empty(n_ext)
    X = X0[i].copy()
    Pi, Fi = P[i], F[i]
    # Turbulence and gusts: the disturbance vector behind the surfaces (disturbances.kernels)
    o_air = int(Pi[eom.P_AIR])
    gusty, nc, z, zh, ze = air_buffers(Pi, o_air, N_CONTROL)
    S = np.empty((3, nc))
    s0, sh, s1 = S[0], S[1], S[2]
    b_i, ci, lo_i, hi_i, lev_i, g_i = base[i], chan[i], lo[i], hi[i], level[i], gain[i]
    mn, mx = minimum[i], maximum[i]
    n_rows = records.shape[1]
    seed = seeds[i]
    nose_boom, gamma = _fcs_reads_costly(prog)          # the later RK4 stages
    nose_boom0, gamma0 = nose_boom, gamma                # the first: outputs too
    for m in range(tracked.shape[0]):
        nose_boom0, gamma0 = _costly(tracked[m], nose_boom0, gamma0)
    for m in range(record_channels.shape[0]):
        nose_boom0, gamma0 = _costly(record_channels[m], nose_boom0, gamma0)
    st = STATUS_OK
    done = n_steps
    for k in range(n_steps):
        inputs_at(3 * k, dt, b_i, ci, lo_i, hi_i, lev_i, dense, g_i, e0)
        inputs_at(3 * k + 1, dt, b_i, ci, lo_i, hi_i, lev_i, dense, g_i, eh)
        inputs_at(3 * k + 2, dt, b_i, ci, lo_i, hi_i, lev_i, dense, g_i, e1)
        if gusty:
            _air_step(Pi, o_air, z, k, dt, s0, sh, s1, zh, ze)
        cl_rk4_step(X, e0, eh, e1, Pi, Fi, prog, args, mem, mres, sig, outv, aux, S,
                    dt, k, seed, nose_boom, gamma, k1, k2, k3, k4, tmp, nxt, sig_s, outv_s,
                    nose_boom0, gamma0)
        _record(row, outv, sig)
        _track(row, tracked, mn, mx, k == 0)
        if k % record_every == 0 and k // record_every < n_rows:
            for m in range(record_channels.shape[0]):
                records[i, k // record_every, m] = row[record_channels[m]]
        step_st = _advance(X, nxt)
        if step_st != STATUS_OK:
            st, done = step_st, k + 1
            break
    inputs_at(3 * done, dt, b_i, ci, lo_i, hi_i, lev_i, dense, g_i, e0)
    if gusty and done == 0:             # the air at t = 0; else at t_done, the last stage's
        _air_step(Pi, o_air, z, 0, dt, s1, sh, sh, zh, ze)
    fcs_eval(X, k1, e0, s1, Pi, Fi, prog, args, mem, mres, sig, outv, aux, MODE_UPDATE, done,
             0.0, dt, seed, YES, YES)
    _record(row, outv, sig)
    _track(row, tracked, mn, mx, n_steps == 0)
    if done % record_every == 0 and done // record_every < n_rows:
        for m in range(record_channels.shape[0]):
            records[i, done // record_every, m] = row[record_channels[m]]
    for j in range(row.shape[0]):
        final[i, j] = row[j]
    status[i] = st
    steps[i] = done


@kernel(**NORC)
def _air_step(P, o, z, k, dt, s0, sh, s1, zh, ze):
    """:func:`flightdyn.disturbances.kernels.air_step` into the disturbance entries of the
    stages' controls vectors (behind the surfaces), outside the batch loop's body."""
    air_step(P, o, z, k, dt, s0, sh, s1, zh, ze, N_CONTROL)


@kernel(**NORC)
def _costly(j, nose_boom, gamma):
    """(nose_boom, gamma) or'ed with whether channel j is a nose-boom angle or a flight-path
    channel, which :func:`~flightdyn.dynamics.batch.sample_outputs` computes (transcendental
    calls) only on request."""
    return (nose_boom or j == O_ALPHA_NB or j == O_BETA_NB,
            gamma or j == O_GAMMA or O_GS <= j <= O_GAMMA_I)


@kernel(**NORC)
def _fcs_reads_costly(prog):
    """Whether the FCS reads a nose-boom angle or a flight-path channel from the airframe's
    outputs (in every RK4 stage, then)."""
    nose_boom, gamma = False, False
    for i in range(prog.shape[0]):
        if prog[i, 0] == OP_CHANNEL:
            nose_boom, gamma = _costly(prog[i, 2], nose_boom, gamma)
    return nose_boom, gamma


@kernel(**NORC)
def _track(row, tracked, lo, hi, first):
    for m in range(tracked.shape[0]):
        j = tracked[m]
        v = row[j]
        if first or v < lo[j]:
            lo[j] = v
        if first or v > hi[j]:
            hi[j] = v


@kernel(nogil=True, parallel=True)
def cl_batch_parallel(X0, P, F, prog, args, mem0, base, chan, lo, hi, level, dense, gain, dt,
                      n_steps, seeds, n_sig, record_every, record_channels, tracked, records,
                      minimum, maximum, final, status, steps):
    """Every aircraft of a closed-loop batch, parallel over aircraft."""
    # prange's index is unsigned: as an int64 one compile of cl_integrate_one serves both loops
    for i in prange(X0.shape[0]):
        cl_integrate_one(np.int64(i), X0, P, F, prog, args, mem0, base, chan, lo, hi, level,
                         dense, gain, dt, n_steps, seeds, n_sig, record_every, record_channels,
                         tracked, records, minimum, maximum, final, status, steps)


@kernel(nogil=True)
def cl_batch_serial(X0, P, F, prog, args, mem0, base, chan, lo, hi, level, dense, gain, dt,
                    n_steps, seeds, n_sig, record_every, record_channels, tracked, records,
                    minimum, maximum, final, status, steps):
    """Every aircraft of a closed-loop batch on the calling thread (releases the GIL)."""
    for i in range(X0.shape[0]):
        cl_integrate_one(i, X0, P, F, prog, args, mem0, base, chan, lo, hi, level, dense, gain,
                         dt, n_steps, seeds, n_sig, record_every, record_channels, tracked,
                         records, minimum, maximum, final, status, steps)

