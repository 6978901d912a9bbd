"""An aircraft's equations of motion bound to its parameters: the one object trim,
simulation and linearization evaluate."""

from __future__ import annotations

import numpy as np

from ..atmosphere import G0
from . import eom
from .integrators import outputs_at
from .params import pack, with_air
from .state import N_STATE


class Plant:
    """Evaluates dx/dt (and the auxiliary outputs ``eom.A_*``) for one aircraft.

    Kernel aero models run entirely in numba and accept complex states (complex step);
    Python-evaluated models (``kernel_kind < 0``) compute their coefficients in Python and
    hand them to :func:`eom.dynamics_with`.  ``frozen_altitude`` fixes the atmosphere (see
    :func:`flightdyn.dynamics.params.pack`); ``air`` is a packed air block
    (:func:`flightdyn.disturbances.air_block`, None for standard still air).
    """

    def __init__(self, aircraft, *, gravity: float = G0, frozen_altitude: float | None = None,
                 air: np.ndarray | None = None):
        self.aircraft = aircraft
        self.gravity = gravity
        self.in_kernel = aircraft.aero.kernel_kind >= 0
        model = aircraft if self.in_kernel else _without_aero(aircraft)
        self.P = with_air(pack(model, gravity=gravity, frozen_altitude=frozen_altitude), air)

    @property
    def complex_step(self) -> bool:
        """Whether exact complex-step derivatives are available."""
        return self.in_kernel

    def evaluate(self, x, ctrl):
        x = np.asarray(x)
        dtype = np.result_type(x.dtype, np.asarray(ctrl).dtype, float)
        xdot = np.empty(N_STATE, dtype=dtype)
        aux = np.empty(eom.N_AUX, dtype=dtype)
        x = x.astype(dtype, copy=False)
        ctrl = np.asarray(ctrl, dtype=dtype)
        if self.in_kernel:
            dynamics_at(x, ctrl, self.P, xdot, aux)
        else:
            c0, c_ad, c_bd = self.body_coefficients(x, ctrl)
            eom.dynamics_with(x, ctrl, self.P, c0, c_ad, c_bd, xdot, aux)
        return xdot, aux

    def evaluate_point(self, x, ctrl):
        """:meth:`evaluate` at one flight condition (airspeed above zero), as trim and
        linearization need it.  A kernel model evaluates a real point in the complex-step
        specialization of the equations and returns the real parts: they are the real
        evaluation bit for bit (every function of :mod:`flightdyn.complex_step` is
        f(a) + i b f'(a), numba's complex +, -, *, / at zero imaginary parts round as the
        real operations do, and the kernels branch on real parts), so a trim, ``linearize``
        or ``modes`` compiles the equations of motion once, for complex steps, instead of
        twice (docs/performance.md).  Not for a body at rest: a complex division by zero
        raises where the real one gives inf."""
        x, ctrl = np.asarray(x), np.asarray(ctrl)
        if not self.in_kernel or np.iscomplexobj(x) or np.iscomplexobj(ctrl):
            return self.evaluate(x, ctrl)
        xdot, aux = self.evaluate(x.astype(complex), ctrl.astype(complex))
        return xdot.real.copy(), aux.real.copy()

    def body_coefficients(self, x, ctrl):
        """Python path: the model's coefficients at state x, rotated to body axes."""
        ac = self.aircraft
        air = eom.the_air(x, ctrl, self.P)
        vt, alpha, beta, rho, qbar, mach = eom.air_data(x[0] - air[0], x[1] - air[1],
                                                        x[2] - air[2], x[11], self.P)
        c = ac.aero.evaluate(alpha=alpha, beta=beta, vt=vt, p=x[3] - air[3], q=x[4] - air[4],
                             r=x[5] - air[5], controls=ctrl[:4], rho=rho, mach=mach,
                             b=ac.geometry.b, cbar=ac.geometry.cbar)
        codes = np.array([_code(ac.aero.force_axes), _code(ac.aero.moment_axes)])
        return tuple(eom.body_coefficients(codes, 0, alpha, beta, tuple(v))
                     for v in (c.value, c.d_alphadot_hat, c.d_betadot_hat))

    def rhs(self, x, ctrl):
        return self.evaluate(x, ctrl)[0]


def dynamics_at(x, ctrl, P, xdot, aux) -> None:
    """``eom.dynamics(x, ctrl, P, xdot, aux)`` called from Python, through the compiled
    :func:`~flightdyn.dynamics.integrators.outputs_at` on one row.  Every compiled entry
    point holds the whole airframe (tens of seconds of compilation for each specialization,
    docs/performance.md); ``outputs_at`` is the one ``simulate`` compiles anyway, so trim,
    linearization and the simulation's outputs share it instead of compiling
    ``eom.dynamics`` as an entry point of its own, for real and for complex (complex-step)
    arguments.  The same inlined kernel, so the same arithmetic."""
    outputs_at(_row(x), _row(ctrl), P, xdot[None, :], aux[None, :])


def _row(a):
    """``a`` as a one-row C-contiguous, writable array (a view where it is one already: a
    read-only or strided array would be yet another specialization)."""
    if a.flags.c_contiguous and a.flags.writeable:
        return a[None, :]
    return np.array(a, ndmin=2)


def steady_plant(aircraft, gravity: float = G0, disturbances=None, altitude: float = 0.0,
                 frozen_altitude: float | None = None) -> Plant:
    """The plant in the steady part (temperature offset, wind, shear) of ``disturbances``
    (None: standard still air): what trim and linearization evaluate.  ``altitude`` is
    only used to resolve turbulence scales, which the steady part has none of."""
    if disturbances is None or disturbances.steady().still:
        return Plant(aircraft, gravity=gravity, frozen_altitude=frozen_altitude)
    from ..disturbances import air_block
    block = air_block(disturbances.steady(), speed=1.0, altitude=altitude,
                      span=aircraft.geometry.b, dt=None)
    return Plant(aircraft, gravity=gravity, frozen_altitude=frozen_altitude, air=block)


def _code(axes):
    from ..aero.base import AXES_CODES
    return float(AXES_CODES[axes])


def _without_aero(aircraft):
    from ..aero.base import NoAero
    return aircraft.with_changes(aero=NoAero())
