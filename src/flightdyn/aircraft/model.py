"""The immutable aircraft definition (SI, body axes, document sign conventions)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..aero.base import AeroModel


@dataclass(frozen=True)
class MassProperties:
    """Mass (kg) and body-axis inertias (kg m^2) about the CG; I = [[Ixx,0,-Ixz],[0,Iyy,0],
    [-Ixz,0,Izz]] (Ixz is the product of inertia, positive for a nose-down principal axis)."""

    mass: float
    ixx: float
    iyy: float
    izz: float
    ixz: float = 0.0

    @property
    def inertia(self) -> np.ndarray:
        return np.array([[self.ixx, 0.0, -self.ixz], [0.0, self.iyy, 0.0],
                         [-self.ixz, 0.0, self.izz]])


@dataclass(frozen=True)
class Geometry:
    """Reference area S (m^2), span b (m), mean aerodynamic chord cbar (m)."""

    s: float
    b: float
    cbar: float


@dataclass(frozen=True)
class Propulsion:
    """Thrust along +x body through the CG: T = max_thrust dT (rho/rho0)^density_exponent
    (Vt/reference_speed)^speed_exponent; h_eng (kg m^2/s) is the engine's angular momentum
    along +x body.  ``max_thrust = 0`` means a glider (no throttle input).  ``model``, when
    set, replaces the thrust law: a propulsion model with a kernel block (``kernel_params``,
    a DAVE-ML file: :mod:`flightdyn.aero.daveml_model`), thrust along +x body."""

    max_thrust: float = 0.0
    density_exponent: float = 0.0
    speed_exponent: float = 0.0
    reference_speed: float = 0.0
    h_eng: float = 0.0
    model: object = None

    @property
    def has_throttle(self) -> bool:
        return self.max_thrust > 0.0 or self.model is not None


@dataclass(frozen=True)
class Sensors:
    """Accelerometer and nose-boom (alpha/beta vane) positions from the CG, body axes (m)."""

    accelerometer: tuple[float, float, float] = (0.0, 0.0, 0.0)
    nose_boom: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ControlLimits:
    """Lower and upper limits of [da, de, dr] (rad) and dT (0..1)."""

    lower: tuple[float, float, float, float] = (-0.5, -0.5, -0.5, 0.0)
    upper: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)

    def clip(self, controls: np.ndarray) -> np.ndarray:
        return np.clip(controls, self.lower, self.upper)


@dataclass(frozen=True)
class DataCondition:
    """The flight condition an aircraft file's data are valid for (``[aircraft.condition]``):
    true airspeed (m/s), altitude (m) and, when the source gives it, the weight (N) at which
    the data were measured.  It is the default trim condition."""

    speed: float
    altitude: float = 0.0
    weight: float | None = None

    def describe(self) -> str:
        text = f"{self.speed:.6g} m/s at {self.altitude:.6g} m"
        return text + (f", {self.weight:.6g} N" if self.weight is not None else "")


@dataclass(frozen=True)
class Aircraft:
    """An aircraft: immutable parameters, separate from any state.

    Use :func:`flightdyn.load_aircraft` to read one from a TOML file, and
    :meth:`with_changes` to make a modified copy (dispersions, what-if studies).
    """

    name: str
    mass: MassProperties
    geometry: Geometry
    aero: "AeroModel"  # flightdyn.aero.base.AeroModel (aero plugs in from above)
    propulsion: Propulsion = field(default_factory=Propulsion)
    sensors: Sensors = field(default_factory=Sensors)
    limits: ControlLimits = field(default_factory=ControlLimits)
    source: str = ""
    path: str | None = None
    condition: DataCondition | None = None
    # [aero.increments]: a stability-derivative model (flightdyn.aero.DerivativeModel)
    # whose coefficients add to those of ``aero`` in the kernels (docs/aircraft-format.md)
    aero_increments: "AeroModel | None" = None

    def with_changes(self, **changes) -> "Aircraft":
        return replace(self, **changes)

    @property
    def weight(self) -> float:
        from ..atmosphere import G0
        return self.mass.mass * G0
