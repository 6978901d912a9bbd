"""Batch simulation: N aircraft at once, each with its own parameters, initial state and
inputs, compiled with numba and parallel over aircraft (``prange``).

Every aircraft integrates exactly the single-trajectory equations: fixed-step classical
RK4 over :func:`flightdyn.dynamics.eom.dynamics`, with the same arithmetic as
:func:`flightdyn.dynamics.integrators.rk4_step` (tests pin batch-of-one to
:func:`flightdyn.simulate` at 1e-12).  Two differences are bookkeeping only:

* the per-call scratch array of ``eom.rhs`` is replaced by one preallocated per aircraft,
  and the first RK4 stage keeps its auxiliary outputs: ``eom.dynamics(x_k, u(t_k))`` is
  exactly what :func:`flightdyn.simulate` evaluates for the outputs at sample k, so the
  sensor channels come without extra physics evaluations;
* instead of storing every sample, each aircraft keeps the running minimum, maximum and
  final value of every output channel, and optionally a thinned record of chosen channels.

Inputs are compact, so a batch never holds N dense control histories: per aircraft a table
of piecewise-constant segments ``[lo, hi)`` (channel, level) -- steps, pulses, doublets,
3-2-1-1s -- plus one dense history shared by all aircraft (sweeps, time series) scaled by a
per-aircraft gain.  Controls at time t are ``clip(trim + sum of active segment levels +
gain * dense(t), lower, upper)``, sampled three times per step like
:func:`flightdyn.simulate` (t_k+, t_k + dt/2, t_(k+1)-; see :mod:`.integrators`).

Memory layout: one row per aircraft (parameters ``P[i]``, state ``x0[i]``), so each
thread streams through its own aircraft's contiguous data; the per-aircraft loop is scalar
(the transcendental functions of the equations go through the C math library one value at a
time; see docs/performance.md for the measured throughput and its limits).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _jit
from .._jit import bind_prange, kernel
from ..atmosphere import G0
from ..disturbances.kernels import air_buffers, air_step
from . import eom
from .integrators import STATUS_NAMES, STATUS_OK, rk4_step, step_status  # noqa: F401
from .state import N_CONTROL, N_STATE, OUTPUT_NAMES, OUTPUT_UNITS

bind_prange(globals())        # numba.prange once numba is loaded (the parallel loop)

N_OUTPUT = len(OUTPUT_NAMES)
_O = N_STATE + N_CONTROL                      # first derived channel
(O_VT, O_ALPHA, O_BETA, O_ALPHA_NB, O_BETA_NB, O_ALPHADOT, O_BETADOT, O_QBAR, O_MACH,
 O_AX, O_AY, O_AZ, O_NZ, O_GAMMA, O_VTDOT) = range(_O, _O + 15)
O_UG = OUTPUT_NAMES.index("u_g")              # the air channels (state.AIR_OUTPUT_NAMES)
O_GS, O_TRACK, O_GAMMA_AIR, O_GAMMA_I = (OUTPUT_NAMES.index(n) for n in (
    "ground_speed", "track", "gamma_air", "gamma_inertial"))

ONE_SIDED = 1e-9        # t_(k+1)- = t_(k+1) - ONE_SIDED dt, as flightdyn.simulate samples it


@kernel(inline="always")
def sample_outputs(x, ctrl, xdot, aux, P, out, nose_boom, gamma):
    """Output channels (``OUTPUT_NAMES`` order) of one sample from the state, the controls
    and one evaluation of the dynamics there; the formulas of flightdyn.simulate's outputs:
    specific force at the accelerometer f_cg + omegadot x r_a + omega x (omega x r_a),
    flow angles at the nose boom from v + omega x r_nb, n_z = -f_z/g0, gamma = asin(hdot/Vt).
    The nose-boom angles, gamma and the ground-track channels (transcendental calls) only
    when asked for; the air channels u_g ... wind_d are copied from the dynamics' aux."""
    for j in range(N_STATE):
        out[j] = x[j]
    for j in range(N_CONTROL):
        out[N_STATE + j] = ctrl[j]
    p, q, r = x[3], x[4], x[5]
    pd, qd, rd = xdot[3], xdot[4], xdot[5]
    xa, ya, za = P[eom.P_XA], P[eom.P_YA], P[eom.P_ZA]
    wrx, wry, wrz = q * za - r * ya, r * xa - p * za, p * ya - q * xa        # omega x r_a
    out[O_AX] = aux[eom.A_FX] + (qd * za - rd * ya) + (q * wrz - r * wry)
    out[O_AY] = aux[eom.A_FY] + (rd * xa - pd * za) + (r * wrx - p * wrz)
    out[O_AZ] = aux[eom.A_FZ] + (pd * ya - qd * xa) + (p * wry - q * wrx)
    if nose_boom:
        xn, yn, zn = P[eom.P_XNB], P[eom.P_YNB], P[eom.P_ZNB]
        pa, qa, ra = p - aux[eom.A_PG], q - aux[eom.A_QG], r - aux[eom.A_RG]
        vx = x[0] - aux[eom.A_UG] + (qa * zn - ra * yn)      # air-relative, at the boom
        vy = x[1] - aux[eom.A_VG] + (ra * xn - pa * zn)
        vz = x[2] - aux[eom.A_WG] + (pa * yn - qa * xn)
        out[O_ALPHA_NB] = np.arctan2(vz, vx)
        out[O_BETA_NB] = np.arcsin(vy / np.sqrt(vx * vx + vy * vy + vz * vz))
    else:
        out[O_ALPHA_NB] = np.nan
        out[O_BETA_NB] = np.nan
    vt = aux[eom.A_VT]
    out[O_VT], out[O_ALPHA], out[O_BETA] = vt, aux[eom.A_ALPHA], aux[eom.A_BETA]
    out[O_ALPHADOT], out[O_BETADOT] = aux[eom.A_ALPHADOT], aux[eom.A_BETADOT]
    out[O_QBAR], out[O_MACH] = aux[eom.A_QBAR], aux[eom.A_MACH]
    out[O_NZ] = -aux[eom.A_FZ] / G0
    out[O_VTDOT] = aux[eom.A_VTDOT]                                             # (7)
    out[O_GAMMA] = np.arcsin(min(max(xdot[11] / vt, -1.0), 1.0)) if gamma else np.nan
    for j in range(9):                    # u_g ... r_g, wind_n, wind_e, wind_d
        out[O_UG + j] = aux[eom.A_UG + j]
    if gamma:                             # flight-path and ground-track channels
        out[O_GS] = np.sqrt(xdot[9] * xdot[9] + xdot[10] * xdot[10])
        out[O_TRACK] = np.arctan2(xdot[10], xdot[9])
        out[O_GAMMA_AIR] = np.arcsin(min(max((xdot[11] + aux[eom.A_WD]) / vt, -1.0), 1.0))
        out[O_GAMMA_I] = np.arctan2(xdot[11], out[O_GS])
    else:
        out[O_GS], out[O_TRACK], out[O_GAMMA_AIR], out[O_GAMMA_I] = np.nan, np.nan, np.nan, np.nan


