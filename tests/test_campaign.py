"""Monte Carlo campaigns in-process: seeding independent of chunking, a campaign's run i is
the single-trajectory simulation of sample i's aircraft, resume after interruption, manifest
checks, CG transfer and sensor noise, and clear dispersion-file errors through the CLI."""

import dataclasses
import json
import math
import os
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import flightdyn as fd
from flightdyn import cli
from flightdyn.campaign import (Campaign, CampaignError, load_campaign, parse_campaign,
                                run_campaign, uniforms)
from flightdyn.campaign.dispersions import Distribution, standard_normals
from flightdyn.campaign.parameters import cg_transfer, sample_aircraft
from flightdyn.campaign.runner import chunk_ranges
from flightdyn.dynamics.state import STATE_NAMES
from flightdyn.errors import InputError

CAMPAIGN = """
[run]
speed = "176ft/s"
altitude = "1000ft"
duration = "3s"
dt = "0.01s"
trim = "{trim}"
inputs = ["doublet:de:amp=2deg,start=0.5,width=0.5", "step:da:amp=2deg,start=1.5"]

[dispersions.mass]
mass = {{ dist = "normal", sigma = 0.03, apply = "scale" }}
Iyy = {{ dist = "uniform", low = 0.9, high = 1.1, apply = "scale" }}
[dispersions.cg]
x = {{ dist = "truncnormal", sigma = "0.2ft", low = "-0.5ft", high = "0.5ft" }}
[dispersions.aero]
Cm_alpha = {{ dist = "normal", sigma = 0.1, apply = "scale" }}
Cl_p = {{ dist = "normal", sigma = 0.02 }}
[dispersions.condition]
speed = {{ dist = "uniform", low = "-3ft/s", high = "3ft/s" }}
[dispersions.initial]
q = {{ dist = "normal", sigma = "1deg/s" }}
alpha = {{ dist = "normal", sigma = "0.5deg" }}
[dispersions.controls]
de = {{ dist = "normal", sigma = "0.2deg" }}
[dispersions.input.1]
amp = {{ dist = "uniform", low = 0.5, high = 1.5, apply = "scale" }}
start = {{ dist = "uniform", low = "-0.2s", high = "0.2s" }}

[noise]
alpha = "0.2deg"

[metrics]
channels = ["alpha", "n_z", "q", "phi"]

[criteria]
alpha_max = {{ max = "4deg" }}
n_z_min = {{ min = 0.5 }}

[record]
channels = ["alpha", "q"]
every = 10

[plots]
envelopes = ["alpha"]
histograms = ["alpha_max"]
"""


@pytest.fixture(scope="module")
def dispersion_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("disp") / "campaign.toml"
    path.write_text(CAMPAIGN.format(trim="per_sample"))
    return path


@pytest.fixture(scope="module")
def campaign(navion, dispersion_file):
    return Campaign.create(navion, load_campaign(dispersion_file, navion), seed=7)


def summary(directory):
    return pq.read_table(Path(directory) / "summary.parquet")


def history(directory):
    files = sorted((Path(directory) / "histories").glob("history-*.parquet"))
    return pq.read_table(files[0]).schema, [pq.read_table(f) for f in files]


# -- seeding ------------------------------------------------------------------------------
def test_streams_do_not_depend_on_chunking():
    whole = uniforms(11, "aero.Cm_alpha", 0, 1000)
    pieces = np.concatenate([uniforms(11, "aero.Cm_alpha", a, b - a)
                             for a, b in [(0, 3), (3, 4), (4, 257), (257, 1000)]])
    assert np.array_equal(whole, pieces)
    assert 0.0 < whole.min() and whole.max() < 1.0
    other = uniforms(11, "aero.Cm_q", 0, 1000)
    assert abs(np.corrcoef(whole, other)[0, 1]) < 0.1          # independent streams
    assert not np.array_equal(whole, uniforms(12, "aero.Cm_alpha", 0, 1000))


