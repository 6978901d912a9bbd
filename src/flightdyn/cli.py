"""The ``flightdyn`` command: argument parsing and printing over the Python API.

Nothing here computes flight dynamics; every command is a few calls into the library.
User errors print one line ``flightdyn: error: ...`` and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from contextlib import ExitStack
from pathlib import Path

from . import __version__, cli_aircraft, cli_fcs
from .engine import ENGINES, POINT_EVALUATIONS
from .errors import FlightdynError, InputError, plain
from .cli_air import (add_disturbances_flag, add_rms_parser, cmd_rms, demo_gust,
                      disturbances_of)
from .units import parse_quantity

EXIT_USER_ERROR = 2


# -- argument helpers ------------------------------------------------------------------
def _quantity(dimension, flag, positive=False):
    def parse(text):
        try:
            value = parse_quantity(text, dimension, what=flag)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if positive and not value > 0.0:
            raise argparse.ArgumentTypeError(f"{flag} must be > 0, got '{text}'")
        return value
    parse.__name__ = dimension
    return parse


def _add_aircraft(p):
    from .bundled import bundled_aircraft
    p.add_argument("aircraft", metavar="FILE",
                   help="aircraft TOML file, or the name of a bundled aircraft ("
                        f"{', '.join(bundled_aircraft())}: flightdyn aircraft lists them)")


def _add_trim_flags(p, required=True):
    g = p.add_argument_group("trim condition")
    g.add_argument("--speed", type=_quantity("speed", "--speed"), required=required,
                   help="true airspeed, e.g. 176ft/s, 100kt, 53.6 (m/s); default: the "
                        "file's [aircraft.condition]")
    g.add_argument("--altitude", type=_quantity("length", "--altitude"), default=None,
                   help="altitude, e.g. 3000ft (default: the [aircraft.condition] altitude "
                        "without --speed, else 0)")
    turn = g.add_mutually_exclusive_group()
    turn.add_argument("--bank", type=_quantity("angle", "--bank"), help="coordinated turn bank angle")
    turn.add_argument("--turn-rate", type=_quantity("rate", "--turn-rate"),
                      help="coordinated turn rate, e.g. 3deg/s")
    g.add_argument("--gamma", type=_quantity("angle", "--gamma"),
                   help="flight-path angle (climb > 0), e.g. 3deg")
    g.add_argument("--heading", type=_quantity("angle", "--heading"), default=0.0)
    _add_engine_flag(p)


def _add_engine_flag(p):
    p.add_argument("--engine", choices=ENGINES, default=None,
                   help="run the flight kernels compiled, interpreted (python), or whichever "
                        "is faster for this job (auto, the default; FLIGHTDYN_ENGINE sets "
                        "another): docs/cli.md, \"Compiled or interpreted\"")


class _Parser(argparse.ArgumentParser):
    """Exits 2 with one line on a usage error; takes '-59deg', '-1km', '-3' as values (a
    dash and a digit never start an option name)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")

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
    _add_trim_flags(p, required=False)
    add_disturbances_flag(p)
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/cli.md)")

    p = sub.add_parser("simulate", help="nonlinear simulation from a trim or an initial state")
    _add_aircraft(p)
    _add_trim_flags(p, required=False)
    add_disturbances_flag(p)
    p.add_argument("--initial", default="", metavar="K=V,...",
                   help="set start-state values, e.g. p=10deg/s,theta=5deg; without --speed "
                        "this is the full initial state (give vt, h, ...)")
    p.add_argument("--controls", default="", metavar="K=V,...",
                   help="start controls when not trimming, e.g. de=-2deg,dT=0.5")
    p.add_argument("--input", action="append", default=[], metavar="SIGNAL",
                   help='e.g. "doublet:de:amp=2deg,start=1,width=1" (repeatable); kinds: '
                        "step, pulse, doublet, 3211, sweep, csv:file=PATH")
    p.add_argument("--duration", type=_quantity("time", "--duration", positive=True),
                   default=10.0)
    p.add_argument("--dt", type=_quantity("time", "--dt", positive=True), default=0.01)
    p.add_argument("--adaptive", action="store_true",
                   help="error-controlled integrator (DOP853) instead of fixed-step RK4")
    p.add_argument("--save-every", type=int, default=1, metavar="N", help="keep every N-th step")
    p.add_argument("-o", "--output", default="out/simulate", metavar="DIR")
    p.add_argument("--plot", action="store_true", help="also write a PNG time-history plot")
    p.add_argument("--plot-channels", metavar="CH[+CH],...",
                   help="panels of the plot: commas separate panels, + joins channels in one "
                        "(default Vt, alpha+alpha_nb+beta, p+q+r, phi+theta+psi, n_z, a_x+a_y, "
                        "h, da+de+dr, dT)")
    p.add_argument("--plot-units", default="deg,m,m/s", metavar="U,...",
                   help="display units of the plot: deg or rad, m or ft, m/s, ft/s or kt "
                        "(default deg,m,m/s)")
    p.add_argument("--noise", default="", metavar="CH=SIGMA,...",
                   help="seeded Gaussian sensor noise on output channels, e.g. "
                        "q=0.2deg/s,a_z=0.05,alpha_nb=0.1deg (standard deviations)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of --noise and of the FCS's sensor noise (default 0)")
    cli_fcs.add_fcs_flag(p)

    p = sub.add_parser("demo", help="trim, analyse and simulate the bundled Navion")
    p.add_argument("-o", "--output", default="out/demo", metavar="DIR")
    _add_engine_flag(p)

    _add_linear_parsers(sub)
    add_rms_parser(sub, _add_aircraft, _add_trim_flags)
    _add_montecarlo_parser(sub)
    _add_avl_parsers(sub)
    from .cli_identify import add_parsers as _add_identify_parsers
    COMMANDS.update(_add_identify_parsers(sub, _quantity))
    cli_aircraft.add_parsers(sub)
    from .cli_scenario import add_parsers as _add_scenario_parsers
    _add_scenario_parsers(sub)
    cli_fcs.add_margins_parser(sub, _add_aircraft, _add_trim_flags)
    return ap


