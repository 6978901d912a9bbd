"""Pack an :class:`~flightdyn.aircraft.Aircraft` into the flat float64 array the kernels read."""

from __future__ import annotations

import numpy as np

from ..atmosphere import G0
from . import eom


def pack(aircraft, *, gravity: float = G0, frozen_altitude: float | None = None) -> np.ndarray:
    """Kernel parameters of an aircraft (layout: the ``P_*`` indices of :mod:`.eom`).

    ``frozen_altitude`` (m) evaluates the atmosphere there whatever the aircraft's altitude:
    a uniform atmosphere, in which a steady climb is a true equilibrium."""
    aero = aircraft.aero
    if aero.kernel_kind < 0:
        raise ValueError(f"{aero.describe()} has no numba kernel; use the Python path")
    k = aero.kernel_params()
    prop = aircraft.propulsion.model
    kp = prop.kernel_params() if prop is not None else np.zeros(0)
    inc = aircraft.aero_increments
    ki = inc.kernel_params() if inc is not None else np.zeros(0)
    P = np.zeros(eom.P_AERO + len(k) + len(kp) + len(ki))
    m, g, pr, s = aircraft.mass, aircraft.geometry, aircraft.propulsion, aircraft.sensors
    P[eom.P_MASS], P[eom.P_IXX], P[eom.P_IYY], P[eom.P_IZZ], P[eom.P_IXZ] = (
        m.mass, m.ixx, m.iyy, m.izz, m.ixz)
    P[eom.P_S], P[eom.P_B], P[eom.P_CBAR], P[eom.P_G] = g.s, g.b, g.cbar, gravity
    P[eom.P_TMAX], P[eom.P_RHO_EXP], P[eom.P_V_EXP] = (
        pr.max_thrust, pr.density_exponent, pr.speed_exponent)
    P[eom.P_VREF_T], P[eom.P_HENG] = pr.reference_speed, pr.h_eng
    P[eom.P_XA:eom.P_ZA + 1] = s.accelerometer
    P[eom.P_XNB:eom.P_ZNB + 1] = s.nose_boom
    P[eom.P_AERO_KIND] = aero.kernel_kind
    if frozen_altitude is not None:
        P[eom.P_ATMO_FROZEN], P[eom.P_ATMO_H] = 1.0, frozen_altitude
    o = eom.P_INERTIA
    P[o:o + 9] = eom.inertia_constants(m.ixx, m.iyy, m.izz, m.ixz)    # (13)-(21), corrected c8
    P[eom.P_AERO:eom.P_AERO + len(k)] = k
    o = eom.P_AERO + len(k)
    if prop is not None:                  # the propulsion model's block follows the aero's
        P[eom.P_PROPULSION] = o
        P[o:o + len(kp)] = kp
    if inc is not None:                   # then the coefficient increments' block
        P[eom.P_INCREMENTS] = o + len(kp)
        P[o + len(kp):] = ki
    return P


def with_air(P: np.ndarray, block: np.ndarray | None) -> np.ndarray:
    """P with an air block (:func:`flightdyn.disturbances.air_block`) appended and its
    offset recorded in ``P[eom.P_AIR]``; P itself when ``block`` is None."""
    if block is None:
        return P
    out = np.concatenate([P, block])
    out[eom.P_AIR] = len(P)
    return out
