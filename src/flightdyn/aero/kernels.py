"""Dispatch from the equations of motion to the numba kernel of an aerodynamic model.

``kind`` is the model's ``kernel_kind``; every kernel returns (value, d/d alphadot_hat,
d/d betadot_hat) in its model's declared frames (see :mod:`flightdyn.aero.base`).
"""

from __future__ import annotations



from .._jit import kernel
from ..daveml.kernel import daveml_coefficients
from .derivatives import derivative_coefficients
from .stall import KIND_STALL, S_INNER, S_INNER_KIND, stall_blend
from .tables import table_coefficients

KIND_NONE = 0
KIND_DERIVATIVES = 1
KIND_TABLES = 2
KIND_DAVEML = 4         # flightdyn.aero.daveml_model: a DAVE-ML flat program


@kernel
def source_coefficients(kind, K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho,
                        mach):
    """The attached-flow sources (every kind except stall)."""
    if kind == KIND_DERIVATIVES:
        return derivative_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar)
    if kind == KIND_TABLES:
        return table_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho,
                                  mach)
    if kind == KIND_DAVEML:
        return daveml_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho,
                                   mach)
    z = 0.0 * alpha
    zeros = (z, z, z, z, z, z)
    return zeros, zeros, zeros


@kernel
def aero_coefficients(kind, K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    if kind == KIND_DERIVATIVES:      # the common case first: one call, no dispatch layers
        return derivative_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar)
    if kind == KIND_DAVEML:           # straight to the program: a dispatch layer fewer
        return daveml_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho,
                                   mach)
    if kind == KIND_STALL:            # the inner model's block follows the stall block
        inner = o + S_INNER
        c, c_ad, c_bd = source_coefficients(int(K[o + S_INNER_KIND]), K, inner, alpha, beta,
                                            vt, p, q, r, da, de, dr, b, cbar, rho, mach)
        return stall_blend(K, o, alpha, beta, c, c_ad, c_bd)
    return source_coefficients(kind, K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho,
                               mach)
