"""Monte Carlo as an engineer uses it: finished results are never dropped, criteria relative
to the start of a run, the failing samples listed with their reasons, and the aerodynamic
table's range checked in campaigns and trims as simulate checks it."""

import json
import math
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest

import flightdyn as fd
from flightdyn import cli
from flightdyn.aero import TableAxis, tabulate
from flightdyn.campaign import Campaign, parse_campaign, run_campaign
from flightdyn.errors import InputError, SimulationError, TrimError
from flightdyn.units import FT

RELATIVE = """
[run]
speed = "176ft/s"
altitude = "1000ft"
duration = "4s"
dt = "0.01s"
inputs = ["doublet:de:amp=3deg,start=0.5,width=1", "step:da:amp=3deg,start=1"]

[dispersions.condition]
altitude = { dist = "normal", sigma = "300ft" }
[dispersions.aero]
Cm_alpha = { dist = "normal", sigma = 0.2, apply = "scale" }

[criteria]
h_min_change = { min = "-16ft" }
psi_absmax_change = { max = "5.2deg" }
alpha_max = { max = "3.5deg" }
"""


@pytest.fixture(scope="module")
def relative_run(navion, tmp_path_factory):
    spec = parse_campaign(tomllib.loads(RELATIVE), navion)
    directory = tmp_path_factory.mktemp("relative")
    camp = Campaign.create(navion, spec, seed=3)
    return camp, run_campaign(camp, 24, directory, chunk_size=8, plots=True), directory


def test_relative_criteria_measure_from_the_start(relative_run):
    camp, res, directory = relative_run
    t = pq.read_table(directory / "summary.parquet").to_pydict()
    h0 = np.array(t["condition.altitude"])          # each sample starts at its altitude
    np.testing.assert_allclose(t["h_min_change"], np.array(t["h_min"]) - h0, rtol=0, atol=1e-9)
    assert max(t["h_min_change"]) <= 0.0 and np.ptp(h0) > 100 * FT
    # the start heading is 0: the largest heading change is the largest |psi|
    np.testing.assert_allclose(t["psi_absmax_change"], t["psi_absmax"], rtol=0, atol=1e-12)
    passed = ((np.array(t["h_min_change"]) >= -16 * FT)
              & (np.array(t["psi_absmax_change"]) <= math.radians(5.2))
              & (np.array(t["alpha_max"]) <= math.radians(3.5)))
    assert list(passed) == t["pass"]
    assert 0 < sum(passed) < 24                      # the limits cut through the population
    assert (directory / "plots" / "hist_h_min_change.png").exists()


def test_report_lists_every_failing_sample_and_why(relative_run):
    camp, res, directory = relative_run
    report = json.loads((directory / "report.json").read_text())
    t = pq.read_table(directory / "summary.parquet").to_pydict()
    failing = [i for i, p in zip(t["sample"], t["pass"]) if not p]
    f = report["failures"]
    assert f["count"] == len(failing) == f["listed"] == 24 - res.passed
    assert [s["sample"] for s in f["samples"]] == failing
    for s in f["samples"]:
        i = s["sample"]
        named = {r.split(" = ")[0] for r in s["reasons"]}
        expected = {m for m in ("h_min_change", "psi_absmax_change", "alpha_max")
                    if not t[f"pass_{m}"][i]}
        assert named == expected, (i, s["reasons"])


def test_a_smaller_n_never_drops_finished_results(relative_run, tmp_path, capsys):
    camp, res, directory = relative_run
    again = run_campaign(camp, 8, directory, chunk_size=8, plots=False)
    assert again.n == 24 and again.requested == 8 and again.chunks_run == 0
    assert pq.read_table(directory / "summary.parquet").num_rows == 24
    report = json.loads((directory / "report.json").read_text())
    assert report["n"] == 24 and report["n_requested"] == 8 and "kept" in report
    assert report["passed"] == res.passed


