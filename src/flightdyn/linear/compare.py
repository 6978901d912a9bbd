"""The three-way comparison: the nonlinear model (docs/equations.md section 2), the formulation
without small angles (section 5) and the fully linear one (section 6), from one trim and one input.

The nonlinear response is a :class:`~flightdyn.simulate.TimeHistory` from
``flightdyn.simulate(aircraft, trim_point, inputs, duration, integrator=RK4(dt))`` (run it
first: simulation sits above this layer); :func:`compare_formulations` integrates both
linear-layer models with the same fixed-step RK4, the same step and the same control samples
(t, t + dt/2, t + dt-), and expresses all three as perturbations from the trim in stability
axes: u, v, w, p, q, r, the Euler angles of the stability frame, the vane angles, the
airspeed and the specific force at the accelerometer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import eom
from ..dynamics.plant import steady_plant
from ..dynamics.state import CONTROL_NAMES
from ..errors import InputError
from .derivatives import axis_rotation
from .formulations import AeroAngleModel, nonlinear_angle_model
from .routes import exact_derivatives

CHANNELS = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "alpha", "beta", "Vt",
            "a_x", "a_y", "a_z")
UNITS = ("m/s",) * 3 + ("rad/s",) * 3 + ("rad",) * 5 + ("m/s",) + ("m/s^2",) * 3
MODELS = ("nonlinear", "nonlinear_angles", "small_angle")
LABELS = {"nonlinear": "nonlinear (section 2)",
          "nonlinear_angles": "without small angles (section 5)",
          "small_angle": "fully linear (section 6)"}
PLOT_ORDER = ("u", "w", "alpha", "q", "theta", "Vt", "a_x", "a_z", "v", "beta", "p", "r",
              "phi", "psi", "a_y")


@dataclass(frozen=True, eq=False)
class Comparison:
    """Responses of the three models on one time grid: ``responses[model]`` is
    (samples x channels), perturbations from the trim in stability axes (SI)."""

    time: np.ndarray
    responses: dict
    channels: tuple[str, ...] = CHANNELS
    units: tuple[str, ...] = UNITS
    metadata: dict = field(default_factory=dict)

    def __getitem__(self, key: tuple[str, str]) -> np.ndarray:
        model, channel = key
        return self.responses[model][:, self.channels.index(channel)]

    def error(self, model: str) -> np.ndarray:
        """``model`` minus the nonlinear response, per sample and channel."""
        return self.responses[model] - self.responses["nonlinear"]

    def max_error(self, model: str, channel: str) -> float:
        return float(np.max(np.abs(self.error(model)[:, self.channels.index(channel)])))

    def table(self) -> list[dict]:
        """Per channel: the largest nonlinear perturbation and each linear model's largest
        difference from it (absolute and as a fraction of that perturbation)."""
        rows = []
        peak = np.max(np.abs(self.responses["nonlinear"]), axis=0)
        for j, (name, unit) in enumerate(zip(self.channels, self.units)):
            row = {"channel": name, "unit": unit, "nonlinear_peak": float(peak[j])}
            for model in MODELS[1:]:
                err = float(np.max(np.abs(self.error(model)[:, j])))
                row[f"{model}_max_error"] = err
                row[f"{model}_relative"] = err / peak[j] if peak[j] > 0 else None
            rows.append(row)
        return rows

    def columns(self) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
        """Channel names ``"q (nonlinear)"`` ..., units and data for one overlay table."""
        names, units, data = [], [], []
        for j, (ch, unit) in enumerate(zip(self.channels, self.units)):
            for model in MODELS:
                names.append(f"{ch} ({model})")
                units.append(unit)
                data.append(self.responses[model][:, j])
        return tuple(names), tuple(units), np.column_stack(data)

    def panels(self, active: bool = False) -> tuple[tuple[str, ...], ...]:
        """Overlay groups for :meth:`columns`: one panel per channel, the three models on it
        (``active``: only the channels the nonlinear response moves)."""
        peak = np.max(np.abs(self.responses["nonlinear"]), axis=0)
        return tuple(tuple(f"{ch} ({m})" for m in MODELS) for ch in PLOT_ORDER
                     if not active or peak[self.channels.index(ch)] > 0.0)


def _stage_inputs(inputs, n_steps, dt, n_inputs):
    """Input perturbations at t_k, t_k + dt/2, t_k + dt- (the nonlinear RK4's samples)."""
    t_k = np.arange(n_steps) * dt
    stages = np.column_stack([t_k, t_k + 0.5 * dt, t_k + dt - 1e-9 * dt]).ravel()
    return _input_values(inputs, stages, n_inputs).reshape(n_steps, 3, n_inputs)


def _input_values(inputs, times, n_inputs):
    u = np.zeros((len(times), n_inputs))
    for signal in inputs:
        for channel, sig in signal.channels().items():
            k = CONTROL_NAMES.index(channel)
            if k >= n_inputs:
                raise InputError(f"input on '{channel}', but the linear model has no throttle "
                                 "input (the aircraft has no propulsion)")
            if getattr(sig, "absolute", False):
                raise InputError(f"{signal!r}: linear models take inputs as increments on the "
                                 "trim; give the CSV with mode=increment")
            u[:, k] += sig.value(times)
    return u


def _rk4(f, u_stages, dt, save_every):
    """Fixed-step RK4 from x = 0; the states every ``save_every`` steps, first included."""
    x = np.zeros(12)
    saved = [x]
    for k, (u0, uh, u1) in enumerate(u_stages):
        k1 = f(x, u0)
        k2 = f(x + 0.5 * dt * k1, uh)
        k3 = f(x + 0.5 * dt * k2, uh)
        k4 = f(x + dt * k3, u1)
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if (k + 1) % save_every == 0:
            saved.append(x)
    return np.array(saved)


@dataclass(frozen=True, eq=False)
class LinearResponse:
    """A linear model's response: perturbation states and outputs over time (SI);
    ``response["q"]`` reads a state or an output."""

    time: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.output_names:
            return self.outputs[:, self.output_names.index(name)]
        if name in self.state_names:
            return self.states[:, self.state_names.index(name)]
        raise KeyError(f"no channel '{name}'; states {', '.join(self.state_names)}; outputs "
                       f"{', '.join(self.output_names)}")


def linear_response(model, inputs, duration: float, *, dt: float = 0.01,
                    save_every: int = 1) -> LinearResponse:
    """Integrate a :class:`LinearModel` (its explicit form) or the section 5
    :class:`AeroAngleModel` from the trim (x = 0) for the input perturbations ``inputs``
    (signals, as for :func:`flightdyn.simulate`), with fixed-step RK4 and the nonlinear
    simulation's control samples.  The outputs are y (for section 5 followed by the exact
    vane angles and the airspeed change)."""
    n_steps = int(round(duration / dt))
    if not (n_steps > 0 and abs(n_steps * dt - duration) <= 1e-9 * max(1.0, duration)):
        raise InputError(f"duration {duration} s is not a whole number of steps of dt = {dt} s")
    time = np.arange(0, n_steps + 1, save_every) * dt
    if isinstance(model, AeroAngleModel):
        n_in = model.B.shape[1]
        rhs, names = model.rhs, model.names

        def out(x, u):
            return model.outputs(x, model.rhs(x, u), u)
        output_names = model.output_names
    else:
        ex = model.explicit()
        n_in, names, output_names = ex.B.shape[1], {"states": ex.states}, ex.outputs

        def rhs(x, u):
            return ex.A @ x + ex.B @ u

        def out(x, u):
            return ex.C @ x + ex.D @ u
    states = _rk4(rhs, _stage_inputs(inputs, n_steps, dt, n_in), dt, save_every)
    u_saved = _input_values(inputs, time, n_in)
    outputs = np.array([out(x, u) for x, u in zip(states, u_saved)])
    return LinearResponse(time, states, outputs, tuple(names["states"]), tuple(output_names))


def _linear_channels(r: LinearResponse) -> np.ndarray:
    """The comparison channels of a response with outputs [u..r a_x a_y a_z alpha beta Vt]."""
    return np.column_stack([r[c] for c in CHANNELS])


def _euler_321(c):
    """Euler angles (phi, theta, psi) of direction-cosine matrices c (n x 3 x 3)."""
    return (np.arctan2(c[:, 1, 2], c[:, 2, 2]), -np.arcsin(np.clip(c[:, 0, 2], -1, 1)),
            np.arctan2(c[:, 0, 1], c[:, 0, 0]))


def _dcm(phi, theta, psi):
    """Earth-to-body direction cosines for 3-2-1 Euler angles (arrays)."""
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))
    return np.stack([np.stack([ct * cp, ct * sp, -st], -1),
                     np.stack([sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct], -1),
                     np.stack([cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct], -1)],
                    -2)


