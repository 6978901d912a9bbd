"""Elementary functions for complex-step differentiation inside the kernels.

For a real argument each function is the numpy function itself (the same machine code:
real results are bit-identical).  For a complex argument a + ib, b infinitesimal (every
complex step in flightdyn perturbs by i 1e-30, so b is 1e-30 times a sensitivity), each is
the first-order form f(a) + i b f'(a): what the complex function returns at such b, to
rounding (the neglected terms are O(b^2) relative), for one or two real function calls
instead of the several of the complex function (numba's complex sine alone calls sin, cos,
sinh and cosh).  Only for complex steps: not for complex numbers with finite imaginary
parts.  The overloads are not cached themselves (numba would cache them beside the source,
outside flightdyn's kernel cache, ``_jit.py``): they compile into the cached kernels that
call them.  Used by the ``@kernel`` functions of the equations of motion, the atmosphere and
the identification kernels (docs/performance.md, Identification).
"""

from __future__ import annotations

import numpy as np
from numba import types
from numba.extending import overload


def _complex(*args) -> bool:
    return any(isinstance(a, types.Complex) for a in args)


def sin_cos(x):
    """(sin x, cos x)."""
    return np.sin(x), np.cos(x)


def sqrt(x):
    return np.sqrt(x)


def arcsin(x):
    return np.arcsin(x)


def exp(x):
    return np.exp(x)


def power(x, p):
    """x ** p for a real exponent p."""
    return x ** p


def reciprocal(x):
    """1.0 / x."""
    return 1.0 / x


def atan2(y, x):
    return np.arctan2(y, x)


@overload(sin_cos)
def _sin_cos(x):
    if _complex(x):
        def impl(x):
            s, c = np.sin(x.real), np.cos(x.real)
            return complex(s, x.imag * c), complex(c, -(x.imag * s))
        return impl
    return lambda x: (np.sin(x), np.cos(x))


@overload(sqrt)
def _sqrt(x):
    if _complex(x):
        def impl(x):
            r = np.sqrt(x.real)
            return complex(r, 0.5 * x.imag / r if r > 0.0 else 0.0)
        return impl
    return lambda x: np.sqrt(x)


@overload(arcsin)
def _arcsin(x):
    if _complex(x):
        def impl(x):
            a = x.real
            return complex(np.arcsin(a), x.imag / np.sqrt(1.0 - a * a))
        return impl
    return lambda x: np.arcsin(x)


@overload(exp)
def _exp(x):
    if _complex(x):
        def impl(x):
            e = np.exp(x.real)
            return complex(e, e * x.imag)
        return impl
    return lambda x: np.exp(x)


@overload(power)
def _power(x, p):
    if _complex(x) and not _complex(p):
        def impl(x, p):
            v = x.real ** p
            return complex(v, p * v * x.imag / x.real)
        return impl
    return lambda x, p: x ** p


@overload(reciprocal)
def _reciprocal(x):
    if _complex(x):
        def impl(x):
            r = 1.0 / x.real
            return complex(r, -(x.imag * r * r))
        return impl
    return lambda x: 1.0 / x


@overload(atan2)
def _atan2(y, x):
    """For complex values: atan2 of the real parts, and the derivative
    (x dy - y dx)/(x^2 + y^2) (zero where both real parts are)."""
    if _complex(y, x):
        def impl(y, x):
            yr, xr = y.real, x.real
            d = xr * xr + yr * yr
            return complex(np.arctan2(yr, xr),
                           (xr * y.imag - yr * x.imag) / d if d > 0.0 else 0.0)
        return impl
    return lambda y, x: np.arctan2(y, x)
