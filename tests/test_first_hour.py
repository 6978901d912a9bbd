"""What a new user meets first: bundled names in the API, the bundled aircraft listed with
their sources and conditions, the file's own flight condition as the default trim, textbook
side-force and thrust data, the Vtdot channel, and linearization about any trim."""

import dataclasses
import json
import math
import re

import numpy as np
import pytest
from scipy.linalg import expm

import flightdyn as fd
from flightdyn.aircraft.loader import FileHead
from flightdyn.bundled import bundled_aircraft
from flightdyn.cli import main
from flightdyn.dynamics import eom
from flightdyn.dynamics.plant import Plant
from flightdyn.errors import InputError
from flightdyn.units import FT, LBF

NAVION = bundled_aircraft()["navion"]


# -- bundled aircraft by name ----------------------------------------------------------
def test_the_api_accepts_bundled_names(navion):
    by_name = fd.load_aircraft("navion")
    assert by_name.path == str(NAVION) and by_name.mass == navion.mass
    with pytest.raises(InputError) as exc:
        fd.load_aircraft("navoin")
    assert "no bundled aircraft of that name (did you mean 'navion'?)" in str(exc.value)
    assert f"bundled: {', '.join(bundled_aircraft())} (flightdyn aircraft" in str(exc.value)


def test_flightdyn_aircraft_lists_every_bundled_file_with_source_and_condition(capsys):
    assert main(["aircraft", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["aircraft"]
    assert [r["name"] for r in rows] == list(bundled_aircraft())
    for r in rows:
        head = FileHead(r["file"])
        assert r["title"] == head.name and r["source"] == " ".join(head.source.split())
        assert r["source"] and r["condition"] is not None
    navion = next(r for r in rows if r["name"] == "navion")
    assert navion["condition"] == {"speed": pytest.approx(176 * FT), "altitude": 0.0,
                                   "weight": pytest.approx(2750 * LBF)}
    assert main(["aircraft"]) == 0
    text = capsys.readouterr().out
    assert "navion: Navion (derivatives)" in text and "Teper" in text
    assert "53.645 m/s (104.3 kt, 176 ft/s) at 0 m" in text


def test_help_names_every_bundled_aircraft(capsys):
    with pytest.raises(SystemExit):
        main(["trim", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in bundled_aircraft())


def test_every_key_the_loader_takes_is_documented(monkeypatch):
    """Each key the loader accepts in [aircraft], [aircraft.condition], [mass], [geometry],
    [propulsion], [controls] and [sensors] of the bundled files (recorded as the loader
    checks for unknown keys) is named in docs/aircraft-format.md or, for DAVE-ML sources,
    docs/daveml.md: alpha_ref, reference_speed, CTx_u, ... included."""
    from pathlib import Path
    from flightdyn.aircraft import schema
    accepted = {}
    check = schema.Section.check_unknown

    def record(section, valid):
        accepted.setdefault(section.name, set()).update(valid)
        return check(section, valid)
    monkeypatch.setattr(schema.Section, "check_unknown", record)
    for path in bundled_aircraft().values():
        fd.load_aircraft(path)
    docs = Path(__file__).parents[1] / "docs"
    text = (docs / "aircraft-format.md").read_text() + (docs / "daveml.md").read_text()
    named = set(re.findall(r"`\[?([A-Za-z_0-9.]+)\]?`", text))
    named |= {n.split(".")[-1] for n in re.findall(r"\[([a-z_.]+)\]", text)}
    named |= set(re.findall(r"`\[[a-z_.]+\] ([A-Za-z_0-9]+) =", text))   # `[mass] daveml = ...`
    sections = ("aircraft", "aircraft.condition", "mass", "geometry", "propulsion",
                "controls", "sensors")
    assert set(sections) <= set(accepted)
    missing = {s: sorted(accepted[s] - named) for s in sections if accepted[s] - named}
    assert not missing, missing


def test_the_cli_page_names_every_bundled_aircraft():
    """docs/cli.md's FILE paragraph lists the bundled aircraft by hand: every one of them."""
    from pathlib import Path
    page = (Path(__file__).parents[1] / "docs" / "cli.md").read_text()
    para = page[page.index("`FILE` is an aircraft TOML file"):].split("\n\n")[0]
    listed = set(re.findall(r"`([a-z0-9_]+)`", para))
    assert set(bundled_aircraft()) <= listed, set(bundled_aircraft()) - listed


# -- [aircraft.condition] --------------------------------------------------------------
def test_file_condition_is_reported_and_is_the_default_trim(navion, b747, capsys):
    assert main(["validate", "b747"]) == 0
    out = capsys.readouterr().out
    assert "flight condition of the data (default trim): 235.915 m/s at 12192 m" in out
    assert main(["trim", "navion", "--json"]) == 0
    default = json.loads(capsys.readouterr().out)
    given = fd.trim(navion, fd.Condition(speed=176 * FT, altitude=0.0))
    assert default["controls"]["de"] == given.controls[1]
    assert fd.trim(navion).controls[1] == given.controls[1]
    tp = fd.trim(b747)
    assert tp.condition.altitude == pytest.approx(40000 * FT) and tp.vt == pytest.approx(
        774 * FT)
    # --altitude alone keeps the file's speed
    assert main(["trim", "navion", "--altitude", "3000ft", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["condition"]["speed"] == pytest.approx(176 * FT)
    assert out["condition"]["altitude"] == pytest.approx(3000 * FT)


def test_condition_errors_name_the_key(tmp_path, capsys):
    text = NAVION.read_text().replace("speed = 176.0               # ft/s",
                                      "sped = 176.0")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "aircraft.condition.sped" in err and "did you mean 'speed'" in err
    plain = tmp_path / "plain.toml"
    plain.write_text(NAVION.read_text().split("[aircraft.condition]")[0]
                     + "[mass]" + NAVION.read_text().split("\n[mass]", 1)[1])
    assert main(["trim", str(plain)]) == 2
    assert "has no [aircraft.condition]" in capsys.readouterr().err


# -- textbook side force and thrust data -----------------------------------------------
def _navion_with(tmp_path, old, new, name="variant.toml"):
    text = NAVION.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return fd.load_aircraft(path)


def test_stability_axis_side_force_is_converted_at_load(tmp_path, navion):
    """Teper's stability-axis CY_beta = -0.564 with side_force_axes = "stability" is the
    bundled wind-axis -0.514 (= -0.564 + CD1, CD1 = 0.05 at the reference condition), so Y_v is
    Nelson's qbar S CY_beta/(m U0) up to the drag change between reference and trim."""
    textbook = _navion_with(tmp_path, 'CY_beta = -0.514', 'CY_beta = -0.564\n'
                            'side_force_axes = "stability"')
    assert textbook.aero.get("CY_beta") == pytest.approx(navion.aero.get("CY_beta"), abs=1e-15)
    tp = fd.trim(textbook)
    d = fd.dimensional_derivatives(tp, route="analytic")
    qbar, s, m, u0 = tp.details["qbar"], textbook.geometry.s, textbook.mass.mass, tp.vt
    cd1 = d.metadata["CD1"]                      # at the trim alpha (0.05 at reference_alpha)
    assert cd1 == pytest.approx(0.05, abs=2e-3)
    assert d["Y_v"] == pytest.approx(qbar * s * (-0.564 + 0.05 - cd1) / (m * u0), rel=1e-12)


@pytest.mark.parametrize("ctx_u, exponent", [(-0.15, -1.0), (-0.10, 0.0), (0.0, 2.0)])
def test_thrust_derivative_ctx_u_sets_the_speed_law(tmp_path, ctx_u, exponent):
    """CTx ~ Vt^(n - 2): Roskam's CTx_u = (n - 2) CTx_1; constant power is CTx_u = -3 CTx_1."""
    ac = _navion_with(tmp_path, "h_eng = 0.0              # slug ft^2/s",
                      f"h_eng = 0.0\nCTx_u = {ctx_u}\nCD_1 = 0.05")
    assert ac.propulsion.speed_exponent == pytest.approx(exponent, abs=1e-15)
    assert ac.propulsion.reference_speed == pytest.approx(176 * FT)    # [aircraft.condition]
    # the thrust coefficient's logarithmic slope at the reference speed is CTx_u/CTx_1
    plant = Plant(ac)
    rho, v1, h = 1.225, 176 * FT, 1e-30
    ctx = lambda v: eom.thrust(plant.P, rho, v, 1.0) / (0.5 * rho * v * v)  # noqa: E731
    slope = (ctx(v1 + 1j * h * v1) / ctx(v1)).imag / h
    assert slope == pytest.approx(ctx_u / 0.05, rel=1e-12)


def test_thrust_derivative_needs_a_trim_coefficient(tmp_path, capsys):
    text = NAVION.read_text().replace("h_eng = 0.0              # slug ft^2/s",
                                      "h_eng = 0.0\nCTx_u = -0.15")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    assert "propulsion.CTx_u" in (err := capsys.readouterr().err) and "'CTx_1'" in err
    for extra, message in (("CTx_1 = 0.05\nCD_1 = 0.05", "exactly one of 'CTx_1'"),
                           ("CTx_1 = 0.05\nspeed_exponent = -1.0", "not both")):
        path.write_text(text.replace("CTx_u = -0.15", f"CTx_u = -0.15\n{extra}"))
        assert main(["validate", str(path)]) == 2
        assert message in capsys.readouterr().err


def test_ctx_1_and_cd_1_give_the_same_speed_law(tmp_path):
    """In level flight the trim thrust coefficient CTx_1 is the trim drag coefficient CD_1:
    either key gives n = 2 + CTx_u / CTx_1."""
    laws = [_navion_with(tmp_path, "h_eng = 0.0              # slug ft^2/s",
                         f"h_eng = 0.0\nCTx_u = -0.15\n{key} = 0.05").propulsion
            for key in ("CTx_1", "CD_1")]
    assert laws[0] == laws[1] and laws[0].speed_exponent == pytest.approx(-1.0, abs=1e-15)


# -- Vtdot -------------------------------------------------------------------------------
def test_vtdot_channel_is_the_rate_of_vt(navion):
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    res = fd.simulate(navion, tp, [fd.parse_signal("step:dT:amp=0.3,start=0.5")], 4.0,
                      integrator=fd.RK4(dt=0.005))
    vt, vtdot, t = res["Vt"], res["Vtdot"], res.time
    central = (vt[2:] - vt[:-2]) / (t[2:] - t[:-2])
    inside = slice(110, None)                         # away from the step at 0.5 s
    assert res.unit("Vtdot") == "m/s^2" and abs(vtdot[50]) < 1e-9
    np.testing.assert_allclose(vtdot[1:-1][inside], central[inside], atol=2e-4)
    assert np.max(vtdot) > 0.4                          # the throttle step accelerates


# -- linearization about any trim --------------------------------------------------------
def test_jacobian_at_a_straight_trim_is_the_body_axis_descriptor(navion):
    tp = fd.trim(navion, fd.Condition(speed=176 * FT, gamma=math.radians(3)))
    jac = fd.linearize(tp, form="jacobian")
    ref = fd.linearize(fd.dimensional_derivatives(tp), axes="body",
                       kinematics="exact").explicit()
    # descriptor states x u y v z w phi p theta q psi r; z = -h
    order = {"x": "x_e", "y": "y_e", "z": "h"}
    sign = np.array([-1.0 if s == "z" else 1.0 for s in ref.states])
    idx = [jac.states.index(order.get(s, s)) for s in ref.states]
    a_jac = sign[:, None] * jac.A[np.ix_(idx, idx)] * sign
    keep = [i for i, s in enumerate(ref.states) if s != "z"]       # no density gradient there
    np.testing.assert_allclose(a_jac[:, keep], ref.A[:, keep], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sign[:, None] * jac.B[idx], ref.B, rtol=1e-9, atol=1e-12)
    c_jac = jac.C[:, idx] * sign
    np.testing.assert_allclose(c_jac[:, keep], ref.C[:, keep], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(jac.D, ref.D, rtol=1e-9, atol=1e-12)


def _step_response(model, amplitude, t):
    """x(t) of xdot = A x + B u for a step of ``amplitude`` on de (exact, matrix exponential)."""
    n = len(model.states)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = model.A
    aug[:n, n] = model.B[:, model.inputs.index("de")] * amplitude
    return expm(aug * t)[:n, n]


@pytest.mark.parametrize("gamma_deg, atmosphere", [(0.0, "isa"), (2.0, "frozen")])
def test_jacobian_about_a_turn_predicts_the_nonlinear_response(navion, gamma_deg, atmosphere):
    """The error of the linear prediction falls as the square of the input: the Jacobian is
    exact.  A climb is an equilibrium only in a uniform atmosphere, so the climbing turn is
    flown in the frozen one, against the Jacobian without its density-gradient (h) column."""
    tp = fd.trim(navion, fd.Condition(speed=176 * FT, bank=math.radians(30),
                                      gamma=math.radians(gamma_deg)))
    jac = fd.linearize(tp, form="jacobian")
    if atmosphere == "frozen":
        a = jac.A.copy()
        a[:, jac.states.index("h")] = 0.0
        jac = dataclasses.replace(jac, A=a)

    def run(amp):
        r = fd.simulate(navion, tp, [fd.parse_signal(f"step:de:amp={amp}deg,start=0")], 2.0,
                        integrator=fd.RK4(dt=0.002), atmosphere=atmosphere)
        return np.array([r[s][-1] for s in jac.states[:8]])

    unforced = run(0.0)
    assert np.max(np.abs(unforced - tp.state[:8])) < 1e-9          # a true equilibrium
    errors = []
    for amp in (0.2, 0.1):
        linear = _step_response(jac, math.radians(amp), 2.0)[:8]
        assert np.max(np.abs(linear)) > 1e-3
        errors.append(np.max(np.abs(run(amp) - unforced - linear)))
    assert errors[1] < 0.01 * np.max(np.abs(linear))
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)


def test_descriptor_forms_in_a_turn_are_refused_with_the_reason(navion, capsys):
    tp = fd.trim(navion, fd.Condition(speed=176 * FT, bank=math.radians(20)))
    with pytest.raises(InputError, match="straight flight.*jacobian"):
        fd.linearize(tp)
    assert main(["linearize", "navion", "--speed", "176ft/s", "--bank", "20deg"]) == 2
    assert "--form jacobian" in capsys.readouterr().err
    assert main(["linearize", "navion", "--bank", "20deg", "--form", "jacobian"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["form"] == "jacobian" and out["aircraft"] == "Navion"
    assert [s["name"] for s in out["states"]][:3] == ["u", "v", "w"]
    assert out["reference"]["trim"] == "turn"
    a = np.array(out["matrices"]["A"]["values"])
    expected = fd.linearize(tp, form="jacobian").A      # the command may run interpreted:
    np.testing.assert_allclose(a, expected, rtol=1e-12,  # the same to rounding
                               atol=1e-14 * np.max(np.abs(expected)))


# -- CSV inputs: increment or absolute, extra columns, replay ------------------------------
def _write_csv(path, header, rows):
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_csv_absolute_and_increment_modes_fly_the_same_controls(navion, tmp_path):
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    t = np.linspace(0.0, 4.0, 81)
    de = np.radians(1.5) * np.sin(2.0 * t)
    inc = _write_csv(tmp_path / "inc.csv", ["time", "de", "comment_col"],
                     [(a, b, 7.0) for a, b in zip(t, de)])
    ab = _write_csv(tmp_path / "abs.csv", ["time", "de [deg]"],
                    [(a, math.degrees(b + tp.controls[1])) for a, b in zip(t, de)])
    increment = fd.parse_signal(f"csv:file={inc}")
    absolute = fd.parse_signal(f"csv:file={ab},mode=absolute")
    assert increment.mode == "increment" and increment.ignored == ("comment_col",)
    r1 = fd.simulate(navion, tp, [increment], 4.0)
    r2 = fd.simulate(navion, tp, [absolute], 4.0)
    np.testing.assert_allclose(r2["de"], r1["de"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r2["q"], r1["q"], rtol=0, atol=1e-12)
    assert "mode=increment" in r1.metadata["inputs"][0]
    with pytest.raises(InputError, match="no column 'da'"):
        fd.parse_signal(f"csv:file={inc},channels=da")
    with pytest.raises(InputError, match="mode must be"):
        fd.parse_signal(f"csv:file={inc},mode=relative")


def test_a_simulate_output_replays_as_its_own_input(navion, tmp_path, capsys):
    sweep = "sweep:de:amp=1deg,start=0,duration=6,f0=0.1,f1=1"
    assert main(["simulate", "navion", "--input", sweep, "--duration", "6", "--dt", "0.005",
                 "-o", str(tmp_path / "a")]) == 0
    first = tmp_path / "a" / "navion.csv"
    assert main(["simulate", "navion", "--input", f"csv:file={first}", "--duration", "6",
                 "--dt", "0.005", "-o", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    from flightdyn.io.timehistory import read_time_history
    a, b = read_time_history(first), read_time_history(tmp_path / "b" / "navion.csv")
    assert "mode=absolute" in b.metadata["inputs"][0]       # a time history flies its controls
    np.testing.assert_allclose(b["de"], a["de"], atol=1e-12)
    # the controls between the saved samples are interpolated: a smooth input replays closely
    assert np.max(np.abs(b["theta"] - a["theta"])) < 1e-6


# -- sensor noise in simulate ------------------------------------------------------------
def test_sensor_noise_is_seeded_and_has_the_stated_sigma(navion):
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    clean = fd.simulate(navion, tp, [], 40.0)
    noise = fd.SensorNoise({"q": math.radians(0.2), "a_z": 0.05}, seed=7)
    noisy = fd.simulate(navion, tp, [], 40.0, noise=noise)
    again = fd.simulate(navion, tp, [], 40.0, noise=noise)
    np.testing.assert_array_equal(noisy.data, again.data)
    for ch, sigma in noise.sigma.items():
        e = noisy[ch] - clean[ch]
        # 4001 draws: the sample sigma is within 6 % (about 4 standard errors)
        assert np.std(e) == pytest.approx(sigma, rel=0.06) and abs(np.mean(e)) < 4 * sigma / 63
    np.testing.assert_array_equal(noisy["r"], clean["r"])
    assert noisy.metadata["noise"]["seed"] == 7
    other = fd.simulate(navion, tp, [], 40.0, noise=fd.SensorNoise({"q": math.radians(0.2)}, 8))
    assert np.corrcoef(other["q"] - clean["q"], noisy["q"] - clean["q"])[0, 1] < 0.1


def test_the_cli_noise_flags_add_the_api_noise(navion, tmp_path, capsys):
    """`simulate --noise q=0.2deg/s,a_z=0.05 --seed 7` is fd.SensorNoise of those sigmas and
    seed (the command may run interpreted: the same to rounding), and its sidecar says so."""
    from flightdyn.io.timehistory import read_time_history
    assert main(["simulate", "navion", "--speed", "176ft/s", "--duration", "5", "--noise",
                 "q=0.2deg/s,a_z=0.05", "--seed", "7", "-o", str(tmp_path)]) == 0
    got = read_time_history(tmp_path / "navion.csv")
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    sigma = {"q": math.radians(0.2), "a_z": 0.05}
    api = fd.simulate(navion, tp, [], 5.0, noise=fd.SensorNoise(sigma, seed=7))
    clean = fd.simulate(navion, tp, [], 5.0)
    for ch in ("q", "a_z", "r"):
        np.testing.assert_allclose(got[ch], api[ch], rtol=1e-9, atol=1e-12, err_msg=ch)
    assert np.std(got["q"] - clean["q"]) > 0.5 * sigma["q"]        # the noise is there
    meta = json.loads((tmp_path / "navion.json").read_text())["metadata"]["noise"]
    assert meta["seed"] == 7 and meta["sigma"] == pytest.approx(sigma, rel=1e-15)


# -- plots -------------------------------------------------------------------------------
def test_the_default_figure_shows_n_z_degrees_and_the_nose_boom_apart(navion):
    """The default panels: n_z (not a raw a_z near -9.8), angles in degrees, no "1" for a
    unit-less channel, alpha at the nose boom dashed and labelled beside alpha; feet and
    knots when asked."""
    import matplotlib.pyplot as plt
    from flightdyn.io.plots import time_history_figure
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    sig = fd.parse_signal("doublet:de:amp=2deg,start=0.2,width=0.3")
    res = fd.simulate(navion, tp, [sig], 1.0)
    fig = time_history_figure(res, inputs=[sig])
    axes = {ax.get_ylabel(): ax for ax in fig.axes}
    assert "n_z [g]" in axes and "a_z" not in " ".join(axes)
    assert "alpha, alpha_nb, beta [deg]" in axes and "dT" in axes
    assert not any("[1" in label or ", 1]" in label for label in axes)
    lines = {ln.get_label(): ln for ln in axes["alpha, alpha_nb, beta [deg]"].get_lines()}
    assert lines["alpha at the nose boom"].get_linestyle() == "--"
    assert lines["alpha"].get_linestyle() == "-"
    np.testing.assert_allclose(lines["alpha"].get_ydata(), np.degrees(res["alpha"]))
    nz = axes["n_z [g]"].get_lines()[0].get_ydata()
    np.testing.assert_array_equal(nz, res["n_z"])
    assert nz[0] == pytest.approx(1.0, abs=1e-3)                  # 1 g at the trim
    assert "doublet de 2 deg at 0.2 s" in fig._suptitle.get_text()
    plt.close(fig)
    fig = time_history_figure(res, (("h",), ("Vt",)), units=("ft", "kt"))
    (h,), (vt,) = (ax.get_lines() for ax in fig.axes)
    assert [ax.get_ylabel() for ax in fig.axes] == ["h [ft]", "Vt [kt]"]
    np.testing.assert_allclose(vt.get_ydata(), res["Vt"] * 3600 / 1852)
    np.testing.assert_allclose(h.get_ydata(), res["h"] / FT)
    plt.close(fig)


def test_plot_title_units_and_panels(navion):
    from flightdyn.io.plots import display, parse_panels, title_of
    tp = fd.trim(navion, fd.Condition(speed=176 * FT, bank=math.radians(20)))
    sig = fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")
    res = fd.simulate(navion, tp, [sig], 2.0)
    title = title_of(res, [sig])
    assert "Navion: turn trim, Vt 53.64 m/s (104.3 kt), h 0 m, bank 20 deg" in title
    assert "inputs: doublet de 2 deg at 1 s" in title
    assert "turn trim, Vt 176 ft/s (104.3 kt), h 0 ft, bank 20 deg" in title_of(
        res, [sig], ("ft", "ft/s"))
    assert display(("ft", "kt", "rad"))["m"] == ("ft", pytest.approx(1 / FT))
    assert display(("kt",))["m/s"][1] == pytest.approx(3600 / 1852)
    assert display()["rad/s"] == ("deg/s", pytest.approx(180 / math.pi))
    assert parse_panels("q,alpha+alpha_nb", res.names) == (("q",), ("alpha", "alpha_nb"))
    with pytest.raises(InputError, match="no channel 'alfa'.*did you mean 'alpha'"):
        parse_panels("alfa", res.names)
