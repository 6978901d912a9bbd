"""Flying an FCS: trim initialisation, exact actuator ramps and limits, delays and
sample-and-hold exact to the sample, seeded noise with the right variance, batch == single."""

import math

import numpy as np
import pytest
from scipy import signal

import flightdyn as fd
from flightdyn.bundled import DATA
from flightdyn.dynamics.batch import BatchInputs
from flightdyn.fcs.batch import batch_start, run_batch_fcs
from flightdyn.fcs.program import build

FCS = DATA / "fcs"
DEG = math.pi / 180


@pytest.fixture(scope="module")
def cruise(navion):
    return fd.trim(navion, fd.Condition(speed=53.6448))


def _fcs(tmp_path, text, name="f.toml"):
    path = tmp_path / name
    path.write_text("[fcs]\nname = \"t\"\n" + text)
    return fd.load_fcs(path)


@pytest.mark.parametrize("name", ["navion_yaw_damper", "navion_pitch_damper",
                                  "navion_pitch_attitude_hold", "navion_altitude_hold"])
def test_closed_loop_from_trim_stays_in_equilibrium(navion, cruise, name):
    res = fd.simulate(navion, cruise, [], 60.0, fcs=fd.load_fcs(FCS / f"{name}.toml"))
    x = res.data[:, :12]
    drift = np.abs(x - x[0])
    drift[:, 9] = 0.0                                                   # x_e moves on
    assert res.status == "ok"
    assert drift.max() < 1e-6
    for sig in res.names[30:]:                  # every FCS signal holds its trim value too
        assert np.ptp(res[sig]) < 1e-6, sig


RAMP = '''
[[fcs.command]]
name = "de_cmd"
unit = "rad"
[[fcs.actuator]]
surface = "de"
command = "de_cmd"
bandwidth = "20rad/s"
rate_limit = "10deg/s"
limits = ["-6deg", "6deg"]
'''


def test_rate_limited_actuator_step_is_the_exact_ramp(navion, cruise, tmp_path):
    f = _fcs(tmp_path, RAMP)
    res = fd.simulate(navion, cruise, [fd.parse_signal("step:de_cmd:amp=4deg,start=1",
                                                      {"de_cmd": "angle"})], 3.0, fcs=f)
    de0 = cruise.controls[1]
    t = res.time
    ramp = (t > 1.0 + 1e-9) & (t <= 1.0 + (4 * DEG - 10 * DEG / 20) / (10 * DEG) - 0.01)
    assert ramp.sum() > 20
    np.testing.assert_allclose(res["de"][ramp] - de0, 10 * DEG * (t[ramp] - 1.0), rtol=0,
                               atol=1e-12)
    assert np.all(res["act_de_rate_limited"][ramp] == 1.0)
    assert np.ptp(res["de"][t <= 1.0]) < 1e-15
    # position limits hold: a 40 deg command stops at 6 deg
    big = fd.simulate(navion, cruise, [fd.parse_signal("step:de_cmd:amp=40deg,start=0.5",
                                                      {"de_cmd": "angle"})], 3.0, fcs=f)
    assert big["de"].max() <= 6 * DEG + 1e-15
    assert big["de"][-1] == pytest.approx(6 * DEG, abs=1e-9)


SENSORS = '''
[[fcs.sensor]]
name = "q_d"
channel = "q"
delay = "0.05s"
[[fcs.sensor]]
name = "q_s"
channel = "q"
sample_rate = "20Hz"
[[fcs.sensor]]
name = "q_n"
channel = "q"
noise = "0.5deg/s"
[[fcs.block]]
name = "filt"
type = "lti"
input = "q_s_true"
num = [2.0]
den = [0.3, 1.0]
sample_rate = "20Hz"
method = "tustin"
'''


