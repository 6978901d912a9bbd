"""International Standard Atmosphere (ISA, ICAO Doc 7488 / U.S. Standard Atmosphere 1976)
from sea level to 20 km geopotential altitude: troposphere and the isothermal layer.

The kernels take ``h`` as the altitude above mean sea level, treated as geopotential (the
difference to geometric altitude is 0.3 % at 20 km and is neglected, as in most flight
simulators).  Functions are complex-step safe (branching on ``h.real``).
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel


T0 = 288.15          # K
P0 = 101325.0        # Pa
RHO0 = 1.225         # kg/m^3
R_AIR = 287.05287    # J/(kg K)
GAMMA_AIR = 1.4
G0 = 9.80665         # m/s^2
LAPSE = -0.0065      # K/m, troposphere
H_TROPO = 11000.0    # m
H_MAX = 20000.0      # m, top of the modelled range
T_TROPO = T0 + LAPSE * H_TROPO                                   # 216.65 K
P_TROPO = P0 * (T_TROPO / T0) ** (-G0 / (LAPSE * R_AIR))         # 22632.06 Pa


@kernel
def isa(h):
    """(temperature K, pressure Pa, density kg/m^3, speed of sound m/s) at altitude h (m)."""
    if h.real <= H_TROPO:
        temp = T0 + LAPSE * h
        press = P0 * (temp / T0) ** (-G0 / (LAPSE * R_AIR))
    else:
        temp = T_TROPO + 0.0 * h
        press = P_TROPO * np.exp(-G0 * (h - H_TROPO) / (R_AIR * T_TROPO))
    rho = press / (R_AIR * temp)
    return temp, press, rho, np.sqrt(GAMMA_AIR * R_AIR * temp)


def isa_table(h):
    """Vectorised :func:`isa` for plain Python use: arrays of T, p, rho, a."""
    h = np.atleast_1d(np.asarray(h, dtype=float))
    out = np.array([isa(x) for x in h])
    return out[:, 0], out[:, 1], out[:, 2], out[:, 3]
