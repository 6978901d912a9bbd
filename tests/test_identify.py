"""System identification (flightdyn.identify): recovery of known parameters from simulated
flight data, the statistics of the Cramer-Rao bounds, input design, data compatibility and
bad data.  Truth = the bundled Navion (Teper's derivatives); the data come from
flightdyn.simulate, the estimators never see the truth except as the quantity to recover."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

import flightdyn as fd
from flightdyn.bundled import bundled_aircraft
from flightdyn.errors import InputError
from flightdyn.identify import (IdentificationError, from_time_history, make_flight_data,
                                output_error)
from flightdyn.identify import NonlinearModel, _kernels
from flightdyn.identify.report import (identified_aircraft_text, identified_increments_text,
                                       write_results)
from flightdyn.identify.result import Estimate
from flightdyn.identify.consistency import consistency
from flightdyn.identify.equation_error import (equation_error, measured_coefficients,
                                               recursive_transform)
from flightdyn.identify.regression import fourier_transform, least_squares
from flightdyn.signals import relative_peak_factor
from flightdyn.units import FT

LONGITUDINAL = ("CL_alpha", "CD_alpha", "CL_de", "Cm_alpha", "Cm_q", "Cm_de")
LATERAL = ("Cl_beta", "Cl_p", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr")


@pytest.fixture(scope="module")
def navion():
    return fd.load_aircraft(bundled_aircraft()["navion"])


@pytest.fixture(scope="module")
def trim_point(navion):
    return fd.trim(navion, fd.Condition(speed=176 * FT))


def _with(aircraft, **values):
    """The aircraft with some aerodynamic coefficients changed (a wrong prior)."""
    model = aircraft.aero
    return aircraft.with_changes(aero=type(model)(values={**model.values, **values},
                                                  moment_axes=model.moment_axes,
                                                  alpha_ref=model.alpha_ref,
                                                  reference_speed=model.reference_speed))


def _truth(aircraft, names):
    return np.array([aircraft.aero.get(n) for n in names])


@pytest.fixture(scope="module")
def stepped(navion, trim_point):
    """3-2-1-1 on the elevator, doublets on aileron and rudder, switching on the samples."""
    inputs = [fd.parse_signal("3211:de:amp=2deg,start=1,width=0.6"),
              fd.parse_signal("doublet:da:amp=3deg,start=6,width=1"),
              fd.parse_signal("doublet:dr:amp=3deg,start=9,width=1")]
    return fd.simulate(navion, trim_point, inputs, 14.0, integrator=fd.RK4(dt=0.02))


@pytest.fixture(scope="module")
def multisine(navion, trim_point):
    """Orthogonal multisines on all three surfaces (smooth: exact derivatives possible)."""
    ms = fd.design_multisines(["de", "da", "dr"], duration=20.0, band=(0.1, 1.5),
                              amplitude=[0.03, 0.04, 0.05])
    return fd.simulate(navion, trim_point, [ms], 20.0)


# ---------------------------------------------------------------------------------------
def test_model_outputs_are_simulate_outputs(navion, stepped):
    """The output-error model flies the same compiled RK4 kernel as simulate: identical
    channels, and the complex-step trajectory's real part is the real one."""
    data = from_time_history(stepped)
    model = fd.identify.NonlinearModel(navion, [data], ["Cm_q", "init.theta"],
                                       outputs=_kernels.MODEL_OUTPUTS, hold="zoh")
    (y,), (S,) = model.evaluate(model.initial, True)
    for j, name in enumerate(_kernels.MODEL_OUTPUTS):
        np.testing.assert_allclose(y[:, j], stepped[name], rtol=0, atol=1e-12, err_msg=name)
    # exact sensitivity: against a central difference with a well-chosen step
    h = 1e-4
    (yp,), _ = model.evaluate(model.initial + [h, 0.0], False)
    (ym,), _ = model.evaluate(model.initial - [h, 0.0], False)
    q = _kernels.MODEL_OUTPUTS.index("q")
    fd_sens = (yp[:, q] - ym[:, q]) / (2 * h)
    np.testing.assert_allclose(S[:, q, 0], fd_sens, atol=1e-7 * np.max(np.abs(fd_sens)))


