"""Two routes from an aircraft at a trim to its dimensional derivatives (docs/equations.md,
sections 3 and 7).

* :func:`exact_derivatives` (route 2): exact derivatives of the nonlinear model of
  docs/equations.md section 2 at the trim, by complex step through the numba kernel, for any
  aerodynamic model with a kernel (central differences only for models evaluated in Python,
  which cannot take complex numbers; the set's ``metadata["method"]`` says which).
* :func:`analytic_derivatives` (route 1): the textbook closed forms of docs/equations.md
  section 7 applied to a stability-derivative model's nondimensional coefficients at the
  trim, generalized to every derivative the model has.  Routes 1 and 2 agree to rounding for such a model.

How route 2 separates the acceleration derivatives
--------------------------------------------------
The kernel solves the implicit flow-angle-rate terms exactly, so its Jacobian is the
*explicit* one, J = E_b^-1 K with E_b the mass matrix of the linearized equations,

    E_b = M - F_ad a^T - F_bd b^T        (6 x 6, rows u..r, columns udot..rdot)

where M is the identity plus the -Ixz/Ixx, -Ixz/Izz coupling, F_ad and F_bd are the
normalized forces and moments per unit alphadot and betadot at the trim (the aerodynamic
model's own d/d(alphadot c/2V) gradient, which is exact because coefficients are affine in the
flow-angle rates, docs/equations.md section 2), and a, b are the gradients of (8) and (9) with
respect to (udot, vdot, wdot).  At a steady trim alphadot = betadot = 0, so the linearization has
no other term: the acceleration derivatives are X_udot ... N_wdot = (F_ad a^T + F_bd b^T), and the
remaining derivatives are K = E_b J minus the rigid-body terms of (28)-(30) (-W0 q + V0 r
...).  Gyroscopic and engine-momentum terms (omega x (I omega + h)) are linear in the rates
and land in the rate derivatives.  The set is computed in body axes and rotated to
stability axes with the inertias (docs/equations.md section 7).  The altitude dependence of the
atmosphere is not part of the document's derivative set and is left out.
"""

from __future__ import annotations

import math

import numpy as np

from ..aero.derivatives import DerivativeModel
from ..dynamics import eom
from ..dynamics.plant import dynamics_at, steady_plant
from ..errors import InputError
from .derivatives import FORCES, VARIABLES, Derivatives, ReferenceCondition, rotate_mass

COMPLEX_STEP = 1e-30
_N_X, _N_U = 12, 4
_COL = {k: j for j, k in enumerate(VARIABLES)}


def _check_trim(tp, *, sideslip_allowed: bool = True):
    x = tp.state
    vt = float(np.linalg.norm(x[:3]))
    if abs(x[6]) > 1e-9 or np.max(np.abs(x[3:6])) > 1e-12 * max(1.0, vt):
        raise InputError("the document's derivative set and the descriptor, explicit, "
                         "small-angle and nonlinear-angle forms built on it are defined about "
                         "straight flight, wings-level with zero body rates (docs/equations.md "
                         "section 3): their gravity and rigid-body terms assume it. This trim "
                         f"turns (bank {math.degrees(x[6]):.4g} deg, p, q, r = {x[3]:.3g}, "
                         f"{x[4]:.3g}, {x[5]:.3g} rad/s): use the jacobian form, exact about "
                         "any trim (flightdyn linearize ... --form jacobian; "
                         "linearize(tp, form=\"jacobian\"), whose eigenvalues() are the modes "
                         "about the turn)")
    if not sideslip_allowed and abs(tp.beta) > 1e-9:
        raise InputError("the closed forms of docs/equations.md section 7 assume a trim "
                         f"without sideslip, this one has beta = {math.degrees(tp.beta):.4g} deg: use the exact "
                         "route")


