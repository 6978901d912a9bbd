"""A DAVE-ML (AIAA S-119) control law as a flight control system component (docs/fcs.md,
"DAVE-ML control laws"), flown over a round Earth by :mod:`flightdyn.dynamics.round_fcs`.

DAVE-ML is algebraic, so a control law file is static: its inputs are the flight
condition (mapped from the law channels by their S-119 names, in the units each variable
declares), the autopilot commands, mode switches and trim positions; its outputs are the
surface deflections and the power-lever angle.  What the file leaves to the simulation
(the NESC F-16 autopilot's cross-track integrator) becomes a law state, integrated by the
same RK4 step as the airframe.  The trim positions the file takes as inputs are solved
so that the law, as engaged, puts out the trimmed controls at the trimmed start: the
closed loop starts in equilibrium.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..aero.daveml_model import DEFAULT_INPUTS, load_checked
from ..daveml.kernel import PR_INIT
from ..daveml.program import Program
from ..daveml.units import si_factor
from ..dynamics import round_fcs as rf
from ..dynamics.state import CONTROL_NAMES, N_CONTROL
from ..errors import InputError

# S-119 standard input name -> law channel.  The body rates are those relative to the
# Earth, as the DAVE-ML aerodynamics read them in still air, and as NASA's simulations
# fed the NESC F-16 law (check-case 13p1's steady turn: docs/verification.md).
STANDARD_INPUTS = {
    "altitudeMsl": "h", "altitudeMSL": "h", "trueAirspeed": "vt",
    "equivalentAirspeed": "veq", "angleOfAttack": "alpha", "angleOfSideslip": "beta",
    "eulerAngle_Roll": "phi", "eulerAngle_Pitch": "theta", "eulerAngle_Yaw": "psi",
    "bodyAngularRate_Roll": "p_e", "bodyAngularRate_Pitch": "q_e",
    "bodyAngularRate_Yaw": "r_e", "mach": "mach", "dynamicPressure": "qbar",
    "airDensity": "rho", "geLatitude": "lat", "geLongitude": "lon",
}
# Scenario command -> (the law's input variable, dimension of the command's value)
COMMANDS = {
    "keas_command": ("equivalentAirspeedCommand", "speed"),
    "altitude_command": ("altitudeMslCommand", "length"),
    "course_command": ("trueBaseCourseCommand", "angle"),
    "lateral_deviation": ("lateralDeviationError", "length"),
}
SWITCHES = {"sas": "stabilityAugmentationOn_disc", "autopilot": "autopilotOn_disc"}
# The navigator's selector of the NESC circling law (F16_gnc.dml): 1 circles the North
# Pole, 0 the intersection of the Equator and the date line (check-cases 15 and 16).
CIRCLE_SELECTOR = "selectCircumnavigator_disc"
PILOT_INPUTS = ("pilotControl_throttle", "pilotControl_long", "pilotControl_lat",
                "pilotControl_yaw")       # held at zero: the autopilot flies
TRIM_INPUTS = {"trimmedPilotControl_long": "de", "trimmedPilotControl_throttle": "dT",
               "trimmedPilotControl_lat": "da", "trimmedPilotControl_yaw": "dr"}
# The law's outputs: the S-119 names the aircraft's DAVE-ML models read (with their sign).
OUTPUTS = ("elevatorDeflection", "aileronDeflection", "rudderDeflection", "powerLeverAngle")
_CONTROL_OF = {"da": 0, "de": 1, "dr": 2, "throttle": 3, "dT": 3}
LATERAL_MODES = ("none", "cross_track")


@dataclass(frozen=True, eq=False)
class RoundLaw:
    """A control law ready to fly: the packed block ``L`` the kernel reads, the command
    names and their values at t = 0 (SI), the command signals, and the law states."""

    path: str
    L: np.ndarray
    commands: tuple[str, ...]
    base: np.ndarray
    signals: tuple = ()
    states: tuple[str, ...] = ()
    settings: dict | None = None

    def command_history(self, times: np.ndarray) -> np.ndarray:
        """The command vector at ``times`` (rows): base values plus the signals."""
        return self.base + self.command_delta(times)

    def command_delta(self, times: np.ndarray) -> np.ndarray:
        """The signals' part of the commands at ``times`` (rows): what the kernels add to
        the base values, which each aircraft of a batch has its own of."""
        out = np.zeros((len(times), len(self.base)))
        for signal in self.signals:
            for name, sig in signal.channels().items():
                out[:, self.commands.index(name)] += sig.value(times)
        return out

    def check_step(self, dt: float) -> None:
        """Refuse a step the law's sample period is not a whole number of."""
        period = float(self.L[rf.L_HOLD])
        if period > 0.0 and not whole_steps(period, dt):
            raise InputError(f"the control law's sample period 1/sample_rate = {period:g} s "
                             f"is not a whole number of integration steps (dt = {dt:g} s)",
                             file=self.path)

    def describe(self) -> dict:
        return {"law": self.path, **(self.settings or {}),
                "commands_at_start": {n: float(v) for n, v in zip(self.commands, self.base)},
                "signals": [repr(s) for s in self.signals], "states": list(self.states)}