def test_output_error_noise_free_recovers_truth(navion, stepped):
    free = LONGITUDINAL + LATERAL
    truth = _truth(navion, free)
    prior = _with(navion, **{k: 1.25 * v for k, v in zip(free, truth)})
    est = output_error(prior, from_time_history(stepped), free, hold="zoh")
    assert est.fit["converged"]
    np.testing.assert_allclose(est.values, truth, rtol=1e-6)
    np.testing.assert_allclose(est.initial, 1.25 * truth)


def test_equation_error_noise_free_recovers_truth(navion, multisine):
    free = ("CL0", "CD0", "Cm0") + LONGITUDINAL + LATERAL + (
        "Cm_alphadot", "CY_beta", "CY_dr", "Cl_r", "Cn_p", "Cn_da", "Cl_dr")
    est = equation_error(navion, from_time_history(multisine), free)
    np.testing.assert_allclose(est.values, _truth(navion, est.names), rtol=1e-6, atol=1e-9)
    assert set(est.names) == set(free)
    for c in est.fit["coefficients"].values():
        assert c["r_squared"] > 1 - 1e-12


def _noisy(result, sigma, seed):
    rng = np.random.default_rng(seed)
    ch = {n: result[n].copy() for n in result.names}
    for name, s in sigma.items():
        ch[name] = ch[name] + s * rng.standard_normal(len(result.time))
    return make_flight_data(result.time, ch, source="noisy simulation")


SENSOR_NOISE = {"Vt": 0.2, "alpha_nb": 0.002, "beta_nb": 0.002, "p": 0.002, "q": 0.002,
                "r": 0.002, "phi": 0.003, "theta": 0.003, "psi": 0.003, "h": 0.5,
                "a_x": 0.05, "a_y": 0.05, "a_z": 0.05}


@pytest.mark.parametrize("case", ["stepped", "multisine"])
def test_output_error_noisy_within_three_sigma(navion, stepped, multisine, case):
    result = {"stepped": stepped, "multisine": multisine}[case]
    free = LONGITUDINAL + LATERAL
    truth = _truth(navion, free)
    prior = _with(navion, **{k: 0.8 * v for k, v in zip(free, truth)})
    data = _noisy(result, SENSOR_NOISE, seed=11)
    # the first sample is noisy too: estimate the initial state with the derivatives
    states = ("u", "v", "w", "p", "q", "r", "phi", "theta", "psi", "h")
    est = output_error(prior, data, free + tuple(f"init.{s}" for s in states),
                       hold="zoh" if case == "stepped" else "linear")
    z = (est.values[:len(free)] - truth) / est.std_errors[:len(free)]
    assert np.all(np.abs(z) < 3.0), dict(zip(free, z.round(2)))
    # relaxation estimates the output noise: within 10 % of what was added
    for name, s in SENSOR_NOISE.items():
        assert est.fit["noise_std"][name] == pytest.approx(s, rel=0.1), name


def _cm_regression(navion, multisine):
    c = measured_coefficients(navion, from_time_history(multisine))
    X = np.column_stack([np.ones_like(c["alpha"]), c["alpha"], c["q"], c["de"]])
    return X, X @ _truth(navion, ("Cm0", "Cm_alpha", "Cm_q", "Cm_de"))


def test_monte_carlo_scatter_matches_cramer_rao(navion, multisine):
    """200 seeded noise realizations of the equation-error Cm regression (regressors from
    the noise-free flight, noise on the dependent variable, 2000 samples): the scatter of
    the estimates over the mean Cramer-Rao bound lies in [0.7, 1.5] with white noise; with
    AR(1) colored noise (rho = 0.9) the white bound is far too small and the Morelli-Klein
    correction brings the ratio back into [0.7, 1.5]."""
    X, z0 = _cm_regression(navion, multisine)
    names = ["Cm0", "Cm_alpha", "Cm_q", "Cm_de"]
    rng = np.random.default_rng(2016)
    for kind in ("white", "colored"):
        est, bound, bound_white = [], [], []
        for _ in range(200):
            if kind == "white":
                e = 0.002 * rng.standard_normal(len(z0))
            else:
                rho = 0.9
                e = lfilter([np.sqrt(1 - rho**2)], [1, -rho],
                            0.002 * rng.standard_normal(len(z0) + 300))[300:]
            reg = least_squares(X, z0 + e, names)
            est.append(reg.theta)
            bound.append(np.sqrt(np.diag(reg.covariance)))
            bound_white.append(np.sqrt(np.diag(reg.covariance_white)))
        scatter = np.std(est, axis=0, ddof=1)
        ratio = scatter / np.mean(bound, axis=0)
        assert np.all((ratio > 0.7) & (ratio < 1.5)), (kind, ratio)
        if kind == "colored":
            assert np.all(scatter / np.mean(bound_white, axis=0) > 3.0)


