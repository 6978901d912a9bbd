"""Elementary functions for complex-step differentiation inside the kernels.

For a real argument each function is the numpy function itself (the same machine code:
real results are bit-identical).  For a complex argument a + ib, b infinitesimal (every
complex step in flightdyn perturbs by i 1e-30, so b is 1e-30 times a sensitivity), each is
the first-order form f(a) + i b f'(a): what the complex function returns at such b, to
rounding (the neglected terms are O(b^2) relative), for one or two real function calls
instead of the several of the complex function (numba's complex sine alone calls sin, cos,
sinh and cosh).  Only for complex steps: not for complex numbers with finite imaginary
parts.  Used by the ``@kernel`` functions of the equations of motion, the atmosphere and
the identification kernels (docs/performance.md, Identification).

Each function has one real form (``_*_real``) and one first-order form (``_*_step``),
written once: the public function picks one by the argument's Python type when a kernel
runs interpreted (:func:`flightdyn._jit.interpreted`), and a numba ``overload`` picks the
same one by the argument's numba type when it is compiled.  The overloads are registered
when numba is first imported (:func:`flightdyn._jit.on_numba_import`), and are not cached
themselves (numba would cache them beside the source, outside flightdyn's kernel cache,
``_jit.py``): they compile into the cached kernels that call them.
"""

from __future__ import annotations

import numpy as np

from ._jit import on_numba_import


def _sin_cos_real(x):
    return np.sin(x), np.cos(x)


def _sin_cos_step(x):
    s, c = np.sin(x.real), np.cos(x.real)
    return complex(s, x.imag * c), complex(c, -(x.imag * s))


def sin_cos(x):
    """(sin x, cos x)."""
    return _sin_cos_step(x) if isinstance(x, complex) else _sin_cos_real(x)


def _sqrt_real(x):
    return np.sqrt(x)


def _sqrt_step(x):
    r = np.sqrt(x.real)
    return complex(r, 0.5 * x.imag / r if r > 0.0 else 0.0)


def sqrt(x):
    return _sqrt_step(x) if isinstance(x, complex) else _sqrt_real(x)


def _arcsin_real(x):
    return np.arcsin(x)


def _arcsin_step(x):
    a = x.real
    return complex(np.arcsin(a), x.imag / np.sqrt(1.0 - a * a))


def arcsin(x):
    return _arcsin_step(x) if isinstance(x, complex) else _arcsin_real(x)


def _exp_real(x):
    return np.exp(x)


def _exp_step(x):
    e = np.exp(x.real)
    return complex(e, e * x.imag)


def exp(x):
    return _exp_step(x) if isinstance(x, complex) else _exp_real(x)


def _power_real(x, p):
    return x ** p


def _power_step(x, p):
    v = x.real ** p
    return complex(v, p * v * x.imag / x.real)


def power(x, p):
    """x ** p for a real exponent p."""
    step = isinstance(x, complex) and not isinstance(p, complex)
    return _power_step(x, p) if step else _power_real(x, p)


def _reciprocal_real(x):
    return 1.0 / x


def _reciprocal_step(x):
    r = 1.0 / x.real
    return complex(r, -(x.imag * r * r))


def reciprocal(x):
    """1.0 / x."""
    return _reciprocal_step(x) if isinstance(x, complex) else _reciprocal_real(x)


def _atan2_real(y, x):
    return np.arctan2(y, x)


def _atan2_step(y, x):
    """atan2 of the real parts, and the derivative (x dy - y dx)/(x^2 + y^2) (zero where
    both real parts are)."""
    yr, xr = y.real, x.real
    d = xr * xr + yr * yr
    return complex(np.arctan2(yr, xr), (xr * y.imag - yr * x.imag) / d if d > 0.0 else 0.0)


def atan2(y, x):
    step = isinstance(y, complex) or isinstance(x, complex)
    return _atan2_step(y, x) if step else _atan2_real(y, x)


@on_numba_import
def _register_overloads():
    """The compiled counterparts: the same forms, chosen by numba type."""
    from numba import types
    from numba.extending import overload

    def complex_(*args) -> bool:
        return any(isinstance(a, types.Complex) for a in args)

    def one_argument(real, step):
        return lambda x: step if complex_(x) else real

    for function, real, step in ((sin_cos, _sin_cos_real, _sin_cos_step),
                                 (sqrt, _sqrt_real, _sqrt_step),
                                 (arcsin, _arcsin_real, _arcsin_step),
                                 (exp, _exp_real, _exp_step),
                                 (reciprocal, _reciprocal_real, _reciprocal_step)):
        overload(function)(one_argument(real, step))
    overload(power)(lambda x, p: _power_step if complex_(x) and not complex_(p) else
                    _power_real)
    overload(atan2)(lambda y, x: _atan2_step if complex_(y, x) else _atan2_real)
