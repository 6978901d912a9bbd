"""Dimensional, normalized stability derivatives about a reference condition
(docs/equations.md section 3).

A :class:`Derivatives` holds every ``<F>_<k>`` of the source document, F in X, Y, Z, L, M, N
and k in :data:`VARIABLES`, each zero unless set::

    X_k = (1/m) dX/dk,   L_k = (1/Ixx) dL/dk,   M_k = (1/Iyy) dM/dk,   N_k = (1/Izz) dN/dk

with the mass and inertias of the axes the derivatives are written in (docs/equations.md section
7). Values are SI: velocities m/s, rates rad/s, angles rad, throttle 0..1; :func:`derivative_unit`
names the unit of each.  Derivatives come from three routes (:mod:`.routes`, :mod:`.file`);
this module holds the set itself and the exact, loss-free changes of form between

* body and stability axes (:meth:`Derivatives.to_axes`),
* the velocity form of section 4 (every flow-angle effect in the u, v, w derivatives,
  :meth:`Derivatives.lumped`) and the split form of section 5 (alpha, beta effects in
  X_alpha ... N_betadot, measured at the nose boom, :meth:`Derivatives.split`),
* primed and unprimed lateral moment derivatives (docs/equations.md section 8).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..aircraft.model import MassProperties, Sensors
from ..atmosphere import G0
from ..errors import InputError, closest

FORCES = ("X", "Y", "Z", "L", "M", "N")
VARIABLES = ("u", "v", "w", "p", "q", "r", "udot", "vdot", "wdot", "pdot", "qdot", "rdot",
             "alpha", "beta", "alphadot", "betadot", "da", "de", "dr", "dT")
KEYS = tuple(f"{f}_{k}" for f in FORCES for k in VARIABLES)
_INDEX = {key: divmod(n, len(VARIABLES)) for n, key in enumerate(KEYS)}

# Column groups of the 6 x 20 value array.
VEL, RATE, VELDOT, RATEDOT = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
MOTION, MOTION_DOT = slice(0, 6), slice(6, 12)
ANGLES, ANGLE_RATES, CONTROLS = slice(12, 14), slice(14, 16), slice(16, 20)
AXES = ("stability", "body")

_VARIABLE_KIND = dict(zip(VARIABLES, ("vel",) * 3 + ("rate",) * 3 + ("veldot",) * 3
                          + ("ratedot",) * 3 + ("angle",) * 2 + ("rate",) * 2
                          + ("angle",) * 3 + ("throttle",)))
# Unit of F_k for F a force (per unit mass) or a moment (per unit inertia), by kind of k.
_UNITS = {"vel": ("1/s", "1/(m s)"), "rate": ("m/s", "1/s"), "veldot": ("1", "1/m"),
          "ratedot": ("m", "1"), "angle": ("m/s^2", "1/s^2"), "throttle": ("m/s^2", "1/s^2")}
# Power of length in F_k (US files: multiply by ft to that power).
_LENGTH_POWER = {"vel": (0, -1), "rate": (1, 0), "veldot": (0, -1), "ratedot": (1, 0),
                 "angle": (1, 0), "throttle": (1, 0)}


def derivative_unit(key: str) -> str:
    """SI unit of a derivative, e.g. ``"X_q"`` -> ``"m/s"``, ``"L_v"`` -> ``"1/(m s)"``."""
    i, j = _index(key)
    return _UNITS[_VARIABLE_KIND[VARIABLES[j]]][0 if i < 3 else 1]


def length_power(key: str) -> int:
    """Exponent of length in the unit of a derivative (for unit conversion at the boundary)."""
    i, j = _index(key)
    return _LENGTH_POWER[_VARIABLE_KIND[VARIABLES[j]]][0 if i < 3 else 1]


def _index(key: str) -> tuple[int, int]:
    try:
        return _INDEX[key]
    except KeyError:
        raise KeyError(f"no derivative '{key}'{closest(key, KEYS)}; names are <F>_<k> with "
                       f"F in {', '.join(FORCES)} and k in {', '.join(VARIABLES)}") from None


def axis_rotation(angle: float) -> np.ndarray:
    """T with v_target = T v_source for target axes rotated by ``angle`` about y from the
    source axes (body -> stability: angle = alpha0)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotate_mass(mass: MassProperties, angle: float) -> MassProperties:
    """Inertias in axes rotated by ``angle`` about y (I_t = T I T^T); mass unchanged."""
    t = axis_rotation(angle)
    inertia = t @ mass.inertia @ t.T
    return MassProperties(mass.mass, float(inertia[0, 0]), float(inertia[1, 1]),
                          float(inertia[2, 2]), float(-inertia[0, 2]))