def test_distributions_have_their_moments_and_bounds():
    u = uniforms(3, "x", 0, 200_000)
    z = Distribution("normal", mean=2.0, sigma=0.5).from_uniform(u)
    assert abs(z.mean() - 2.0) < 4 * 0.5 / math.sqrt(len(z))
    assert abs(z.std() - 0.5) < 0.01
    t = Distribution("truncnormal", mean=0.0, sigma=1.0, low=-0.5, high=2.0).from_uniform(u)
    assert t.min() >= -0.5 and t.max() <= 2.0
    # mean of a standard normal truncated to [a, b]: (phi(a) - phi(b)) / (Phi(b) - Phi(a))
    phi = lambda x: math.exp(-x * x / 2) / math.sqrt(2 * math.pi)      # noqa: E731
    Phi = lambda x: 0.5 * (1 + math.erf(x / math.sqrt(2)))             # noqa: E731
    expected = (phi(-0.5) - phi(2.0)) / (Phi(2.0) - Phi(-0.5))
    assert abs(t.mean() - expected) < 0.005
    v = Distribution("uniform", low=-1.0, high=3.0).from_uniform(u)
    assert v.min() >= -1.0 and v.max() <= 3.0 and abs(v.mean() - 1.0) < 0.01


def test_chunk_ranges_fill_the_gaps():
    assert chunk_ranges(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_ranges(10, 3, [(0, 4), (6, 8)]) == [(4, 6), (8, 10)]
    assert chunk_ranges(5, 2, [(0, 7)]) == []


# -- the campaign is the single-trajectory simulation of each sample -------------------
def test_run_i_is_the_simulation_of_sample_i(campaign, tmp_path):
    """Rebuild samples from their Parquet row (drawn parameters), trim, perturb and simulate
    them with flightdyn.simulate: the metrics agree to 1e-12."""
    run_campaign(campaign, 6, tmp_path, chunk_size=6, plots=False)
    rows = summary(tmp_path).to_pylist()
    base = campaign.aircraft
    for row in rows[:3]:
        assert row["status"] == "ok"
        values = {k: row[k] for k in ("mass.mass", "mass.Iyy", "cg.x", "aero.Cm_alpha",
                                      "aero.Cl_p")}
        ac = sample_aircraft(base, values)
        tp = fd.trim(ac, fd.Condition(speed=row["condition.speed"], altitude=1000 * 0.3048))
        x = tp.state.copy()
        vt = np.linalg.norm(x[:3])
        x[:3] = fd.dynamics.state.state_from_air_data(vt, row["initial.alpha"], 0.0)[:3]
        x[STATE_NAMES.index("q")] = row["initial.q"]
        c = tp.controls.copy()
        c[1] = row["controls.de"]
        signals = [fd.Multistep("de", amp=row["input.1.amp"], start=row["input.1.start"],
                                width=0.5), fd.parse_signal("step:da:amp=2deg,start=1.5")]
        hist = fd.simulate(ac, fd.InitialState(x, c), signals, 3.0, integrator=fd.RK4(dt=0.01))
        for name in ("alpha_max", "alpha_min", "n_z_min", "n_z_max", "q_absmax", "phi_final"):
            channel, stat = name.rsplit("_", 1)
            v = hist[channel]
            want = {"max": v.max(), "min": v.min(), "absmax": np.abs(v).max(),
                    "final": v[-1]}[stat]
            assert row[name] == pytest.approx(want, rel=1e-12, abs=1e-12), name
        assert row["trim.de"] == pytest.approx(tp.controls[1], abs=1e-15)
        assert row["pass_alpha_max"] == (row["alpha_max"] <= math.radians(4))
        assert row["pass"] == (row["pass_alpha_max"] and row["pass_n_z_min"])


def test_nominal_trim_mode_perturbs_the_nominal_trim(navion, tmp_path):
    path = tmp_path / "nominal.toml"
    path.write_text(CAMPAIGN.format(trim="nominal"))
    camp = Campaign.create(navion, load_campaign(path, navion), seed=7)
    run_campaign(camp, 4, tmp_path / "out", plots=False)
    t = summary(tmp_path / "out")
    assert len(set(t.column("trim.de").to_pylist())) == 1       # one trim for all
    assert t.column("trim.de")[0].as_py() == pytest.approx(camp.nominal.controls[1], abs=0)
    assert len(set(t.column("alpha_max").to_pylist())) == 4


# -- reproducibility, resume, manifest -------------------------------------------------
def test_chunking_does_not_change_results(campaign, tmp_path):
    a = run_campaign(campaign, 23, tmp_path / "a", chunk_size=23, plots=False)
    b = run_campaign(campaign, 23, tmp_path / "b", chunk_size=5, plots=False)
    assert (a.chunks_run, b.chunks_run) == (1, 5)
    assert summary(tmp_path / "a").equals(summary(tmp_path / "b"))
    ha = pq.read_table(tmp_path / "a" / "histories")
    hb = pq.read_table(tmp_path / "b" / "histories")
    assert ha.sort_by([("sample", "ascending"), ("time", "ascending")]).equals(
        hb.sort_by([("sample", "ascending"), ("time", "ascending")]))


def test_resume_after_interruption_gives_the_uninterrupted_result(campaign, tmp_path):
    whole = tmp_path / "whole"
    run_campaign(campaign, 20, whole, chunk_size=4, plots=False)
    part = tmp_path / "part"

    def interrupt(done, n, seconds):
        if done >= 8:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, 20, part, chunk_size=4, progress=interrupt, plots=False)
    chunks = sorted((part / "chunks").iterdir())
    assert len(chunks) == 2 and not (part / "summary.parquet").exists()
    stamps = {p.name: p.stat().st_mtime_ns for p in chunks}
    (part / "chunks" / ".summary-0000000008-0000000012.parquet.x1.tmp").write_bytes(b"junk")
    res = run_campaign(campaign, 20, part, chunk_size=4, plots=False)
    assert (res.chunks_skipped, res.chunks_run) == (2, 3)
    assert all((part / "chunks" / k).stat().st_mtime_ns == v for k, v in stamps.items())
    assert summary(part).equals(summary(whole))
    # extending the finished campaign computes only the new samples
    more = run_campaign(campaign, 26, part, chunk_size=4, plots=False)
    assert (more.chunks_skipped, more.chunks_run) == (5, 2)
    fresh = run_campaign(campaign, 26, tmp_path / "fresh", chunk_size=13, plots=False)
    assert summary(part).equals(summary(tmp_path / "fresh"))
    assert fresh.n == 26