def whole_steps(period: float, dt: float) -> bool:
    """Whether a law sample period is one or more whole integration steps."""
    m = period / dt
    return m >= 1.0 - 1e-9 and abs(m - round(m)) <= 1e-9 * m


def _control_map(aircraft) -> dict[str, tuple[int, float]]:
    """Law output name -> (control index, sign), from the aircraft's own DAVE-ML input map
    (``aileronDeflection = "-da"``) where it has one."""
    mapping = dict(DEFAULT_INPUTS)
    block = getattr(aircraft.aero, "block", None)
    if block is not None:
        mapping.update(block.inputs)
    out = {}
    for name in OUTPUTS:
        expr = mapping.get(name, "")
        sign, chan = (-1.0, expr[1:]) if expr.startswith("-") else (1.0, expr)
        if chan in _CONTROL_OF:
            out[name] = (_CONTROL_OF[chan], sign)
    return out


def _factor(model, v) -> float:
    f = si_factor(v.units)
    if f is None:
        raise model.error(v.line, f"control-law variable {v.name!r} is in {v.units!r}, a "
                                  "unit flightdyn does not know")
    return f


def build_law(path, aircraft, controls, x0, earth_params, *, sas=True, autopilot=True,
              commands=None, lateral_deviation="none", signals=(), P=None,
              circle_pole=None, sample_rate=0.0) -> RoundLaw:
    """Bind the DAVE-ML control law at ``path`` to ``aircraft``, trimmed at round-Earth
    state ``x0`` with ``controls`` (SI).  ``commands``: command name -> SI value or "trim"
    (the value at x0); ``lateral_deviation``: "none" (the command alone) or "cross_track"
    (the integral of ``xtrack_rate`` plus the command).  ``P``: the aircraft's packed
    parameters with the air it flies in (default: still air).  ``circle_pole`` (0 or 1)
    sets the circling navigator's selector, for a law that has one (F16_gnc.dml).
    ``sample_rate`` (Hz, > 0): the law runs at that rate, its outputs held between samples,
    as a flight control computer's frame; 0 (the default) runs it at every RK4 stage."""
    from ..dynamics.params import pack as pack_params
    path = Path(path)
    P = pack_params(aircraft) if P is None else P
    model = _read(path)
    commands = dict(commands or {})
    if lateral_deviation not in LATERAL_MODES:
        raise InputError(f"lateral_deviation must be one of {', '.join(LATERAL_MODES)}, got "
                         f"{lateral_deviation!r}", file=str(path))
    cmap = _control_map(aircraft)
    outputs = [n for n in OUTPUTS if model.variable(n) is not None and n in cmap]
    if not outputs:
        raise model.error(None, f"the control law has none of the outputs {', '.join(OUTPUTS)}")
    program = Program(model, outputs)
    packed = np.array(program.packed)
    init = int(packed[PR_INIT])
    inputs = {v.name for v in model.inputs}
    names = [n for n in COMMANDS if COMMANDS[n][0] in inputs]
    unknown = [n for n in commands if n not in names]
    if unknown:
        raise InputError(f"the control law has no input for command {unknown[0]!r} (its "
                         f"commands: {', '.join(names)})", file=str(path))
    entries, fixed, trims = _bind_inputs(model, program, names, sas, autopilot,
                                         lateral_deviation, circle_pole)
    for reg, value in fixed.items():
        packed[init + reg] = value
    for reg in trims.values():
        packed[init + reg] = 0.0
    sample_rate = float(sample_rate)
    if not (math.isfinite(sample_rate) and sample_rate >= 0.0):
        raise InputError(f"sample_rate must be a frequency >= 0 (0: every RK4 stage), got "
                         f"{sample_rate!r}", file=str(path))
    states = ("cross_track",) if lateral_deviation == "cross_track" else ()
    course = names.index("course_command") if "course_command" in names else -1

    def pack(prog):
        head = np.zeros(rf.L_HEADER)
        body_in = np.array(entries, float).ravel()
        body_out = np.array([(program.reg[model.variable(n).varid], cmap[n][0],
                              cmap[n][1] * _factor(model, model.variable(n)))
                             for n in outputs], float).ravel()
        body_st = np.array([(rf.LC_XTRACK_RATE, 1.0)] * len(states), float).ravel()
        head[rf.L_NIN], head[rf.L_NOUT], head[rf.L_NSTATE] = len(entries), len(outputs), \
            len(states)
        head[rf.L_IN] = rf.L_HEADER
        head[rf.L_OUT] = head[rf.L_IN] + len(body_in)
        head[rf.L_STATE] = head[rf.L_OUT] + len(body_out)
        head[rf.L_PROGRAM] = head[rf.L_STATE] + len(body_st)
        head[rf.L_COURSE] = course
        head[rf.L_HOLD] = 1.0 / sample_rate if sample_rate > 0.0 else 0.0
        head[rf.L_BASE:rf.L_BASE + N_CONTROL] = controls
        head[rf.L_LOWER:rf.L_LOWER + N_CONTROL] = aircraft.limits.lower
        head[rf.L_UPPER:rf.L_UPPER + N_CONTROL] = aircraft.limits.upper
        return np.concatenate([head, body_in, body_out, body_st, prog])

    X0 = np.concatenate([x0, np.zeros(len(states))])
    base = np.zeros(len(names))
    ch = np.empty(rf.N_LAW_CHANNELS)
    ctrl = np.empty(N_CONTROL)
    rf.law_at(X0, base, P, pack(packed), earth_params, ch, ctrl)
    for i, n in enumerate(names):
        value = commands.get(n, 0.0 if n == "lateral_deviation" else "trim")
        base[i] = _trim_command(n, ch) if value == "trim" else float(value)

    def law_out(prog):
        rf.law_at(X0, base, P, pack(prog), earth_params, ch, ctrl)
        return ctrl.copy()

    packed = _solve_trims(path, packed, init, trims, controls, law_out)
    settings = {"sas": bool(sas), "autopilot": bool(autopilot),
                "lateral_deviation": lateral_deviation,
                **({"circle_pole": int(circle_pole)} if circle_pole is not None else {}),
                **({"sample_rate_hz": sample_rate} if sample_rate > 0.0 else {}),
                "trim_inputs": {n: float(packed[init + r]) for n, r in trims.items()}}
    return RoundLaw(str(path), pack(packed), tuple(names), base, tuple(signals), states,
                    settings)


