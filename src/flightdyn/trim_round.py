"""Trim over a round, rotating Earth, as the NESC check-case procedure does: position,
velocity relative to the Earth (NED), heading and the fixed attitude angles stay as given;
the free variables (pitch angle, throttle, elevator, ...) minimise the three translational
accelerations in the local frame (the rate of change of the NED velocity: level flight
follows the Earth's curvature) and the three body angular accelerations (least squares,
scipy)."""

from __future__ import annotations

import numpy as np

from .dynamics import round_earth as re_
from .dynamics.params import pack
from .errors import TrimError

_CONTROL_INDEX = {"da": 0, "de": 1, "dr": 2, "dT": 3}
_EULER_INDEX = {"phi": 0, "theta": 1}


def _apply(start, free, z):
    euler, controls = list(start.euler), np.array(start.controls, float)
    for name, value in zip(free, z):
        if name in _EULER_INDEX:
            euler[_EULER_INDEX[name]] = value
        else:
            controls[_CONTROL_INDEX[name]] = value
    return start.replace(euler=tuple(euler), controls=controls)


def local_accelerations(aircraft, start, earth, P=None, E=None) -> np.ndarray:
    """The six trim residuals at ``start``: the rate of change of the NED velocity
    (m/s^2), d(v_ned)/dt = C_ne a_E - omega_en x v_ned with a_E = a_i - 2 Omega x v_E -
    Omega x (Omega x r) the acceleration relative to the Earth and omega_en the transport
    rate, and the three body angular accelerations (rad/s^2)."""
    from .earth.geodesy import ned_from_ecef
    from .simulate_round import initial_state, transport_rate
    P = pack(aircraft) if P is None else P
    E = earth.pack() if E is None else E
    x = initial_state(start, earth)
    xdot = np.empty(re_.N_STATE)
    re_.rhs(x, np.asarray(start.controls, float), P, E, xdot)
    om = np.array([0.0, 0.0, earth.rotation_rate])
    r, v = x[0:3], x[3:6]
    v_e = v - np.cross(om, r)
    a_rel = xdot[3:6] - 2.0 * np.cross(om, v_e) - np.cross(om, np.cross(om, r))
    v_ned = np.asarray(start.v_ned, float)
    w_en = transport_rate(start.lat, start.h, v_ned, earth)
    vdot_ned = ned_from_ecef(start.lat, start.lon) @ a_rel - np.cross(w_en, v_ned)
    return np.concatenate([vdot_ned, xdot[10:13]])


def trim_round(aircraft, start, earth, free=("theta", "dT", "de"), disturbances=None):
    """``start`` with the ``free`` variables set to minimise the 2-norm of the six
    accelerations of :func:`local_accelerations` (as the NESC procedure does: with the roll
    angle held, the Coriolis acceleration of a wings-level flight remains), in the steady
    part of ``disturbances`` (the aerodynamics see the air-relative motion).  Raises
    TrimError when a free variable ends on its limit or the search fails."""
    from scipy.optimize import least_squares
    from .simulate_round import air_parameters
    free = tuple(free)
    air = None if disturbances is None else disturbances.steady()
    P, E = air_parameters(aircraft, start, earth, air)[0], earth.pack()
    lo = np.array([aircraft.limits.lower[_CONTROL_INDEX[n]] if n in _CONTROL_INDEX
                   else -np.pi / 2 for n in free])
    hi = np.array([aircraft.limits.upper[_CONTROL_INDEX[n]] if n in _CONTROL_INDEX
                   else np.pi / 2 for n in free])
    z0 = np.array([start.euler[_EULER_INDEX[n]] if n in _EULER_INDEX
                   else start.controls[_CONTROL_INDEX[n]] for n in free], float)
    z0 = np.clip(z0, lo + 1e-6 * (hi - lo), hi - 1e-6 * (hi - lo))

    def residual(z):
        return local_accelerations(aircraft, _apply(start, free, z), earth, P, E)

    sol = least_squares(residual, z0, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        x_scale="jac")
    if sol.status <= 0 or not np.all(np.isfinite(sol.fun)):
        raise TrimError(f"round-Earth trim failed: {sol.message}")
    at_limit = [n for n, z, a, b in zip(free, sol.x, lo, hi)
                if min(z - a, b - z) <= 1e-9 * (b - a)]
    if at_limit:
        raise TrimError(f"no round-Earth trim: {', '.join(at_limit)} reached its limit "
                        f"(residual acceleration {float(np.max(np.abs(sol.fun))):.3g})")
    return _apply(start, free, sol.x)