def test_colored_information_is_the_truncated_double_sum():
    """The FFT form equals sum_{|i-j| <= L} z(i) z(j)^T R_vv(i-j) summed directly."""
    from flightdyn.identify.regression import colored_information
    rng = np.random.default_rng(0)
    n = 1500
    z = rng.standard_normal((n, 3)).cumsum(axis=0)
    v = lfilter([1.0], [1.0, -0.9], rng.standard_normal(n))
    r = np.array([v[:n - k] @ v[k:] for k in range(n)]) / n
    lag_e = int(np.argmax(r[1:] < r[0] / np.e)) + 1
    want = r[0] * z.T @ z
    for k in range(1, 4 * lag_e + 1):
        g = z[:-k].T @ z[k:]
        want += r[k] * (g + g.T)
    np.testing.assert_allclose(colored_information(z, v), want, rtol=1e-12)


def test_multisines_orthogonal_with_their_peak_factor():
    amps = [0.03, 0.04, 0.05]
    ms = fd.design_multisines(["de", "da", "dr"], duration=20.0, band=(0.1, 2.0),
                              amplitude=amps, rate=100.0)
    t = np.arange(2000) / 100.0
    U = np.column_stack([s.value(t) for s in ms.signals])
    gram = U.T @ U
    norm = np.sqrt(np.diag(gram))
    off = gram / np.outer(norm, norm) - np.eye(3)
    assert np.max(np.abs(off)) < 1e-12                       # orthogonal over the record
    np.testing.assert_allclose(np.max(np.abs(U), axis=0), amps, rtol=1e-12)   # peak = amp
    harmonics = [set(s.harmonics) for s in ms.signals]
    assert not (harmonics[0] & harmonics[1] or harmonics[1] & harmonics[2])
    for j, s in enumerate(ms.signals):
        rpf = relative_peak_factor(U[:, j])
        schroeder = fd.Multisine(s.channel, duration=20.0, harmonics=s.harmonics,
                                 amplitudes=s.amplitudes,
                                 phases=tuple(-np.pi * np.arange(1, len(s.harmonics) + 1)
                                              * np.arange(len(s.harmonics))
                                              / len(s.harmonics)))
        assert rpf <= relative_peak_factor(schroeder.value(t)) + 1e-12
        assert 1.0 <= rpf < 1.2                         # Morelli: ~1.0-1.1 after optimizing
        assert abs(U[0, j]) < 1e-3 * amps[j]            # starts at a zero crossing
    # a multisine through the CLI syntax is the same design
    parsed = fd.parse_signal("multisine:de+da+dr:amp=2deg,duration=20,f0=0.1,f1=2")
    assert [s.harmonics for s in parsed.signals] == [s.harmonics for s in ms.signals]


def test_consistency_recovers_injected_instrument_errors(navion, multisine):
    injected = {"bias.a_x": 0.05, "bias.a_y": -0.03, "bias.a_z": 0.1, "bias.p": 0.002,
                "bias.q": -0.003, "bias.r": 0.001, "scale.alpha_nb": 0.05,
                "bias.alpha_nb": 0.01, "scale.beta_nb": -0.03, "bias.beta_nb": -0.005,
                "bias.Vt": 0.5}
    ch = {n: multisine[n].copy() for n in multisine.names}
    for k in ("a_x", "a_y", "a_z", "p", "q", "r", "Vt"):
        ch[k] = ch[k] + injected[f"bias.{k}"]
    for k in ("alpha_nb", "beta_nb"):
        ch[k] = (1 + injected[f"scale.{k}"]) * ch[k] + injected[f"bias.{k}"]
    noise = {"a_x": 0.002, "a_y": 0.002, "a_z": 0.002, "p": 1e-4, "q": 1e-4, "r": 1e-4,
             "alpha_nb": 0.001, "beta_nb": 0.001, "Vt": 0.1, "phi": 0.002, "theta": 0.002,
             "psi": 0.002, "h": 0.3}
    rng = np.random.default_rng(3)
    for k, s in noise.items():
        ch[k] = ch[k] + s * rng.standard_normal(len(multisine.time))
    est = consistency(navion, make_flight_data(multisine.time, ch))
    for name, value in injected.items():
        assert abs(est[name] - value) < 3.0 * est.std_error(name), name
        assert est.std_error(name) < 0.25 * abs(value), name      # and they are resolved


