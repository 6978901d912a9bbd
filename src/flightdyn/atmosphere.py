"""U.S. Standard Atmosphere 1976 (= ISA, ICAO Doc 7488, up to 32 km) from sea level to
84.852 km geopotential (86 km geometric): seven layers of constant lapse rate.

The kernels take ``h`` as geopotential altitude.  The flat-Earth equations pass the
altitude above mean sea level straight in (the difference to geometric altitude is 0.3 %
at 20 km and is neglected, as in most flight simulators); the round-Earth equations convert
geometric to geopotential altitude with :func:`geopotential` first.  Above 80 km the
standard's molecular-weight correction of the kinetic temperature (at most 0.04 %) is not
applied: temperatures are molecular-scale.  Functions are complex-step safe (branching on
``h.real``).
"""

from __future__ import annotations

import numpy as np

from ._jit import kernel
from .complex_step import exp, power, sqrt


T0 = 288.15          # K
P0 = 101325.0        # Pa
RHO0 = 1.225         # kg/m^3
R_AIR = 287.05287    # J/(kg K)
GAMMA_AIR = 1.4
G0 = 9.80665         # m/s^2
LAPSE = -0.0065      # K/m, troposphere
H_TROPO = 11000.0    # m
H_MAX = 84852.0      # m, top of the modelled range (86 km geometric)
R_EARTH_GEOPOTENTIAL = 6356766.0   # m, the standard's effective Earth radius for geopotential
T_TROPO = T0 + LAPSE * H_TROPO                                   # 216.65 K
EXP_P = -G0 / (LAPSE * R_AIR)                                    # 5.2559, troposphere p ~ T^EXP_P
P_TROPO = P0 * (T_TROPO / T0) ** EXP_P                           # 22632.06 Pa
RHO_SL = P0 / (R_AIR * T0)                                       # 1.2250 kg/m^3, p/(R T) at h = 0
RHO_TROPO = P_TROPO / (R_AIR * T_TROPO)                          # 0.36392 kg/m^3 at 11 km

