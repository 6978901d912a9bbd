"""AVL aircraft: [aero] model = "avl" files, the sweep into tables and its cache, AVL in the
loop, trim and modes, the CLI commands (real optvl AVL throughout, no mocks).

The bundled lightplane (src/flightdyn/data/lightplane.toml on lightplane.avl) is swept once
per test session into a temporary FLIGHTDYN_CACHE_DIR; later loads come from that cache.
"""

from __future__ import annotations

import json
import math
import os
import pickle
import subprocess
import sys
import tempfile

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.aero import StallModel
from flightdyn.aero.avl import LIGHTPLANE_AVL, LIGHTPLANE_MASS, AvlGeometry, AvlSession
from flightdyn.aero.avl_model import (AvlModel, SweepGrid, cached_sweep, frame_values,
                                      sweep)
from flightdyn.aero.tables import TableAxis, TableModel
from flightdyn.bundled import bundled_aircraft
from flightdyn.cli import main
from flightdyn.dynamics.plant import Plant
from flightdyn.errors import InputError
from flightdyn.linear import linearize, mode, modes

DEG = math.pi / 180.0
COEFS = ("Cx", "Cy", "Cz", "Cl", "Cm", "Cn")
LIGHTPLANE_TOML = bundled_aircraft()["lightplane"]
V = 55.0                                   # m/s, the lightplane's cruise


@pytest.fixture(scope="module", autouse=True)
def cache_dir(tmp_path_factory):
    """Every test of this module sweeps into (and reads from) one temporary cache."""
    path = tmp_path_factory.mktemp("flightdyn-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLIGHTDYN_CACHE_DIR", str(path))
        yield path


@pytest.fixture(scope="module")
def lightplane(cache_dir):
    ac = fd.load_aircraft(LIGHTPLANE_TOML)
    ac.aero.inner.prepare()
    return ac


@pytest.fixture(scope="module")
def avl(lightplane) -> AvlModel:
    return lightplane.aero.inner


@pytest.fixture(scope="module")
def trim_point(lightplane):
    return fd.trim(lightplane, fd.Condition(speed=V))


def variant(tmp_path, name="variant.toml", replace=(), append=""):
    """lightplane.toml in tmp_path with the bundled .avl/.mass by absolute path, ``replace``
    (old, new) pairs applied and ``append`` added."""
    text = LIGHTPLANE_TOML.read_text()
    text = text.replace('"lightplane.avl"', json.dumps(str(LIGHTPLANE_AVL)))
    text = text.replace('"lightplane.mass"', json.dumps(str(LIGHTPLANE_MASS)))
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text + append)
    return path


SMALL_SWEEP = ('alpha = { from = "-12deg", to = "24deg", step = "2deg" }\n'
               'beta = { from = "-12deg", to = "12deg", step = "4deg" }',
               'alpha = ["-4deg", "0deg", "4deg", "8deg"]\nbeta = ["-4deg", "0deg", "4deg"]')


def table_value(table: TableModel, alpha, beta, p=0.0, q=0.0, r=0.0, ctrl=(0.0, 0.0, 0.0),
                vt=V, b=10.6, cbar=1.5481):
    """The table kernel's six coefficients; all inputs complex when any is (the kernels
    take one scalar type)."""
    values = (alpha, beta, p, q, r) + tuple(ctrl)
    kind = complex if any(isinstance(v, complex) for v in values) else float
    alpha, beta, p, q, r = (kind(v) for v in (alpha, beta, p, q, r))
    return table.evaluate(alpha=alpha, beta=beta, vt=kind(vt), p=p, q=q, r=r,
                          controls=np.array([kind(c) for c in ctrl] + [kind(0.0)]),
                          rho=kind(1.225), mach=kind(0.0), b=kind(b), cbar=kind(cbar)).value


def model_frame(c, alpha):
    """AVL's coefficients in the model's frames (body forces, stability moments)."""
    return np.array([frame_values(c, alpha)[k] for k in COEFS])


# ---------------------------------------------------------------- interpolation error

def _cell(points, x):
    return int(np.clip(np.searchsorted(points, x) - 1, 0, len(points) - 2))