def _wrap(angle):
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def nonlinear_channels(nonlinear, trim_point) -> np.ndarray:
    """A nonlinear time history as perturbations from ``trim_point`` in stability axes
    (velocities relative to the air, as the linear models have them)."""
    trim_point = trim_point.air_relative()
    alpha0 = trim_point.alpha
    t = axis_rotation(alpha0)
    x0 = trim_point.state
    vel = (np.column_stack([nonlinear[k] - nonlinear[g] for k, g in
                            (("u", "u_g"), ("v", "v_g"), ("w", "w_g"))]) @ t.T - t @ x0[:3])
    rates = np.column_stack([nonlinear[k] for k in ("p", "q", "r")]) @ t.T
    dcm = np.einsum("ij,njk->nik", t, _dcm(nonlinear["phi"], nonlinear["theta"],
                                              nonlinear["psi"]))
    phi, theta, psi = _euler_321(dcm)
    phi0, theta0, psi0 = _euler_321((t @ _dcm(x0[6], x0[7], x0[8]))[None])
    plant = steady_plant(trim_point.aircraft, trim_point.gravity, trim_point.disturbances)
    _, aux = plant.evaluate_point(x0, trim_point.controls)
    f0 = np.array([aux[eom.A_FX], aux[eom.A_FY], aux[eom.A_FZ]])
    acc = (np.column_stack([nonlinear[k] for k in ("a_x", "a_y", "a_z")]) - f0) @ t.T
    return np.column_stack([vel, rates, phi - phi0, theta - theta0, _wrap(psi - psi0),
                            nonlinear["alpha_nb"] - alpha0, nonlinear["beta_nb"] - trim_point.beta,
                            nonlinear["Vt"] - trim_point.vt, acc])