@kernel
def sample_time(row, dt):
    """Time of control sample ``row`` (three per step, the convention of
    :mod:`flightdyn.dynamics.integrators`): t_k+, t_k + dt/2, t_(k+1)- with t_k = k dt."""
    k = row // 3
    t_k = k * dt
    s = row - 3 * k
    if s == 1:
        return t_k + 0.5 * dt
    if s == 2:
        return t_k + dt - ONE_SIDED * dt
    return t_k


@kernel(inline="always")
def controls_at(row, dt, trim, chan, lo, hi, level, dense, gain, lower, upper, out):
    """Controls of one aircraft at control sample ``row``: trim + active segments +
    gain * shared dense history, clipped to the limits."""
    t = sample_time(row, dt)
    for c in range(N_CONTROL):
        out[c] = trim[c]
    for m in range(chan.shape[0]):
        if chan[m] >= 0 and lo[m] <= t and t < hi[m]:
            out[chan[m]] += level[m]
    if dense.shape[0] > 1:
        for c in range(N_CONTROL):
            out[c] += gain[c] * dense[row, c]
    for c in range(N_CONTROL):
        if out[c] < lower[c]:
            out[c] = lower[c]
        if out[c] > upper[c]:
            out[c] = upper[c]


@kernel(inline="always")
def _track(out, tracked, lo, hi, first):
    for m in range(tracked.shape[0]):
        j = tracked[m]
        v = out[j]
        if first:
            lo[j] = v
            hi[j] = v
        else:
            if v < lo[j]:
                lo[j] = v
            if v > hi[j]:
                hi[j] = v


