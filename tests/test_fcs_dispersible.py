"""Dispersible FCS parameters beyond gains and time constants: actuator position limits,
sensor quantization, transfer-function and state-space coefficients, pairs (saturation,
PID and deadband limits), table values, defaults of lead-lag/washout/notch/PID blocks, the
whole schedule of a scheduled gain; and the reason a parameter cannot be dispersed."""

import numpy as np
import pyarrow.parquet as pq
import pytest

import flightdyn as fd
from flightdyn import cli
from flightdyn.campaign import Campaign, parse_campaign, run_campaign
from flightdyn.campaign.fcs import fcs_parameters, nominal_fcs_value
from flightdyn.cli_fcs import load_fcs_arg
from flightdyn.fcs.linear import closed_loop
from flightdyn.fcs.program import build

DEG = np.pi / 180

LAW = '''
[fcs]
name = "dispersible"
[[fcs.command]]
name = "r_cmd"
[[fcs.sensor]]
name = "r_m"
channel = "r"
lag = "0.02s"
quantization = "0.01deg/s"
[[fcs.block]]
name = "washout"
type = "lti"
input = "r_m"
num = [1.0, 0.0]
den = [1.0, 1.0]
[[fcs.block]]
name = "notch"
type = "notch"
input = "washout"
wn = "20rad/s"
[[fcs.block]]
name = "k_r"
type = "gain"
input = "notch"
gain = { by = "qbar", breakpoints = [500.0, 3000.0], values = [-0.6, -0.3] }
[[fcs.block]]
name = "lim"
type = "saturation"
input = "k_r"
limits = ["-10deg", "10deg"]
[[fcs.actuator]]
surface = "dr"
command = "lim"
bandwidth = "30rad/s"
limits = ["-5deg", "5deg"]
'''


@pytest.fixture(scope="module")
def law(tmp_path_factory):
    path = tmp_path_factory.mktemp("law") / "law.toml"
    path.write_text(LAW)
    return fd.load_fcs(path)


def test_new_parameters_are_listed_with_their_nominal_values(law):
    names = fcs_parameters(law)
    expected = {"fcs.act_dr.limits[0]": -5 * DEG, "fcs.act_dr.limits[1]": 5 * DEG,
                "fcs.r_m.quantization": 0.01 * DEG, "fcs.washout.num[0]": 1.0,
                "fcs.washout.num[1]": 0.0, "fcs.washout.den[1]": 1.0,
                "fcs.notch.zeta_pole": 0.7, "fcs.notch.zeta_zero": 0.0,
                "fcs.lim.limits[0]": -10 * DEG, "fcs.k_r.gain": 1.0}
    for name, value in expected.items():
        assert name in names
        assert nominal_fcs_value(law, name) == pytest.approx(value, rel=1e-15)
    assert names["fcs.act_dr.limits[1]"].unit == "rad"
    assert "fcs.k_r.values[0]" not in names       # the schedule goes with k_r.gain