def test_frequency_domain_matches_time_domain(navion, multisine):
    free = ("Cm_alpha", "Cm_q", "Cm_de", "CL_alpha", "CL_de", "Cl_beta", "Cl_p", "Cl_da",
            "Cn_beta", "Cn_r", "Cn_dr")
    data = _noisy(multisine, {"a_x": 0.05, "a_y": 0.05, "a_z": 0.05, "p": 0.002,
                              "q": 0.002, "r": 0.002}, seed=5)
    td = equation_error(navion, data, free + ("Cm0", "CL0", "Cl0", "Cn0"), smooth_hz=4.0)
    fq = equation_error(navion, data, free, domain="frequency", band=(0.1, 1.6),
                        smooth_hz=4.0)
    for name in free:
        diff = fq[name] - td[name]
        assert abs(diff) < 3.0 * np.hypot(fq.std_error(name), td.std_error(name)), name
    # the recursive (real-time) transform is the batch one
    x = np.column_stack([multisine["q"], multisine["de"]])
    freqs = np.arange(2, 31) / 20.0
    np.testing.assert_allclose(recursive_transform(x, 0.01, freqs),
                               fourier_transform(x, 0.01, freqs), rtol=0, atol=1e-12)


def test_stepwise_regression_finds_the_structure(navion, multisine):
    data = _noisy(multisine, {"q": 0.002, "a_z": 0.05, "a_x": 0.05}, seed=9)
    candidates = ("Cm0", "Cm_alpha", "Cm_q", "Cm_de", "Cm_beta", "Cm_p", "Cm_r", "Cm_da",
                  "Cm_dr")
    est = equation_error(navion, data, candidates, select=True, smooth_hz=4.0)
    assert set(est.names) == {"Cm0", "Cm_alpha", "Cm_q", "Cm_de"}
    steps = est.metadata["stepwise"]["Cm"]["steps"]
    assert [s["pse"] for s in steps] == sorted((s["pse"] for s in steps), reverse=True)


# ---------------------------------------------------------------------------------------
# Bad data
def test_missing_channels_are_named(navion, stepped):
    ch = {n: stepped[n] for n in stepped.names if n not in ("q", "a_z")}
    data = make_flight_data(stepped.time, ch, source="flight 7")
    with pytest.raises(InputError, match=r"flight 7: missing channel\(s\) q, a_z"):
        output_error(navion, data, ["Cm_q"], outputs=["q", "a_z", "theta"])
    with pytest.raises(InputError, match=r"missing channel\(s\) q, a_z"):
        equation_error(navion, data, ["Cm_q"])


def test_times_must_increase(stepped):
    t = stepped.time.copy()
    ch = {"q": stepped["q"]}
    t[5] = t[4]
    with pytest.raises(InputError, match=r"duplicate time at sample 5 \(t = 0\.08 s"):
        make_flight_data(t, ch, source="f")
    t[5] = t[3]
    with pytest.raises(InputError, match=r"non-monotonic time at sample 5"):
        make_flight_data(t, ch, source="f")


def test_nan_samples_reported_and_dropped(stepped):
    q = stepped["q"].copy()
    q[[10, 11, 40]] = np.nan
    with pytest.raises(InputError, match=r"NaN or infinite samples in q \(3, first at "
                                         r"t = 0\.2 s\).*drop_nan=True"):
        make_flight_data(stepped.time, {"q": q, "de": stepped["de"]}, source="f")
    data = make_flight_data(stepped.time, {"q": q, "de": stepped["de"]}, source="f",
                            drop_nan=True)
    assert data.n == len(stepped.time) and np.all(np.isfinite(data["q"]))
    assert "dropped 3 samples" in data.notes[0]
    np.testing.assert_allclose(data["q"][11], 0.5 * (stepped["q"][9] + stepped["q"][12])
                               + (stepped["q"][12] - stepped["q"][9]) / 6, rtol=1e-12)