def test_other_campaign_in_the_same_directory_is_an_error(navion, campaign, tmp_path,
                                                          dispersion_file):
    run_campaign(campaign, 3, tmp_path, plots=False)
    other_seed = dataclasses.replace(campaign, seed=8)
    with pytest.raises(CampaignError, match="seed 7"):
        run_campaign(other_seed, 3, tmp_path, plots=False)
    text = dispersion_file.read_text().replace('sigma = 0.1, apply = "scale"',
                                               'sigma = 0.2, apply = "scale"')
    path = tmp_path / "changed.toml"
    path.write_text(text)
    changed = Campaign.create(navion, load_campaign(path, navion), seed=7)
    with pytest.raises(CampaignError, match="different dispersion file"):
        run_campaign(changed, 3, tmp_path, plots=False)


def test_outputs_plots_report_and_noise(campaign, tmp_path):
    res = run_campaign(campaign, 40, tmp_path, chunk_size=16)
    report = json.loads((tmp_path / "report.json").read_text())
    t = summary(tmp_path)
    assert report["n"] == 40 and report["passed"] == sum(t.column("pass").to_pylist())
    lo, hi = report["pass_rate_95"]
    assert lo <= report["pass_rate"] <= hi
    for name in ("hist_alpha_max.png", "envelope_alpha.png"):
        png = tmp_path / "plots" / name
        assert png in res.files and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pq.read_schema(tmp_path / "summary.parquet").field("alpha_max").metadata[b"unit"] == b"rad"
    # Recorded alpha carries the noise: noisy - clean has the file's sigma; q carries none.
    h = pq.read_table(tmp_path / "histories").sort_by([("sample", "ascending"),
                                                     ("time", "ascending")])
    rows = 3 * 100 // 10 + 1
    clean = np.empty(len(h))
    q_diff = []
    for row in t.to_pylist():
        i = row["sample"]
        z = standard_normals(campaign.seed, "noise.alpha", i * rows, rows)
        alpha = np.asarray(h.column("alpha"))[i * rows:(i + 1) * rows]
        clean[i * rows:(i + 1) * rows] = alpha - math.radians(0.2) * z
        q_diff.append(np.asarray(h.column("q"))[i * rows] - row["initial.q"])
    resid = np.asarray(h.column("alpha")) - clean
    assert abs(np.std(resid) / math.radians(0.2) - 1) < 0.1
    assert np.max(np.abs(q_diff)) == 0.0                        # q at t = 0 is the drawn q


