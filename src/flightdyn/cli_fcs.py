"""Commands and flags for flight control systems: ``--fcs`` on simulate, linearize and
modes, and ``flightdyn margins``.  Parsing and printing only (docs/fcs.md)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from .errors import InputError


def load_fcs_arg(name_or_path: str):
    """An FCS file path, or the name of a bundled one."""
    from .fcs import load_fcs
    return load_fcs(name_or_path)


def add_fcs_flag(p, *, dt: bool = False):
    p.add_argument("--fcs", metavar="FILE", help="flight control system file (docs/fcs.md), "
                                                 "or a bundled one's name")
    if dt:
        p.add_argument("--fcs-dt", type=float, default=0.01, metavar="S",
                       help="time step the FCS's sample periods and delays are counted in "
                            "(default 0.01 s)")


def add_campaign_flags(p):
    """montecarlo's --fcs and --replay (docs/montecarlo.md, flight control)."""
    p.add_argument("--fcs", metavar="FILE", help="fly every sample with this flight control "
                                                 "system (for a dispersion file naming none)")
    p.add_argument("--replay", type=int, metavar="SAMPLE",
                   help="re-fly one sample of the campaign (same draws and seed) with its full "
                        "time history: CSV, JSON and PNG in OUT/replay-SAMPLE/")


def cmd_replay(args, load_aircraft, disturbances):
    from .campaign import Campaign, load_campaign
    from .campaign.replay import write_replay
    ac = load_aircraft(args.aircraft)
    spec = load_campaign(args.dispersions, ac, disturbances=disturbances,
                         fcs=load_fcs_arg(args.fcs) if args.fcs else None)
    written = write_replay(Campaign.create(ac, spec, seed=args.seed), args.replay,
                           args.output, plot=not args.no_plots)
    print(f"replayed sample {args.replay} of the {ac.name} campaign (seed {args.seed}); wrote:")
    for p in written:
        print(f"  {p}")


def add_margins_parser(sub, add_aircraft, add_trim_flags):
    p = sub.add_parser("margins", help="stability margins of each loop of an FCS",
                       description="Break each actuator loop (and with --sensors each sensor "
                                   "loop) with the others closed: gain, phase, delay and disk "
                                   "margins.")
    add_aircraft(p)
    add_trim_flags(p, required=False)
    p.add_argument("--fcs", metavar="FILE", required=True, help="flight control system file")
    p.add_argument("--fcs-dt", type=float, default=0.01, metavar="S")
    p.add_argument("--sensors", action="store_true", help="also break the loop at every sensor")
    p.add_argument("--break", dest="breaks", action="append", default=[], metavar="SIGNAL",
                   help="also break the loop at this FCS signal (repeatable; for an FCS with "
                        "discrete parts, a held signal: a discrete block or a sampled sensor)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", action="store_true", help="Bode and Nichols PNGs of each loop")
    p.add_argument("-o", "--output", default="out/margins", metavar="DIR",
                   help="directory for --plot")


def _source(args, load_aircraft, condition, announce):
    """The trim (with trim flags) or the file's [linear_model] derivative set."""
    if args.speed is None:
        from .aircraft.loader import FileHead
        from .bundled import resolve_aircraft
        from .linear import load_linear_model
        path = resolve_aircraft(args.aircraft)
        if "linear_model" not in FileHead(path).data:
            raise InputError(f"{path} has no [linear_model] table: give trim flags (--speed "
                             "...) to linearize the aircraft with its FCS at a trim")
        return load_linear_model(path)
    from .trim import trim
    announce()
    return trim(load_aircraft(args.aircraft), condition(args))


def closed_loop_from_args(args, load_aircraft, condition, announce):
    from .fcs.linear import closed_loop
    return closed_loop(_source(args, load_aircraft, condition, announce),
                       load_fcs_arg(args.fcs), dt=args.fcs_dt)