def _read(path: Path):
    """The law file's model, its checkData verified (read once per file version: a
    campaign binds the law once per sample)."""
    stat = path.stat()
    return _read_version(str(path.resolve()), stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=16)
def _read_version(path: str, mtime_ns: int, size: int):
    return load_checked(path)[0]


def law_channels_of(request) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(command names, law state names) a scenario's ``[fcs]`` request flies with: the
    commands whose variables are inputs of its law file, and the cross-track state."""
    inputs = {v.name for v in _read(Path(request.law)).inputs}
    commands = tuple(n for n in COMMANDS if COMMANDS[n][0] in inputs)
    return commands, ("cross_track",) if request.lateral_deviation == "cross_track" else ()


def _bind_inputs(model, program, names, sas, autopilot, lateral_deviation, circle_pole=None):
    """The law's inputs: kernel entries (register, source kind, index, scale) for the law
    channels, commands and states, fixed register values (switches, pilot controls) and
    the trim inputs' registers.  An input fed by nothing and without an initialValue is an
    error naming it."""
    entries, fixed, trims = [], {}, {}
    for v in model.inputs:
        if v.varid not in program.reg:
            continue
        reg, scale = program.reg[v.varid], 1.0 / _factor(model, v)
        std = STANDARD_INPUTS.get(v.name)
        cmd = next((n for n in names if COMMANDS[n][0] == v.name), None)
        switch = next((k for k, n in SWITCHES.items() if n == v.name), None)
        if std is not None:
            entries.append((reg, rf.SOURCE_CHANNEL, rf.LAW_CHANNEL_NAMES.index(std), scale))
        elif cmd is not None:
            entries.append((reg, rf.SOURCE_COMMAND, names.index(cmd), scale))
            if cmd == "lateral_deviation" and lateral_deviation == "cross_track":
                entries.append((reg, rf.SOURCE_STATE, 0, scale))
        elif switch is not None:
            fixed[reg] = 1.0 if (sas if switch == "sas" else autopilot) else 0.0
        elif v.name == CIRCLE_SELECTOR:
            if circle_pole not in (0, 1):
                raise model.error(v.line, f"the control law's navigator input {v.name!r} "
                                          "needs circle_pole = 1 (circle the North Pole) or "
                                          "0 (circle the Equator at the date line)")
            fixed[reg] = float(circle_pole)
        elif v.name in PILOT_INPUTS:
            fixed[reg] = 0.0
        elif v.name in TRIM_INPUTS:
            trims[v.name] = reg
        elif v.initial is None:
            raise model.error(v.line, f"control-law input {v.name!r} ({v.units}) is fed by "
                                      "nothing: flightdyn maps the S-119 flight-condition "
                                      f"names ({', '.join(STANDARD_INPUTS)}), the commands "
                                      f"({', '.join(v for v, _ in COMMANDS.values())}), "
                                      "the SAS/autopilot switches, the navigator selector, "
                                      "pilot and trim inputs")
    return entries, fixed, trims


def _trim_command(name: str, ch) -> float:
    """A command's value that holds the state ``ch`` (law channels)."""
    if name == "keas_command":
        return float(ch[rf.LC_VEQ])
    if name == "altitude_command":
        return float(ch[rf.LC_H])
    if name == "course_command":
        return float(math.atan2(ch[rf.LC_VE], ch[rf.LC_VN]))
    return 0.0


