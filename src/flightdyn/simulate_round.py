"""Flights over a round (spherical or WGS-84), optionally rotating Earth.

``simulate(aircraft, start, inputs, duration, earth=EarthModel.wgs84())`` with a
:class:`GeodeticStart` lands here: the state is built in inertial axes, integrated by
:func:`flightdyn.dynamics.round_earth.rk4_run`, and the outputs are the geodetic position,
the velocity relative to the Earth in local north-east-down axes, the Euler angles
relative to NED, the body rates relative to inertial space (``p, q, r``) and to the local
frame (``p_ned, q_ned, r_ned``), the air data and the aerodynamic loads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .atmosphere import geopotential, isa
from .dynamics import round_earth as re_
from .disturbances.kernels import N_DIST, W_DT, time_varying
from .dynamics.eom import P_AIR
from .dynamics.params import pack
from .dynamics.state import CONTROL_NAMES, CONTROL_UNITS, N_CONTROL
from .earth.geodesy import (dcm_from_euler, dcm_from_quaternion, eci_from_ecef,
                            euler_from_dcm, geodetic_to_ecef, ned_from_ecef,
                            quaternion_from_dcm)
from .earth.model import EarthModel
from .errors import InputError

RATE_FRAMES = ("inertial", "earth", "ned")

ROUND_OUTPUT = (
    ("lat", "rad", "geodetic latitude"), ("lon", "rad", "longitude, + east"),
    ("h", "m", "geodetic altitude above the ellipsoid (sphere)"),
    ("v_n", "m/s", "velocity relative to the Earth, north"),
    ("v_e", "m/s", "velocity relative to the Earth, east"),
    ("v_d", "m/s", "velocity relative to the Earth, down"),
    ("phi", "rad", "roll angle relative to local NED"),
    ("theta", "rad", "pitch angle relative to local NED"),
    ("psi", "rad", "heading (yaw) relative to local NED"),
    ("p", "rad/s", "body roll rate relative to inertial space"),
    ("q", "rad/s", "body pitch rate relative to inertial space"),
    ("r", "rad/s", "body yaw rate relative to inertial space"),
    ("p_ned", "rad/s", "body roll rate relative to the local NED frame"),
    ("q_ned", "rad/s", "body pitch rate relative to the local NED frame"),
    ("r_ned", "rad/s", "body yaw rate relative to the local NED frame"),
    ("Vt", "m/s", "true airspeed"), ("alpha", "rad", "angle of attack"),
    ("beta", "rad", "sideslip angle"), ("qbar", "Pa", "dynamic pressure"),
    ("mach", "1", "Mach number"), ("rho", "kg/m^3", "air density"),
    ("pressure", "Pa", "static pressure"), ("temperature", "K", "static temperature"),
    ("a_sound", "m/s", "speed of sound"),
    ("g", "m/s^2", "magnitude of the gravitational acceleration"),
    ("hdot", "m/s", "rate of change of altitude, -v_d"),
    ("X_aero", "N", "aerodynamic force, body x"), ("Y_aero", "N", "aerodynamic force, body y"),
    ("Z_aero", "N", "aerodynamic force, body z"),
    ("L_aero", "N m", "aerodynamic rolling moment about the CG"),
    ("M_aero", "N m", "aerodynamic pitching moment about the CG"),
    ("N_aero", "N m", "aerodynamic yawing moment about the CG"),
    ("x_eci", "m", "position, ECI x"), ("y_eci", "m", "position, ECI y"),
    ("z_eci", "m", "position, ECI z"),
    ("vx_eci", "m/s", "inertial velocity, ECI x"), ("vy_eci", "m/s", "inertial velocity, ECI y"),
    ("vz_eci", "m/s", "inertial velocity, ECI z"),
    ("x_ecef", "m", "position, ECEF x"), ("y_ecef", "m", "position, ECEF y"),
    ("z_ecef", "m", "position, ECEF z"),
    ("u_g", "m/s", "wind (air velocity relative to the Earth), body x"),
    ("v_g", "m/s", "wind, body y"), ("w_g", "m/s", "wind, body z"),
    ("p_g", "rad/s", "turbulence roll rate"), ("q_g", "rad/s", "turbulence pitch rate"),
    ("r_g", "rad/s", "turbulence yaw rate"),
    ("wind_n", "m/s", "wind, local north"), ("wind_e", "m/s", "wind, local east"),
    ("wind_d", "m/s", "wind, local down"),
    ("ground_speed", "m/s", "horizontal speed relative to the Earth"),
    ("track", "rad", "track angle over the ground, from north"),
)
ROUND_OUTPUT_NAMES = tuple(n for n, _, _ in ROUND_OUTPUT) + CONTROL_NAMES
ROUND_OUTPUT_UNITS = tuple(u for _, u, _ in ROUND_OUTPUT) + CONTROL_UNITS


@dataclass(frozen=True)
class GeodeticStart:
    """A starting point over a round Earth: geodetic latitude, longitude (rad), altitude
    (m), velocity relative to the Earth in NED axes (m/s), Euler angles relative to NED
    (rad) and body rates (rad/s) relative to ``rates_frame`` ("inertial", "earth" or "ned")."""

    lat: float
    lon: float
    h: float
    v_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rates_frame: str = "inertial"
    controls: np.ndarray = field(default_factory=lambda: np.zeros(N_CONTROL))

    def __post_init__(self):
        if self.rates_frame not in RATE_FRAMES:
            raise InputError(f"rates must be relative to one of {', '.join(RATE_FRAMES)}, "
                             f"got {self.rates_frame!r}")
        values = (self.lat, self.lon, self.h, *self.v_ned, *self.euler, *self.rates)
        if not all(math.isfinite(float(v)) for v in values):
            raise InputError("the initial state must be finite")
        if abs(self.lat) > math.pi / 2:
            raise InputError(f"latitude must lie within +-90 deg, got {math.degrees(self.lat)}")

    def replace(self, **kw) -> "GeodeticStart":
        from dataclasses import replace
        return replace(self, **kw)


def transport_rate(lat, h, v_ned, earth: EarthModel):
    """Angular rate of the local NED frame relative to the Earth, NED axes:
    (v_E/(R_N+h), -v_N/(R_M+h), -v_E tan(lat)/(R_N+h))."""
    lat, h = np.asarray(lat, float), np.asarray(h, float)
    v_ned = np.asarray(v_ned, float)
    f = earth.flattening
    e2 = f * (2.0 - f)
    s = np.sin(lat)
    w = 1.0 - e2 * s * s
    r_n = earth.a / np.sqrt(w)
    r_m = earth.a * (1.0 - e2) / w ** 1.5
    vn, ve = v_ned[..., 0], v_ned[..., 1]
    return np.stack([ve / (r_n + h), -vn / (r_m + h), -ve * np.tan(lat) / (r_n + h)], axis=-1)


def local_frame_rate(lat, h, v_ned, earth: EarthModel):
    """Angular rate of the local NED frame relative to inertial space, NED axes: the
    Earth's rate omega_e (cos(lat), 0, -sin(lat)) plus the transport rate."""
    lat = np.asarray(lat, float)
    om = earth.rotation_rate
    earth_rate = np.stack([om * np.cos(lat), np.zeros_like(lat), -om * np.sin(lat)], axis=-1)
    return earth_rate + transport_rate(lat, h, v_ned, earth)


