"""A DAVE-ML control law in the loop over a round Earth: one compiled RK4 loop
(:func:`law_loop`) that flies :func:`flightdyn.dynamics.round_earth.dynamics` with the
surfaces a compiled DAVE-ML program (:func:`flightdyn.daveml.kernel.run_program`) computes
from the state at every stage (docs/fcs.md, "DAVE-ML control laws").  The single run
(:func:`cl_run`) and every aircraft of the batch (:func:`run_batch_law`, in parallel over
aircraft, each with its own law block, registers and law states) call that one loop.  It
flies the turbulence and gusts of the air block of its own ``P`` (its own seed) as the
open-loop batches do: the disturbance vector behind the controls, advanced once per step
by :func:`flightdyn.disturbances.kernels.air_step`, the kernel that makes the open loop's
disturbance history.

DAVE-ML is algebraic: a control law's integrators and filters are the simulation's.  The
closed-loop state is ``X = [the 14 round-Earth states, the law's states]``; each law state
integrates one law channel (the cross-track integrator of the NESC F-16 autopilot
integrates ``LC_XTRACK_RATE``), by the same RK4 step as the airframe.

The law block ``L`` (packed by :mod:`flightdyn.fcs.daveml_law`)::

    [n_in, in offset, n_out, out offset, n_state, state offset, course command index,
     program offset, base controls (4), lower limits (4), upper limits (4), entries...,
     program]

input entries ``(register, kind, index, scale)`` add ``scale * source`` to a register
(kind 0: a law channel ``LC_*``, 1: a command, 2: a law state; every input register is
zeroed first, so entries on one register sum); output entries ``(register, control,
scale)`` set ``control = scale * register`` (SI); law states ``(channel, scale)``.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, njit, prange
from ..atmosphere import density_and_sound_speed
from ..daveml.kernel import PR_INIT, PR_NREGS, run_program
from ..disturbances.kernels import N_DIST, air_buffers, air_step, time_varying
from ..earth.geodesy import geodetic_from_ecef
from ..earth.model import E_A, E_E2, E_OMEGA
from . import eom
from . import round_earth as re_
from .state import N_CONTROL

# Law channels (SI): what a control law may read, computed from the state alone.
LAW_CHANNELS = (
    ("h", "m", "geodetic altitude"), ("vt", "m/s", "true airspeed"),
    ("veq", "m/s", "equivalent airspeed, vt sqrt(rho / rho_0) (US 1976 sea-level rho_0)"),
    ("alpha", "rad", "angle of attack"), ("beta", "rad", "sideslip angle"),
    ("phi", "rad", "roll angle relative to local NED"),
    ("theta", "rad", "pitch angle relative to local NED"),
    ("psi", "rad", "heading relative to local NED"),
    ("p_ned", "rad/s", "body roll rate relative to the local NED frame"),
    ("q_ned", "rad/s", "body pitch rate relative to the local NED frame"),
    ("r_ned", "rad/s", "body yaw rate relative to the local NED frame"),
    ("p", "rad/s", "body roll rate relative to inertial space"),
    ("q", "rad/s", "body pitch rate relative to inertial space"),
    ("r", "rad/s", "body yaw rate relative to inertial space"),
    ("p_e", "rad/s", "body roll rate relative to the Earth"),
    ("q_e", "rad/s", "body pitch rate relative to the Earth"),
    ("r_e", "rad/s", "body yaw rate relative to the Earth"),
    ("v_n", "m/s", "velocity relative to the Earth, north"),
    ("v_e", "m/s", "velocity relative to the Earth, east"),
    ("v_d", "m/s", "velocity relative to the Earth, down"),
    ("mach", "1", "Mach number"), ("qbar", "Pa", "dynamic pressure"),
    ("rho", "kg/m^3", "air density"),
    ("xtrack_rate", "m/s", "ground speed x sin(ground track - course command): the rate "
                           "of the distance right of the commanded course line"),
    ("lat", "rad", "geodetic latitude"), ("lon", "rad", "longitude, + east, within +-pi"),
)
LAW_CHANNEL_NAMES = tuple(n for n, _, _ in LAW_CHANNELS)
N_LAW_CHANNELS = len(LAW_CHANNELS)
(LC_H, LC_VT, LC_VEQ, LC_ALPHA, LC_BETA, LC_PHI, LC_THETA, LC_PSI, LC_P_NED, LC_Q_NED,
 LC_R_NED, LC_P, LC_Q, LC_R, LC_P_E, LC_Q_E, LC_R_E, LC_VN, LC_VE, LC_VD, LC_MACH, LC_QBAR,
 LC_RHO, LC_XTRACK_RATE, LC_LAT, LC_LON) = range(N_LAW_CHANNELS)
SOURCE_CHANNEL, SOURCE_COMMAND, SOURCE_STATE = 0, 1, 2
# L_HOLD: the law's sample period in s (0: the law runs at every RK4 stage)
(L_NIN, L_IN, L_NOUT, L_OUT, L_NSTATE, L_STATE, L_COURSE, L_PROGRAM, L_HOLD) = range(9)
L_BASE = 9
L_LOWER = L_BASE + N_CONTROL
L_UPPER = L_LOWER + N_CONTROL
L_HEADER = L_UPPER + N_CONTROL


@kernel
def law_channels(x, cmd, ctrl, P, L, E, ch):
    """The law channels ``LC_*`` at round-Earth state x (commands ``cmd`` for the course);
    the air data relative to the air (the wind of ``P`` and the disturbance vector behind
    the controls ``ctrl``, as the equations see it)."""
    rx, ry, rz, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    omega = E[E_OMEGA]
    k = 1.0 / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    b11 = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * k          # C_bi
    b12 = 2.0 * (q1 * q2 + q0 * q3) * k
    b13 = 2.0 * (q1 * q3 - q0 * q2) * k
    b21 = 2.0 * (q1 * q2 - q0 * q3) * k
    b22 = (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * k
    b23 = 2.0 * (q2 * q3 + q0 * q1) * k
    b31 = 2.0 * (q1 * q3 + q0 * q2) * k
    b32 = 2.0 * (q2 * q3 - q0 * q1) * k
    b33 = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * k
    cb = (b11, b12, b13, b21, b22, b23, b31, b32, b33)
    ce, se = np.cos(x[13]), np.sin(x[13])
    clat, slat, clon, slon, h = geodetic_from_ecef(ce * rx + se * ry, ce * ry - se * rx, rz,
                                                   E[E_A], E[E_E2])
    wx, wy, wz = vx + omega * ry, vy - omega * rx, vz          # velocity relative to Earth
    nax, eax, dax = re_.ned_axes(ce, se, clat, slat, clon, slon)
    cbn, vn, ve, vd, wn, we, wd = re_.local_frame(cb, nax, eax, dax, clat, slat, h, wx, wy,
                                                  wz, E)
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = cbn
    p, q, r = x[10], x[11], x[12]
    air = re_.the_air(x, ctrl, P, E, cb, ce, se, clat, slat, clon, slon, h, wx, wy, wz)
    u = b11 * wx + b12 * wy + b13 * wz - air[0]
    v = b21 * wx + b22 * wy + b23 * wz - air[1]
    w = b31 * wx + b32 * wy + b33 * wz - air[2]
    vt, alpha, beta = eom.air_angles(u, v, w)
    rho, a_sound = re_.atmosphere(P, h)
    rho0 = density_and_sound_speed(0.0)[0]
    ch[LC_H], ch[LC_VT], ch[LC_VEQ] = h, vt, vt * np.sqrt(rho / rho0)
    ch[LC_ALPHA], ch[LC_BETA] = alpha, beta
    ch[LC_PHI] = np.arctan2(c23, c33)
    ch[LC_THETA] = -np.arcsin(min(max(c13, -1.0), 1.0))
    ch[LC_PSI] = np.arctan2(c12, c11)
    ch[LC_P_NED] = p - (c11 * wn + c12 * we + c13 * wd)
    ch[LC_Q_NED] = q - (c21 * wn + c22 * we + c23 * wd)
    ch[LC_R_NED] = r - (c31 * wn + c32 * we + c33 * wd)
    ch[LC_P], ch[LC_Q], ch[LC_R] = p, q, r
    ch[LC_P_E] = p - b13 * omega                             # less the Earth's rate
    ch[LC_Q_E] = q - b23 * omega
    ch[LC_R_E] = r - b33 * omega
    ch[LC_VN], ch[LC_VE], ch[LC_VD] = vn, ve, vd
    ch[LC_MACH], ch[LC_QBAR], ch[LC_RHO] = vt / a_sound, 0.5 * rho * vt * vt, rho
    course = 0.0
    if L[L_COURSE] >= 0.0:
        course = cmd[int(L[L_COURSE])]
    ch[LC_XTRACK_RATE] = np.sqrt(vn * vn + ve * ve) * np.sin(np.arctan2(ve, vn) - course)
    ch[LC_LAT], ch[LC_LON] = np.arctan2(slat, clat), np.arctan2(slon, clon)


@kernel
def law_init(L, regs):
    """The program's registers at their initial values (constants, fixed inputs)."""
    pr = int(L[L_PROGRAM])
    init = pr + int(L[pr + PR_INIT])
    for i in range(int(L[pr + PR_NREGS])):
        regs[i] = L[init + i]


