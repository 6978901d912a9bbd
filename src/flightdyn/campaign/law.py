"""Monte Carlo campaigns of a scenario with a DAVE-ML control law in the loop over a round
Earth (docs/montecarlo.md, "Campaigns of a scenario with a control law").

A dispersion file whose ``[run]`` names a ``scenario`` flies that scenario (aircraft,
Earth, air, trimmed start, control law and its command signals, duration and time
step) once per sample, with the sample's aircraft (``mass.*``, ``cg.*``, ``propulsion.*``,
``aero.*``), air (``wind.*``, ``turbulence.intensity``, ``gust.<n>.*``) and start
(``initial.*``: the trimmed start plus the draw) dispersed.  Each sample is trimmed in the
steady part of its own air with its own aircraft, its law is bound there (the trim inputs
solved, "trim" commands computed), and the start is then perturbed: the law flies the
sample back from the perturbed start, through the scenario's turbulence and gusts, with a
turbulence record of its own (its seed a function of the scenario's seed, the campaign
seed and the sample index only, as in every campaign: :func:`.air.sample_seed`).  All
samples of a chunk fly together through :func:`flightdyn.dynamics.round_fcs.run_batch_law`,
in parallel over aircraft, by the single run's own integration loop.

Metrics are taken at the recorded instants, every ``[record] every`` steps (default: the
scenario's ``save_every``); ``--replay K`` flies sample K alone through the same kernel and
records the same instants, so its history's extremes are the summary's metrics exactly.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..aircraft.schema import Section
from ..errors import FlightdynError, InputError, closest
from .runner import TRIM_COLUMNS, Campaign, ChunkResult
from .spec import (DEFAULT_PERCENTILES, STATISTICS, Criterion, _air_identity, _channel_list,
                   _criterion, _dispersions, channel_dimension, is_relative, percentiles,
                   split_metric)

TABLES = ("run", "dispersions", "metrics", "criteria", "record", "plots")
DEFAULT_METRIC_CHANNELS = ("Vt", "alpha", "beta", "p", "q", "r", "phi", "theta", "h")
FINAL_CHANNELS = ("lat", "lon", "h", "v_n", "v_e", "v_d", "phi", "theta", "psi", "p", "q",
                  "r")
AIRCRAFT_GROUPS = ("mass", "cg", "propulsion", "aero")
# initial.<name>: the trimmed start's field it perturbs, (index), dimension, SI unit
INITIAL = {"latitude": ("lat", None, "angle", "rad"), "longitude": ("lon", None, "angle", "rad"),
           "altitude": ("h", None, "length", "m"),
           "v_north": ("v_ned", 0, "speed", "m/s"), "v_east": ("v_ned", 1, "speed", "m/s"),
           "v_down": ("v_ned", 2, "speed", "m/s"),
           "phi": ("euler", 0, "angle", "rad"), "theta": ("euler", 1, "angle", "rad"),
           "psi": ("euler", 2, "angle", "rad"),
           "p": ("rates", 0, "rate", "rad/s"), "q": ("rates", 1, "rate", "rad/s"),
           "r": ("rates", 2, "rate", "rad/s")}


@dataclass(frozen=True)
class LawCampaignSpec:
    """A parsed dispersion file of a scenario campaign (SI).  It answers what the campaign
    runner, its reports and plots ask a :class:`~flightdyn.campaign.spec.CampaignSpec`."""

    scenario: object                          # flightdyn.scenario.Scenario
    dispersions: tuple = ()
    metric_channels: tuple[str, ...] = DEFAULT_METRIC_CHANNELS
    criteria: tuple[Criterion, ...] = ()
    record_channels: tuple[str, ...] = ()
    record_every: int = 1
    envelopes: tuple[str, ...] = ()
    histograms: tuple[str, ...] = ()
    percentiles: tuple[float, ...] = DEFAULT_PERCENTILES
    relative_metrics: tuple[str, ...] = ()
    source: str = ""
    channel_names: tuple[str, ...] = ()
    channel_units: tuple[str, ...] = ()
    digest: str = ""                          # of the scenario's and the law's file text
    linear_metrics: tuple = ()
    noise: tuple = ()
    signals: tuple = ()
    inputs: tuple = ()
    fcs: object = None
    program: object = None

    @property
    def duration(self) -> float:
        return self.scenario.duration

    @property
    def dt(self) -> float:
        return self.scenario.dt

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def rows(self) -> int:
        """Recorded instants of a run: t = 0, every ``record_every`` steps."""
        return self.n_steps // self.record_every + 1

    @property
    def n_record_rows(self) -> int:
        return self.rows if self.record_channels else 0

    @property
    def metrics(self) -> tuple[str, ...]:
        names = [f"{c}_{s}" for c in self.metric_channels for s in STATISTICS]
        names += [f"{c}_final" for c in FINAL_CHANNELS if f"{c}_final" not in names]
        return tuple(names) + self.relative_metrics

    def channel_unit(self, channel: str) -> str:
        return self.channel_units[self.channel_names.index(channel)]

    def metric_unit(self, metric: str) -> str:
        return self.channel_unit(split_metric(metric)[0])

    def identity(self) -> dict:
        air = self.scenario.disturbances            # its own file, when the scenario names one
        return {"scenario": self.digest, "duration": self.duration, "dt": self.dt,
                **({"disturbances": _air_identity(air)} if air is not None else {}),
                "dispersions": [d.identity() for d in self.dispersions],
                "metric_channels": list(self.metric_channels),
                "relative_metrics": list(self.relative_metrics),
                "criteria": [[c.metric, c.low if math.isfinite(c.low) else None,
                              c.high if math.isfinite(c.high) else None]
                             for c in self.criteria],
                "record": {"channels": list(self.record_channels), "every": self.record_every}}


def scenario_path(name: str, file: str) -> Path:
    """``[run] scenario``: a file relative to the dispersion file, or a bundled check-case
    scenario by its name ("case13p1")."""
    from ..checkcase.cases import CHECKCASE_DIR
    path = Path(file).parent / name
    if not path.exists() and not Path(name).suffix and (CHECKCASE_DIR / f"{name}.toml").is_file():
        path = CHECKCASE_DIR / f"{name}.toml"
    return path


def parse_law_campaign(data: dict, aircraft, *, file: str, lines: dict, disturbances=None,
                       fcs=None) -> LawCampaignSpec:
    """A dispersion file with ``[run] scenario``: the scenario's control law flown per
    sample (module docstring)."""
    from ..fcs.daveml_law import law_channels_of
    from ..scenario import load_scenario
    from ..simulate_round import ROUND_OUTPUT_NAMES, ROUND_OUTPUT_UNITS, law_units
    for key in data:
        if key not in TABLES:
            raise InputError(f"[{key}] does not apply to a campaign of a scenario ([run] "
                             f"scenario); its tables are {', '.join(TABLES)}", file=file,
                             key=key, line=lines.get(key))
    if disturbances is not None or fcs is not None:
        raise InputError(f"--{'disturbances' if disturbances is not None else 'fcs'}: a "
                         "campaign of a scenario flies the scenario's own air and control "
                         "law", file=file)

    def sub(name):
        return Section(data.get(name, {}), name, file=file, lines=lines)

    run = sub("run")
    run.check_unknown(("scenario",))
    name = run.string("scenario", required=True)
    path = scenario_path(name, file)
    if not path.is_file():
        raise run.error("scenario", f"scenario file not found: {path}")
    scenario = load_scenario(path)
    if scenario.fcs is None or not scenario.earth.round:
        raise run.error("scenario", f"{path} has no DAVE-ML control law ([fcs] over a round "
                                    "Earth): a campaign of a scenario flies its law")
    if aircraft is not None and aircraft.name != scenario.aircraft.name:
        raise run.error("scenario", f"the scenario flies {scenario.aircraft.name!r}, not "
                                    f"{aircraft.name!r}: give that aircraft")
    aircraft = scenario.aircraft
    commands, states = law_channels_of(scenario.fcs)
    names = ROUND_OUTPUT_NAMES + commands + states
    units = ROUND_OUTPUT_UNITS + tuple(law_units(c) for c in commands) + ("m",) * len(states)
    unit_of = dict(zip(names, units))
    dispersions = tuple(_dispersions(sub("dispersions"), parameters(aircraft, scenario), (),
                                     aircraft))

    metrics_sec = sub("metrics")
    metrics_sec.check_unknown(("channels",))
    channels = list(_channel_list(metrics_sec, "channels", DEFAULT_METRIC_CHANNELS, names))
    crit_sec = sub("criteria")
    criteria, relative = [], []
    for metric in crit_sec.data:
        channel, stat = split_metric(metric)
        if channel not in names or stat not in STATISTICS:
            valid = [f"{c}_{s}" for c in names for s in STATISTICS]
            raise crit_sec.error(metric, f"unknown metric '{metric}'{closest(metric, valid)}; "
                                         "a metric is <channel>_<min|max|absmax|final>, or "
                                         "one of them relative to the start: h_min_change")
        if is_relative(metric):
            relative.append(metric)
        _criterion(crit_sec, metric, channel_dimension(channel, unit_of), criteria)
        if channel not in channels:
            channels.append(channel)

    rec = sub("record")
    rec.check_unknown(("channels", "every"))
    record_channels = tuple(_channel_list(rec, "channels", (), names))
    every = rec.data.get("every", scenario.save_every)
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise rec.error("every", f"'every' must be a positive integer (keep every N-th step), "
                                 f"got {every!r}")
    plots = sub("plots")
    plots.check_unknown(("envelopes", "histograms", "percentiles"))
    envelopes = tuple(_channel_list(plots, "envelopes", record_channels, names))
    for c in envelopes:
        if c not in record_channels:
            raise plots.error("envelopes", f"envelope of '{c}' needs the channel in [record] "
                                           "channels")
    histograms = plots.data.get("histograms", list(dict.fromkeys(c.metric for c in criteria)))
    if not isinstance(histograms, list) or not all(isinstance(h, str) for h in histograms):
        raise plots.error("histograms", "'histograms' must be a list of metric names")
    for h in histograms:
        channel, stat = split_metric(h)
        if channel not in names or stat not in STATISTICS:
            raise plots.error("histograms", f"unknown metric '{h}'")
        if channel not in channels:
            channels.append(channel)
        if is_relative(h) and h not in relative:
            relative.append(h)
    digest = hashlib.sha256(path.read_bytes() + Path(scenario.fcs.law).read_bytes())
    return LawCampaignSpec(scenario=scenario, dispersions=dispersions,
                           metric_channels=tuple(channels), criteria=tuple(criteria),
                           record_channels=record_channels, record_every=every,
                           envelopes=envelopes, histograms=tuple(histograms),
                           percentiles=percentiles(plots),
                           relative_metrics=tuple(dict.fromkeys(relative)), source=file,
                           channel_names=names, channel_units=units,
                           digest=digest.hexdigest()[:16])


def parameters(aircraft, scenario) -> dict:
    """The dispersible parameters of a scenario campaign: the aircraft's, the start's
    (``initial.*``) and the air's (``wind.*``, and ``turbulence.intensity`` and
    ``gust.<n>.*`` of the scenario's turbulence and gusts)."""
    from .air import air_parameters
    from .parameters import Parameter, catalog
    out = {n: p for n, p in catalog(aircraft, {}).items()
           if n.split(".")[0] in AIRCRAFT_GROUPS}
    for key, (_, _, dim, unit) in INITIAL.items():
        out[f"initial.{key}"] = Parameter(f"initial.{key}", dim, unit)
    out.update(air_parameters(_air(scenario)))
    return out


