"""The air block of the kernels' parameter array (layout: :mod:`.kernels`), and the
turbulence of a run resolved to numbers (intensities, scale lengths, filters)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import kernels as k
from .filters import FormingFilter, discretise, forming_filter
from .milspec import intensities_and_scales
from .model import GUST_AXES, Disturbances


@dataclass(frozen=True)
class ResolvedTurbulence:
    """The numbers a run's turbulence uses: model, sigma and L per axis (SI), the airspeed
    and span of the filters, and the filter itself."""

    model: str
    sigma: tuple[float, float, float]
    scale: tuple[float, float, float]
    speed: float
    span: float
    filter: FormingFilter

    def as_dict(self) -> dict:
        return {"model": self.model, "sigma": list(self.sigma), "scale": list(self.scale),
                "speed": self.speed, "span": self.span}


def resolve_turbulence(air: Disturbances, *, speed: float, altitude: float,
                       span: float) -> ResolvedTurbulence | None:
    """Intensities, scale lengths and forming filters of ``air.turbulence`` for a flight at
    airspeed ``speed`` (m/s) and ``altitude`` (m; the specification's tables take the
    height above ``shear.ground_elevation``)."""
    t = air.turbulence
    if t is None:
        return None
    if not speed > 0.0:
        raise ValueError("turbulence needs a positive airspeed")
    height = max(altitude - air.shear.ground_elevation, 0.0)
    sigma, scale = intensities_and_scales(height, t.intensity, t.model, t.wind_20ft)
    if t.sigma is not None:
        sigma = np.asarray(t.sigma, float)
    if t.scale is not None:
        scale = np.asarray(t.scale, float)
    b = float(span)
    filt = forming_filter(t.model, sigma, scale, speed, b, t.rotational)
    return ResolvedTurbulence(t.model, tuple(map(float, sigma)), tuple(map(float, scale)),
                              float(speed), b, filt)


def air_block(air: Disturbances, *, speed: float, altitude: float, span: float,
              dt: float | None) -> np.ndarray:
    """The packed air block (appended to P, its offset stored in ``P[eom.P_AIR]``).
    ``speed`` and ``altitude`` are the run's starting airspeed and altitude (turbulence
    filters and gust penetration speed), ``dt`` the integration step (needed only for
    turbulence)."""
    sh = air.shear
    head = np.zeros(k.W_HEADER)
    head[k.W_DT] = air.temperature_offset
    w = air.wind
    head[k.W_DIR_N] = -math.cos(w.from_direction)
    head[k.W_DIR_E] = -math.sin(w.from_direction)
    head[k.W_DOWN] = -w.vertical
    head[k.W_SPEED] = w.speed
    steady = w.speed != 0.0 or w.vertical != 0.0 or (sh.model == "table" and any(
        sh.speeds + sh.north + sh.east + sh.down))
    head[k.W_STEADY] = 1.0 if steady else 0.0       # 0: the kernels rotate nothing
    head[k.W_SHEAR] = k.SHEAR_COMPONENTS if sh.components else k.SHEAR_CODES[sh.model]
    head[k.W_HREF] = sh.reference_height
    head[k.W_SHEAR_PARAM] = sh.exponent if sh.model == "power" else sh.ground_roughness
    head[k.W_GROUND] = sh.ground_elevation
    table = np.zeros(0)
    if sh.components:
        zero = (0.0,) * len(sh.heights)
        table = np.concatenate([sh.heights, sh.north or zero, sh.east or zero,
                                sh.down or zero])
    elif sh.model == "table":
        table = np.concatenate([sh.heights, sh.speeds])
    head[k.W_NTABLE] = len(sh.heights) if sh.model == "table" else 0
    head[k.W_V0] = speed
    parts = [head, table]
    turb = resolve_turbulence(air, speed=speed, altitude=altitude, span=span)
    chol = np.zeros(0)
    if turb is not None:
        if dt is None:
            raise ValueError("turbulence needs the integration step")
        f = turb.filter
        phi_h, gam_h, phi, gam = discretise(f, dt)
        head[k.W_NFILTER] = f.n
        head[k.W_SEED] = air.turbulence.seed
        head[k.W_STEP] = dt
        parts += [phi_h.ravel(), gam_h.ravel(), phi.ravel(), gam.ravel(), f.C.ravel(),
                  _column_ranges((phi_h != 0.0) | (phi != 0.0)),
                  _column_ranges((gam_h != 0.0) | (gam != 0.0)), _column_ranges(f.C != 0.0)]
        lam, vec = np.linalg.eigh(f.covariance())
        chol = (vec * np.sqrt(np.clip(lam, 0.0, None))).ravel()   # F F^T = X
    head[k.W_NGUST] = len(air.gusts)
    for g in air.gusts:
        end = math.inf if g.end is None else g.end
        parts.append(np.array([1.0 if g.frame == "earth" else 0.0, GUST_AXES.index(g.axis),
                               g.amplitude, g.length, g.start, min(end, 1e300),
                               0.0 if g.shape == "1-cos" else 1.0]))
    parts.append(chol)
    return np.concatenate(parts)


def _column_ranges(nonzero: np.ndarray) -> np.ndarray:
    """[first, last + 1) of the nonzero columns of each row (0, 0 for an empty row), flat:
    the kernels' loops over a filter matrix skip its structural zeros."""
    out = np.zeros((nonzero.shape[0], 2))
    for i, row in enumerate(nonzero):
        cols = np.flatnonzero(row)
        if cols.size:
            out[i] = cols[0], cols[-1] + 1
    return out.ravel()