def _reference(tp, axes_velocity, theta0, mass, axes, qbar, mach) -> ReferenceCondition:
    u0, v0, w0 = axes_velocity
    return ReferenceCondition(axes=axes, u0=float(u0), v0=float(v0), w0=float(w0),
                              theta0=float(theta0), alpha0=tp.alpha, mass=mass,
                              gravity=tp.gravity, altitude=float(tp.state[11]),
                              mach=float(mach), qbar=float(qbar))


# ---------------------------------------------------------------------------------------
# Route 2: exact derivatives of the nonlinear model
def _complex_step_jacobian(P, x0, c0) -> np.ndarray:
    """d(xdot)/d[x, controls] (12 x 16) of the kernel by complex step: exact to rounding."""
    x = np.empty(_N_X, dtype=complex)
    c = np.empty(_N_U, dtype=complex)
    xdot = np.empty(_N_X, dtype=complex)
    aux = np.empty(eom.N_AUX, dtype=complex)
    jac = np.empty((_N_X, _N_X + _N_U))
    for j in range(_N_X + _N_U):
        x[:] = x0
        c[:] = c0
        if j < _N_X:
            x[j] += COMPLEX_STEP * 1j
        else:
            c[j - _N_X] += COMPLEX_STEP * 1j
        dynamics_at(x, c, P, xdot, aux)
        jac[:, j] = xdot.imag / COMPLEX_STEP
    return jac


def _central_difference_jacobian(plant, x0, c0) -> np.ndarray:
    """Central differences for models evaluated in Python (no complex step available)."""
    z0 = np.concatenate([x0, c0])
    jac = np.empty((_N_X, _N_X + _N_U))
    for j in range(_N_X + _N_U):
        step = 1e-6 * max(1.0, abs(z0[j]))
        zp, zm = z0.copy(), z0.copy()
        zp[j] += step
        zm[j] -= step
        fp = plant.evaluate(zp[:_N_X], zp[_N_X:])[0]
        fm = plant.evaluate(zm[:_N_X], zm[_N_X:])[0]
        jac[:, j] = (fp - fm) / (2.0 * step)
    return jac


def _rate_gradients(plant, x0, c0, aux):
    """Body-axis coefficient gradients (d/d alphadot_hat, d/d betadot_hat) at the trim."""
    if not plant.in_kernel:
        _, c_ad, c_bd = plant.body_coefficients(x0, c0)
        return np.array(c_ad, dtype=float), np.array(c_bd, dtype=float)
    P = plant.P
    kind = int(P[eom.P_AERO_KIND])
    if kind == 0:                                    # no aerodynamics
        return np.zeros(6), np.zeros(6)
    P = P if P.flags.writeable else P.copy()          # one compile: the kernels' P type
    # complex arguments, real parts kept: the chain the trim compiled, bit for bit the real
    # values (Plant.evaluate_point)
    args = [complex(v) for v in (aux[eom.A_ALPHA], aux[eom.A_BETA], aux[eom.A_VT], x0[3],
                                 x0[4], x0[5], c0[0], c0[1], c0[2], aux[eom.A_RHO],
                                 aux[eom.A_MACH])]
    c_ad, c_bd = eom.rate_coefficients(P, *args)
    return np.real(c_ad), np.real(c_bd)


