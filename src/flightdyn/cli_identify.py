"""``flightdyn identify`` and ``flightdyn input-design`` (docs/identification.md): argument
parsing and printing over :mod:`flightdyn.identify` and the multisine design."""

from __future__ import annotations

import json
from pathlib import Path

from .errors import InputError


def add_parsers(sub, quantity):
    """Register the two commands on the subparsers of ``flightdyn``."""
    p = sub.add_parser("identify", help="estimate aerodynamic parameters from flight data",
                       description="Output-error or equation-error estimates of the free "
                                   "parameters of AIRCRAFT from one or more maneuvers, with "
                                   "Cramer-Rao standard errors (docs/identification.md).")
    p.add_argument("aircraft", metavar="AIRCRAFT",
                   help="aircraft TOML file ([aero] model or [linear_model]) or bundled name")
    p.add_argument("data", nargs="+", metavar="DATA",
                   help="flight data: CSV (units from a JSON sidecar or 'name [unit]' "
                        "headers) or Parquet; several maneuvers are fitted together")
    p.add_argument("--free", required=True, metavar="LIST",
                   help="comma-separated free parameters: coefficients (CL_alpha,Cm_q,...; "
                        "delta.Cm_q,... increments for other aero models), derivatives of "
                        "a [linear_model] (M_q,...), init.<state>, bias.<output> (output error)")
    p.add_argument("--method", choices=("output-error", "equation-error"),
                   default="output-error")
    p.add_argument("--model", choices=("auto", "nonlinear", "linear"), default="auto",
                   help="output error over the 6-DOF equations (nonlinear) or the file's "
                        "[linear_model] (linear); auto: linear for a file without [aero]")
    p.add_argument("--domain", choices=("time", "frequency"), default="time",
                   help="equation error: time domain, or Fourier transform regression")
    p.add_argument("--outputs", default="", metavar="LIST",
                   help="output error: channels to fit (default: the measured ones of "
                        "Vt,alpha_nb,beta_nb,p,q,r,phi,theta,psi,h,a_x,a_y,a_z)")
    p.add_argument("--map", default="", metavar="FILE=CHANNEL,...",
                   help="rename the data's columns to flightdyn channels, e.g. AOA=alpha_nb")
    p.add_argument("--rate", type=float, metavar="HZ", help="resample every maneuver to HZ")
    p.add_argument("--drop-nan", action="store_true",
                   help="drop samples holding NaN (interpolating across them)")
    p.add_argument("--hold", choices=("linear", "zoh"), default="linear",
                   help="controls between samples: linear (sampled inputs) or zoh (steps)")
    p.add_argument("--band", default="0.1,2.0", metavar="LO,HI",
                   help="frequency-domain band in Hz (default 0.1,2.0)")
    p.add_argument("--smooth", type=float, metavar="HZ",
                   help="equation error: low-pass cutoff before differentiating the rates")
    p.add_argument("--stepwise", action="store_true",
                   help="equation error: choose the model structure among --free by "
                        "stepwise regression")
    p.add_argument("--max-iterations", type=int, default=50, metavar="N")
    p.add_argument("--json", action="store_true", help="print the report JSON")
    p.add_argument("-o", "--output", metavar="OUT",
                   help="write OUT/report.json, OUT/identified.toml and the figures")
    p.add_argument("--no-plots", action="store_true", help="with -o: skip the figures")

    p = sub.add_parser("input-design", help="design maneuver inputs: orthogonal multisines, "
                                            "3-2-1-1, doublets",
                       description="Write an input file (CSV readable by simulate --input "
                                   "csv:file=...) and a plot of the input spectra.")
    p.add_argument("--controls", required=True, metavar="LIST", help="e.g. de,da,dr")
    p.add_argument("--kind", choices=("multisine", "3211", "doublet"), default="multisine")
    p.add_argument("--amplitude", required=True, metavar="A[,A...]",
                   help="peak amplitude, one or one per control, e.g. 2deg,3deg")
    p.add_argument("--duration", type=quantity("time", "--duration"), default=20.0,
                   help="multisine record length (default 20 s)")
    p.add_argument("--band", default="0.1,2.0", metavar="LO,HI",
                   help="multisine band in Hz (default 0.1,2.0)")
    p.add_argument("--width", type=quantity("time", "--width"), default=0.5,
                   help="3211/doublet unit pulse width (default 0.5 s)")
    p.add_argument("--start", type=quantity("time", "--start"), default=1.0)
    p.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="sample rate")
    p.add_argument("-o", "--output", default="out/input-design", metavar="DIR")
    return {"identify": cmd_identify, "input-design": cmd_input_design}


def _names(text, flag):
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise InputError(f"{flag}: give at least one name")
    return names


def _band(text, flag):
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise InputError(f"{flag}: expected LO,HI in Hz, got '{text}'") from None
    return lo, hi