@kernel
def law_controls(X, cmd, L, ch, regs, ctrl):
    """Run the law on the channels ``ch`` (and commands, law states in X[14:]): the four
    controls (SI), limited to the aircraft's."""
    j = int(L[L_IN])
    for i in range(int(L[L_NIN])):
        regs[int(L[j + 4 * i])] = 0.0
    for i in range(int(L[L_NIN])):
        reg, kind, idx, scale = int(L[j]), L[j + 1], int(L[j + 2]), L[j + 3]
        if kind == SOURCE_CHANNEL:
            regs[reg] += scale * ch[idx]
        elif kind == SOURCE_COMMAND:
            regs[reg] += scale * cmd[idx]
        else:
            regs[reg] += scale * X[re_.N_STATE + idx]
        j += 4
    run_program(L, int(L[L_PROGRAM]), regs)
    for c in range(N_CONTROL):
        ctrl[c] = L[L_BASE + c]
    j = int(L[L_OUT])
    for i in range(int(L[L_NOUT])):
        ctrl[int(L[j + 1])] = L[j + 2] * regs[int(L[j])]
        j += 3
    for c in range(N_CONTROL):
        ctrl[c] = min(max(ctrl[c], L[L_LOWER + c]), L[L_UPPER + c])


@kernel(inline="always")
def cl_dynamics(X, cmd, P, E, L, Xdot, aux, ch, regs, ctrl, held, sample):
    """dX/dt of the closed loop; the controls the law set are left in ``ctrl[:4]``.
    ``ctrl`` may carry the instant's disturbance vector behind the four controls (the
    round-Earth kernels' convention): the law's air data see the same air as the airframe.
    ``sample``: run the law and keep its controls in ``held``; otherwise fly ``held``."""
    law_channels(X, cmd, ctrl, P, L, E, ch)
    if sample:
        law_controls(X, cmd, L, ch, regs, ctrl)
        for c in range(N_CONTROL):
            held[c] = ctrl[c]
    else:
        for c in range(N_CONTROL):
            ctrl[c] = held[c]
    re_.dynamics(X, ctrl, P, E, Xdot, aux)
    j = int(L[L_STATE])
    for i in range(int(L[L_NSTATE])):
        Xdot[re_.N_STATE + i] = L[j + 1] * ch[int(L[j])]
        j += 2