@dataclass(frozen=True)
class ReferenceCondition:
    """The trim the derivatives are taken about, in the axes they are written in.

    ``u0, v0, w0`` (m/s) and ``theta0`` (rad) are the trim velocity and pitch attitude of
    those axes; ``alpha0`` is the trim angle of attack (from the body x axis to the stability
    x axis), whatever the axes; ``mass`` holds the mass and the inertias in these axes.
    ``altitude``, ``mach`` and ``qbar`` describe the condition (None where unknown).
    """

    axes: str
    u0: float
    v0: float
    w0: float
    theta0: float
    alpha0: float
    mass: MassProperties
    gravity: float = G0
    altitude: float | None = None
    mach: float | None = None
    qbar: float | None = None

    def __post_init__(self):
        if self.axes not in AXES:
            raise ValueError(f"axes must be 'stability' or 'body', got {self.axes!r}")

    @property
    def vt(self) -> float:
        return math.sqrt(self.u0**2 + self.v0**2 + self.w0**2)

    @property
    def velocity(self) -> np.ndarray:
        return np.array([self.u0, self.v0, self.w0])

    def rotation_to(self, axes: str) -> np.ndarray:
        """T with v_axes = T v_self."""
        if axes == self.axes:
            return np.eye(3)
        return axis_rotation(self.alpha0 if axes == "stability" else -self.alpha0)

    def to_axes(self, axes: str) -> "ReferenceCondition":
        if axes == self.axes:
            return self
        angle = self.alpha0 if axes == "stability" else -self.alpha0
        u0, v0, w0 = axis_rotation(angle) @ self.velocity
        if axes == "stability":           # the trim velocity lies in the x-y plane
            w0 = 0.0
        return replace(self, axes=axes, u0=float(u0), v0=float(v0), w0=float(w0),
                       theta0=self.theta0 - angle, mass=rotate_mass(self.mass, angle))

    def as_dict(self) -> dict:
        m = self.mass
        return {"axes": self.axes, "U0": self.u0, "V0": self.v0, "W0": self.w0,
                "Theta0": self.theta0, "alpha0": self.alpha0, "Vt0": self.vt,
                "gravity": self.gravity, "mass": m.mass, "Ixx": m.ixx, "Iyy": m.iyy,
                "Izz": m.izz, "Ixz": m.ixz, "altitude": self.altitude, "mach": self.mach,
                "qbar": self.qbar,
                "units": {"U0": "m/s", "V0": "m/s", "W0": "m/s", "Theta0": "rad",
                          "alpha0": "rad", "Vt0": "m/s", "gravity": "m/s^2", "mass": "kg",
                          "Ixx": "kg m^2", "Iyy": "kg m^2", "Izz": "kg m^2", "Ixz": "kg m^2",
                          "altitude": "m", "mach": "1", "qbar": "Pa"}}


def angle_gradient(reference: ReferenceCondition, point) -> np.ndarray:
    """2 x 6 gradient of (alpha, beta) at ``point`` (x, y, z from the CG, in the reference's
    axes) with respect to (u, v, w, p, q, r) at the trim: the exact first-order part of
    alpha = atan(w_pt/u_pt), beta = asin(v_pt/V) with v_pt = V + omega x point.  In stability
    axes (V0 = W0 = 0) this is J0 of (54)-(55), docs/equations.md section 6."""
    x, y, z = point
    u0, v0, w0 = reference.velocity
    du = np.array([1.0, 0.0, 0.0, 0.0, z, -y])          # d u_pt / d(u v w p q r)
    dv = np.array([0.0, 1.0, 0.0, -z, 0.0, x])
    dw = np.array([0.0, 0.0, 1.0, y, -x, 0.0])
    uw2 = u0 * u0 + w0 * w0
    vt2 = uw2 + v0 * v0
    d_alpha = (u0 * dw - w0 * du) / uw2
    d_beta = (vt2 * dv - v0 * (u0 * du + v0 * dv + w0 * dw)) / (vt2 * math.sqrt(uw2))
    return np.vstack([d_alpha, d_beta])


