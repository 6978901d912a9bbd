"""The stall model (flightdyn.aero.stall): Beard & McLain's blend, continuity, the CL max
location, the flat-plate limit, composition with every source and frame, the file
format, and a simulation that pulls through the stall."""

import math
from pathlib import Path

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.aero import DerivativeModel, StallModel, TableAxis, TableModel, tabulate
from flightdyn.aero.derivatives import load_derivative_model
from flightdyn.aero.stall import with_stall
from flightdyn.aircraft.model import Sensors
from flightdyn.aircraft.schema import Section
from flightdyn.bundled import bundled_aircraft
from flightdyn.dynamics.plant import Plant
from flightdyn.errors import InputError

DEG = math.pi / 180.0
NAVION_SPEED = 53.6448          # m/s, 176 ft/s


@pytest.fixture(scope="module")
def navion():
    return fd.load_aircraft(bundled_aircraft()["navion"])


def coefficients(model, alpha, beta=0.0, q=0.0, controls=(0.0, 0.0, 0.0, 0.0)):
    return model.evaluate(alpha=alpha, beta=beta, vt=50.0, p=0.0, q=q, r=0.0,
                          controls=np.asarray(controls), rho=1.225, mach=0.15, b=10.0,
                          cbar=1.5)


def beard_mclain_sigma(alpha, alpha0, m):
    """Beard & McLain (2012) eq. (4.10), transcribed independently of the library."""
    a, b = np.exp(-m * (alpha - alpha0)), np.exp(m * (alpha + alpha0))
    return (1 + a + b) / ((1 + a) * (1 + b))


def test_attached_fraction_is_beard_and_mclain_sigma(navion):
    stall = StallModel(navion.aero, 16 * DEG, sharpness=50.0)
    alpha = np.radians(np.linspace(-40.0, 40.0, 801))
    assert np.allclose(stall.attached_fraction(alpha),
                       1.0 - beard_mclain_sigma(alpha, 16 * DEG, 50.0), rtol=0, atol=1e-14)
    # and the lift and drag are the blend of eq. (4.9), with the flat plate C_N90 sin(alpha)
    for a in np.radians([-25.0, -5.0, 3.0, 14.0, 16.0, 19.0, 33.0]):
        s = beard_mclain_sigma(a, 16 * DEG, 50.0)
        inner, out = coefficients(navion.aero, a).value, coefficients(stall, a).value
        assert out[2] == pytest.approx((1 - s) * inner[2] + s * 2 * math.sin(a) * math.cos(a),
                                       abs=1e-14)
        assert out[0] == pytest.approx((1 - s) * inner[0] + s * 2 * math.sin(a) ** 2,
                                       abs=1e-14)


def test_asymmetric_stall_angles():
    stall = StallModel(DerivativeModel({"CL0": 0.2, "CL_alpha": 5.0}), 15 * DEG,
                       sharpness=80.0, alpha_stall_negative=-9 * DEG)
    f = stall.attached_fraction(np.radians([-9.0, 0.0, 15.0]))
    assert f[0] == pytest.approx(0.5, abs=1e-6) and f[2] == pytest.approx(0.5, abs=1e-6)
    assert f[1] == pytest.approx(1.0, abs=1e-5)