def _air(scenario):
    from ..disturbances import Disturbances
    return scenario.disturbances if scenario.disturbances is not None else Disturbances()


@dataclass(frozen=True)
class LawCampaign(Campaign):
    """A scenario campaign ready to run: ``nominal`` is the scenario's trimmed start,
    ``law`` the control law bound there (its command signals every sample shares)."""

    law: object = field(default=None, repr=False)

    @classmethod
    def create(cls, aircraft, spec: LawCampaignSpec, seed: int = 0) -> "LawCampaign":
        from ..scenario import bind_law, trim_start
        if not (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0):
            raise InputError(f"--seed must be a non-negative integer, got {seed!r}")
        sc = spec.scenario
        try:
            start = trim_start(sc) if sc.trim is not None else sc.start
        except FlightdynError as exc:
            raise FlightdynError(f"the nominal aircraft does not trim at the scenario's "
                                 f"start: {exc}") from None
        from ..simulate_round import air_parameters
        P, _ = air_parameters(sc.aircraft, start, sc.earth, sc.disturbances, sc.dt)
        law = bind_law(sc, start)
        law.check_step(sc.dt)
        return cls(sc.aircraft, spec, seed, start, P, law)


@dataclass
class LawChunk:
    """A chunk's samples drawn, trimmed, their laws bound and starts perturbed."""

    start: int
    stop: int
    columns: dict
    status: np.ndarray
    message: np.ndarray
    aircraft: list
    P: np.ndarray
    X0: np.ndarray
    L: np.ndarray
    base: np.ndarray


