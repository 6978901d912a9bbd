"""Scheduled-derivative tables (flightdyn.aero.tables): interpolation exactness, the smooth
option, the out-of-range policy in simulations, the file format and its errors, and the
bundled table Navion against the derivative Navion it was sampled from."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flightdyn as fd
from flightdyn.aero import TableAxis, TableModel, tabulate
from flightdyn.aero.tables import isa_density_altitude, table_csv
from flightdyn.atmosphere import isa
from flightdyn.bundled import bundled_aircraft
from flightdyn.dynamics.plant import Plant
from flightdyn.errors import InputError, SimulationError

NAVION_SPEED = 53.6448          # m/s, 176 ft/s (Nelson's Navion condition)
DEG = math.pi / 180.0


def coefficients(model, alpha, beta=0.0, mach=0.1, altitude=0.0, p=0.0, q=0.0, r=0.0,
                 controls=(0.0, 0.0, 0.0, 0.0), vt=50.0):
    rho = isa(altitude)[2]
    c = model.evaluate(alpha=alpha, beta=beta, vt=vt, p=p, q=q, r=r,
                       controls=np.asarray(controls), rho=rho, mach=mach, b=2.0, cbar=1.0)
    return c


def one_axis(points, values, interpolation="linear", policy="clamp", key="CL"):
    return TableModel(axes=(TableAxis("alpha", points, interpolation, policy),),
                      tables={key: values})


@pytest.fixture(scope="module")
def navion():
    return fd.load_aircraft(bundled_aircraft()["navion"])


@pytest.fixture(scope="module")
def navion_tables():
    return fd.load_aircraft(bundled_aircraft()["navion_tables"])


# --- interpolation -------------------------------------------------------------------------

def test_density_altitude_inverts_the_isa():
    for h in (-500.0, 0.0, 3000.0, 10999.0, 11000.0, 11001.0, 15000.0, 20000.0):
        assert isa_density_altitude(isa(h)[2]) == pytest.approx(h, abs=1e-6)


@pytest.mark.parametrize("interpolation", ["linear", "smooth"])
def test_four_axis_table_is_exact_on_multilinear_data(interpolation):
    """Multilinear data (any product of affine functions of each variable) is reproduced
    exactly by multilinear interpolation, and by the tensor-product Hermite, off the grid
    and on unevenly spaced breakpoints, base and derivative tables alike."""
    rng = np.random.default_rng(4)
    grid = {"alpha": np.radians([-8.0, -3.0, 0.0, 4.0, 11.0, 20.0]),
            "beta": np.radians([-10.0, -2.0, 5.0, 12.0]),
            "mach": np.array([0.1, 0.35, 0.5]),
            "altitude": np.array([0.0, 4000.0, 9000.0, 14000.0])}

    def f(a, b, m, h):
        return ((1 + 2 * a) * (0.5 - b) * (1 + 0.3 * m) * (1 + 1e-4 * h)
                + 3 * a - 2 * b + m + 1e-5 * h + 0.7 * a * m)

    def g(a, b, m, h):
        return -5.0 + a * b - 0.2 * m * h * 1e-3

    A, B, M, H = np.meshgrid(*grid.values(), indexing="ij")
    axes = tuple(TableAxis(n, v, interpolation) for n, v in grid.items())
    model = TableModel(axes=axes, tables={"CL": f(A, B, M, H), "Cm_q": g(A, B, M, H),
                                          "Cn_dr": f(A, B, M, H) - g(A, B, M, H)})
    for _ in range(40):
        a = rng.uniform(-8, 20) * DEG
        b = rng.uniform(-10, 12) * DEG
        m = rng.uniform(0.1, 0.5)
        h = rng.uniform(0.0, 14000.0)
        qhat, dr = rng.normal(), rng.normal()
        c = coefficients(model, a, b, m, h, q=qhat * 2 * 50.0 / 1.0, controls=(0, 0, dr, 0))
        assert c.value[2] == pytest.approx(f(a, b, m, h), rel=1e-12, abs=1e-12)
        assert c.value[4] == pytest.approx(g(a, b, m, h) * qhat, rel=1e-11, abs=1e-12)
        assert c.value[5] == pytest.approx((f(a, b, m, h) - g(a, b, m, h)) * dr, rel=1e-11)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.05, 3.0), min_size=1, max_size=7),
       st.floats(-2.0, 2.0), st.floats(-5.0, 5.0), st.floats(-3.0, 3.0),
       st.lists(st.floats(0.0, 1.0), min_size=1, max_size=5))
def test_interpolation_exact_on_linear_and_smooth_on_quadratic_data(gaps, c0, c1, c2, where):
    x = np.concatenate([[-0.5], -0.5 + np.cumsum(gaps) * 0.1])
    lo, hi = x[0], x[-1]
    lin = one_axis(x, c0 + c1 * x)
    smooth = one_axis(x, c0 + c1 * x, "smooth")
    quad = one_axis(x, c0 + c1 * x + c2 * x * x, "smooth")
    for u in where:
        a = lo + u * (hi - lo)
        exact = c0 + c1 * a
        assert coefficients(lin, a).value[2] == pytest.approx(exact, abs=1e-12)
        assert coefficients(smooth, a).value[2] == pytest.approx(exact, abs=1e-12)
        if len(x) >= 3:
            assert coefficients(quad, a).value[2] == pytest.approx(exact + c2 * a * a,
                                                                   abs=1e-11)


def test_linear_interpolation_is_not_exact_on_quadratics():
    """The check above has teeth: piecewise-linear data miss a parabola between nodes."""
    x = np.radians([0.0, 5.0, 10.0, 20.0])
    model = one_axis(x, x * x)
    a = math.radians(15.0)
    err = coefficients(model, a).value[2] - a * a
    assert err == pytest.approx((a - x[2]) * (x[3] - a), rel=1e-9)   # chord minus parabola


def test_complex_step_derivatives_are_exact_piecewise():
    x = np.radians([-5.0, 0.0, 4.0, 12.0, 20.0])
    y = np.array([-0.2, 0.3, 0.8, 1.5, 1.4])
    lin = one_axis(x, y)
    h = 1e-30
    for k in range(len(x) - 1):
        a = 0.3 * x[k] + 0.7 * x[k + 1]
        d = coefficients(lin, a + 1j * h).value[2].imag / h
        assert d == pytest.approx((y[k + 1] - y[k]) / (x[k + 1] - x[k]), rel=1e-13)


def test_smooth_option_has_continuous_slopes_across_breakpoints():
    x = np.radians([-5.0, 0.0, 4.0, 12.0, 20.0, 23.0])
    y = np.array([-0.2, 0.3, 0.8, 1.5, 1.4, 0.9])
    h, eps = 1e-30, 1e-9
    smooth, lin = one_axis(x, y, "smooth"), one_axis(x, y)

    def slope(model, a):
        return coefficients(model, a + 1j * h).value[2].imag / h

    for node in x[1:-1]:
        left, right = slope(smooth, node - eps), slope(smooth, node + eps)
        assert left == pytest.approx(right, rel=1e-6)
        # and the centred difference agrees: the complex step differentiates the kernel
        fd_ = (coefficients(smooth, node + 1e-6).value[2]
               - coefficients(smooth, node - 1e-6).value[2]) / 2e-6
        assert left == pytest.approx(fd_, rel=1e-5)
        assert abs(slope(lin, node - eps) - slope(lin, node + eps)) > 0.5   # linear kinks
        # the Hermite passes through the data
        k = int(np.flatnonzero(x == node)[0])
        assert coefficients(smooth, node).value[2] == pytest.approx(y[k], abs=1e-14)


def test_out_of_range_values_are_clamped_to_the_edge_with_zero_slope():
    x = np.radians([-4.0, 0.0, 8.0])
    model = one_axis(x, np.array([-0.3, 0.2, 1.0]))
    for a, edge in ((math.radians(-9.0), -0.3), (math.radians(30.0), 1.0)):
        c = coefficients(model, a + 1e-30j)
        assert c.value[2].real == edge
        assert c.value[2].imag == 0.0
    flags = model.out_of_range(alpha=np.radians([-5.0, -4.0, 3.0, 8.0, 8.5]))
    assert flags["alpha"].tolist() == [True, False, False, False, True]


def test_alphadot_tables_enter_the_gradient_not_the_value():
    x = np.radians([0.0, 10.0])
    model = TableModel(axes=(TableAxis("alpha", x),),
                       tables={"Cm": [0.1, -0.1], "Cm_alphadot": [-4.0, -6.0],
                               "CY_betadot": [0.2, 0.4]})
    c = coefficients(model, math.radians(5.0))
    assert c.value[4] == pytest.approx(0.0, abs=1e-15)
    assert c.d_alphadot_hat[4] == pytest.approx(-5.0)
    assert c.d_betadot_hat[1] == pytest.approx(0.3)


def test_constructor_rejects_bad_tables():
    x = np.radians([0.0, 5.0, 10.0])
    with pytest.raises(InputError, match="strictly increasing"):
        TableAxis("alpha", [0.0, 0.2, 0.1])
    with pytest.raises(InputError, match="shape"):
        one_axis(x, [1.0, 2.0])
    with pytest.raises(InputError, match="did you mean 'CL_q'"):
        one_axis(x, [1.0, 2.0, 3.0], key="CL_qq")
    with pytest.raises(InputError, match="alpha is a breakpoint axis"):
        one_axis(x, [1.0, 2.0, 3.0], key="CL_alpha")
    with pytest.raises(InputError, match="finite"):
        one_axis(x, [1.0, np.nan, 3.0])


# --- the bundled table Navion against the derivative Navion -----------------------------

def test_table_navion_equals_the_derivative_navion_inside_the_table(navion, navion_tables):
    """Linear data, linear interpolation: the dynamics and their exact (complex-step)
    Jacobians agree to rounding at random states across the table."""
    table = navion_tables.with_changes(aero=navion_tables.aero.inner)   # stall off
    ref, tab = Plant(navion), Plant(table)
    rng = np.random.default_rng(7)
    for _ in range(10):
        vt, a, b = rng.uniform(30, 80), rng.uniform(-9, 29) * DEG, rng.uniform(-10, 10) * DEG
        x = np.array([vt * math.cos(a) * math.cos(b), vt * math.sin(b),
                      vt * math.sin(a) * math.cos(b), *rng.normal(0, 0.3, 3),
                      *rng.normal(0, 0.3, 3), 0.0, 0.0, rng.uniform(0, 3000)])
        u = np.array([*rng.normal(0, 0.1, 3), 0.6])
        xd_ref, xd_tab = ref.evaluate(x, u)[0], tab.evaluate(x, u)[0]
        assert np.allclose(xd_tab, xd_ref, rtol=1e-12, atol=1e-12)
        for i in (0, 2, 3, 4):            # u, w, p, q: through alpha, alphadot, rates
            xc = x + 1e-30j * np.eye(12)[i]
            j_ref, j_tab = ref.evaluate(xc, u)[0].imag, tab.evaluate(xc, u)[0].imag
            assert np.allclose(j_tab, j_ref, rtol=1e-11, atol=1e-40)


def test_table_navion_trims_where_the_derivative_navion_does(navion, navion_tables):
    cond = fd.Condition(speed=NAVION_SPEED)
    ref = fd.trim(navion, cond)
    tab = fd.trim(navion_tables.with_changes(aero=navion_tables.aero.inner), cond)
    stalled = fd.trim(navion_tables, cond)     # the stall blend is ~1e-6 at cruise alpha
    assert np.allclose(tab.state, ref.state, rtol=0, atol=1e-9)
    assert np.allclose(tab.controls, ref.controls, rtol=0, atol=1e-10)
    assert abs(stalled.alpha - ref.alpha) < 1e-6
    assert stalled.alpha != ref.alpha


def test_bundled_csv_is_the_tabulated_derivative_model(navion, navion_tables):
    alpha = TableAxis("alpha", np.radians(np.arange(-10.0, 31.0, 1.0)))
    fresh = tabulate(navion.aero, [alpha], speed=NAVION_SPEED)
    loaded = navion_tables.aero.inner
    assert sorted(fresh.tables) == sorted(loaded.tables)
    for key, value in fresh.tables.items():
        assert np.allclose(loaded.tables[key], value, rtol=1e-15, atol=1e-16), key


# --- simulations leaving the table ---------------------------------------------------------

def _narrow(model, policy):
    """The Navion table cut to -4..4 deg of angle of attack."""
    axis = model.axes[0]
    keep = slice(6, 15)
    return TableModel(axes=(TableAxis("alpha", axis.points[keep], out_of_range=policy),),
                      tables={k: v[keep] for k, v in model.tables.items()},
                      moment_axes=model.moment_axes)


def test_simulation_that_leaves_the_table_is_flagged(navion_tables):
    full = navion_tables.with_changes(aero=navion_tables.aero.inner)
    narrow = navion_tables.with_changes(aero=_narrow(full.aero, "clamp"))
    tp = fd.trim(full, fd.Condition(speed=NAVION_SPEED))
    pull = [fd.Pulse("de", amp=-4 * DEG, start=0.5, width=1.0)]
    ref = fd.simulate(full, tp, pull, 4.0)
    res = fd.simulate(narrow, tp, pull, 4.0)
    out = res["alpha"] > 4 * DEG
    assert out.any() and not out.all()
    assert np.array_equal(res["aero_out_of_range"] == 1.0, out)
    info = res.metadata["aero_range"]
    assert info["out_of_range_samples"] == int(out.sum())
    first = int(np.argmax(out))
    assert info["axes"]["alpha"]["first_time"] == pytest.approx(res.time[first])
    assert info["axes"]["alpha"]["policy"] == "clamp"
    assert "left the aerodynamic table" in res.message and "alpha" in res.message
    assert res.status == "ok"
    # identical to the full table until it leaves, clamped (different) after
    assert np.array_equal(res.data[:first, :len(ref.names)], ref.data[:first])
    assert not np.allclose(res["q"][first + 5:], ref["q"][first + 5:])
    # the whole-table run stays inside and says nothing
    assert ref.metadata["aero_range"]["out_of_range_samples"] == 0
    assert ref.message == ""


def test_error_policy_stops_with_the_first_exit(navion_tables):
    full = navion_tables.with_changes(aero=navion_tables.aero.inner)
    strict = navion_tables.with_changes(aero=_narrow(full.aero, "error"))
    tp = fd.trim(full, fd.Condition(speed=NAVION_SPEED))
    with pytest.raises(SimulationError, match=r"alpha = 4\.\d+ deg at t = [\d.]+ s is above"
                                              r" the table's 4 deg") as err:
        fd.simulate(strict, tp, [fd.Pulse("de", amp=-4 * DEG, start=0.5, width=1.0)], 4.0)
    hist = err.value.history
    first = int(np.argmax(hist["alpha"] > 4 * DEG))
    assert f"t = {hist.time[first]:.6g} s" in str(err.value)
    assert hist["aero_out_of_range"][first] == 1.0


# --- the file format -------------------------------------------------------------------------

HEAD = """
[aircraft]
name = "table test"
[mass]
mass = 1000.0
Ixx = 1000.0
Iyy = 2000.0
Izz = 2500.0
[geometry]
S = 15.0
b = 10.0
cbar = 1.5
"""


def write(tmp_path, aero, files=None):
    for name, text in (files or {}).items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "plane.toml"
    path.write_text(HEAD + aero)
    return path


INLINE = """
[aero]
model = "tables"
angle_unit = "deg"
derivative_unit = "per_deg"
rudder_convention = "textbook"
interpolation = {alpha = "smooth"}
out_of_range = {beta = "error"}
[aero.breakpoints]
alpha = [-5, 0, 5, 10]
beta = ["-10deg", "10deg"]
[aero.data]
CL = [[-0.2, -0.2], [0.3, 0.3], [0.8, 0.8], [1.2, 1.2]]
CD = [[0.03, 0.03], [0.02, 0.02], [0.04, 0.04], [0.09, 0.09]]
Cm = [[0.1, 0.1], [0.0, 0.0], [-0.1, -0.1], [-0.2, -0.2]]
Cn_dr = [[0.001, 0.001], [0.001, 0.001], [0.001, 0.001], [0.001, 0.001]]
"""


def test_inline_tables_load_with_units_conventions_and_policies(tmp_path):
    ac = fd.load_aircraft(write(tmp_path, INLINE))
    m = ac.aero
    assert m.axis_names == ("alpha", "beta")
    assert np.allclose(m.axes[0].points, np.radians([-5, 0, 5, 10]))
    assert np.allclose(m.axes[1].points, np.radians([-10, 10]))
    assert [a.interpolation for a in m.axes] == ["smooth", "linear"]
    assert [a.out_of_range for a in m.axes] == ["clamp", "error"]
    # per degree -> per radian, textbook rudder -> document convention
    assert np.allclose(m.table("Cn_dr"), -0.001 * 180 / math.pi)
    c = coefficients(m, math.radians(5.0), controls=(0, 0, 0.1, 0))
    assert c.value[2] == pytest.approx(0.8)
    assert c.value[5] == pytest.approx(-0.001 * 180 / math.pi * 0.1)


def test_csv_tables_load_relative_to_the_aircraft_file_and_round_trip(tmp_path, navion):
    table = tabulate(navion.aero, [TableAxis("alpha", np.radians([-4.0, 0.0, 3.5, 9.0])),
                                   TableAxis("mach", [0.1, 0.3])], speed=NAVION_SPEED)
    (tmp_path / "data").mkdir()
    path = write(tmp_path, """
