"""The DAVE-ML control law beyond single runs: the law batch kernel (per-aircraft law
state, in parallel over aircraft, the single run's own integration loop) and Monte Carlo
campaigns of a scenario with its law, in-process and on a Dask LocalCluster, with exact
replays (docs/montecarlo.md, "Campaigns of a scenario with a control law")."""

import numpy as np
import pyarrow.parquet as pq
import pytest

import flightdyn as fd
from flightdyn import cli
from flightdyn.campaign import Campaign, load_campaign, replay, run_campaign, run_chunk
from flightdyn.checkcase import case_scenario
from flightdyn.disturbances import Disturbances
from flightdyn.disturbances.model import Wind
from flightdyn.dynamics import round_fcs as rf
from flightdyn.errors import InputError
from flightdyn.scenario import bind_law, trim_start
from flightdyn.simulate_round import ROUND_OUTPUT_NAMES, air_parameters, initial_state, outputs
from flightdyn.units import FT

CAMPAIGN = "examples/dispersions_f16_autopilot.toml"


@pytest.fixture(scope="module")
def short13p1():
    """Case 13p1 for 6 s: the +100 ft step at 5 s and one second of its transient."""
    return fd.load_scenario(case_scenario("13p1")).with_changes(duration=6.0, save_every=5)


def _batch_inputs(sc, start, law, air=None):
    P, _ = air_parameters(sc.aircraft, start, sc.earth, air, sc.dt)
    X0 = np.concatenate([initial_state(start, sc.earth), np.zeros(len(law.states))])
    n = round(sc.duration / sc.dt)
    t_k = np.arange(n) * sc.dt
    stages = np.append(np.column_stack([t_k, t_k + 0.5 * sc.dt,
                                        t_k + sc.dt - 1e-9 * sc.dt]).ravel(), n * sc.dt)
    return P, X0, law.command_delta(stages), n


def test_a_batch_of_one_is_the_single_run_and_each_aircraft_flies_its_own_law(short13p1):
    """Row 0 of the batch is the single run (fd.run) to round-off, in parallel or not;
    the second aircraft, trimmed and bound in a 10 m/s headwind, flies its own law state
    (its own trim inputs) and equals its own single run too."""
    sc = short13p1
    single = fd.run(sc)
    start = trim_start(sc)
    law = bind_law(sc, start)
    P, X0, delta, n = _batch_inputs(sc, start, law)
    air = Disturbances(wind=Wind(10.0, np.radians(45.0)))
    sc_w = sc.with_changes(disturbances=air)
    start_w = trim_start(sc_w)
    law_w = bind_law(sc_w, start_w)
    P_w, X0_w, _, _ = _batch_inputs(sc_w, start_w, law_w, air)
    assert law_w.settings["trim_inputs"] != law.settings["trim_inputs"]
    width = max(len(P), len(P_w))
    Ps = np.array([np.pad(P, (0, width - len(P))), np.pad(P_w, (0, width - len(P_w)))])
    runs = [rf.run_batch_law(Ps, sc.earth.pack(), np.array([X0, X0_w]),
                             np.array([law.L, law_w.L]), np.array([law.base, law_w.base]),
                             delta, dt=sc.dt, n_steps=n, save_every=sc.save_every,
                             parallel=parallel) for parallel in (False, True)]
    for states, controls, status, steps in runs:
        assert list(status) == [0, 0] and list(steps) == [n, n]
        np.testing.assert_array_equal(states, runs[0][0])        # threads change nothing
        data = outputs(sc.aircraft, sc.earth, states[0, :, :14], controls[0], Ps[0],
                       sc.earth.pack())
        for name in ("h", "lat", "v_d", "theta", "q", "de", "dT", "alpha"):
            ours = data[:, ROUND_OUTPUT_NAMES.index(name)]
            scale = max(1.0, np.abs(single[name]).max())
            assert np.abs(ours - single[name]).max() <= 1e-12 * scale, name
    wind_run = fd.run(sc_w)
    h_w = outputs(sc.aircraft, sc.earth, runs[0][0][1, :, :14], runs[0][1][1], Ps[1],
                  sc.earth.pack())[:, ROUND_OUTPUT_NAMES.index("h")]
    assert np.abs(h_w - wind_run["h"]).max() <= 1e-12 * 3048.0
    assert np.abs(h_w - single["h"]).max() > 1e-3              # the two fly differently


@pytest.fixture(scope="module")
def f16():
    return fd.load_aircraft("f16")


@pytest.fixture(scope="module")
def campaign(f16):
    return Campaign.create(f16, load_campaign(CAMPAIGN, f16), seed=7)


def four_samples(campaign, out):
    """The summary of the campaign's first 4 samples, in chunks of 3 + 1: all fly."""
    res = run_campaign(campaign, 4, out, chunk_size=3, plots=False)
    assert res.counts == {"ok": 4}
    return pq.read_table(out / "summary.parquet").to_pydict()