def prepare_law_chunk(campaign: LawCampaign, start: int, stop: int) -> LawChunk:
    """The Python half of a chunk: draws, per-sample aircraft, air, trims, laws, starts."""
    from .air import AIR_GROUPS, nominal_air_value, sample_air, sample_seed
    from .parameters import aircraft_problem, nominal_aircraft_value, sample_aircraft
    from ..scenario import bind_law
    from ..simulate_round import air_parameters, airspeed_at, initial_state
    from ..trim_round import trim_round
    spec, ac, seed = campaign.spec, campaign.aircraft, campaign.seed
    sc, law0 = spec.scenario, campaign.law
    count = stop - start
    by_name = {d.name: d for d in spec.dispersions}
    draws = {n: d.draws(seed, start, count) for n, d in by_name.items()}
    air = _air(sc)
    values, tables = {}, {}               # a table keeps its draw (factor, offset) as column
    for n, d in by_name.items():
        group = n.split(".")[0]
        if group in AIRCRAFT_GROUPS:
            nominal = nominal_aircraft_value(ac, n)
            if np.ndim(nominal) == 0:
                values[n] = d.values(nominal, draws[n])
            else:
                values[n], tables[n] = draws[n], nominal
        elif group in AIR_GROUPS:
            values[n] = d.values(nominal_air_value(air, n), draws[n])
    columns = dict(values)
    air_names = [n for n in values if n.split(".")[0] in AIR_GROUPS]
    seeds = np.zeros(count, dtype=np.int64)
    if air.turbulence is not None:            # every sample its own turbulence record
        seeds = np.array([sample_seed(air.turbulence.seed, seed, start + i)
                          for i in range(count)], dtype=np.int64)
        columns["turbulence.seed"] = seeds
    # a dispersed intensity scales the sigmas of the nominal start's airspeed and altitude
    nominal_speed = (airspeed_at(campaign.nominal, sc.earth, campaign.P_nominal)
                     if "turbulence.intensity" in values else 0.0)
    initial = {n: np.full(count, np.nan) for n in by_name if n.startswith("initial.")}
    status = np.array(["ok"] * count, dtype=object)
    message = np.array([""] * count, dtype=object)
    trims = np.full((count, len(TRIM_COLUMNS)), np.nan)
    n_x = 14 + len(law0.states)
    P = [campaign.P_nominal] * count
    X0 = np.zeros((count, n_x))
    L = np.zeros((count, len(law0.L)))
    base = np.zeros((count, len(law0.base)))
    aircraft = [ac] * count
    for i in range(count):
        ac_vals = {n: (by_name[n].values(tables[n], v[i]) if n in tables else v[i])
                   for n, v in values.items() if n.split(".")[0] in AIRCRAFT_GROUPS}
        air_vals = {n: values[n][i] for n in air_names}
        wind_vals = {n: v for n, v in air_vals.items() if n.startswith("wind.")}
        try:
            ac_i = sample_aircraft(ac, ac_vals) if ac_vals else ac
            problem = aircraft_problem(ac_i)
        except (ValueError, FlightdynError) as exc:
            problem = str(exc)
        if problem:
            status[i], message[i] = "invalid", problem
            continue
        aircraft[i] = ac_i
        air_i = sc.disturbances
        if air_vals or air.turbulence is not None:
            air_i = sample_air(air, air_vals, seeds[i], speed=nominal_speed,
                               altitude=campaign.nominal.h, span=ac.geometry.b)
        try:
            if ac_i is ac and not wind_vals:
                start_i, law = campaign.nominal, law0
            else:
                start_i = sc.start
                if sc.trim is not None:
                    start_i = trim_round(ac_i, sc.start, sc.earth, free=sc.trim.free,
                                         disturbances=air_i)
                law = bind_law(sc.with_changes(aircraft=ac_i, disturbances=air_i), start_i)
        except FlightdynError as exc:
            status[i], message[i] = "trim_failed", str(exc)
            continue
        trims[i] = _trim_row(start_i, sc, ac_i, air_i)
        P[i] = air_parameters(ac_i, start_i, sc.earth, air_i, sc.dt)[0]
        flown = _perturb(start_i, by_name, draws, i, initial)
        X0[i, :14] = initial_state(flown, sc.earth)
        L[i], base[i] = law.L, law.base
    columns.update(initial)
    for j, name in enumerate(TRIM_COLUMNS):
        columns[f"trim.{name}"] = trims[:, j]
    width = max(len(p) for p in P)            # with and without an air block behind
    P = np.array([np.pad(p, (0, width - len(p))) for p in P])
    return LawChunk(start, stop, columns, status, message, aircraft, P, X0, L, base)