def test_cg_shift_transfers_moments_and_moves_sensors(navion):
    """At alpha = beta = 0 the wind, stability and body axes coincide: the pitching moment
    about a CG moved forward by dx changes by -dx/cbar CL (+ dz/cbar CD for dz), exactly."""
    d = (0.12, 0.0, 0.05)
    moved = sample_aircraft(navion, {"cg.x": d[0], "cg.z": d[2]})
    cbar = navion.geometry.cbar
    for alpha, q, de in ((0.0, 0.0, 0.0), (0.0, 0.2, -0.05)):
        args = dict(alpha=alpha, beta=0.0, vt=53.6, p=0.0, q=q, r=0.0,
                    controls=np.array([0.0, de, 0.0, 0.0]), rho=1.2, mach=0.16,
                    b=navion.geometry.b, cbar=cbar)
        c0 = navion.aero.evaluate(**args).value
        c1 = moved.aero.evaluate(**args).value
        cd, cl = c0[0], c0[2]
        assert c1[4] - c0[4] == pytest.approx((d[2] * cd - d[0] * cl) / cbar, abs=1e-14)
        assert c1[[0, 1, 2, 3, 5]] == pytest.approx(c0[[0, 1, 2, 3, 5]], abs=1e-15)
    assert moved.sensors.accelerometer == pytest.approx(
        tuple(a - s for a, s in zip(navion.sensors.accelerometer, d)))
    get = navion.aero.get
    assert moved.aero.get("Cm_alpha") == pytest.approx(
        get("Cm_alpha") + (d[2] * get("CD_alpha") - d[0] * get("CL_alpha")) / cbar, rel=1e-15)
    # a forward CG needs more up-elevator to trim
    cond = fd.Condition(speed=53.6448)
    assert fd.trim(moved, cond).controls[1] < fd.trim(navion, cond).controls[1]
    assert cg_transfer(navion.aero, (0.0, 0.0, 0.0), 1.0, 1.0) is navion.aero


# -- dispersion-file errors -------------------------------------------------------------
BAD = [
    ('[dispersions.aero]\nCm_alfa = { dist = "normal", sigma = 0.1 }',
     "unknown parameter 'aero.Cm_alfa' (did you mean 'aero.Cm_alpha'?)"),
    ('[dispersions.mass]\nIxx = { dist = "gaussian", sigma = 0.1 }',
     "unknown distribution 'gaussian'"),
    ('[dispersions.mass]\nIxx = { dist = "normal", sigma = -0.1, apply = "scale" }',
     "sigma of 'mass.Ixx' must be >= 0"),
    ('[dispersions.initial]\nq = { dist = "uniform", low = "1deg/s", high = "-1deg/s" }',
     "low must be below high"),
    ('[dispersions.initial]\nq = { dist = "normal", sgima = "1deg/s" }',
     "unknown key 'sgima' in the distribution of 'initial.q' (did you mean 'sigma'?)"),
    ('[dispersions.initial]\nq = { dist = "normal", sigma = "1deg" }',
     "has a unit of angle, expected rate"),
    ('[dispersions.initial]\nq = { dist = "normal", sigma = 1, low = 0 }',
     "use truncnormal for a bounded normal"),
    ('[dispersions.aero]\nCL_q = { dist = "normal", sigma = 0.1, apply = "scale" }',
     "scaling it does nothing"),
    ('[critera]\n', "unknown table [critera] (did you mean 'criteria'?)"),
    ('[criteria]\nalpha_mx = { max = "10deg" }', "unknown metric 'alpha_mx'"),
    ('[noise]\nq = "0.1deg/s"', "noise on 'q' needs the channel in [record] channels"),
]