def exact_derivatives(trim_point, *, axes: str = "stability") -> Derivatives:
    """Route 2: the derivatives of the nonlinear model at ``trim_point`` (exact), in
    ``axes`` ("stability" by default, or "body").  See the module docstring for the method."""
    trim_point = trim_point.air_relative()
    _check_trim(trim_point)
    ac = trim_point.aircraft
    plant = steady_plant(ac, trim_point.gravity, trim_point.disturbances)
    x0 = np.asarray(trim_point.state, float)
    c0 = np.asarray(trim_point.controls, float)
    _, aux = plant.evaluate_point(x0, c0)
    if plant.complex_step:
        jac, method = _complex_step_jacobian(plant.P, x0, c0), "complex step"
    else:
        jac, method = _central_difference_jacobian(plant, x0, c0), "central differences"
    m = ac.mass
    u0, v0, w0 = x0[:3]
    vt, qbar = float(aux[eom.A_VT]), float(aux[eom.A_QBAR])
    g = ac.geometry
    scale = np.array([m.mass, m.mass, m.mass, m.ixx, m.iyy, m.izz])
    lengths = np.array([1.0, 1.0, 1.0, g.b, g.cbar, g.b])
    c_ad, c_bd = _rate_gradients(plant, x0, c0, aux)
    f_ad = qbar * g.s * lengths * c_ad * (g.cbar / (2.0 * vt)) / scale   # per unit alphadot
    f_bd = qbar * g.s * lengths * c_bd * (g.b / (2.0 * vt)) / scale      # per unit betadot
    uw2 = u0 * u0 + w0 * w0
    grad_alphadot = np.array([-w0, 0.0, u0]) / uw2                          # (8)
    den = vt * vt * math.sqrt(uw2)
    grad_betadot = np.array([-v0 * u0, vt * vt - v0 * v0, -v0 * w0]) / den  # (9)
    accel = np.outer(f_ad, grad_alphadot) + np.outer(f_bd, grad_betadot)   # X_udot ... N_wdot
    e_b = np.eye(6)
    e_b[3, 5], e_b[5, 3] = -m.ixz / m.ixx, -m.ixz / m.izz
    e_b[:, :3] -= accel
    k = e_b @ jac[:6]                                # rows u..r, columns x (12), controls (4)
    values = np.zeros((len(FORCES), len(VARIABLES)))
    values[:, 0:6] = k[:, 0:6]
    values[:, 6:9] = accel
    values[:, 16:20] = k[:, 12:16]
    # remove the rigid-body terms of (28)-(30): -W0 q + V0 r, -U0 r + W0 p, -V0 p + U0 q
    values[0, _COL["q"]] += w0
    values[0, _COL["r"]] -= v0
    values[1, _COL["r"]] += u0
    values[1, _COL["p"]] -= w0
    values[2, _COL["p"]] += v0
    values[2, _COL["q"]] -= u0
    ref = _reference(trim_point, (u0, v0, w0), x0[7], m, "body", qbar, aux[eom.A_MACH])
    # self-check: the attitude columns are the gravity terms of (28)-(30) and nothing else
    gravity_residual = max(abs(k[0, 7] + trim_point.gravity * math.cos(x0[7])),
                           abs(k[2, 7] + trim_point.gravity * math.sin(x0[7])),
                           abs(k[1, 6] - trim_point.gravity * math.cos(x0[7])))
    dropped = dict(zip(("udot", "vdot", "wdot", "pdot", "qdot", "rdot"), jac[:6, 11].tolist()))
    d = Derivatives(values, ref, sensors=ac.sensors, has_throttle=ac.propulsion.has_throttle,
                    name=ac.name, route="exact",
                    metadata={"method": method, "gravity_residual": float(gravity_residual),
                              "altitude_derivatives_dropped": dropped})
    return d.to_axes(axes)


# ---------------------------------------------------------------------------------------
# Route 1: closed forms of docs/equations.md section 7 from nondimensional derivatives
_STATIC = ("alpha", "beta", "da", "de", "dr", "u")      # terms inside CL_static (induced drag)
_MODEL_VARS = ("alpha", "beta", "p", "q", "r", "da", "de", "dr", "u", "alphadot", "betadot")


