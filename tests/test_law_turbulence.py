"""The DAVE-ML control law in turbulence and gusts beyond single runs: the law batch flies
each aircraft's own air (its seed, its gusts) by the single run's loop, and law campaigns
give each sample its own turbulence record, whatever the chunking, in-process or on Dask,
with exact replays (docs/fcs.md, "DAVE-ML control laws"; docs/montecarlo.md, "Campaigns of
a scenario with a control law")."""

import math
from pathlib import Path

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.campaign import Campaign, load_campaign
from flightdyn.campaign.air import sample_seed
from flightdyn.checkcase import case_scenario
from flightdyn.disturbances import Disturbances, Gust, Turbulence, Wind
from flightdyn.disturbances.kernels import N_DIST, disturbance_history
from flightdyn.dynamics import round_fcs as rf
from flightdyn.dynamics.eom import P_AIR
from flightdyn.scenario import bind_law, trim_start
from flightdyn.simulate_round import ROUND_OUTPUT_NAMES, air_parameters, airspeed_at, outputs
from test_daveml_law_batch import (_batch_inputs, chunkings_agree, dask_summary, four_samples,
                                   replay_matches_summary)

EXAMPLE = Path("examples/dispersions_f16_autopilot_turbulence.toml")
GUST = Gust(axis="w", amplitude=3.0, length=60.0, start=1.0)
AIR = Disturbances(wind=Wind(5.0, math.radians(30.0)),
                   turbulence=Turbulence("dryden", "moderate", seed=11), gusts=(GUST,))
WIND_CHANNELS = [ROUND_OUTPUT_NAMES.index(c) for c in ("u_g", "v_g", "w_g")]


@pytest.fixture(scope="module")
def short13p1():
    """Case 13p1 for 6 s: the +100 ft step at 5 s and one second of its transient."""
    return fd.load_scenario(case_scenario("13p1")).with_changes(duration=6.0, save_every=5)


def _fly(sc, P, X0, law, delta, n, parallel=True):
    return rf.run_batch_law(P, sc.earth.pack(), X0, np.tile(law.L, (len(P), 1)),
                            np.tile(law.base, (len(P), 1)), delta, dt=sc.dt, n_steps=n,
                            save_every=sc.save_every, parallel=parallel)


def _rows(P_list):
    width = max(len(p) for p in P_list)
    return np.array([np.pad(p, (0, width - len(p))) for p in P_list])


def test_a_batch_of_one_is_the_single_run_in_turbulence_and_a_gust(short13p1):
    """In a steady wind, moderate Dryden turbulence and a 1-cos gust, every output channel
    of the law batch's one aircraft (serial or parallel) is fd.run's to 1e-12."""
    sc = short13p1.with_changes(disturbances=AIR)
    single = fd.run(sc)
    start = trim_start(sc)
    law = bind_law(sc, start)
    P, X0, delta, n = _batch_inputs(sc, start, law, AIR)
    for parallel in (False, True):
        states, controls, status, steps = _fly(sc, P[None], X0[None], law, delta, n, parallel)
        assert list(status) == [0] and list(steps) == [n]
        assert controls.shape[2] == 4 + N_DIST
        data = outputs(sc.aircraft, sc.earth, states[0, :, :14], controls[0], P,
                       sc.earth.pack())
        for j, name in enumerate(ROUND_OUTPUT_NAMES):
            scale = max(1.0, np.abs(single[name]).max())
            assert np.abs(data[:, j] - single[name]).max() <= 1e-12 * scale, name
    assert np.ptp(single["v_g"]) > 1.0 and np.ptp(single["de"]) > 1e-3   # air, law at work