# Layers above 20 km (US 1976, table 4): base geopotential altitude (m), lapse rate (K/m);
# base temperatures and pressures follow from the layers below.
_UPPER_BASE = (20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
_UPPER_LAPSE = (0.001, 0.0028, 0.0, -0.0028, -0.002)


def _upper_layers():
    t_base = [T_TROPO]
    p_base = [P_TROPO * np.exp(-G0 * (20000.0 - H_TROPO) / (R_AIR * T_TROPO))]
    tops = _UPPER_BASE[1:]
    for h0, h1, lapse in zip(_UPPER_BASE, tops, _UPPER_LAPSE):
        t0, p0 = t_base[-1], p_base[-1]
        t1 = t0 + lapse * (h1 - h0)
        if lapse == 0.0:
            p1 = p0 * np.exp(-G0 * (h1 - h0) / (R_AIR * t0))
        else:
            p1 = p0 * (t1 / t0) ** (-G0 / (lapse * R_AIR))
        t_base.append(t1)
        p_base.append(p1)
    return np.array(t_base), np.array(p_base)


UPPER_T, UPPER_P = _upper_layers()         # at 20, 32, 47, 51, 71 km geopotential
UPPER_BASE = np.array(_UPPER_BASE)
UPPER_LAPSE = np.array(_UPPER_LAPSE)


@kernel
def upper_atmosphere(h):
    """(temperature K, pressure Pa) above 20 km geopotential, US 1976 layers to 84.852 km
    (extrapolated with the top layer's lapse rate beyond)."""
    i = 0
    for j in range(1, len(UPPER_BASE)):
        if h.real >= UPPER_BASE[j]:
            i = j
    lapse = UPPER_LAPSE[i]
    dh = h - UPPER_BASE[i]
    if lapse == 0.0:
        temp = UPPER_T[i] + 0.0 * h
        press = UPPER_P[i] * np.exp(-G0 * dh / (R_AIR * UPPER_T[i]))
    else:
        temp = UPPER_T[i] + lapse * dh
        press = UPPER_P[i] * (temp / UPPER_T[i]) ** (-G0 / (lapse * R_AIR))
    return temp, press


@kernel
def geopotential(z):
    """Geopotential altitude (m) of a geometric altitude z (m), US 1976 eq. (18)."""
    return R_EARTH_GEOPOTENTIAL * z / (R_EARTH_GEOPOTENTIAL + z)


@kernel
def isa(h):
    """(temperature K, pressure Pa, density kg/m^3, speed of sound m/s) at altitude h (m)."""
    if h.real <= H_TROPO:
        temp = T0 + LAPSE * h
        press = P0 * (temp * (1.0 / T0)) ** EXP_P
    elif h.real <= 20000.0:
        temp = T_TROPO + 0.0 * h
        press = P_TROPO * np.exp(-G0 * (h - H_TROPO) / (R_AIR * T_TROPO))
    else:
        temp, press = upper_atmosphere(h)
    rho, a_sound = density_and_sound_speed(h)
    return temp, press, rho, a_sound


@kernel
def density_and_sound_speed(h):
    """(density kg/m^3, speed of sound m/s) at altitude h (m): the part of :func:`isa` the
    equations of motion need, with one power: rho = p/(R T) = rho_SL (T/T0)^(g0/(-L R) - 1)
    in the troposphere."""
    if h.real <= H_TROPO:
        temp = T0 + LAPSE * h
        rho = RHO_SL * power(temp * (1.0 / T0), EXP_P - 1.0)
    elif h.real <= 20000.0:
        temp = T_TROPO + 0.0 * h
        rho = RHO_TROPO * exp(-G0 * (h - H_TROPO) / (R_AIR * T_TROPO))
    else:
        temp, press = upper_atmosphere(h)
        rho = press / (R_AIR * temp)
    return rho, sqrt(GAMMA_AIR * R_AIR * temp)


@kernel
def density_and_sound_speed_offset(h, dt):
    """:func:`density_and_sound_speed` on a non-standard day, ISA + ``dt`` (K): the pressure
    at altitude h is the standard one (h is the pressure altitude), the temperature is
    T_ISA(h) + dt, so rho = p/(R T) = rho_ISA T_ISA/(T_ISA + dt) and a = sqrt(gamma R T).
    With dt = 0 exactly the standard day (no division on the air data's path)."""
    if dt == 0.0:
        return density_and_sound_speed(h)
    if h.real <= H_TROPO:
        temp = T0 + LAPSE * h
    elif h.real <= 20000.0:
        temp = T_TROPO + 0.0 * h
    else:                           # the US 1976 layers above the isothermal one
        temp = upper_atmosphere(h)[0]
    rho, _ = density_and_sound_speed(h)
    hot = temp + dt
    return rho * temp / hot, sqrt(GAMMA_AIR * R_AIR * hot)


def isa_offset(h, dt):
    """(temperature K, pressure Pa, density kg/m^3, speed of sound m/s) at altitude h (m)
    on an ISA + dt day (:func:`density_and_sound_speed_offset`)."""
    temp, press, _, _ = isa(h)
    rho, a_sound = density_and_sound_speed_offset(h, dt)
    return temp + dt, press, rho, a_sound


# ISA inverted for density (isa): troposphere rho ~ T^N_TROPO, then isothermal.
_N_TROPO = -G0 / (LAPSE * R_AIR) - 1.0


@kernel
def isa_density_altitude(rho):
    """Altitude (m) at which the ISA density is ``rho``: the inverse of :func:`isa`."""
    if rho.real >= RHO_TROPO:
        temp = T0 * (rho / RHO_SL) ** (1.0 / _N_TROPO)
        return (temp - T0) / LAPSE
    return H_TROPO - R_AIR * T_TROPO / G0 * np.log(rho / RHO_TROPO)


def isa_table(h):
    """Vectorised :func:`isa` for plain Python use: arrays of T, p, rho, a."""
    h = np.atleast_1d(np.asarray(h, dtype=float))
    out = np.array([isa(x) for x in h])
    return out[:, 0], out[:, 1], out[:, 2], out[:, 3]
