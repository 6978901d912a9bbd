"""Sampled-data closed loops (an FCS with discrete parts): margins with the loop cut at a
held signal, against an analytic sampled-data loop and python-control, and converging to
the continuous loop's as the sample rate grows; discrete closed-loop modes s = ln(z)/T.
Closed-loop mode names that follow the roots, not their rank."""

import json
import math

import control
import numpy as np
import pytest

import flightdyn as fd
from flightdyn.bundled import DATA
from flightdyn.cli import main
from flightdyn.errors import InputError
from flightdyn.fcs.linear import (airframe_model, closed_loop, closed_loop_modes, loop_transfer,
                                  margins)

FCS = DATA / "fcs"


@pytest.fixture(scope="module")
def cruise(navion):
    return fd.trim(navion, fd.Condition(speed=53.6448))


def _fcs(tmp_path, text, name="f.toml"):
    path = tmp_path / name
    path.write_text('[fcs]\nname = "t"\n' + text)
    return fd.load_fcs(path)


# an integrator k/s (continuous, inside the FCS) under a discrete gain K held over T = 0.1 s
INTEGRATOR = '''
[[fcs.block]]
name = "plant"
type = "lti"
input = "kd"
num = [2.0]
den = [1.0, 0.0]
[[fcs.block]]
name = "kd"
type = "lti"
input = "-plant"
num = [3.0]
den = [1.0]
sample_rate = "10Hz"
'''


def test_integrator_under_a_held_discrete_gain_has_analytic_margins(cruise, tmp_path):
    """L(z) = K k T/(z - 1) (ZOH of k/s): GM = 2/(K k T) at the Nyquist frequency pi/T;
    the gain crossing at |z - 1| = a = K k T, omega_gc = (2/T) asin(a/2), PM = 90 deg -
    asin(a/2); the balanced disk margin 2 (2 - a)/(2 + a), largest |S - T|/2 at Nyquist."""
    k, K, T = 2.0, 3.0, 0.1
    a = K * k * T
    cl = closed_loop(cruise, _fcs(tmp_path, INTEGRATOR), dt=0.01)
    assert cl.dt == pytest.approx(T)
    (m,) = margins(cl, at=["kd"])
    assert (m.broken_at, m.kind, m.sample_period) == ("kd", "signal", pytest.approx(T))
    assert m.gain_margin_db == pytest.approx(20 * math.log10(2 / a), rel=1e-9)
    assert m.gain_margin_frequency == pytest.approx(math.pi / T, rel=1e-12)
    w_gc = 2 / T * math.asin(a / 2)
    pm = math.pi / 2 - math.asin(a / 2)
    assert m.phase_margin_frequency == pytest.approx(w_gc, rel=1e-7)
    assert m.phase_margin_deg == pytest.approx(math.degrees(pm), rel=1e-7)
    assert m.delay_margin == pytest.approx(pm / w_gc, rel=1e-7)
    assert m.disk_margin == pytest.approx(2 * (2 - a) / (2 + a), rel=1e-9)
    assert m.as_dict()["domain"] == "discrete" and m.as_dict()["broken_at"] == "kd"
    # its closed-loop root z = 1 - a, as s = ln(z)/T, named after the integrator's state
    (mode,) = [x for x in closed_loop_modes(cl) if x.name.startswith("fcs:")]
    assert mode.name == "fcs:plant.x1"
    assert mode.eigenvalue == pytest.approx(math.log(1 - a) / T, rel=1e-9)
    # the integrator's output is continuous: no discrete-time loop is cut there
    with pytest.raises(InputError, match="'plant' is continuous-time"):
        loop_transfer(cl, "plant")


def _sampled_lead_lag(rate):
    return f'''
[[fcs.sensor]]
name = "q_m"
channel = "q"
lag = "0.02s"
[[fcs.block]]
name = "comp"
type = "lead_lag"
input = "q_m"
gain = 0.15
zero = "2rad/s"
pole = "8rad/s"
{f'sample_rate = "{rate}Hz"' if rate else ""}
[[fcs.actuator]]
surface = "de"
command = "comp"
bandwidth = "25rad/s"
'''