def test_unknown_free_parameter(navion, stepped):
    data = from_time_history(stepped)
    with pytest.raises(InputError, match=r"unknown free parameter 'Cm_alfa' \(did you mean "
                                         r"'Cm_alpha'\?\)"):
        output_error(navion, data, ["Cm_alfa"])
    with pytest.raises(InputError, match=r"unknown free parameter 'Cm_alfa'"):
        equation_error(navion, data, ["Cm_alfa"])
    with pytest.raises(InputError, match=r"'bias.mach': 'mach' is not a fitted output"):
        output_error(navion, data, ["bias.mach"])


def test_unidentifiable_problem_names_the_parameters(navion, stepped):
    data = from_time_history(stepped)
    # the Navion has no speed derivatives (no reference speed): Cm_u's regressor is zero
    with pytest.raises(IdentificationError, match=r"no information on Cm_u \(their "
                                                  r"sensitivities are zero"):
        equation_error(navion, data, ["Cm_alpha", "Cm_q", "Cm_de", "Cm_u"])
    # the heading feeds nothing back (flat Earth): its initial value and a heading bias do
    # the same thing to psi
    with pytest.raises(IdentificationError, match=r"singular .*: init.psi, bias.psi have no "
                                                  r"independent effect"):
        output_error(navion, data, ["Cm_q", "init.psi", "bias.psi"], outputs=["q", "psi"],
                     hold="zoh")


# ---------------------------------------------------------------------------------------
# Flight data in
def test_csv_with_unit_headers_and_channel_map(tmp_path, stepped):
    from flightdyn.identify import read_flight_data
    path = tmp_path / "flight.csv"
    t = stepped.time
    cols = {"time [s]": t, "AOA [deg]": np.degrees(stepped["alpha_nb"]),
            "Q [deg/s]": np.degrees(stepped["q"]), "ALT [ft]": stepped["h"] / FT,
            "de [deg]": np.degrees(stepped["de"]), "AZ [g]": stepped["a_z"] / 9.80665,
            "comment": np.zeros_like(t)}
    rows = [",".join(cols)] + [",".join(f"{v:.15g}" for v in r)
                               for r in np.column_stack(list(cols.values()))]
    path.write_text("\n".join(rows) + "\n")
    data = read_flight_data(path, channel_map={"AOA": "alpha_nb", "Q": "q", "ALT": "h",
                                               "AZ": "a_z"})
    assert set(data.channels) == {"alpha_nb", "q", "h", "de", "a_z"}       # comment ignored
    for name in data.channels:
        np.testing.assert_allclose(data[name], stepped[name], rtol=1e-13, atol=1e-13)
    with pytest.raises(InputError, match=r"column 'Q' has unit 'deg/s', which is not a unit "
                                         r"of rad\b"):
        read_flight_data(path, channel_map={"Q": "alpha_nb"})


def test_parquet_resampled_and_several_maneuvers(tmp_path, navion, trim_point):
    from flightdyn.identify import read_flight_data
    from flightdyn.io.parquet import to_table, write_table
    runs = []
    for i, sig in enumerate(("3211:de:amp=2deg,start=0.5,width=0.5",
                             "doublet:da:amp=3deg,start=0.5,width=1")):
        res = fd.simulate(navion, trim_point, [fd.parse_signal(sig)], 6.0,
                          integrator=fd.RK4(dt=0.01))
        path = tmp_path / f"m{i}.parquet"
        write_table(path, to_table({"time": res.time, **{n: res[n] for n in res.names}},
                                   units={"time": "s", **dict(zip(res.names, res.units))}))
        runs.append((res, path))
    data = [read_flight_data(p) for _, p in runs]
    assert all(d.dt == pytest.approx(0.01) for d in data)
    coarse = read_flight_data(runs[0][1], rate=50.0)
    assert coarse.n == 301 and "resampled to 50 Hz" in coarse.notes[0]
    np.testing.assert_allclose(coarse["q"], runs[0][0]["q"][::2], rtol=0, atol=1e-12)
    # two maneuvers fitted together: each its own initial state, one set of coefficients
    free = ("Cm_alpha", "Cm_q", "Cm_de", "Cl_p", "Cl_da", "Cn_beta", "init.theta")
    truth = _truth(navion, free[:-1])
    prior = _with(navion, **{k: 1.2 * v for k, v in zip(free[:-1], truth)})
    est = output_error(prior, data, free, hold="zoh")
    assert est.names[-2:] == ("init.theta#1", "init.theta#2")
    np.testing.assert_allclose(est.values[:-2], truth, rtol=1e-6)
    np.testing.assert_allclose(est.values[-2:], trim_point.state[7], rtol=1e-9)


