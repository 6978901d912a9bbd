"""Compiled trajectories for identification: the nonlinear equations of motion (the same
``eom.dynamics`` and RK4 step as :func:`flightdyn.simulate`) with the model outputs a flight
test measures, and the kinematic model of data-compatibility checking.

Every kernel here takes real or complex arrays (all of one dtype): a complex parameter or
initial state perturbed by i*h gives the exact sensitivity of every output in the imaginary
part (complex step; the equations of motion are complex-step safe, ``dynamics/eom.py``).
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel, prange
from ..aero.derivatives import derivative_coefficients
from ..complex_step import arcsin, sin_cos, sqrt
from ..dynamics import eom
from ..dynamics.state import N_STATE

# Model outputs, a subset of flightdyn.dynamics.state.OUTPUT_NAMES in this order.
MODEL_OUTPUTS = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "x_e", "y_e", "h",
                 "Vt", "alpha", "beta", "alpha_nb", "beta_nb", "alphadot", "betadot",
                 "a_x", "a_y", "a_z")
N_MODEL_OUTPUTS = len(MODEL_OUTPUTS)


@kernel
def _sensor_outputs(x, xdot, aux, P, y):
    """The measured quantities at one state: states, air data at the CG, the vane angles at
    the nose boom (v + omega x r_nb) and the specific force at the accelerometer
    (f_cg + omegadot x r_a + omega x (omega x r_a)), as ``simulate`` computes them."""
    for i in range(N_STATE):
        y[i] = x[i]
    y[12], y[13], y[14] = aux[eom.A_VT], aux[eom.A_ALPHA], aux[eom.A_BETA]
    p, q, r = x[3], x[4], x[5]
    xn, yn, zn = P[eom.P_XNB], P[eom.P_YNB], P[eom.P_ZNB]
    u_nb = x[0] + q * zn - r * yn
    v_nb = x[1] + r * xn - p * zn
    w_nb = x[2] + p * yn - q * xn
    vt_nb = sqrt(u_nb * u_nb + v_nb * v_nb + w_nb * w_nb)
    y[15] = eom.safe_atan2(w_nb, u_nb)
    y[16] = arcsin(v_nb / vt_nb)
    y[17], y[18] = aux[eom.A_ALPHADOT], aux[eom.A_BETADOT]
    xa, ya, za = P[eom.P_XA], P[eom.P_YA], P[eom.P_ZA]
    pd, qd, rd = xdot[3], xdot[4], xdot[5]
    # omega x r_a and omega x (omega x r_a)
    cx, cy, cz = q * za - r * ya, r * xa - p * za, p * ya - q * xa
    y[19] = aux[eom.A_FX] + (qd * za - rd * ya) + (q * cz - r * cy)
    y[20] = aux[eom.A_FY] + (rd * xa - pd * za) + (r * cx - p * cz)
    y[21] = aux[eom.A_FZ] + (pd * ya - qd * xa) + (p * cy - q * cx)


@kernel
def _scratch(x0):
    """RK4 work arrays of x0's size and dtype (k1..k4, a stage state) and two of the
    auxiliary outputs' size."""
    return (np.empty_like(x0), np.empty_like(x0), np.empty_like(x0), np.empty_like(x0),
            np.empty_like(x0), np.zeros(eom.N_AUX) * x0[0], np.zeros(eom.N_AUX) * x0[0])


# ---------------------------------------------------------------------------------------
# Free aerodynamic coefficients.  The packed P holds flags the dispatch branches on (real
# only), so the free data travel separately as a block K (real or complex) laid out as a
# DerivativeModel's: MODE_DERIVATIVES, K is the aircraft's own derivative model (the block
# P[P_AERO:], its entries freed); MODE_INCREMENTS, K is a derivative model of increments
# added to the coefficients of whatever model the aircraft has (tables, stall, DAVE-ML,
# with the file's own [aero.increments]); MODE_MODEL, the aircraft's model as it is (K is
# not read).
MODE_DERIVATIVES, MODE_INCREMENTS, MODE_MODEL = 0, 1, 2


@kernel(inline="always")
def block_dynamics(mode, x, ctrl, P, K, xdot, aux):
    """eom.dynamics with the aerodynamic data of block ``K`` (see ``MODE_*`` above)."""
    air = eom.the_air(x, ctrl, P)              # the aerodynamics see the air-relative motion
    ua, va, wa = x[0] - air[0], x[1] - air[1], x[2] - air[2]
    pa, qa, ra = x[3] - air[3], x[4] - air[4], x[5] - air[5]
    vt, alpha, beta, rho, qbar, mach = eom.air_data(ua, va, wa, x[11], P)
    if mode == MODE_DERIVATIVES:
        c0, c_ad, c_bd = derivative_coefficients(K, 0, alpha, beta, vt, pa, qa, ra, ctrl[0],
                                                 ctrl[1], ctrl[2], P[eom.P_B], P[eom.P_CBAR])
        ca, sa, cb, sb = eom.flow_angle_trig(ua, va, wa, vt)
        c0 = eom._to_body(K, 0, ca, sa, cb, sb, c0)
        c_ad = eom._to_body(K, 0, ca, sa, cb, sb, c_ad)
        c_bd = eom._to_body(K, 0, ca, sa, cb, sb, c_bd)
    else:
        c0, c_ad, c_bd = eom.body_aero(P, ua, va, wa, vt, alpha, beta, pa, qa, ra, ctrl, rho,
                                       mach)
        if mode == MODE_INCREMENTS:
            c0, c_ad, c_bd = eom.add_increments(K, 0, c0, c_ad, c_bd, ua, va, wa, vt, alpha,
                                                beta, pa, qa, ra, ctrl, P[eom.P_B],
                                                P[eom.P_CBAR])
    eom._motion(x, ctrl, P, air, vt, rho, qbar, mach, alpha, beta, c0, c_ad, c_bd, xdot, aux)


