"""Stability-derivative aerodynamic model (docs/equations.md section 2, source 1).

Each coefficient is affine in the model variables about a reference angle of attack::

    C = C0 + C_alpha (alpha - alpha_ref) + C_beta beta + C_p phat + C_q qhat + C_r rhat
        + C_alphadot alphadot_hat + C_betadot betadot_hat
        + C_da da + C_de de + C_dr dr + C_u (Vt - V_ref) / V_ref
    CD += CD_CL2 * CL_static^2

with phat = p b/(2 Vt), qhat = q cbar/(2 Vt), rhat = r b/(2 Vt), alphadot_hat =
alphadot cbar/(2 Vt), betadot_hat = betadot b/(2 Vt).  CL_static is CL without the rate
terms (p, q, r, alphadot, betadot), so the model stays affine in the flow-angle rates.
Forces are wind-axis lift, drag and side force; moments and the roll and yaw rates are
about the stability axes of the current angle of attack (``moment_axes = "stability"``) or
the body axes.  All derivatives are per radian, controls in the source document's sign
convention: the loader converts per-degree data and textbook conventions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


from .._jit import kernel
from ..complex_step import sin_cos
from .base import AXES_CODES, AeroCoefficients, AeroModel

COEFS = ("CD", "CY", "CL", "Cl", "Cm", "Cn")
VARIABLES = ("alpha", "beta", "p", "q", "r", "da", "de", "dr", "u")
RATE_VARIABLES = ("alphadot", "betadot")
# Variables whose terms enter CL_static (for the induced-drag term).
_STATIC = np.array([1, 1, 0, 0, 0, 1, 1, 1, 1], dtype=np.float64)

NV = len(VARIABLES)
# Layout of the packed kernel parameters.
# Every aero parameter block starts with [force-axes code, moment-axes code].
K_FORCE_AXES, K_MOMENT_AXES, K_ALPHA_REF, K_VREF, K_CDCL2 = 0, 1, 2, 3, 4
K_C0 = 5
K_D = K_C0 + 6
K_DAD = K_D + 6 * NV
K_DBD = K_DAD + 6
K_STATIC = K_DBD + 6
K_SIZE = K_STATIC + NV


@dataclass(frozen=True)
class DerivativeModel(AeroModel):
    """Nondimensional stability derivatives, per radian, document control convention.

    ``values`` maps ``"CL0"``, ``"CL_alpha"``, ``"Cn_dr"``, ... to floats; missing ones are
    zero.  ``alpha_ref`` (rad) is the angle of attack the zero-order terms refer to;
    ``reference_speed`` (m/s) normalises the speed derivatives ``C*_u``.
    """

    values: dict = field(default_factory=dict)
    moment_axes: str = "stability"
    alpha_ref: float = 0.0
    reference_speed: float = 0.0
    force_axes = "wind"
    kernel_kind = 1

    def get(self, key: str) -> float:
        return float(self.values.get(key, 0.0))

    def kernel_params(self) -> np.ndarray:
        k = np.zeros(K_SIZE)
        k[K_FORCE_AXES] = AXES_CODES[self.force_axes]
        k[K_MOMENT_AXES] = AXES_CODES[self.moment_axes]
        k[K_ALPHA_REF] = self.alpha_ref
        k[K_VREF] = self.reference_speed
        k[K_CDCL2] = self.get("CD_CL2")
        for i, c in enumerate(COEFS):
            k[K_C0 + i] = self.get(c + "0")
            for j, var in enumerate(VARIABLES):
                k[K_D + i * NV + j] = self.get(f"{c}_{var}")
            k[K_DAD + i] = self.get(f"{c}_alphadot")
            k[K_DBD + i] = self.get(f"{c}_betadot")
        k[K_STATIC:K_STATIC + NV] = _STATIC
        return k

    def evaluate(self, *, alpha, beta, vt, p, q, r, controls, rho, mach, b, cbar):
        c, ca, cb = derivative_coefficients(self.kernel_params(), 0, alpha, beta, vt, p, q, r,
                                            controls[0], controls[1], controls[2], b, cbar)
        return AeroCoefficients(np.array(c), np.array(ca), np.array(cb))

    def describe(self) -> str:
        return f"stability derivatives ({len(self.values)} values, moments in {self.moment_axes} axes)"


@kernel
def derivative_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar):
    """Kernel of :class:`DerivativeModel`: (value, d/d alphadot_hat, d/d betadot_hat),
    each (CD, CY, CL, Cl, Cm, Cn).  ``K[o:]`` holds the packed parameters."""
    if K[o + K_MOMENT_AXES] == 2.0:          # stability-axis roll and yaw rates
        sa, ca = sin_cos(alpha)
        p, r = p * ca + r * sa, r * ca - p * sa
    half_v = 2.0 * vt
    vref = K[o + K_VREF]
    du = (vt - vref) / vref if vref != 0.0 else 0.0 * vt
    if vt.real > 0.0:
        ph, qh, rh = p * b / half_v, q * cbar / half_v, r * b / half_v
    else:                                   # at rest: rate terms vanish (with qbar)
        ph, qh, rh = 0.0 * (p + vt), 0.0 * (q + vt), 0.0 * (r + vt)
    x = (alpha - K[o + K_ALPHA_REF], beta, ph, qh, rh, da, de, dr, du)
    c0 = x[0] * 0.0
    cD, cY, cL, cl, cm, cn = c0, c0, c0, c0, c0, c0
    cL_static = c0
    for i in range(6):
        acc = K[o + K_C0 + i] + c0
        stat = acc
        for j in range(NV):
            term = K[o + K_D + i * NV + j] * x[j]
            acc += term
            stat += K[o + K_STATIC + j] * term
        if i == 0:
            cD = acc
        elif i == 1:
            cY = acc
        elif i == 2:
            cL = acc
            cL_static = stat
        elif i == 3:
            cl = acc
        elif i == 4:
            cm = acc
        else:
            cn = acc
    cD += K[o + K_CDCL2] * cL_static * cL_static
    d = o + K_DAD
    e = o + K_DBD
    return ((cD, cY, cL, cl, cm, cn),
            (K[d], K[d + 1], K[d + 2], K[d + 3], K[d + 4], K[d + 5]),
            (K[e], K[e + 1], K[e + 2], K[e + 3], K[e + 4], K[e + 5]))


# ---------------------------------------------------------------------------------------
# The [aero] model = "derivatives" table of an aircraft file.

_CONSTANT_KEYS = tuple(c + "0" for c in COEFS)
_DERIVATIVE_KEYS = tuple(f"{c}_{v}" for c in COEFS for v in VARIABLES + RATE_VARIABLES)
COEFFICIENT_KEYS = _CONSTANT_KEYS + _DERIVATIVE_KEYS + ("CD_CL2",)
_ANGLE_VARIABLES = ("alpha", "beta", "da", "de", "dr")
SETTINGS = ("model", "axes", "derivative_unit", "reference_alpha", "reference_speed",
            "convention", "aileron_convention", "rudder_convention", "side_force_axes")


def load_derivative_model(sec, context) -> DerivativeModel:
    """Read ``[aero] model = "derivatives"``: per-degree data and textbook aileron/rudder
    conventions are converted to per radian and the document's conventions here."""
    sec.check_unknown(SETTINGS + COEFFICIENT_KEYS)
    axes = sec.string("axes", default="stability", choices=("stability", "body"))
    unit = sec.string("derivative_unit", default="per_rad", choices=("per_rad", "per_deg"))
    both = sec.string("convention", default="document", choices=("document", "textbook"))
    aileron = sec.string("aileron_convention", default=both, choices=("document", "textbook"))
    rudder = sec.string("rudder_convention", default=both, choices=("document", "textbook"))
    alpha_ref = sec.number("reference_alpha", default=0.0, dimension="angle")
    vref = sec.number("reference_speed", default=0.0, dimension="speed", nonnegative=True)
    per = 180.0 / np.pi if unit == "per_deg" else 1.0
    values = {}
    for key in COEFFICIENT_KEYS:
        if not sec.has(key):
            continue
        value = sec.number(key)
        var = key.split("_", 1)[1] if "_" in key else ""
        if var in _ANGLE_VARIABLES:
            value *= per
        if (var == "da" and aileron == "textbook") or (var == "dr" and rudder == "textbook"):
            value = -value
        values[key] = value
    side = sec.string("side_force_axes", default="wind", choices=("wind", "stability"))
    if side == "stability" and "CY_beta" in values:
        # A stability-axis (body-y) side force is -CD sin(beta) + CY_wind cos(beta): at the
        # reference condition CY_beta(wind) = CY_beta(stability) + CD1 (docs/equations.md).
        cd1 = values.get("CD0", 0.0) + values.get("CD_CL2", 0.0) * values.get("CL0", 0.0) ** 2
        values["CY_beta"] += cd1
    if vref == 0.0:
        for c in COEFS:
            if values.get(f"{c}_u", 0.0) != 0.0:
                raise sec.error(f"{c}_u", f"'{c}_u' needs 'reference_speed' (> 0) in [aero]: "
                                          "speed derivatives are per (Vt - V_ref)/V_ref")
    return DerivativeModel(values=values, moment_axes=axes, alpha_ref=alpha_ref,
                           reference_speed=vref)
