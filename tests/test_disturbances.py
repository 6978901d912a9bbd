"""The air in the equations: uniform-wind equivalence and ground track, temperature offset,
steady-wind trim, gusts, and the disturbance file's errors (docs/disturbances.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.atmosphere import GAMMA_AIR, R_AIR, isa, isa_offset
from flightdyn.cli import main
from flightdyn.disturbances import Disturbances, Gust, Shear, Wind, load_disturbances
from flightdyn.errors import InputError
from flightdyn.units import KT

NAVION = "src/flightdyn/data/navion.toml"
AIR_RELATIVE = ("Vt", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "a_x", "a_y",
                "a_z", "n_z", "alpha_nb", "beta_nb", "alphadot", "betadot", "mach", "h")


@pytest.fixture(scope="module")
def navion():
    return fd.load_aircraft(NAVION)


def test_uniform_wind_equals_still_air_and_drifts_the_track(navion):
    """A trim in a uniform 25 kt wind from 300 deg flies, relative to the air, exactly the
    still-air trajectory (an identity of the equations: docs/equations.md, "Flight in
    wind"), to 1e-9 (dynamic pressure: 1e-9 relative); over the ground it drifts by the
    wind times time, to 1e-9 of the distance flown (rounding accumulates in the position)."""
    cond = fd.Condition(speed=53.6448, altitude=500.0, heading=math.radians(40.0))
    wind = Wind(25.0 * KT, math.radians(300.0), 0.0)
    air = Disturbances(wind=wind)
    inputs = [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1"),
              fd.parse_signal("pulse:da:amp=3deg,start=3,width=1")]
    still = fd.simulate(navion, fd.trim(navion, cond), inputs, 8.0)
    tp = fd.trim(navion, cond, disturbances=air)
    windy = fd.simulate(navion, tp, inputs, 8.0)
    for name in AIR_RELATIVE:
        assert np.max(np.abs(windy[name] - still[name])) < 1e-9, name
    assert np.max(np.abs(windy["qbar"] / still["qbar"] - 1.0)) < 1e-9
    w_n, w_e, _ = wind.earth_vector()
    t = still.time
    path = np.max(np.hypot(windy["x_e"], windy["y_e"]))            # 1e-9 of the distance
    assert np.max(np.abs(windy["x_e"] - (still["x_e"] + w_n * t))) < 1e-9 * path
    assert np.max(np.abs(windy["y_e"] - (still["y_e"] + w_e * t))) < 1e-9 * path
    # the wind channels: the same Earth wind throughout, and ground speed over the ground
    assert np.allclose(windy["wind_n"], w_n, atol=1e-12)
    assert np.allclose(windy["wind_e"], w_e, atol=1e-12)
    gs = np.hypot(np.gradient(windy["x_e"], t), np.gradient(windy["y_e"], t))
    assert np.max(np.abs(gs[1:-1] - windy["ground_speed"][1:-1])) < 1e-3
    # inertial = air-relative + wind, in body axes
    assert np.allclose(windy["u"] - windy["u_g"], still["u"], atol=1e-9)


def test_steady_wind_trim_is_air_relative(navion):
    """In a 20 kt crosswind the trim is the still-air trim relative to the air; its
    inertial velocity is that plus the wind, and the track is crabbed off the heading."""
    cond = fd.Condition(speed=50.0, altitude=300.0)
    still = fd.trim(navion, cond)
    tp = fd.trim(navion, cond, disturbances=Disturbances(wind=Wind(20 * KT, math.radians(270.0))))
    for key in ("alpha", "beta", "theta", "phi"):
        assert abs(tp.details[key] - still.details[key]) < 1e-12
    assert np.allclose(tp.controls, still.controls, atol=1e-12)
    assert tp.state[1] == pytest.approx(still.state[1] + 20 * KT, abs=1e-9)  # blows to east
    assert np.allclose(tp.air_relative().state, still.state, atol=1e-12)
    run = fd.simulate(navion, tp, [], 1.0)
    assert run["track"][0] == pytest.approx(math.atan2(20 * KT, 50.0 * math.cos(
        still.details["gamma"])), abs=1e-6)
    assert run["gamma_air"][0] == pytest.approx(0.0, abs=1e-12)


def test_temperature_offset_follows_the_isa_formulas(navion):
    """ISA + dT at pressure altitude h: p unchanged, T + dT, rho = p/(R T), a = sqrt(gamma R
    T), in the troposphere, the isothermal layer and the layers above 20 km; the trim's Mach and dynamic pressure follow exactly, and a trim (and its modes) at
    the same true airspeed equals the standard-day trim at the altitude of equal density
    (the Navion's data depend on density only)."""
    dt = 20.0
    for h in (0.0, 1500.0, 9000.0, 15000.0, 25000.0, 40000.0, 60000.0):
        temp, press, _, _ = isa(h)
        t2, p2, rho2, a2 = isa_offset(h, dt)
        assert t2 == temp + dt and p2 == press
        assert rho2 == pytest.approx(press / (R_AIR * (temp + dt)), rel=1e-13)
        assert a2 == pytest.approx(math.sqrt(GAMMA_AIR * R_AIR * (temp + dt)), rel=1e-14)
    h, v = 1000.0, 55.0
    hot = fd.trim(navion, fd.Condition(speed=v, altitude=h),
                  disturbances=Disturbances(temperature_offset=dt))
    t2, p2, rho2, a2 = isa_offset(h, dt)
    assert hot.details["mach"] == pytest.approx(v / a2, rel=1e-13)
    assert hot.details["qbar"] == pytest.approx(0.5 * rho2 * v * v, rel=1e-13)
    from scipy.optimize import brentq
    h_eq = brentq(lambda z: isa(z)[2] - rho2, -500.0, 20000.0, xtol=1e-10)
    standard = fd.trim(navion, fd.Condition(speed=v, altitude=h_eq))
    cold = fd.trim(navion, fd.Condition(speed=v, altitude=h))
    assert hot.details["alpha"] > cold.details["alpha"] + 1e-4      # thinner air, more alpha
    assert hot.details["alpha"] == pytest.approx(standard.details["alpha"], abs=1e-9)
    assert hot.controls == pytest.approx(standard.controls, abs=1e-9)
    lam_hot = np.sort_complex(fd.linearize(hot).eigenvalues())
    lam_std = np.sort_complex(fd.linearize(standard).eigenvalues())
    assert np.allclose(lam_hot, lam_std, atol=1e-7)


def test_wind_shear_profiles():
    """Power, log (MIL-F-8785C) and table shear at the kernel level, with their gradients
    checked by complex step."""
    from flightdyn.disturbances import air_block
    from flightdyn.disturbances.kernels import wind_speed_at
    cases = {
        "power": (Shear("power", reference_height=10.0, exponent=0.2),
                  lambda h: 8.0 * (h / 10.0) ** 0.2),
        "log": (Shear("log", reference_height=6.096, ground_roughness=0.6096),
                lambda h: 8.0 * math.log(h / 0.6096) / math.log(6.096 / 0.6096)),
        "table": (Shear("table", heights=(0.0, 100.0, 300.0), speeds=(2.0, 8.0, 12.0)),
                  lambda h: float(np.interp(h, (0.0, 100.0, 300.0), (2.0, 8.0, 12.0)))),
    }
    for name, (shear, exact) in cases.items():
        air = Disturbances(wind=Wind(8.0 if name != "table" else 1.0), shear=shear)
        P = air_block(air, speed=50.0, altitude=0.0, span=10.0, dt=None)
        for h in (3.0, 37.0, 150.0, 250.0):
            w, dw = wind_speed_at(P, 0, h)
            assert w == pytest.approx(exact(h), rel=1e-13), (name, h)
            wc, _ = wind_speed_at(P, 0, complex(h, 1e-30))
            assert dw == pytest.approx(wc.imag / 1e-30, rel=1e-12), (name, h)


def test_wind_component_table(navion):
    """The [shear] table of north, east, down components (a wind that turns and changes
    sign with height): linear between heights, constant beyond, gradients by complex
    step; on the flat Earth it flies as the speed table along [wind] 'from' where the two
    describe the same wind."""
    from flightdyn.disturbances import air_block
    from flightdyn.disturbances.kernels import wind_components_at
    heights, north, east, down = (0.0, 100.0, 300.0), (1.0, -2.0, 0.5), (-3.0, 4.0, 6.0), \
        (0.0, 0.2, -0.4)
    air = Disturbances(shear=Shear("table", heights=heights, north=north, east=east,
                                   down=down, ground_elevation=10.0))
    P = air_block(air, speed=50.0, altitude=0.0, span=10.0, dt=None)
    for h in (-5.0, 13.0, 150.0, 250.0, 400.0):
        got = wind_components_at(P, 0, h)
        hg = min(max(h - 10.0, 0.0), 300.0)
        want = [float(np.interp(hg, heights, col)) for col in (north, east, down)]
        assert np.allclose(got[:3], want, rtol=1e-14, atol=1e-14), h
        dc = wind_components_at(P, 0, complex(h, 1e-30))
        assert np.allclose(got[3:], [c.imag / 1e-30 for c in dc[:3]], rtol=1e-12), h
    tp = fd.trim(navion, fd.Condition(speed=50.0, altitude=300.0, gamma=math.radians(-3)))
    speeds = Disturbances(wind=Wind(1.0, math.radians(270.0)),
                          shear=Shear("table", heights=(0.0, 400.0), speeds=(2.0, 10.0)))
    comps = Disturbances(shear=Shear("table", heights=(0.0, 400.0), east=(2.0, 10.0)))
    a = fd.simulate(navion, tp, [], 5.0, disturbances=speeds)
    b = fd.simulate(navion, tp, [], 5.0, disturbances=comps)
    assert np.abs(a["wind_e"] - a["wind_e"][0]).max() > 0.1          # it flew the shear
    assert np.allclose(a.data, b.data, rtol=1e-12, atol=1e-12)


def test_one_minus_cosine_gust_shape(navion):
    """The 1 - cos gust: zero before, A/2 at x = d/2, A at x = d, zero after 2 d, with
    x = V0 (t - start); the body-axis w_g channel carries it."""
    tp = fd.trim(navion, fd.Condition(speed=50.0, altitude=300.0))
    gust = Gust("w", 4.0, 25.0, 1.0)
    run = fd.simulate(navion, tp, [], 3.0, disturbances=Disturbances(gusts=(gust,)))
    t, wg = run.time, run["w_g"]
    x = 50.0 * (t - 1.0)
    expect = np.where((x > 0) & (x < 50.0), 2.0 * (1 - np.cos(np.pi * x / 25.0)), 0.0)
    assert np.max(np.abs(wg - expect)) < 1e-12
    assert wg[np.argmin(np.abs(x - 25.0))] == pytest.approx(4.0)


BAD = {
    "negative intensity": ("[turbulence]\nsigma_u = -1.0\nsigma_v = 1.0\nsigma_w = 1.0\n",
                           2, "turbulence.sigma_u", ">= 0"),
    "negative scale": ("[turbulence]\nintensity = 'light'\nscale = \"-30m\"\n", 3,
                       "turbulence.scale", "> 0"),
    "unknown model": ("[turbulence]\nmodel = 'karman'\n", 2, "turbulence.model",
                      "one of"),
    "unknown axis": ("[[gust]]\naxis = 'x'\namplitude = 1.0\nlength = 10.0\n", 2,
                     "gust[1].axis", "one of"),
    "gust ends before it starts": (
        "[[gust]]\naxis = 'w'\namplitude = 1.0\nlength = 10.0\n\n[[gust]]\naxis = 'u'\n"
        "amplitude = 2.0\nlength = 5.0\nshape = 'ramp'\nstart = \"3s\"\nend = \"2s\"\n", 12,
        "gust[2].end", "before it starts"),
    "shear height below roughness": (
        "[wind]\nspeed = \"10kt\"\n\n[shear]\nmodel = 'log'\nreference_height = \"0.1ft\"\n"
        "ground_roughness = \"0.15ft\"\n", 6, "shear.reference_height", "ground roughness"),
    "unknown key": ("[wind]\nspeed = 5.0\ndirection = 90.0\n", 3, "wind.direction",
                    "unknown key"),
    "unknown table": ("[winds]\nspeed = 5.0\n", 1, "winds", "unknown table"),
    "negative table speed": ("[shear]\nmodel = 'table'\nheights = [0, 100]\n"
                             "speeds = [-1, 2]\n", 4, "shear.speeds", "'north', 'east'"),
    "speeds and components": ("[shear]\nmodel = 'table'\nheights = [0, 100]\n"
                              "speeds = [1, 2]\neast = [-1, 2]\n", 5, "shear.east",
                              "not both"),
    "component table with wind": ("[wind]\nfrom = \"90deg\"\n[shear]\nmodel = 'table'\n"
                                  "heights = [0, 100]\neast = [-1, 2]\n", 2, "wind.from",
                                  "components"),
    "component column length": ("[shear]\nmodel = 'table'\nheights = [0, 100]\n"
                                "north = [1, 2, 3]\n", 3, "shear.heights", "'north'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_disturbance_files_name_file_line_and_key(tmp_path, case, capsys):
    text, line, key, words = BAD[case]
    path = tmp_path / "air.toml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_disturbances(path)
    message = str(err.value)
    assert f"{path}:{line}" in message and f"key '{key}'" in message and words in message
    rc = main(["trim", "navion", "--speed", "50", "--disturbances", str(path)])
    assert rc == 2
    assert message in capsys.readouterr().err


def test_example_file_loads_every_table():
    air = load_disturbances("examples/disturbances/issue_example.toml")
    assert air.temperature_offset == 15.0
    assert air.wind.speed == pytest.approx(20 * KT)
    assert air.wind.earth_vector()[1] == pytest.approx(20 * KT)     # from the west: to east
    assert air.shear.model == "log" and air.shear.ground_roughness == pytest.approx(0.04572)
    assert air.turbulence.model == "dryden" and air.turbulence.intensity == "moderate"
    assert air.gusts[0].length == 50.0 and air.gusts[0].start == 2.0