@kernel
def integrate_one(i, x0, P, trim, chan, lo, hi, level, dense, gain, lower, upper, dt, n_steps,
                  record_every, record_channels, tracked, records, minimum, maximum, final,
                  status, steps):
    """Integrate aircraft i for n_steps RK4 steps, tracking its outputs (see module doc)."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    aux = np.empty(eom.N_AUX)
    aux_tmp = np.empty(eom.N_AUX)
    nxt = np.empty(N_STATE)
    out = np.empty(N_OUTPUT)
    Pi = P[i]
    # Turbulence and gusts: the disturbance vector behind the controls (disturbances.kernels)
    o_air = int(Pi[eom.P_AIR])
    gusty, nc, z, zh, ze = air_buffers(Pi, o_air, N_CONTROL)
    c0 = np.empty(nc)
    ch = np.empty(nc)
    c1 = np.empty(nc)
    x = x0[i].copy()
    tr, ci, lo_i, hi_i, lev_i, g_i = trim[i], chan[i], lo[i], hi[i], level[i], gain[i]
    mn, mx = minimum[i], maximum[i]
    n_rows = records.shape[1]
    nose_boom, gamma = False, False
    for m in range(tracked.shape[0]):
        nose_boom = nose_boom or tracked[m] == O_ALPHA_NB or tracked[m] == O_BETA_NB
        gamma = gamma or tracked[m] == O_GAMMA or O_GS <= tracked[m] <= O_GAMMA_I
    for m in range(record_channels.shape[0]):
        nose_boom = nose_boom or record_channels[m] == O_ALPHA_NB or record_channels[m] == O_BETA_NB
        gamma = (gamma or record_channels[m] == O_GAMMA
                 or O_GS <= record_channels[m] <= O_GAMMA_I)
    st = STATUS_OK
    done = n_steps
    for k in range(n_steps):
        controls_at(3 * k, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, c0)
        controls_at(3 * k + 1, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, ch)
        controls_at(3 * k + 2, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, c1)
        if gusty:
            air_step(Pi, o_air, z, k, dt, c0, ch, c1, zh, ze, N_CONTROL)
        # RK4 (integrators.rk4_step), which leaves the outputs at t_k in k1 and aux.
        rk4_step(x, c0, ch, c1, Pi, dt, k1, k2, k3, k4, tmp, aux, aux_tmp, nxt)
        sample_outputs(x, c0, k1, aux, Pi, out, nose_boom, gamma)
        _track(out, tracked, mn, mx, k == 0)
        if k % record_every == 0 and k // record_every < n_rows:
            for m in range(record_channels.shape[0]):
                records[i, k // record_every, m] = out[record_channels[m]]
        st = step_status(x, nxt)
        if st != STATUS_OK:            # stop at the last valid state, x at t = k dt
            done = k
            break
        x[:] = nxt
    # The last sample (t = done dt), as simulate() evaluates it.
    controls_at(3 * done, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, c0)
    if gusty:
        if done == 0:
            air_step(Pi, o_air, z, 0, dt, c0, ch, c1, zh, ze, N_CONTROL)
        else:
            for j in range(N_CONTROL, nc):
                c0[j] = c1[j]
    eom.dynamics(x, c0, Pi, k1, aux)
    sample_outputs(x, c0, k1, aux, Pi, out, True, True)
    _track(out, tracked, mn, mx, n_steps == 0)
    if done % record_every == 0 and done // record_every < n_rows:
        for m in range(record_channels.shape[0]):
            records[i, done // record_every, m] = out[record_channels[m]]
    for j in range(N_OUTPUT):
        final[i, j] = out[j]
    status[i] = st
    steps[i] = done


@kernel(nogil=True, parallel=True)
def batch_parallel(x0, P, trim, chan, lo, hi, level, dense, gain, lower, upper, dt, n_steps,
                   record_every, record_channels, tracked, records, minimum, maximum, final,
                   status, steps):
    """All aircraft, parallel over aircraft on numba's thread pool."""
    # prange's index is unsigned: as an int64 one compile of integrate_one serves both loops
    for i in prange(x0.shape[0]):
        integrate_one(np.int64(i), x0, P, trim, chan, lo, hi, level, dense, gain, lower, upper,
                      dt, n_steps, record_every, record_channels, tracked, records, minimum,
                      maximum, final, status, steps)


