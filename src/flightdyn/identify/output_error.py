"""Output-error maximum likelihood (Morelli and Klein, chapter 6; SIDPAC ``oe``).

Minimizes J = 1/2 sum_k v_k^T R^-1 v_k, v = z - y(theta), by Gauss-Newton with a
Levenberg-Marquardt safeguard, the output noise covariance R (diagonal) estimated by
relaxation: at every iteration R = (1/N) sum_k v_k v_k^T from the current residuals.  The
sensitivities dy/dtheta are exact: complex steps through the compiled equations of motion
(:mod:`._kernels`), one trajectory per free parameter in one kernel call.  Standard errors
are the Cramer-Rao bounds M^-1, corrected for colored residuals (Morelli and Klein 1997):
M^-1 [sum_i sum_j S_i^T R^-1 R_vv(i-j) R^-1 S_j] M^-1, never below the uncorrected bound (the
residual autocorrelation cannot be estimated at lags where a sensitivity barely changes, so
for slowly varying sensitivities, such as those of biases, the correction would only lose
information it never had).

Models are small objects with ``evaluate(theta, sensitivities) -> (outputs, S)``, lists
over maneuvers of (N x ny) and (N x ny x np) arrays: :class:`NonlinearModel` (the 6-DOF
equations of an aircraft file), :class:`~.linear_oe.LinearOutputModel` (a [linear_model]),
and the kinematic model of :mod:`.consistency`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..aero.derivatives import (COEFFICIENT_KEYS, COEFS, K_ALPHA_REF, K_C0, K_CDCL2, K_D,
                                K_DAD, K_DBD, NV, VARIABLES, DerivativeModel)
from ..atmosphere import G0
from ..dynamics import eom
from ..dynamics.plant import Plant
from ..dynamics.state import CONTROL_NAMES, STATE_NAMES
from ..errors import InputError, closest
from . import _kernels
from .data import CHANNEL_UNITS, FlightData
from .regression import colored_information, fit_statistics, identifiability, never_below
from .result import Estimate, FitRecord

COMPLEX_STEP = 1e-30
DEFAULT_OUTPUTS = ("Vt", "alpha_nb", "beta_nb", "p", "q", "r", "phi", "theta", "psi", "h",
                   "a_x", "a_y", "a_z")
HOLDS = ("linear", "zoh")


@dataclass(frozen=True)
class Parameter:
    """One free parameter: ``kind`` "aero" (index into the derivative model's block),
    "delta" (index into the block of increments, same layout),
    "init" (state index, of maneuver ``maneuver``), "bias" (index into the outputs) or
    "linear" (a derivative key of a [linear_model])."""

    name: str
    kind: str
    index: int
    initial: float
    maneuver: int = -1


def aero_index(key: str) -> int:
    """Index of a nondimensional coefficient in a DerivativeModel's kernel block."""
    if key == "CD_CL2":
        return K_CDCL2
    if key.endswith("0") and key[:-1] in COEFS:
        return K_C0 + COEFS.index(key[:-1])
    coef, _, var = key.partition("_")
    i = COEFS.index(coef)
    if var == "alphadot":
        return K_DAD + i
    if var == "betadot":
        return K_DBD + i
    return K_D + i * NV + VARIABLES.index(var)


# Increments to a model that is not a derivative model: every key of a derivative model
# but the speed derivatives (no reference speed) and CD_CL2 (not an increment of a slope).
INCREMENT_KEYS = tuple(k for k in COEFFICIENT_KEYS if not k.endswith("_u") and k != "CD_CL2")
INCREMENT = "delta."


def _aero_key(name: str) -> str | None:
    if name in COEFFICIENT_KEYS:
        return name
    return None


def control_rows(data: FlightData, hold: str) -> np.ndarray:
    """The controls of a maneuver as the RK4 kernels read them: three rows per step
    (t_k+, t_k + dt/2, t_{k+1}-) and one at the last sample.  ``hold="linear"`` interpolates
    between samples (what a sampled input file means to ``simulate``); ``"zoh"`` holds
    each sample over its step (stepped inputs switching on the samples)."""
    if hold not in HOLDS:
        raise InputError(f"hold must be one of {', '.join(HOLDS)}, got {hold!r}")
    u = np.column_stack([data[c] if data.has(c) else np.zeros(data.n) for c in CONTROL_NAMES])
    n = data.n - 1
    rows = np.empty((3 * n + 1, 4))
    rows[0:3 * n:3] = u[:-1]
    if hold == "zoh":
        rows[1:3 * n:3] = u[:-1]
        rows[2:3 * n:3] = u[:-1]
    else:
        rows[1:3 * n:3] = 0.5 * (u[:-1] + u[1:])
        rows[2:3 * n:3] = u[1:]
    rows[3 * n] = u[-1]
    return rows


def initial_state(data: FlightData, sensors) -> np.ndarray:
    """The state at the first sample from the measurements: body velocities from u, v, w,
    or from Vt with alpha, beta at the CG, or with the vane angles alpha_nb, beta_nb (less
    omega x r_nb); rates, attitudes and positions where measured (zero otherwise; the
    altitude and pitch attitude are required)."""
    data.require(("theta", "h"), "the initial state")
    x = np.zeros(12)
    for i, name in enumerate(STATE_NAMES):
        if data.has(name):
            x[i] = data[name][0]
    if all(data.has(c) for c in ("u", "v", "w")):
        return x
    omega = x[3:6]
    for a_name, b_name, point in (("alpha", "beta", (0.0, 0.0, 0.0)),
                                  ("alpha_nb", "beta_nb", sensors.nose_boom)):
        if data.has("Vt") and data.has(a_name) and data.has(b_name):
            vt, a, b = data["Vt"][0], data[a_name][0], data[b_name][0]
            v = vt * np.array([np.cos(a) * np.cos(b), np.sin(b), np.sin(a) * np.cos(b)])
            x[0:3] = v - np.cross(omega, np.asarray(point, float))
            return x
    data.require(("u", "v", "w"), "the initial state needs u, v, w or Vt with alpha, beta "
                                  "(or alpha_nb, beta_nb)")
    return x


class FittedChannels:
    """What :func:`gauss_newton` reads of a model besides ``evaluate``: its ``maneuvers``,
    ``outputs``, ``names`` and ``initial``, and (from here) the measured channels and units."""

    def measured(self):
        return [np.column_stack([m[c] for c in self.outputs]) for m in self.maneuvers]

    def units(self):
        return tuple(CHANNEL_UNITS[c] for c in self.outputs)


class NonlinearModel(FittedChannels):
    """The 6-DOF equations of ``aircraft`` flown through the measured controls of each
    maneuver, outputs ``outputs`` (channel names of ``OUTPUT_NAMES``), free parameters
    ``free``: coefficients of a stability-derivative ``[aero]`` model ("Cm_alpha"); for
    any other model (tables, stall, DAVE-ML), increments added to its coefficients
    ("delta.Cm_q": C += delta.C0 + delta.C_alpha (alpha - alpha_ref) + delta.C_q qhat + ...,
    in the derivative model's frames: wind-axis forces, stability-axis moments and rates,
    alpha_ref the first maneuver's initial angle of attack; each starts at 0); initial
    states ("init.theta": each maneuver's own) and measurement biases ("bias.alpha_nb")."""

    def __init__(self, aircraft, maneuvers, free, *, outputs=DEFAULT_OUTPUTS,
                 hold: str = "linear", gravity: float = G0, initial_states=None):
        self.aircraft = aircraft
        self.maneuvers = list(maneuvers)
        self.outputs = tuple(outputs)
        for name in self.outputs:
            if name not in _kernels.MODEL_OUTPUTS:
                raise InputError(f"output '{name}'{closest(name, _kernels.MODEL_OUTPUTS)} is "
                                 f"not a model output; use {', '.join(_kernels.MODEL_OUTPUTS)}")
        for m in self.maneuvers:
            m.require(self.outputs, "the fitted outputs")
            needed = [c for c in CONTROL_NAMES
                      if c != "dT" or aircraft.propulsion.has_throttle]
            m.require(needed, "the controls the model is flown with")
        self.out_idx = np.array([_kernels.MODEL_OUTPUTS.index(n) for n in self.outputs])
        self.plant = Plant(aircraft, gravity=gravity)
        self.is_derivative_model = isinstance(aircraft.aero, DerivativeModel)
        self.controls = [control_rows(m, hold) for m in self.maneuvers]
        self.controls_c = [c.astype(complex) for c in self.controls]
        x0s = initial_states or [initial_state(m, aircraft.sensors) for m in self.maneuvers]
        self.x0 = [np.asarray(x, float) for x in x0s]
        self.parameters = self._parameters(free)
        self.names = tuple(p.name for p in self.parameters)
        self.mode = _kernels.MODE_DERIVATIVES
        if any(p.kind == "delta" for p in self.parameters):
            self.mode = _kernels.MODE_INCREMENTS
            self.increments = self._increment_model().kernel_params()

    def _increment_model(self) -> DerivativeModel:
        """The (zero) increments the delta.* parameters are entries of: in the frames and
        about the reference angle of attack of the file's own [aero.increments], so that the
        estimates add to them entry by entry; without one, about the first maneuver's
        initial angle of attack."""
        base = self.aircraft.aero_increments
        if base is not None:
            return DerivativeModel(alpha_ref=base.alpha_ref, moment_axes=base.moment_axes)
        x = self.x0[0]
        return DerivativeModel(alpha_ref=float(np.arctan2(x[2], x[0])))

    def _parameters(self, free) -> list[Parameter]:
        params = []
        n_man = len(self.maneuvers)
        for name in free:
            key = _aero_key(name)
            if key is not None:
                if not self.is_derivative_model:
                    raise InputError(f"free parameter '{name}': {self.aircraft.name} has "
                                     f"{self.aircraft.aero.describe()}, not a stability-"
                                     "derivative model, so its coefficients are not single "
                                     "numbers of the file; free the increment "
                                     f"'{INCREMENT}{name}' added to the model's {name}, or "
                                     "init.<state> and bias.<output>")
                params.append(Parameter(name, "aero", aero_index(key),
                                        self.aircraft.aero.get(key)))
            elif name.startswith(INCREMENT):
                key = name[len(INCREMENT):]
                if self.is_derivative_model:
                    raise InputError(f"free parameter '{name}': {self.aircraft.name} has a "
                                     "stability-derivative model; free its coefficient "
                                     f"'{key}' itself")
                if key not in INCREMENT_KEYS:
                    raise InputError(f"free parameter '{name}': no increment '{key}'"
                                     f"{closest(key, INCREMENT_KEYS)}; increments are "
                                     "C0, C_alpha, C_beta, C_p, C_q, C_r, C_da, C_de, C_dr, "
                                     "C_alphadot, C_betadot for C in CD, CY, CL, Cl, Cm, Cn")
                params.append(Parameter(name, "delta", aero_index(key), 0.0))
            elif name.startswith("init."):
                state = name[5:]
                if state not in STATE_NAMES:
                    raise InputError(f"free parameter '{name}': no state '{state}'"
                                     f"{closest(state, STATE_NAMES)}; states are "
                                     f"{', '.join(STATE_NAMES)}")
                i = STATE_NAMES.index(state)
                for m in range(n_man):
                    label = name if n_man == 1 else f"{name}#{m + 1}"
                    params.append(Parameter(label, "init", i, float(self.x0[m][i]), m))
            elif name.startswith("bias."):
                channel = name[5:]
                if channel not in self.outputs:
                    raise InputError(f"free parameter '{name}': '{channel}' is not a fitted "
                                     f"output{closest(channel, self.outputs)}; outputs are "
                                     f"{', '.join(self.outputs)}")
                params.append(Parameter(name, "bias", self.outputs.index(channel), 0.0))
            else:
                raise InputError(f"unknown free parameter '{name}'"
                                 f"{closest(name, COEFFICIENT_KEYS)}: the model has the "
                                 "nondimensional coefficients of its [aero] table (CL0, "
                                 "CL_alpha, Cm_q, ...; delta.<coefficient> for other aero "
                                 "models), init.<state> and bias.<output>")
        if len({p.name for p in params}) != len(params):
            raise InputError("a free parameter is listed twice")
        return params

    @property
    def initial(self) -> np.ndarray:
        return np.array([p.initial for p in self.parameters])

    def _setup(self, theta):
        P = self.plant.P.copy()
        block = self.increments.copy() if self.mode == _kernels.MODE_INCREMENTS else None
        x0 = [x.copy() for x in self.x0]
        bias = np.zeros(len(self.outputs))
        for p, value in zip(self.parameters, theta):
            if p.kind == "aero":
                P[eom.P_AERO + p.index] = value
            elif p.kind == "delta":
                block[p.index] = value
            elif p.kind == "init":
                x0[p.maneuver][p.index] = value
            else:
                bias[p.index] += value
        if block is None and self.is_derivative_model:
            block = P[eom.P_AERO:]
        return P, block, x0, bias

    def evaluate(self, theta, sensitivities: bool = True):
        P, block, x0s, bias = self._setup(theta)
        mode = self.mode if block is not None else _kernels.MODE_MODEL
        K = block if block is not None else np.zeros(1)
        outputs, sens = [], []
        for m, data in enumerate(self.maneuvers):
            full = np.empty((data.n, _kernels.N_MODEL_OUTPUTS))
            if sensitivities:
                S, done = self._sensitivities(m, P, K, mode, x0s[m], full)
                sens.append(S)
            else:
                done = _kernels.fly_block(x0s[m], self.controls[m], P, K, mode, data.dt,
                                          data.n - 1, full)
            if done < data.n:
                raise InputError(f"{data.source}: the model diverged at t = "
                                 f"{data.time[done - 1]:.6g} s with these parameter values")
            outputs.append(full[:, self.out_idx] + bias)
        return outputs, sens

    def _sensitivities(self, m, P, K, mode, x0, full):
        """The outputs of maneuver ``m`` into ``full`` and their sensitivities (N x ny x np):
        one complex-step trajectory per free coefficient or initial state of this maneuver,
        all in one parallel kernel call with the nominal run; a bias's are ones."""
        data = self.maneuvers[m]
        cols = [j for j, p in enumerate(self.parameters)
                if p.kind in ("aero", "delta") or (p.kind == "init" and p.maneuver == m)]
        S = np.zeros((data.n, len(self.outputs), len(self.parameters)))
        for j, p in enumerate(self.parameters):
            if p.kind == "bias":
                S[:, p.index, j] = 1.0
        kind = np.array([0 if self.parameters[j].kind == "init" else 1 for j in cols],
                        dtype=np.int64)
        index = np.array([self.parameters[j].index for j in cols], dtype=np.int64)
        done = _kernels.fly_sensitivities(x0, self.controls[m], self.controls_c[m], P, K, mode,
                                          data.dt, data.n - 1, kind, index,
                                          np.array(cols, dtype=np.int64), self.out_idx,
                                          COMPLEX_STEP, full, S)
        return S, done


def _noise_covariance(residuals, measured) -> np.ndarray:
    """Diagonal R by relaxation, floored at (1e-13 rms(z))^2 so noise-free data stay
    well-posed."""
    v = np.vstack(residuals)
    z = np.vstack(measured)
    r = np.mean(v * v, axis=0)
    floor = (1e-13 * np.sqrt(np.mean(z * z, axis=0))) ** 2 + 1e-300
    return np.maximum(r, floor)


def _information(S_list, residuals, weights):
    """M = sum_k S_k^T W S_k and g = sum_k S_k^T W v_k (W = diag(weights))."""
    root = np.sqrt(weights)
    M, g = 0.0, 0.0
    for S, v in zip(S_list, residuals):
        sw = (S * root[None, :, None]).reshape(-1, S.shape[2])
        M = M + sw.T @ sw
        g = g + sw.T @ (v * root).ravel()
    return M, g


def gauss_newton(model, *, max_iterations: int = 50, tolerance: float = 1e-10,
                 colored: bool = True, method: str = "output-error",
                 initial=None) -> Estimate:
    """Output-error maximum likelihood over ``model`` (see the module docstring).
    Converged when no parameter moves by more than ``tolerance`` of its size (or of its
    standard error) in a step, or when the cost stops falling."""
    z = model.measured()
    names = model.names
    theta0 = np.array(model.initial if initial is None else initial, float)
    theta = theta0.copy()
    lam = 1e-4
    history = []
    it = 0
    converged = False
    for it in range(1, max_iterations + 1):
        y, S = model.evaluate(theta, True)
        v = [zi - yi for zi, yi in zip(z, y)]
        R = _noise_covariance(v, z)
        W = 1.0 / R
        cost = 0.5 * sum(float(np.sum(vi * vi * W)) for vi in v)
        M, g = _information(S, v, W)
        identifiability(M, names, what="information matrix")
        diag = np.diag(M)
        for _ in range(12):
            delta = np.linalg.solve(M + lam * np.diag(diag), g)
            trial = theta + delta
            try:
                y_t, _ = model.evaluate(trial, False)
                cost_t = 0.5 * sum(float(np.sum((zi - yi) ** 2 * W)) for zi, yi in zip(z, y_t))
            except InputError:
                cost_t = np.inf
            if cost_t <= cost:
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
        else:
            history.append({"iteration": it, "cost": cost, "lambda": lam, "step": 0.0})
            converged = True
            break
        sigma = np.sqrt(np.maximum(np.diag(np.linalg.inv(M)), 0.0))
        step = float(np.max(np.abs(delta) / np.maximum(np.maximum(np.abs(theta), sigma), 1e-300)))
        history.append({"iteration": it, "cost": cost, "cost_after": cost_t, "lambda": lam,
                        "step": step})
        theta = trial
        if step < tolerance or (cost - cost_t) <= 1e-14 * cost:
            converged = True
            break
    y, S = model.evaluate(theta, True)
    v = [zi - yi for zi, yi in zip(z, y)]
    R = _noise_covariance(v, z)
    W = 1.0 / R
    M, _ = _information(S, v, W)
    identifiability(M, names, what="information matrix")
    cov_w = np.linalg.inv(M)
    cov = cov_w
    if colored:
        Q = np.zeros_like(M)
        for Si, vi in zip(S, v):
            for c in range(vi.shape[1]):
                Q += colored_information(Si[:, c, :] * W[c], vi[:, c])
        cov = never_below(cov_w @ Q @ cov_w, cov_w)
    std = np.sqrt(np.diag(cov))
    zc, yc = np.vstack(z), np.vstack(y)
    fit = {"channels": {c: fit_statistics(zc[:, i], yc[:, i])
                        for i, c in enumerate(model.outputs)},
           "cost": 0.5 * float(np.sum((zc - yc) ** 2 * W)),
           "noise_std": dict(zip(model.outputs, np.sqrt(R).tolist())),
           "converged": converged}
    records = tuple(FitRecord(m.source, m.time, model.outputs, model.units(), zi, yi)
                    for m, zi, yi in zip(model.maneuvers, z, y))
    return Estimate(method, names, theta, std, np.sqrt(np.diag(cov_w)),
                    theta0, cov, fit, iterations=it, records=records, history=tuple(history))


def output_error(aircraft, data, free, *, outputs=None, hold: str = "linear",
                 gravity: float = G0, max_iterations: int = 50, colored: bool = True,
                 tolerance: float = 1e-10) -> Estimate:
    """Output-error estimate of ``free`` parameters of ``aircraft`` from ``data`` (one
    :class:`FlightData` or a list: several maneuvers fitted together).  ``outputs``
    defaults to the measured ones among :data:`DEFAULT_OUTPUTS`."""
    maneuvers = [data] if isinstance(data, FlightData) else list(data)
    if outputs is None:
        outputs = [c for c in DEFAULT_OUTPUTS if all(m.has(c) for m in maneuvers)]
    model = NonlinearModel(aircraft, maneuvers, free, outputs=outputs, hold=hold,
                           gravity=gravity)
    est = gauss_newton(model, max_iterations=max_iterations, tolerance=tolerance,
                       colored=colored)
    if model.mode == _kernels.MODE_INCREMENTS:    # what the identified file refers them to
        alpha_ref = float(model.increments[K_ALPHA_REF])
        est = replace(est, metadata={**est.metadata, "increments_reference_alpha": alpha_ref})
    return est