def _nondimensional_at_trim(model: DerivativeModel, cl_static: float, alpha0: float) -> dict:
    """Effective derivatives of (CD, CY, CL, Cl, Cm, Cn) at the trim, moments and rates in
    stability axes: the induced-drag term adds 2 CD_CL2 CL1 CL_k to CD_k, and a body-axis
    moment model is rotated by alpha0 (docs/equations.md section 7)."""
    d = {(c, k): model.get(f"{c}_{k}") for c in ("CD", "CY", "CL", "Cl", "Cm", "Cn")
         for k in _MODEL_VARS}
    k2 = model.get("CD_CL2")
    for k in _STATIC:
        d["CD", k] += 2.0 * k2 * cl_static * d["CL", k]
    if model.moment_axes == "body":
        ca, sa = math.cos(alpha0), math.sin(alpha0)
        for c in ("CD", "CY", "CL", "Cl", "Cm", "Cn"):    # body rates -> stability rates
            dp, dr = d[c, "p"], d[c, "r"]
            d[c, "p"], d[c, "r"] = dp * ca + dr * sa, -dp * sa + dr * ca
        for k in _MODEL_VARS:                             # body moments -> stability moments
            cl, cn = d["Cl", k], d["Cn", k]
            d["Cl", k], d["Cn", k] = cl * ca + cn * sa, -cl * sa + cn * ca
    return d


def analytic_derivatives(trim_point, *, trim_coefficients: dict | None = None) -> Derivatives:
    """Route 1: the closed forms of docs/equations.md section 7 (stability axes) at ``trim_point``
    for an aircraft whose aerodynamics are a :class:`~flightdyn.aero.DerivativeModel`.

    Generalized to the model's full set: C_D1, C_L1, C_m1 are the model's values at the trim;
    side force is wind-axis (so Y_v carries -C_D1: C_Y_beta - C_D1); the speed derivatives
    C_k_u are U0/V_ref times the model's; induced drag and body-axis moments are converted
    first; thrust (along +x body) adds its speed, throttle and engine-momentum terms.

    ``trim_coefficients`` ({"CL1": ..., "CD1": ..., "CY1": ..., "Cm1": ...}) replaces the
    model's values at the trim by tabulated ones: what a textbook example does when its data
    set lists the trim CL and CD (Nelson's Navion uses Teper's rounded CL = 0.41)."""
    trim_point = trim_point.air_relative()
    _check_trim(trim_point, sideslip_allowed=False)
    ac = trim_point.aircraft
    model = ac.aero
    if not isinstance(model, DerivativeModel):
        raise InputError(f"the analytic route needs a stability-derivative model ([aero] model "
                         f"= \"derivatives\"); {ac.name} has {model.describe()}: use the exact "
                         "route")
    plant = steady_plant(ac, trim_point.gravity, trim_point.disturbances)
    x0, c0 = np.asarray(trim_point.state, float), np.asarray(trim_point.controls, float)
    _, aux = plant.evaluate_point(x0, c0)
    alpha0, vt = trim_point.alpha, float(aux[eom.A_VT])
    rho, qbar = float(aux[eom.A_RHO]), float(aux[eom.A_QBAR])
    geo = ac.geometry
    coef = model.evaluate(alpha=alpha0, beta=0.0, vt=vt, p=0.0, q=0.0, r=0.0, controls=c0,
                          rho=rho, mach=float(aux[eom.A_MACH]), b=geo.b, cbar=geo.cbar)
    cd1, cy1, cl1, _, cm1, _ = (float(v) for v in coef.value)
    given = dict(trim_coefficients or {})
    unknown = set(given) - {"CL1", "CD1", "CY1", "Cm1"}
    if unknown:
        raise InputError(f"unknown trim coefficient(s) {sorted(unknown)}: use CL1, CD1, CY1, Cm1")
    cl1, cd1 = given.get("CL1", cl1), given.get("CD1", cd1)
    cy1, cm1 = given.get("CY1", cy1), given.get("Cm1", cm1)
    d = _nondimensional_at_trim(model, cl1, alpha0)
    speed = vt / model.reference_speed if model.reference_speed else 0.0   # U0 d/dV scale
    # stability-axis force coefficients X, Y, Z (wind_to_body by (alpha - alpha0, beta))
    cx = {k: -d["CD", k] for k in _MODEL_VARS}
    cy = {k: d["CY", k] for k in _MODEL_VARS}
    cz = {k: -d["CL", k] for k in _MODEL_VARS}
    cx["alpha"] += cl1
    cx["beta"] -= cy1
    cy["beta"] -= cd1
    cz["alpha"] -= cd1
    rows = {"X": cx, "Y": cy, "Z": cz, "L": {k: d["Cl", k] for k in _MODEL_VARS},
            "M": {k: d["Cm", k] for k in _MODEL_VARS}, "N": {k: d["Cn", k] for k in _MODEL_VARS}}
    trim_coefficient = {"X": -cd1, "Y": cy1, "Z": -cl1, "L": 0.0, "M": cm1, "N": 0.0}
    mass = rotate_mass(ac.mass, alpha0)
    norm = {"X": mass.mass, "Y": mass.mass, "Z": mass.mass, "L": mass.ixx, "M": mass.iyy,
            "N": mass.izz}
    length = {"X": 1.0, "Y": 1.0, "Z": 1.0, "L": geo.b, "M": geo.cbar, "N": geo.b}
    rate_length = {"p": geo.b, "q": geo.cbar, "r": geo.b}
    u0 = vt
    values = {}
    for f, c in rows.items():
        k0 = qbar * geo.s * length[f] / norm[f]
        values[f"{f}_u"] = k0 * (2.0 * trim_coefficient[f] + speed * c["u"]) / u0
        values[f"{f}_w"] = k0 * c["alpha"] / u0                  # alpha = w/U0
        values[f"{f}_v"] = k0 * c["beta"] / u0                   # beta = v/U0
        for r_, lr in rate_length.items():
            values[f"{f}_{r_}"] = k0 * c[r_] * lr / (2.0 * u0)
        values[f"{f}_wdot"] = k0 * c["alphadot"] * geo.cbar / (2.0 * u0 * u0)
        values[f"{f}_vdot"] = k0 * c["betadot"] * geo.b / (2.0 * u0 * u0)
        for s in ("da", "de", "dr"):
            values[f"{f}_{s}"] = k0 * c[s]
    _add_propulsion(values, ac, plant.P, aux, alpha0, mass)
    ref = _reference(trim_point, (u0, 0.0, 0.0), x0[7] - alpha0, mass, "stability", qbar,
                     aux[eom.A_MACH])
    return Derivatives.from_dict(values, ref, sensors=ac.sensors,
                                 has_throttle=ac.propulsion.has_throttle, name=ac.name,
                                 route="analytic",
                                 metadata={"method": "closed forms", "CL1": cl1, "CD1": cd1,
                                           "CY1": cy1, "Cm1": cm1,
                                           "trim_coefficients_given": sorted(given)})