def linearize_fcs(args, load_aircraft, condition, announce):
    """``linearize --fcs``: the closed-loop explicit model, and the entries its JSON adds
    (``cli.cmd_linearize`` writes it like any other model)."""
    if args.form not in ("explicit", "descriptor"):
        raise InputError(f"--fcs: the closed loop is an explicit model; --form {args.form} "
                         "does not apply (use --form explicit)")
    if args.format == "mat":
        raise InputError("--fcs: use --format json or csv")
    cl = closed_loop_from_args(args, load_aircraft, condition, announce)
    return cl.model, {"fcs": {"name": cl.program.fcs.name, "file": cl.program.fcs.path,
                              "dt": cl.dt, "pade_order": cl.pade_order}}


def cmd_modes_fcs(args, load_aircraft, condition, announce, fmt):
    from .fcs.linear import closed_loop_modes
    cl = closed_loop_from_args(args, load_aircraft, condition, announce)
    found = closed_loop_modes(cl)
    if args.json:
        print(json.dumps({"aircraft": cl.airframe.derivatives.name, "fcs": cl.program.fcs.name,
                          "closed_loop": True, "modes": [m.as_dict() for m in found]}, indent=2))
        return
    print(f"closed-loop modes with {cl.program.fcs.name}:")
    for m in found:
        lam = m.eigenvalue
        print(f"  {m.name:22s} {lam.real:+.5g} {lam.imag:+.5g}j   wn {fmt(m.wn)} rad/s  "
              f"zeta {fmt(m.zeta)}  T {fmt(m.time_constant)} s")


def cmd_margins(args, load_aircraft, condition, announce):
    from .fcs.linear import margins
    cl = closed_loop_from_args(args, load_aircraft, condition, announce)
    loops = margins(cl, sensors=args.sensors, at=args.breaks)
    written = []
    if args.plot:
        from .io.fcs_plots import plot_loop
        for m in loops:
            written.extend(plot_loop(m, Path(args.output) / f"loop_{m.break_}"))
    if args.json:
        print(json.dumps({"fcs": cl.program.fcs.name, "sample_period": cl.dt or None,
                          "loops": [m.as_dict() for m in loops]}, indent=2))
    else:
        print(f"{cl.program.fcs.name}: loop margins (each loop broken, the others closed"
              + (f"; sampled-data loop at T = {cl.dt:.6g} s, cut at held signals)" if cl.dt
                 else ")"))
        for m in loops:
            cut = f" (cut at {m.broken_at})" if m.broken_at != m.break_ else ""
            print(f"  {m.break_:8s} {m.kind:6s}{cut}  GM {_f(m.gain_margin_db)} dB at "
                  f"{_f(m.gain_margin_frequency)} rad/s   PM {_f(m.phase_margin_deg)} deg at "
                  f"{_f(m.phase_margin_frequency)} rad/s   delay {_f(m.delay_margin)} s   "
                  f"disk {_f(m.disk_margin)} ({_f(m.disk_gain_margin_db)} dB, "
                  f"{_f(m.disk_phase_margin_deg)} deg)")
    for p in written:
        print(f"wrote {p}")


def _f(v):
    return "inf" if v is None or (isinstance(v, float) and math.isinf(v)) else f"{v:.4g}"


def demo_damper(ac, tp, out: Path) -> list[Path]:
    """The demo's closed-loop part: a rudder pulse flown with the bundled yaw damper on and
    off, both in one plot, and the damper's margins."""
    from .io.fcs_plots import plot_on_off
    from .io.files import write_json
    from .fcs.linear import closed_loop, margins
    from .signals import parse_signal
    from .simulate import RK4, simulate
    fcs = load_fcs_arg("navion_yaw_damper")
    pulse = [parse_signal("pulse:dr:amp=3deg,start=1,width=1")]
    on = simulate(ac, tp, pulse, 30.0, integrator=RK4(dt=0.01), fcs=fcs)
    off = simulate(ac, tp, pulse, 30.0, integrator=RK4(dt=0.01))
    loops = margins(closed_loop(tp, fcs))
    return [plot_on_off(on, off, out / "navion_yaw_damper.png",
                        title="Navion, 176 ft/s: rudder pulse, yaw damper on and off"),
            write_json(out / "yaw_damper_margins.json",
                       {"fcs": fcs.name, "loops": [m.as_dict() for m in loops]})]
