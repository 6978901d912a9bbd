"""The ``flightdyn`` command: argument parsing and printing over the Python API.

Nothing here computes flight dynamics; every command is a few calls into the library.
User errors print one line ``flightdyn: error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from . import __version__
from .errors import FlightdynError, InputError
from .units import parse_quantity

EXIT_USER_ERROR = 2


# -- argument helpers ------------------------------------------------------------------
def _quantity(dimension, flag):
    def parse(text):
        try:
            return parse_quantity(text, dimension, what=flag)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = dimension
    return parse


def _add_aircraft(p):
    p.add_argument("aircraft", metavar="FILE",
                   help="aircraft TOML file, or the name of a bundled aircraft (navion, b747)")


def _add_trim_flags(p, required=True):
    g = p.add_argument_group("trim condition")
    g.add_argument("--speed", type=_quantity("speed", "--speed"), required=required,
                   help="true airspeed, e.g. 176ft/s, 100kt, 53.6 (m/s)")
    g.add_argument("--altitude", type=_quantity("length", "--altitude"), default=0.0,
                   help="altitude, e.g. 3000ft (default 0)")
    turn = g.add_mutually_exclusive_group()
    turn.add_argument("--bank", type=_quantity("angle", "--bank"), help="coordinated turn bank angle")
    turn.add_argument("--turn-rate", type=_quantity("rate", "--turn-rate"),
                      help="coordinated turn rate, e.g. 3deg/s")
    g.add_argument("--gamma", type=_quantity("angle", "--gamma"),
                   help="flight-path angle (climb > 0), e.g. 3deg")
    g.add_argument("--heading", type=_quantity("angle", "--heading"), default=0.0)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        print(f"flightdyn: error: {message}", file=sys.stderr)
        sys.exit(EXIT_USER_ERROR)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="flightdyn", description="Aircraft flight dynamics: trim, simulate, "
                                                "validate aircraft files.")
    ap.add_argument("--version", action="version", version=f"flightdyn {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("validate", help="check an aircraft file")
    _add_aircraft(p)

    p = sub.add_parser("trim", help="trim the aircraft")
    _add_aircraft(p)
    _add_trim_flags(p)
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/cli.md)")

    p = sub.add_parser("simulate", help="nonlinear simulation from a trim or an initial state")
    _add_aircraft(p)
    _add_trim_flags(p, required=False)
    p.add_argument("--initial", default="", metavar="K=V,...",
                   help="set start-state values, e.g. p=10deg/s,theta=5deg; without --speed "
                        "this is the full initial state (give vt, h, ...)")
    p.add_argument("--controls", default="", metavar="K=V,...",
                   help="start controls when not trimming, e.g. de=-2deg,dT=0.5")
    p.add_argument("--input", action="append", default=[], metavar="SIGNAL",
                   help='e.g. "doublet:de:amp=2deg,start=1,width=1" (repeatable); kinds: '
                        "step, pulse, doublet, 3211, sweep, csv:file=PATH")
    p.add_argument("--duration", type=_quantity("time", "--duration"), default=10.0)
    p.add_argument("--dt", type=_quantity("time", "--dt"), default=0.01)
    p.add_argument("--adaptive", action="store_true",
                   help="error-controlled integrator (DOP853) instead of fixed-step RK4")
    p.add_argument("--save-every", type=int, default=1, metavar="N", help="keep every N-th step")
    p.add_argument("-o", "--output", default="out/simulate", metavar="DIR")
    p.add_argument("--plot", action="store_true", help="also write a PNG time-history plot")

    p = sub.add_parser("demo", help="trim and simulate the bundled Navion")
    p.add_argument("-o", "--output", default="out/demo", metavar="DIR")
    return ap


# -- commands --------------------------------------------------------------------------
def _load(path):
    from .aircraft import load_aircraft
    from .bundled import resolve_aircraft
    return load_aircraft(resolve_aircraft(path))


def _condition(args):
    from .trim import Condition
    return Condition(speed=args.speed, altitude=args.altitude, gamma=args.gamma,
                     bank=args.bank, turn_rate=args.turn_rate, heading=args.heading)


def _announce_compile():
    from .dynamics import kernels_cached
    if not kernels_cached():
        print("compiling flight kernels, first run only (cached afterwards) ...", file=sys.stderr,
              flush=True)


def cmd_validate(args):
    ac = _load(args.aircraft)
    m, g = ac.mass, ac.geometry
    print(f"{ac.path}: ok: {ac.name}, "
          f"m = {m.mass:.6g} kg, S = {g.s:.6g} m^2, b = {g.b:.6g} m, cbar = {g.cbar:.6g} m, "
          f"aero: {ac.aero.describe()}")


def cmd_trim(args):
    from .trim import trim
    ac = _load(args.aircraft)
    _announce_compile()
    tp = trim(ac, _condition(args))
    if args.json:
        print(json.dumps(tp.as_dict(), indent=2))
        return
    d = tp.details
    deg = math.degrees
    print(f"{ac.name} trimmed ({tp.condition.kind}): Vt = {tp.vt:.6g} m/s, "
          f"h = {tp.condition.altitude:.6g} m")
    print(f"  alpha {deg(d['alpha']):10.5f} deg   beta {deg(d['beta']):10.5f} deg   "
          f"theta {deg(d['theta']):10.5f} deg   phi {deg(d['phi']):10.5f} deg")
    print(f"  da    {deg(tp.controls[0]):10.5f} deg   de   {deg(tp.controls[1]):10.5f} deg   "
          f"dr    {deg(tp.controls[2]):10.5f} deg   dT  {tp.controls[3]:10.5f}")
    print(f"  gamma {deg(d['gamma']):10.5f} deg   turn rate {deg(d['turn_rate']):.5f} deg/s   "
          f"load factor {d['load_factor']:.5f}   thrust {d['thrust']:.6g} N")
    print(f"  largest residual acceleration {max(abs(tp.residual)):.2e}")


def _keyvals(text, flag, names, dims):
    out = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or key not in names:
            from .errors import closest
            raise InputError(f"{flag}: unknown or malformed entry '{item}'{closest(key, names)}; "
                             f"names are {', '.join(names)}")
        out[key] = parse_quantity(value, dims[key], what=f"{key} in {flag}")
    return out


def _start(args, ac):
    import numpy as np
    from .dynamics.state import CONTROL_NAMES, STATE_NAMES, state_from_air_data
    from .simulate import InitialState
    from .trim import trim
    dims = {"u": "speed", "v": "speed", "w": "speed", "p": "rate", "q": "rate", "r": "rate",
            "phi": "angle", "theta": "angle", "psi": "angle", "x_e": "length", "y_e": "length",
            "h": "length", "vt": "speed", "alpha": "angle", "beta": "angle"}
    init = _keyvals(args.initial, "--initial", tuple(dims), dims)
    if args.speed is not None:
        tp = trim(ac, _condition(args))
        if not init:
            return tp
        x, c = tp.state.copy(), tp.controls.copy()
    else:
        if "vt" not in init and "u" not in init:
            raise InputError("simulate needs --speed (start from trim) or --initial with vt=... "
                             "(a full initial state)")
        x = np.zeros(12)
        x[11] = args.altitude
        c = np.zeros(4)
    air = {k: init.pop(k) for k in ("vt", "alpha", "beta") if k in init}
    if air:
        vt = air.get("vt", float(np.linalg.norm(x[:3])))
        alpha = air.get("alpha", math.atan2(x[2], x[0]) if vt else 0.0)
        beta = air.get("beta", math.asin(x[1] / vt) if np.linalg.norm(x[:3]) else 0.0)
        x[:3] = state_from_air_data(vt, alpha, beta)[:3]
    for k, v in init.items():
        x[STATE_NAMES.index(k)] = v
    cdims = {"da": "angle", "de": "angle", "dr": "angle", "dT": ""}
    for k, v in _keyvals(args.controls, "--controls", CONTROL_NAMES, cdims).items():
        c[CONTROL_NAMES.index(k)] = v
    return InitialState(x, c)


def _progress_bar():
    if not sys.stderr.isatty():
        return None

    def show(frac):
        n = int(40 * frac)
        print(f"\r  [{'#' * n}{'.' * (40 - n)}] {100 * frac:5.1f} %", end="", file=sys.stderr,
              flush=True)
        if frac >= 1.0:
            print(file=sys.stderr)
    return show


def cmd_simulate(args):
    from .io.plots import plot_time_history
    from .io.timehistory import write_time_history
    from .signals import parse_signal
    from .simulate import RK4, Adaptive, simulate
    ac = _load(args.aircraft)
    inputs = [parse_signal(s) for s in args.input]
    integrator = Adaptive(output_dt=args.dt) if args.adaptive else RK4(dt=args.dt)
    _announce_compile()
    start = _start(args, ac)
    n_steps = args.duration / args.dt
    res = simulate(ac, start, inputs, args.duration, integrator=integrator,
                   save_every=args.save_every,
                   progress=_progress_bar() if n_steps > 20000 else None)
    out = Path(args.output)
    stem = ac.name.lower().replace(" ", "_")
    csv_path, meta_path = write_time_history(res, out / f"{stem}.csv")
    written = [csv_path, meta_path]
    if args.plot:
        written.append(plot_time_history(res, out / f"{stem}.png"))
    if res.message:
        print(f"flightdyn: warning: {res.message}", file=sys.stderr)
    print(f"simulated {ac.name} for {res.time[-1]:.6g} s ({len(res.time)} samples); wrote:")
    for p in written:
        print(f"  {p}")


def cmd_demo(args):
    from .aircraft import load_aircraft
    from .bundled import bundled_aircraft
    from .io.files import write_json
    from .io.plots import plot_time_history
    from .io.timehistory import write_time_history
    from .signals import parse_signal
    from .simulate import RK4, simulate
    from .trim import Condition, trim
    from .units import FT
    ac = load_aircraft(bundled_aircraft()["navion"])
    _announce_compile()
    out = Path(args.output)
    tp = trim(ac, Condition(speed=176 * FT, altitude=0.0))
    written = [write_json(out / "trim.json", tp.as_dict())]
    inputs = [parse_signal("doublet:de:amp=2deg,start=1,width=1"),
              parse_signal("doublet:da:amp=5deg,start=10,width=1")]
    res = simulate(ac, tp, inputs, 30.0, integrator=RK4(dt=0.01))
    written += list(write_time_history(res, out / "navion_doublets.csv"))
    written.append(plot_time_history(res, out / "navion_doublets.png",
                                     title="Navion, 176 ft/s, sea level: elevator and aileron doublets"))
    print(f"Navion trimmed at 176 ft/s, sea level: alpha = {math.degrees(tp.alpha):.4f} deg, "
          f"de = {math.degrees(tp.controls[1]):.4f} deg, dT = {tp.controls[3]:.4f}")
    print(f"simulated 30 s of elevator and aileron doublets; results in {out}/:")
    for p in written:
        print(f"  {p}")


COMMANDS = {"validate": cmd_validate, "trim": cmd_trim, "simulate": cmd_simulate,
            "demo": cmd_demo}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        COMMANDS[args.command](args)
    except FlightdynError as exc:
        print(f"flightdyn: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("flightdyn: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