@kernel(inline="always")
def hold_steps(L, dt):
    """Steps per law sample: 0 for a law run at every RK4 stage (``L[L_HOLD]`` = 0), else
    the sample period over the step, rounded (the Python side checks it is a multiple)."""
    if L[L_HOLD] <= 0.0:
        return 0
    return max(1, int(np.floor(L[L_HOLD] / dt + 0.5)))


@kernel(inline="always")
def stage_commands(base, delta, row, cmd):
    """The commands of control-sample row ``row``: ``base`` plus the signals ``delta``."""
    for j in range(cmd.shape[0]):
        cmd[j] = base[j] + delta[row, j]


@kernel
def law_loop(X, base, delta, P, E, L, dt, n_steps, save_every, states_out, controls_out):
    """Classical RK4 of the closed loop from ``X`` (in place), one aircraft: the single
    run's and every batch aircraft's integration (:func:`cl_run`, :func:`batch_parallel`).

    Control-sample rows (three per step, then t_n: :mod:`.integrators`): commands
    ``base + delta[row]``.  Turbulence and gusts are those of the air block of ``P``:
    :func:`~flightdyn.disturbances.kernels.air_buffers` sets up its filters at t = 0 (from
    its seed), :func:`~flightdyn.disturbances.kernels.air_step` gives the disturbance
    vectors of t_k, t_k + dt/2 and t_(k+1) once per step, behind the controls of the three
    stage vectors the law writes its surfaces into (the open loop's disturbance history,
    :func:`~flightdyn.disturbances.kernels.disturbance_history`, value for value).  One
    loop around one inlined :func:`cl_dynamics`, as :func:`~.round_earth.rk4_step`; the
    quaternion renormalised after each step.  The law runs at every stage, or, with a
    sample period ``L[L_HOLD]`` (m steps), at the first stage of every m-th step, its
    controls held (zero-order hold) until the next sample.  Saved rows (every
    ``save_every`` steps) hold X and the controls the law set at that instant, with the
    disturbance vector behind them when ``controls_out`` has the columns (zeros in steady
    air).  Returns (status, steps done)."""
    n = X.shape[0]
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    aux = np.empty(re_.N_AUX)
    ch = np.empty(N_LAW_CHANNELS)
    pr = int(L[L_PROGRAM])
    regs = np.empty(int(L[pr + PR_NREGS]))
    law_init(L, regs)
    o_air = int(P[eom.P_AIR])
    gusty, nc, z, zh, ze = air_buffers(P, o_air, N_CONTROL)
    c0, cm, c1 = np.zeros(nc), np.zeros(nc), np.zeros(nc)     # t_k, t_k + dt/2, t_(k+1)
    cmd = np.empty(base.shape[0])
    held = np.zeros(N_CONTROL)
    every = hold_steps(L, dt)          # 0: the law at every stage; m: at every m-th step
    rows = states_out.shape[0]
    width = controls_out.shape[1]
    for k in range(n_steps + 1):
        save = k % save_every == 0 and k // save_every < rows
        if k == n_steps and not save:
            break
        fresh = k < n_steps or k == 0       # at t_n (n > 0): the last step's t_(k+1)
        if gusty and fresh:
            air_step(P, o_air, z, k, dt, c0, cm, c1, zh, ze, N_CONTROL)
        for stage in range(4):
            row = 3 * k + (0 if stage == 0 else (1 if stage < 3 else 2))
            stage_commands(base, delta, row, cmd)
            if stage == 0:
                ctrl = c0 if fresh else c1
                cl_dynamics(X, cmd, P, E, L, k1, aux, ch, regs, ctrl, held,
                            every == 0 or k % every == 0)
                if save:
                    states_out[k // save_every, :] = X
                    for c in range(width):
                        controls_out[k // save_every, c] = ctrl[c] if c < nc else 0.0
                if k == n_steps:
                    break
                kk, h = k1, 0.5 * dt
            else:
                kk = k2 if stage == 1 else (k3 if stage == 2 else k4)
                ctrl = cm if stage < 3 else c1
                cl_dynamics(tmp, cmd, P, E, L, kk, aux, ch, regs, ctrl, held, every == 0)
                h = 0.5 * dt if stage == 1 else dt
            if stage < 3:
                for i in range(n):
                    tmp[i] = X[i] + h * kk[i]
        if k == n_steps:
            break
        for i in range(n):
            X[i] = X[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        re_.normalise_quaternion(X)
        for i in range(n):
            if not np.isfinite(X[i]):
                return re_.STATUS_NONFINITE, k + 1
    return re_.STATUS_OK, n_steps


@kernel
def cl_run(X0, base, delta, P, E, L, dt, n_steps, save_every, states_out, controls_out):
    """One aircraft's closed loop (:func:`law_loop`).  Returns (status, steps done, final X)."""
    X = X0.copy()
    status, done = law_loop(X, base, delta, P, E, L, dt, n_steps, save_every, states_out,
                            controls_out)
    return status, done, X


@kernel
def law_integrate_one(i, X0, base, delta, P, E, L, dt, n_steps, save_every, records, controls,
                      status, steps):
    X = X0[i].copy()
    st, done = law_loop(X, base[i], delta, P[i], E, L[i], dt, n_steps, save_every, records[i],
                        controls[i])
    if st != re_.STATUS_OK and done % save_every == 0 and done // save_every < records.shape[1]:
        records[i, done // save_every, :] = X
    status[i] = st
    steps[i] = done


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def batch_parallel(X0, base, delta, P, E, L, dt, n_steps, save_every, records, controls,
                   status, steps):
    # prange's index is unsigned: as an int64 one compile of law_integrate_one serves both
    for i in prange(X0.shape[0]):
        law_integrate_one(np.int64(i), X0, base, delta, P, E, L, dt, n_steps, save_every,
                          records, controls, status, steps)


@njit(cache=True, nogil=True, error_model="numpy")
def batch_serial(X0, base, delta, P, E, L, dt, n_steps, save_every, records, controls,
                 status, steps):
    for i in range(X0.shape[0]):
        law_integrate_one(i, X0, base, delta, P, E, L, dt, n_steps, save_every, records,
                          controls, status, steps)


def run_batch_law(P, E, X0, L, base, delta, *, dt: float, n_steps: int,
                  save_every: int = 1, parallel: bool = True):
    """Integrate N aircraft, each with its own DAVE-ML control law block, over the Earth
    ``E``, in parallel over aircraft by the single run's :func:`law_loop`: ``P`` (N,
    n_params) packed parameters, each row with its own air block (steady wind, turbulence
    with its seed, gusts: :func:`flightdyn.simulate_round.air_parameters`), ``X0`` (N, 14
    + law states), ``L`` (N, len) the laws' packed blocks (one law file: equal lengths),
    ``base`` (N, n_commands) their commands at t = 0, ``delta`` (3 n_steps + 1,
    n_commands) the command signals every aircraft shares.  Returns (states (N, rows, 14
    + law states), controls (N, rows, 4, or 4 + N_DIST with the disturbance vector behind
    the surfaces when any aircraft flies turbulence or gusts: zeros for those that do
    not), status (N,), steps done (N,)), rows = n_steps // save_every + 1, NaN after a
    stop."""
    from .batch import run_over_aircraft
    P = np.ascontiguousarray(P, dtype=np.float64)
    X0 = np.ascontiguousarray(X0, dtype=np.float64)
    L = np.ascontiguousarray(L, dtype=np.float64)
    base = np.ascontiguousarray(base, dtype=np.float64)
    delta = np.ascontiguousarray(delta, dtype=np.float64)
    n = X0.shape[0]
    if (P.ndim != 2 or P.shape[0] != n or L.ndim != 2 or L.shape[0] != n or base.ndim != 2
            or base.shape[0] != n or delta.shape != (3 * n_steps + 1, base.shape[1])):
        raise ValueError(f"P, L and base need one row per aircraft ({n}) and delta "
                         f"(3 n_steps + 1, {base.shape[1] if base.ndim == 2 else '?'}); got "
                         f"{P.shape}, {L.shape}, {base.shape}, {delta.shape}")
    save_every = int(save_every)
    if save_every < 1:
        raise ValueError("save_every must be a positive integer")
    rows = n_steps // save_every + 1
    gusty = any(time_varying(P[i], int(P[i, eom.P_AIR])) for i in range(n))
    records = np.full((n, rows, X0.shape[1]), np.nan)
    controls = np.full((n, rows, N_CONTROL + (N_DIST if gusty else 0)), np.nan)
    status = np.empty(n, dtype=np.int64)
    steps = np.empty(n, dtype=np.int64)
    args = (X0, base, delta, P, np.ascontiguousarray(E, dtype=np.float64), L, float(dt),
            int(n_steps), save_every, records, controls, status, steps)
    run_over_aircraft(batch_parallel if parallel else batch_serial, n, args, parallel)
    return records, controls, status, steps


@kernel
def law_at(X, cmd, P, L, E, ch, ctrl):
    """The law channels and controls at one state (Python side: trim, commands)."""
    pr = int(L[L_PROGRAM])
    regs = np.empty(int(L[pr + PR_NREGS]))
    law_init(L, regs)
    law_channels(X, cmd, ctrl, P, L, E, ch)
    law_controls(X, cmd, L, ch, regs, ctrl)
