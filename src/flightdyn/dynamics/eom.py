"""Nonlinear 6-DOF equations of motion in body axes (docs/equations.md section 2), as kernels.

One time derivative is composed of stages, each a small function:

    air data -> aerodynamic coefficients -> forces and moments -> accelerations
    (solving the implicit flow-angle-rate terms exactly) -> kinematics and navigation

All kernels are complex-step safe (no abs, no atan2 on complex values, branches on the real
part), so :mod:`flightdyn.linear` can differentiate them exactly; their square roots, sines,
powers and the like are those of :mod:`flightdyn.complex_step` (numpy's for real values,
first-order forms for complex steps).

Parameters travel as one float64 array ``P`` (layout below, built by
:func:`flightdyn.dynamics.params.pack`); the aerodynamic model's data start at ``P_AERO``.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from ..complex_step import arcsin, power, reciprocal, sin_cos, sqrt
from ..complex_step import atan2 as safe_atan2  # noqa: F401  (atan2 complex steps pass)
from ..aero.derivatives import derivative_coefficients
from ..aero.kernels import aero_coefficients
from ..atmosphere import RHO0, density_and_sound_speed, density_and_sound_speed_offset
from ..daveml.kernel import daveml_thrust
from ..disturbances.kernels import W_DT, body_wind

# Packed parameter layout.
(P_MASS, P_IXX, P_IYY, P_IZZ, P_IXZ, P_S, P_B, P_CBAR, P_G, P_TMAX, P_RHO_EXP, P_V_EXP,
 P_VREF_T, P_HENG, P_XA, P_YA, P_ZA, P_XNB, P_YNB, P_ZNB, P_AERO_KIND, P_ATMO_FROZEN,
 P_ATMO_H) = range(23)
P_INERTIA = 23          # c1..c9 of (13)-(21) in P[P_INERTIA:P_INERTIA + 9], set by pack
P_PROPULSION = 32       # offset of a propulsion model's block in P (0: the thrust law)
P_AIR = 33              # offset of the air block (disturbances.pack); 0 = ISA, still air
P_INCREMENTS = 34       # offset of a block of coefficient increments ([aero.increments]: a
                        # derivative model's block added to the model's coefficients); 0: none
# A Python int on purpose: kernels pass it to the aerodynamic chain as a literal, which
# compiles the chain's parameter offsets in as constants (an int64 offset made the batch
# kernel 20 % slower).  Python code must not call an offset-taking kernel with it (that
# would compile the chain a second time, for int64): it calls :func:`rate_coefficients`.
P_AERO = 35

# Extra quantities returned by :func:`dynamics` besides the state derivative.
(A_VT, A_ALPHA, A_BETA, A_QBAR, A_ALPHADOT, A_BETADOT, A_VTDOT, A_FX, A_FY, A_FZ,
 A_MACH, A_RHO, A_THRUST) = range(13)
# The air (docs/equations.md, "Flight in wind"): wind in body axes (u_g, v_g, w_g), the
# turbulence's rates, the wind in North-East-Down axes, the air-relative accelerations.
(A_UG, A_VG, A_WG, A_PG, A_QG, A_RG, A_WN, A_WE, A_WD, A_UADOT, A_VADOT,
 A_WADOT) = range(13, 25)
N_AUX = 25

# Below this true airspeed (m/s) the flow-angle rates alphadot, betadot (undefined at rest)
# and their terms are switched off: a body may start from rest (docs/equations.md).
V_RATE_MIN = 0.01


@kernel
def air_angles(u, v, w):
    """(Vt, alpha, beta) from body velocities, inverse of (1)-(3)."""
    vt = sqrt(u * u + v * v + w * w)
    if vt.real == 0.0:                  # at rest: flow angles undefined, taken as zero
        return vt, 0.0 * vt, 0.0 * vt
    return vt, safe_atan2(w, u), arcsin(v / vt)


@kernel
def inertia_constants(ixx, iyy, izz, ixz):
    """c1..c9 of (13)-(21), with the corrected c8 (docs/equations.md section 2)."""
    gam = ixx * izz - ixz * ixz
    c1 = ((iyy - izz) * izz - ixz * ixz) / gam
    c2 = (ixx - iyy + izz) * ixz / gam
    c3 = izz / gam
    c4 = ixz / gam
    c5 = (izz - ixx) / iyy
    c6 = ixz / iyy
    c7 = 1.0 / iyy
    c8 = ((ixx - iyy) * ixx + ixz * ixz) / gam       # Correction: the document has -Ixz^2
    c9 = ixx / gam
    return c1, c2, c3, c4, c5, c6, c7, c8, c9


@kernel
def rotational_accelerations(P, p, q, r, l_moment, m_moment, n_moment):
    """(10)-(12), corrected form (docs/equations.md section 2); moments in N m, body axes."""
    o = P_INERTIA                       # c1..c9 precomputed by pack (inertia_constants)
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = (P[o], P[o + 1], P[o + 2], P[o + 3], P[o + 4],
                                          P[o + 5], P[o + 6], P[o + 7], P[o + 8])
    h = P[P_HENG]
    pdot = (c1 * r + c2 * p + c4 * h) * q + c3 * l_moment + c4 * n_moment
    qdot = (c5 * p - c7 * h) * r - c6 * (p * p - r * r) + c7 * m_moment
    rdot = (c8 * p - c2 * r + c9 * h) * q + c4 * l_moment + c9 * n_moment
    return pdot, qdot, rdot


@kernel
def wind_to_body(cd, cy, cl, alpha, beta):
    """Wind-axis drag, side force, lift coefficients -> body Cx, Cy, Cz (docs/equations.md
    section 2)."""
    return _wind_to_body(cd, cy, cl, np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta))


@kernel
def _wind_to_body(cd, cy, cl, ca, sa, cb, sb):
    cx = -cd * ca * cb - cy * ca * sb + cl * sa
    cyb = -cd * sb + cy * cb
    cz = -cd * sa * cb - cy * sa * sb - cl * ca
    return cx, cyb, cz


@kernel
def stability_to_body(cx, cz, alpha):
    """Rotate an x-z pair from stability axes (current alpha) to body axes."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    return cx * ca - cz * sa, cx * sa + cz * ca


