"""Scenario files: one TOML holding what a run needs (format: docs/scenarios.md).

    [scenario]    name, description, source, units ("SI" or "US"), aircraft (path or name)
    [earth]       model = "flat" | "sphere" | "wgs84", rotating, gravity, constants
    [atmosphere]  model = "us1976" (alias "isa") | "frozen" (flat Earth only)
    [initial]     position (latitude, longitude, altitude; or x_e, y_e, altitude), velocity
                  (v_north, v_east, v_down; or u, v, w), attitude (phi, theta, psi), rates
                  (p, q, r with rates = "inertial" | "earth" | "ned"), controls
    [trim]        a trim request: free variables and, on a flat Earth, the trim condition
    [[input]]     signal = "<flightdyn signal string>" (added to the controls)
    [disturbances] the air (the disturbance file's tables, embedded), or
                  [scenario] disturbances = FILE
    [fcs]         a DAVE-ML control law in the loop (round Earth): law (file), sas,
                  autopilot, its commands, lateral_deviation, circle_pole (the circling
                  navigator's selector); [[fcs.command]] signals
    [run]         duration, dt, save_every
    [output]      channels (a subset to write)

``load_scenario(path)`` reads and checks the file (errors name file, line and key);
``run(scenario)`` flies it and returns a :class:`~flightdyn.simulate.TimeHistory`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .aircraft.loader import read_toml
from .aircraft.schema import Section, key_lines
from .earth.model import EARTH_MODELS, GRAVITY_MODELS, EarthModel
from .errors import InputError, closest

TABLES = ("scenario", "earth", "atmosphere", "initial", "trim", "input", "run", "output",
          "disturbances", "fcs")
FCS_KEYS = ("law", "sas", "autopilot", "keas_command", "altitude_command", "course_command",
            "lateral_deviation", "command", "circle_pole", "sample_rate")
POSITION_GEODETIC = ("latitude", "longitude")
POSITION_FLAT = ("x_e", "y_e")
VELOCITY_NED = ("v_north", "v_east", "v_down")
VELOCITY_BODY = ("u", "v", "w")
ATTITUDE = ("phi", "theta", "psi")
RATES = ("p", "q", "r")
CONTROLS = ("da", "de", "dr", "dT")
TRIM_FREE = ("theta", "dT", "de", "da", "dr", "phi")


@dataclass(frozen=True)
class TrimRequest:
    """Trim the start: vary ``free`` to zero the six accelerations (relative to the local
    frame on a round Earth); on a flat Earth ``condition`` is a :class:`flightdyn.Condition`."""

    free: tuple[str, ...] = ("theta", "dT", "de")
    condition: object | None = None


@dataclass(frozen=True)
class LawRequest:
    """``[fcs]``: a DAVE-ML control law, bound to the aircraft once the start is trimmed
    (:func:`flightdyn.fcs.daveml_law.build_law`); commands in SI or "trim"."""

    law: Path
    sas: bool = True
    autopilot: bool = True
    commands: dict = field(default_factory=dict)
    lateral_deviation: str = "none"
    signals: tuple = ()
    circle_pole: int | None = None
    sample_rate: float = 0.0           # Hz; 0: the law runs at every RK4 stage


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    aircraft: object
    earth: EarthModel
    start: object                      # GeodeticStart (round) or InitialState (flat)
    duration: float
    dt: float = 0.01
    save_every: int = 1
    inputs: tuple = ()
    trim: TrimRequest | None = None
    atmosphere: str = "isa"
    channels: tuple[str, ...] = ()
    description: str = ""
    source: str = ""
    extras: dict = field(default_factory=dict)
    fcs: LawRequest | None = None
    disturbances: object | None = None          # flightdyn.disturbances.Disturbances

    def with_changes(self, **kw) -> "Scenario":
        return replace(self, **kw)


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file; raises InputError naming file, line and key."""
    from .aircraft import load_aircraft
    from .bundled import resolve_aircraft
    path = Path(path)
    data, text = read_toml(path, what="scenario file")
    lines = key_lines(text)
    def table_error(key, reason):
        return InputError(reason, file=str(path), key=key, line=lines.get(key))

    for key in data:
        if key == "wind":
            raise table_error(key, "the wind is a table of [disturbances] (the disturbance "
                                   "file's [wind], [shear], ... embedded: docs/scenarios.md)")
        if key not in TABLES:
            raise table_error(key, f"unknown table [{key}]{closest(key, TABLES)}")
    head = _table(data, "scenario", path, lines, required=True)
    head.check_unknown(("name", "description", "source", "units", "aircraft", "notes",
                        "disturbances"))
    units = head.string("units", default="SI", choices=("SI", "US"))
    name = head.string("name", default=path.stem)
    ac_ref = head.string("aircraft", required=True)
    ac_path = resolve_aircraft(ac_ref)
    if not Path(ac_ref).is_absolute() and (path.parent / ac_ref).exists():
        ac_path = path.parent / ac_ref
    if not Path(ac_path).exists():
        raise head.error("aircraft", f"no aircraft file or bundled aircraft '{ac_ref}'")
    aircraft = load_aircraft(ac_path)
    sec = {k: _table(data, k, path, lines, units=units) for k in TABLES[1:]
           if k not in ("input", "fcs", "disturbances")}
    from .disturbances import embedded_or_file
    air = embedded_or_file(data, head, text)    # [scenario] disturbances, or embedded
    earth = _earth(sec["earth"])
    atmosphere = _atmosphere(sec["atmosphere"], earth)
    run_sec = sec["run"] or Section({}, "run", file=str(path), lines=lines)
    run_sec.check_unknown(("duration", "dt", "save_every"))
    duration = run_sec.number("duration", required=True, dimension="time", positive=True)
    dt = run_sec.number("dt", default=0.01, dimension="time", positive=True)
    save_every = _positive_int(run_sec, "save_every", 1)
    n = round(duration / dt)
    if abs(n * dt - duration) > 1e-9 * max(1.0, duration):
        raise run_sec.error("dt", f"duration {duration} s is not a whole number of steps of "
                                  f"dt = {dt} s")
    start = _initial(sec["initial"], earth, aircraft, path, lines)
    trim = _trim(sec["trim"], earth)
    inputs = _inputs(data.get("input", []), path, lines)
    fcs = None
    if "fcs" in data:
        fcs = _fcs(_table(data, "fcs", path, lines, units=units), earth, path, dt)
    channels = ()
    if sec["output"] is not None:
        sec["output"].check_unknown(("channels",))
        channels = tuple(_string_list(sec["output"], "channels"))
    return Scenario(name=name, path=path, aircraft=aircraft, earth=earth, start=start,
                    duration=duration, dt=dt, save_every=save_every, inputs=inputs, trim=trim,
                    atmosphere=atmosphere, channels=channels, fcs=fcs, disturbances=air,
                    description=head.string("description", default=""),
                    source=head.string("source", default=""))