def _add_avl_parsers(sub):
    """avl-derivatives, tabulate (docs/avl.md)."""
    p = sub.add_parser("avl-derivatives", help="AVL's stability and control derivatives "
                                               "(per surface) at a flow condition or a trim",
                       description="AVL's own stability and control derivatives of GEOMETRY at "
                                   "--alpha/--beta/--mach, or (aircraft files) at the trim the "
                                   "trim flags give; stability axes, per rad (docs/avl.md).")
    p.add_argument("geometry", metavar="GEOMETRY",
                   help="an AVL .avl file, an aircraft file with [aero] model = \"avl\", or a "
                        "bundled aircraft name (lightplane)")
    p.add_argument("--alpha", type=_quantity("angle", "--alpha"),
                   help="angle of attack (default 0), e.g. 3deg")
    p.add_argument("--beta", type=_quantity("angle", "--beta"), default=0.0,
                   help="sideslip (default 0), e.g. 2deg")
    p.add_argument("--mach", type=float, help="Mach number for AVL's Prandtl-Glauert "
                   "correction (default: the aircraft file's, or the .avl header's)")
    p.add_argument("--controls", default="", metavar="K=V,...",
                   help="deflections: AVL control names for a .avl file (elevator=-2deg), "
                        "da/de/dr for an aircraft file")
    p.add_argument("--mass", metavar="FILE.mass",
                   help=".avl files: take moments about this AVL mass file's CG")
    _add_trim_flags(p, required=False)
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/avl.md)")

    p = sub.add_parser("tabulate", help="sweep an AVL aircraft into a table aircraft file",
                       description="Sweep the AVL model of FILE over its [aero.sweep] grid "
                                   "(cached) and write TABLE.toml (an aircraft file with "
                                   "[aero] model = \"tables\"), TABLE.csv (its tables) and "
                                   "TABLE_surfaces.csv (per-AVL-control derivatives).")
    _add_aircraft(p)
    p.add_argument("--out", required=True, metavar="TABLE", help="output path stem")