@kernel
def rate_coefficients(P, alpha, beta, vt, p, q, r, da, de, dr, rho, mach):
    """Body-axis coefficient gradients in alphadot_hat and betadot_hat of the aircraft's
    aero model (for Python callers: the offset goes in as the kernels' literal)."""
    _, c_ad, c_bd = aero_coefficients(int(P[P_AERO_KIND]), P, P_AERO, alpha, beta, vt, p, q, r,
                                      da, de, dr, P[P_B], P[P_CBAR], rho, mach)
    c_ad = body_coefficients(P, P_AERO, alpha, beta, c_ad)
    c_bd = body_coefficients(P, P_AERO, alpha, beta, c_bd)
    o = int(P[P_INCREMENTS])
    if o != 0:
        _, i_ad, i_bd = derivative_coefficients(P, o, alpha, beta, vt, p, q, r, da, de, dr,
                                                P[P_B], P[P_CBAR])
        c_ad = add6(c_ad, body_coefficients(P, o, alpha, beta, i_ad))
        c_bd = add6(c_bd, body_coefficients(P, o, alpha, beta, i_bd))
    return c_ad, c_bd


@kernel
def body_coefficients(K, o, alpha, beta, c):
    """The six coefficients of an aero model's declared frames -> body axes.
    ``K[o]`` = force-axes code (0 wind, 1 body), ``K[o+1]`` = moment-axes code."""
    return _to_body(K, o, np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta), c)


@kernel
def _to_body(K, o, ca, sa, cb, sb, c):
    """:func:`body_coefficients` with the flow-angle sines and cosines given."""
    cx, cy, cz = c[0], c[1], c[2]
    if K[o] == 0.0:
        cx, cy, cz = _wind_to_body(c[0], c[1], c[2], ca, sa, cb, sb)
    cl, cm, cn = c[3], c[4], c[5]
    if K[o + 1] == 2.0:
        cl, cn = c[3] * ca - c[5] * sa, c[3] * sa + c[5] * ca
    return cx, cy, cz, cl, cm, cn


