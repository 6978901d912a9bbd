"""Trim: straight and level, steady climb or descent, steady coordinated turn.

The trim problem solves the controls and the attitude so that the body accelerations
(udot, vdot, wdot, pdot, qdot, rdot) vanish, with

* the pitch attitude from the rate-of-climb constraint (Stevens, Lewis & Johnson,
  *Aircraft Control and Simulation*, 3rd ed., eq. 6.2-5) for the flight-path angle gamma,
* body rates (p, q, r) = Omega (-sin Theta, sin Phi cos Theta, cos Phi cos Theta) for a
  turn at rate Omega about the vertical,
* "coordinated" meaning zero lateral specific force at the CG (the ball centred), which
  adds the unknown Omega (bank given) or Phi (turn rate given).

Newton iterations use exact complex-step Jacobians of the numba kernel (finite differences
only for aerodynamic models evaluated in Python) and stop at residuals near machine
precision; scipy's hybrid Powell method is the fallback from poor starting points.

The equations of motion are the compiled kernels (``engine="compiled"``, the default) or
the same kernels' Python source run with numpy (``engine="python"``,
:func:`flightdyn._jit.interpreted`): no numba import and no compiled code to load, which is
most of a lone trim's time (``flightdyn trim``, :func:`engine_for`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._jit import interpreted
from .atmosphere import G0, H_MAX, isa
from .dynamics import eom
from .dynamics.plant import Plant, steady_plant
from .dynamics.state import CONTROL_NAMES, N_STATE
from .errors import TrimError, InputError

RESIDUAL_NAMES = ("udot", "vdot", "wdot", "pdot", "qdot", "rdot")
RESIDUAL_UNITS = ("m/s^2", "m/s^2", "m/s^2", "rad/s^2", "rad/s^2", "rad/s^2")
TOLERANCE = 1e-9        # m/s^2 and rad/s^2: a trim is reported only below this


ALTITUDE_RANGE = (-500.0, H_MAX)     # m: where the atmosphere model holds
MIN_TRIM_SPEED = 0.1                 # m/s: below, qbar underflows in the trim's derivatives


def check_altitude(h: float, what: str) -> None:
    """InputError unless ``h`` (m) lies in :data:`ALTITUDE_RANGE`, the one range trim and
    simulate accept."""
    lo, hi = ALTITUDE_RANGE
    if not lo <= h <= hi:
        raise InputError(f"{what} {h:.6g} m is outside the modelled atmosphere ({lo:g} m to "
                         f"{hi:g} m)")


@dataclass(frozen=True)
class Condition:
    """What to trim for.  ``speed`` (true airspeed, m/s), ``altitude`` (m), ``gamma``
    (flight-path angle, rad; solved for a glider), and for a turn either ``bank`` (rad)
    or ``turn_rate`` (rad/s, positive to the right)."""

    speed: float
    altitude: float = 0.0
    gamma: float | None = None
    bank: float | None = None
    turn_rate: float | None = None
    heading: float = 0.0

    def __post_init__(self):
        if not (self.speed >= MIN_TRIM_SPEED and math.isfinite(self.speed)):
            raise InputError(f"trim speed must be a finite number of at least "
                             f"{MIN_TRIM_SPEED:g} m/s, got {self.speed:.6g} m/s")
        check_altitude(self.altitude, "altitude")
        if self.bank is not None and self.turn_rate is not None:
            raise InputError("give a bank angle or a turn rate, not both")
        if self.bank is not None and not abs(self.bank) < math.radians(80.0):
            raise InputError(f"bank angle must be within +-80 deg, got "
                             f"{math.degrees(self.bank):.6g} deg")
        if self.gamma is not None and not abs(self.gamma) < math.radians(60.0):
            raise InputError(f"flight-path angle must be within +-60 deg, got "
                             f"{math.degrees(self.gamma):.6g} deg")

    @property
    def kind(self) -> str:
        if self.bank is not None or self.turn_rate is not None:
            return "turn"
        return "climb" if self.gamma else "level"


@dataclass(frozen=True)
class TrimPoint:
    """A trimmed flight condition: state (``STATE_NAMES`` order), controls
    ([da, de, dr, dT]), and the residual body accelerations."""

    aircraft: object
    condition: Condition
    state: np.ndarray
    controls: np.ndarray
    residual: np.ndarray
    gravity: float = G0
    iterations: int = 0
    details: dict = field(default_factory=dict)
    disturbances: object = None         # the air it was trimmed in (None: standard still air)

    @property
    def vt(self) -> float:
        """True airspeed (air-relative, also in wind)."""
        return float(np.linalg.norm(self._v_air()))

    @property
    def alpha(self) -> float:
        v = self._v_air()
        return float(math.atan2(v[2], v[0]))

    @property
    def beta(self) -> float:
        return float(math.asin(self._v_air()[1] / self.vt))

    def _v_air(self) -> np.ndarray:
        if "wind_u" not in self.details:
            return self.state[:3]
        d = self.details
        return self.state[:3] - np.array([d["wind_u"], d["wind_v"], d["wind_w"]])

    def air_relative(self) -> "TrimPoint":
        """The same trim seen from the air mass: velocities air-relative, the air reduced
        to its temperature offset.  In a uniform steady wind the air-relative motion obeys
        the still-air equations exactly (docs/equations.md, "Flight in wind"), so this is
        the point linear models are taken about; itself when trimmed in still air."""
        if "wind_u" not in self.details:
            return self
        from dataclasses import replace
        from .disturbances import Disturbances
        x = self.state.copy()
        x[:3] -= [self.details["wind_u"], self.details["wind_v"], self.details["wind_w"]]
        dt = self.disturbances.temperature_offset
        air = Disturbances(temperature_offset=dt, source=self.disturbances.source) if dt else None
        details = {k: v for k, v in self.details.items() if not k.startswith("wind_")}
        return replace(self, state=x, disturbances=air, details=details)

    def as_dict(self) -> dict:
        """The stable JSON form documented in docs/cli.md (SI units, radians)."""
        from .dynamics.state import STATE_NAMES, STATE_UNITS
        return {
            "aircraft": self.aircraft.name,
            "condition": {"kind": self.condition.kind, "speed": self.condition.speed,
                          "altitude": self.condition.altitude, **{
                              k: getattr(self.condition, k) for k in ("gamma", "bank",
                                                                      "turn_rate")}},
            "state": dict(zip(STATE_NAMES, map(float, self.state))),
            "state_units": dict(zip(STATE_NAMES, STATE_UNITS)),
            "controls": dict(zip(CONTROL_NAMES, map(float, self.controls))),
            "residual": dict(zip(RESIDUAL_NAMES, map(float, self.residual))),
            "residual_units": dict(zip(RESIDUAL_NAMES, RESIDUAL_UNITS)),
            **{k: float(v) for k, v in self.details.items()},
            "iterations": self.iterations,
        }


def pitch_for_gamma(alpha, beta, phi, gamma):
    """Theta giving flight-path angle gamma (Stevens & Lewis eq. 6.2-5); complex-safe."""
    a = np.cos(alpha) * np.cos(beta)
    b = np.sin(phi) * np.sin(beta) + np.cos(phi) * np.sin(alpha) * np.cos(beta)
    sg = np.sin(gamma)
    return np.arctan((a * b + sg * np.sqrt(a * a - sg * sg + b * b)) / (a * a - sg * sg))


class _Problem:
    """Unknowns z = [alpha, beta, da, de, dr, dT or gamma, (Omega or Phi)]."""

    def __init__(self, plant: Plant, cond: Condition):
        self.plant, self.cond = plant, cond
        self.powered = plant.aircraft.propulsion.has_throttle
        if not self.powered and cond.gamma is not None:
            raise TrimError(f"{plant.aircraft.name} has no propulsion: its glide angle is "
                            "the result of the trim, do not give a flight-path angle")
        self.turn = cond.kind == "turn"
        self.n = 7 if self.turn else 6
        self.windy = int(np.real(plant.P[eom.P_AIR])) != 0

    def build(self, z):
        cond = self.cond
        alpha, beta = z[0], z[1]
        gamma = (cond.gamma or 0.0) if self.powered else z[5]
        throttle = z[5] if self.powered else 0.0 * z[5]
        if not self.turn:
            omega, phi = 0.0 * z[0], 0.0 * z[0]
        elif cond.bank is not None:
            omega, phi = z[6], cond.bank + 0.0 * z[6]
        else:
            omega, phi = cond.turn_rate + 0.0 * z[6], z[6]
        theta = pitch_for_gamma(alpha, beta, phi, gamma)
        vt = cond.speed
        x = np.array([vt * np.cos(alpha) * np.cos(beta), vt * np.sin(beta),
                      vt * np.sin(alpha) * np.cos(beta),
                      -omega * np.sin(theta), omega * np.sin(phi) * np.cos(theta),
                      omega * np.cos(phi) * np.cos(theta),
                      phi, theta, cond.heading + 0.0 * theta, 0.0 * theta, 0.0 * theta,
                      cond.altitude + 0.0 * theta])
        ctrl = np.array([z[2], z[3], z[4], throttle])
        if self.windy:                  # inertial velocity = air-relative + wind (body axes)
            aux = self.plant.evaluate_point(x, ctrl)[1]
            x[0:3] = x[0:3] + aux[eom.A_UG:eom.A_WG + 1]
        return x, ctrl, gamma, omega

    def residual(self, z):
        x, ctrl, _, _ = self.build(z)
        xdot, aux = self.plant.evaluate_point(x, ctrl)
        # steady air-relative motion: the air-relative accelerations (in still air exactly
        # udot, vdot, wdot) and the angular accelerations vanish
        res = np.concatenate([aux[eom.A_UADOT:eom.A_WADOT + 1], xdot[3:6]])
        if self.turn:
            res = np.append(res, aux[eom.A_FY])     # coordinated: no lateral specific force
        return res

    def jacobian(self, z):
        n = self.n
        J = np.empty((n, n))
        if self.plant.complex_step:
            h = 1e-30
            for j in range(n):
                zc = z.astype(complex)
                zc[j] += 1j * h
                J[:, j] = self.residual(zc).imag / h
        else:
            for j in range(n):
                step = 1e-6 * max(1.0, abs(z[j]))
                zp, zm = z.copy(), z.copy()
                zp[j] += step
                zm[j] -= step
                J[:, j] = (self.residual(zp) - self.residual(zm)) / (2 * step)
        return J

    def guess(self):
        cond = self.cond
        z = np.zeros(self.n)
        z[0] = math.radians(3.0)
        z[5] = 0.5 if self.powered else math.radians(-3.0)
        if self.turn:
            if cond.bank is not None:
                z[6] = G0 * math.tan(cond.bank) / cond.speed
            else:
                z[6] = math.atan(cond.turn_rate * cond.speed / G0)
        return z


def _newton(problem: _Problem, z, max_iter=30):
    r = problem.residual(z)
    for it in range(max_iter):
        if np.max(np.abs(r)) < 1e-13:
            return z, r, it
        J = problem.jacobian(z)
        try:
            dz = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            return z, r, it
        # damp steps that would move angles by more than ~10 deg at once
        big = np.max(np.abs(dz[:5]))
        if big > 0.2:
            dz *= 0.2 / big
        z_new = z + dz
        r_new = problem.residual(z_new)
        if not np.all(np.isfinite(r_new)):
            return z, r, it
        z, r = z_new, r_new
    return z, r, max_iter


ENGINES = ("compiled", "python")


def engine_for(aircraft) -> str:
    """The faster engine for one trim of ``aircraft`` here and now (what ``flightdyn trim``
    runs): :func:`flightdyn.engine.choose` for a trim's evaluations.  ``"python"`` in a
    process that has not loaded numba, or on a cold kernel cache; ``"compiled"`` where numba
    is loaded and the equations are cached (a DAVE-ML file's check cases load numba)."""
    from .engine import choose
    return choose("auto", ("integrators.outputs_at",), aircraft=aircraft).engine


def trim(aircraft, condition: Condition | None = None, *, gravity: float = G0,
         disturbances=None, engine: str = "compiled") -> TrimPoint:
    """Trim ``aircraft`` at ``condition`` (default: level flight at the file's
    ``[aircraft.condition]``); raises :class:`TrimError` with the reason when no trim exists
    inside the control limits.

    In ``disturbances`` (their steady part: temperature offset, wind, shear) the trim is of
    the air-relative motion: ``condition.speed`` is the true airspeed, gamma the
    air-relative flight-path angle, a turn a steady turn relative to the air mass; the
    state holds the inertial velocities (air-relative + wind).

    ``engine="python"`` runs the kernels' Python source instead of their compiled code (the
    same equations; results agree to rounding: identical in the tests' twelve bundled trims
    but for one value 2e-16 relative apart): for one trim in a process that has not loaded
    numba, a second or more faster; for many trims (Monte Carlo) the compiled default is
    about fifteen times faster per trim (module docstring)."""
    if engine not in ENGINES:
        raise InputError(f"trim engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "python":
        with interpreted():
            return _trim(aircraft, condition, gravity, disturbances)
    return _trim(aircraft, condition, gravity, disturbances)


def _trim(aircraft, condition, gravity, disturbances) -> TrimPoint:
    if condition is None:
        data = aircraft.condition
        if data is None:
            raise InputError(f"{aircraft.name} has no [aircraft.condition]: give a Condition")
        condition = Condition(speed=data.speed, altitude=data.altitude)
    plant = steady_plant(aircraft, gravity, disturbances, condition.altitude)
    problem = _Problem(plant, condition)
    z, r, iters = _newton(problem, problem.guess())
    if not np.max(np.abs(r)) < TOLERANCE:
        from scipy.optimize import root          # fallback only: keeps start-up fast
        sol = root(problem.residual, problem.guess(), method="hybr", options={"xtol": 1e-14})
        z, r, more = _newton(problem, sol.x)
        iters += sol.nfev + more
    x, ctrl, gamma, omega = problem.build(z)
    worst = float(np.max(np.abs(r)))
    rho = isa(condition.altitude)[2]
    qbar = 0.5 * rho * condition.speed**2
    cl_req = aircraft.mass.mass * gravity / (qbar * aircraft.geometry.s)
    if not worst < TOLERANCE or not np.all(np.isfinite(z)):
        raise TrimError(f"no trim found for {aircraft.name} at {_describe(condition)}: "
                        f"largest residual acceleration {worst:.3g} (needs < {TOLERANCE:g}); "
                        f"the flight needs a lift coefficient near W/(qbar S) = {cl_req:.4g}")
    _check_limits(aircraft, ctrl, z, condition, cl_req)
    xdot, aux = plant.evaluate_point(x, ctrl)
    outside = _check_table_range(aircraft, condition, float(z[0]), float(z[1]),
                                 float(np.real(aux[eom.A_MACH])))
    details = {"alpha": float(z[0]), "beta": float(z[1]), "gamma": float(gamma),
               "theta": float(x[7]), "phi": float(x[6]), "turn_rate": float(omega),
               "qbar": float(aux[eom.A_QBAR]), "mach": float(aux[eom.A_MACH]),
               "thrust": float(aux[eom.A_THRUST]), "load_factor": float(-aux[eom.A_FZ] / G0),
               "CL_required_level": cl_req,
               **({"aero_out_of_range": 1.0} if outside else {})}
    if problem.windy:               # the body-axis wind at the trim (for air_relative)
        details.update({"wind_u": float(aux[eom.A_UG]), "wind_v": float(aux[eom.A_VG]),
                        "wind_w": float(aux[eom.A_WG])})
    return TrimPoint(aircraft, condition, np.real(x).astype(float), np.real(ctrl).astype(float),
                     np.real(r).astype(float), gravity, iters, details,
                     disturbances if problem.windy else None)


def _describe(c: Condition) -> str:
    s = f"Vt = {c.speed:.6g} m/s, h = {c.altitude:.6g} m"
    if c.gamma:
        s += f", gamma = {math.degrees(c.gamma):.4g} deg"
    if c.bank is not None:
        s += f", bank = {math.degrees(c.bank):.4g} deg"
    if c.turn_rate is not None:
        s += f", turn rate = {math.degrees(c.turn_rate):.4g} deg/s"
    return s


_SURFACE = {"da": ("aileron", "Cl"), "de": ("elevator", "Cm"), "dr": ("rudder", "Cn")}


def _check_table_range(aircraft, condition, alpha, beta, mach) -> bool:
    """A trim outside an aerodynamic table is an error where the table's policy is 'error';
    where it is 'clamp' the trim stands (coefficients held at the edge) and is flagged."""
    from .aero.tables import validity_table
    table = validity_table(aircraft.aero)
    if table is None:
        return False
    point = {"alpha": alpha, "beta": beta, "mach": mach, "altitude": condition.altitude}
    out, fatal, text = table.range_report(point, point)
    if fatal[0]:
        raise TrimError(f"the trim of {aircraft.name} at {_describe(condition)} lies outside "
                        f"its aerodynamic table: {text[0]} (out_of_range = \"error\")")
    return bool(out[0])


def _check_limits(aircraft, ctrl, z, condition, cl_req):
    lim = aircraft.limits
    for i, name in enumerate(CONTROL_NAMES):
        if i == 3 and not aircraft.propulsion.has_throttle:
            continue
        value = float(np.real(ctrl[i]))
        lo, hi = lim.lower[i], lim.upper[i]
        if lo - 1e-12 <= value <= hi + 1e-12:
            continue
        if name == "dT":
            from .dynamics.params import pack
            rho = isa(condition.altitude)[2]
            full = eom.thrust(pack(aircraft), rho, condition.speed, 1.0)
            raise TrimError(
                f"no trim for {aircraft.name} at {_describe(condition)} inside the control "
                f"limits: it needs throttle dT = {value:.4g}, outside [{lo:g}, {hi:g}] "
                f"(thrust required {value * full:.6g} N, {full:.6g} N available at full "
                f"throttle there)")
        surface, coef = _SURFACE[name]
        required = ""
        getter = getattr(aircraft.aero, "get", None)
        if getter is not None and getter(f"{coef}_{name}") != 0.0:
            required = (f"; the {coef} the {surface} must supply is {coef}_{name}*{name} = "
                        f"{getter(f'{coef}_{name}') * value:.4g}")
        raise TrimError(
            f"no trim for {aircraft.name} at {_describe(condition)} inside the control limits: "
            f"it needs {surface} {name} = {math.degrees(value):.4g} deg, beyond its limit "
            f"[{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg{required} "
            f"(alpha {math.degrees(float(np.real(z[0]))):.3g} deg, CL required {cl_req:.4g})")