def test_cut_at_the_held_output_driving_the_elevator_equals_python_control(cruise, tmp_path):
    """The 50 Hz lead-lag's held output drives the elevator servo: the loop cut there is
    -K(z) G(z), G the ZOH discretization of servo, airframe and gyro (python-control)."""
    cl = closed_loop(cruise, _fcs(tmp_path, _sampled_lead_lag(50)), dt=0.01)
    (m,) = margins(cl)
    assert (m.break_, m.broken_at, m.kind) == ("de", "comp", "input")
    air = airframe_model(cruise)
    plant = control.ss(air.A, air.B, air.C, air.D, inputs=list(air.inputs),
                       outputs=list(air.outputs))
    cont = control.interconnect(
        [plant, control.tf([1.0], [0.02, 1.0], inputs="q", outputs="q_m"),
         control.tf([25.0], [1.0, 25.0], inputs="comp", outputs="de")],
        inputs=["comp"], outputs=["q_m"], check_unused=False)
    g = control.c2d(control.ss(cont.A, cont.B, cont.C, cont.D), 0.02, "zoh")
    kd = control.c2d(control.ss(control.tf([0.15 / 2.0, 0.15], [1 / 8.0, 1.0])), 0.02, "zoh")
    ref = -(kd * g)
    w = np.array([0.1, 1.0, 3.0, 30.0, 150.0])
    np.testing.assert_allclose(m.loop(np.exp(1j * w * 0.02)), ref(np.exp(1j * w * 0.02)),
                               rtol=1e-8)
    # margins against a dense grid of the reference loop up to the Nyquist frequency
    w = np.logspace(-4, math.log10(math.pi / 0.02), 40001)
    h = ref(np.exp(1j * w * 0.02))
    up = np.flatnonzero(np.diff(np.sign(np.abs(h) - 1.0)))
    pm = min(180.0 - abs(math.degrees(np.angle(h[i] + (h[i + 1] - h[i]) * (1 - abs(h[i]))
                                            / (abs(h[i + 1]) - abs(h[i]))))) for i in up)
    cross = [i for i in np.flatnonzero(np.diff(np.sign(h.imag))) if h[i].real < 0]
    gm = min([1.0 / abs(h[i].real) for i in cross] + [1.0 / abs(h[-1].real)])
    assert m.phase_margin_deg == pytest.approx(pm, abs=5e-3)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=0.01)
    # the gyro is continuous-time: the loop cut at its output is not a discrete-time system
    with pytest.raises(InputError, match="sensor 'q_m' is continuous-time"):
        margins(cl, sensors=True)


def test_fast_sampling_approaches_the_continuous_loop(cruise, tmp_path):
    """Margins and closed-loop modes of the sampled lead-lag converge to those of the
    continuous one, the error shrinking about in proportion to T (the hold's T/2 lag)."""
    dt = 0.0025
    cont = closed_loop(cruise, _fcs(tmp_path, _sampled_lead_lag(0)), dt=dt)
    (mc,) = margins(cont)
    ref = {x.name: x.eigenvalue for x in closed_loop_modes(cont)}
    errors = []
    for rate in (25, 100, 400):
        cl = closed_loop(cruise, _fcs(tmp_path, _sampled_lead_lag(rate), f"r{rate}.toml"),
                         dt=dt)
        (m,) = margins(cl)
        found = {x.name: x.eigenvalue for x in closed_loop_modes(cl)}
        assert {"short_period", "phugoid", "dutch_roll", "roll", "spiral"} <= set(found)
        errors.append((abs(m.phase_margin_deg - mc.phase_margin_deg),
                       abs(m.gain_margin_db - mc.gain_margin_db),
                       abs(found["short_period"] - ref["short_period"]),
                       abs(found["dutch_roll"] - ref["dutch_roll"])))
    errors = np.array(errors)
    assert np.all(errors[1:, :3] < errors[:-1, :3] / 2.5), errors
    assert errors[-1, 0] < 0.05 and errors[-1, 1] < 1.0, errors      # deg, dB at 400 Hz
    assert errors[-1, 2] < 0.01 * abs(ref["short_period"]), errors
    assert np.all(errors[:, 3] < 1e-6), errors               # a longitudinal loop: DR untouched


