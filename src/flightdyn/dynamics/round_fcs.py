"""A DAVE-ML control law in the loop over a round Earth: one compiled RK4 that flies
:func:`flightdyn.dynamics.round_earth.dynamics` with the surfaces a compiled DAVE-ML
program (:func:`flightdyn.daveml.kernel.run_program`) computes from the state at every
stage (docs/fcs.md, "DAVE-ML control laws").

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

from .._jit import kernel
from ..atmosphere import density_and_sound_speed
from ..daveml.kernel import PR_INIT, PR_NREGS, run_program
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
    ("v_n", "m/s", "velocity relative to the Earth, north"),
    ("v_e", "m/s", "velocity relative to the Earth, east"),
    ("v_d", "m/s", "velocity relative to the Earth, down"),
    ("mach", "1", "Mach number"), ("qbar", "Pa", "dynamic pressure"),
    ("rho", "kg/m^3", "air density"),
    ("xtrack_rate", "m/s", "ground speed x sin(ground track - course command): the rate "
                           "of the distance right of the commanded course line"),
)
LAW_CHANNEL_NAMES = tuple(n for n, _, _ in LAW_CHANNELS)
N_LAW_CHANNELS = len(LAW_CHANNELS)
(LC_H, LC_VT, LC_VEQ, LC_ALPHA, LC_BETA, LC_PHI, LC_THETA, LC_PSI, LC_P_NED, LC_Q_NED,
 LC_R_NED, LC_P, LC_Q, LC_R, LC_VN, LC_VE, LC_VD, LC_MACH, LC_QBAR, LC_RHO,
 LC_XTRACK_RATE) = range(N_LAW_CHANNELS)
SOURCE_CHANNEL, SOURCE_COMMAND, SOURCE_STATE = 0, 1, 2
(L_NIN, L_IN, L_NOUT, L_OUT, L_NSTATE, L_STATE, L_COURSE, L_PROGRAM) = range(8)
L_BASE = 8
L_LOWER = L_BASE + N_CONTROL
L_UPPER = L_LOWER + N_CONTROL
L_HEADER = L_UPPER + N_CONTROL


@kernel
def law_channels(x, cmd, P, L, E, ch):
    """The law channels ``LC_*`` at round-Earth state x (commands ``cmd`` for the course);
    the air data relative to the air (the steady wind of ``P``, as the equations see it)."""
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
    air = re_.the_air(x, x[:0], P, E, cb, ce, se, clat, slat, clon, slon, h, wx, wy, wz)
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
    ch[LC_VN], ch[LC_VE], ch[LC_VD] = vn, ve, vd
    ch[LC_MACH], ch[LC_QBAR], ch[LC_RHO] = vt / a_sound, 0.5 * rho * vt * vt, rho
    course = 0.0
    if L[L_COURSE] >= 0.0:
        course = cmd[int(L[L_COURSE])]
    ch[LC_XTRACK_RATE] = np.sqrt(vn * vn + ve * ve) * np.sin(np.arctan2(ve, vn) - course)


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
def cl_dynamics(X, cmd, P, E, L, Xdot, aux, ch, regs, ctrl):
    """dX/dt of the closed loop; the controls the law set are left in ``ctrl``."""
    law_channels(X, cmd, P, L, E, ch)
    law_controls(X, cmd, L, ch, regs, ctrl)
    re_.dynamics(X, ctrl, P, E, Xdot, aux)
    j = int(L[L_STATE])
    for i in range(int(L[L_NSTATE])):
        Xdot[re_.N_STATE + i] = L[j + 1] * ch[int(L[j])]
        j += 2


@kernel
def cl_run(X0, cmds, P, E, L, dt, n_steps, save_every, states_out, controls_out):
    """Classical RK4 of the closed loop (commands three rows per step, as the open-loop
    controls; quaternion renormalised after each step).  Saved rows hold X and the controls
    the law set at that instant.  Returns (status, steps done, final X)."""
    n = X0.shape[0]
    k1, k2, k3, k4, tmp = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    aux = np.empty(re_.N_AUX)
    ch = np.empty(N_LAW_CHANNELS)
    pr = int(L[L_PROGRAM])
    regs = np.empty(int(L[pr + PR_NREGS]))
    law_init(L, regs)
    ctrl = np.empty(N_CONTROL)
    X = X0.copy()
    for k in range(n_steps):
        c = 3 * k
        cl_dynamics(X, cmds[c], P, E, L, k1, aux, ch, regs, ctrl)
        if k % save_every == 0:
            states_out[k // save_every, :] = X
            controls_out[k // save_every, :] = ctrl
        for i in range(n):
            tmp[i] = X[i] + 0.5 * dt * k1[i]
        cl_dynamics(tmp, cmds[c + 1], P, E, L, k2, aux, ch, regs, ctrl)
        for i in range(n):
            tmp[i] = X[i] + 0.5 * dt * k2[i]
        cl_dynamics(tmp, cmds[c + 1], P, E, L, k3, aux, ch, regs, ctrl)
        for i in range(n):
            tmp[i] = X[i] + dt * k3[i]
        cl_dynamics(tmp, cmds[c + 2], P, E, L, k4, aux, ch, regs, ctrl)
        for i in range(n):
            X[i] = X[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        re_.normalise_quaternion(X)
        bad = False
        for i in range(n):
            if not np.isfinite(X[i]):
                bad = True
        if bad:
            return re_.STATUS_NONFINITE, k + 1, X
    if n_steps % save_every == 0 and n_steps // save_every < states_out.shape[0]:
        cl_dynamics(X, cmds[3 * n_steps], P, E, L, k1, aux, ch, regs, ctrl)
        states_out[n_steps // save_every, :] = X
        controls_out[n_steps // save_every, :] = ctrl
    return re_.STATUS_OK, n_steps, X


@kernel
def law_at(X, cmd, P, L, E, ch, ctrl):
    """The law channels and controls at one state (Python side: trim, commands)."""
    pr = int(L[L_PROGRAM])
    regs = np.empty(int(L[pr + PR_NREGS]))
    law_init(L, regs)
    law_channels(X, cmd, P, L, E, ch)
    law_controls(X, cmd, L, ch, regs, ctrl)
