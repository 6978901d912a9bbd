"""The flight control system as an immutable value: commands, sensors, blocks, actuators.

Every element names the signals it reads; a signal is a command, a sensor or a block (by
name).  Values are SI (rad, rad/s, s, Hz for sample rates); ``where`` is (file, key, line)
of the element in its file, so later checks (a sample period that the time step does not
divide) can name the place.  Format: docs/fcs.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

BLOCK_TYPES = ("gain", "sum", "lti", "pid", "lead_lag", "washout", "lag", "notch",
               "saturation", "rate_limit", "deadband", "switch", "table", "product")
SURFACES = ("da", "de", "dr", "dT")


@dataclass(frozen=True)
class Where:
    """The place of an element in its file, for messages."""

    file: str | None = None
    key: str | None = None
    line: int | None = None
    key_lines: tuple[tuple[str, int], ...] = ()

    def at(self, key: str) -> int | None:
        """The line of one of the element's keys (else the element's own line)."""
        return dict(self.key_lines).get(key, self.line)


@dataclass(frozen=True)
class Command:
    """A pilot or reference signal.  ``trim`` names the output channel whose trim value the
    command holds (e.g. "theta" for an attitude hold), or is a number (SI); inputs add to it."""

    name: str
    trim: str | float = 0.0
    unit: str = ""
    where: Where = Where()


@dataclass(frozen=True)
class Sensor:
    """A measured output channel: true value -> delay -> first-order lag -> + bias + noise
    -> sample-and-hold -> quantization (each stage optional)."""

    name: str
    channel: str
    lag: float = 0.0            # s
    delay: float = 0.0          # s
    noise: float = 0.0          # 1 sigma, the channel's unit
    bias: float = 0.0
    sample_rate: float = 0.0    # Hz, 0 = continuous
    quantization: float = 0.0
    where: Where = Where()


@dataclass(frozen=True)
class Block:
    """One control-law element.  ``inputs`` are (signal, weight) pairs; ``params`` holds the
    type's parameters (SI); for lti blocks the state-space realization ``A, B, C, D``
    (continuous, or discrete when ``discrete``) is in params."""

    name: str
    type: str
    inputs: tuple[tuple[str, float], ...]
    params: dict = field(default_factory=dict)
    sample_rate: float = 0.0
    where: Where = Where()


@dataclass(frozen=True)
class Actuator:
    """Surface actuator: position follows trim + ``command`` + any surface input, with
    first order (``bandwidth``), second order (``wn``, ``zeta``) or ideal dynamics, a rate
    limit and position limits (None: the aircraft's control limits)."""

    surface: str
    command: str
    bandwidth: float = 0.0
    wn: float = 0.0
    zeta: float = 0.0
    rate_limit: float = np.inf
    limits: tuple[float, float] | None = None
    where: Where = Where()

    @property
    def order(self) -> int:
        return 2 if self.wn > 0 else (1 if self.bandwidth > 0 else 0)

    @property
    def name(self) -> str:
        return f"act_{self.surface}"


@dataclass(frozen=True)
class Fcs:
    """A flight control system (see the module docstring)."""

    name: str
    commands: tuple[Command, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    blocks: tuple[Block, ...] = ()
    actuators: tuple[Actuator, ...] = ()
    path: str | None = None

    def signal_names(self) -> tuple[str, ...]:
        return (tuple(c.name for c in self.commands) + tuple(s.name for s in self.sensors)
                + tuple(b.name for b in self.blocks))

    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(f"no block '{name}'")

    def with_lti(self, name: str, system) -> "Fcs":
        """This FCS with block ``name`` replaced by a python-control ``StateSpace`` or
        ``TransferFunction`` (SISO; discrete when the system has a sampling time), read by
        the same block's input."""
        from .blocks import lti_from_control
        old = self.block(name)
        new = replace(old, type="lti", params=lti_from_control(system, old.where),
                      sample_rate=_rate(system))
        return replace(self, blocks=tuple(new if b.name == name else b for b in self.blocks))

    def with_values(self, changes: dict) -> "Fcs":
        """This FCS with parameters changed: keys "block.param" (e.g. "k_r.gain"),
        "sensor.field" (e.g. "r_m.delay") or "act_dr.field" (e.g. "act_dr.bandwidth")."""
        from .blocks import rebuild_block
        out = self
        for key, value in changes.items():
            name, _, attr = key.partition(".")
            out = _change(out, name, attr, float(value), rebuild_block)
        return out


def _rate(system) -> float:
    dt = getattr(system, "dt", 0)
    return 0.0 if not dt or dt is True else 1.0 / float(dt)


def indexed(attr: str):
    """'limits[1]' -> ('limits', (1,)); 'A[0,1]' -> ('A', (0, 1)); 'gain' -> ('gain', ())."""
    base, _, rest = attr.partition("[")
    if not rest:
        return attr, ()
    if not rest.endswith("]"):
        raise KeyError(f"cannot read the index of '{attr}' (e.g. num[0], A[0,1])")
    try:
        return base, tuple(int(i) for i in rest[:-1].split(","))
    except ValueError:
        raise KeyError(f"cannot read the index of '{attr}' (e.g. num[0], A[0,1])") from None


def with_element(array, index, value):
    """A copy of ``array`` (tuple, list or ndarray) with ``array[index]`` = value."""
    out = np.array(array, dtype=float)
    try:
        out[index] = value
    except IndexError:
        raise KeyError(f"index {list(index)} is out of range for a {out.shape} array") from None
    return tuple(out) if isinstance(array, tuple) else out


def _change(fcs, name, attr, value, rebuild):
    base, index = indexed(attr)
    for group in ("sensors", "actuators"):
        items = getattr(fcs, group)
        for k, item in enumerate(items):
            if item.name == name:
                if not hasattr(item, base) or base in ("name", "channel", "surface", "command",
                                                       "where"):
                    raise KeyError(f"{name} has no numeric field '{attr}'")
                if index:
                    if base != "limits" or item.limits is None:
                        raise KeyError(f"{name} has no field '{attr}'")
                    value = with_element(item.limits, index, value)
                    if not value[0] < value[1]:
                        from ..errors import InputError
                        raise InputError(f"{name}.{attr} = {value[index[0]]:.6g} puts the "
                                         "lower limit at or above the upper")
                elif base == "limits":
                    raise KeyError(f"{name}.limits is a pair: give limits[0] or limits[1]")
                new = list(items)
                new[k] = replace(item, **{base: value})
                return replace(fcs, **{group: tuple(new)})
    for k, b in enumerate(fcs.blocks):
        if b.name == name:
            blocks = list(fcs.blocks)
            blocks[k] = rebuild(b, attr, value)
            return replace(fcs, blocks=tuple(blocks))
    raise KeyError(f"no FCS element '{name}'")