def test_dispersed_values_reach_the_packed_program_and_the_closed_loop(navion, law, tmp_path):
    tp = fd.trim(navion, fd.Condition(speed=53.6448))
    changed = law.with_values({"washout.den[0]": 2.0, "washout.num[0]": 2.0,
                               "notch.zeta_pole": 0.5, "k_r.gain": 1.5,
                               "act_dr.limits[1]": 3 * DEG, "r_m.quantization": 0.02 * DEG})
    p0, p1 = build(law, navion, 0.01), build(changed, navion, 0.01)
    assert np.array_equal(p0.prog, p1.prog) and p0.F.shape == p1.F.shape
    # the same law written with those numbers in its file has the same closed loop
    text = (LAW.replace("num = [1.0, 0.0]\nden = [1.0, 1.0]", "num = [2.0, 0.0]\nden = [2.0, 1.0]")
            .replace('wn = "20rad/s"', 'wn = "20rad/s"\nzeta_pole = 0.5')
            .replace("values = [-0.6, -0.3]", "values = [-0.9, -0.45]")
            .replace('limits = ["-5deg", "5deg"]', 'limits = ["-5deg", "3deg"]'))
    path = tmp_path / "same.toml"
    path.write_text(text)
    same = fd.load_fcs(path)
    np.testing.assert_allclose(np.sort_complex(closed_loop(tp, changed).eigenvalues()),
                               np.sort_complex(closed_loop(tp, same).eigenvalues()),
                               rtol=1e-12, atol=1e-12)
    assert not np.allclose(np.sort_complex(closed_loop(tp, law).eigenvalues()),
                           np.sort_complex(closed_loop(tp, same).eigenvalues()))
    table = [op for op in p1.ops if op.label == "k_r" and op.count == 2][0]
    pf = p1.offsets[p1.ops.index(table)][0]
    np.testing.assert_allclose(p1.F[pf + 2:pf + 4], [-0.9, -0.45], rtol=1e-15)
    act = [op for op in p1.ops if op.label == "act_dr"][0]
    pf = p1.offsets[p1.ops.index(act)][0]
    assert p1.F[pf + 4] == pytest.approx(3 * DEG, rel=1e-15)


def test_dispersed_position_limits_hold_in_every_sample(navion, law, tmp_path):
    spec = {"run": {"speed": "176ft/s", "duration": "2s", "dt": "0.01s",
                    "inputs": ["step:dr:amp=20deg,start=0.2"]},
            "dispersions": {"fcs": {
                "act_dr.limits[1]": {"dist": "uniform", "low": "2deg", "high": "4deg",
                                     "apply": "value"},
                "washout.den[1]": {"dist": "uniform", "low": 0.5, "high": 2.0,
                                   "apply": "value"}}},
            "metrics": {"channels": ["act_dr"]}}
    campaign = Campaign.create(navion, parse_campaign(spec, navion, file="d.toml", fcs=law),
                               seed=3)
    run_campaign(campaign, 6, tmp_path, chunk_size=6, plots=False)
    t = pq.read_table(tmp_path / "summary.parquet").to_pydict()
    upper = np.array(t["fcs.act_dr.limits[1]"])
    assert np.all((upper > 2 * DEG) & (upper < 4 * DEG))
    assert len(set(t["fcs.washout.den[1]"])) == 6
    # the 20 deg rudder step drives the servo to its sample's own upper limit
    np.testing.assert_allclose(t["act_dr_max"], upper, rtol=1e-9)


@pytest.mark.parametrize("name, message", [
    ("r_m.sample_rate", "sample rates cannot be dispersed"),
    ("act_dr.rate_limit", "has no rate limit"),
    ("k_r.values[0]", "is dispersed through 'k_r.gain'"),
    ("washout.num[2]", "has no number 'num[2]'"),
    ("r_cmd.trim", "'r_cmd' is a command"),
    ("r_n.lag", "no sensor, block or actuator 'r_n' (did you mean 'r_m'?)"),
])
def test_a_parameter_that_cannot_be_dispersed_says_why(tmp_path, capsys, name, message):
    (tmp_path / "law.toml").write_text(LAW)
    path = tmp_path / "bad.toml"
    path.write_text('[run]\nspeed = "176ft/s"\nduration = "1s"\nfcs = "law.toml"\n'
                    f'[dispersions.fcs]\n"{name}" = {{ dist = "normal", sigma = 0.1 }}\n')
    code = cli.main(["montecarlo", "navion", "--dispersions", str(path), "--n", "2",
                     "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert message in err and f"{path}:6" in err, err


def test_bundled_damper_limits_and_default_gains_are_dispersible():
    names = fcs_parameters(load_fcs_arg("navion_yaw_damper"))
    assert {"fcs.act_dr.limits[0]", "fcs.act_dr.limits[1]", "fcs.washout.num[0]",
            "fcs.washout.den[1]", "fcs.r_m.lag", "fcs.k_r.gain"} <= set(names)
    assert "fcs.act_dr.limits[0]" not in fcs_parameters(load_fcs_arg("b747_yaw_damper"))
