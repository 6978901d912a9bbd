"""Round-Earth 6-DOF equations as numba kernels (docs/equations.md, "Round Earth").

The state propagates the centre of mass in inertial space and the attitude as a
quaternion, which has no singular attitude::

    x = [r_i (3), v_i (3), q (4), omega_b (3), theta_e]

r_i, v_i: ECI position and inertial velocity (m, m/s); q: scalar-first unit quaternion of
C_bi (ECI to body); omega_b = [p q r]: body angular rate relative to inertial space, body
axes (rad/s); theta_e: the Earth's rotation angle since t = 0 (ECI and ECEF aligned then).

One evaluation composes the flat-Earth kernel's own stages (:mod:`.eom`): the air
(:func:`the_air`: the wind in the local NED frame by the flat Earth's disturbance stages,
twelve zeros in still air) -> air data relative to it ->
:func:`~.eom.body_aero` (the aerodynamic model, rotated to body axes) ->
:func:`~.eom.specific_forces` -> :func:`~.eom.flow_angle_rates` -> :func:`~.eom.aero_moments`
-> :func:`~.eom.rotational_accelerations`; only the kinematics, gravitation and the frames
differ.  The Earth's parameters travel as a second array ``E`` (:mod:`flightdyn.earth.model`).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..atmosphere import density_and_sound_speed, density_and_sound_speed_offset, geopotential
from ..disturbances.kernels import W_DT, earth_wind, wind_in_body, with_body_gusts
from ..earth.geodesy import geodetic_from_ecef
from ..earth.gravity import gravitation
from ..earth.model import E_A, E_E2, E_OMEGA
from . import eom
from .eom import P_AIR, P_B, P_CBAR, P_S

STATE_NAMES = ("x_eci", "y_eci", "z_eci", "vx_eci", "vy_eci", "vz_eci", "q0", "q1", "q2", "q3",
               "p", "q", "r", "theta_earth")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "1", "1", "1", "1", "rad/s", "rad/s",
               "rad/s", "rad")
N_STATE = 14
(S_RX, S_RY, S_RZ, S_VX, S_VY, S_VZ, S_Q0, S_Q1, S_Q2, S_Q3, S_P, S_Q, S_R,
 S_THETA_E) = range(N_STATE)

# Auxiliary outputs of one evaluation; R_UG ... R_WD the wind as on the flat Earth
# (eom.A_UG ...): body axes, the turbulence's rates, North-East-Down axes.
(R_VT, R_ALPHA, R_BETA, R_QBAR, R_MACH, R_RHO, R_A_SOUND, R_H, R_CLAT, R_SLAT, R_CLON,
 R_SLON, R_FX, R_FY, R_FZ, R_L, R_M, R_N, R_THRUST, R_ALPHADOT, R_BETADOT, R_GX, R_GY,
 R_GZ, R_UG, R_VG, R_WG, R_PG, R_QG, R_RG, R_WN, R_WE, R_WD) = range(33)
N_AUX = 33

STATUS_OK, STATUS_NONFINITE = 0, 2


@kernel(inline="always")
def dynamics(x, ctrl, P, E, xdot, aux):
    """Write dx/dt into ``xdot`` and the air data, geodetic position, forces and moments
    into ``aux`` (indices ``R_*``)."""
    rx, ry, rz, vx, vy, vz = x[0], x[1], x[2], x[3], x[4], x[5]
    q0, q1, q2, q3 = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    omega = E[E_OMEGA]
    # C_bi of the (normalised) quaternion
    k = 1.0 / (q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    c11 = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * k
    c12 = 2.0 * (q1 * q2 + q0 * q3) * k
    c13 = 2.0 * (q1 * q3 - q0 * q2) * k
    c21 = 2.0 * (q1 * q2 - q0 * q3) * k
    c22 = (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * k
    c23 = 2.0 * (q2 * q3 + q0 * q1) * k
    c31 = 2.0 * (q1 * q3 + q0 * q2) * k
    c32 = 2.0 * (q2 * q3 - q0 * q1) * k
    c33 = (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * k
    # Geodetic position: ECEF = R3(theta_e) ECI
    ce, se = np.cos(x[13]), np.sin(x[13])
    clat, slat, clon, slon, h = geodetic_from_ecef(ce * rx + se * ry, ce * ry - se * rx, rz,
                                                   E[E_A], E[E_E2])
    # Stage 1: air data.  Velocity and angular rate relative to the Earth, then relative
    # to the air, which moves with the Earth plus the wind (twelve zeros in still air).
    wx, wy, wz = vx + omega * ry, vy - omega * rx, vz
    u = c11 * wx + c12 * wy + c13 * wz
    v = c21 * wx + c22 * wy + c23 * wz
    w = c31 * wx + c32 * wy + c33 * wz
    pe, qe, re = p - c13 * omega, q - c23 * omega, r - c33 * omega
    air = the_air(x, ctrl, P, E, (c11, c12, c13, c21, c22, c23, c31, c32, c33), ce, se,
                  clat, slat, clon, slon, h, wx, wy, wz)
    ua, va, wa = u - air[0], v - air[1], w - air[2]
    vt, alpha, beta = eom.air_angles(ua, va, wa)
    rho, a_sound = atmosphere(P, h)
    qbar = 0.5 * rho * vt * vt
    mach = vt / a_sound
    # Stages 2-3: the flat-Earth kernel's aerodynamics and specific forces.
    c0, c_ad, c_bd = eom.body_aero(P, ua, va, wa, vt, alpha, beta, pe - air[3], qe - air[4],
                                   re - air[5], ctrl, rho, mach)
    fx0, fy0, fz0, ka, kb, tx = eom.specific_forces(P, rho, vt, qbar, c0, ctrl[3])
    # Stage 4: body-axis rate of the Earth-relative velocity at zero flow-angle rates,
    # v_b' = -omega_b x v_b + C_bi (g - Omega x v_i) + f, less the wind's body-axis rate
    # (air[9:12]): the rate of the air-relative velocity, then the flow-angle rates.
    gx, gy, gz = gravitation(rx, ry, rz, E)
    ax_, ay_, az_ = gx + omega * vy, gy - omega * vx, gz
    ud0 = r * v - q * w + c11 * ax_ + c12 * ay_ + c13 * az_ + fx0
    vd0 = p * w - r * u + c21 * ax_ + c22 * ay_ + c23 * az_ + fy0
    wd0 = q * u - p * v + c31 * ax_ + c32 * ay_ + c33 * az_ + fz0
    b, cbar = P[P_B], P[P_CBAR]
    alphadot, betadot, ad_hat, bd_hat = eom.flow_angle_rates(
        ua, va, wa, vt, ud0 - air[9], vd0 - air[10], wd0 - air[11], ka, kb, c_ad, c_bd, b,
        cbar)
    fx = fx0 + ka * c_ad[0] * alphadot + kb * c_bd[0] * betadot
    fy = fy0 + ka * c_ad[1] * alphadot + kb * c_bd[1] * betadot
    fz = fz0 + ka * c_ad[2] * alphadot + kb * c_bd[2] * betadot
    # Stage 5: moments and the rotational accelerations (inertial rates), corrected (10)-(12).
    l_mom, m_mom, n_mom = eom.aero_moments(qbar, P[P_S], b, cbar, c0, c_ad, c_bd, ad_hat,
                                           bd_hat)
    pdot, qdot, rdot = eom.rotational_accelerations(P, p, q, r, l_mom, m_mom, n_mom)
    # Stage 6: translation in ECI, v_i' = g + C_ib f; quaternion q' = q (x) (0, omega_b)/2.
    xdot[0], xdot[1], xdot[2] = vx, vy, vz
    xdot[3] = gx + c11 * fx + c21 * fy + c31 * fz
    xdot[4] = gy + c12 * fx + c22 * fy + c32 * fz
    xdot[5] = gz + c13 * fx + c23 * fy + c33 * fz
    xdot[6] = 0.5 * (-q1 * p - q2 * q - q3 * r)
    xdot[7] = 0.5 * (q0 * p + q2 * r - q3 * q)
    xdot[8] = 0.5 * (q0 * q + q3 * p - q1 * r)
    xdot[9] = 0.5 * (q0 * r + q1 * q - q2 * p)
    xdot[10], xdot[11], xdot[12] = pdot, qdot, rdot
    xdot[13] = omega
    aux[R_VT], aux[R_ALPHA], aux[R_BETA], aux[R_QBAR] = vt, alpha, beta, qbar
    aux[R_MACH], aux[R_RHO], aux[R_A_SOUND], aux[R_H] = mach, rho, a_sound, h
    aux[R_CLAT], aux[R_SLAT], aux[R_CLON], aux[R_SLON] = clat, slat, clon, slon
    aux[R_FX], aux[R_FY], aux[R_FZ] = fx, fy, fz
    aux[R_L], aux[R_M], aux[R_N], aux[R_THRUST] = l_mom, m_mom, n_mom, tx
    aux[R_ALPHADOT], aux[R_BETADOT] = alphadot, betadot
    aux[R_GX], aux[R_GY], aux[R_GZ] = gx, gy, gz
    for i in range(9):
        aux[R_UG + i] = air[i]


@kernel(inline="always")
def atmosphere(P, h):
    """(density, speed of sound) at geodetic altitude h: US 1976 at its geopotential
    altitude, on an ISA + dT day when the air block of ``P`` has a temperature offset."""
    o = int(P[P_AIR])
    if o != 0 and P[o + W_DT] != 0.0:
        return density_and_sound_speed_offset(geopotential(h), P[o + W_DT])
    return density_and_sound_speed(geopotential(h))


@kernel(inline="always")
def ned_axes(ce, se, clat, slat, clon, slon):
    """The local North, East and Down unit vectors in ECI axes (the rows of C_ni = C_ne
    C_ei), with ECEF = R3(theta_e) ECI and (ce, se) = (cos, sin) theta_e."""
    n1, n2, n3 = -slat * clon, -slat * slon, clat
    e1, e2 = -slon, clon
    d1, d2, d3 = -clat * clon, -clat * slon, -slat
    return ((n1 * ce - n2 * se, n1 * se + n2 * ce, n3),
            (e1 * ce - e2 * se, e1 * se + e2 * ce, 0.0 * e1),
            (d1 * ce - d2 * se, d1 * se + d2 * ce, d3))


@kernel(inline="always")
def local_frame(cb, nax, eax, dax, clat, slat, h, wx, wy, wz, E):
    """The local frame at the aircraft: (C_bn as nine values row by row, the velocity
    relative to the Earth in NED axes (v_N, v_E, v_D), the angular rate of the NED frame
    relative to inertial space in NED axes: the Earth's rate plus the transport rate
    (v_E/(R_N+h), -v_N/(R_M+h), -v_E tan(lat)/(R_N+h))).  ``cb`` is C_bi row by row,
    ``nax``, ``eax``, ``dax`` the NED axes in ECI (:func:`ned_axes`), (wx, wy, wz) the
    velocity relative to the Earth in ECI axes."""
    b11, b12, b13, b21, b22, b23, b31, b32, b33 = cb
    n1, n2, n3 = nax
    e1, e2, e3 = eax
    d1, d2, d3 = dax
    vn = n1 * wx + n2 * wy + n3 * wz
    ve = e1 * wx + e2 * wy + e3 * wz
    vd = d1 * wx + d2 * wy + d3 * wz
    # C_bn = C_bi C_in: element (i, j) = row i of C_bi . axis j of NED (in ECI)
    cbn = (b11 * n1 + b12 * n2 + b13 * n3, b11 * e1 + b12 * e2 + b13 * e3,
           b11 * d1 + b12 * d2 + b13 * d3,
           b21 * n1 + b22 * n2 + b23 * n3, b21 * e1 + b22 * e2 + b23 * e3,
           b21 * d1 + b22 * d2 + b23 * d3,
           b31 * n1 + b32 * n2 + b33 * n3, b31 * e1 + b32 * e2 + b33 * e3,
           b31 * d1 + b32 * d2 + b33 * d3)
    omega = E[E_OMEGA]
    w2 = 1.0 - E[E_E2] * slat * slat
    r_n = E[E_A] / np.sqrt(w2)
    r_m = E[E_A] * (1.0 - E[E_E2]) / (w2 * np.sqrt(w2))
    wn = omega * clat + ve / (r_n + h)
    we = -vn / (r_m + h)
    wd = -omega * slat - ve * (slat / clat) / (r_n + h)
    return cbn, vn, ve, vd, wn, we, wd


@kernel(inline="always")
def the_air(x, ctrl, P, E, cb, ce, se, clat, slat, clon, slon, h, wx, wy, wz):
    """Stage 0 over the round Earth: the flat Earth's twelve wind values
    (:func:`flightdyn.disturbances.kernels.body_wind`: u_g, v_g, w_g, p_g, q_g, r_g, W_N,
    W_E, W_D, and the body-axis rates of u_g, v_g, w_g), by the same stages of the
    disturbance evaluation, in the local NED frame at the aircraft: the wind is given in
    NED axes, rotated to body axes by C_bn, and its body-axis rate is
    -omega_bn x W_b + C_bn dW_ned/dt with omega_bn the body's rate relative to NED.
    Twelve zeros in still air (``P[P_AIR]`` 0), where nothing else is computed."""
    z = 0.0 * x[0] + 0.0
    o = int(P[P_AIR])
    if o == 0:
        return (z, z, z, z, z, z, z, z, z, z, z, z)
    nax, eax, dax = ned_axes(ce, se, clat, slat, clon, slon)
    cbn, vn, ve, vd, fn, fe, fd = local_frame(cb, nax, eax, dax, clat, slat, h, wx, wy, wz,
                                              E)
    wn, we, wd, gn, ge, gd, moving = earth_wind(ctrl, P, o, h, -vd, z)
    ub, vb, wb, dub, dvb, dwb = z, z, z, z, z, z
    if moving:
        c11, c12, c13, c21, c22, c23, c31, c32, c33 = cbn
        pn = x[10] - (c11 * fn + c12 * fe + c13 * fd)
        qn = x[11] - (c21 * fn + c22 * fe + c23 * fd)
        rn = x[12] - (c31 * fn + c32 * fe + c33 * fd)
        ub, vb, wb, dub, dvb, dwb = wind_in_body(cbn, pn, qn, rn, wn, we, wd, gn, ge, gd)
    return with_body_gusts(ctrl, z, ub, vb, wb, dub, dvb, dwb, wn, we, wd)


@kernel
def rhs(x, ctrl, P, E, xdot):
    """dx/dt only."""
    aux = np.empty(N_AUX, dtype=xdot.dtype)
    dynamics(x, ctrl, P, E, xdot, aux)


@kernel(inline="always")
def normalise_quaternion(x):
    n = np.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
    for i in range(6, 10):
        x[i] = x[i] / n


@kernel(inline="always")
def rk4_step(x, c0, c_half, c1, P, E, dt, k1, k2, k3, k4, tmp, aux):
    """One classical RK4 step of :func:`dynamics`, in place on ``x`` (controls at t,
    t + dt/2, t + dt), the quaternion renormalised after it.  One loop around one
    inlined :func:`dynamics` (as ``integrators.rk4_step``: one copy of the airframe to
    compile, not four)."""
    for stage in range(4):
        if stage == 0:
            dynamics(x, c0, P, E, k1, aux)
            k, h = k1, 0.5 * dt
        else:
            k = k2 if stage == 1 else (k3 if stage == 2 else k4)
            dynamics(tmp, c_half if stage < 3 else c1, P, E, k, aux)
            h = 0.5 * dt if stage == 1 else dt
        if stage < 3:
            for i in range(N_STATE):
                tmp[i] = x[i] + h * k[i]
    for i in range(N_STATE):
        x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    normalise_quaternion(x)


@kernel(inline="always")
def finite(x):
    for i in range(N_STATE):
        if not np.isfinite(x[i]):
            return False
    return True


@kernel
def rk4_run(x0, controls, P, E, dt, n_steps, save_every, states_out, step0):
    """Classical RK4 over :func:`dynamics` with the flat-Earth loop's conventions (controls
    three rows per step; see :mod:`.integrators`).  Returns (status, steps done, final
    state)."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    aux = np.empty(N_AUX)
    x = x0.copy()
    for k in range(n_steps):
        j = step0 + k
        if j % save_every == 0:
            states_out[j // save_every, :] = x
        c = 3 * k
        rk4_step(x, controls[c], controls[c + 1], controls[c + 2], P, E, dt, k1, k2, k3, k4,
                 tmp, aux)
        if not finite(x):
            return STATUS_NONFINITE, k + 1, x
    j = step0 + n_steps
    if j % save_every == 0 and j // save_every < states_out.shape[0]:
        states_out[j // save_every, :] = x
    return STATUS_OK, n_steps, x


@kernel
def outputs_at(states, controls, P, E, xdot_out, aux_out):
    """Evaluate the dynamics at each saved state (rows) for the derived outputs."""
    for k in range(states.shape[0]):
        dynamics(states[k], controls[k], P, E, xdot_out[k], aux_out[k])
