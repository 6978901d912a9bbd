"""Batch simulation over a round Earth: N aircraft at once, parallel over aircraft, each
integrating exactly :func:`flightdyn.dynamics.round_earth.rk4_run`'s steps, with the flat
batch kernel's compact inputs (:class:`flightdyn.dynamics.batch.BatchInputs`: trim
controls, piecewise-constant segments, one shared dense history) and the flat batch's
air: each aircraft flies the steady wind, turbulence and gusts of the air block of its own
``P`` row (its own seed), the disturbance vector advanced once per step by the kernel the
flat batch and :func:`flightdyn.simulate_round.fly` use
(:func:`flightdyn.disturbances.kernels.air_step`).  The states are recorded every
``record_every`` steps; :func:`flightdyn.simulate_round.outputs` turns one aircraft's
record into the round-Earth output channels.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, njit, prange
from ..disturbances.kernels import air_buffers, air_step
from . import eom
from . import round_earth as re_
from .batch import BatchInputs, controls_at, input_arrays, run_over_aircraft
from .state import N_CONTROL


@kernel
def integrate_one(i, x0, P, E, trim, chan, lo, hi, level, dense, gain, lower, upper, dt,
                  n_steps, record_every, records, status, steps):
    k1 = np.empty(re_.N_STATE)
    k2 = np.empty(re_.N_STATE)
    k3 = np.empty(re_.N_STATE)
    k4 = np.empty(re_.N_STATE)
    tmp = np.empty(re_.N_STATE)
    aux = np.empty(re_.N_AUX)
    Pi = P[i]
    # Turbulence and gusts: the disturbance vector behind the controls (disturbances.kernels)
    o_air = int(Pi[eom.P_AIR])
    gusty, nc, z, zh, ze = air_buffers(Pi, o_air, N_CONTROL)
    c0 = np.empty(nc)
    ch = np.empty(nc)
    c1 = np.empty(nc)
    x = x0[i].copy()
    tr, ci, lo_i, hi_i, lev_i, g_i = trim[i], chan[i], lo[i], hi[i], level[i], gain[i]
    st, done = re_.STATUS_OK, n_steps
    for k in range(n_steps):
        if k % record_every == 0:
            records[i, k // record_every, :] = x
        controls_at(3 * k, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, c0)
        controls_at(3 * k + 1, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, ch)
        controls_at(3 * k + 2, dt, tr, ci, lo_i, hi_i, lev_i, dense, g_i, lower, upper, c1)
        if gusty:
            air_step(Pi, o_air, z, k, dt, c0, ch, c1, zh, ze, N_CONTROL)
        re_.rk4_step(x, c0, ch, c1, Pi, E, dt, k1, k2, k3, k4, tmp, aux)
        if not re_.finite(x):
            st, done = re_.STATUS_NONFINITE, k + 1
            break
    if done % record_every == 0:
        records[i, done // record_every, :] = x
    status[i] = st
    steps[i] = done


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def batch_parallel(x0, P, E, trim, chan, lo, hi, level, dense, gain, lower, upper, dt,
                   n_steps, record_every, records, status, steps):
    # prange's index is unsigned: as an int64 one compile of integrate_one serves both loops
    for i in prange(x0.shape[0]):
        integrate_one(np.int64(i), x0, P, E, trim, chan, lo, hi, level, dense, gain, lower, upper,
                      dt, n_steps, record_every, records, status, steps)


@njit(cache=True, nogil=True, error_model="numpy")
def batch_serial(x0, P, E, trim, chan, lo, hi, level, dense, gain, lower, upper, dt,
                 n_steps, record_every, records, status, steps):
    for i in range(x0.shape[0]):
        integrate_one(i, x0, P, E, trim, chan, lo, hi, level, dense, gain, lower, upper, dt,
                      n_steps, record_every, records, status, steps)


def run_batch_round(P, E, x0, controls, inputs: BatchInputs | None = None, *, dt: float,
                    n_steps: int, lower, upper, record_every: int = 1,
                    parallel: bool = True):
    """Integrate N aircraft over the Earth ``E`` (:meth:`EarthModel.pack`): ``P`` (N,
    n_params) packed parameters, each row with its own air block (steady wind, turbulence
    with its seed, gusts: :func:`flightdyn.simulate_round.air_parameters`), ``x0`` (N, 14) round-Earth states
    (:func:`flightdyn.simulate_round.initial_state`), ``controls`` (N, 4) start controls.
    Returns (states (N, n_steps // record_every + 1, 14) with NaN after a stop, status (N,),
    steps done (N,))."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    n = x0.shape[0]
    if P.ndim != 2 or P.shape[0] != n or x0.shape != (n, re_.N_STATE):
        raise ValueError(f"P must be (N, n_params) and x0 (N, {re_.N_STATE}); got {P.shape}, "
                         f"{x0.shape}")
    record_every = int(record_every)
    if record_every < 1:
        raise ValueError("record_every must be a positive integer")
    trim, chan, lo, hi, level, dense, gain = input_arrays(controls, inputs, n, n_steps)
    records = np.full((n, n_steps // record_every + 1, re_.N_STATE), np.nan)
    status = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    args = (x0, P, np.ascontiguousarray(E, dtype=np.float64), trim, chan, lo, hi, level, dense,
            gain, np.ascontiguousarray(lower, dtype=np.float64),
            np.ascontiguousarray(upper, dtype=np.float64), float(dt), int(n_steps),
            record_every, records, status, steps)
    run_over_aircraft(batch_parallel if parallel else batch_serial, n, args, parallel)
    return records, status, steps