def test_delay_sample_hold_discrete_block_and_noise(navion, cruise, tmp_path):
    f = _fcs(tmp_path, SENSORS.replace('input = "q_s_true"', 'input = "q_s"'))
    inputs = [fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=1")]
    res = fd.simulate(navion, cruise, inputs, 60.0, fcs=f, seed=7)
    q = res["q"]
    # delay of exactly 5 steps
    np.testing.assert_array_equal(res["q_d"][5:], q[:-5])
    # sample-and-hold at 20 Hz: the value at the last instant (every 5th step)
    k = np.arange(len(q))
    np.testing.assert_array_equal(res["q_s"], q[(k // 5) * 5])
    # the discrete block equals its Tustin model driven by the samples, sample by sample
    num, den, _ = signal.cont2discrete(([2.0], [0.3, 1.0]), 0.05, method="bilinear")
    u = q[::5]
    assert u[0] == 0.0                                         # started in steady state
    y = signal.lfilter(num.ravel(), den, u)
    np.testing.assert_allclose(res["filt"][::5], y, rtol=0, atol=1e-12)
    assert np.abs(y).max() > 1e-2
    # noise: seeded, reproducible, 1 sigma as asked (6001 draws: 5 sigma of the chi-square)
    noise = res["q_n"] - q
    sigma = 0.5 * DEG
    assert abs(noise.var() / sigma**2 - 1) < 5 * math.sqrt(2 / len(noise))
    assert abs(noise.mean()) < 5 * sigma / math.sqrt(len(noise))
    again = fd.simulate(navion, cruise, inputs, 60.0, fcs=f, seed=7)
    np.testing.assert_array_equal(again["q_n"], res["q_n"])
    other = fd.simulate(navion, cruise, inputs, 60.0, fcs=f, seed=8)
    assert np.corrcoef(other["q_n"] - q, noise)[0, 1] < 0.1


def test_batch_equals_single_and_chunking(navion, cruise):
    f = fd.load_fcs(FCS / "navion_yaw_damper.toml")
    from dataclasses import replace
    f = replace(f, sensors=tuple(replace(s, noise=0.2 * DEG) for s in f.sensors))
    dt, n = 0.01, 800
    single = fd.simulate(navion, cruise, [fd.parse_signal("pulse:dr:amp=3deg,start=1,width=1")],
                         n * dt, fcs=f, seed=3)
    program = build(f, navion, dt)
    from flightdyn.dynamics.plant import Plant
    P = np.tile(Plant(navion).P, (4, 1))
    start = batch_start(program, P, cruise.state, cruise.controls)
    segs = BatchInputs(np.full((4, 1), 2), np.full((4, 1), 1.0), np.full((4, 1), 2.0),
                       np.full((4, 1), 3 * DEG))
    out = run_batch_fcs(program, P, start, segs, n_steps=n, seeds=[3, 4, 5, 6],
                        record=("r", "act_dr", "r_m"), record_every=10)
    for name in ("r", "act_dr", "r_m"):
        np.testing.assert_allclose(out.records[0, :, out.record_channels.index(name)],
                                   single[name][::10], rtol=0, atol=1e-12)
    for name in ("r", "phi", "act_dr", "washout"):
        j = out.channel(name)
        assert abs(out.final[0, j] - single[name][-1]) < 1e-12
        assert abs(out.maximum[0, j] - single[name].max()) < 1e-12
    # seeded: the same aircraft in another chunk, on the calling thread, is the same run
    part = run_batch_fcs(program, P[2:], batch_start(program, P[2:], cruise.state,
                                                     cruise.controls),
                         BatchInputs(segs.channel[2:], segs.lo[2:], segs.hi[2:], segs.level[2:]),
                         n_steps=n, seeds=[5, 6], record=("r_m",), record_every=10,
                         parallel=False)
    np.testing.assert_array_equal(part.records, out.records[2:, :, [2]])
    assert not np.array_equal(out.records[0, :, 2], out.records[1, :, 2])


def test_callback_controller_matches_the_compiled_damper(navion, cruise):
    """The slow path (a Python controller) flies the same ideal pitch damper."""
    text = '''
[[fcs.sensor]]
name = "q_m"
channel = "q"
[[fcs.block]]
name = "k_q"
type = "gain"
input = "q_m"
gain = 0.15
[[fcs.actuator]]
surface = "de"
command = "k_q"
'''
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        f = _fcs(Path(d), text)
        inputs = [fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=1")]
        compiled = fd.simulate(navion, cruise, inputs, 5.0, fcs=f)
    slow = fd.simulate(navion, cruise, inputs, 5.0,
                       controller=lambda t, y: [0.0, 0.15 * y["q"], 0.0, 0.0])
    np.testing.assert_allclose(slow["q"], compiled["q"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(slow["de"], compiled["de"], rtol=0, atol=1e-12)


MONITORS = '''
[[fcs.sensor]]
name = "r_m"
channel = "r"
[[fcs.sensor]]
name = "a_nb"
channel = "alpha_nb"
lag = "0.1s"
[[fcs.sensor]]
name = "g_m"
channel = "gamma"
lag = "0.1s"
[[fcs.block]]
name = "k_r"
type = "gain"
input = "r_m"
gain = -0.5
[[fcs.actuator]]
surface = "dr"
command = "k_r"
bandwidth = "30rad/s"
'''


def test_lagged_nose_boom_and_flight_path_sensors_that_feed_no_actuator(navion, cruise,
                                                                       tmp_path):
    """Sensors read after the airframe on the channels the kernels compute only on request
    (nose-boom angles, flight path) see them in every RK4 stage, single and batch."""
    f = _fcs(tmp_path, MONITORS)
    res = fd.simulate(navion, cruise, [], 2.0, fcs=f)
    assert res.status == "ok"
    np.testing.assert_allclose(res["a_nb"], res["alpha_nb"][0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["g_m"], res["gamma"][0], rtol=0, atol=1e-12)
    pulse = "pulse:de:amp=2deg,start=0.5,width=0.5"
    single = fd.simulate(navion, cruise, [fd.parse_signal(pulse)], 2.0, fcs=f)
    assert np.ptp(single["a_nb"]) > 1e-3 and np.ptp(single["g_m"]) > 1e-3
    dt, n = 0.01, 200
    program = build(f, navion, dt)
    from flightdyn.dynamics.plant import Plant
    P = Plant(navion).P[None, :]
    segs = BatchInputs(np.full((1, 1), 1), np.full((1, 1), 0.5), np.full((1, 1), 1.0),
                       np.full((1, 1), 2 * DEG))
    out = run_batch_fcs(program, P, batch_start(program, P, cruise.state, cruise.controls),
                        segs, n_steps=n, track=("r",), record=("a_nb", "g_m"))
    for j, name in enumerate(("a_nb", "g_m")):
        np.testing.assert_allclose(out.records[0, :, j], single[name], rtol=0, atol=1e-12)