def initial_state(start: GeodeticStart, earth: EarthModel) -> np.ndarray:
    """The round-Earth state vector (:data:`round_earth.STATE_NAMES`) at t = 0."""
    f = earth.flattening
    r = geodetic_to_ecef(start.lat, start.lon, start.h, earth.a, f)
    c_ne = ned_from_ecef(start.lat, start.lon)
    om = np.array([0.0, 0.0, earth.rotation_rate])
    v_ned = np.asarray(start.v_ned, float)
    v_i = c_ne.T @ v_ned + np.cross(om, r)
    c_bn = dcm_from_euler(*start.euler)
    c_bi = c_bn @ c_ne                       # ECI = ECEF at t = 0
    omega = np.asarray(start.rates, float)
    if start.rates_frame == "earth":
        omega = omega + c_bi @ om
    elif start.rates_frame == "ned":
        omega = omega + c_bn @ local_frame_rate(start.lat, start.h, v_ned, earth)
    return np.concatenate([r, v_i, quaternion_from_dcm(c_bi), omega, [0.0]])


def air_parameters(aircraft, start: GeodeticStart, earth: EarthModel, air=None,
                   dt: float | None = None):
    """The packed parameters in the air ``air`` (:class:`flightdyn.disturbances.Disturbances`;
    None or still: standard still air) and the run's description of it.  As on the flat
    Earth, the gusts are flown through at the starting airspeed and the turbulence filters
    take the starting airspeed and altitude; ``dt`` is needed for turbulence only."""
    from .disturbances import air_block, resolve_turbulence
    from .dynamics.params import with_air
    P = pack(aircraft)
    if air is None or air.still:
        return P, {}
    span = aircraft.geometry.b
    steady = with_air(P, air_block(air.steady(), speed=1.0, altitude=start.h, span=span,
                                   dt=None))
    meta = {"disturbances": air.source or "given"}
    if not air.time_varying:
        return steady, meta
    vt0 = airspeed_at(start, earth, steady)
    if not vt0 > 0.0:
        raise InputError("turbulence and gusts need a nonzero starting airspeed")
    meta["gust_speed"] = vt0
    turb = resolve_turbulence(air, speed=vt0, altitude=start.h, span=span)
    if turb is not None:
        meta["turbulence"] = turb.as_dict()
    return with_air(P, air_block(air, speed=vt0, altitude=start.h, span=span, dt=dt)), meta


