"""Dispatch from the equations of motion to the numba kernel of an aerodynamic model.

``kind`` is the model's ``kernel_kind``; every kernel returns (value, d/d alphadot_hat,
d/d betadot_hat) in its model's declared frames (see :mod:`flightdyn.aero.base`).
"""

from __future__ import annotations



from .._jit import kernel
from .derivatives import derivative_coefficients

KIND_NONE = 0
KIND_DERIVATIVES = 1


@kernel
def aero_coefficients(kind, K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar, rho, mach):
    if kind == KIND_DERIVATIVES:
        return derivative_coefficients(K, o, alpha, beta, vt, p, q, r, da, de, dr, b, cbar)
    z = 0.0 * alpha
    zeros = (z, z, z, z, z, z)
    return zeros, zeros, zeros