def run(scenario: Scenario | str | Path):
    """Fly a scenario (trimming first if it asks); returns the TimeHistory."""
    from .simulate import RK4, simulate
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    start = scenario.start
    if scenario.trim is not None:
        start = trim_start(scenario)
    law = None
    if scenario.fcs is not None:
        law = bind_law(scenario, start)
    res = simulate(scenario.aircraft, start, list(scenario.inputs), scenario.duration,
                   integrator=RK4(dt=scenario.dt), save_every=scenario.save_every,
                   atmosphere=scenario.atmosphere,
                   earth=scenario.earth if scenario.earth.round else None,
                   gravity=None if scenario.earth.round else scenario.earth.g0, fcs=law,
                   disturbances=scenario.disturbances)
    res.metadata["scenario"] = {"name": scenario.name, "file": str(scenario.path),
                                "description": scenario.description,
                                "source": scenario.source}
    if scenario.channels:
        unknown = [c for c in scenario.channels if c not in res.names]
        if unknown:
            raise InputError(f"unknown output channel '{unknown[0]}'"
                             f"{closest(unknown[0], res.names)}; channels are "
                             f"{', '.join(res.names)}", file=str(scenario.path),
                             key="output.channels")
        idx = [res.names.index(c) for c in scenario.channels]
        res.data = res.data[:, idx]
        res.names = tuple(res.names[i] for i in idx)
        res.units = tuple(res.units[i] for i in idx)
    return res