def test_blend_is_continuous_and_differentiable_over_all_angles(navion):
    stall = StallModel(navion.aero, 18 * DEG, sharpness=50.0)
    alpha = np.radians(np.linspace(-180.0, 180.0, 36001))        # 0.01 deg steps
    c = np.array([coefficients(stall, a).value for a in alpha])
    steps = np.abs(np.diff(c, axis=0)) / np.diff(alpha)[:, None]
    assert steps[:, [0, 2]].max() < 40.0         # |dC/dalpha| bounded: no jumps anywhere
    # the complex step through the kernel equals a centred difference (a smooth function)
    h = 1e-30
    for a in np.radians([-20.0, -17.0, 5.0, 15.0, 18.0, 21.0, 60.0]):
        d_cs = coefficients(stall, a + 1j * h).value.imag / h
        d_fd = (coefficients(stall, a + 1e-7).value - coefficients(stall, a - 1e-7).value) / 2e-7
        assert np.allclose(d_cs, d_fd, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("sharpness", [50.0, 100.0])
def test_cl_max_lies_just_below_the_stall_angle(navion, sharpness):
    """Where f' M dCL balances CL_alpha: between alpha_s - 4/M and alpha_s for a lift curve
    steep enough that CL still rises at alpha_s - 4/M; the documented estimate
    alpha_s - ln(M dCL / CL_alpha) / M is within half a degree."""
    a_s = 18 * DEG
    stall = StallModel(navion.aero, a_s, sharpness=sharpness)
    alpha = np.radians(np.linspace(0.0, 60.0, 6001))          # 0.01 deg
    cl = np.array([coefficients(stall, a).value[2] for a in alpha])
    a_max = alpha[np.argmax(cl)]
    assert a_s - 4.0 / sharpness < a_max < a_s
    cl_lin = coefficients(navion.aero, a_s).value[2]
    dcl = cl_lin - 2 * math.sin(a_s) * math.cos(a_s)
    cl_alpha = navion.aero.get("CL_alpha")
    estimate = a_s - math.log(sharpness * dcl / cl_alpha) / sharpness
    assert abs(a_max - estimate) < 0.5 * DEG
    assert cl.max() > cl[alpha > a_s + 5 * DEG].max() + 0.4             # the lift breaks
    # negative stall: a local minimum (the Navion's CL at -18 deg, -1.03, barely beats
    # the flat plate's -C_N90/2 at -45 deg, so look between the two)
    near = alpha[alpha < a_s + 10 * DEG]
    cl_neg = [coefficients(stall, a).value[2] for a in -near]
    a_min = -near[np.argmin(cl_neg)]
    assert -a_s < a_min < -a_s + 4.0 / sharpness


def test_flat_plate_limit_at_high_angles_and_passthrough_of_the_rest(navion):
    stall = StallModel(navion.aero, 16 * DEG, sharpness=50.0, flat_plate_cn=1.3, cd_min=0.02)
    for deg in (-150.0, -90.0, -60.0, -45.0, 45.0, 60.0, 90.0, 120.0, 170.0):
        a = math.radians(deg)
        c = coefficients(stall, a, beta=0.05, q=0.2, controls=(0.01, -0.02, 0.03, 0.0))
        inner = coefficients(navion.aero, a, beta=0.05, q=0.2, controls=(0.01, -0.02, 0.03, 0))
        assert c.value[2] == pytest.approx(1.3 * math.sin(a) * math.cos(a), abs=1e-8)
        assert c.value[0] == pytest.approx(0.02 + 1.3 * math.sin(a) ** 2, abs=1e-8)
        assert c.value[0] > 0.0
        # side force and moments are the inner model's, exactly
        assert np.array_equal(c.value[[1, 3, 4, 5]], inner.value[[1, 3, 4, 5]])
    # in attached flow (sharp blend, far from stall) the inner model is untouched
    sharp = StallModel(navion.aero, 16 * DEG, sharpness=400.0)
    for a in np.radians([-10.0, 0.0, 2.0, 10.0]):
        assert np.allclose(coefficients(sharp, a).value, coefficients(navion.aero, a).value,
                           rtol=0, atol=1e-14)


def test_flow_angle_rate_gradients_fade_with_the_attached_flow():
    inner = DerivativeModel({"CL0": 0.3, "CL_alpha": 5.0, "CL_alphadot": 1.5,
                             "CD_alphadot": 0.1, "Cm_alphadot": -4.0, "CY_betadot": 0.2,
                             "CL_betadot": 0.05})
    stall = StallModel(inner, 15 * DEG)
    for a in np.radians([0.0, 14.0, 16.0, 30.0]):
        f = float(stall.attached_fraction(a))
        c = coefficients(stall, a)
        assert c.d_alphadot_hat[2] == pytest.approx(1.5 * f, abs=1e-15)
        assert c.d_alphadot_hat[0] == pytest.approx(0.1 * f, abs=1e-15)
        assert c.d_alphadot_hat[4] == -4.0
        assert c.d_betadot_hat[1] == 0.2
        assert c.d_betadot_hat[2] == pytest.approx(0.05 * f, abs=1e-15)


def test_body_axis_inner_model_is_rotated_to_wind_axes_first(navion):
    grid = np.radians([-5.0, 0.0, 5.0, 10.0, 15.0, 20.0, 25.0])
    wind = tabulate(navion.aero, [TableAxis("alpha", grid)], speed=NAVION_SPEED)
    ca, sa = np.cos(grid), np.sin(grid)
    cd, cl = wind.table("CD"), wind.table("CL")
    body = TableModel(axes=wind.axes, force_axes="body",
                      tables={"Cx": -cd * ca + cl * sa, "Cz": -cd * sa - cl * ca,
                              "Cm": wind.table("Cm")})
    s_wind, s_body = StallModel(wind, 16 * DEG), StallModel(body, 16 * DEG)
    for a in grid:                                  # at the nodes the two tables agree
        assert np.allclose(coefficients(s_body, a).value, coefficients(s_wind, a).value,
                           rtol=0, atol=1e-14)


def test_kernel_and_python_evaluated_inner_models_give_the_same_dynamics(navion):
    class PythonDerivatives(DerivativeModel):
        """The derivative model on the Python path (as AVL in the loop runs)."""
        kernel_kind = -1

    slow = PythonDerivatives(values=navion.aero.values, alpha_ref=navion.aero.alpha_ref)
    fast_ac = navion.with_changes(aero=StallModel(navion.aero, 15 * DEG))
    slow_ac = navion.with_changes(aero=StallModel(slow, 15 * DEG))
    assert fast_ac.aero.kernel_kind == 3 and slow_ac.aero.kernel_kind == -1
    fast, slow_p = Plant(fast_ac), Plant(slow_ac)
    rng = np.random.default_rng(3)
    for _ in range(5):
        vt, a, b = 45.0, rng.uniform(-25, 40) * DEG, rng.uniform(-8, 8) * DEG
        x = np.array([vt * math.cos(a) * math.cos(b), vt * math.sin(b),
                      vt * math.sin(a) * math.cos(b), *rng.normal(0, 0.3, 3), 0.1, 0.2, 0.0,
                      0.0, 0.0, 500.0])
        u = np.array([*rng.normal(0, 0.1, 3), 0.5])
        assert np.allclose(fast.evaluate(x, u)[0], slow_p.evaluate(x, u)[0], rtol=1e-13,
                           atol=1e-13)


def test_constructor_checks():
    inner = DerivativeModel({"CL_alpha": 5.0})
    with pytest.raises(InputError, match="between 0 and 90"):
        StallModel(inner, 95 * DEG)
    with pytest.raises(InputError, match="sharpness"):
        StallModel(inner, 15 * DEG, sharpness=0.0)
    with pytest.raises(InputError, match="another stall"):
        StallModel(StallModel(inner, 15 * DEG), 15 * DEG)


# --- [aero.stall] in aircraft files --------------------------------------------------------

def _navion_with(tmp_path, stall_text):
    text = (bundled_aircraft()["navion"]).read_text() + "\n[aero.stall]\n" + stall_text
    path = tmp_path / "navion_stall.toml"
    path.write_text(text)
    return path


def test_stall_table_in_an_aircraft_file(tmp_path, navion):
    ac = fd.load_aircraft(_navion_with(tmp_path, 'enabled = true\nalpha_stall = "15deg"\n'
                                                 'sharpness = 40.0\ncd_min = 0.03\n'))
    assert isinstance(ac.aero, StallModel)
    assert ac.aero.alpha_stall == pytest.approx(15 * DEG)
    assert ac.aero.alpha_stall_negative == pytest.approx(-15 * DEG)
    assert (ac.aero.sharpness, ac.aero.cd_min, ac.aero.flat_plate_cn) == (40.0, 0.03, 2.0)
    assert ac.aero.inner.values == navion.aero.values
    off = fd.load_aircraft(_navion_with(tmp_path, 'enabled = false\nalpha_stall = "15deg"\n'))
    assert isinstance(off.aero, DerivativeModel)


@pytest.mark.parametrize("text, key, reason", [
    ('enabled = true\nalpha_stall = "15deg"\nsharpnes = 3.0\n', "aero.stall.sharpnes",
     "did you mean 'sharpness'"),
    ("enabled = true\n", "aero.stall.alpha_stall", "give 'alpha_stall'"),
    ('enabled = "yes"\nalpha_stall = "15deg"\n', "aero.stall.enabled", "true or false"),
    ('enabled = true\nalpha_stall = "95deg"\n', "aero.stall.alpha_stall", "between 0 and 90"),
    ('enabled = true\nalpha_stall = "15deg"\nalpha_stall_negative = "5deg"\n',
     "aero.stall.alpha_stall_negative", "between -90 and 0"),
])
def test_stall_table_errors_name_the_key(tmp_path, text, key, reason):
    with pytest.raises(InputError) as err:
        fd.load_aircraft(_navion_with(tmp_path, text))
    assert key in str(err.value) and reason in str(err.value)
    assert "navion_stall.toml:" in str(err.value)


def test_the_default_is_set_per_model_type():
    """A model type registered with ``with_stall(..., enabled=True)`` (AVL) stalls unless
    its file turns it off."""
    loader = with_stall(load_derivative_model, enabled=True, alpha_stall=14 * DEG)
    data = {"model": "derivatives", "CL0": 0.3, "CL_alpha": 5.0}

    def section(d):
        return Section(d, "aero", file="plane.toml", lines={})

    model = loader(section(dict(data)), {"path": Path("plane.toml")})
    assert isinstance(model, StallModel) and model.alpha_stall == 14 * DEG
    assert model.inner.get("CL_alpha") == 5.0
    off = loader(section({**data, "stall": {"enabled": False}}), {"path": Path("plane.toml")})
    assert isinstance(off, DerivativeModel)
    plain = with_stall(load_derivative_model)(section(dict(data)), {})
    assert isinstance(plain, DerivativeModel)


# --- a simulation through the stall ------------------------------------------------------------

def test_pulling_into_stall_breaks_the_lift(navion):
    """A slow elevator ramp on the bundled table Navion (stall at 18 deg, M = 50/rad): the
    lift coefficient recovered from the simulated specific force peaks just below the
    stall angle and drops while alpha keeps rising; it is the blended model all along;
    without the stall model the lift keeps rising."""
    ac = fd.load_aircraft(bundled_aircraft()["navion_tables"]).with_changes(sensors=Sensors())
    stall = ac.aero
    tp = fd.trim(ac, fd.Condition(speed=NAVION_SPEED))
    ramp = [fd.TimeSeries("de", times=(1.0, 5.0, 100.0), values=(0.0, -20 * DEG, -20 * DEG))]
    m, s = ac.mass.mass, ac.geometry.s

    def lift_coefficient(res):
        thrust = ac.propulsion.max_thrust * res["dT"]
        qs = res["qbar"] * s
        cx, cz = (res["a_x"] - thrust / m) * m / qs, res["a_z"] * m / qs
        return cx * np.sin(res["alpha"]) - cz * np.cos(res["alpha"])

    res = fd.simulate(ac, tp, ramp, 6.0)
    alpha, cl = res["alpha"], lift_coefficient(res)
    i = int(np.argmax(cl))
    assert stall.alpha_stall - 4.0 / stall.sharpness < alpha[i] < stall.alpha_stall
    later = alpha > stall.alpha_stall + 4 * DEG
    assert later.any() and np.all(cl[later] < cl[i] - 0.4)
    # the simulated lift is eq. (4.9) on the Navion's linear lift curve (CL_q = CL_alphadot = 0)
    sig = beard_mclain_sigma(alpha, stall.alpha_stall, stall.sharpness)
    d = navion.aero                     # the table holds these, sampled (test_tables.py)
    assert d.get("CL_q") == d.get("CL_alphadot") == 0.0
    cl_attached = (d.get("CL0") + d.get("CL_alpha") * (alpha - d.alpha_ref)
                   + d.get("CL_de") * res["de"])
    expected = (1 - sig) * cl_attached + sig * 2 * np.sin(alpha) * np.cos(alpha)
    assert np.allclose(cl, expected, rtol=0, atol=1e-9)
    # the same pull without the stall model: the lift never breaks
    plain = fd.simulate(ac.with_changes(aero=stall.inner), tp, ramp, 6.0)
    cl_plain = lift_coefficient(plain)
    assert np.argmax(cl_plain) == np.argmax(plain["alpha"])
    assert cl_plain.max() > cl.max() + 0.3