def _solve_trims(path, packed, init, trims, controls, outputs_of):
    """Set the law's trim inputs so that its outputs at the trimmed start, with the
    augmentation and autopilot as configured, are the trimmed ``controls``: the start is
    an equilibrium of the closed loop, whatever design trim the file's gains assume.  The
    mixer is affine in the trim inputs away from its limits: Newton steps on a small
    finite-difference Jacobian, then checked.  Far from the file's design point (a trim in
    wind, at another airspeed) the law's own limiters may hold an output at zero trim
    inputs, where the Jacobian sees no slope: the steps then start from the point of a
    coarse grid of trim inputs where the trims move the most outputs."""
    if not trims:
        return packed
    index = [init + r for r in trims.values()]

    def law_out(z):
        prog = packed.copy()
        prog[index] = z
        return outputs_of(prog)

    h = 1e-3

    def jacobian(z):
        y = law_out(z)
        return np.column_stack([law_out(z + h * e) - y for e in np.eye(len(index))]) / h

    def moved(J):
        return np.flatnonzero(np.any(J != 0.0, axis=1))

    z = np.zeros(len(index))
    J = jacobian(z)
    grid = itertools.product(np.linspace(-1.0, 1.0, 9), repeat=len(index))
    for point in grid:
        if len(moved(J)) == len(index):
            break
        Jp = jacobian(np.array(point))
        if len(moved(Jp)) > len(moved(J)):
            z, J = np.array(point), Jp
    rows = moved(J)                                     # the controls the trims move
    target = np.asarray(controls, float)[rows]
    for _ in range(6):
        z = z + np.linalg.lstsq(J[rows], target - law_out(z)[rows], rcond=None)[0]
        J = jacobian(z)
    miss = np.max(np.abs(law_out(z)[rows] - target), initial=0.0)
    if not miss <= 1e-9 * max(1.0, float(np.max(np.abs(target)))):
        raise InputError(f"the control law's trim inputs ({', '.join(trims)}) cannot "
                         "reproduce the trimmed controls "
                         f"({', '.join(CONTROL_NAMES[r] for r in rows)}; largest miss "
                         f"{miss:.3g})", file=str(path))
    out = packed.copy()
    out[index] = z
    return out