@kernel(nogil=True)
def batch_serial(x0, P, trim, chan, lo, hi, level, dense, gain, lower, upper, dt, n_steps,
                 record_every, record_channels, tracked, records, minimum, maximum, final,
                 status, steps):
    """All aircraft on the calling thread (releases the GIL: safe in Dask worker threads)."""
    for i in range(x0.shape[0]):
        integrate_one(i, x0, P, trim, chan, lo, hi, level, dense, gain, lower, upper, dt,
                      n_steps, record_every, record_channels, tracked, records, minimum, maximum,
                      final, status, steps)


# ---------------------------------------------------------------------------------------
# Python interface


def control_sample_times(dt: float, n_steps: int) -> np.ndarray:
    """The 3 n_steps + 1 control sample times of :func:`sample_time` (rows of the dense
    input history): t_k, t_k + dt/2, t_(k+1) - 1e-9 dt per step, then t_n."""
    t_k = np.arange(n_steps + 1) * dt
    out = np.empty(3 * n_steps + 1)
    out[0::3] = t_k
    out[1::3] = t_k[:-1] + 0.5 * dt
    out[2::3] = t_k[:-1] + dt - ONE_SIDED * dt
    return out


@dataclass(frozen=True)
class BatchInputs:
    """Inputs of N aircraft (see the module docstring).

    ``channel[i, m]`` (int, -1 = unused), ``lo``, ``hi`` (s) and ``level`` (rad, or 0..1
    for dT) describe segment m of aircraft i; ``dense`` is a (3 n_steps + 1, 4) history at
    :func:`control_sample_times` shared by all aircraft (or None) and ``gain`` (N, 4) scales
    it per aircraft.
    """

    channel: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    level: np.ndarray
    dense: np.ndarray | None = None
    gain: np.ndarray | None = None

    @classmethod
    def none(cls, n: int) -> "BatchInputs":
        z = np.zeros((n, 0))
        return cls(np.zeros((n, 0), dtype=np.int64), z, z.copy(), z.copy())


@dataclass
class BatchResult:
    """Per-aircraft outcome of :func:`run_batch`.

    ``status`` (codes of :data:`STATUS_NAMES`), ``steps`` done, and for every output
    channel (``OUTPUT_NAMES``, SI) the ``minimum``, ``maximum`` and ``final`` value over the
    samples t = 0, dt, ..., steps dt; ``records`` (N, rows, channels) holds every
    ``record_every``-th sample of ``record_channels`` (NaN after an early stop).
    """

    status: np.ndarray
    steps: np.ndarray
    minimum: np.ndarray
    maximum: np.ndarray
    final: np.ndarray
    record_channels: tuple[str, ...]
    record_times: np.ndarray
    records: np.ndarray

    def channel(self, name: str) -> int:
        return OUTPUT_NAMES.index(name)


def input_arrays(controls, inputs: BatchInputs | None, n: int, n_steps: int,
                 width: int = N_CONTROL):
    """The kernels' contiguous per-aircraft input arrays: (trim, chan, lo, hi, level,
    dense, gain), ``width`` input columns (the 4 controls; with an FCS the controls, then
    its commands, whose base values ``controls`` then holds)."""
    trim = np.ascontiguousarray(np.broadcast_to(controls, (n, width)), dtype=np.float64)
    inputs = inputs or BatchInputs.none(n)
    chan = np.ascontiguousarray(inputs.channel, dtype=np.int64).reshape(n, -1)
    lo = np.ascontiguousarray(inputs.lo, dtype=np.float64).reshape(n, -1)
    hi = np.ascontiguousarray(inputs.hi, dtype=np.float64).reshape(n, -1)
    level = np.ascontiguousarray(inputs.level, dtype=np.float64).reshape(n, -1)
    if inputs.dense is None:
        dense = np.zeros((1, width))
        gain = np.zeros((n, width))
    else:
        dense = np.ascontiguousarray(inputs.dense, dtype=np.float64)
        if dense.shape != (3 * n_steps + 1, width):
            raise ValueError(f"dense inputs must be (3 n_steps + 1, {width}) = "
                             f"({3 * n_steps + 1}, {width}), got {dense.shape}")
        gain = np.ascontiguousarray(np.broadcast_to(
            np.ones(width) if inputs.gain is None else inputs.gain, (n, width)),
            dtype=np.float64)
    return trim, chan, lo, hi, level, dense, gain