def chunkings_agree(campaign, summary, names):
    """The 3 + 1 chunks of ``summary``, one chunk of 4 (in parallel) and single samples
    (serially) give the same ``names`` columns, exactly."""
    whole = run_chunk(campaign, 0, 4, parallel=True).columns
    for k in range(4):
        alone = run_chunk(campaign, k, k + 1, parallel=False).columns
        for name in names:
            assert summary[name][k] == whole[name][k] == alone[name][0], name


@pytest.fixture(scope="module")
def summary(campaign, tmp_path_factory):
    return four_samples(campaign, tmp_path_factory.mktemp("law_mc"))


def test_law_campaign_results_do_not_depend_on_chunking(campaign, summary):
    """Chunks of 3 + 1 (in the summary), one chunk of 4 and single samples agree exactly:
    each sample's draws, trim, law and flight depend on (seed, index) only; the samples
    differ (their mass, CG, wind and start are dispersed)."""
    chunkings_agree(campaign, summary, ("mass.mass", "wind.speed", "initial.phi",
                                        "h_max_change", "phi_absmax", "de_min", "lat_final",
                                        "trim.theta"))
    assert len(set(summary["h_final_change"])) == 4
    # the autopilot flies every sample up its 100 ft step (30.48 m), overshoot < 10 ft
    assert np.allclose(summary["h_max_change"], 100 * FT, atol=10 * FT)


def replay_matches_summary(campaign, summary, k, metrics):
    """--replay K flies sample K alone through the same kernel: the extremes and final
    values of its history are its summary metrics, bit for bit.  Returns (history, row)."""
    history, row = replay(campaign, k)
    for metric in metrics:
        channel, stat = metric.rsplit("_", 1)
        v = history[channel]
        value = {"max": v.max(), "min": v.min(), "absmax": np.abs(v).max(),
                 "final": v[-1]}[stat]
        assert value == summary[metric][k] == row[metric], metric
    return history, row


def dask_summary(campaign, n, out):
    """The summary of the campaign's first n samples on a one-worker Dask LocalCluster."""
    pytest.importorskip("distributed")
    from flightdyn.campaign import DaskExecutor
    with DaskExecutor(workers=1) as ex:
        run_campaign(campaign, n, out, chunk_size=2, executor=ex, plots=False)
    return pq.read_table(out / "summary.parquet").to_pydict()


def test_replay_is_exactly_the_summary_row(campaign, summary):
    history, row = replay_matches_summary(campaign, summary, 2, (
        "h_max", "phi_absmax", "de_min", "dT_max", "Vt_final", "lat_final"))
    assert history.time[-1] == pytest.approx(20.0)
    assert row["h_max_change"] == summary["h_max_change"][2]


def test_law_campaign_on_a_dask_local_cluster_equals_in_process(campaign, summary, tmp_path):
    dask = dask_summary(campaign, 4, tmp_path)
    for name in ("h_max_change", "phi_absmax", "lat_final", "mass.mass", "pass"):
        assert dask[name] == summary[name], name


def test_law_campaign_cli_runs_and_replays(tmp_path, capsys):
    out = tmp_path / "mc"
    assert cli.main(["montecarlo", "f16", "--dispersions", CAMPAIGN, "--n", "2", "--seed", "7",
                     "-o", str(out), "--no-plots"]) in (0, None)
    assert "F-16 (NESC DAVE-ML): 2 runs (2 ok)" in capsys.readouterr().out
    assert cli.main(["montecarlo", "f16", "--dispersions", CAMPAIGN, "--seed", "7",
                     "--replay", "1", "-o", str(out), "--no-plots"]) in (0, None)
    assert "replayed sample 1" in capsys.readouterr().out
    csv = next((out / "replay-1").glob("*.csv"))
    assert "h_max" not in csv.read_text()[:200] and csv.stat().st_size > 1000


@pytest.mark.parametrize("extra, message", [
    ('[noise]\nalpha = "0.1deg"\n', "[noise] does not apply to a campaign of a scenario"),
    ('[dispersions]\n"condition.speed" = { dist = "normal", sigma = 1.0 }\n',
     "unknown parameter 'condition.speed'"),
    ('[criteria]\nalpha_peak = { max = "5deg" }\n', "unknown metric 'alpha_peak'"),
])
def test_law_campaign_errors_name_file_and_key(tmp_path, f16, extra, message):
    path = tmp_path / "d.toml"
    path.write_text(f'[run]\nscenario = "{case_scenario("13p1")}"\n' + extra)
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")) as e:
        load_campaign(path, f16)
    assert str(path) in str(e.value)


def test_a_scenario_without_a_control_law_is_refused(tmp_path, f16):
    path = tmp_path / "d.toml"
    path.write_text(f'[run]\nscenario = "{case_scenario("11")}"\n')
    with pytest.raises(InputError, match="has no DAVE-ML control law"):
        load_campaign(path, f16)