def test_cli_margins_break_at_a_held_signal(tmp_path, capsys):
    path = tmp_path / "sampled.toml"
    path.write_text('[fcs]\nname = "sampled"\n' + _sampled_lead_lag(50))
    args = ["margins", "navion", "--speed", "176ft/s", "--fcs", str(path), "--json"]
    assert main(args + ["--break", "comp"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sample_period"] == pytest.approx(0.02)
    assert [(l["break"], l["broken_at"], l["domain"]) for l in out["loops"]] == [
        ("de", "comp", "discrete"), ("comp", "comp", "discrete")]
    assert out["loops"][0]["gain_margin_db"] == out["loops"][1]["gain_margin_db"]
    assert main(args + ["--break", "q_m"]) == 2
    assert "continuous-time" in capsys.readouterr().err


def _dutch_roll(cl):
    return next(m for m in closed_loop_modes(cl) if m.name == "dutch_roll")


def _participation(cl, lam, names):
    A = cl.model.A
    vals, right = np.linalg.eig(A)
    k = int(np.argmin(np.abs(vals - lam)))
    p = np.abs(np.linalg.inv(right).T[:, k] * right[:, k])
    p /= p.sum()
    return sum(p[i] for i, s in enumerate(cl.model.states) if s in names)


@pytest.mark.parametrize("aircraft, fcs, change", [
    ("navion", "navion_yaw_damper", {"k_r.gain": 1.0}),          # a fast r-servo-roll pair
    ("b747", "b747_yaw_damper", {"act_dr.bandwidth": 2.0}),      # a slow servo
    ("navion", "navion_yaw_damper", {}), ("b747", "b747_yaw_damper", {})])
def test_dutch_roll_is_the_root_grown_from_the_open_loop_one(aircraft, fcs, change):
    """The closed-loop Dutch roll is the sideslip oscillation, not the fastest lateral
    pair: of the oscillatory roots, the one where v takes the largest part; and it is
    continuous in the damper gain, at a thousandth of the gain within 1e-3 of the open-loop
    Dutch roll.  (With the first two changes, naming by rank called a 2.1 rad/s
    yaw-rate/servo/roll pair at -8.7 1/s, and a 1.4 rad/s servo pair, the Dutch roll.)"""
    ac = fd.load_aircraft(aircraft)
    tp = fd.trim(ac, fd.Condition(speed=53.6448)) if aircraft == "navion" else fd.trim(ac)
    f = fd.load_fcs(FCS / f"{fcs}.toml").with_values(change)
    cl = closed_loop(tp, f)
    dr = _dutch_roll(cl)
    pairs = [lam for lam in np.linalg.eigvals(cl.model.A) if lam.imag > 1e-9]
    sideslip = max(pairs, key=lambda lam: _participation(cl, lam, ("v",)))
    assert dr.eigenvalue == pytest.approx(sideslip, rel=1e-9)
    open_loop = next(m for m in fd.modes(cl.airframe) if m.name == "dutch_roll")
    gain = f.block("k_r").params["gain"]
    weak = closed_loop(tp, f.with_values({"k_r.gain": gain * 1e-3}))
    assert abs(_dutch_roll(weak).eigenvalue - open_loop.eigenvalue) < 1e-3 * open_loop.wn
    fast = [m for m in closed_loop_modes(cl) if m.name.startswith("fcs:")]
    assert all(abs(m.eigenvalue - dr.eigenvalue) > 1e-6 for m in fast)


def test_campaign_linear_metrics_of_a_sampled_data_damper(cruise, navion):
    """[linear] metrics of an FCS with discrete parts: the margins of the loop cut at the
    held output driving the elevator, and the discrete closed-loop modes."""
    from flightdyn.campaign.fcs import linear_metrics
    from flightdyn.fcs.program import build
    f = fd.load_fcs(FCS / "navion_digital_pitch_damper.toml")
    program = build(f, navion, 0.01)
    values = linear_metrics(cruise, program, 0.01, ("modes", "margins"), True)
    cl = closed_loop(cruise, f)
    at_de, at_gyro = margins(cl, sensors=True)
    assert values["gain_margin_db_de"] == pytest.approx(at_de.gain_margin_db, rel=1e-12)
    assert values["phase_margin_deg_q_m"] == pytest.approx(at_gyro.phase_margin_deg, rel=1e-12)
    sp = next(m for m in closed_loop_modes(cl) if m.name == "short_period")
    assert values["short_period_zeta"] == pytest.approx(sp.zeta, rel=1e-12)
    assert 0.8 < sp.zeta < 0.85 and at_de.gain_margin_db > 6 and at_de.phase_margin_deg > 45