@pytest.fixture(scope="module")
def mixed(short13p1):
    """Four aircraft of one law in four airs: turbulence seeds 11 and 12, a gust alone,
    still air; flown together serially and in parallel."""
    sc = short13p1
    start = trim_start(sc)
    law = bind_law(sc, start)
    airs = [Disturbances(turbulence=Turbulence("dryden", "moderate", seed=11)),
            Disturbances(turbulence=Turbulence("dryden", "moderate", seed=12)),
            Disturbances(gusts=(GUST,)), None]
    inputs = [_batch_inputs(sc, start, law, air) for air in airs]
    P_list = [i[0] for i in inputs]
    P = _rows(P_list)
    X0 = np.array([i[1] for i in inputs])
    delta, n = inputs[0][2], inputs[0][3]
    runs = [_fly(sc, P, X0, law, delta, n, parallel) for parallel in (False, True)]
    return sc, start, law, P_list, P, X0, delta, n, runs


def test_each_batch_aircraft_flies_its_own_air_alone_or_together(mixed):
    """Serial equals parallel to the bit; each aircraft flown alone equals its row in the
    batch to the bit (the still-air one in a still-air batch, without disturbance columns);
    each turbulent aircraft's air is the disturbance history of its own P (the open loop's
    generator), the two seeds give different records, and the still air's columns are 0."""
    sc, start, law, P_list, P, X0, delta, n, runs = mixed
    states, controls, status, steps = runs[0]
    assert list(status) == [0] * 4 and list(steps) == [n] * 4
    for a, b in zip(runs[0], runs[1]):
        np.testing.assert_array_equal(a, b)
    for i in range(4):
        alone = _fly(sc, P_list[i][None], X0[i:i + 1], law, delta, n, parallel=False)
        np.testing.assert_array_equal(alone[0][0], states[i])
        width = alone[1].shape[2]
        assert width == (4 if i == 3 else 4 + N_DIST)
        np.testing.assert_array_equal(alone[1][0], controls[i, :, :width])
    assert not controls[3, :, 4:].any()
    saved = np.arange(n // sc.save_every + 1) * sc.save_every
    for i in (0, 1):
        history = np.zeros((3 * n + 1, N_DIST))
        disturbance_history(P[i], int(P[i, P_AIR]), n, sc.dt, history)
        np.testing.assert_array_equal(controls[i, :, 4:], history[3 * saved])
    assert np.abs(controls[0, :, 4:7] - controls[1, :, 4:7]).max() > 0.5


def test_the_flown_gust_is_the_defined_1_cos_profile(mixed):
    """The body-axis w wind the batch aircraft in the gust flies through (its w_g output)
    is A/2 (1 - cos(pi V0 (t - start) / d)) over 2 d, zero elsewhere, at the starting
    airspeed V0, to round-off; the u and v winds are zero."""
    sc, start, law, _, P, X0, delta, n, runs = mixed
    states, controls = runs[0][0], runs[0][1]
    wind = outputs(sc.aircraft, sc.earth, states[2, :, :14], controls[2], P[2],
                   sc.earth.pack())[:, WIND_CHANNELS]
    t = np.arange(len(wind)) * sc.save_every * sc.dt
    x = airspeed_at(start, sc.earth, P[2]) * (t - GUST.start)
    profile = np.where((x > 0) & (x < 2 * GUST.length),
                       0.5 * GUST.amplitude * (1 - np.cos(np.pi * x / GUST.length)), 0.0)
    assert profile.max() > 0.99 * GUST.amplitude            # the record holds the peak
    np.testing.assert_allclose(wind[:, 2], profile, rtol=0, atol=1e-12)
    assert not wind[:, :2].any()


def test_law_batch_turbulence_has_the_dryden_sigmas(short13p1):
    """Eight aircraft, eight seeds, 40 s each in moderate Dryden turbulence: the mean
    square of the body-axis wind (u_g, v_g, w_g: the turbulence itself, no steady wind),
    pooled over the aircraft, divided by sigma^2 and averaged over the three axes, is 1
    within 4 of its standard deviations.  That deviation is sqrt(2 c L / X) per axis for
    the record length X = 8 V0 40 s and scale L, c = 1 for the first-order u spectrum and
    5/8 for the second-order v and w spectra (the integral of the squared
    autocorrelation); 4 sigma: one seed set in about 16,000 would fail."""
    sc = short13p1.with_changes(duration=40.0)
    start = trim_start(sc)
    law = bind_law(sc, start)
    P_list, meta = [], None
    for seed in range(8):
        air = Disturbances(turbulence=Turbulence("dryden", "moderate", seed=100 + seed))
        p, meta = air_parameters(sc.aircraft, start, sc.earth, air, sc.dt)
        P_list.append(p)
    P = np.array(P_list)
    _, X0, delta, n = _batch_inputs(sc, start, law, None)
    states, controls, status, _ = _fly(sc, P, np.tile(X0, (8, 1)), law, delta, n)
    assert not status.any()
    sigma = np.array(meta["turbulence"]["sigma"])
    scale = np.array(meta["turbulence"]["scale"])
    ms = np.mean([outputs(sc.aircraft, sc.earth, states[i, :, :14], controls[i], P[i],
                          sc.earth.pack())[:, WIND_CHANNELS] ** 2 for i in range(8)],
                 axis=(0, 1))
    ratio = ms / sigma ** 2
    record = 8 * meta["gust_speed"] * sc.duration
    sd = np.sqrt(2 * np.array([1.0, 0.625, 0.625]) * scale / record)
    assert abs(ratio.mean() - 1.0) < 4 * np.sqrt((sd ** 2).sum()) / 3, (ratio, sd)
    assert np.all(np.abs(ratio - 1.0) < 4 * sd), (ratio, sd)


# -- campaigns -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """The bundled example campaign in light turbulence and a gust, on its scenario cut to
    8 s (gust at 3 s, the altitude step at 5 s)."""
    d = tmp_path_factory.mktemp("law_turbulence")
    text = (EXAMPLE.parent / "scenarios/f16_autopilot_turbulence.toml").read_text()
    for old, new in (('duration = "20s"', 'duration = "8s"'), ('start = "12s"', 'start = "3s"')):
        assert old in text
        text = text.replace(old, new)
    (d / "scenario.toml").write_text(text)
    spec = EXAMPLE.read_text().replace("scenarios/f16_autopilot_turbulence.toml",
                                       "scenario.toml")
    (d / "dispersions.toml").write_text(spec)
    f16 = fd.load_aircraft("f16")
    return Campaign.create(f16, load_campaign(d / "dispersions.toml", f16), seed=3)


@pytest.fixture(scope="module")
def summary(campaign, tmp_path_factory):
    return four_samples(campaign, tmp_path_factory.mktemp("law_turbulence_mc"))


def test_law_campaign_in_turbulence_does_not_depend_on_chunking(campaign, summary):
    """Chunks of 3 + 1, one chunk of 4 and single samples agree exactly; each sample's
    turbulence seed is the flat campaigns' function of (file seed, campaign seed, index),
    and the samples fly different air."""
    chunkings_agree(campaign, summary, (
        "turbulence.seed", "turbulence.intensity", "gust.1.amplitude", "w_g_absmax",
        "h_max_change", "phi_absmax", "de_min", "alpha_max", "lat_final"))
    assert summary["turbulence.seed"] == [sample_seed(13, 3, k) for k in range(4)]
    assert len(set(summary["w_g_absmax"])) == 4 and len(set(summary["phi_absmax"])) == 4


def test_law_campaign_replay_in_turbulence_is_the_summary_row(campaign, summary):
    history, row = replay_matches_summary(campaign, summary, 2, (
        "w_g_absmax", "w_g_max", "h_max", "phi_absmax", "de_min", "alpha_max", "Vt_final"))
    assert history.time[-1] == pytest.approx(8.0)
    assert row["turbulence.seed"] == summary["turbulence.seed"][2]


def test_law_campaign_in_turbulence_on_dask_equals_in_process(campaign, summary, tmp_path):
    dask = dask_summary(campaign, 4, tmp_path)
    for name in ("turbulence.seed", "w_g_absmax", "h_max_change", "phi_absmax", "pass"):
        assert dask[name] == summary[name], name