def airspeed_at(start: GeodeticStart, earth: EarthModel, P) -> float:
    """True airspeed at ``start`` in the steady air of ``P`` (the kernels' own value)."""
    x = initial_state(start, earth)[None, :]
    aux = np.empty((1, re_.N_AUX))
    re_.outputs_at(x, np.asarray(start.controls, float)[None, :], P, earth.pack(),
                   np.empty((1, re_.N_STATE)), aux)
    return float(aux[0, re_.R_VT])


def fly(aircraft, start: GeodeticStart, earth: EarthModel, inputs=(), duration=10.0, *,
        dt=0.01, save_every=1, law=None, air=None):
    """Integrate from ``start`` in the air ``air`` (None: still); returns (times, states,
    controls, status, P, E), the controls with the disturbance columns behind them when
    there are turbulence or gusts.  With a control law
    (:class:`flightdyn.fcs.daveml_law.RoundLaw`) the law sets the controls at every RK4
    stage, in the same air, and the states carry the law's after the 14 round-Earth ones."""
    from .simulate import _control_history
    if aircraft.aero.kernel_kind < 0:
        raise InputError(f"{aircraft.aero.describe()} has no numba kernel; the round-Earth "
                         "equations run compiled only")
    n = int(round(duration / dt))
    if n < 1 or abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise InputError(f"duration {duration} s is not a whole number of steps of dt = {dt} s")
    P, _ = air_parameters(aircraft, start, earth, air, dt)
    E = earth.pack()
    x0 = initial_state(start, earth)
    t_k = np.arange(n) * dt
    stages = np.column_stack([t_k, t_k + 0.5 * dt, t_k + dt - 1e-9 * dt]).ravel()
    if law is not None:
        return _fly_law(law, x0, stages, P, E, dt, n, save_every)
    dist = disturbance_history(P, n, dt)
    controls_rk, _ = _control_history(start.controls, inputs, stages, aircraft.limits)
    if dist is not None:
        controls_rk = np.ascontiguousarray(np.hstack([controls_rk, dist[:3 * n]]))
    states = np.empty((n // save_every + 1, re_.N_STATE))
    status, done, x = re_.rk4_run(x0, controls_rk, P, E, dt, n, save_every, states, 0)
    idx = np.arange(len(states)) * save_every
    if status != re_.STATUS_OK:
        count = (done - 1) // save_every + 1
        states, idx = np.vstack([states[:count], x]), np.append(idx[:count], done)
    times = idx * dt
    controls, _ = _control_history(start.controls, inputs, times, aircraft.limits)
    if dist is not None:
        controls = np.hstack([controls, dist[3 * idx]])
    return times, states, controls, status, P, E


def disturbance_history(P, n: int, dt: float):
    """Turbulence and gusts at the 3 n + 1 control-sample instants, the flat Earth's
    (:func:`flightdyn.disturbances.kernels.disturbance_history`); None in steady air."""
    from .disturbances.kernels import disturbance_history as history
    o = int(P[P_AIR])
    if not time_varying(P, o):
        return None
    out = np.zeros((3 * n + 1, N_DIST))
    history(P, o, n, dt, out)
    return out


def _fly_law(law, x0, stages, P, E, dt, n, save_every):
    """The closed loop of ``law`` (:func:`flightdyn.dynamics.round_fcs.cl_run`) in the air
    of ``P``: its turbulence and gusts are the open loop's disturbance history, made in the
    loop (:func:`~flightdyn.dynamics.round_fcs.law_loop`), and the controls come back with
    the disturbance columns behind them."""
    from .dynamics import round_fcs
    law.check_step(dt)
    X0 = np.concatenate([x0, np.zeros(len(law.states))])
    delta = np.ascontiguousarray(law.command_delta(np.append(stages, n * dt)))
    width = N_CONTROL + (N_DIST if time_varying(P, int(P[P_AIR])) else 0)
    n_rows = n // save_every + 1
    states = np.full((n_rows, len(X0)), np.nan)
    controls = np.full((n_rows, width), np.nan)
    status, done, x = round_fcs.cl_run(X0, np.asarray(law.base, float), delta, P, E, law.L,
                                       dt, n, save_every, states, controls)
    idx = np.arange(n_rows) * save_every
    if status != re_.STATUS_OK:
        count = (done - 1) // save_every + 1
        states, idx = np.vstack([states[:count], x]), np.append(idx[:count], done)
        controls = np.vstack([controls[:count], controls[count - 1]])
    return idx * dt, states, controls, status, P, E


def outputs(aircraft, earth: EarthModel, states, controls, P, E) -> np.ndarray:
    """The :data:`ROUND_OUTPUT_NAMES` channels at each saved state."""
    n = len(states)
    xdot = np.empty((n, re_.N_STATE))
    aux = np.empty((n, re_.N_AUX))
    re_.outputs_at(states, np.ascontiguousarray(controls), P, E, xdot, aux)
    controls = controls[:, :N_CONTROL]
    lat = np.arctan2(aux[:, re_.R_SLAT], aux[:, re_.R_CLAT])
    lon = np.arctan2(aux[:, re_.R_SLON], aux[:, re_.R_CLON])
    h = aux[:, re_.R_H]
    r_i, v_i = states[:, 0:3], states[:, 3:6]
    om = np.array([0.0, 0.0, earth.rotation_rate])
    c_ei = np.transpose(eci_from_ecef(states[:, 13]), (0, 2, 1))
    c_ne = ned_from_ecef(lat, lon)
    c_ni = c_ne @ c_ei
    v_ned = np.einsum("kij,kj->ki", c_ni, v_i - np.cross(om, r_i))
    c_bn = dcm_from_quaternion(states[:, 6:10]) @ np.transpose(c_ni, (0, 2, 1))
    phi, theta, psi = euler_from_dcm(c_bn)
    w_bi = states[:, 10:13]
    w_bn = w_bi - np.einsum("kij,kj->ki", c_bn, local_frame_rate(lat, h, v_ned, earth))
    atm = np.array([isa(geopotential(z)) for z in h])
    o = int(P[P_AIR])
    if o:                                         # ISA + dT: the standard pressure
        atm[:, 0] += P[o + W_DT]
    g = np.linalg.norm(aux[:, [re_.R_GX, re_.R_GY, re_.R_GZ]], axis=1)
    m = aircraft.mass.mass
    f_aero = m * aux[:, [re_.R_FX, re_.R_FY, re_.R_FZ]]
    f_aero[:, 0] -= aux[:, re_.R_THRUST]
    r_e = np.einsum("kij,kj->ki", c_ei, r_i)
    return np.column_stack([
        lat, lon, h, v_ned, phi, theta, psi, w_bi, w_bn,
        aux[:, [re_.R_VT, re_.R_ALPHA, re_.R_BETA, re_.R_QBAR, re_.R_MACH, re_.R_RHO]],
        atm[:, 1], atm[:, 0], aux[:, re_.R_A_SOUND], g, -v_ned[:, 2], f_aero,
        aux[:, [re_.R_L, re_.R_M, re_.R_N]], r_i, v_i, r_e, aux[:, re_.R_UG:re_.R_WD + 1],
        np.hypot(v_ned[:, 0], v_ned[:, 1]), np.arctan2(v_ned[:, 1], v_ned[:, 0]), controls])


def simulate_round(aircraft, start: GeodeticStart, earth: EarthModel, inputs=(),
                   duration=10.0, *, dt=0.01, save_every=1, law=None, disturbances=None):
    """A :class:`~flightdyn.simulate.TimeHistory` of a round-Earth flight; with a control
    ``law`` (:func:`flightdyn.fcs.daveml_law.build_law`) the controls are the law's, and
    its commands and states are channels too.  ``disturbances``
    (:func:`flightdyn.load_disturbances`) is the air: the wind is given in the local NED
    frame and moves with the rotating Earth (docs/equations.md, "Wind over the round
    Earth")."""
    from .simulate import TimeHistory
    if law is not None and inputs:
        raise InputError("with a control law in the loop, inputs drive its commands "
                         "([[fcs.command]]), not the surfaces")
    times, states, controls, status, P, E = fly(aircraft, start, earth, inputs, duration,
                                                dt=dt, save_every=save_every, law=law,
                                                air=disturbances)
    data = outputs(aircraft, earth, states[:, :re_.N_STATE], controls, P, E)
    desc = {n: d for n, _, d in ROUND_OUTPUT}
    names, units = ROUND_OUTPUT_NAMES, ROUND_OUTPUT_UNITS
    if law is not None:
        extra = law.command_history(times)
        data = np.column_stack([data, extra, states[:, re_.N_STATE:]])
        names = names + law.commands + law.states
        units = units + tuple(law_units(c) for c in law.commands) + ("m",) * len(law.states)
        desc.update({c: f"control-law command {c}" for c in law.commands})
        desc.update({s: "control-law state: distance right of the commanded course line"
                     for s in law.states})
    meta = {"aircraft": aircraft.name, "start": "geodetic", "duration": float(duration),
            "integrator": "RK4", "dt": dt, "save_every": int(save_every),
            "earth": earth.describe(), "atmosphere": "US 1976",
            "inputs": [repr(s) for s in inputs],
            "initial": {"lat_rad": start.lat, "lon_rad": start.lon, "h_m": start.h,
                        "v_ned_m_s": list(start.v_ned), "euler_rad": list(start.euler),
                        "rates_rad_s": list(start.rates), "rates_frame": start.rates_frame,
                        "controls": [float(c) for c in start.controls]},
            "channels": {n: {"unit": u, **({"description": desc[n]} if n in desc else {})}
                         for n, u in zip(names, units)}}
    if law is not None:
        meta["fcs"] = law.describe()
    meta.update(air_parameters(aircraft, start, earth, disturbances, dt)[1])
    message = ""
    if status != re_.STATUS_OK:
        message = f"stopped at t = {times[-1]:.6g} s: the state became NaN or infinite"
    return TimeHistory(times, names, units, data, meta,
                       status="ok" if status == re_.STATUS_OK else "nonfinite",
                       message=message)


def law_units(command: str) -> str:
    """SI unit of a control-law command."""
    from .fcs.daveml_law import COMMANDS
    return {"speed": "m/s", "length": "m", "angle": "rad"}[COMMANDS[command][1]]