def _add_montecarlo_parser(sub):
    """montecarlo (docs/montecarlo.md)."""
    p = sub.add_parser("montecarlo", help="dispersion campaign over the batch kernel",
                       description="Monte Carlo campaign of FILE with the distributions of a "
                                   "dispersion file (docs/montecarlo.md). Rerunning the same "
                                   "command resumes an interrupted campaign.")
    _add_aircraft(p)
    p.add_argument("--dispersions", required=True, metavar="D.toml",
                   help="dispersion file: run condition, distributions, criteria, outputs")
    p.add_argument("--n", type=int, metavar="N", help="number of runs")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0); results "
                   "depend only on the seed, never on chunking or workers")
    p.add_argument("-o", "--output", default="out/montecarlo", metavar="DIR")
    add_disturbances_flag(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run the chunks on an existing Dask cluster")
    where.add_argument("--workers", type=int, metavar="N",
                       help="run the chunks on a local Dask cluster of N worker processes "
                            "(default: in this process, over all cores)")
    p.add_argument("--chunk-size", type=int, default=1000, metavar="K",
                   help="runs per chunk (default 1000): the unit of work, of progress and of "
                        "resuming")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    cli_fcs.add_campaign_flags(p)


def _add_linear_parsers(sub):
    """linearize, modes, compare (docs/linear-models.md)."""
    trim_or_file = ("without trim flags the file's [linear_model] table is used; with them "
                    "the aircraft is trimmed and linearized")
    p = sub.add_parser("linearize", help="the document's linear models at a trim",
                       description=f"Linear model of FILE; {trim_or_file}.")
    _add_aircraft(p)
    _add_trim_flags(p, required=False)
    add_disturbances_flag(p)
    p.add_argument("--form", default="descriptor",
                   choices=("descriptor", "explicit", "small-angle", "nonlinear-angles",
                            "jacobian"),
                   help="the descriptor of docs/equations.md section 4 (default), its "
                        "explicit form, section 6 small-angle, section 5 without small angles "
                        "(all about straight flight), or jacobian (section 9): the exact "
                        "Jacobian of the nonlinear model about any trim, turns included (12 "
                        "body-axis states)")
    p.add_argument("--route", choices=("analytic", "exact"), default=None,
                   help="derivatives from the closed forms (stability-derivative models) or "
                        "exact linearization of the nonlinear model (default)")
    p.add_argument("--kinematics", choices=("document", "exact"), default="document",
                   help="kinematic rows: the document's unit rows, or exact for any reference")
    p.add_argument("--axes", choices=("stability", "body"), default="stability")
    p.add_argument("--explicit", action="store_true", help="explicit form (E = I, H = 0)")
    p.add_argument("--vane-outputs", action="store_true",
                   help="small-angle form: add alpha, beta (vane) and Vt outputs")
    p.add_argument("--disturbance-inputs", action="store_true",
                   help="add the disturbance inputs u_g, v_g, w_g, p_g, q_g, r_g and the "
                        "gust rates u_g_dot, v_g_dot, w_g_dot (model axes); implied by "
                        "--disturbances")
    p.add_argument("--format", choices=("json", "mat", "csv"), default="json")
    p.add_argument("-o", "--output", metavar="PATH", help="file to write (default: stdout; "
                                                          ".mat needs a file)")
    cli_fcs.add_fcs_flag(p, dt=True)

    p = sub.add_parser("modes", help="short period, phugoid, Dutch roll, roll and spiral modes",
                       description=f"Modes of FILE; {trim_or_file}.")
    _add_aircraft(p)
    _add_trim_flags(p, required=False)
    add_disturbances_flag(p)
    p.add_argument("--route", choices=("analytic", "exact"), default=None)
    p.add_argument("--json", action="store_true", help="machine-readable output")
    cli_fcs.add_fcs_flag(p, dt=True)

    p = sub.add_parser("compare", help="nonlinear vs. the section 5 and section 6 formulations "
                                            "(docs/equations.md): responses")
    _add_aircraft(p)
    _add_trim_flags(p)
    add_disturbances_flag(p)
    p.add_argument("--input", action="append", required=True, metavar="SIGNAL",
                   help='e.g. "doublet:de:amp=2deg,start=1,width=1" (repeatable)')
    p.add_argument("--duration", type=_quantity("time", "--duration", positive=True),
                   default=10.0)
    p.add_argument("--dt", type=_quantity("time", "--dt", positive=True), default=0.01)
    p.add_argument("--atmosphere", choices=("isa", "frozen"), default="isa",
                   help="nonlinear run: ISA (default) or frozen at the trim altitude (the "
                        "linear models hold no density gradient)")
    p.add_argument("-o", "--output", default="out/compare", metavar="DIR")


# -- commands --------------------------------------------------------------------------
def _load(path):
    from .aircraft import load_aircraft
    from .bundled import resolve_aircraft
    return load_aircraft(resolve_aircraft(path))


def _condition(args, ac=None):
    """The trim flags; without --speed, the aircraft file's [aircraft.condition]."""
    from .trim import Condition
    speed, altitude = args.speed, args.altitude
    if speed is None:
        data = getattr(ac, "condition", None)
        if data is None:
            raise InputError("give --speed: "
                             + (f"{ac.path} has no [aircraft.condition]" if ac is not None
                                else "no default flight condition"))
        speed = data.speed
        altitude = data.altitude if altitude is None else altitude
    return Condition(speed=speed, altitude=0.0 if altitude is None else altitude,
                     gamma=args.gamma, bank=args.bank, turn_rate=args.turn_rate,
                     heading=args.heading)


SIMULATE_KERNELS = ("integrators.outputs_at", "integrators.rk4_run")


# The command being run: its requested engine and the scope its kernels run in (main).
_COMMAND = {"engine": "auto", "scope": None}


def _choose_engine(*names, evaluations=POINT_EVALUATIONS, aircraft=None, engine=None):
    """Choose the engine for a job calling the compiled entry points ``names`` (default:
    the equations) for about ``evaluations`` evaluations of ``aircraft``'s equations
    (flightdyn.engine), say what will be compiled or why it runs interpreted, and run the
    rest of the command interpreted when that is the choice."""
    from .engine import choose
    choice = choose(engine or _COMMAND["engine"], names or ("integrators.outputs_at",),
                    evaluations, aircraft)
    text = choice.describe()
    if text and (choice.engine == "compiled" or (choice.python_s or 0.0) >= 1.0):
        print(f"flightdyn: {text}", file=sys.stderr, flush=True)
    scope = _COMMAND["scope"]
    if choice.engine == "python" and scope is not None:
        scope.enter_context(choice.scope())
    return choice


def cmd_validate(args):
    ac = _load(args.aircraft)
    m, g = ac.mass, ac.geometry
    print(f"{ac.path}: ok: {ac.name}, "
          f"m = {m.mass:.6g} kg, S = {g.s:.6g} m^2, b = {g.b:.6g} m, cbar = {g.cbar:.6g} m, "
          f"aero: {ac.aero.describe()}")
    inc = ac.aero_increments
    if inc is not None:
        terms = ", ".join(f"{k} = {v:+.6g}" for k, v in inc.values.items() if v != 0.0)
        print(f"  increments ([aero.increments], per rad, added in body axes after the [aero] "
              f"model): "
              f"{terms or 'all zero'}; alpha_ref = {math.degrees(inc.alpha_ref):.6g} deg, "
              f"moments and rates in {inc.moment_axes} axes")
    c = ac.condition
    if c is None:
        print("  flight condition: none given ([aircraft.condition]); trims need --speed")
    else:
        print(f"  flight condition of the data (default trim): {c.describe()}")
        if c.weight is not None and abs(c.weight - ac.weight) > 1e-6 * c.weight:
            print(f"  note: the data were taken at {c.weight:.6g} N; [mass] gives "
                  f"{ac.weight:.6g} N")
    from .cli_daveml import print_check_reports
    print_check_reports(ac)


def cmd_trim(args):
    from .trim import trim
    ac = _load(args.aircraft)
    _choose_engine(aircraft=ac)
    tp = trim(ac, _condition(args, ac), disturbances=disturbances_of(args))
    if tp.details.get("aero_out_of_range"):
        print("flightdyn: warning: the trim lies outside the aerodynamic table; its "
              "coefficients are held at the table's edge there (out_of_range = \"clamp\")",
              file=sys.stderr)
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
    from .units import parse_assignments
    return {k: parse_quantity(v, dims[k], what=f"{k} in {flag}")
            for k, v in parse_assignments(text, names, what=flag).items()}


def _start(args, ac):
    import numpy as np
    from .dynamics.state import CONTROL_NAMES, STATE_NAMES, state_from_air_data
    from .simulate import InitialState
    from .trim import trim
    dims = {"u": "speed", "v": "speed", "w": "speed", "p": "rate", "q": "rate", "r": "rate",
            "phi": "angle", "theta": "angle", "psi": "angle", "x_e": "length", "y_e": "length",
            "h": "length", "vt": "speed", "alpha": "angle", "beta": "angle"}
    init = _keyvals(args.initial, "--initial", tuple(dims), dims)
    if args.speed is not None or ("vt" not in init and "u" not in init
                                  and ac.condition is not None):
        tp = trim(ac, _condition(args, ac), disturbances=disturbances_of(args))
        if not init:
            return tp
        x, c = tp.state.copy(), tp.controls.copy()
    else:
        if "vt" not in init and "u" not in init:
            raise InputError("simulate needs --speed (start from trim) or --initial with vt=... "
                             "(a full initial state)")
        x = np.zeros(12)
        x[11] = args.altitude or 0.0
        c = np.zeros(4)
    air = {k: init.pop(k) for k in ("vt", "alpha", "beta") if k in init}
    if air:
        speed = float(np.linalg.norm(x[:3]))                  # the angles of the state so far
        vt = air.get("vt", speed)
        alpha = air.get("alpha", math.atan2(x[2], x[0]) if speed else 0.0)
        beta = air.get("beta", math.asin(min(1.0, max(-1.0, x[1] / speed))) if speed else 0.0)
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
    from .io.files import output_directory, safe_stem
    from .io.plots import plot_time_history
    from .io.timehistory import write_time_history
    from .signals import parse_signal
    from .simulate import RK4, Adaptive, simulate
    ac = _load(args.aircraft)
    fcs = cli_fcs.load_fcs_arg(args.fcs) if args.fcs else None
    commands = None
    if fcs is not None:
        from .simulate_fcs import command_dimensions
        commands = command_dimensions(fcs)
    inputs = [parse_signal(s, commands) for s in args.input]
    integrator = Adaptive(output_dt=args.dt) if args.adaptive else RK4(dt=args.dt)
    out = output_directory(args.output, create=False)     # created when the run is done
    n_steps = args.duration / args.dt
    _choose_engine(*SIMULATE_KERNELS, *(("fcs_kernel.cl_run",) if fcs is not None else ()),
                      *(("kernels.disturbance_history",) if args.disturbances else ()),
                      evaluations=_flight_evaluations(n_steps, args.save_every,
                                                      adaptive=args.adaptive, fcs=fcs),
                      aircraft=ac)
    start = _start(args, ac)
    res = simulate(ac, start, inputs, args.duration, integrator=integrator,
                   save_every=args.save_every, noise=_noise(args),
                   disturbances=disturbances_of(args),
                   progress=_progress_bar() if n_steps > 20000 else None, fcs=fcs,
                   seed=args.seed)
    stem = safe_stem(ac.name)
    figures = {}
    if args.plot or args.plot_channels:
        from .io.plots import DEFAULT_PANELS, parse_panels
        panels = (parse_panels(args.plot_channels, res.names) if args.plot_channels
                  else DEFAULT_PANELS)
        units = tuple(u.strip() for u in args.plot_units.split(","))
        figures[f"{stem}.png"] = lambda path: plot_time_history(res, path, panels,
                                                                inputs=inputs, units=units)
    written = write_time_history(res, out / f"{stem}.csv", figures=figures)
    if res.message:
        print(f"flightdyn: warning: {res.message}", file=sys.stderr)
    print(f"simulated {ac.name} for {res.time[-1]:.6g} s ({len(res.time)} samples); wrote:")
    for p in written:
        print(f"  {p}")


def _flight_evaluations(n_steps, save_every=1, adaptive=False, fcs=None) -> float:
    """About how many evaluations of the equations a flight of ``n_steps`` output steps
    costs: four RK4 stages and the outputs of each kept sample (an adaptive run: about
    six evaluations per output step), half as much again with an FCS in the loop (its
    evaluation is about half the airframe's, interpreted) and a trim."""
    per_step = 6.0 if adaptive else 4.0
    n = n_steps * per_step + n_steps / max(1, save_every)   # (simulate checks save_every)
    return n * (1.5 if fcs is not None else 1.0) + POINT_EVALUATIONS


def _noise(args):
    if not args.noise:
        return None
    from .dynamics.state import OUTPUT_NAMES, OUTPUT_UNITS
    from .simulate import SensorNoise
    dims = {"m/s": "speed", "rad": "angle", "rad/s": "rate", "m": "length", "s": "time"}
    dims = {n: dims.get(u, "") for n, u in zip(OUTPUT_NAMES, OUTPUT_UNITS)}
    return SensorNoise(_keyvals(args.noise, "--noise", OUTPUT_NAMES, dims), seed=args.seed)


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
    # the doublets (30 s), the gust (10 s), the rudder pulse without and with the damper
    # (30 s each), each at 100 steps/s; the trim, modes and margins are point work
    flights = (_flight_evaluations(3000) + _flight_evaluations(1000)
               + _flight_evaluations(3000) + _flight_evaluations(3000, fcs=True))
    _choose_engine(*SIMULATE_KERNELS, "fcs_kernel.cl_run",
                      "kernels.disturbance_history", evaluations=flights, aircraft=ac)
    out = Path(args.output)
    tp = trim(ac, Condition(speed=176 * FT, altitude=0.0))
    written = [write_json(out / "trim.json", tp.as_dict())]
    inputs = [parse_signal("doublet:de:amp=2deg,start=1,width=1"),
              parse_signal("doublet:da:amp=5deg,start=10,width=1")]
    res = simulate(ac, tp, inputs, 30.0, integrator=RK4(dt=0.01))
    written += list(write_time_history(res, out / "navion_doublets.csv"))
    written.append(plot_time_history(res, out / "navion_doublets.png", inputs=inputs))
    from .linear import dimensional_derivatives, modes
    found = modes(dimensional_derivatives(tp))
    written.append(write_json(out / "modes.json", {"modes": [m.as_dict() for m in found]}))
    print(f"Navion trimmed at 176 ft/s, sea level: alpha = {math.degrees(tp.alpha):.4f} deg, "
          f"de = {math.degrees(tp.controls[1]):.4f} deg, dT = {tp.controls[3]:.4f}")
    for m in found:
        d = m.as_dict()
        re, im = d["eigenvalue"]
        extra = (f"wn {d['wn']:.4f} rad/s, zeta {d['zeta']:.4f}" if d["wn"] is not None
                 else f"time constant {d['time_constant']:.4g} s")
        print(f"  {d['name']:<13} {re:+.4f} {im:+.4f}j   {extra}")
    gust_files, gust_summary = demo_gust(ac, tp, out)
    written += gust_files
    print(f"  {gust_summary}")
    written += cli_fcs.demo_damper(ac, tp, out)
    print(f"simulated 30 s of elevator and aileron doublets, 10 s of a gust, and a rudder "
          f"pulse with the yaw damper on and off; results in {out}/:")
    for p in written:
        print(f"  {p}")


def _load_for_a_trim(path):
    """The aircraft, with the engine chosen for a trim and a linearization of it."""
    ac = _load(path)
    _choose_engine(aircraft=ac)
    return ac


def _trim_point(args):
    from .trim import trim
    ac = _load(args.aircraft)
    _choose_engine(aircraft=ac)
    return trim(ac, _condition(args, ac), disturbances=disturbances_of(args))


def _linear_source(args):
    """A derivative set: the file's [linear_model] without trim flags, else the trim."""
    from .aircraft.loader import FileHead
    from .bundled import resolve_aircraft
    from .linear import dimensional_derivatives, load_linear_model
    path = resolve_aircraft(args.aircraft)
    head = FileHead(path)
    if args.speed is None and "linear_model" not in head.data and head.condition is None:
        raise InputError(f"{path} has no [linear_model] table and no [aircraft.condition]: "
                         "give trim flags (--speed ...) to linearize the aircraft at a trim")
    if args.speed is None and "linear_model" in head.data:
        if args.route is not None:
            raise InputError("--route applies to a trim; this file's [linear_model] gives the "
                             "derivatives directly (add --speed to trim instead)")
        return load_linear_model(path)
    from .trim import trim
    ac = _load(args.aircraft)
    _choose_engine(aircraft=ac)
    return dimensional_derivatives(trim(ac, _condition(args, ac),
                                        disturbances=disturbances_of(args)),
                                   route=args.route or "exact")


def cmd_linearize(args):
    from .io.files import atomic_path, write_json, write_text
    from .linear import csv_text, linearize, mat_dict, to_dict
    extra = {}
    if args.fcs:
        model, extra = cli_fcs.linearize_fcs(args, _load, _condition, _choose_engine)
    elif args.form == "jacobian":
        model = linearize(_trim_point(args), form="jacobian")
    else:
        model = linearize(_linear_source(args), form=args.form, kinematics=args.kinematics,
                          axes=args.axes, vane_outputs=args.vane_outputs,
                          disturbance_inputs=(args.disturbance_inputs
                                              or bool(args.disturbances)))
    if args.explicit and not args.fcs:
        if args.form == "nonlinear-angles":
            raise InputError("--explicit: the section 5 model (docs/equations.md) is "
                             "nonlinear; it has no explicit linear form (use --form "
                             "small-angle)")
        model = model.explicit()
    if args.format == "mat":
        if not args.output:
            raise InputError("--format mat needs -o PATH")
        from scipy.io import savemat
        with atomic_path(args.output) as tmp, open(tmp, "wb") as fh:
            savemat(fh, mat_dict(model), oned_as="column")
        print(f"wrote {args.output}")
        return
    if args.format == "csv":
        text = csv_text(model)
        if args.output:
            write_text(args.output, text)
            print(f"wrote {args.output}")
        else:
            print(text, end="")
        return
    data = {**to_dict(model), **extra}
    if args.output:
        write_json(args.output, data)
        print(f"wrote {args.output}")
    else:
        print(json.dumps(data, indent=2))


def _fmt(value, spec=".5g"):
    return "-" if value is None else format(value, spec)


def cmd_modes(args):
    if args.fcs:
        return cli_fcs.cmd_modes_fcs(args, _load, _condition, _choose_engine, _fmt)
    from .linear import modes
    d = _linear_source(args)
    found = modes(d)
    if args.json:
        print(json.dumps({"aircraft": d.name, "route": d.route,
                          "reference": d.reference.as_dict(),
                          "modes": [m.as_dict() for m in found]}, indent=2))
        return
    ref = d.reference
    print(f"{d.name}: modes about Vt0 = {ref.vt:.6g} m/s ({d.route} derivatives, "
          f"{d.metadata.get('axes_in_file', ref.axes)} axes)")
    print(f"  {'mode':14s} {'eigenvalue':>24s} {'wn rad/s':>9s} {'zeta':>8s} {'period s':>9s} "
          f"{'T s':>9s} {'t_half s':>9s} {'t_double s':>10s}")
    for m in found:
        lam = f"{m.eigenvalue.real:.5g} {'+' if m.eigenvalue.imag >= 0 else '-'} " \
              f"{abs(m.eigenvalue.imag):.5g}j"
        print(f"  {m.name:14s} {lam:>24s} {_fmt(m.wn):>9s} {_fmt(m.zeta):>8s} "
              f"{_fmt(m.period):>9s} {_fmt(m.time_constant):>9s} {_fmt(m.time_to_half):>9s} "
              f"{_fmt(m.time_to_double):>10s}")


def cmd_compare(args):
    from .io.files import write_json, write_text
    from .io.plots import plot_time_history
    from .io.timehistory import write_time_history
    from .linear import compare_formulations
    from .signals import parse_signal
    from .simulate import RK4, TimeHistory, simulate
    from .trim import trim
    ac = _load(args.aircraft)
    inputs = [parse_signal(s) for s in args.input]
    _choose_engine(*SIMULATE_KERNELS, evaluations=_flight_evaluations(args.duration / args.dt),
                      aircraft=ac)
    air = disturbances_of(args)         # the steady part: the linear models have no gusts
    tp = trim(ac, _condition(args), disturbances=air.steady() if air else None)
    nonlinear = simulate(ac, tp, inputs, args.duration, integrator=RK4(dt=args.dt),
                         atmosphere=args.atmosphere)
    cmp = compare_formulations(nonlinear, tp, inputs)
    out = Path(args.output)
    names, units, data = cmp.columns()
    history = TimeHistory(cmp.time, names, units, data,
                          {**cmp.metadata, "atmosphere": args.atmosphere})
    table = cmp.table()
    csv_path, meta_path = write_time_history(history, out / "compare.csv")
    png = plot_time_history(history, out / "compare.png", panels=cmp.panels(active=True),
                            title=f"{ac.name}: nonlinear, section 5, section 6")
    keys = ("channel", "unit", "nonlinear_peak", "nonlinear_angles_max_error",
            "nonlinear_angles_relative", "small_angle_max_error", "small_angle_relative")
    rows = [",".join(keys)] + [",".join("" if r[k] is None else str(r[k]) for k in keys)
                               for r in table]
    written = [csv_path, meta_path, png,
               write_text(out / "differences.csv", "\n".join(rows) + "\n"),
               write_json(out / "differences.json", {"aircraft": ac.name, "rows": table,
                                                      "metadata": history.metadata})]
    if nonlinear.message:
        print(f"flightdyn: warning: {nonlinear.message}", file=sys.stderr)
    print(f"{ac.name}: largest differences from the nonlinear response ({args.atmosphere} "
          f"atmosphere, {len(cmp.time)} samples)")
    print(f"  {'channel':8s} {'unit':7s} {'nonlinear peak':>15s} {'section 5':>12s} "
          f"{'(rel)':>8s} {'section 6':>12s} {'(rel)':>8s}")
    for r in table:
        if r["nonlinear_peak"] == 0.0:
            continue
        rel5 = _fmt(r["nonlinear_angles_relative"], ".2%")
        rel6 = _fmt(r["small_angle_relative"], ".2%")
        print(f"  {r['channel']:8s} {r['unit']:7s} {r['nonlinear_peak']:15.5g} "
              f"{r['nonlinear_angles_max_error']:12.4g} {rel5:>8s} "
              f"{r['small_angle_max_error']:12.4g} {rel6:>8s}")
    print("wrote:")
    for path in written:
        print(f"  {path}")


def _campaign_progress():
    """Progress bar with runs/s on a terminal, a line every 10 % otherwise."""
    import time
    state = {"first": None, "t0": time.perf_counter(), "shown": -1}
    tty = sys.stderr.isatty()

    def show(done, total, seconds):
        if state["first"] is None:
            state["first"] = done
            if done:
                print(f"resuming: {done} of {total} runs already done", file=sys.stderr)
        new = done - state["first"]
        rate = new / seconds if seconds > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        frac = done / total
        text = (f"{done}/{total} runs  {rate:,.0f} runs/s"
                + (f"  ETA {eta:.0f} s" if eta == eta and done < total else ""))
        if tty:
            n = int(30 * frac)
            print(f"\r  [{'#' * n}{'.' * (30 - n)}] {100 * frac:5.1f} %  {text}   ", end="",
                  file=sys.stderr, flush=True)
            if done >= total:
                print(file=sys.stderr)
        elif int(10 * frac) > state["shown"]:
            state["shown"] = int(10 * frac)
            print(f"  {100 * frac:5.1f} %  {text}", file=sys.stderr, flush=True)
    return show


def _campaign_kernels(spec, distributed: bool) -> tuple[str, ...]:
    """The compiled entry points a campaign of ``spec`` flies: the flat batch, the
    closed-loop batch with an FCS, or the round-Earth control-law batch of a law campaign."""
    from .campaign.law import LawCampaignSpec
    kind = "batch_serial" if distributed else "batch_parallel"
    if isinstance(spec, LawCampaignSpec):
        return "round_earth.rhs", f"round_fcs.{kind}"
    if getattr(spec, "fcs", None) is not None:
        return "integrators.outputs_at", f"fcs_kernel.cl_{kind}"
    return "integrators.outputs_at", f"batch.{kind}"


def cmd_montecarlo(args):
    from .campaign import Campaign, DaskExecutor, load_campaign, run_campaign
    from .limits import MAX_CHUNK, MAX_RUNS, check_count
    if args.replay is not None:
        return cli_fcs.cmd_replay(args, _load, disturbances_of(args))
    if args.n is None:
        raise InputError("montecarlo needs --n N (the number of runs), or --replay SAMPLE")
    check_count(args.n, "--n", maximum=MAX_RUNS)
    check_count(args.chunk_size, "--chunk-size", maximum=MAX_CHUNK)
    if args.workers is not None:
        check_count(args.workers, "--workers", maximum=4096)
    ac = _load(args.aircraft)
    spec = load_campaign(args.dispersions, ac, disturbances=disturbances_of(args),
                         fcs=cli_fcs.load_fcs_arg(args.fcs) if args.fcs else None)
    _choose_engine(*_campaign_kernels(spec, distributed=bool(args.scheduler or args.workers)),
                      engine="compiled")
    campaign = Campaign.create(ac, spec, seed=args.seed)
    common = dict(chunk_size=args.chunk_size, progress=_campaign_progress(),
                  plots=not args.no_plots)
    if args.scheduler or args.workers:
        with DaskExecutor(scheduler=args.scheduler, workers=args.workers) as ex:
            res = run_campaign(campaign, args.n, args.output, executor=ex, **common)
    else:
        res = run_campaign(campaign, args.n, args.output, **common)
    lo, hi = res.pass_interval
    counts = ", ".join(f"{v} {k}" for k, v in sorted(res.counts.items()))
    print(f"{ac.name}: {res.n} runs ({counts}) in {res.seconds:.1f} s"
          + (f", {res.chunks_skipped} chunks resumed" if res.chunks_skipped else ""))
    if res.n > res.requested:
        print(f"  note: {res.n} samples were already finished in {res.directory}; --n "
              f"{res.requested} asked for fewer: the summary and report keep all {res.n}")
    print(f"  passed {res.passed} of {res.n} = {100 * res.passed / res.n:.2f} % "
          f"(95 % interval {100 * lo:.2f} .. {100 * hi:.2f} %)")
    if res.passed < res.n:
        print(f"  the {res.n - res.passed} failing samples and why each failed: "
              f"{res.directory}/report.json (failures)")
    print(f"results in {res.directory}/:")
    for f in res.files:
        print(f"  {f}")


def cmd_avl_derivatives(args):
    from .aero.avl import AvlGeometry, AvlSession, read_mass_file
    from .aero.avl_model import avl_derivatives, avl_model_of
    from .bundled import resolve_aircraft
    path = resolve_aircraft(args.geometry)
    if args.alpha is not None and args.speed is not None:
        raise InputError("give --alpha (a flow condition) or --speed (a trim), not both")
    angle = {"da": "angle", "de": "angle", "dr": "angle"}
    if path.suffix.lower() == ".avl":
        if args.speed is not None:
            raise InputError("--speed trims an aircraft: give an aircraft file with [aero] "
                             "model = \"avl\" (it has the mass), or --alpha for a .avl file")
        geometry = AvlGeometry.from_file(path, args.mass)
        ref = read_mass_file(args.mass).cg if args.mass else None
        names = geometry.control_names
        deflections = _keyvals(args.controls, "--controls", names, dict.fromkeys(names, "angle"))
        report = avl_derivatives(AvlSession(geometry, moment_ref=ref), args.alpha or 0.0,
                                 args.beta, mach=args.mach, deflections=deflections)
    else:
        if args.mass:
            raise InputError("--mass applies to a .avl file; an aircraft file names its "
                             "mass_file in [aero]")
        ac = _load(path)
        model = avl_model_of(ac.aero)
        if model is None:
            raise InputError(f"{path}: avl-derivatives needs [aero] model = \"avl\" (this "
                             f"aircraft has {ac.aero.describe()})")
        condition, mach = None, args.mach
        if args.speed is not None:
            from .trim import trim
            _choose_engine(aircraft=ac)
            tp = trim(ac, _condition(args))
            alpha, beta, controls = tp.alpha, tp.beta, tp.controls[:3]
            if mach is None and model.mach == "flight":
                mach = tp.details["mach"]
            condition = {"kind": tp.condition.kind, "speed": tp.condition.speed,
                         "altitude": tp.condition.altitude,
                         **dict(zip(("da", "de", "dr", "dT"), map(float, tp.controls))),
                         "theta": tp.details["theta"], "phi": tp.details["phi"]}
        else:
            c = _keyvals(args.controls, "--controls", tuple(angle), angle)
            alpha, beta = args.alpha or 0.0, args.beta
            controls = tuple(c.get(k, 0.0) for k in angle)
        report = avl_derivatives(model, alpha, beta, mach=mach, controls=controls,
                                 condition=condition)
    if args.json:
        print(json.dumps(report, indent=2))
        return
    _print_avl_report(report)


def _print_avl_report(r):
    deg = math.degrees
    g, c = r["geometry"], r["condition"]
    print(f"AVL derivatives of {Path(g['file']).name} (sha256 {g['sha256'][:12]}), moments "
          f"about ({', '.join(f'{v:.4g}' for v in g['moment_ref'])}) m, AVL axes")
    deflected = ", ".join(f"{k} {deg(v):.4g} deg" for k, v in c["deflections"].items())
    print(f"  alpha {deg(c['alpha']):.5g} deg, beta {deg(c['beta']):.5g} deg, Mach "
          f"{c['mach']:.4g}" + (f"; {deflected}" if deflected else ""))
    if "trim" in c:
        t = c["trim"]
        print(f"  at the {t['kind']} trim, Vt {t['speed']:.6g} m/s, h {t['altitude']:.6g} m")
    cols = ("CL", "CD", "CY", "Cl", "Cm", "Cn")
    print("  stability axes (rotated by alpha only), per rad; rates per unit p'b/2V, qc/2V, "
          "r'b/2V")
    print("  " + f"{'':14s}" + "".join(f"{k:>11s}" for k in cols))
    rows = [("value", r["coefficients"])]
    rows += [(v, {k: r["derivatives"][f"{k}_{v}"] for k in cols})
             for v in ("alpha", "beta", "p", "q", "r")]
    rows += [(f"d:{n}", d) for n, d in r["control_derivatives"].items()]
    rows += [(f"{k} (mapped)", v) for k, v in r.get("flightdyn_controls", {}).items()
             if v["gains"]]
    for name, row in rows:
        print("  " + f"{name:14s}" + "".join(f"{_clean(row[k]):11.5f}" for k in cols))
    print(f"  static margin {100 * r['static_margin']:.2f} % of Cref, neutral point x = "
          f"{r['x_np']:.4g} m (AVL axes)")


def _clean(value):
    return 0.0 if abs(value) < 5e-7 else value       # no "-0.00000" from rounding noise


def cmd_tabulate(args):
    from .aero.avl_model import avl_model_of, tabulated_files
    from .io.files import write_text
    ac = _load(args.aircraft)
    model = avl_model_of(ac.aero)
    if model is None:
        raise InputError(f"{ac.path}: tabulate needs an aircraft with [aero] model = \"avl\" "
                         f"(this one has {ac.aero.describe()})")
    if not model.load_cached():
        nodes = math.prod(model.grid.shape)
        print(f"sweeping AVL over {nodes} nodes ({' x '.join(map(str, model.grid.shape))}); "
              "cached afterwards ...", file=sys.stderr, flush=True)
    model.prepare(progress=_progress_bar())
    out = Path(args.out)
    stem = out.name[:-5] if out.name.endswith(".toml") else out.name
    written = [write_text(out.parent / name, text)
               for name, text in tabulated_files(ac, stem).items()]
    s = model.sweep
    print(f"tabulated {ac.name} ({'from the cache' if s.origin == 'cache' else 'AVL sweep'}, "
          f"{math.prod(s.grid.shape)} nodes); wrote:")
    for p in written:
        print(f"  {p}")


COMMANDS = {"validate": cmd_validate, "trim": cmd_trim, "simulate": cmd_simulate,
            "demo": cmd_demo, "linearize": cmd_linearize, "modes": cmd_modes,
            "compare": cmd_compare, "montecarlo": cmd_montecarlo,
            "avl-derivatives": cmd_avl_derivatives, "tabulate": cmd_tabulate,
            **cli_aircraft.COMMANDS,
            "rms": lambda args: cmd_rms(args, _load_for_a_trim, _condition),
            "margins": lambda a: cli_fcs.cmd_margins(a, _load, _condition, _choose_engine)}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from .cli_scenario import COMMANDS as _SCENARIO_COMMANDS
    try:
        engine = getattr(args, "engine", None) or os.environ.get("FLIGHTDYN_ENGINE") or "auto"
        if engine not in ENGINES:
            raise InputError(f"FLIGHTDYN_ENGINE must be one of {', '.join(ENGINES)}, got "
                             f"{engine!r}")
        with ExitStack() as scope:
            _COMMAND.update(engine=engine, scope=scope)
            try:
                status = {**COMMANDS, **_SCENARIO_COMMANDS}[args.command](args)
            finally:
                _COMMAND.update(engine="auto", scope=None)
        if status:
            return status
    except FlightdynError as exc:
        print(f"flightdyn: error: {plain(str(exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except OSError as exc:          # the environment (a file, a disk), not a flightdyn bug
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"flightdyn: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("flightdyn: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