@kernel
def thrust(P, rho, vt, throttle):
    """T = T_max dT (rho/rho0)^n_rho (Vt/V_ref)^n_V along +x body, or a propulsion model's
    thrust along +x body (a DAVE-ML block at P[P_PROPULSION])."""
    if P[P_PROPULSION] != 0.0:
        return daveml_thrust(P, int(P[P_PROPULSION]), rho, vt, throttle)
    t = P[P_TMAX] * throttle
    if P[P_RHO_EXP] != 0.0:
        t = t * power(rho / RHO0, P[P_RHO_EXP])
    if P[P_V_EXP] != 0.0:
        t = t * power(vt / P[P_VREF_T], P[P_V_EXP])
    return t


@kernel(inline="always")
def the_air(x, ctrl, P):
    """Stage 0: the attitude's sines and cosines and the wind at state x
    (:func:`flightdyn.disturbances.kernels.body_wind`): (the wind's twelve values, sin phi,
    cos phi, sin theta, cos theta, sin psi, cos psi).  The wind is twelve zeros in still
    air, where ``P[P_AIR]`` is 0, so the still-air path computes exactly what it did before
    wind existed; the sines and cosines serve the kinematics too."""
    trig = sin_cos(x[6]) + sin_cos(x[7]) + sin_cos(x[8])
    o = int(P[P_AIR])
    if o == 0:
        z = 0.0 * x[0] + 0.0            # +0.0 (never -0.0): x - z is exactly x
        return (z, z, z, z, z, z, z, z, z, z, z, z) + trig
    return body_wind(x, ctrl, P, o, trig) + trig


@kernel
def air_data(u, v, w, h, P):
    """Stage 1: air data from (1)-(3) inverted for the air-relative body velocity (u, v,
    w), and the atmosphere (ISA + the air block's temperature offset at altitude h, or
    frozen at P[P_ATMO_H]): (Vt, alpha, beta, rho, qbar, Mach)."""
    vt, alpha, beta = air_angles(u, v, w)
    h = h if P[P_ATMO_FROZEN] == 0.0 else P[P_ATMO_H] + 0.0 * h
    o = int(P[P_AIR])
    if o == 0:
        rho, a_sound = density_and_sound_speed(h)
    else:
        rho, a_sound = density_and_sound_speed_offset(h, P[o + W_DT])
    return vt, alpha, beta, rho, 0.5 * rho * vt * vt, vt / a_sound


@kernel
def flight_condition(x, P):
    """:func:`air_data` at state x in the steady air of ``P`` (no gusts or turbulence)."""
    air = the_air(x, x[:0], P)
    return air_data(x[0] - air[0], x[1] - air[1], x[2] - air[2], x[11], P)


@kernel
def flow_angle_trig(u, v, w, vt):
    """cos and sin of alpha and beta from (1)-(3) without trigonometric calls:
    cos alpha = u/sqrt(u^2 + w^2), sin alpha = w/sqrt(u^2 + w^2), cos beta =
    sqrt(u^2 + w^2)/Vt, sin beta = v/Vt (alpha = beta = 0 where :func:`air_angles` sets them)."""
    uw = sqrt(u * u + w * w)
    if vt.real == 0.0:
        return 1.0 + 0.0 * vt, 0.0 * vt, 1.0 + 0.0 * vt, 0.0 * vt
    inv_vt = reciprocal(vt)
    if uw.real == 0.0:                  # alpha = atan2(0, 0) = 0, beta = +-90 deg
        return 1.0 + 0.0 * vt, 0.0 * vt, uw * inv_vt, v * inv_vt
    inv_uw = reciprocal(uw)
    return u * inv_uw, w * inv_uw, uw * inv_vt, v * inv_vt