@pytest.mark.parametrize("extra, message", BAD)
def test_dispersion_errors_are_clear_through_the_cli(tmp_path, capsys, extra, message):
    path = tmp_path / "bad.toml"
    path.write_text('[run]\nspeed = "176ft/s"\nduration = "1s"\n' + extra + "\n")
    code = cli.main(["montecarlo", "navion", "--dispersions", str(path), "--n", "2",
                     "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and str(path) in err
    assert not (tmp_path / "out").exists()


def test_error_names_the_line(navion, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[run]\nspeed = 50\n\n[dispersions.mass]\nmass = { dist = "normal", '
                    'sigma = 0.1, apply = "scale" }\nIzz = { dist = "normal", sigma = -2 }\n')
    with pytest.raises(InputError) as exc:
        load_campaign(path, navion)
    assert exc.value.line == 6 and exc.value.key == "dispersions.mass.Izz.sigma"


def test_cli_runs_and_resumes(tmp_path, dispersion_file, capsys):
    def args(seed):
        return ["montecarlo", "navion", "--dispersions", str(dispersion_file), "--n", "12",
                "--seed", str(seed), "-o", str(tmp_path), "--chunk-size", "5", "--no-plots"]
    assert cli.main(args(7)) == 0
    out = capsys.readouterr().out
    assert "12 runs" in out and "passed" in out
    assert cli.main(args(7)) == 0
    assert "3 chunks resumed" in capsys.readouterr().out
    assert cli.main(args(8)) == 2
    assert "holds another campaign" in capsys.readouterr().err
    assert os.path.exists(tmp_path / "manifest.json")


def test_shipped_dispersion_files_run(navion, tmp_path):
    root = Path(__file__).parent.parent
    for path in (root / "examples" / "dispersions_navion.toml",
                 root / "bench" / "dispersions_summary.toml"):
        camp = Campaign.create(navion, load_campaign(path, navion), seed=1)
        res = run_campaign(camp, 3, tmp_path / path.stem, plots=False)
        assert res.counts == {"ok": 3}


def test_table_model_scale_factors_and_cg(tmp_path):
    """A table model's tables are named parameters: the column holds the scale factor, and
    the run equals a simulation of the table model with that table scaled (and the CG
    moved: the transfer acts on the tables)."""
    from flightdyn.bundled import bundled_aircraft
    ac = fd.load_aircraft(bundled_aircraft()["navion_tables"])
    spec = parse_campaign({"run": {"speed": 53.6448, "duration": 2.0,
                                   "inputs": ["doublet:de:amp=2deg,start=0.5,width=0.5"]},
                           "dispersions": {"aero": {"Cm_q": {"dist": "uniform", "low": 0.8,
                                                             "high": 1.2, "apply": "scale"}},
                                           "cg": {"x": {"dist": "normal", "sigma": 0.05}}},
                           "metrics": {"channels": ["q"]}}, ac)
    run_campaign(Campaign.create(ac, spec, seed=3), 2, tmp_path, plots=False)
    row = summary(tmp_path).to_pylist()[1]
    inner = ac.aero.inner
    tables = {**inner.tables, "Cm_q": inner.table("Cm_q") * row["aero.Cm_q"]}
    scaled = ac.with_changes(aero=dataclasses.replace(
        ac.aero, inner=dataclasses.replace(inner, tables=tables)))
    moved = sample_aircraft(scaled, {"cg.x": row["cg.x"]})
    assert 0.8 <= row["aero.Cm_q"] <= 1.2
    hist = fd.simulate(moved, fd.trim(moved, fd.Condition(speed=53.6448)),
                       [fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=0.5")], 2.0)
    assert row["q_max"] == pytest.approx(hist["q"].max(), rel=1e-12)
    assert row["q_min"] == pytest.approx(hist["q"].min(), rel=1e-12)


def test_parse_rejects_glider_gamma(navion):
    with pytest.raises(InputError, match="needs a flight-path angle"):
        parse_campaign({"run": {"speed": 50.0},
                        "dispersions": {"condition": {"gamma": {"dist": "normal",
                                                                "sigma": 0.01}}}}, navion)