def _add_propulsion(values, ac, P, aux, alpha0, mass):
    """Thrust along +x body, T = T_max dT (rho/rho0)^n_rho (V/V_ref)^n_V, and the engine's
    angular momentum h along +x body, in stability axes: X, Z by cos, -sin alpha0."""
    pr = ac.propulsion
    thrust, vt = float(aux[eom.A_THRUST]), float(aux[eom.A_VT])
    ca, sa = math.cos(alpha0), math.sin(alpha0)
    if pr.has_throttle:
        per_throttle = float(eom.thrust(P, float(aux[eom.A_RHO]), vt, 1.0))
        values["X_dT"] = per_throttle * ca / mass.mass
        values["Z_dT"] = -per_throttle * sa / mass.mass
    if pr.speed_exponent != 0.0:
        dt_dv = pr.speed_exponent * thrust / vt
        values["X_u"] += dt_dv * ca / mass.mass
        values["Z_u"] -= dt_dv * sa / mass.mass
    if pr.h_eng != 0.0:     # I omegadot = M - omega x h, h = h_eng (cos, 0, -sin) in stability
        h = pr.h_eng
        values["L_q"] += h * sa / mass.ixx
        values["M_r"] -= h * ca / mass.iyy
        values["M_p"] -= h * sa / mass.iyy
        values["N_q"] += h * ca / mass.izz


__all__ = ["analytic_derivatives", "exact_derivatives"]