@kernel(inline="always")
def dynamics(x, ctrl, P, xdot, aux):
    """Write dx/dt into ``xdot`` and the air data, flow-angle rates and specific forces
    into ``aux`` (indices ``A_*``).  x = [u v w p q r phi theta psi x_E y_E h], inertial
    body velocities and rates; the aerodynamics see the air-relative ones (stage 0)."""
    air = the_air(x, ctrl, P)
    ua, va, wa = x[0] - air[0], x[1] - air[1], x[2] - air[2]
    vt, alpha, beta, rho, qbar, mach = air_data(ua, va, wa, x[11], P)
    c0, c_ad, c_bd = body_aero(P, ua, va, wa, vt, alpha, beta, x[3] - air[3], x[4] - air[4],
                               x[5] - air[5], ctrl, rho, mach)
    _motion(x, ctrl, P, air, vt, rho, qbar, mach, alpha, beta, c0, c_ad, c_bd, xdot, aux)


@kernel(inline="always")
def body_aero(P, u, v, w, vt, alpha, beta, p, q, r, ctrl, rho, mach):
    """Stage 2: aerodynamic coefficients from the model's kernel, rotated to body axes
    (value, d/d alphadot_hat, d/d betadot_hat), plus the file's increments if it has any.  u, v, w, p, q, r are the body-axis
    velocity and angular rate relative to the air; shared by the round-Earth equations."""
    kind = int(P[P_AERO_KIND])
    c0, c_ad, c_bd = aero_coefficients(kind, P, P_AERO, alpha, beta, vt, p, q, r,
                                       ctrl[0], ctrl[1], ctrl[2], P[P_B], P[P_CBAR], rho, mach)
    if kind != 0:
        ca, sa, cb, sb = flow_angle_trig(u, v, w, vt)
        c0 = _to_body(P, P_AERO, ca, sa, cb, sb, c0)
        c_ad = _to_body(P, P_AERO, ca, sa, cb, sb, c_ad)
        c_bd = _to_body(P, P_AERO, ca, sa, cb, sb, c_bd)
    o = int(P[P_INCREMENTS])
    if o != 0:
        c0, c_ad, c_bd = add_increments(P, o, c0, c_ad, c_bd, u, v, w, vt, alpha, beta, p, q,
                                        r, ctrl, P[P_B], P[P_CBAR])
    return c0, c_ad, c_bd


@kernel(inline="always")
def add6(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5]


@kernel
def add_increments(K, o, c0, c_ad, c_bd, u, v, w, vt, alpha, beta, p, q, r, ctrl, b, cbar):
    """Body-axis coefficients (value, d/d alphadot_hat, d/d betadot_hat) plus the
    increments of the derivative-model block ``K[o:]`` ([aero.increments],
    docs/aircraft-format.md), rotated to body axes from its own frames."""
    d0, d_ad, d_bd = derivative_coefficients(K, o, alpha, beta, vt, p, q, r, ctrl[0], ctrl[1],
                                             ctrl[2], b, cbar)
    ca, sa, cb, sb = flow_angle_trig(u, v, w, vt)
    return (add6(c0, _to_body(K, o, ca, sa, cb, sb, d0)),
            add6(c_ad, _to_body(K, o, ca, sa, cb, sb, d_ad)),
            add6(c_bd, _to_body(K, o, ca, sa, cb, sb, d_bd)))


@kernel
def dynamics_with(x, ctrl, P, c0, c_ad, c_bd, xdot, aux):
    """Stages 3-6 given the body-axis coefficients (value, d/d alphadot_hat,
    d/d betadot_hat): the entry point for aerodynamic models evaluated outside numba."""
    air = the_air(x, ctrl, P)
    vt, alpha, beta, rho, qbar, mach = air_data(x[0] - air[0], x[1] - air[1], x[2] - air[2],
                                                x[11], P)
    _motion(x, ctrl, P, air, vt, rho, qbar, mach, alpha, beta, c0, c_ad, c_bd, xdot, aux)