def test_output_error_increments_over_a_table_model(tmp_path):
    """A table model's coefficients are not single numbers of the file: output error frees
    increments added to them.  Truth: the bundled Navion tables (stall off) with its Cm and
    Cm_q tables shifted and CL tilted in alpha, flown noise-free; the increments estimated
    over the unshifted tables are the shifts (the tilt about alpha_ref, the initial angle
    of attack, as the increments are written)."""
    src = bundled_aircraft()["navion_tables"]
    toml = src.read_text().replace("enabled = true", "enabled = false")
    lines = (src.parent / "navion_tables.csv").read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("alpha,"))
    cols = lines[head].split(",")
    tilt, alpha_a = 0.3, np.radians(2.0)
    shift = {"Cm0": 0.02, "Cm_q": -1.5, "Cm_de": 0.1}
    truth_lines = lines[:head + 1]
    for ln in lines[head + 1:]:
        v = [float(x) for x in ln.split(",")]
        for key, d in shift.items():
            v[cols.index(key.removesuffix("0"))] += d
        v[cols.index("CL")] += tilt * (np.radians(v[0]) - alpha_a)
        truth_lines.append(",".join(repr(float(x)) for x in v))
    (tmp_path / "navion_tables.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "truth.csv").write_text("\n".join(truth_lines) + "\n")
    (tmp_path / "prior.toml").write_text(toml)
    (tmp_path / "truth.toml").write_text(toml.replace('"navion_tables.csv"', '"truth.csv"'))
    prior = fd.load_aircraft(tmp_path / "prior.toml")
    truth = fd.load_aircraft(tmp_path / "truth.toml")
    inputs = [fd.parse_signal("3211:de:amp=2deg,start=1,width=0.6"),
              fd.parse_signal("doublet:da:amp=3deg,start=6,width=1")]
    res = fd.simulate(truth, fd.trim(truth, fd.Condition(speed=176 * FT)), inputs, 10.0,
                      integrator=fd.RK4(dt=0.02))
    data = from_time_history(res)
    alpha_ref = np.arctan2(data["w"][0], data["u"][0])
    expected = {**shift, "CL0": tilt * (alpha_ref - alpha_a), "CL_alpha": tilt}
    free = [f"delta.{k}" for k in expected]
    est = output_error(prior, data, free, hold="zoh")
    np.testing.assert_allclose(est.values, list(expected.values()), rtol=1e-6)
    assert est.fit["converged"]
    with pytest.raises(InputError, match=r"delta\.Cm_q"):
        output_error(prior, data, ["Cm_q"])
    # The identified file carries them as [aero.increments]: loaded and flown, it is the
    # identified model (to rounding), and simulate flies the truth with it.
    write_results(tmp_path / "id", est, aircraft_path=tmp_path / "prior.toml", plots=False)
    text = (tmp_path / "id" / "identified.toml").read_text()
    assert "[aero.increments]" in text
    assert f'"{(tmp_path / "navion_tables.csv").resolve()}"' in text   # the tables flown
    assert text.count("# identified (output-error), std error") == len(expected)
    ident = fd.load_aircraft(tmp_path / "id" / "identified.toml")
    assert ident.aero_increments.alpha_ref == alpha_ref
    for key, value in zip(expected, est.values):
        assert ident.aero_increments.get(key) == value
    flown = NonlinearModel(ident, [data], [], hold="zoh").evaluate(np.zeros(0), False)[0][0]
    np.testing.assert_allclose(flown, est.records[0].model, rtol=1e-12, atol=1e-12)
    again = fd.simulate(ident, fd.trim(ident, fd.Condition(speed=176 * FT)), inputs, 10.0,
                        integrator=fd.RK4(dt=0.02))
    for channel in ("alpha", "q", "theta", "p", "a_z"):
        np.testing.assert_allclose(again[channel], res[channel], rtol=1e-5,
                                   atol=1e-6 * np.max(np.abs(res[channel])))
    # estimated again over the identified file: its increments plus the new estimates
    more = Estimate("output-error", ("delta.Cm_q", "delta.Cn_r"), np.array([0.25, -0.5]),
                    np.array([0.01, 0.02]), np.array([0.01, 0.02]), np.zeros(2),
                    np.diag([1e-4, 4e-4]), {})
    twice = identified_increments_text(tmp_path / "id" / "identified.toml", more, 0.0)
    (tmp_path / "twice.toml").write_text(twice)
    ident2 = fd.load_aircraft(tmp_path / "twice.toml")
    assert ident2.aero_increments.get("Cm_q") == est["delta.Cm_q"] + 0.25
    assert ident2.aero_increments.get("Cn_r") == -0.5
    assert ident2.aero_increments.alpha_ref == alpha_ref
    assert "Cn_r = -0.5    # identified (output-error), std error 0.02 (not in the" in twice


def test_increments_table_in_the_aircraft_file(tmp_path):
    """[aero.increments] is a derivative model added to another model's coefficients:
    flying a table model with Cm0 and Cm_q increments is flying its tables shifted by
    them (the tables' moments are about the stability axes, as the increments' are);
    a stability-derivative model refuses it (its coefficients are the file's numbers)."""
    src = bundled_aircraft()["navion_tables"]
    toml = src.read_text().replace("enabled = true", "enabled = false")
    lines = (src.parent / "navion_tables.csv").read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("alpha,"))
    cols = lines[head].split(",")
    shifted = lines[:head + 1]
    for ln in lines[head + 1:]:
        v = [float(x) for x in ln.split(",")]
        v[cols.index("Cm")] += 0.01
        v[cols.index("Cm_q")] += -2.0
        shifted.append(",".join(repr(float(x)) for x in v))
    (tmp_path / "navion_tables.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "shifted.csv").write_text("\n".join(shifted) + "\n")
    (tmp_path / "shifted.toml").write_text(toml.replace('"navion_tables.csv"', '"shifted.csv"'))
    (tmp_path / "inc.toml").write_text(toml + "\n[aero.increments]\nCm0 = 0.01\nCm_q = -2.0\n")
    shifted_ac = fd.load_aircraft(tmp_path / "shifted.toml")
    inc_ac = fd.load_aircraft(tmp_path / "inc.toml")
    cond = fd.Condition(speed=176 * FT)
    inputs = [fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=0.5")]
    a = fd.simulate(shifted_ac, fd.trim(shifted_ac, cond), inputs, 4.0, integrator=fd.RK4(dt=0.02))
    b = fd.simulate(inc_ac, fd.trim(inc_ac, cond), inputs, 4.0, integrator=fd.RK4(dt=0.02))
    np.testing.assert_allclose(b.data, a.data, rtol=1e-9, atol=1e-9)
    navion = bundled_aircraft()["navion"].read_text()
    (tmp_path / "bad.toml").write_text(navion + "\n[aero.increments]\nCm0 = 0.01\n")
    with pytest.raises(InputError, match=r"aero\.increments.*change its coefficients"):
        fd.load_aircraft(tmp_path / "bad.toml")


def test_identified_file_in_per_degree_units(tmp_path):
    """An estimate is written into a per-degree, textbook-convention [aero] table in the
    file's own terms: reading the identified file back gives the estimate (the other
    coefficients of this file are read per degree too: it is not flown)."""
    ac = fd.load_aircraft(bundled_aircraft()["navion"])
    lines = []
    for ln in bundled_aircraft()["navion"].read_text().splitlines():
        key = ln.split("=")[0].strip()
        if key == "derivative_unit":
            ln = 'derivative_unit = "per_deg"'
        elif key == "aileron_convention":
            ln = 'aileron_convention = "textbook"'
        elif key in ("Cm_alpha", "Cl_da"):
            ln = f"{key} = {ac.aero.get(key) * np.pi / 180 * (-1 if key == 'Cl_da' else 1)!r}"
        lines.append(ln)
    (tmp_path / "deg.toml").write_text("\n".join(lines) + "\n")
    assert fd.load_aircraft(tmp_path / "deg.toml").aero.get("Cm_alpha") == pytest.approx(
        ac.aero.get("Cm_alpha"), rel=1e-14)
    est = Estimate("output-error", ("Cm_alpha", "Cl_da"), np.array([-0.7, 0.13]),
                   np.array([0.01, 0.002]), np.array([0.01, 0.002]), np.zeros(2),
                   np.diag([1e-4, 4e-6]), {})
    (tmp_path / "id.toml").write_text(identified_aircraft_text(tmp_path / "deg.toml", est))
    back = fd.load_aircraft(tmp_path / "id.toml").aero
    assert back.get("Cm_alpha") == pytest.approx(-0.7, rel=1e-11)
    assert back.get("Cl_da") == pytest.approx(0.13, rel=1e-11)