def bind_law(scenario: Scenario, start):
    """The scenario's control law bound to its aircraft at ``start`` (trimmed)."""
    from .fcs.daveml_law import build_law
    from .simulate_round import air_parameters, initial_state
    req = scenario.fcs
    air = scenario.disturbances
    P, _ = air_parameters(scenario.aircraft, start, scenario.earth,
                          None if air is None else air.steady())
    return build_law(req.law, scenario.aircraft, np.asarray(start.controls, float),
                     initial_state(start, scenario.earth), scenario.earth.pack(),
                     sas=req.sas, autopilot=req.autopilot, commands=req.commands,
                     lateral_deviation=req.lateral_deviation, signals=req.signals, P=P,
                     circle_pole=req.circle_pole, sample_rate=req.sample_rate)


def trim_start(scenario: Scenario):
    """The scenario's start with its free variables trimmed."""
    if scenario.earth.round:
        from .trim_round import trim_round
        return trim_round(scenario.aircraft, scenario.start, scenario.earth,
                          free=scenario.trim.free, disturbances=scenario.disturbances)
    from .trim import trim
    return trim(scenario.aircraft, scenario.trim.condition, gravity=scenario.earth.g0,
                disturbances=scenario.disturbances)


# -- tables ------------------------------------------------------------------------------
def _table(data, key, path, lines, required=False, units="SI"):
    if key not in data:
        if required:
            raise InputError(f"missing required table [{key}]", file=str(path))
        return None
    return Section(data[key], key, file=str(path), lines=lines, units=units)