def _trim_row(start, sc, aircraft, air):
    """The trim columns (alpha, theta, phi, da, de, dr, dT) of a sample's start (in the
    steady part of its air)."""
    from ..simulate_round import air_parameters, initial_state
    from ..dynamics import round_earth as re_
    P, _ = air_parameters(aircraft, start, sc.earth, None if air is None else air.steady())
    aux = np.empty((1, re_.N_AUX))
    re_.outputs_at(initial_state(start, sc.earth)[None, :],
                   np.asarray(start.controls, float)[None, :], P, sc.earth.pack(),
                   np.empty((1, re_.N_STATE)), aux)
    return (aux[0, re_.R_ALPHA], start.euler[1], start.euler[0], *start.controls)


def _perturb(start, by_name, draws, i, cols):
    """Sample i's start: the trimmed ``start`` with its ``initial.*`` dispersions applied
    (recorded in ``cols``)."""
    changes = {}
    for key, (attr, index, _, _) in INITIAL.items():
        d = by_name.get(f"initial.{key}")
        if d is None:
            continue
        current = changes.get(attr, getattr(start, attr))
        nominal = current if index is None else current[index]
        value = float(d.values(nominal, draws[d.name][i]))
        cols[d.name][i] = value
        if index is None:
            changes[attr] = value
        else:
            vec = list(current)
            vec[index] = value
            changes[attr] = tuple(vec)
    return start.replace(**changes) if changes else start