def test_the_cli_says_what_was_kept(navion, tmp_path, capsys):
    disp = tmp_path / "d.toml"
    disp.write_text(RELATIVE)
    base = ["montecarlo", "navion", "--dispersions", str(disp), "--seed", "3", "-o",
            str(tmp_path / "mc"), "--chunk-size", "4", "--no-plots"]
    assert cli.main(base + ["--n", "8"]) == 0
    capsys.readouterr()
    assert cli.main(base + ["--n", "4"]) == 0
    out = capsys.readouterr().out
    assert "8 samples were already finished" in out and "keep all 8" in out
    assert "failing samples and why each failed" in out


def test_relative_metric_errors(navion):
    with pytest.raises(InputError, match="changes from the start are kept for"):
        parse_campaign(tomllib.loads(RELATIVE.replace("psi_absmax_change", "n_z_max_change")),
                       navion)


# -- the aerodynamic table's range ---------------------------------------------------------
def _table_navion(navion, altitudes, policy):
    alpha = TableAxis("alpha", np.radians(np.arange(-10.0, 21.0)))
    altitude = TableAxis("altitude", np.asarray(altitudes, float), out_of_range=policy)
    model = tabulate(navion.aero, (alpha, altitude), speed=176 * FT)
    return navion.with_changes(aero=model)


def test_trim_checks_the_table_range(navion):
    with pytest.raises(TrimError, match=r"outside its aerodynamic table: altitude = 0 m below "
                                        r"the table's 500 m \(out_of_range = \"error\"\)"):
        fd.trim(_table_navion(navion, [500.0, 2000.0], "error"), fd.Condition(176 * FT))
    clamped = fd.trim(_table_navion(navion, [500.0, 2000.0], "clamp"), fd.Condition(176 * FT))
    assert clamped.details["aero_out_of_range"] == 1.0
    inside = fd.trim(_table_navion(navion, [-100.0, 2000.0], "error"), fd.Condition(176 * FT))
    assert "aero_out_of_range" not in inside.details


CLIMB = """
[run]
speed = "176ft/s"
altitude = "0ft"
duration = "6s"
dt = "0.01s"
inputs = ["step:dT:amp=0.5,start=0"]
"""


@pytest.mark.parametrize("policy", ["error", "clamp"])
def test_campaign_runs_check_the_table_range_as_simulate_does(navion, tmp_path, policy):
    """A climb out of a table that ends 2 m up: simulate flags it (clamp) or stops (error);
    every campaign run of the same aircraft does the same."""
    ac = _table_navion(navion, [-100.0, 2.0], policy)
    tp = fd.trim(ac, fd.Condition(176 * FT))
    sig = [fd.parse_signal("step:dT:amp=0.5,start=0")]
    if policy == "error":
        with pytest.raises(SimulationError, match="altitude"):
            fd.simulate(ac, tp, sig, 6.0)
    else:
        assert "left the aerodynamic table" in fd.simulate(ac, tp, sig, 6.0).message
    camp = Campaign.create(ac, parse_campaign(tomllib.loads(CLIMB), ac), seed=1)
    res = run_campaign(camp, 4, tmp_path, plots=False)
    t = pq.read_table(res.summary).to_pydict()
    assert t["aero_out_of_range"] == [True] * 4
    assert all("altitude" in m and "above the table's 2 m" in m for m in t["message"])
    assert t["status"] == (["out_of_range"] * 4 if policy == "error" else ["ok"] * 4)
    # flown closed loop (the yaw damper), the campaign checks the table alike
    spec = parse_campaign(tomllib.loads(CLIMB), ac, fcs=fd.load_fcs("navion_yaw_damper"))
    res = run_campaign(Campaign.create(ac, spec, seed=1), 2, tmp_path / "fcs", plots=False)
    t = pq.read_table(res.summary).to_pydict()
    assert t["aero_out_of_range"] == [True] * 2
    assert t["status"] == (["out_of_range"] * 2 if policy == "error" else ["ok"] * 2)