def _window(n, i, width):
    """Indices of ``width`` consecutive nodes around cell i (inside 0..n-1)."""
    lo = int(np.clip(i - (width - 2) // 2, 0, n - width))
    return slice(lo, lo + width)


def interpolation_bound(t, alpha_pts, beta_pts, a, b, kind):
    """The error bound the grid implies for interpolating table ``t`` (alpha x beta) at
    (a, b), estimated from differences of the tabulated values around that cell.

    Per axis of spacing h: linear interpolation errs by at most h^2/8 |f''| (~ |D2 f|/8,
    D2 the second difference); the cubic Hermite with three-point slopes of the tables
    module by h^3/24 |f'''| inside and h^3/12 |f'''| in the edge cells (~ |D3 f|/12).  The
    two axes add; 1.5 covers f'' and f''' peaking between the nodes that sample them
    (measured worst case on the lightplane: 0.81 of this bound, linear; 0.58, smooth).
    """
    i, j = _cell(alpha_pts, a), _cell(beta_pts, b)
    order, width = (2, 3) if kind == "linear" else (3, 4)
    den = 8.0 if kind == "linear" else 12.0
    da = np.diff(t[_window(len(alpha_pts), i, width + 1), j:j + 2], order, axis=0)
    db = np.diff(t[i:i + 2, _window(len(beta_pts), j, width + 1)], order, axis=1)
    return 1.5 * (np.max(np.abs(da)) + np.max(np.abs(db))) / den


def derivative_bound(t, alpha_pts, beta_pts, a, b, axis):
    """Error bound of d/d(alpha) (axis 0) or d/d(beta) (axis 1) of the smooth table: the
    three-point slope errs by h^2 |f'''|/6 inside and h^2 |f'''|/3 at the edges
    (~ |D3 f|/(3 h)), plus interpolating that slope across the other axis (~ |D3 of the
    first differences|/(12 h)); times 2, a derivative's f''' varying more between the
    nodes (measured worst case on the lightplane: 0.75 of this bound)."""
    pts = (alpha_pts, beta_pts)
    i, j = _cell(alpha_pts, a), _cell(beta_pts, b)
    h = pts[axis][1] - pts[axis][0]
    if axis == 1:
        t, i, j, pts = t.T, j, i, pts[::-1]
    along = np.diff(t[_window(len(pts[0]), i, 5), j:j + 2], 3, axis=0)
    slopes = np.diff(t[_window(len(pts[0]), i, 3), :], 1, axis=0)
    across = np.diff(slopes[:, _window(len(pts[1]), j, 5)], 3, axis=1)
    return 2.0 * (np.max(np.abs(along)) / 3 + np.max(np.abs(across)) / 12) / h


def off_grid_points(grid, n, seed):
    rng = np.random.default_rng(seed)
    a = rng.uniform(grid.alpha[0], grid.alpha[-1], n)
    b = rng.uniform(grid.beta[0], grid.beta[-1], n)
    mid_a = 0.5 * (grid.alpha[:-1] + grid.alpha[1:])
    mid_b = 0.5 * (grid.beta[:-1] + grid.beta[1:])
    return list(zip(a, b)) + [(mid_a[7], mid_b[3]), (mid_a[0], mid_b[0]), (mid_a[-1], mid_b[-1])]


@pytest.mark.parametrize("kind", ["smooth", "linear"])
def test_table_matches_direct_avl_off_grid(avl, kind):
    grid = avl.grid
    table = avl.table if kind == "smooth" else TableModel(
        axes=tuple(TableAxis(a.name, a.points, "linear") for a in avl.table.axes),
        tables=avl.table.tables, force_axes="body", moment_axes="stability")
    worst = 0.0
    for a, b in off_grid_points(grid, 12, seed=4):
        direct = model_frame(avl.session.coefficients(a, b), a)
        got = table_value(table, a, b)
        for k, coef in enumerate(COEFS):
            bound = interpolation_bound(table.tables[coef], grid.alpha, grid.beta, a, b, kind)
            err = abs(got[k] - direct[k])
            assert err <= bound + 1e-12, (coef, a / DEG, b / DEG, err, bound)
            worst = max(worst, err / (bound + 1e-12))
    assert worst > 0.05              # the bound is not vacuous: errors reach a good part of it
    if kind == "smooth":
        # on this 2 deg x 4 deg grid the smooth table holds every coefficient to ~1e-4
        a, b = 3.0 * DEG, 2.0 * DEG
        assert np.max(np.abs(table_value(table, a, b) - model_frame(
            avl.session.coefficients(a, b), a))) < 1e-4


def test_table_with_rates_and_deflections_off_grid(avl):
    """Off the grid and off zero rates/deflections, the table (base + derivative tables
    times the inputs) differs from direct AVL by the interpolation errors of those tables
    plus AVL's own nonlinearity in the inputs (measured from AVL: value minus its linear
    part at that point)."""
    grid, table = avl.grid, avl.table
    a, b = 5.3 * DEG, -2.7 * DEG
    phat, qhat, rhat, de, da = 0.02, 0.01, -0.015, 2.0 * DEG, -1.5 * DEG
    # body rates giving these stability-axis rates
    ca, sa = math.cos(a), math.sin(a)
    ps, rs = 2 * V * phat / 10.6, 2 * V * rhat / 10.6
    p, q, r = ps * ca - rs * sa, 2 * V * qhat / 1.5481, ps * sa + rs * ca
    got = table_value(table, a, b, p, q, r, (da, de, 0.0))
    inputs = {"p": phat, "q": qhat, "r": rhat, "da": da, "de": de}
    c = avl.session.coefficients(a, b, phat, qhat, rhat, {"aileron": da, "elevator": de})
    direct = model_frame(c, a)
    d = avl.stability_derivatives(a, b)
    linear = model_frame(d, a) + sum(np.array([frame_values(d, a, f"_{v}")[k] for k in COEFS])
                                     * x for v, x in inputs.items())
    for k, coef in enumerate(COEFS):
        bound = interpolation_bound(table.tables[coef], grid.alpha, grid.beta, a, b, "smooth")
        bound += sum(abs(x) * interpolation_bound(table.tables[f"{coef}_{v}"], grid.alpha,
                                                  grid.beta, a, b, "smooth")
                     for v, x in inputs.items())
        # the table is AVL's local linearization in the inputs, up to interpolation ...
        assert abs(got[k] - linear[k]) <= bound + 1e-12, coef
        # ... so it meets AVL itself within that plus AVL's nonlinearity in the inputs
        nonlinear = abs(direct[k] - linear[k])
        assert abs(got[k] - direct[k]) <= bound + nonlinear + 1e-12, coef
    # that nonlinearity (up to 2e-3 in Cx here: drag grows with the square of rates and
    # deflections, which a table affine in them cannot hold) is second order: half the
    # inputs, a quarter of it
    half = model_frame(avl.session.coefficients(a, b, phat / 2, qhat / 2, rhat / 2, {
        "aileron": da / 2, "elevator": de / 2}), a)
    nonlinear, nonlinear_half = direct - linear, half - (linear + model_frame(d, a)) / 2
    big = np.abs(nonlinear) > 1e-5
    assert big[0] and np.all(np.abs(nonlinear_half[big] / nonlinear[big] - 0.25) < 0.05)


# ------------------------------------------------------------------------ derivatives

def avl_model_frame_derivatives(d, a, b, cdp):
    """AVL's stability-axis derivatives -> the table's frames.  Body forces carry the
    profile drag CDp along the wind (Cx = -(CD - CDp) cos a + CL sin a - CDp cos a cos b,
    aero/avl.py), so its alpha and beta derivatives pick up CDp terms; rate and control
    derivatives rotate by alpha only."""
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    cd_lattice = d["CD"] - cdp
    out = {"alpha": (-d["CD_alpha"] * ca + cd_lattice * sa + d["CL_alpha"] * sa + d["CL"] * ca
                     + cdp * sa * cb, d["CY_alpha"],
                     -d["CD_alpha"] * sa - cd_lattice * ca - d["CL_alpha"] * ca + d["CL"] * sa
                     - cdp * ca * cb),
           "beta": (-d["CD_beta"] * ca + d["CL_beta"] * sa + cdp * ca * sb, d["CY_beta"],
                    -d["CD_beta"] * sa - d["CL_beta"] * ca + cdp * sa * sb)}
    for v in ("p", "q", "r", "da", "de", "dr"):
        out[v] = (-d[f"CD_{v}"] * ca + d[f"CL_{v}"] * sa, d[f"CY_{v}"],
                  -d[f"CD_{v}"] * sa - d[f"CL_{v}"] * ca)
    return {v: np.array(list(f) + [d[f"Cl_{v}"], d[f"Cm_{v}"], d[f"Cn_{v}"]])
            for v, f in out.items()}


def table_derivatives(table, a, b, h=1e-30):
    """Complex-step derivatives of the table kernel: alpha, beta, the stability-axis rates
    (body rates along the stability x and z axes) and the three controls."""
    ca, sa = math.cos(a), math.sin(a)
    k = 2 * V * h * 1j
    perturb = {"alpha": dict(alpha=a + 1j * h), "beta": dict(beta=b + 1j * h),
               "p": dict(p=k * ca / 10.6, r=k * sa / 10.6), "q": dict(q=k / 1.5481),
               "r": dict(p=-k * sa / 10.6, r=k * ca / 10.6),
               "da": dict(ctrl=(1j * h, 0, 0)), "de": dict(ctrl=(0, 1j * h, 0)),
               "dr": dict(ctrl=(0, 0, 1j * h))}
    out = {}
    for v, kw in perturb.items():
        kw = {"alpha": a + 0j, "beta": b + 0j, **kw}
        out[v] = np.imag(table_value(table, **kw)) / h
    return out


def test_avl_and_table_derivatives_agree(avl):
    grid, table, cdp = avl.grid, avl.table, avl.geometry.cdp
    A, B = grid.alpha, grid.beta
    nodes = [(A[7], B[3]), (A[9], B[5]), (A[0], B[0]), (A[-1], B[-1])]
    mids = [(0.5 * (A[7] + A[8]), B[3]), (A[10], 0.5 * (B[2] + B[3])),
            (0.5 * (A[4] + A[5]), 0.5 * (B[4] + B[5])), (A[12] + 0.3 * (A[1] - A[0]),
                                                         B[1] + 0.7 * (B[1] - B[0]))]
    for a, b in nodes + mids:
        at_node = (a, b) in nodes
        ref = avl_model_frame_derivatives(avl.stability_derivatives(a, b), a, b, cdp)
        got = table_derivatives(table, a, b)
        for v in ref:
            for k, coef in enumerate(COEFS):
                err = abs(got[v][k] - ref[v][k])
                if v in ("alpha", "beta"):
                    bound = derivative_bound(table.tables[coef], A, B, a, b,
                                             0 if v == "alpha" else 1)
                elif at_node:      # the derivative tables hold AVL's values at the nodes
                    bound = 1e-12 * max(1.0, abs(ref[v][k]))
                else:
                    bound = interpolation_bound(table.tables[f"{coef}_{v}"], A, B, a, b,
                                                "smooth")
                assert err <= bound + 1e-12, (v, coef, a / DEG, b / DEG, err, bound)
    # the headline numbers near the cruise condition, to half a per cent
    a = 2.0 * DEG
    got = table_derivatives(table, a, 0.0)
    ref = avl_model_frame_derivatives(avl.stability_derivatives(a, 0.0), a, 0.0, cdp)
    for v, coef in (("alpha", "Cz"), ("alpha", "Cm"), ("beta", "Cn"), ("beta", "Cl")):
        k = COEFS.index(coef)
        assert got[v][k] == pytest.approx(ref[v][k], rel=5e-3)


def test_body_axis_tables_against_avl_central_differences(avl):
    """Independent of both frame conversions: central differences of AVL's own body-axis
    coefficients (CX_body ...) in the rates and deflections match the table at a node."""
    a, b = avl.grid.alpha[8], avl.grid.beta[4]          # 4 deg, 4 deg
    got = table_derivatives(avl.table, a, b)
    h = 1e-4
    names = {"da": "aileron", "de": "elevator", "dr": "rudder"}
    for v in ("p", "q", "r", "da", "de", "dr"):
        def at(x):
            rates = {f"{v}hat": x} if v in ("p", "q", "r") else {}
            return avl.session.coefficients(a, b, **rates, controls={names[v]: x}
                                            if v in names else None)
        plus, minus = at(h), at(-h)
        fd_ = [(plus[k] - minus[k]) / (2 * h) for k in ("CX_body", "CY_body", "CZ_body")]
        fd_ += [(plus[k] - minus[k]) / (2 * h) for k in ("Cl", "Cm", "Cn")]
        assert np.allclose(got[v], fd_, rtol=1e-5, atol=1e-7), v


# ------------------------------------------------------------- per-surface derivatives

def test_per_surface_control_derivatives_survive(avl):
    s = avl.sweep
    t = avl.table.tables
    surf = s.surface_tables()
    # each flightdyn control carries its own surface's six derivative tables exactly ...
    for control, name in (("da", "aileron"), ("de", "elevator"), ("dr", "rudder")):
        for coef in COEFS:
            assert np.array_equal(t[f"{coef}_{control}"], surf[f"{coef}_d:{name}"])
    # ... which are AVL's per-surface derivatives (a node checked against a fresh solve)
    i, j = 8, 3                                           # alpha 4 deg, beta 0
    d = avl.session.stability_derivatives(s.grid.alpha[i], s.grid.beta[j])
    assert t["Cl_da"][i, j] == pytest.approx(d["Cl_d:aileron"], rel=1e-12)
    assert t["Cm_de"][i, j] == pytest.approx(d["Cm_d:elevator"], rel=1e-12)
    assert t["Cn_dr"][i, j] == pytest.approx(d["Cn_d:rudder"], rel=1e-12)
    # the surfaces did not collapse: each has its own signature (document signs)
    up = s.grid.alpha >= 0.0
    assert np.all(t["Cl_da"] > 0.2)
    # adverse yaw grows with lift (AVL: induced drag of the deflected halves)
    assert np.all(t["Cn_da"][up, 3] < 0.0) and np.all(np.diff(t["Cn_da"][:, 3]) < 0.0)
    assert np.all(t["Cm_de"] < -1.0) and np.max(np.abs(t["Cl_de"][:, 3])) < 1e-12
    assert np.all(t["Cn_dr"] > 0.03) and np.all(t["Cy_dr"] < -0.05)
    assert np.max(np.abs(t["Cm_dr"][:, 3])) < 1e-12
    # the fin sits above the stability x axis at cruise (rolls left), below it at high alpha
    low = s.grid.alpha <= 4 * DEG + 1e-12
    assert np.all(t["Cl_dr"][low, 3] < 0.0) and t["Cl_dr"][-1, 3] > 0.0
    assert np.max(np.abs(t["Cm_da"][:, 3])) < 1e-12
    # at cruise the aileron's yaw is a fraction of the rudder's: two surfaces, not one
    assert np.max(np.abs(t["Cn_da"][low] / t["Cn_dr"][low])) < 0.5


FLAP = """CONTROL
flap      1.0    0.75    0.0 0.0 0.0    1.0
"""


def flapped_geometry(tmp_path):
    """lightplane.avl with an inboard flap (root to y = 3 m) as a fourth AVL control."""
    text = LIGHTPLANE_AVL.read_text()
    root = "        0.0       0.0       0.0       1.85      1.5       8      0.0\nNACA\n2412\n"
    mid = "        0.091981  3.0       0.104762  1.482075  0.367925  6      -2.0\nNACA\n2412\n"
    assert root in text and mid in text
    text = text.replace(root, root + FLAP).replace(mid, mid + FLAP)
    path = tmp_path / "flapped.avl"
    path.write_text(text)
    return path


def test_control_mapping_gains_and_extra_surfaces(tmp_path):
    geo = flapped_geometry(tmp_path)
    toml = variant(tmp_path, replace=[
        (json.dumps(str(LIGHTPLANE_AVL)), json.dumps(str(geo))),
        ('da = "aileron"', "da = { aileron = 1.0, rudder = 0.25 }"),    # aileron-rudder link
        ('de = "elevator"', "de = { elevator = -1.0 }"),                # reversed sign
        SMALL_SWEEP], append='\n[aero.fixed]\nflap = "10deg"\n')
    ac = fd.load_aircraft(toml)
    m = ac.aero.inner
    assert m.geometry.control_names == ("flap", "aileron", "elevator", "rudder")
    t, surf = m.table.tables, m.sweep.surface_tables()
    for coef in COEFS:
        assert np.allclose(t[f"{coef}_da"], surf[f"{coef}_d:aileron"]
                           + 0.25 * surf[f"{coef}_d:rudder"], rtol=0, atol=1e-15)
        assert np.array_equal(t[f"{coef}_de"], -surf[f"{coef}_d:elevator"])
    assert np.all(t["Cm_de"] > 1.0)                       # the file said: + is trailing edge up
    # the unmapped flap keeps its own tables, and the fixed 10 deg sits in every node
    assert np.all(surf["Cz_d:flap"] < -0.5)               # flap down: more lift (-z)
    a, b = m.grid.alpha[2], m.grid.beta[1]                # 4 deg, 0
    c = AvlSession(m.geometry).coefficients(a, b, controls={"flap": 10 * DEG})
    assert t["Cz"][2, 1] == pytest.approx(c["CZ_body"], rel=1e-12)
    plain = AvlSession(m.geometry).coefficients(a, b)
    assert c["CL"] - plain["CL"] > 0.1
    assert "flap fixed at 10 deg" in m.describe()


# ---------------------------------------------------------------------- cache

def test_sweep_cache_hit_reproduces_and_skips_avl(tmp_path):
    geometry = AvlGeometry.from_file(LIGHTPLANE_AVL)
    grid = SweepGrid(alpha=np.radians([-2.0, 2.0, 6.0]), beta=np.radians([-3.0, 0.0, 3.0]))
    session = AvlSession(geometry)
    first = sweep(geometry, grid, session=session)
    assert first.origin == "avl" and session.solve_count == 9
    assert first.path.is_file() and first.path.name.startswith(geometry.sha256[:16])
    again = sweep(geometry, grid, session=session)
    assert session.solve_count == 9                      # no AVL call on a cache hit
    assert again.origin == "cache" and again.key == first.key
    for k, v in first.values.items():                    # and it reproduces the sweep
        assert np.array_equal(again.values[k], v), k
    # another grid is another entry
    other = SweepGrid(alpha=np.radians([-2.0, 2.0, 6.0]), beta=np.radians([-3.0, 0.0, 4.0]))
    assert cached_sweep(geometry, other) is None
    # a damaged file is recomputed, not trusted
    first.path.write_bytes(b"not a sweep")
    assert cached_sweep(geometry, grid) is None
    assert sweep(geometry, grid, session=session).origin == "avl"
    assert session.solve_count == 18


def test_edited_geometry_invalidates_the_cache(tmp_path):
    grid = SweepGrid(alpha=np.radians([0.0, 4.0, 8.0]), beta=np.radians([-4.0, 0.0, 4.0]))
    path = tmp_path / "plane.avl"
    path.write_text(LIGHTPLANE_AVL.read_text())
    g0 = AvlGeometry.from_file(path)
    s0 = sweep(g0, grid)
    assert sweep(g0, grid).origin == "cache"
    path.write_text(LIGHTPLANE_AVL.read_text().replace("\n0.027\n", "\n0.030\n"))   # CDp
    g1 = AvlGeometry.from_file(path)
    assert g1.sha256 != g0.sha256 and cached_sweep(g1, grid) is None
    session = AvlSession(g1)
    s1 = sweep(g1, grid, session=session)
    assert s1.origin == "avl" and session.solve_count == 9
    # the new sweep has the new drag: AVL's stability-axis CD carries CDp in full
    assert np.allclose(s1.values["CD"] - s0.values["CD"], 0.003, atol=1e-12)


def test_second_aircraft_load_does_not_run_avl(lightplane):
    assert lightplane.aero.inner.sweep.origin in ("avl", "cache")
    again = fd.load_aircraft(LIGHTPLANE_TOML).aero.inner
    assert again.sweep.origin == "cache" and again.avl_solves == 0
    assert again._session is None                       # AVL was not even opened
    assert np.array_equal(again.table.kernel_params(), lightplane.aero.inner.table.kernel_params())
    # a pickled model travels with its sweep and without its solver
    copy = pickle.loads(pickle.dumps(lightplane.aero))
    assert copy.inner._session is None
    assert np.array_equal(copy.kernel_params(), lightplane.aero.kernel_params())


# -------------------------------------------------------------- trim, modes, simulate

def test_trim_and_modes_of_the_lightplane(lightplane, trim_point):
    tp = trim_point
    assert max(abs(tp.residual)) < 1e-9
    assert tp.alpha == pytest.approx(2.18 * DEG, abs=0.02 * DEG)      # lightplane.avl header
    assert tp.controls[1] == pytest.approx(-0.71 * DEG, abs=0.02 * DEG)
    # AVL itself agrees the trim is balanced: Cm = 0, and the lift carries the weight
    d = lightplane.aero.inner.stability_derivatives(tp.alpha, tp.beta, tp.controls[:3])
    assert abs(d["Cm"]) < 1e-5
    qs = 0.5 * 1.225 * V**2 * lightplane.geometry.s
    thrust = tp.details["thrust"]
    assert d["CL"] * qs + thrust * math.sin(tp.alpha) == pytest.approx(
        lightplane.weight, rel=1e-4)

    found = modes(linearize(tp))
    sp, dr = mode(found, "short_period"), mode(found, "dutch_roll")
    ph, roll, spiral = mode(found, "phugoid"), mode(found, "roll"), mode(found, "spiral")
    # a conventional, statically stable light airplane: stable short period and Dutch roll
    assert sp.stable and 0.4 < sp.zeta < 0.9 and 2.5 < sp.wn < 6.0
    assert dr.stable and 0.05 < dr.zeta < 0.4 and 1.5 < dr.wn < 4.0
    assert ph.stable and ph.zeta < 0.2 and ph.wn == pytest.approx(
        math.sqrt(2) * 9.80665 / V, rel=0.25)                 # Lanchester's estimate
    assert roll.stable and roll.time_constant < 0.5
    assert abs(spiral.eigenvalue.real) < 0.05                 # slow (here mildly divergent)

    # the same roots from an independent complex-step Jacobian of the 12-state plant
    plant = Plant(lightplane)
    assert plant.complex_step
    J = np.empty((12, 12))
    for j in range(12):
        x = tp.state.astype(complex)
        x[j] += 1e-30j
        J[:, j] = plant.evaluate(x, tp.controls.astype(complex))[0].imag / 1e-30
    eig = np.linalg.eigvals(J)
    for m in (sp, dr, roll):
        assert np.min(np.abs(eig - m.eigenvalue)) < 1e-3 * abs(m.eigenvalue)


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    """The lightplane with AVL in the loop (mode = "direct"), trimmed at cruise."""
    ac = fd.load_aircraft(variant(tmp_path_factory.mktemp("direct"),
                                  replace=[('mode = "table"', 'mode = "direct"')]))
    return ac, fd.trim(ac, fd.Condition(speed=V))


def test_direct_and_table_doublets_agree(direct, lightplane, trim_point):
    direct_ac, tp = direct
    model = direct_ac.aero.inner
    assert model.kernel_kind == -1 and not Plant(direct_ac).complex_step
    # the trims differ by the table's interpolation error only (measured 1e-4 deg)
    assert tp.alpha == pytest.approx(trim_point.alpha, abs=1e-3 * DEG)
    assert tp.controls[1] == pytest.approx(trim_point.controls[1], abs=1e-3 * DEG)
    doublet = [fd.parse_signal("doublet:de:amp=2deg,start=0.2,width=0.4")]
    rk4 = fd.RK4(dt=0.02)
    n0 = model.avl_solves
    rd = fd.simulate(direct_ac, tp, doublet, 2.0, integrator=rk4)
    assert model.avl_solves - n0 == 4 * 100 + 101       # AVL at every stage, then outputs
    rt = fd.simulate(lightplane, trim_point, doublet, 2.0, integrator=rk4)
    assert np.max(np.abs(rt["q"])) > 0.1                 # a real pitch response
    # measured: q, alpha, theta within 1e-4 .. 3e-4 of their excursions, the speed (drag
    # quadratic in the deflection, which the table holds only to first order) 1.2 %
    for channel, share in (("q", 1e-3), ("alpha", 1e-3), ("theta", 1e-3), ("Vt", 0.03)):
        excursion = np.max(np.abs(rt[channel] - rt[channel][0]))
        assert np.max(np.abs(rd[channel] - rt[channel])) < share * excursion, channel


def test_direct_and_table_modes_agree(direct, trim_point):
    """Linearizing AVL in the loop (central differences: AVL takes no complex numbers)
    gives the table's modes to the table's derivative accuracy (measured: 0.2 % on the
    Dutch roll frequency, from the 4 deg beta spacing)."""
    table_modes = modes(linearize(trim_point))
    direct_modes = modes(linearize(direct[1]))
    for name in ("short_period", "dutch_roll", "roll"):
        lam_t, lam_d = mode(table_modes, name).eigenvalue, mode(direct_modes, name).eigenvalue
        assert abs(lam_d - lam_t) < 5e-3 * abs(lam_t), name


# --------------------------------------------------------------------- loader

def test_stall_is_on_by_default_and_can_be_configured(tmp_path, lightplane):
    assert isinstance(lightplane.aero, StallModel)
    assert lightplane.aero.alpha_stall == pytest.approx(18 * DEG)
    no_section = variant(tmp_path, "default.toml", replace=[
        ('[aero.stall]\nenabled = true\nalpha_stall = "18deg"\nsharpness = 50.0             '
         '# 1/rad\nflat_plate_cn = 2.0\n', "")])
    ac = fd.load_aircraft(no_section)
    assert isinstance(ac.aero, StallModel) and ac.aero.alpha_stall == pytest.approx(15 * DEG)
    off = variant(tmp_path, "off.toml", replace=[("enabled = true", "enabled = false")])
    assert isinstance(fd.load_aircraft(off).aero, AvlModel)


def load_error(path) -> InputError:
    with pytest.raises(InputError) as exc:
        fd.load_aircraft(path)
    return exc.value


def test_loader_errors(tmp_path, capsys):
    e = load_error(variant(tmp_path, "missing.toml", replace=[
        (json.dumps(str(LIGHTPLANE_AVL)), '"no_such_plane.avl"')]))
    assert e.key == "aero.geometry" and "AVL geometry file not found" in e.reason
    assert "no_such_plane.avl" in e.reason and e.line is not None

    bad = variant(tmp_path, "typo.toml", replace=[('de = "elevator"', 'de = "elevatr"')])
    e = load_error(bad)
    assert e.key == "aero.controls.de"
    assert "unknown AVL control 'elevatr' (did you mean 'elevator'?)" in e.reason
    assert "aileron, elevator, rudder" in e.reason
    assert main(["validate", str(bad)]) == 2             # through the CLI: exit status 2
    err = capsys.readouterr().err
    assert "typo.toml" in err and "did you mean 'elevator'" in err

    e = load_error(variant(tmp_path, "ref.toml", replace=[("S = 16.165", "S = 16.0")]))
    assert "Sref = 16.165" in e.reason
    e = load_error(variant(tmp_path, "mass.toml", replace=[("mass = 1200.0", "mass = 1100.0")]))
    assert e.key == "aero.mass_file" and "1200" in e.reason
    e = load_error(variant(tmp_path, "nomap.toml", replace=[(
        '[aero.controls]              # flightdyn control = AVL control (gain 1), or '
        '{ name = gain }\nda = "aileron"               # lightplane.avl\'s controls already '
        'use the document signs\nde = "elevator"\ndr = "rudder"\n', "")]))
    assert "[aero.controls]" in e.reason and 'de = "elevator"' in e.reason
    e = load_error(variant(tmp_path, "fixed.toml", append='\n[aero.fixed]\nflaps = "5deg"\n'))
    assert e.key == "aero.fixed.flaps"
    e = load_error(variant(tmp_path, "mach.toml", replace=[("mach = 0.0 ", 'mach = "flight" ')]))
    assert "Mach breakpoints" in e.reason
    e = load_error(variant(tmp_path, "mode.toml", replace=[('mode = "table"', 'mode = "tabel"')]))
    assert e.key == "aero.mode" and "did you mean 'table'" in e.reason
    e = load_error(variant(tmp_path, "range.toml", replace=[('step = "2deg"', 'step = "5deg"')]))
    assert e.key.startswith("aero.sweep.alpha") and "whole steps" in e.reason
    e = load_error(variant(tmp_path, "limit.toml", replace=[('to = "24deg"', 'to = "70deg"')]))
    assert "1 rad" in e.reason


# -------------------------------------------------------------------------- CLI

def test_cli_avl_derivatives_json(capsys):
    assert main(["avl-derivatives", str(LIGHTPLANE_AVL), "--alpha", "3deg", "--controls",
                 "elevator=-2deg", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["format"] == "flightdyn.avl-derivatives/1"
    ref = AvlSession(LIGHTPLANE_AVL).stability_derivatives(3 * DEG,
                                                           controls={"elevator": -2 * DEG})
    assert r["condition"]["alpha"] == pytest.approx(3 * DEG)
    assert r["condition"]["deflections"] == {"aileron": 0.0, "elevator": -2 * DEG,
                                             "rudder": 0.0}
    assert r["coefficients"]["CL"] == ref["CL"] and r["derivatives"]["Cm_q"] == ref["Cm_q"]
    assert r["body_coefficients"]["CZ"] == ref["CZ_body"]
    assert set(r["control_derivatives"]) == {"aileron", "elevator", "rudder"}
    assert r["control_derivatives"]["rudder"]["Cn"] == ref["Cn_d:rudder"]
    assert r["static_margin"] == ref["static_margin"]
    assert "flightdyn_controls" not in r


def test_cli_avl_derivatives_at_a_trim(capsys, trim_point):
    assert main(["avl-derivatives", "lightplane", "--speed", "55m/s", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["condition"]["alpha"] == pytest.approx(trim_point.alpha, abs=1e-12)
    assert r["condition"]["trim"]["de"] == pytest.approx(trim_point.controls[1], abs=1e-12)
    assert r["condition"]["deflections"]["elevator"] == pytest.approx(trim_point.controls[1])
    assert abs(r["coefficients"]["Cm"]) < 1e-5                     # AVL: balanced
    assert r["flightdyn_controls"]["de"]["gains"] == {"elevator": 1.0}
    assert r["flightdyn_controls"]["de"]["Cm"] == r["control_derivatives"]["elevator"]["Cm"]
    # moments about the .mass file's CG
    assert r["geometry"]["moment_ref"] == pytest.approx([0.670003, 0.0, -0.69999], abs=1e-6)
    assert main(["avl-derivatives", "lightplane", "--alpha", "2deg"]) == 0
    text = capsys.readouterr().out
    assert "d:elevator" in text and "de (mapped)" in text and "static margin" in text
    assert main(["avl-derivatives", str(LIGHTPLANE_AVL), "--speed", "55m/s"]) == 2
    assert "aircraft file" in capsys.readouterr().err


def test_cli_tabulate_writes_a_loadable_aircraft(tmp_path, capsys, lightplane, trim_point):
    out = tmp_path / "tables" / "lp"
    assert main(["tabulate", "lightplane", "--out", str(out)]) == 0
    assert "from the cache" in capsys.readouterr().out
    names = sorted(p.name for p in out.parent.iterdir())
    assert names == ["lp.csv", "lp.toml", "lp_surfaces.csv"]
    ac = fd.load_aircraft(out.parent / "lp.toml")
    assert isinstance(ac.aero, StallModel) and isinstance(ac.aero.inner, TableModel)
    assert ac.mass == lightplane.mass and ac.geometry == lightplane.geometry
    assert ac.limits == lightplane.limits and ac.propulsion == lightplane.propulsion
    mine, theirs = ac.aero.inner, lightplane.aero.inner.table
    assert set(mine.tables) == set(theirs.tables)
    rng = np.random.default_rng(7)
    for _ in range(5):
        a, b = rng.uniform(-12, 24) * DEG, rng.uniform(-12, 12) * DEG
        args = dict(p=0.3, q=0.2, r=-0.1, ctrl=(0.02, -0.03, 0.01))
        assert np.allclose(table_value(mine, a, b, **args), table_value(theirs, a, b, **args),
                           rtol=1e-12, atol=1e-14)
    tp = fd.trim(ac, fd.Condition(speed=V))
    assert tp.alpha == pytest.approx(trim_point.alpha, abs=1e-12)
    header = (out.parent / "lp_surfaces.csv").read_text().splitlines()[3].split(",")
    assert header[:2] == ["alpha", "beta"] and "Cn_d:rudder" in header and len(header) == 20
    # not an AVL aircraft: a clear error
    assert main(["tabulate", "navion", "--out", str(tmp_path / "x")]) == 2
    assert "model = \"avl\"" in capsys.readouterr().err


def test_cli_trim_and_simulate_the_lightplane(tmp_path, capsys, lightplane, trim_point):
    assert main(["trim", "lightplane", "--speed", "55m/s", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["alpha"] == pytest.approx(trim_point.alpha, abs=1e-12)
    assert main(["simulate", "lightplane", "--speed", "55m/s", "--input",
                 "doublet:da:amp=3deg,start=0.2,width=0.4", "--duration", "1", "-o",
                 str(tmp_path)]) == 0
    data = np.genfromtxt(tmp_path / "lightplane.csv", delimiter=",", names=True)
    ref = fd.simulate(lightplane, trim_point,
                      [fd.parse_signal("doublet:da:amp=3deg,start=0.2,width=0.4")], 1.0)
    assert np.max(np.abs(ref["p"])) > 0.1                        # it rolls
    assert np.allclose(data["p"], ref["p"], atol=1e-9)


def test_avl_opens_with_the_temp_folder_on_sys_path(tmp_path):
    """optvl refuses to load AVL when the temporary-files folder is importable (a script
    run from there); AvlSession hides it while loading."""
    code = ("import sys, tempfile; assert tempfile.gettempdir() in sys.path; "
            "from flightdyn.aero.avl import AvlSession, lightplane; "
            "print(AvlSession(lightplane()).coefficients(0.05)['CL'])")
    env = dict(os.environ, PYTHONPATH=tempfile.gettempdir())
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    ref = AvlSession(LIGHTPLANE_AVL).coefficients(0.05)["CL"]
    assert float(out.stdout) == pytest.approx(ref, rel=1e-12)
