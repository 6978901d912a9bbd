"""The air the aircraft flies in, as immutable values: temperature offset, steady wind,
wind shear, turbulence and discrete gusts (file format: docs/disturbances.md).

Everything here is SI (m, s, rad, K); directions follow the meteorological convention on
input (the direction the wind blows *from*) and are turned into North-East-Down vectors
once, by :meth:`Wind.earth_vector`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

SHEAR_MODELS = ("none", "power", "log", "table")
TURBULENCE_MODELS = ("dryden", "von_karman")
INTENSITIES = ("light", "moderate", "severe")
GUST_AXES = ("u", "v", "w")
GUST_FRAMES = ("body", "earth")
GUST_SHAPES = ("1-cos", "ramp")


@dataclass(frozen=True)
class Wind:
    """Steady wind at the shear's reference height: ``speed`` (m/s, horizontal),
    ``from_direction`` (rad, the direction it blows from, clockwise from North) and
    ``vertical`` (m/s, positive up)."""

    speed: float = 0.0
    from_direction: float = 0.0
    vertical: float = 0.0

    def earth_vector(self) -> np.ndarray:
        """(W_N, W_E, W_D) in m/s: the air's velocity over the ground, North-East-Down."""
        return np.array([-self.speed * math.cos(self.from_direction),
                         -self.speed * math.sin(self.from_direction), -self.vertical])


@dataclass(frozen=True)
class Shear:
    """Horizontal wind speed against height above ground h_g = h - ``ground_elevation``:

    * ``power``: W(h_g) = W_ref (h_g / h_ref)^exponent (exponent 1/7 by default),
    * ``log``: W(h_g) = W_ref ln(h_g / z0) / ln(h_ref / z0), MIL-F-8785C 3.7.2.3,
      with z0 = ``ground_roughness`` (0.15 ft for flight phase C, 2 ft otherwise);
      no wind at or below z0,
    * ``table``: linear interpolation in (``heights``, ``speeds``), constant beyond, the
      wind blowing from ``Wind.from_direction``; or, with ``components`` set, a table of
      the wind's North, East and Down components (``north``, ``east``, ``down``, m/s)
      against the heights, linear between them and constant beyond: a wind that turns or
      changes sign with height.
    """

    model: str = "none"
    reference_height: float = 6.096            # 20 ft, the specification's W20 height
    exponent: float = 1.0 / 7.0
    ground_roughness: float = 0.15 * 0.3048
    ground_elevation: float = 0.0
    heights: tuple[float, ...] = ()
    speeds: tuple[float, ...] = ()
    north: tuple[float, ...] = ()
    east: tuple[float, ...] = ()
    down: tuple[float, ...] = ()

    @property
    def components(self) -> bool:
        """Whether the table gives the North, East, Down components (not a speed)."""
        return self.model == "table" and bool(self.north or self.east or self.down)


@dataclass(frozen=True)
class Turbulence:
    """Continuous turbulence from MIL-F-8785C forming filters (docs/disturbances.md).

    ``intensity`` is a named level or None when ``sigma`` (sigma_u, sigma_v, sigma_w in
    m/s) is given; ``scale`` None means the specification's scale lengths against
    altitude, otherwise (L_u, L_v, L_w) in m.  ``wingspan`` overrides the aircraft's span
    in the rotational filters (None: the aircraft's)."""

    model: str = "dryden"
    intensity: str | None = "moderate"
    sigma: tuple[float, float, float] | None = None
    scale: tuple[float, float, float] | None = None
    rotational: bool = True
    seed: int = 1
    wind_20ft: float | None = None              # W20 (m/s) for the low-altitude sigma


@dataclass(frozen=True)
class Gust:
    """A discrete gust (MIL-F-8785C 3.7.4) met at time ``start`` and flown through at the
    starting airspeed V0: with x = V0 (t - start) the distance into it,

    * ``1-cos``: v = A/2 (1 - cos(pi x / d)) for 0 <= x <= 2 d, zero elsewhere;
    * ``ramp``: v = A/2 (1 - cos(pi x / d)) for 0 <= x <= d, then A until ``end``, after
      which it leaves the same way (mirrored), or holds to the end of the run.

    ``axis`` u, v, w along the body axes (``frame = "body"``) or North, East, Down
    (``frame = "earth"``)."""

    axis: str = "w"
    amplitude: float = 0.0
    length: float = 1.0
    start: float = 0.0
    frame: str = "body"
    shape: str = "1-cos"
    end: float | None = None


@dataclass(frozen=True)
class Disturbances:
    """All of the air: ISA + ``temperature_offset`` (K), the steady wind and its shear,
    turbulence (or None) and discrete gusts.  ``source`` names the file it came from."""

    temperature_offset: float = 0.0
    wind: Wind = field(default_factory=Wind)
    shear: Shear = field(default_factory=Shear)
    turbulence: Turbulence | None = None
    gusts: tuple[Gust, ...] = ()
    source: str = ""

    @property
    def time_varying(self) -> bool:
        """Whether the air changes with time (turbulence or gusts), which the kernels take
        as a per-evaluation disturbance vector sampled like the controls."""
        return self.turbulence is not None or len(self.gusts) > 0

    @property
    def still(self) -> bool:
        """Standard still air: nothing to add to the equations."""
        return (self.temperature_offset == 0.0 and not self.time_varying
                and self.shear.model != "table" and not np.any(self.wind.earth_vector()))

    def steady(self) -> "Disturbances":
        """The steady part (temperature, wind, shear): what trim and linear models use."""
        return replace(self, turbulence=None, gusts=())

    def with_changes(self, **changes) -> "Disturbances":
        return replace(self, **changes)


STILL_AIR = Disturbances()