def _positive_int(s: Section, key: str, default: int) -> int:
    if not s.has(key):
        return default
    value = s.data[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise s.error(key, f"'{key}' must be a positive integer, got {value!r}")
    s.used.add(key)
    return value


def _string_list(s: Section, key: str) -> list[str]:
    value = s.data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise s.error(key, f"'{key}' must be a list of strings, got {value!r}")
    return value


def _earth(s: Section | None) -> EarthModel:
    if s is None:
        return EarthModel.flat()
    s.check_unknown(("model", "rotating", "gravity", "radius", "a", "f", "omega", "mu", "j2",
                     "g0"))
    model = s.string("model", default="flat", choices=EARTH_MODELS)
    if model == "flat":
        for key in ("rotating", "radius", "a", "f", "omega", "mu", "j2"):
            if s.has(key):
                raise s.error(key, f"'{key}' does not apply to the flat Earth (model = "
                                   "\"flat\" is non-rotating with constant gravity)")
        gravity = s.string("gravity", default="constant", choices=("constant",))
        return EarthModel.flat(g0=s.number("g0", default=EarthModel().g0,
                                           dimension="acceleration", positive=True))
    rotating = s.data.get("rotating", True)
    if not isinstance(rotating, bool):
        raise s.error("rotating", f"'rotating' must be true or false, got {rotating!r}")
    s.used.add("rotating")
    gravity = s.string("gravity", default="j2" if model == "wgs84" else "point_mass",
                       choices=GRAVITY_MODELS)
    kw = {}
    if model == "sphere":
        if s.has("a") or s.has("f"):
            raise s.error("a" if s.has("a") else "f", "a sphere takes 'radius', not 'a'/'f'")
        if s.has("radius"):
            kw["a"] = s.number("radius", dimension="length", positive=True)
    else:
        if s.has("radius"):
            raise s.error("radius", "the ellipsoid takes 'a' and 'f', not 'radius'")
        if s.has("a"):
            kw["a"] = s.number("a", dimension="length", positive=True)
        if s.has("f"):
            kw["f"] = s.number("f", nonnegative=True)
            if not kw["f"] < 1.0:
                raise s.error("f", f"flattening must be below 1, got {kw['f']!r}")
    if s.has("omega"):
        kw["omega"] = s.number("omega", dimension="rate")
    if s.has("mu"):
        kw["mu"] = s.number("mu", dimension="gravitational_parameter", positive=True)
    if s.has("j2"):
        kw["j2"] = s.number("j2")
    if s.has("g0"):
        kw["g0"] = s.number("g0", dimension="acceleration", positive=True)
    return EarthModel(model=model, rotating=rotating, gravity=gravity, **kw)


def _atmosphere(s: Section | None, earth: EarthModel) -> str:
    if s is None:
        return "isa"
    s.check_unknown(("model",))
    model = s.string("model", default="us1976", choices=("us1976", "isa", "frozen"))
    if model == "frozen" and earth.round:
        raise s.error("model", "a frozen atmosphere is available on the flat Earth only")
    return "frozen" if model == "frozen" else "isa"


def _initial(s: Section | None, earth: EarthModel, aircraft, path, lines):
    from .dynamics.state import N_CONTROL
    if s is None:
        raise InputError("missing required table [initial]", file=str(path))
    position = POSITION_GEODETIC if earth.round else POSITION_FLAT
    s.check_unknown(position + ("altitude",) + VELOCITY_NED + VELOCITY_BODY + ATTITUDE + RATES
                    + ("rates",) + CONTROLS)
    for key in (POSITION_FLAT if earth.round else POSITION_GEODETIC):
        if s.has(key):
            raise s.error(key, f"'{key}' does not apply to earth model '{earth.model}'")
    num = {k: s.number(k, default=0.0, dimension="angle") for k in position + ATTITUDE
           if earth.round or k in ATTITUDE}
    if earth.round:
        for k, lim in (("latitude", 90.0), ("longitude", 180.0)):
            if abs(num[k]) > math.radians(lim) * (1 + 1e-12):
                raise s.error(k, f"'{k}' must lie within +-{lim:g} deg")
    h = s.number("altitude", default=0.0, dimension="length")
    ned = [s.has(k) for k in VELOCITY_NED]
    body = [s.has(k) for k in VELOCITY_BODY]
    if any(ned) and any(body):
        raise s.error(VELOCITY_BODY[body.index(True)],
                      "give the velocity either in NED axes (v_north, v_east, v_down) or in "
                      "body axes (u, v, w), not both")
    euler = tuple(num[k] for k in ATTITUDE)
    if any(body):
        from .earth.geodesy import dcm_from_euler
        v_b = np.array([s.number(k, default=0.0, dimension="speed") for k in VELOCITY_BODY])
        v_ned = dcm_from_euler(*euler).T @ v_b
    else:
        v_ned = np.array([s.number(k, default=0.0, dimension="speed") for k in VELOCITY_NED])
        from .earth.geodesy import dcm_from_euler
        v_b = dcm_from_euler(*euler) @ v_ned
    rates = tuple(s.number(k, default=0.0, dimension="rate") for k in RATES)
    controls = np.zeros(N_CONTROL)
    for i, k in enumerate(CONTROLS):
        controls[i] = s.number(k, default=0.0, dimension="angle" if i < 3 else "")
    if earth.round:
        from .simulate_round import RATE_FRAMES, GeodeticStart
        frame = s.string("rates", default="inertial", choices=RATE_FRAMES)
        return GeodeticStart(lat=num["latitude"], lon=num["longitude"], h=h,
                             v_ned=tuple(v_ned), euler=euler, rates=rates, rates_frame=frame,
                             controls=controls)
    from .simulate import InitialState
    s.string("rates", default="earth", choices=("earth",))
    x = np.array([*v_b, *rates, *euler, s.number("x_e", default=0.0, dimension="length"),
                  s.number("y_e", default=0.0, dimension="length"), h])
    return InitialState(state=x, controls=controls)


def _trim(s: Section | None, earth: EarthModel) -> TrimRequest | None:
    if s is None:
        return None
    if earth.round:
        s.check_unknown(("free",))
        free = tuple(_string_list(s, "free")) if s.has("free") else TrimRequest().free
        for name in free:
            if name not in TRIM_FREE:
                raise s.error("free", f"unknown trim variable '{name}'"
                                      f"{closest(name, TRIM_FREE)}; free variables are "
                                      f"{', '.join(TRIM_FREE)}")
        return TrimRequest(free=free)
    from .trim import Condition
    s.check_unknown(("speed", "altitude", "gamma", "bank", "turn_rate", "heading"))
    cond = Condition(speed=s.number("speed", required=True, dimension="speed", positive=True),
                     altitude=s.number("altitude", default=0.0, dimension="length"),
                     gamma=s.number("gamma", dimension="angle"),
                     bank=s.number("bank", dimension="angle"),
                     turn_rate=s.number("turn_rate", dimension="rate"),
                     heading=s.number("heading", default=0.0, dimension="angle"))
    return TrimRequest(free=(), condition=cond)


def _inputs(items, path, lines) -> tuple:
    from .signals import parse_signal
    if not isinstance(items, list):
        raise InputError("[[input]] must be an array of tables", file=str(path),
                         line=lines.get("input"))
    out = []
    for i, item in enumerate(items):
        s = Section(item, "input", file=str(path), lines=lines)
        s.check_unknown(("signal",))
        text = s.string("signal", required=True)
        try:
            out.append(parse_signal(text))
        except InputError as exc:
            raise s.error("signal", f"input {i + 1}: {exc.reason}") from None
    return tuple(out)


def _fcs(s: Section, earth: EarthModel, path: Path, dt: float) -> LawRequest:
    from .fcs.daveml_law import COMMANDS, LATERAL_MODES, whole_steps
    from .fcs.loader import frequency
    from .signals import parse_signal
    s.check_unknown(FCS_KEYS)
    if not earth.round:
        raise s.error(None, "a DAVE-ML control law ([fcs] law) flies over a round Earth "
                            "([earth] model = \"sphere\" or \"wgs84\"); flat-Earth flight "
                            "control systems are FCS files (docs/fcs.md)")
    circle_pole = s.data.get("circle_pole")
    if circle_pole is not None:
        if isinstance(circle_pole, bool) or circle_pole not in (0, 1):
            raise s.error("circle_pole", "'circle_pole' must be 1 (circle the North Pole) or "
                                         f"0 (the Equator at the date line), got "
                                         f"{circle_pole!r}")
        s.used.add("circle_pole")
    name = s.string("law", required=True)
    law = path.parent / name
    if not law.is_file():
        from .bundled import bundled_law
        law = bundled_law(name) or law
    if not law.is_file():
        raise s.error("law", f"control-law file not found: {law}")
    switches = {}
    for key in ("sas", "autopilot"):
        value = s.data.get(key, True)
        if not isinstance(value, bool):
            raise s.error(key, f"'{key}' must be true or false, got {value!r}")
        s.used.add(key)
        switches[key] = value
    commands = {}
    for key, (_, dim) in COMMANDS.items():
        if key == "lateral_deviation" or not s.has(key):
            continue
        commands[key] = "trim" if s.data[key] == "trim" else s.number(key, dimension=dim)
    lateral = s.string("lateral_deviation", default="none", choices=LATERAL_MODES)
    items = s.data.get("command", [])
    if not isinstance(items, list):
        raise s.error("command", "[[fcs.command]] must be an array of tables")
    dims = {k: d for k, (_, d) in COMMANDS.items()}
    signals = []
    for i, item in enumerate(items):
        sub = Section(item, "fcs.command", file=s.file, lines=s.lines)
        sub.check_unknown(("signal",))
        text = sub.string("signal", required=True)
        try:
            signal = parse_signal(text, dims)
        except InputError as exc:
            raise sub.error("signal", f"command {i + 1}: {exc.reason}") from None
        bad = [c for c in signal.channels() if c not in COMMANDS]
        if bad:
            raise sub.error("signal", f"command {i + 1}: '{bad[0]}' is a control surface; "
                                      "with a control law the signals drive its commands "
                                      f"({', '.join(COMMANDS)})")
        signals.append(signal)
    rate = frequency(s, "sample_rate")
    if rate > 0.0 and not whole_steps(1.0 / rate, dt):
        raise s.error("sample_rate", f"the law's sample period 1/sample_rate = {1.0 / rate:g} s "
                                     f"must be a whole number of steps of dt = {dt:g} s ([run]), "
                                     f"e.g. sample_rate = \"{1.0 / dt:g}Hz\"; leave it out to "
                                     "run the law at every RK4 stage")
    return LawRequest(law=law, sas=switches["sas"], autopilot=switches["autopilot"],
                      commands=commands, lateral_deviation=lateral, signals=tuple(signals),
                      circle_pole=circle_pole, sample_rate=rate)
