"""A DAVE-ML control law flown at a sample rate, as a flight control computer's frame
(docs/fcs.md, "DAVE-ML control laws"): the law runs at the first stage of every m-th
step and its outputs hold until the next sample, in the single run and the batch kernel
alike; a period that is not a whole number of steps is refused."""

from dataclasses import replace

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.checkcase import case_scenario
from flightdyn.cli import main
from flightdyn.dynamics import round_fcs as rf
from flightdyn.dynamics.state import N_CONTROL
from flightdyn.errors import InputError
from flightdyn.scenario import bind_law, trim_start
from flightdyn.simulate_round import ROUND_OUTPUT_NAMES, outputs
from test_daveml_law_batch import _batch_inputs

FRAME = 2                       # 50 Hz at dt = 10 ms


@pytest.fixture(scope="module")
def held():
    """Case 13p1 to 5.6 s (the +100 ft step at 5 s), its law at 50 Hz, every step saved."""
    sc = fd.load_scenario(case_scenario("13p1"))
    sc = sc.with_changes(duration=5.6, save_every=1, fcs=replace(sc.fcs, sample_rate=50.0))
    start = trim_start(sc)
    law = bind_law(sc, start)
    P, X0, delta, n = _batch_inputs(sc, start, law)
    states, controls, status, steps = rf.run_batch_law(
        P[None], sc.earth.pack(), X0[None], law.L[None], law.base[None], delta, dt=sc.dt,
        n_steps=n, parallel=False)
    assert list(status) == [0] and list(steps) == [n]
    return sc, law, P, states[0], controls[0], n


def test_a_held_law_moves_its_surfaces_only_at_its_samples(held):
    sc, law, P, states, controls, n = held
    assert law.settings["sample_rate_hz"] == 50.0
    ctrl = controls[:, :N_CONTROL]
    for j in range(0, n + 1, FRAME):                 # constant over each 20 ms frame
        np.testing.assert_array_equal(ctrl[j:j + FRAME], np.repeat(ctrl[j:j + 1], len(
            ctrl[j:j + FRAME]), axis=0))
    jumps = np.flatnonzero(np.any(np.diff(ctrl, axis=0) != 0.0, axis=1)) + 1
    assert len(jumps) > 5 and np.all(jumps % FRAME == 0)
    de = ctrl[:, 1]                                 # the elevator holds its trim until
    assert np.abs(de[:500] - de[0]).max() < 1e-6     # 5.0 s, the first sample after the
    assert de[500] == pytest.approx(np.radians(-25.0))  # step, which puts it on its stop


def test_a_held_value_is_the_law_at_the_sampled_state(held):
    sc, law, P, states, controls, n = held
    E = sc.earth.pack()
    times = np.arange(n + 1) * sc.dt
    commands = law.command_history(times)
    ch, out = np.empty(rf.N_LAW_CHANNELS), np.zeros(N_CONTROL)
    for j in range(496, n + 1, FRAME):               # the samples around and after the step
        rf.law_at(states[j], commands[j], P, law.L, E, ch, out)
        np.testing.assert_allclose(out, controls[j, :N_CONTROL], rtol=0, atol=1e-13)
        if j + 1 <= n:                               # and the step after flies the same
            np.testing.assert_array_equal(controls[j + 1, :N_CONTROL], out)


def test_the_single_run_is_the_batch_and_differs_from_the_law_at_every_stage(held):
    sc, law, P, states, controls, n = held
    single = fd.run(sc)
    data = outputs(sc.aircraft, sc.earth, states[:, :14], controls, P, sc.earth.pack())
    for name in ("h", "v_d", "theta", "q", "de", "dT", "da", "dr"):
        ours = data[:, ROUND_OUTPUT_NAMES.index(name)]
        scale = max(1.0, np.abs(single[name]).max())
        assert np.abs(ours - single[name]).max() <= 1e-12 * scale, name
    assert single.metadata["fcs"]["sample_rate_hz"] == 50.0
    every_stage = fd.run(sc.with_changes(fcs=replace(sc.fcs, sample_rate=0.0)))
    before = single.time < 5.0                        # the held trim is the trim ...
    np.testing.assert_allclose(single["de"][before], every_stage["de"][before], atol=1e-9)
    late = single.time > 5.05                         # ... the 20 ms frame then lags
    assert np.abs(single["q"][late] - every_stage["q"][late]).max() > np.radians(0.5)


def test_a_sample_period_must_be_whole_steps(tmp_path, capsys):
    law = case_scenario("13p1").parent.parent / "f16" / "F16_control.dml"
    text = case_scenario("13p1").read_text().replace('"../f16/F16_control.dml"', f'"{law}"')
    bad = tmp_path / "case13p1.toml"
    bad.write_text(text.replace('lateral_deviation = "none"',
                                'lateral_deviation = "none"\nsample_rate = "30Hz"'))
    assert main(["run", str(bad), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "case13p1.toml:" in err and "fcs.sample_rate" in err and "whole number of steps" in err
    assert "Traceback" not in err and not (tmp_path / "out").exists()
    bad.write_text(text.replace('lateral_deviation = "none"',
                                'lateral_deviation = "none"\nsample_rate = "200Hz"'))
    with pytest.raises(InputError, match=r"sample_rate.*whole number of steps"):
        fd.load_scenario(bad)                        # faster than the 10 ms step
    sc = fd.load_scenario(case_scenario("13p1"))
    sc = sc.with_changes(duration=0.3, fcs=replace(sc.fcs, sample_rate=50.0), dt=0.03)
    with pytest.raises(InputError, match=r"sample period .* 0.02 s is not a whole number"):
        fd.run(sc)                                   # a step changed after loading