@kernel
def fly_block(x0, controls, P, K, mode, dt, n_steps, out):
    """RK4 from ``x0`` over ``n_steps`` with :func:`block_dynamics` (controls: 3 rows per
    step, as ``rk4_run``, and one more row at the last sample); writes the model outputs at
    the n_steps + 1 sample times into ``out`` (rows) and returns the number of samples
    written (fewer when the state stops being finite).  The classical RK4 step of
    ``integrators.rk4_step``: its four stages and the last sample's evaluation are one loop
    around one call (each call site would inline and compile the airframe again)."""
    k1, k2, k3, k4, tmp, aux, aux_tmp = _scratch(x0)
    x = x0.copy()
    for k in range(n_steps + 1):
        c = 3 * k
        stages = 1 if k == n_steps else 4
        for stage in range(stages):
            if stage == 0:
                s, row, kv, av = x, c, k1, aux
            elif stage == 1:
                s, row, kv, av = tmp, c + 1, k2, aux_tmp
            elif stage == 2:
                s, row, kv, av = tmp, c + 1, k3, aux_tmp
            else:
                s, row, kv, av = tmp, c + 2, k4, aux_tmp
            block_dynamics(mode, s, controls[row], P, K, kv, av)
            if stage == 0:
                _sensor_outputs(x, k1, aux, P, out[k])
            if stage < 3 and stages == 4:
                h = dt if stage == 2 else 0.5 * dt
                for i in range(N_STATE):
                    tmp[i] = x[i] + h * kv[i]
        if k == n_steps:
            break
        for i in range(N_STATE):
            x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            if not np.isfinite(x[i].real):
                return k + 1
    return n_steps + 1


@kernel(parallel=True)
def fly_sensitivities(x0, controls, controls_c, P, K, mode, dt, n_steps, kind, index, dest,
                      out_idx, h, out, S):
    """:func:`fly_block` from ``x0`` into ``out`` (real) and, for each entry j of ``kind``,
    the complex-step trajectory with ``x0[index[j]]`` (kind 0) or ``K[index[j]]`` (kind 1)
    perturbed by i h: ``S[k, m, dest[j]]`` = Im y_out_idx[m](t_k) / h, the exact
    sensitivity.  The trajectories run in parallel over numba's threads (the real one first,
    in the first thread's share).  Returns the fewest samples any trajectory wrote."""
    n_par = kind.shape[0]
    done = np.empty(n_par + 1, dtype=np.int64)
    for j in prange(n_par + 1):
        if j == 0:
            done[0] = fly_block(x0, controls, P, K, mode, dt, n_steps, out)
        else:
            i = np.int64(j) - 1            # prange's index is unsigned
            xc = x0.astype(np.complex128)
            kc = K.astype(np.complex128)
            if kind[i] == 0:
                xc[index[i]] += h * 1j
            else:
                kc[index[i]] += h * 1j
            yc = np.empty((n_steps + 1, N_MODEL_OUTPUTS), dtype=np.complex128)
            done[j] = fly_block(xc, controls_c, P, kc, mode, dt, n_steps, yc)
            for k in range(n_steps + 1):
                for m in range(out_idx.shape[0]):
                    S[k, m, dest[i]] = yc[k, out_idx[m]].imag / h
    return done.min()


# ---------------------------------------------------------------------------------------
# Kinematic model of flight path reconstruction (data compatibility): states
# [u v w phi theta psi h], inputs the measured specific force at the CG and body rates.
(B_AX, B_AY, B_AZ, B_P, B_Q, B_R, K_ALPHA, B_ALPHA, K_BETA, B_BETA, B_VT) = range(11)
N_KIN_PARAMS = 11
KIN_OUTPUTS = ("Vt", "alpha_nb", "beta_nb", "phi", "theta", "psi", "h")


