"""The one compiled kernel every DAVE-ML model runs: an interpreter of the flat program
:mod:`flightdyn.daveml.program` packs into a float64 array.

A program is straight-line code over registers (one per variable and per intermediate
value): ``n_ops`` instructions of ``OP_WIDTH`` numbers ``[opcode, out, a, b, c, d, e, f]``,
already in dependency order.  Table lookups are split as S-119 suggests: a breakpoint
lookup (``OP_LOOKUP``: interval index and fraction of one input in one breakpoint set,
with the function's limits, extrapolation and interpolation) shared by every table over
that set, then the table's interpolation from those (``OP_TABLE1``, ``OP_TABLE2``,
``OP_TABLEN``).  A table interpolation, multiply-add or division whose value feeds one
multiply-add is fused with it into one instruction (``OP_FUSED`` ...: the interpreter
costs per instruction, not per flop).  The registers take the type of the inputs, so the
kernel is complex-step safe: comparisons, ``abs``, ``min``/``max``, ``floor`` and the
lookups branch on real parts and carry the perturbation through the arithmetic.

Program block layout, offsets from its start ``p``: ``[n_regs, n_ops, init offset, ops
offset, data...]``; ``K[p + init : p + init + n_regs]`` are the registers' initial values
(constants, defaults of inputs).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, on_numba_import
from ..atmosphere import density_and_sound_speed, isa_density_altitude

OP_WIDTH = 8
PR_NREGS, PR_NOPS, PR_INIT, PR_OPS = range(4)
PR_HEADER = 4

(OP_COPY, OP_ADD, OP_SUB, OP_MUL, OP_DIV, OP_NEG, OP_POW, OP_ABS, OP_SIN, OP_COS, OP_TAN,
 OP_ASIN, OP_ACOS, OP_ATAN, OP_ATAN2, OP_EXP, OP_LN, OP_SINH, OP_COSH, OP_TANH, OP_FLOOR,
 OP_CEIL, OP_MIN, OP_MAX, OP_LT, OP_LE, OP_GT, OP_GE, OP_EQ, OP_NE, OP_AND, OP_OR, OP_XOR,
 OP_NOT, OP_SELECT, OP_QUOTIENT, OP_REM, OP_LOOKUP, OP_TABLE1, OP_TABLE2,
 OP_TABLEN, OP_MULADD) = range(42)
# Fused pairs: a producer (TABLE1, TABLE2, MULADD or DIV: its own fields from j + 1, its
# value v written to its register) followed by the multiply-add that reads v once: [...,
# x, y, out] in the last three fields, out = v * x + y ("as factor") or x * y + v ("as
# addend").
OP_FUSED = 42
(OP_TABLE1_FACTOR, OP_TABLE1_ADDEND, OP_TABLE2_FACTOR, OP_TABLE2_ADDEND, OP_MULADD_FACTOR,
 OP_MULADD_ADDEND, OP_DIV_FACTOR, OP_DIV_ADDEND) = range(OP_FUSED, OP_FUSED + 8)

# Subscripts go through unsigned integers: numba then skips the negative-index wraparound
# (a sign test and fix-up per subscript), which took a third of the interpreter's time.
ix = np.uint64
# The interpreter and the real-valued block kernels allocate nothing: compiled without
# reference counting (numba's ``_nrt=False``; an allocation there is a compile error), the
# arrays they see are held by their callers.
NORC = {"_nrt": False}

# lookup modes: extrapolation below (1) and above (2) the breakpoints, and interpolation
LOOK_EXTRAP_LO, LOOK_EXTRAP_HI = 1, 2
LOOK_FLOOR, LOOK_CEIL, LOOK_NEAREST = 4, 8, 16


@kernel
def _truth(x):
    return 1.0 if x.real != 0.0 else 0.0


@kernel(inline="always")          # array arguments cost reference counts per call
def _lookup(K, bp, n, lo, hi, mode, x):
    """(fraction t, interval k) of x in the n breakpoints at K[bp]: linear weights t on node
    k + 1 and 1 - t on node k.  x is limited to [lo, hi], and to the breakpoints on a side
    that does not extrapolate; floor, ceiling and nearest give t = 0 or 1 (no slope)."""
    z = 0.0 * x
    if x.real < lo:
        x = lo + z
    if x.real > hi:
        x = hi + z
    first, last = K[ix(bp)], K[ix(bp + n - 1)]
    if x.real < first and not (mode & LOOK_EXTRAP_LO):
        x = first + z
    if x.real > last and not (mode & LOOK_EXTRAP_HI):
        x = last + z
    a = 0
    b = n - 1
    while b - a > 1:
        mid = (a + b) // 2
        if K[ix(bp + mid)] <= x.real:
            a = mid
        else:
            b = mid
    t = (x - K[ix(bp + a)]) / (K[ix(bp + a + 1)] - K[ix(bp + a)])
    if mode & (LOOK_FLOOR | LOOK_CEIL | LOOK_NEAREST):
        tr = t.real
        if mode & LOOK_FLOOR:
            tr = 1.0 if tr >= 1.0 else 0.0
        elif mode & LOOK_CEIL:
            tr = 0.0 if tr <= 0.0 else 1.0
        else:
            tr = 1.0 if tr >= 0.5 else 0.0
        t = tr + z
    return t, float(a)


@kernel(**NORC)
def _table_n(K, p, desc, regs):
    """Multilinear interpolation over any number of dimensions: descriptor at K[p + desc]
    = [n_dims, data offset, (lookup register, stride) per dimension]."""
    nd = int(K[ix(p + desc)])
    data = p + int(K[ix(p + desc + 1)])
    z = 0.0 * regs[ix(0)]
    acc = z
    for corner in range(1 << nd):
        w = 1.0 + z
        idx = 0
        for d in range(nd):
            reg = int(K[ix(p + desc + 2 + 2 * d)])
            stride = int(K[ix(p + desc + 3 + 2 * d)])
            t = regs[ix(reg)]
            k = int(regs[ix(reg + 1)].real)
            if (corner >> d) & 1:
                w = w * t
                idx += (k + 1) * stride
            else:
                w = w * (1.0 - t)
                idx += k * stride
        acc = acc + w * K[ix(data + idx)]
    return acc


@kernel(inline="always")
def _table1(K, p, j, regs):
    """[op, out, lookup, data]: linear interpolation in one dimension."""
    a = int(K[ix(j + 2)])
    t = regs[ix(a)]
    d = p + int(K[ix(j + 3)]) + int(regs[ix(a + 1)].real)
    return K[ix(d)] + t * (K[ix(d + 1)] - K[ix(d)])


@kernel(inline="always")
def _table2(K, p, j, regs):
    """[op, out, lookup 0, lookup 1, data]: bilinear; the row length K[p + data - 1]."""
    a = int(K[ix(j + 2)])
    b = int(K[ix(j + 3)])
    data = p + int(K[ix(j + 4)])
    n1 = int(K[ix(data - 1)])
    t0, t1 = regs[ix(a)], regs[ix(b)]
    d = data + int(regs[ix(a + 1)].real) * n1 + int(regs[ix(b + 1)].real)
    v0 = K[ix(d)] + t1 * (K[ix(d + 1)] - K[ix(d)])
    v1 = K[ix(d + n1)] + t1 * (K[ix(d + n1 + 1)] - K[ix(d + n1)])
    return v0 + t0 * (v1 - v0)


@kernel(inline="always")
def _muladd(K, j, regs):
    """[op, out, a, b, c]: a * b + c."""
    return (regs[ix(int(K[ix(j + 2)]))] * regs[ix(int(K[ix(j + 3)]))]
            + regs[ix(int(K[ix(j + 4)]))])


@kernel(**NORC)
def run_program(K, p, regs):
    """Execute the program at K[p] on ``regs`` (initialised and with its inputs set)."""
    n_ops = int(K[ix(p + PR_NOPS)])
    base = p + int(K[ix(p + PR_OPS)])
    for i in range(n_ops):
        j = base + OP_WIDTH * i
        op = int(K[ix(j)])
        out = int(K[ix(j + 1)])
        a = int(K[ix(j + 2)])
        if op == OP_MULADD:       # a * b + c: the sums of products aerodynamic models are
            regs[ix(out)] = _muladd(K, j, regs)
        elif op >= OP_FUSED:      # a producer's value v, then v * x + y or x * y + v
            if op <= OP_TABLE1_ADDEND:
                v = _table1(K, p, j, regs)
            elif op <= OP_TABLE2_ADDEND:
                v = _table2(K, p, j, regs)
            elif op <= OP_MULADD_ADDEND:
                v = _muladd(K, j, regs)
            else:
                v = regs[ix(a)] / regs[ix(int(K[ix(j + 3)]))]
            regs[ix(out)] = v
            x, y = regs[ix(int(K[ix(j + 5)]))], regs[ix(int(K[ix(j + 6)]))]
            if (op - OP_FUSED) & 1:
                regs[ix(int(K[ix(j + 7)]))] = x * y + v
            else:
                regs[ix(int(K[ix(j + 7)]))] = v * x + y
        elif op == OP_TABLE1:
            regs[ix(out)] = _table1(K, p, j, regs)
        elif op == OP_TABLE2:
            regs[ix(out)] = _table2(K, p, j, regs)
        elif op == OP_MUL:
            regs[ix(out)] = regs[ix(a)] * regs[ix(int(K[ix(j + 3)]))]
        elif op == OP_ADD:
            regs[ix(out)] = regs[ix(a)] + regs[ix(int(K[ix(j + 3)]))]
        elif op == OP_LOOKUP:     # [op, out, input, breakpoints, n, limits, mode]
            lim = p + int(K[ix(j + 5)])
            t, k = _lookup(K, p + int(K[ix(j + 3)]), int(K[ix(j + 4)]), K[ix(lim)], K[ix(lim + 1)],
                           int(K[ix(j + 6)]), regs[ix(a)])
            regs[ix(out)] = t
            regs[ix(out + 1)] = k + 0.0 * t
        elif op == OP_SUB:
            regs[ix(out)] = regs[ix(a)] - regs[ix(int(K[ix(j + 3)]))]
        elif op == OP_DIV:
            regs[ix(out)] = regs[ix(a)] / regs[ix(int(K[ix(j + 3)]))]
        elif op == OP_NEG:
            regs[ix(out)] = -regs[ix(a)]
        elif op == OP_COPY:
            regs[ix(out)] = regs[ix(a)]
        elif op == OP_SELECT:
            if regs[ix(a)].real != 0.0:
                regs[ix(out)] = regs[ix(int(K[ix(j + 3)]))]
            else:
                regs[ix(out)] = regs[ix(int(K[ix(j + 4)]))]
        elif op == OP_POW:
            y = regs[ix(int(K[ix(j + 3)]))]
            if y.real == 2.0 and y.imag == 0.0:
                regs[ix(out)] = regs[ix(a)] * regs[ix(a)]
            else:
                regs[ix(out)] = regs[ix(a)] ** y
        elif op == OP_ABS:
            x = regs[ix(a)]
            regs[ix(out)] = -x if x.real < 0.0 else x
        elif op == OP_MIN:
            x, y = regs[ix(a)], regs[ix(int(K[ix(j + 3)]))]
            regs[ix(out)] = y if y.real < x.real else x
        elif op == OP_MAX:
            x, y = regs[ix(a)], regs[ix(int(K[ix(j + 3)]))]
            regs[ix(out)] = y if y.real > x.real else x
        elif op <= OP_NOT:
            regs[ix(out)] = _scalar_op(op, regs[ix(a)], regs[ix(int(K[ix(j + 3)]))]) + 0.0 * regs[ix(a)]
        elif op == OP_TABLEN:
            regs[ix(out)] = _table_n(K, p, a, regs)
        else:          # OP_QUOTIENT, OP_REM: x / y truncated toward zero, and the rest
            x, y = regs[ix(a)], regs[ix(int(K[ix(j + 3)]))]
            r = (x / y).real
            n = np.floor(r) if r >= 0.0 else np.ceil(r)
            regs[ix(out)] = n + 0.0 * x if op == OP_QUOTIENT else x - y * n


@kernel
def _scalar_op(op, x, y):
    """The rarer operations (one argument x, or two)."""
    if op == OP_SIN:
        return np.sin(x)
    if op == OP_COS:
        return np.cos(x)
    if op == OP_TAN:
        return np.tan(x)
    if op == OP_ASIN:
        return np.arcsin(x)
    if op == OP_ACOS:
        return np.arccos(x)
    if op == OP_ATAN:
        return np.arctan(x)
    if op == OP_ATAN2:               # complex-step safe: atan(y/x) plus the real quadrant
        base = np.arctan2(x.real, y.real)
        if y.real == 0.0:
            return base + 0.0 * x
        return base + (np.arctan(x / y) - np.arctan(x.real / y.real))
    if op == OP_EXP:
        return np.exp(x)
    if op == OP_LN:
        return np.log(x)
    if op == OP_SINH:
        return np.sinh(x)
    if op == OP_COSH:
        return np.cosh(x)
    if op == OP_TANH:
        return np.tanh(x)
    if op == OP_FLOOR:
        return np.floor(x.real) + 0.0 * x
    if op == OP_CEIL:
        return np.ceil(x.real) + 0.0 * x
    if op == OP_LT:
        return (1.0 if x.real < y.real else 0.0) + 0.0 * x
    if op == OP_LE:
        return (1.0 if x.real <= y.real else 0.0) + 0.0 * x
    if op == OP_GT:
        return (1.0 if x.real > y.real else 0.0) + 0.0 * x
    if op == OP_GE:
        return (1.0 if x.real >= y.real else 0.0) + 0.0 * x
    if op == OP_EQ:
        return (1.0 if x.real == y.real else 0.0) + 0.0 * x
    if op == OP_NE:
        return (1.0 if x.real != y.real else 0.0) + 0.0 * x
    if op == OP_AND:
        return _truth(x) * _truth(y) + 0.0 * x
    if op == OP_OR:
        return max(_truth(x), _truth(y)) + 0.0 * x
    if op == OP_XOR:
        return abs(_truth(x) - _truth(y)) + 0.0 * x
    return 1.0 - _truth(x) + 0.0 * x          # OP_NOT


# ---------------------------------------------------------------------------------------
# A program bound to flightdyn's channels: the aerodynamic and propulsion blocks in P.
#
# Block layout, offsets from its start o: [force-axes code, moment-axes code, program
# offset, n_inputs, inputs offset, needs altitude / sound speed, 6 output registers (-1:
# none), 6 output scales (to SI), moment-transfer flag, CM position wrt the moment
# reference (3, m, body axes), register area offset (n_regs + N_CHANNEL_REGS long)];
# inputs are (register, channel, scale) triples: the register gets scale * channel (SI to
# the model's units, with the map's sign).

CHANNELS = ("vt", "alpha", "beta", "p", "q", "r", "da", "de", "dr", "throttle", "mach",
            "rho", "qbar", "h", "a")
(CH_VT, CH_ALPHA, CH_BETA, CH_P, CH_Q, CH_R, CH_DA, CH_DE, CH_DR, CH_THROTTLE, CH_MACH,
 CH_RHO, CH_QBAR, CH_H, CH_A) = range(len(CHANNELS))
(B_FORCE, B_MOMENT, B_PROGRAM, B_NIN, B_IN, B_AIR, B_OUT) = range(7)
B_SCALE = B_OUT + 6
B_TRANSFER = B_SCALE + 6
B_CM = B_TRANSFER + 1
B_REGS = B_CM + 3        # offset of the register area real-valued evaluations run in
B_HEADER = B_REGS + 1
# The channels' values sit behind the program's registers, in CHANNELS order, where the
# input map reads them: plain loads (indexing a tuple of them by a run-time channel number
# compiled to a jump per input, which the processor mispredicts).
N_CHANNEL_REGS = len(CHANNELS)


@kernel(inline="always")
def _registers_real(K, o):
    """The block's own register area in K (registers, then the channel area), initialised
    by the packing: the constants there are never written, every other register is written
    before it is read."""
    pr = o + int(K[ix(o + B_PROGRAM)])
    area = o + int(K[ix(o + B_REGS)])
    return K[area:area + int(K[ix(pr + PR_NREGS)]) + N_CHANNEL_REGS]


@kernel(inline="always")
def _registers_step(K, o, z):
    """A fresh complex copy of the initial registers (complex step; z is the inputs'
    complex zero)."""
    pr = o + int(K[ix(o + B_PROGRAM)])
    init = pr + int(K[ix(pr + PR_INIT)])
    n = int(K[ix(pr + PR_NREGS)])
    regs = np.zeros(n + N_CHANNEL_REGS, dtype=np.complex128)
    regs[:n] = K[init:init + n] + z
    return regs


@kernel(inline="always")     # into the block kernels: a call of its own cost a fifth of a block
def block_outputs(K, o, regs, vt, alpha, beta, p, q, r, da, de, dr, throttle, mach, rho, h,
                  a):
    """The six mapped outputs of the block at K[o], in SI, for the given channels, run in
    the registers ``regs`` (h and a, the ISA altitude and speed of sound at density rho,
    are read only by a block that needs them: see :func:`_air`)."""
    z = 0.0 * (vt + alpha + beta + p + q + r + da + de + dr + throttle + mach + rho)
    pr = o + int(K[ix(o + B_PROGRAM)])
    c = int(K[ix(pr + PR_NREGS)])                 # the channel area, in CHANNELS order
    regs[ix(c + CH_VT)] = vt + z
    regs[ix(c + CH_ALPHA)] = alpha + z
    regs[ix(c + CH_BETA)] = beta + z
    regs[ix(c + CH_P)] = p + z
    regs[ix(c + CH_Q)] = q + z
    regs[ix(c + CH_R)] = r + z
    regs[ix(c + CH_DA)] = da + z
    regs[ix(c + CH_DE)] = de + z
    regs[ix(c + CH_DR)] = dr + z
    regs[ix(c + CH_THROTTLE)] = throttle + z
    regs[ix(c + CH_MACH)] = mach + z
    regs[ix(c + CH_RHO)] = rho + z
    regs[ix(c + CH_QBAR)] = 0.5 * rho * vt * vt + z
    regs[ix(c + CH_H)] = h + z
    regs[ix(c + CH_A)] = a + z
    j = o + int(K[ix(o + B_IN)])
    for i in range(int(K[ix(o + B_NIN)])):
        regs[ix(int(K[ix(j)]))] = K[ix(j + 2)] * regs[ix(c + int(K[ix(j + 1)]))]
        j += 3
    run_program(K, pr, regs)
    return (_out(K, o, 0, regs, z), _out(K, o, 1, regs, z), _out(K, o, 2, regs, z),
            _out(K, o, 3, regs, z), _out(K, o, 4, regs, z), _out(K, o, 5, regs, z))


@kernel(inline="always")
def _air(rho):
    """(altitude, speed of sound) of the ISA at density rho: the density altitude."""
    h = isa_density_altitude(rho)
    return h, density_and_sound_speed(h)[1]


@kernel(inline="always")
def _out(K, o, i, regs, z):
    reg = int(K[ix(o + B_OUT + i)])
    if reg < 0:
        return z
    return K[ix(o + B_SCALE + i)] * regs[ix(reg)]


@kernel(inline="always")
def _coefficients(K, o, regs, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    """:func:`daveml_coefficients` in the registers ``regs``."""
    z = 0.0 * (alpha + beta + vt + p + q + r + da + de + dr + rho + mach)
    h, a = z, z
    if K[ix(o + B_AIR)] != 0.0:
        h, a = _air(rho + z)
    c0, c1, c2, c3, c4, c5 = block_outputs(K, o, regs, vt, alpha, beta, p, q, r, da, de, dr,
                                           z, mach, rho, h, a)
    if K[ix(o + B_TRANSFER)] != 0.0:        # body axes (checked when the block is packed)
        dx, dy, dz = K[ix(o + B_CM)], K[ix(o + B_CM + 1)], K[ix(o + B_CM + 2)]
        c3 = c3 - (dy * c2 - dz * c1) / b
        c4 = c4 - (dz * c0 - dx * c2) / cbar
        c5 = c5 - (dx * c1 - dy * c0) / b
    zeros = (z, z, z, z, z, z)
    return (c0, c1, c2, c3, c4, c5), zeros, zeros


@kernel(inline="always")
def _thrust(K, o, regs, rho, vt, throttle):
    """:func:`daveml_thrust` in the registers ``regs``."""
    z = 0.0 * (rho + vt + throttle)
    h, a = _air(rho + z)         # once: the block's altitude and sound-speed channels too
    return block_outputs(K, o, regs, vt, z, z, z, z, z, z, z, z, throttle, vt / a, rho, h,
                         a)[0]


# Each block kernel in two compiled forms, chosen by the inputs' type (by Python type when
# called from Python or interpreted, by numba type when compiled: the overloads below):
# real inputs run in the block's own register area in K and allocate nothing, so that form
# is compiled without reference counting (its caller holds K): the atomic increments and
# decrements of K and of the register view around each block and interpreter call are
# gone (docs/performance.md, DAVE-ML aircraft).  Complex inputs (complex step) get a fresh
# register copy.

@kernel(**NORC)
def _coefficients_real(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    return _coefficients(K, o, _registers_real(K, o), alpha, beta, vt, p, q, r, da, de, dr, b,
                         cbar, rho, mach)


@kernel
def _coefficients_step(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    z = 0.0 * (alpha + beta + vt + p + q + r + da + de + dr + rho + mach)
    return _coefficients(K, o, _registers_step(K, o, z), alpha, beta, vt, p, q, r, da, de, dr,
                         b, cbar, rho, mach)


@kernel(**NORC)
def _thrust_real(K, o, rho, vt, throttle):
    return _thrust(K, o, _registers_real(K, o), rho, vt, throttle)


@kernel
def _thrust_step(K, o, rho, vt, throttle):
    return _thrust(K, o, _registers_step(K, o, 0.0 * (rho + vt + throttle)), rho, vt,
                   throttle)


def _complex(*x) -> bool:
    return any(isinstance(v, complex) for v in x)


def daveml_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    """Aerodynamic kernel of a DAVE-ML model: (value, d/d alphadot_hat, d/d betadot_hat)
    in the model's frames; moments moved from the moment reference centre to the CM,
    M_cm = M_ref - d x F with d the CM position relative to the reference (body axes)."""
    x = (alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach)
    form = _coefficients_step if _complex(*x) else _coefficients_real
    return form(K, o, *x)


def daveml_thrust(K, o, rho, vt, throttle):
    """Thrust (N, along +x body) of a DAVE-ML propulsion block; Mach from the ISA speed of
    sound at the density altitude."""
    form = _thrust_step if _complex(rho, vt, throttle) else _thrust_real
    return form(K, o, rho, vt, throttle)


@on_numba_import
def _register_overloads():
    """The compiled counterparts of the two block kernels' choice of form, inlined into
    their callers (no call, and so no reference count, of their own)."""
    from numba import types
    from numba.extending import overload

    def real_or_step(real, step, *x):
        return step if any(isinstance(t, types.Complex) for t in x) else real

    @overload(daveml_coefficients, inline="always")
    def _coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
        form = real_or_step(_coefficients_real, _coefficients_step, alpha, beta, vt, p, q, r,
                            da, de, dr, b, cbar, rho, mach)
        return (lambda K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach:
                form(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach))

    @overload(daveml_thrust, inline="always")
    def _thrust(K, o, rho, vt, throttle):
        form = real_or_step(_thrust_real, _thrust_step, rho, vt, throttle)
        return lambda K, o, rho, vt, throttle: form(K, o, rho, vt, throttle)