def fly_law_chunk(campaign: LawCampaign, prep: LawChunk, run, parallel: bool):
    """The samples ``run`` of a prepared chunk through the law batch kernel: (times (rows,),
    channel data (len(run), rows, channels) NaN after a stop, status codes, steps done)."""
    from ..dynamics import round_fcs as rf
    from ..simulate_round import outputs
    spec = campaign.spec
    sc, law = spec.scenario, campaign.law
    n, every = spec.n_steps, spec.record_every
    t_k = np.arange(n) * sc.dt
    stages = np.append(np.column_stack([t_k, t_k + 0.5 * sc.dt,
                                        t_k + sc.dt - 1e-9 * sc.dt]).ravel(), n * sc.dt)
    delta = law.command_delta(stages)
    E = sc.earth.pack()
    states, controls, status, steps = rf.run_batch_law(
        prep.P[run], E, prep.X0[run], prep.L[run], prep.base[run], delta, dt=sc.dt,
        n_steps=n, save_every=every, parallel=parallel)
    rows = spec.rows
    idx = np.arange(rows) * every
    data = np.full((len(run), rows, len(spec.channel_names)), np.nan)
    for r, i in enumerate(run):
        ok = np.all(np.isfinite(states[r]), axis=1)
        m = rows if ok.all() else int(np.argmin(ok))
        if m == 0:
            continue
        out = outputs(prep.aircraft[i], sc.earth, states[r, :m, :14], controls[r, :m],
                      prep.P[i], E)
        data[r, :m] = np.column_stack([out, prep.base[i] + delta[3 * idx[:m]],
                                       states[r, :m, 14:]])
    return idx * sc.dt, data, status, steps