@kernel
def _kinematics(x, f, w, g, xdot):
    """(4)-(6) with the specific force f given, (22)-(24) and hdot of (27)."""
    u, v, wv, phi, theta = x[0], x[1], x[2], x[3], x[4]
    p, q, r = w[0], w[1], w[2]
    sth, cth = sin_cos(theta)
    sph, cph = sin_cos(phi)
    xdot[0] = r * v - q * wv - g * sth + f[0]
    xdot[1] = p * wv - r * u + g * cth * sph + f[1]
    xdot[2] = q * u - p * v + g * cth * cph + f[2]
    xdot[3] = p + sth / cth * (q * sph + r * cph)
    xdot[4] = q * cph - r * sph
    xdot[5] = (q * sph + r * cph) / cth
    xdot[6] = u * sth - v * cth * sph - wv * cth * cph


@kernel
def _kin_inputs(row, b, r_a, f, w):
    """Rates less the gyro biases; specific force at the CG: the accelerometer's (row[0:3]
    already less omegadot x r_a) less its biases and omega x (omega x r_a)."""
    for i in range(3):
        w[i] = row[3 + i] - b[3 + i]
    cx = w[1] * r_a[2] - w[2] * r_a[1]
    cy = w[2] * r_a[0] - w[0] * r_a[2]
    cz = w[0] * r_a[1] - w[1] * r_a[0]
    f[0] = row[0] - b[0] - (w[1] * cz - w[2] * cy)
    f[1] = row[1] - b[1] - (w[2] * cx - w[0] * cz)
    f[2] = row[2] - b[2] - (w[0] * cy - w[1] * cx)


@kernel
def fly_kinematics(x0, inputs, mid, b, g, dt, r_a, r_nb, out):
    """RK4 of the kinematic model from ``x0`` with measured inputs (rows [f_x f_y f_z p q r]
    at the samples, ``mid`` at the half steps; f is the accelerometer's less omegadot x r_a)
    corrected by :func:`_kin_inputs` with the errors ``b`` (layout ``B_*``);
    ``out`` rows: the outputs :data:`KIN_OUTPUTS` with vane scale factors and offsets."""
    n = inputs.shape[0]
    x = x0.copy()
    k1, k2, k3, k4, tmp, _, _ = _scratch(x0)
    f = np.zeros(3) * b[0]
    w = np.zeros(3) * b[0]
    for k in range(n):
        _kin_inputs(inputs[k], b, r_a, f, w)
        _kin_outputs(x, w, b, r_nb, out[k])
        if k == n - 1:
            break
        _kinematics(x, f, w, g, k1)
        _kin_inputs(mid[k], b, r_a, f, w)
        for i in range(7):
            tmp[i] = x[i] + 0.5 * dt * k1[i]
        _kinematics(tmp, f, w, g, k2)
        for i in range(7):
            tmp[i] = x[i] + 0.5 * dt * k2[i]
        _kinematics(tmp, f, w, g, k3)
        _kin_inputs(inputs[k + 1], b, r_a, f, w)
        for i in range(7):
            tmp[i] = x[i] + dt * k3[i]
        _kinematics(tmp, f, w, g, k4)
        for i in range(7):
            x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel
def _kin_outputs(x, w, b, r_nb, y):
    p, q, r = w[0], w[1], w[2]
    xn, yn, zn = r_nb[0], r_nb[1], r_nb[2]
    u_nb = x[0] + q * zn - r * yn
    v_nb = x[1] + r * xn - p * zn
    w_nb = x[2] + p * yn - q * xn
    vt_nb = sqrt(u_nb * u_nb + v_nb * v_nb + w_nb * w_nb)
    vt = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    y[0] = vt + b[B_VT]
    y[1] = (1.0 + b[K_ALPHA]) * eom.safe_atan2(w_nb, u_nb) + b[B_ALPHA]
    y[2] = (1.0 + b[K_BETA]) * arcsin(v_nb / vt_nb) + b[B_BETA]
    y[3], y[4], y[5], y[6] = x[3], x[4], x[5], x[6]


@kernel
def fly_kinematics_many(x0s, inputs, mid, bs, g, dt, r_a, r_nb, out):
    for j in range(x0s.shape[0]):
        fly_kinematics(x0s[j], inputs, mid, bs[j], g, dt, r_a, r_nb, out[j])


# ---------------------------------------------------------------------------------------
# Explicit linear model xdot = A x + B u, y = C x + G u (G folds H and D), by RK4.
@kernel
def fly_linear(A, B, C, G, x0, controls, dt, n_steps, out):
    """RK4 of xdot = A x + B u from ``x0`` (controls as :func:`fly_block`); ``out`` rows are
    y = C x + G u at the n_steps + 1 samples."""
    n = x0.shape[0]
    x = x0.copy()
    k1, k2, k3, k4, tmp, _, _ = _scratch(x0)
    for k in range(n_steps + 1):
        c = 3 * k
        out[k] = C @ x + G @ controls[c]
        if k == n_steps:
            break
        k1[:] = A @ x + B @ controls[c]
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k1[i]
        k2[:] = A @ tmp + B @ controls[c + 1]
        for i in range(n):
            tmp[i] = x[i] + 0.5 * dt * k2[i]
        k3[:] = A @ tmp + B @ controls[c + 1]
        for i in range(n):
            tmp[i] = x[i] + dt * k3[i]
        k4[:] = A @ tmp + B @ controls[c + 2]
        for i in range(n):
            x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
