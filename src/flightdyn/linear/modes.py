"""Modes of a linear model: eigenvalues named short period, phugoid, Dutch roll, roll and
spiral, with their natural frequency, damping, period, time constant and eigenvector.

The position and heading states (x, y, z, psi) only integrate the motion: their eigenvalues
are zero and they are set aside; the eight others are classified by the eigenvector's
longitudinal share (u, w, q, theta, with velocities divided by Vt0) against its lateral
share (v, p, r, phi).  Longitudinal: the two fastest roots are the short period, the two
slowest the phugoid.  Lateral: an oscillatory pair is the Dutch roll, the fastest real root
the roll mode, the slowest the spiral.  Anything else (a coupled roll-spiral oscillation, a
split short period) is named after its family and reported all the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .derivatives import Derivatives
from .model import LinearModel

_LONGITUDINAL = ("u", "w", "q", "theta")
_LATERAL = ("v", "beta", "p", "r", "phi")
_INTEGRATORS = ("x", "y", "z", "psi")
_VELOCITIES = ("u", "v", "w")


@dataclass(frozen=True)
class Mode:
    """One mode (for a complex pair, the root with positive imaginary part).

    ``wn`` (rad/s), ``zeta`` and ``period`` (s) apply to oscillatory modes, ``time_constant``
    (s, T = -1/lambda, negative when divergent) to real ones; ``time_to_half`` or
    ``time_to_double`` (s) to both.  ``eigenvector`` maps each state to (magnitude in the
    state's unit, phase in degrees), scaled so the dominant component (velocities over Vt0)
    has magnitude 1 and phase 0.
    """

    name: str
    eigenvalue: complex
    wn: float | None
    zeta: float | None
    period: float | None
    time_constant: float | None
    time_to_half: float | None
    time_to_double: float | None
    eigenvector: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0

    @property
    def oscillatory(self) -> bool:
        return self.eigenvalue.imag != 0.0

    def as_dict(self) -> dict:
        return {"name": self.name,
                "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
                "wn": self.wn, "zeta": self.zeta, "period": self.period,
                "time_constant": self.time_constant, "time_to_half": self.time_to_half,
                "time_to_double": self.time_to_double, "stable": self.stable,
                "eigenvector": {k: {"magnitude": m, "phase_deg": p}
                                for k, (m, p) in self.eigenvector.items()}}


def _mode(name, lam, vector) -> Mode:
    lam = complex(lam)
    sigma, omega = lam.real, abs(lam.imag)
    oscillatory = omega > 0.0
    wn = abs(lam) if oscillatory else None
    return Mode(name=name, eigenvalue=complex(sigma, omega),
                wn=wn, zeta=-sigma / wn if oscillatory else None,
                period=2.0 * math.pi / omega if oscillatory else None,
                time_constant=(-1.0 / sigma if sigma != 0.0 else None) if not oscillatory else None,
                time_to_half=math.log(2.0) / -sigma if sigma < 0.0 else None,
                time_to_double=math.log(2.0) / sigma if sigma > 0.0 else None,
                eigenvector=vector)


def modes(source, *, kinematics: str = "exact") -> list[Mode]:
    """The named modes of a :class:`LinearModel` or of a :class:`Derivatives` set (built into
    the section 4 model with ``kinematics``; "exact" is right for every reference).
    Fastest first within each family: longitudinal, then lateral."""
    if isinstance(source, Derivatives):
        from .descriptor import descriptor_model
        source = descriptor_model(source, kinematics=kinematics)
    if not isinstance(source, LinearModel):
        raise TypeError("modes() takes a LinearModel or a Derivatives set")
    model = source.explicit()
    states = model.states
    a = model.A
    # x, y, z, psi integrate the motion and set aside when nothing else depends on them
    rest = [i for i, s in enumerate(states) if s not in _INTEGRATORS]
    keep = [i for i, s in enumerate(states) if s not in _INTEGRATORS or np.any(a[rest, i])]
    drop = [i for i in range(len(states)) if i not in keep]
    lam, vec = np.linalg.eig(a[np.ix_(keep, keep)])
    vt0 = _reference_speed(source)
    scale = np.array([1.0 / vt0 if states[i] in _VELOCITIES else 1.0 for i in keep])
    entries = []
    for k in range(len(lam)):
        if lam[k].imag < 0.0:
            continue
        v = vec[:, k] * scale
        lon = sum(abs(v[j]) ** 2 for j, i in enumerate(keep) if states[i] in _LONGITUDINAL)
        lat = sum(abs(v[j]) ** 2 for j, i in enumerate(keep) if states[i] in _LATERAL)
        full = np.zeros(len(states), dtype=complex)
        full[keep] = vec[:, k]
        if drop and lam[k] != 0.0:     # the integrators follow: (lambda - A_dd) xi_d = A_dk xi_k
            a_dd = a[np.ix_(drop, drop)]
            full[drop] = np.linalg.solve(lam[k] * np.eye(len(drop)) - a_dd,
                                         a[np.ix_(drop, keep)] @ vec[:, k])
        entries.append((lam[k], "longitudinal" if lon >= lat else "lateral",
                        _normalized(full, states, vt0)))
    return _name_longitudinal([e for e in entries if e[1] == "longitudinal"]) + \
        _name_lateral([e for e in entries if e[1] == "lateral"])


def _reference_speed(model: LinearModel) -> float:
    d = model.derivatives
    return d.reference.vt if d is not None else 1.0


def _normalized(vector, states, vt0) -> dict:
    """state -> (magnitude, phase deg), the dominant motion (velocities over Vt0) 1 at 0 deg."""
    motion = [i for i, s in enumerate(states) if s not in _INTEGRATORS]
    size = [abs(vector[i]) / (vt0 if states[i] in _VELOCITIES else 1.0) for i in motion]
    vector = vector / vector[motion[int(np.argmax(size))]]
    return {s: (float(abs(c)), float(math.degrees(np.angle(c)))) for s, c in zip(states, vector)}


def _groups(entries):
    """Entries sorted fastest first, with their multiplicity (2 for a complex pair)."""
    return sorted(((e, 2 if e[0].imag > 0 else 1) for e in entries), key=lambda t: -abs(t[0][0]))


def _name_longitudinal(entries) -> list[Mode]:
    out, filled = [], 0
    slots = {"short_period": [], "phugoid": []}
    for e, n in _groups(entries):           # the fastest two roots form the short period
        family = "short_period" if filled + n <= 2 else "phugoid"
        filled += n if family == "short_period" else 0
        slots[family].append(e)
    for family, items in slots.items():
        for k, (lam, _, vec) in enumerate(items):
            name = family if len(items) == 1 else f"{family}_{k + 1}"
            out.append(_mode(name, lam, vec))
    return out


def _name_lateral(entries) -> list[Mode]:
    pairs = [e for e, n in _groups(entries) if n == 2]
    reals = [e for e, n in _groups(entries) if n == 1]
    out = []
    for k, (lam, _, vec) in enumerate(pairs):
        name = "dutch_roll" if k == 0 else ("roll_spiral" if not reals else
                                            f"lateral_oscillation_{k}")
        out.append(_mode(name, lam, vec))
    for k, (lam, _, vec) in enumerate(reals):
        if len(reals) >= 2 and k == 0:
            name = "roll"
        elif len(reals) >= 2 and k == len(reals) - 1:
            name = "spiral"
        elif len(reals) == 1:
            name = "roll" if pairs and abs(lam) > abs(pairs[0][0]) else "spiral"
        else:
            name = f"lateral_real_{k}"
        out.append(_mode(name, lam, vec))
    return out


def mode(modes_list, name: str) -> Mode:
    """The mode called ``name`` in a list from :func:`modes`."""
    for m in modes_list:
        if m.name == name:
            return m
    raise KeyError(f"no mode '{name}'; modes are {', '.join(m.name for m in modes_list)}")