def simulate_law_chunk(campaign: LawCampaign, prep: LawChunk, *,
                       parallel: bool = True) -> ChunkResult:
    """The compiled half of a chunk: the law batch kernel, metrics, criteria, histories."""
    from ..dynamics.batch import STATUS_NAMES
    from .metrics import evaluate_criteria
    spec = campaign.spec
    start, stop, count = prep.start, prep.stop, prep.stop - prep.start
    status, message = prep.status.copy(), prep.message.copy()
    run = np.flatnonzero(status == "ok")
    metrics = {m: np.full(count, np.nan) for m in spec.metrics}
    t_end = np.full(count, np.nan)
    histories = None
    if len(run):
        times, data, codes, steps = fly_law_chunk(campaign, prep, run, parallel)
        for name, v in law_metrics(spec, data).items():
            metrics[name][run] = v
        t_end[run] = steps * spec.dt
        status[run] = [STATUS_NAMES[int(s)] for s in codes]
        for j in np.flatnonzero(codes != 0):
            message[run[j]] = ("stopped at t_end: the state became NaN or infinite; the "
                               "metrics cover the recorded instants before")
        if spec.record_channels:
            pick = [spec.channel_names.index(c) for c in spec.record_channels]
            histories = {"sample": np.repeat(np.arange(start, stop)[run], len(times)),
                         "time": np.tile(times, len(run))}
            for c, k in zip(spec.record_channels, pick):
                histories[c] = data[:, :, k].ravel()
    ok = status == "ok"
    columns = {"sample": np.arange(start, stop, dtype=np.int64),
               "status": status.astype(str), "message": message.astype(str),
               "t_end": t_end, **prep.columns, **metrics}
    columns.update(evaluate_criteria(spec, metrics, ok))
    return ChunkResult(start, stop, columns, histories)


def law_metrics(spec: LawCampaignSpec, data: np.ndarray) -> dict:
    """Metric name -> values (one per run of ``data``, (runs, rows, channels)) over the
    finite recorded rows; ``_change`` metrics relative to the first row."""
    from .metrics import statistic
    out = {}
    with np.errstate(invalid="ignore"):
        for name in spec.metrics:
            channel, stat = split_metric(name)
            v = data[:, :, spec.channel_names.index(channel)]
            finite = np.isfinite(v)
            last = np.where(finite.any(axis=1), finite.sum(axis=1) - 1, 0)
            x0 = v[:, 0] if is_relative(name) else 0.0
            lo = np.where(finite, v, np.inf).min(axis=1)
            hi = np.where(finite, v, -np.inf).max(axis=1)
            lo, hi = np.where(np.isfinite(lo), lo, np.nan), np.where(np.isfinite(hi), hi, np.nan)
            out[name] = statistic(stat, lo, hi, v[np.arange(len(v)), last], x0)
    return out


def replay_law(campaign: LawCampaign, sample: int):
    """(time history, summary row) of sample ``sample``: every channel at the campaign's
    recorded instants, flown alone through the same kernel, and its summary columns."""
    from ..campaign.runner import CampaignError
    from ..dynamics.batch import STATUS_NAMES
    from ..simulate import TimeHistory
    from .replay import _plain
    spec = campaign.spec
    prep = prepare_law_chunk(campaign, sample, sample + 1)
    if prep.status[0] != "ok":
        raise CampaignError(f"sample {sample} does not fly: {prep.status[0]}: "
                            f"{prep.message[0]}")
    times, data, codes, steps = fly_law_chunk(campaign, prep, np.array([0]), False)
    rows = int(np.isfinite(data[0]).all(axis=1).sum())
    row = simulate_law_chunk(campaign, prep, parallel=False).columns
    summary = {k: _plain(v[0]) for k, v in row.items()}
    meta = {"aircraft": campaign.aircraft.name, "campaign": spec.source,
            "scenario": str(spec.scenario.path), "seed": campaign.seed, "sample": sample,
            "duration": spec.duration, "dt": spec.dt, "integrator": "RK4",
            "record_every": spec.record_every, "fcs": campaign.law.describe(),
            "summary": summary}
    history = TimeHistory(times[:rows], spec.channel_names, spec.channel_units,
                          data[0, :rows], meta, STATUS_NAMES[int(codes[0])],
                          summary["message"])
    return history, summary


__all__ = ["LawCampaign", "LawCampaignSpec", "fly_law_chunk", "parse_law_campaign",
           "prepare_law_chunk", "replay_law", "simulate_law_chunk"]
