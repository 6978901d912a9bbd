"""AVL layer (flightdyn.aero.avl) against the real optvl/AVL: no mocks.

Checks the vortex-lattice lift slope of flat rectangular wings against Helmbold's
formula and under panel refinement, AVL's own derivatives against central differences
of the coefficients, and the frames and signs on the bundled light airplane.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from flightdyn.aero.avl import (LIGHTPLANE_AVL, LIGHTPLANE_MASS, AvlError, AvlGeometry,
                                AvlSession, lightplane, read_mass_file)
from flightdyn.errors import FlightdynError, InputError

DEG = math.pi / 180.0
COEFS = ("CL", "CD", "CY", "Cl", "Cm", "Cn")


@pytest.fixture(scope="module")
def plane() -> AvlSession:
    return AvlSession(lightplane())


def rectangular_wing(path, aspect_ratio: float, nchord: int, nspan: int):
    """A flat (no camber, no twist) rectangular wing of unit chord, as an .avl file."""
    a = aspect_ratio
    path.write_text(
        f"flat rectangular wing, aspect ratio {a}\n"
        "0.0\n"                      # Mach
        "0 0 0.0\n"                  # no symmetry assumed
        f"{a} 1.0 {a}\n"             # Sref Cref Bref
        "0.25 0.0 0.0\n"             # moment reference at the quarter chord
        "SURFACE\nWing\n"
        f"{nchord} 1.0 {nspan} 1.0\n"    # cosine spacing chordwise and spanwise
        "YDUPLICATE\n0.0\n"
        "SECTION\n0.0 0.0 0.0 1.0 0.0\n"
        f"SECTION\n0.0 {a / 2} 0.0 1.0 0.0\n")
    return path


# --------------------------------------------------------------- rectangular wings


@pytest.mark.parametrize("aspect_ratio", [4.0, 8.0, 12.0])
def test_rectangular_wing_lift_slope(tmp_path, aspect_ratio):
    helmbold = 2 * math.pi * aspect_ratio / (2 + math.sqrt(aspect_ratio**2 + 4))
    slopes = []
    for nchord, nspan in ((8, 16), (16, 32)):          # base, then both counts doubled
        path = rectangular_wing(tmp_path / f"rect_{nchord}.avl", aspect_ratio, nchord, nspan)
        d = AvlSession(path).stability_derivatives(0.0)
        assert d["CL"] == pytest.approx(0.0, abs=1e-12)      # flat plate at alpha = 0
        slopes.append(d["CL_alpha"])
    base, fine = slopes
    # AVL's lift slope sits a few per cent below Helmbold's (measured 5.7-7.0 %)
    assert 0.90 < base / helmbold < 1.0
    assert abs(base / helmbold - 1.0) < 0.08
    # converged: doubling chordwise and spanwise panels moves it by far less than 1 %
    assert abs(fine / base - 1.0) < 0.01


def test_rectangular_wing_prandtl_glauert(tmp_path):
    s = AvlSession(rectangular_wing(tmp_path / "rect.avl", 8.0, 8, 16))
    low = s.stability_derivatives(0.0, mach=0.0)["CL_alpha"]
    high = s.stability_derivatives(0.0, mach=0.5)["CL_alpha"]
    # a finite wing gains less than the 2-D factor 1/sqrt(1 - M^2) = 1.155
    assert 1.03 < high / low < 1.155
    assert s.stability_derivatives(0.0)["CL_alpha"] == pytest.approx(low, rel=1e-12)


# ---------------------------------------------------------------------- lightplane


def test_lightplane_geometry_and_mass():
    g = lightplane()
    text = LIGHTPLANE_AVL.read_text()
    assert "ORIGINAL flightdyn example geometry" in text
    assert g.sha256 == hashlib.sha256(LIGHTPLANE_AVL.read_bytes()).hexdigest()
    assert g.control_names == ("aileron", "elevator", "rudder")
    assert g.sref == pytest.approx(16.165) and 16.0 <= g.sref <= 17.0
    assert 10.0 <= g.bref <= 11.0 and 1.5 <= g.cref <= 1.6
    assert g.xyz_ref == pytest.approx((0.670, 0.0, -0.70))

    m = read_mass_file(LIGHTPLANE_MASS)
    assert m.mass == pytest.approx(1200.0)
    assert m.cg == pytest.approx(g.xyz_ref, abs=1e-4)        # the CG is the moment ref
    assert (m.g, m.rho) == (pytest.approx(9.80665), pytest.approx(1.225))
    ixx, iyy, izz = m.Ixx, m.Iyy, m.Izz
    assert 1000 < ixx < 2000 and 2000 < iyy < 4000 and 3000 < izz < 5000
    assert izz < ixx + iyy and abs(m.Ixz) < 0.1 * ixx          # physical, nearly planar
    assert np.allclose(m.inertia, m.inertia.T)

    # the same totals as AVL's own reading of the file (AVL stores the tensor elements)
    from optvl import OVLSolver
    avl = OVLSolver(geo_file=str(LIGHTPLANE_AVL), mass_file=str(LIGHTPLANE_MASS))
    assert avl.get_parameter("mass") == pytest.approx(m.mass, rel=1e-12)
    for key, value in (("Ixx", ixx), ("Iyy", iyy), ("Izz", izz), ("Izx", m.inertia[2, 0])):
        assert avl.get_parameter(key) == pytest.approx(value, rel=1e-9, abs=1e-9)
    assert [avl.get_parameter(k) for k in ("X cg", "Y cg", "Z cg")] == pytest.approx(m.cg)


def test_lightplane_signs(plane):
    d = plane.stability_derivatives(3 * DEG)
    assert 4.0 < d["CL_alpha"] < 6.0
    assert d["Cm_alpha"] < 0.0
    assert 0.10 <= d["static_margin"] <= 0.20
    assert d["static_margin"] == pytest.approx(-d["Cm_alpha"] / d["CL_alpha"], rel=1e-9)
    assert d["x_np"] == pytest.approx(plane.moment_ref[0] + d["static_margin"]
                                      * plane.geometry.cref, rel=1e-9)
    # damping in roll, pitch and yaw
    assert d["Cl_p"] < 0.0 and d["Cm_q"] < 0.0 and d["Cn_r"] < 0.0
    # weathercock stability and dihedral effect (beta > 0: wind from the right)
    assert d["Cn_beta"] > 0.0 and d["Cl_beta"] < 0.0 and d["CY_beta"] < 0.0
    # yaw rate to the right: left wing faster (roll right), fin pushed right
    assert d["Cl_r"] > 0.0 and d["CY_r"] > 0.0
    assert d["CL_q"] > 0.0

    # the same signs straight from the coefficients, in the stated axes
    base = plane.coefficients(3 * DEG)
    right_wind = plane.coefficients(3 * DEG, beta=2 * DEG)
    assert right_wind["CY"] < base["CY"] and right_wind["Cn"] > 0.0 > right_wind["Cl"]
    rolling = plane.coefficients(3 * DEG, phat=0.05)                # right wing down
    assert rolling["Cl"] < 0.0
    yawing = plane.coefficients(3 * DEG, rhat=0.05)                 # nose right
    assert yawing["Cn"] < 0.0 and yawing["Cl"] > 0.0 and yawing["CY"] > 0.0
    pitching = plane.coefficients(3 * DEG, qhat=0.02)               # nose up
    assert pitching["Cm"] < base["Cm"] and pitching["CL"] > base["CL"]


def test_body_and_stability_axes_agree(plane):
    alpha = 8 * DEG
    c = plane.coefficients(alpha, phat=0.03, rhat=-0.02,
                           controls={"aileron": 3 * DEG, "rudder": -2 * DEG})
    ca, sa = math.cos(alpha), math.sin(alpha)
    assert c["CZ_body"] < 0.0 < c["CL"]                             # lift is up: -z
    assert c["CX_body"] == pytest.approx(-c["CD"] * ca + c["CL"] * sa, abs=1e-12)
    assert c["CZ_body"] == pytest.approx(-c["CD"] * sa - c["CL"] * ca, abs=1e-12)
    assert c["CY_body"] == c["CY"]
    assert c["Cm_body"] == c["Cm"]
    assert c["Cl_body"] == pytest.approx(c["Cl"] * ca - c["Cn"] * sa, abs=1e-12)
    assert c["Cn_body"] == pytest.approx(c["Cl"] * sa + c["Cn"] * ca, abs=1e-12)


@pytest.mark.parametrize("alpha, beta, controls", [
    (2 * DEG, 0.0, {}),
    (4 * DEG, 3 * DEG, {"aileron": 2 * DEG, "elevator": -3 * DEG, "rudder": 1 * DEG}),
])
def test_avl_derivatives_match_central_differences(plane, alpha, beta, controls):
    d = plane.stability_derivatives(alpha, beta, controls)
    h = 1e-4
    variables = [("alpha", "alpha"), ("beta", "beta"), ("phat", "p"), ("qhat", "q"),
                 ("rhat", "r")] + [(n, "d:" + n) for n in plane.geometry.control_names]
    worst = 0.0
    for var, suffix in variables:
        def at(step):
            kw = dict(alpha=alpha, beta=beta, phat=0.0, qhat=0.0, rhat=0.0)
            ctl = dict(controls)
            if var in kw:
                kw[var] += step
            else:
                ctl[var] = ctl.get(var, 0.0) + step
            return plane.coefficients(**kw, controls=ctl)
        plus, minus = at(h), at(-h)
        for coef in COEFS:
            fd = (plus[coef] - minus[coef]) / (2 * h)
            avl = d[f"{coef}_{suffix}"]
            # measured: |error| <= 2e-8 (the O(h^2) truncation), 1.4e-8 relative
            assert abs(fd - avl) <= 1e-6 * max(abs(avl), 1e-2), (coef, suffix, avl, fd)
            worst = max(worst, abs(fd - avl))
    assert worst < 1e-7
    # the base coefficients come with the derivatives
    again = plane.coefficients(alpha, beta, controls=controls)
    assert {k: d[k] for k in again} == again


def test_control_derivatives_per_surface(plane):
    d = plane.stability_derivatives(3 * DEG)
    for name in ("aileron", "elevator", "rudder"):
        for coef in COEFS:
            assert f"{coef}_d:{name}" in d
    # aileron: mostly roll; lift and pitch cancel between the antisymmetric halves
    assert d["Cl_d:aileron"] > 0.1                        # + = left TE down: roll right
    assert d["Cn_d:aileron"] < 0.0                        # adverse yaw
    assert abs(d["CL_d:aileron"]) < 1e-9 and abs(d["Cm_d:aileron"]) < 1e-9
    assert abs(d["Cn_d:aileron"]) < 0.2 * abs(d["Cl_d:aileron"])
    # elevator: pitch (and lift), nothing lateral
    assert d["Cm_d:elevator"] < -0.5 and d["CL_d:elevator"] > 0.1
    for coef in ("CY", "Cl", "Cn"):
        assert abs(d[f"{coef}_d:elevator"]) < 1e-9
    # rudder: yaw and side force (+ = TE right: nose right), nothing longitudinal
    assert d["Cn_d:rudder"] > 0.02 and d["CY_d:rudder"] < -0.05
    assert d["Cl_d:rudder"] < 0.0                         # fin above the roll axis
    assert abs(d["Cl_d:rudder"]) < 0.2 * abs(d["Cn_d:rudder"])
    for coef in ("CL", "Cm"):
        assert abs(d[f"{coef}_d:rudder"]) < 1e-9
    # one deflection at a time moves only what its derivative says
    base = plane.coefficients(3 * DEG)
    rolled = plane.coefficients(3 * DEG, controls={"aileron": 1 * DEG})
    assert rolled["Cl"] - base["Cl"] == pytest.approx(d["Cl_d:aileron"] * DEG, rel=1e-3)
    # by antisymmetry lift and pitch are even in the aileron deflection
    other_way = plane.coefficients(3 * DEG, controls={"aileron": -1 * DEG})
    assert rolled["Cl"] == pytest.approx(2 * base["Cl"] - other_way["Cl"], abs=1e-12)
    for coef in ("CL", "Cm"):
        assert rolled[coef] == pytest.approx(other_way[coef], abs=1e-12)


def test_controls_do_not_leak_between_calls(plane):
    first = plane.coefficients(3 * DEG)
    plane.coefficients(3 * DEG, phat=0.1, controls={"elevator": 5 * DEG, "rudder": 5 * DEG})
    assert plane.coefficients(3 * DEG) == first


def test_errors(plane, tmp_path):
    with pytest.raises(InputError, match="did you mean 'elevator'"):
        plane.coefficients(0.0, controls={"elevatro": 0.1})
    with pytest.raises(InputError, match="finite"):
        plane.coefficients(float("nan"))
    with pytest.raises(InputError, match="mach"):
        plane.coefficients(0.0, mach=1.2)
    with pytest.raises(InputError, match="1 rad"):
        plane.coefficients(100 * DEG)                    # AVL refuses |alpha| > 1 rad
    with pytest.raises(InputError, match="rates"):
        plane.coefficients(0.0, phat=3.0)
    assert issubclass(AvlError, FlightdynError)
    assert plane.coefficients(3 * DEG)["CL"] > 0.0       # and the session still works

    bad = tmp_path / "bad.avl"
    bad.write_text("title\n0.0\n0 0 0\n1.0 1.0\n0 0 0\n")
    with pytest.raises(InputError, match="Sref Cref Bref"):
        AvlGeometry.from_file(bad)
    with pytest.raises(InputError, match="cannot read"):
        AvlGeometry.from_file(tmp_path / "missing.avl")
    empty = tmp_path / "empty.avl"
    empty.write_text("no surfaces\n0.0\n0 0 0\n4.0 1.0 4.0\n0.25 0 0\n")
    with pytest.raises(InputError, match="no lifting surface"):
        AvlSession(empty)
    ref = tmp_path / "afile.avl"
    ref.write_text(rectangular_wing(tmp_path / "w.avl", 6.0, 4, 4).read_text()
                   + "AFILE\nnot_there.dat\n")
    with pytest.raises(InputError, match="not_there.dat"):
        AvlGeometry.from_file(ref)


def test_sha256_follows_content(tmp_path):
    a = rectangular_wing(tmp_path / "a.avl", 6.0, 4, 8)
    b = rectangular_wing(tmp_path / "b.avl", 6.0, 4, 8)
    c = rectangular_wing(tmp_path / "c.avl", 6.0, 4, 10)
    ga, gb, gc = (AvlGeometry.from_file(p) for p in (a, b, c))
    assert ga.sha256 == gb.sha256 != gc.sha256
    assert (ga.sref, ga.bref, ga.cref, ga.control_names) == (6.0, 6.0, 1.0, ())


def test_moment_reference_transfer(plane):
    alpha, dx = 4 * DEG, 0.25                          # reference moved 0.25 m aft
    x, y, z = plane.geometry.xyz_ref
    aft = AvlSession(plane.geometry, moment_ref=(x + dx, y, z))
    c0, c1 = plane.coefficients(alpha), aft.coefficients(alpha)
    for key in ("CL", "CD", "CY", "CX_body", "CZ_body"):
        assert c1[key] == pytest.approx(c0[key], abs=1e-12)
    # M' = M - r x F with r = (-dx, 0, 0) in body axes (x forward), for the lattice force;
    # AVL applies the constant CDp drag at whatever the moment reference is
    cz_lattice = c0["CZ_body"] + plane.geometry.cdp * math.sin(alpha)
    assert c1["Cm_body"] == pytest.approx(c0["Cm_body"] - dx * cz_lattice / plane.geometry.cref,
                                          abs=1e-12)
    d0, d1 = plane.stability_derivatives(alpha), aft.stability_derivatives(alpha)
    ca, sa = math.cos(alpha), math.sin(alpha)
    dcz_dalpha = (-d0["CD_alpha"] * sa - (d0["CD"] - plane.geometry.cdp) * ca
                  - d0["CL_alpha"] * ca + d0["CL"] * sa)
    assert d1["Cm_alpha"] == pytest.approx(d0["Cm_alpha"] - dx * dcz_dalpha
                                           / plane.geometry.cref, abs=1e-12)
    # the neutral point barely moves (AVL defines it at the current alpha)
    assert d1["static_margin"] == pytest.approx(d0["static_margin"] - dx / plane.geometry.cref,
                                                abs=2e-3)
    assert d1["x_np"] == pytest.approx(d0["x_np"], abs=2e-3)


def test_airfoil_file_is_hashed_and_found_next_to_the_geometry(tmp_path, monkeypatch):
    # NACA 4412 coordinates, upper surface TE -> LE -> lower surface TE (Selig order)
    xs = 0.5 * (1 - np.cos(np.linspace(0.0, math.pi, 41)))
    m, p, t = 0.04, 0.4, 0.12
    yt = 5 * t * (0.2969 * np.sqrt(xs) - 0.126 * xs - 0.3516 * xs**2 + 0.2843 * xs**3
                  - 0.1015 * xs**4)
    yc = np.where(xs < p, m / p**2 * (2 * p * xs - xs**2),
                  m / (1 - p)**2 * (1 - 2 * p + 2 * p * xs - xs**2))
    upper = np.column_stack([xs, yc + yt])[::-1]
    lower = np.column_stack([xs, yc - yt])[1:]
    dat = tmp_path / "n4412.dat"
    dat.write_text("NACA 4412\n" + "\n".join(f"{a:.6f} {b:.6f}" for a, b in
                                             np.vstack([upper, lower])) + "\n")
    wing = rectangular_wing(tmp_path / "cambered.avl", 6.0, 6, 8)
    wing.write_text(wing.read_text().replace("0.0 0.0 1.0 0.0\n", "0.0 0.0 1.0 0.0\nAFILE\n"
                                             "n4412.dat\n")
                    .replace("0.0 3.0 0.0 1.0 0.0\n", "0.0 3.0 0.0 1.0 0.0\nAFILE\n"
                             "n4412.dat\n"))
    monkeypatch.chdir(tmp_path.parent)                 # AVL must still find n4412.dat
    g = AvlGeometry.from_file(wing)
    assert g.sha256 != hashlib.sha256(wing.read_bytes()).hexdigest()
    expected = hashlib.sha256(wing.read_bytes() + dat.read_bytes() * 2).hexdigest()
    assert g.sha256 == expected
    cl0 = AvlSession(g).coefficients(0.0)["CL"]
    assert 0.3 < cl0 < 0.5                             # 4 % camber: zero-lift alpha ~ -4 deg
    assert Path.cwd() == tmp_path.parent