@kernel(inline="always")
def _motion(x, ctrl, P, air, vt, rho, qbar, mach, alpha, beta, c0, c_ad, c_bd, xdot, aux):
    """Stages 3-6: forces, accelerations (with the exact flow-angle-rate solve), moments,
    kinematics and navigation.  The flow-angle rates are those of the air-relative
    velocity v - W_b, whose rate is vdot - dW_b/dt (``air[9:12]``); ``air[12:18]`` are the
    attitude's sines and cosines (:func:`the_air`)."""
    u, v, w, p, q, r = x[0], x[1], x[2], x[3], x[4], x[5]
    ua, va, wa = u - air[0], v - air[1], w - air[2]
    m, s, b, cbar, g = P[P_MASS], P[P_S], P[P_B], P[P_CBAR], P[P_G]
    fx0, fy0, fz0, ka, kb, tx = specific_forces(P, rho, vt, qbar, c0, ctrl[3])
    # Stage 4: translational accelerations (4)-(6), affine in alphadot and betadot.
    sph, cph, sth, cth = air[12], air[13], air[14], air[15]     # stage 0's
    ud0 = r * v - q * w - g * sth + fx0
    vd0 = p * w - r * u + g * cth * sph + fy0
    wd0 = q * u - p * v + g * cth * cph + fz0
    alphadot, betadot, ad_hat, bd_hat = flow_angle_rates(
        ua, va, wa, vt, ud0 - air[9], vd0 - air[10], wd0 - air[11], ka, kb, c_ad, c_bd, b, cbar)
    fx = fx0 + ka * c_ad[0] * alphadot + kb * c_bd[0] * betadot
    fy = fy0 + ka * c_ad[1] * alphadot + kb * c_bd[1] * betadot
    fz = fz0 + ka * c_ad[2] * alphadot + kb * c_bd[2] * betadot
    udot = ud0 + fx - fx0
    vdot = vd0 + fy - fy0
    wdot = wd0 + fz - fz0
    # Stage 5: moments and rotational accelerations, corrected (10)-(12).
    l_mom, m_mom, n_mom = aero_moments(qbar, s, b, cbar, c0, c_ad, c_bd, ad_hat, bd_hat)
    pdot, qdot, rdot = rotational_accelerations(P, p, q, r, l_mom, m_mom, n_mom)
    # Stage 6: attitude kinematics (22)-(24) and navigation (25)-(27), hdot = -z_E dot.
    inv_cth = reciprocal(cth)
    qr_sc = q * sph + r * cph
    phidot = p + sth * inv_cth * qr_sc
    thetadot = q * cph - r * sph
    psidot = qr_sc * inv_cth
    sps, cps = air[16], air[17]
    xdot[0], xdot[1], xdot[2] = udot, vdot, wdot
    xdot[3], xdot[4], xdot[5] = pdot, qdot, rdot
    xdot[6], xdot[7], xdot[8] = phidot, thetadot, psidot
    xdot[9] = (u * cps * cth + v * (cps * sth * sph - sps * cph)
               + w * (cps * sth * cph + sps * sph))
    xdot[10] = (u * sps * cth + v * (sps * sth * sph + cps * cph)
                + w * (sps * sth * cph - cps * sph))
    xdot[11] = u * sth - v * cth * sph - w * cth * cph
    aux[A_VT], aux[A_ALPHA], aux[A_BETA], aux[A_QBAR] = vt, alpha, beta, qbar
    aux[A_ALPHADOT], aux[A_BETADOT] = alphadot, betadot
    uadot, vadot, wadot = udot - air[9], vdot - air[10], wdot - air[11]
    aux[A_VTDOT] = (ua * uadot + va * vadot + wa * wadot) / vt
    aux[A_FX], aux[A_FY], aux[A_FZ] = fx, fy, fz
    aux[A_MACH], aux[A_RHO], aux[A_THRUST] = mach, rho, tx
    aux[A_UG], aux[A_VG], aux[A_WG] = air[0], air[1], air[2]
    aux[A_PG], aux[A_QG], aux[A_RG] = air[3], air[4], air[5]
    aux[A_WN], aux[A_WE], aux[A_WD] = air[6], air[7], air[8]
    aux[A_UADOT], aux[A_VADOT], aux[A_WADOT] = uadot, vadot, wadot