@dataclass(frozen=True, eq=False)
class Derivatives:
    """Dimensional, normalized derivatives (docs/equations.md section 3) about ``reference``.

    ``values`` is the 6 x 20 array over :data:`FORCES` x :data:`VARIABLES` (read-only);
    ``d["Z_wdot"]`` reads one.  ``form`` is "velocity" (any X_alpha ... N_betadot are
    effects of the flow angles at the CG, equivalent statements of u, v, w derivatives that
    :meth:`lumped` folds in) or "split" (section 5: the alpha/beta effects kept apart from
    the w/v effects, alpha and beta measured at ``angles_at``, body axes from the CG: the
    nose boom, as in (34)-(35)).  ``sensors`` are the accelerometer and nose-boom positions
    (body axes); ``has_throttle`` adds dT to the inputs; ``route`` ("exact", "analytic",
    "file") and ``metadata`` say where the set came from.
    """

    values: np.ndarray
    reference: ReferenceCondition
    sensors: Sensors = field(default_factory=Sensors)
    has_throttle: bool = False
    form: str = "velocity"
    angles_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""
    route: str = ""
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        v = np.array(self.values, dtype=float)
        if v.shape != (len(FORCES), len(VARIABLES)):
            raise ValueError(f"values must be {len(FORCES)} x {len(VARIABLES)}, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("derivative values must be finite")
        v.setflags(write=False)
        object.__setattr__(self, "values", v)
        if self.form not in ("velocity", "split"):
            raise ValueError(f"form must be 'velocity' or 'split', got {self.form!r}")

    # -- construction and access ----------------------------------------------------------
    @classmethod
    def from_dict(cls, values: Mapping[str, float], reference: ReferenceCondition,
                  **kwargs) -> "Derivatives":
        """From ``{"X_u": ..., "M_q": ...}`` (SI, missing ones zero)."""
        v = np.zeros((len(FORCES), len(VARIABLES)))
        for key, value in values.items():
            v[_index(key)] = value
        return cls(v, reference, **kwargs)

    def __getitem__(self, key: str) -> float:
        return float(self.values[_index(key)])

    def as_dict(self, nonzero: bool = True) -> dict[str, float]:
        """``{"X_u": value, ...}`` (only the nonzero ones unless ``nonzero=False``)."""
        flat = self.values.ravel()
        return {k: float(v) for k, v in zip(KEYS, flat) if v != 0.0 or not nonzero}

    def units(self) -> dict[str, str]:
        return {key: derivative_unit(key) for key in KEYS}

    @property
    def axes(self) -> str:
        return self.reference.axes

    @property
    def has_angle_terms(self) -> bool:
        return bool(np.any(self.values[:, ANGLES]) or np.any(self.values[:, ANGLE_RATES]))

    def with_values(self, values, **changes) -> "Derivatives":
        return replace(self, values=values, **changes)

    # -- axes ----------------------------------------------------------------------------
    def _scale(self, mass: MassProperties) -> np.ndarray:
        return np.array([mass.mass, mass.mass, mass.mass, mass.ixx, mass.iyy, mass.izz])

    def to_axes(self, axes: str) -> "Derivatives":
        """The same derivatives in ``"stability"`` or ``"body"`` axes: forces, moments and
        the vector variables rotate by alpha0 about y, and the moments are renormalized by
        the inertias of the new axes (docs/equations.md section 7)."""
        if axes == self.axes:
            return self
        if axes not in AXES:
            raise ValueError(f"axes must be 'stability' or 'body', got {axes!r}")
        t = self.reference.rotation_to(axes)
        target = self.reference.to_axes(axes)
        raw = self.values * self._scale(self.reference.mass)[:, None]   # N (or N m) per unit
        t6 = np.zeros((6, 6))
        t6[:3, :3] = t6[3:, 3:] = t
        raw = t6 @ raw
        for group in (VEL, RATE, VELDOT, RATEDOT):     # x_source = T^T x_target
            raw[:, group] = raw[:, group] @ t.T
        return replace(self, values=raw / self._scale(target.mass)[:, None], reference=target)

    # -- velocity form and split form ----------------------------------------------------
    def _angles_point(self) -> np.ndarray:
        return self.reference.rotation_to("body").T @ np.asarray(self.angles_at, float)

    def lumped(self) -> "Derivatives":
        """Velocity form: the flow-angle derivatives folded into the u..r and udot..rdot
        ones through the exact first-order angle gradient (at the CG, or at ``angles_at``
        for a split set), so that nothing is lost and the angle columns are zero."""
        if not self.has_angle_terms:
            return self if self.form == "velocity" else replace(self, form="velocity",
                                                                angles_at=(0.0, 0.0, 0.0))
        split = self.form == "split"
        g = angle_gradient(self.reference, self._angles_point() if split else (0, 0, 0))
        v = self.values.copy()
        v[:, MOTION] += v[:, ANGLES] @ g
        v[:, MOTION_DOT] += v[:, ANGLE_RATES] @ g
        v[:, ANGLES] = v[:, ANGLE_RATES] = 0.0
        return replace(self, values=v, form="velocity", angles_at=(0.0, 0.0, 0.0))

    def split(self, nose_boom=None) -> "Derivatives":
        """Section 5 form in stability axes: every w, v (and wdot, vdot) effect becomes an
        alpha, beta (alphadot, betadot) derivative with respect to the angles at the nose
        boom (body axes; default: the set's sensors), and the p, q, r (pdot, qdot, rdot)
        derivatives are corrected for the boom's offset, so that the small-angle model of
        section 6 built from the result equals the section 4 model of :meth:`lumped`."""
        point_b = self.sensors.nose_boom if nose_boom is None else tuple(map(float, nose_boom))
        base = self.to_axes("stability").lumped()
        ref = base.reference
        if abs(ref.v0) > 1e-9 * ref.vt:
            raise InputError("the section 5 and 6 formulations (docs/equations.md) assume a "
                             "trim without sideslip (V0 = 0 in stability axes), got V0 = "
                             f"{ref.v0:.6g} m/s")
        g = angle_gradient(ref, ref.rotation_to("body").T @ np.asarray(point_b, float))
        v = base.values.copy()
        v[:, ANGLES] = np.column_stack([ref.u0 * v[:, 2], ref.vt * v[:, 1]])
        v[:, ANGLE_RATES] = np.column_stack([ref.u0 * v[:, 8], ref.vt * v[:, 7]])
        v[:, MOTION] -= v[:, ANGLES] @ g
        v[:, MOTION_DOT] -= v[:, ANGLE_RATES] @ g
        v[:, [1, 2, 7, 8]] = 0.0                     # v, w, vdot, wdot: exactly moved
        return replace(base, values=v, form="split", angles_at=tuple(map(float, point_b)))

    # -- primed lateral moment derivatives (docs/equations.md section 8) -----------------
    def primed(self) -> dict[str, float]:
        """L'_k = (L_k + (Ixz/Ixx) N_k) / (1 - Ixz^2/(Ixx Izz)) and N'_k likewise, for every
        k, in this set's axes: the moment rows with the Ixz coupling of E folded in."""
        return dict(zip((f"{f}'_{k}" for f in "LN" for k in VARIABLES),
                        prime(self.values[3], self.values[5], self.reference.mass).ravel()))


def prime(l_row, n_row, mass: MassProperties) -> np.ndarray:
    """Primed rows [L', N'] from unprimed L, N rows (docs/equations.md section 8)."""
    il, in_ = mass.ixz / mass.ixx, mass.ixz / mass.izz
    den = 1.0 - il * in_
    return np.vstack([(l_row + il * n_row) / den, (n_row + in_ * l_row) / den])


def unprime(lp_row, np_row, mass: MassProperties) -> np.ndarray:
    """Unprimed rows [L, N] from primed ones: L = L' - (Ixz/Ixx) N', N = N' - (Ixz/Izz) L'."""
    il, in_ = mass.ixz / mass.ixx, mass.ixz / mass.izz
    return np.vstack([lp_row - il * np_row, np_row - in_ * lp_row])