def writable(args: tuple) -> tuple:
    """``args`` with every read-only array copied: numba compiles a kernel once for each
    array type it sees, and "read-only" is part of the type, so a frozen array from the
    caller would cost a second compile of the whole integration chain."""
    return tuple(np.array(a) if isinstance(a, np.ndarray) and not a.flags.writeable else a
                 for a in args)


def run_over_aircraft(kernel_fn, n: int, args: tuple, parallel: bool) -> None:
    """Call a batch kernel; in parallel with dynamic scheduling in small chunks of
    aircraft: threads that share their core with other work, or aircraft that stop early,
    do not hold the others up."""
    args = writable(args)
    if not parallel:
        kernel_fn(*args)
        return
    numba = _jit.numba
    previous = numba.get_parallel_chunksize()
    numba.set_parallel_chunksize(max(1, n // (16 * numba.get_num_threads())))
    try:
        kernel_fn(*args)
    finally:
        numba.set_parallel_chunksize(previous)


def run_batch(P, x0, controls, inputs: BatchInputs | None, *, dt: float, n_steps: int,
              lower, upper, track: tuple[str, ...] = OUTPUT_NAMES,
              record: tuple[str, ...] = (), record_every: int = 1,
              parallel: bool = True) -> BatchResult:
    """Integrate N aircraft: ``P`` (N, n_params) packed parameters (all of one aero model
    layout), ``x0`` (N, 12) initial states, ``controls`` (N, 4) trim controls, ``inputs``
    the per-aircraft input segments (dense rows at :func:`control_sample_times`),
    ``lower``/``upper`` the control limits (4,).
    ``track`` names the channels whose minimum and maximum are kept (the others are NaN;
    ``final`` always holds every channel), ``record`` those recorded every ``record_every``
    steps.  ``parallel`` uses all of numba's threads, otherwise the calling thread only."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    n = x0.shape[0]
    if P.ndim != 2 or P.shape[0] != n or x0.shape != (n, N_STATE):
        raise ValueError(f"P must be (N, n_params) and x0 (N, {N_STATE}); got {P.shape}, "
                         f"{x0.shape}")
    if np.any(P[:, eom.P_AERO_KIND] < 0):
        raise ValueError("the batch kernel needs an aerodynamic model with a numba kernel")
    trim, chan, lo, hi, level, dense, gain = input_arrays(controls, inputs, n, n_steps)
    record_every = int(record_every)
    if record_every < 1:
        raise ValueError("record_every must be a positive integer")
    rec_idx = np.array([OUTPUT_NAMES.index(c) for c in record], dtype=np.int64)
    n_rows = n_steps // record_every + 1 if len(record) else 0
    records = np.full((n, n_rows, len(record)), np.nan)
    tracked = np.array([OUTPUT_NAMES.index(c) for c in track], dtype=np.int64)
    minimum = np.full((n, N_OUTPUT), np.nan)
    maximum = np.full((n, N_OUTPUT), np.nan)
    final = np.empty((n, N_OUTPUT))
    status = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    args = (x0, P, trim, chan, lo, hi, level, dense, gain,
            np.ascontiguousarray(lower, dtype=np.float64),
            np.ascontiguousarray(upper, dtype=np.float64), float(dt), int(n_steps),
            record_every, rec_idx, tracked, records, minimum, maximum, final, status, steps)
    run_over_aircraft(batch_parallel if parallel else batch_serial, n, args, parallel)
    return BatchResult(status, steps, minimum, maximum, final, tuple(record),
                       np.arange(n_rows) * record_every * float(dt), records)