def compare_formulations(nonlinear, trim_point, inputs, *, derivatives=None, nose_boom=None,
                         kinematics: str = "exact") -> Comparison:
    """Compare ``nonlinear`` (the simulate() run from ``trim_point`` with ``inputs``, fixed-step
    RK4) with the section 5 and section 6 models of ``derivatives`` (default: the exact
    linearization at ``trim_point``), integrated alike."""
    meta = nonlinear.metadata
    if meta.get("integrator") != "RK4":
        raise InputError("the comparison needs the nonlinear run on the fixed-step RK4 "
                         "integrator, so that all three models use the same steps")
    if nonlinear.status != "ok":
        raise InputError(f"the nonlinear run did not finish ({nonlinear.message}); compare a "
                         "shorter or smaller input")
    dt, save_every = float(meta["dt"]), int(meta.get("save_every", 1))
    d = exact_derivatives(trim_point) if derivatives is None else derivatives
    m5 = nonlinear_angle_model(d, nose_boom=nose_boom, kinematics=kinematics)
    m6 = m5.linearized(vane_outputs=True)
    duration = float(nonlinear.time[-1])
    responses = {"nonlinear": nonlinear_channels(nonlinear, trim_point)}
    for name, model in (("nonlinear_angles", m5), ("small_angle", m6)):
        r = linear_response(model, inputs, duration, dt=dt, save_every=save_every)
        responses[name] = _linear_channels(r)
    return Comparison(nonlinear.time, responses,
                      metadata={"aircraft": meta.get("aircraft"), "dt": dt,
                                "inputs": meta.get("inputs"), "route": d.route,
                                "nose_boom": list(m5.nose_boom), "kinematics": kinematics,
                                "saturated_samples": meta.get("saturated_samples", 0),
                                "labels": LABELS})