@kernel(inline="always")
def specific_forces(P, rho, vt, qbar, c0, throttle):
    """Stage 3: forces (aero + thrust) per unit mass, body axes, at zero flow-angle rates,
    and their gains per unit of alphadot and betadot: (fx0, fy0, fz0, ka, kb, thrust)."""
    m, s, b, cbar = P[P_MASS], P[P_S], P[P_B], P[P_CBAR]
    tx = thrust(P, rho, vt, throttle)
    inv_m = 1.0 / m
    k_rate = 0.25 * rho * vt * s * inv_m
    ka = k_rate * cbar                  # qbar S/m * cbar/(2 Vt): per unit alphadot
    kb = k_rate * b
    qsm = qbar * s * inv_m
    fx0 = qsm * c0[0] + tx * inv_m
    fy0 = qsm * c0[1]
    fz0 = qsm * c0[2]
    return fx0, fy0, fz0, ka, kb, tx


@kernel(inline="always")
def flow_angle_rates(u, v, w, vt, ud0, vd0, wd0, ka, kb, c_ad, c_bd, b, cbar):
    """Stage 4b: (alphadot, betadot, alphadot_hat, betadot_hat) given the body-axis
    accelerations at zero flow-angle rates (ud0, vd0, wd0) relative to the air.
    alphadot = A . (udot, vdot, wdot), betadot = B . (udot, vdot, wdot), from (7)-(9); the
    forces are affine in both, so the 2x2 system is solved exactly (not lagged).  Below
    V_RATE_MIN (and flying exactly sideways) the flow-angle rates are undefined and zero."""
    uw2 = u * u + w * w
    alphadot, betadot = 0.0 * vt, 0.0 * vt
    if vt.real > V_RATE_MIN and uw2.real > 0.0:
        inv_uw2 = reciprocal(uw2)
        ax_, az_ = -w * inv_uw2, u * inv_uw2
        inv_den = reciprocal(vt * vt * sqrt(uw2))
        bx_, by_, bz_ = -v * u * inv_den, (vt * vt - v * v) * inv_den, -v * w * inv_den
        a0 = ax_ * ud0 + az_ * wd0
        b0 = bx_ * ud0 + by_ * vd0 + bz_ * wd0
        aa = ka * (ax_ * c_ad[0] + az_ * c_ad[2])
        ab = kb * (ax_ * c_bd[0] + az_ * c_bd[2])
        ba = ka * (bx_ * c_ad[0] + by_ * c_ad[1] + bz_ * c_ad[2])
        bb = kb * (bx_ * c_bd[0] + by_ * c_bd[1] + bz_ * c_bd[2])
        # (1 - aa) ad - ab bd = a0 ;  -ba ad + (1 - bb) bd = b0
        det = (1.0 - aa) * (1.0 - bb) - ab * ba
        inv_det = reciprocal(det)
        alphadot = (a0 * (1.0 - bb) + ab * b0) * inv_det
        betadot = ((1.0 - aa) * b0 + ba * a0) * inv_det
        half_inv_vt = 0.5 / vt
        ad_hat = alphadot * cbar * half_inv_vt
        bd_hat = betadot * b * half_inv_vt
    else:
        ad_hat, bd_hat = 0.0 * vt, 0.0 * vt
    return alphadot, betadot, ad_hat, bd_hat


@kernel(inline="always")
def aero_moments(qbar, s, b, cbar, c0, c_ad, c_bd, ad_hat, bd_hat):
    """Stage 5a: aerodynamic moments (N m, body axes) from the body-axis coefficients."""
    qs = qbar * s
    l_mom = qs * b * (c0[3] + c_ad[3] * ad_hat + c_bd[3] * bd_hat)
    m_mom = qs * cbar * (c0[4] + c_ad[4] * ad_hat + c_bd[4] * bd_hat)
    n_mom = qs * b * (c0[5] + c_ad[5] * ad_hat + c_bd[5] * bd_hat)
    return l_mom, m_mom, n_mom


@kernel
def rhs(x, ctrl, P, xdot):
    """dx/dt only (allocates a small scratch array for the auxiliary outputs)."""
    aux = np.empty(N_AUX, dtype=xdot.dtype)
    dynamics(x, ctrl, P, xdot, aux)