def cmd_identify(args):
    from .aircraft import load_aircraft
    from .bundled import resolve_aircraft
    from .identify import read_flight_data
    from .identify.equation_error import equation_error
    from .identify.output_error import output_error
    from .aircraft.loader import read_toml
    from .identify.report import write_results
    path = resolve_aircraft(args.aircraft)
    tables, _ = read_toml(path, what="aircraft file")
    linear = args.model == "linear" or (args.model == "auto" and "aero" not in tables
                                         and "linear_model" in tables)
    if linear and args.method != "output-error":
        raise InputError("a [linear_model] is identified by output error "
                         "(--method output-error)")
    mapping = {}
    for item in filter(None, (s.strip() for s in args.map.split(","))):
        src, eq, dst = item.partition("=")
        if not eq:
            raise InputError(f"--map: expected FILE=CHANNEL, got '{item}'")
        mapping[src.strip()] = dst.strip()
    data = [read_flight_data(d, channel_map=mapping, rate=args.rate, drop_nan=args.drop_nan)
            for d in args.data]
    free = _names(args.free, "--free")
    outputs = _names(args.outputs, "--outputs") if args.outputs else None
    if args.method == "output-error" and args.domain != "time":
        raise InputError("--domain frequency applies to --method equation-error")
    if linear:
        from .identify.linear_oe import linear_output_error
        from .linear import load_linear_model
        est = linear_output_error(load_linear_model(path), data, free, outputs=outputs,
                                  hold=args.hold, max_iterations=args.max_iterations)
    elif args.method == "output-error":
        est = output_error(load_aircraft(path), data, free, outputs=outputs, hold=args.hold,
                           max_iterations=args.max_iterations)
    else:
        aircraft = load_aircraft(path)
        est = equation_error(aircraft, data, free, domain=args.domain,
                             band=_band(args.band, "--band"), smooth_hz=args.smooth,
                             select=args.stepwise)
    written = []
    if args.output:
        written = write_results(args.output, est, aircraft_path=path,
                                plots=not args.no_plots)
    if args.json:
        print(json.dumps(est.as_dict(), indent=2))
        return
    print(est.summary())
    fit = est.fit.get("channels") or est.fit.get("coefficients", {})
    print("fit:  " + "  ".join(f"{k} R^2={v['r_squared']:.4f} TIC={v['theil']:.3g}"
                               for k, v in fit.items()))
    for p in written:
        print(f"wrote {p}")


def cmd_input_design(args):
    import numpy as np
    from .io.files import write_json, write_text
    from .signals import Multistep, design_multisines, relative_peak_factor
    from .units import parse_quantity
    controls = _names(args.controls, "--controls")
    texts = _names(args.amplitude, "--amplitude")
    if len(texts) == 1:
        texts = texts * len(controls)
    if len(texts) != len(controls):
        raise InputError(f"--amplitude: give one value or one per control ({len(controls)})")
    amps = [parse_quantity(a, "" if c == "dT" else "angle", what="--amplitude")
            for a, c in zip(texts, controls)]
    if not args.rate > 0:
        raise InputError("--rate must be > 0")
    if args.kind == "multisine":
        design = design_multisines(controls, duration=args.duration,
                                   band=_band(args.band, "--band"), amplitude=amps,
                                   start=args.start, rate=args.rate)
        signals = list(design.signals)
        end = args.start + args.duration
    else:
        pattern = (3, -2, 1, -1) if args.kind == "3211" else (1, -1)
        span = sum(abs(s) for s in pattern) * args.width
        signals = [Multistep(c, amp=a, start=args.start + i * (span + 2 * args.width),
                             width=args.width, pattern=pattern)
                   for i, (c, a) in enumerate(zip(controls, amps))]
        end = signals[-1].start + span + args.start
    n = int(round(end * args.rate))
    t = np.arange(n + 1) / args.rate
    table = np.column_stack([t] + [s.value(t) for s in signals])
    out = Path(args.output)
    header = "time," + ",".join(f"{c} [{'1' if c == 'dT' else 'rad'}]" for c in controls)
    lines = [header] + [",".join(f"{v:.12g}" for v in row) for row in table]
    csv_path = write_text(out / "inputs.csv", "\n".join(lines) + "\n")
    summary = {"kind": args.kind, "rate_hz": args.rate, "controls": {}}
    for s, c in zip(signals, controls):
        inside = (t >= s.breakpoints()[0]) & (t < s.breakpoints()[-1])
        entry = {"peak": float(np.max(np.abs(s.value(t)))),
                 "relative_peak_factor": relative_peak_factor(s.value(t[inside]))}
        if args.kind == "multisine":
            entry.update(harmonics=list(s.harmonics),
                         frequencies_hz=[k / args.duration for k in s.harmonics],
                         phases_rad=list(s.phases), amplitude=s.amplitudes[0])
        summary["controls"][c] = entry
    json_path = write_json(out / "inputs.json", summary)
    png = _plot_spectra(out / "spectra.png", t, table[:, 1:], controls, args.rate)
    for c, e in summary["controls"].items():
        print(f"{c}: peak {e['peak']:.6g}, relative peak factor "
              f"{e['relative_peak_factor']:.4f}"
              + (f", {len(e['harmonics'])} harmonics" if "harmonics" in e else ""))
    for p in (csv_path, json_path, png):
        print(f"wrote {p}")


def _plot_spectra(path, t, u, controls, rate):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from .io.files import atomic_path
    fig, (ax_t, ax_f) = plt.subplots(2, 1, figsize=(9, 6))
    freqs = np.fft.rfftfreq(len(t), 1.0 / rate)
    for j, c in enumerate(controls):
        ax_t.plot(t, np.degrees(u[:, j]) if c != "dT" else u[:, j], lw=0.8, label=c)
        power = np.abs(np.fft.rfft(u[:, j])) ** 2
        ax_f.semilogy(freqs, power + 1e-30, lw=0.8, label=c)
    ax_t.set_xlabel("time [s]")
    ax_t.set_ylabel("deflection [deg]")
    ax_f.set_xlabel("frequency [Hz]")
    ax_f.set_ylabel("power")
    ax_f.set_xlim(0, min(5.0, rate / 2))
    ax_f.set_ylim(bottom=1e-8 * max(1e-30, float(np.max(ax_f.get_lines()[0].get_ydata()))))
    for ax in (ax_t, ax_f):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=80)
    plt.close(fig)
    return Path(path)