[aero]
model = "tables"
angle_unit = "deg"
files = ["data/navion.csv"]
""", {"data/navion.csv": table_csv(table, header="test table\nsecond line")})
    loaded = fd.load_aircraft(path).aero
    assert loaded.axis_names == ("alpha", "mach")
    assert np.allclose(loaded.axes[0].points, table.axes[0].points, rtol=1e-15)
    assert sorted(loaded.tables) == sorted(table.tables)
    for key in table.tables:
        assert np.array_equal(loaded.tables[key], table.tables[key]), key


def test_csv_rows_may_come_in_any_order(tmp_path):
    rows = "alpha,CL,CD,Cm\n5,0.8,0.04,-0.1\n-5,-0.2,0.03,0.1\n0,0.3,0.02,0.0\n"
    path = write(tmp_path, '[aero]\nmodel = "tables"\nangle_unit = "deg"\nfiles = "t.csv"\n',
                 {"t.csv": rows})
    m = fd.load_aircraft(path).aero
    assert np.allclose(m.table("CL"), [-0.2, 0.3, 0.8])


def _error(tmp_path, aero, files=None) -> str:
    with pytest.raises(InputError) as err:
        fd.load_aircraft(write(tmp_path, aero, files))
    return str(err.value)


def test_inline_length_mismatch_names_the_key_and_line(tmp_path):
    msg = _error(tmp_path, INLINE.replace("CD = [[0.03, 0.03], ", "CD = ["))
    assert "aero.data.CD" in msg and "expected 4" in msg and "alpha" in msg
    assert "plane.toml:" in msg                                   # with the line number


def test_non_monotonic_breakpoints_are_rejected(tmp_path):
    msg = _error(tmp_path, INLINE.replace("alpha = [-5, 0, 5, 10]", "alpha = [-5, 5, 0, 10]"))
    assert "aero.breakpoints.alpha" in msg and "strictly increasing" in msg


def test_missing_columns_are_named(tmp_path):
    aero = '[aero]\nmodel = "tables"\nfiles = ["t.csv"]\n'
    msg = _error(tmp_path, aero, {"t.csv": "alpha,CL,CD\n0,0.1,0.02\n0.1,0.5,0.03\n"})
    assert "missing table 'Cm'" in msg
    msg = _error(tmp_path, INLINE.replace("[aero]\n", '[aero]\nfiles = ["t.csv"]\n'),
                 {"t.csv": "alpha,CY\n-5,0\n0,0\n5,0\n10,0\n"})
    assert "missing column 'beta'" in msg and "t.csv" in msg


def test_nan_is_rejected_inline_and_in_csv(tmp_path):
    msg = _error(tmp_path, INLINE.replace("[0.8, 0.8], [1.2", "[0.8, nan], [1.2"))
    assert "aero.data.CL" in msg and "finite" in msg
    aero = '[aero]\nmodel = "tables"\nfiles = ["t.csv"]\n'
    msg = _error(tmp_path, aero, {"t.csv": "alpha,CL,CD,Cm\n0,0.1,0.02,0\n0.1,nan,0.03,0\n"})
    assert "t.csv:3" in msg and "'CL'" in msg and "finite" in msg


def test_unknown_keys_and_tables_get_a_closest_key_hint(tmp_path):
    msg = _error(tmp_path, INLINE.replace("interpolation =", "interpolaton ="))
    assert "did you mean 'interpolation'" in msg
    msg = _error(tmp_path, INLINE.replace("Cn_dr =", "Cn_drr ="))
    assert "aero.data.Cn_drr" in msg and "did you mean 'Cn_dr'" in msg
    msg = _error(tmp_path, INLINE.replace("Cn_dr =", "Cn_beta ="))
    assert "beta is a breakpoint axis" in msg
    msg = _error(tmp_path, INLINE.replace("beta = [", "betta = ["))
    assert "did you mean 'beta'" in msg


def test_incomplete_or_duplicated_csv_grids_are_rejected(tmp_path):
    aero = '[aero]\nmodel = "tables"\nfiles = ["t.csv"]\n'
    head = "alpha,mach,CL,CD,Cm\n"
    msg = _error(tmp_path, aero, {"t.csv": head + "0,0.1,0,0,0\n0.1,0.1,0,0,0\n0,0.3,0,0,0\n"})
    assert "1 grid point(s) missing" in msg and "alpha = 0.1, mach = 0.3" in msg
    msg = _error(tmp_path, aero, {"t.csv": head + "0,0.1,0,0,0\n0.1,0.1,0,0,0\n0,0.1,1,1,1\n"})
    assert "appears twice" in msg and "t.csv:4" in msg and "line 2" in msg
    msg = _error(tmp_path, aero.replace("t.csv", "absent.csv"))
    assert "table file not found" in msg and "aero.files" in msg
