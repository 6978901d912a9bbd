"""The coupled descriptor model of docs/equations.md section 4, its explicit form, the primed form
and the kinematic rows."""

import math

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.aircraft import MassProperties, Sensors
from flightdyn.dynamics import eom
from flightdyn.dynamics.plant import Plant, dynamics_at
from flightdyn.linear import (Derivatives, ReferenceCondition, decoupled, descriptor_model,
                              exact_derivatives, load_linear_model)
from flightdyn.linear.compare import nonlinear_channels
from flightdyn.linear.derivatives import VARIABLES, axis_rotation
from flightdyn.units import DEG

from conftest import DATA, synthetic

STATES = ["x", "u", "y", "v", "z", "w", "phi", "p", "theta", "q", "psi", "r"]
FC9 = DATA.parent.parent / "examples" / "b747_fc9_linear.toml"


def random_set(rng, *, throttle=True, angles=False, axes="body"):
    """Every velocity, rate, acceleration and control derivative nonzero (and the flow-angle
    ones too with ``angles``), nonzero V0, W0, Theta0, Ixz and accelerometer offsets."""
    u0, v0, w0 = 60.0, 2.5, 5.0
    ref = ReferenceCondition(axes=axes, u0=u0, v0=v0, w0=w0 if axes == "body" else 0.0,
                             theta0=0.13, alpha0=math.atan2(w0, u0),
                             mass=MassProperties(1100.0, 1500.0, 3200.0, 4100.0, 210.0),
                             gravity=9.81)
    values = rng.normal(size=(6, len(VARIABLES))) * 0.3
    values[:, 6:12] *= 0.1                               # keep E well conditioned
    if not angles:
        values[:, 12:16] = 0.0
    return Derivatives(values, ref, sensors=Sensors((0.8, -0.35, 0.45), (3.1, 0.25, -0.4)),
                       has_throttle=throttle)


def spec_section4(d):
    """(41)-(50) transcribed row by row from docs/equations.md section 4 (state order x u y v z w
    phi p theta q psi r); the accelerometer at d.sensors.accelerometer (body axes = d's axes)."""
    ref, m = d.reference, d.reference.mass
    U0, V0, W0, g = ref.u0, ref.v0, ref.w0, ref.gravity
    c, s = math.cos(ref.theta0), math.sin(ref.theta0)
    xa, ya, za = d.sensors.accelerometer

    def row(f, suffix=""):
        return {k: d[f"{f}_{k}{suffix}"] for k in "uvwpqr"}

    E = np.eye(12)
    for f, state in zip("XYZLMN", "uvwpqr"):
        dots = row(f, "dot")
        E[STATES.index(state)] = [0, -dots["u"], 0, -dots["v"], 0, -dots["w"], 0, -dots["p"],
                                  0, -dots["q"], 0, -dots["r"]]
        E[STATES.index(state), STATES.index(state)] += 1.0
    E[STATES.index("p"), STATES.index("r")] -= m.ixz / m.ixx
    E[STATES.index("r"), STATES.index("p")] -= m.ixz / m.izz
    X, Y, Z, L, M, N = (row(f) for f in "XYZLMN")
    A = np.zeros((12, 12))
    for pos, vel in (("x", "u"), ("y", "v"), ("z", "w"), ("phi", "p"), ("theta", "q"),
                     ("psi", "r")):
        A[STATES.index(pos), STATES.index(vel)] = 1.0
    A[1] = [0, X["u"], 0, X["v"], 0, X["w"], 0, X["p"], -g * c, X["q"] - W0, 0, X["r"] + V0]
    A[3] = [0, Y["u"], 0, Y["v"], 0, Y["w"], g * c, Y["p"] + W0, 0, Y["q"], 0, Y["r"] - U0]
    A[5] = [0, Z["u"], 0, Z["v"], 0, Z["w"], 0, Z["p"] - V0, -g * s, Z["q"] + U0, 0, Z["r"]]
    for i, R in ((7, L), (9, M), (11, N)):
        A[i] = [0, R["u"], 0, R["v"], 0, R["w"], 0, R["p"], 0, R["q"], 0, R["r"]]
    B = np.zeros((12, 4))
    for i, f in zip((1, 3, 5, 7, 9, 11), "XYZLMN"):
        B[i] = [d[f"{f}_da"], d[f"{f}_de"], d[f"{f}_dr"], d[f"{f}_dT"]]
    C = np.zeros((9, 12))
    for k, state in enumerate("uvwpqr"):
        C[k, STATES.index(state)] = 1.0
    C[6] = [0, 0, 0, 0, 0, 0, 0, 0, g * c, W0, 0, -V0]
    C[7] = [0, 0, 0, 0, 0, 0, -g * c, -W0, 0, 0, 0, U0]
    C[8] = [0, 0, 0, 0, 0, 0, 0, V0, g * s, -U0, 0, 0]
    H = np.zeros((9, 12))
    H[6] = [0, 1, 0, 0, 0, 0, 0, 0, 0, za, 0, -ya]
    H[7] = [0, 0, 0, 1, 0, 0, 0, -za, 0, 0, 0, xa]
    H[8] = [0, 0, 0, 0, 0, 1, 0, ya, 0, -xa, 0, 0]
    return E, A, B, C, H, np.zeros((9, 4))


def test_descriptor_matrices_equal_spec_section4_entry_by_entry(rng):
    """(41)-(50), every derivative, V0, W0, Theta0, Ixz and accelerometer offset nonzero."""
    d = random_set(rng)
    model = descriptor_model(d)
    for name, want in zip("EABCHD", spec_section4(d)):
        got = getattr(model, name)
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15, err_msg=name)
    assert model.states == tuple(STATES)
    assert model.inputs == ("da", "de", "dr", "dT")
    assert model.outputs == ("u", "v", "w", "p", "q", "r", "a_x", "a_y", "a_z")
    assert model.state_units == ("m", "m/s", "m", "m/s", "m", "m/s", "rad", "rad/s", "rad",
                                 "rad/s", "rad", "rad/s")
    a = model.matrix("A")
    assert a.rows[1] == "udot" and a.columns[9] == "q" and a["udot", "q"] == model.A[1, 9]
    assert a.unit(1, 9) == "(m/s^2)/(rad/s)" and a.unit(1, 1) == "(m/s^2)/(m/s)"
    e = model.matrix("E")
    assert e.columns[11] == "rdot" and e.unit(7, 11) == "1"
    assert model.matrix("H").unit(6, 9) == "(m/s^2)/(rad/s^2)"
    assert model.matrix("B").unit(9, 3) == "rad/s^2" and model.matrix("D").rows[8] == "a_z"
    # without throttle the inputs are the document's three
    assert descriptor_model(random_set(rng, throttle=False)).inputs == ("da", "de", "dr")


def test_explicit_form_and_accelerometer_feedthrough(rng):
    """A' = E^-1 A, B' = E^-1 B, C' = C + H E^-1 A, D' = D + H E^-1 B: not zero."""
    model = descriptor_model(random_set(rng))
    ex = model.explicit()
    Ei = np.linalg.inv(model.E)
    np.testing.assert_allclose(ex.A, Ei @ model.A, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(ex.B, Ei @ model.B, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(ex.C, model.C + model.H @ Ei @ model.A, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(ex.D, model.D + model.H @ Ei @ model.B, rtol=1e-12, atol=1e-13)
    assert np.all(ex.E == np.eye(12)) and not np.any(ex.H) and ex.form == "explicit"
    assert not np.any(ex.D[:6]) and np.all(np.abs(ex.D[6:]) > 1e-6)   # only a_x, a_y, a_z
    np.testing.assert_allclose(np.sort_complex(ex.eigenvalues()),
                               np.sort_complex(model.eigenvalues()), rtol=1e-10, atol=1e-12)


def test_explicit_d_matches_hand_computed_elevator_step_and_the_nonlinear_jump(b747):
    """D'[a_z, de] by hand for the bundled 747 (Z_wdot, M_wdot nonzero): at t = 0+ the
    state is the trim, so xdot = E^-1 B de: wdot (1 - Z_wdot) = Z_de de, qdot = M_de de +
    M_wdot wdot, udot = X_de de + X_wdot wdot, a_z = wdot - x_a qdot, a_x = udot + z_a qdot
    (x_a, z_a: the accelerometer in stability axes).  The nonlinear a_z jump agrees."""
    tp = fd.trim(b747, fd.Condition(speed=235.9, altitude=12192.0))
    d = exact_derivatives(tp)
    assert d["Z_wdot"] != 0.0 and d["M_wdot"] != 0.0 and d["Z_udot"] == pytest.approx(0, abs=1e-15)
    wdot = d["Z_de"] / (1.0 - d["Z_wdot"])
    qdot = d["M_de"] + d["M_wdot"] * wdot
    udot = d["X_de"] + d["X_wdot"] * wdot
    xa, _, za = axis_rotation(tp.alpha) @ np.array(b747.sensors.accelerometer)
    ex = descriptor_model(d).explicit()
    de = ex.inputs.index("de")
    assert ex.D[8, de] == pytest.approx(wdot - xa * qdot, rel=1e-12)
    assert ex.D[6, de] == pytest.approx(udot + za * qdot, rel=1e-12)
    assert abs(ex.D[8, de]) > 0.1 and abs(ex.D[6, de]) > 0.1     # m/s^2 per rad
    # the nonlinear model's instantaneous specific-force jump for a 0.05 deg step
    step = 0.05 * DEG
    res = fd.simulate(b747, tp, [fd.Step("de", amp=step, start=0.0)], 0.02,
                      integrator=fd.RK4(dt=0.01))
    jump = nonlinear_channels(res, tp)[0]
    assert jump[14] / step == pytest.approx(ex.D[8, de], rel=2e-4)
    assert jump[12] / step == pytest.approx(ex.D[6, de], rel=2e-3)


def test_primed_form_has_the_same_eigenvalues_and_explicit_matrices(rng):
    """Spec section 8: L', N' with no Ixz in E is the same system premultiplied."""
    d = random_set(rng)
    unprimed = descriptor_model(d)
    primed = descriptor_model(d, inertia_coupling="primed")
    p, r = STATES.index("p"), STATES.index("r")
    assert unprimed.E[p, r] != 0.0
    assert primed.E[p, r] == pytest.approx(-d.primed()["L'_rdot"], abs=1e-15)
    assert primed.A[p, STATES.index("v")] == pytest.approx(d.primed()["L'_v"], rel=1e-14)
    assert primed.B[r, 2] == pytest.approx(d.primed()["N'_dr"], rel=1e-14)
    np.testing.assert_allclose(np.sort_complex(primed.eigenvalues()),
                               np.sort_complex(unprimed.eigenvalues()), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(primed.explicit().A, unprimed.explicit().A, rtol=1e-10, atol=1e-12)


def test_fc9_unprimed_e_form_eigenvalues_equal_the_primed_tables():
    """The CR-2144 FC9 file's primed L', N' (tests/data/cr2144_...json) used with no Ixz
    coupling, against the loader's unprimed set with Ixz in E: identical eigenvalues."""
    d = load_linear_model(FC9)
    m = d.reference.mass
    assert d["L_v"] != pytest.approx(-3.05 / d.reference.vt, rel=1e-3)      # unprimed differs
    no_ixz = MassProperties(m.mass, m.ixx, m.iyy, m.izz, 0.0)
    primed_values = d.values.copy()
    primed_values[[3, 5]] = np.array([[d.primed()[f"{f}'_{k}"] for k in VARIABLES] for f in "LN"])
    primed = d.with_values(primed_values, reference=d.reference.__class__(
        **{**d.reference.__dict__, "mass": no_ixz}))
    assert primed["L_v"] * d.reference.vt == pytest.approx(-3.05, rel=1e-9)   # the table value
    for kin in ("document", "exact"):
        np.testing.assert_allclose(
            np.sort_complex(descriptor_model(primed, kinematics=kin).eigenvalues()),
            np.sort_complex(descriptor_model(d, kinematics=kin).eigenvalues()),
            rtol=1e-9, atol=1e-12)


def _kernel_jacobian(ac, tp):
    P = Plant(ac, gravity=tp.gravity).P
    jac = np.empty((12, 16))
    for j in range(16):
        x, c = tp.state.astype(complex), tp.controls.astype(complex)
        (x if j < 12 else c)[j % 12 if j < 12 else j - 12] += 1e-30j
        xdot, aux = np.empty(12, complex), np.empty(eom.N_AUX, complex)
        dynamics_at(x, c, P, xdot, aux)       # the specialization linearize compiles
        jac[:, j] = xdot.imag / 1e-30
    return jac


def test_exact_kinematics_reproduce_the_kernel_linearization_in_body_axes():
    """Climbing trim (Theta0 = alpha0 + gamma, W0 != 0) of an aircraft with Ixz, an engine
    rotor, induced drag and acceleration derivatives: the explicit body-axis model with the
    exact kinematic rows IS the kernel's complex-step Jacobian (states mapped x_e -> x,
    y_e -> y, -h -> z; the density-altitude column, outside the document's set, zeroed)."""
    ac = synthetic()
    tp = fd.trim(ac, fd.Condition(speed=55.0, altitude=500.0, gamma=4 * DEG))
    model = descriptor_model(exact_derivatives(tp, axes="body"), kinematics="exact").explicit()
    kernel_index = {"x": 9, "u": 0, "y": 10, "v": 1, "z": 11, "w": 2, "phi": 6, "p": 3,
                    "theta": 7, "q": 4, "psi": 8, "r": 5}
    perm = np.zeros((12, 12))
    for i, s in enumerate(STATES):
        perm[i, kernel_index[s]] = -1.0 if s == "z" else 1.0       # z (down) = -h
    jac = _kernel_jacobian(ac, tp)
    jac[:, 11] = 0.0
    a_kernel = perm @ jac[:, :12] @ perm.T
    b_kernel = perm @ jac[:, 12:]
    scale = np.abs(a_kernel).max(axis=1, keepdims=True)
    np.testing.assert_allclose(model.A / scale, a_kernel / scale, rtol=0, atol=1e-11)
    np.testing.assert_allclose(model.B, b_kernel, rtol=1e-9, atol=1e-12)
    doc = descriptor_model(exact_derivatives(tp, axes="body"), kinematics="document").explicit()
    assert not np.allclose(doc.A[STATES.index("psi")], a_kernel[STATES.index("psi")])


def test_stability_and_body_axes_give_the_same_modes():
    """The same physics in either axes (exact kinematics): eigenvalues equal to rounding."""
    ac = synthetic()
    tp = fd.trim(ac, fd.Condition(speed=55.0, altitude=500.0, gamma=4 * DEG))
    d = exact_derivatives(tp)
    ev = [np.sort_complex(descriptor_model(d, axes=a, kinematics="exact").eigenvalues())
          for a in ("stability", "body")]
    np.testing.assert_allclose(ev[0], ev[1], rtol=1e-9, atol=1e-12)


def test_decoupled_models_are_the_textbook_four_by_four(rng):
    d = random_set(rng, axes="stability")
    model = descriptor_model(d)
    lon = decoupled(model, "longitudinal")
    assert lon.states == ("u", "w", "q", "theta") and lon.inputs == ("de", "dT")
    sub = [STATES.index(s) for s in lon.states]
    want = np.linalg.solve(model.E[np.ix_(sub, sub)], model.A[np.ix_(sub, sub)])
    np.testing.assert_allclose(lon.A, want, rtol=1e-12, atol=1e-14)
    lat = decoupled(model, "lateral", lateral_state="beta")
    assert lat.states == ("beta", "p", "r", "phi") and lat.inputs == ("da", "dr")
    vlat = decoupled(model, "lateral")
    vt = d.reference.vt
    np.testing.assert_allclose(lat.A[0, 1:], vlat.A[0, 1:] / vt, rtol=1e-12)     # beta = v/Vt
    np.testing.assert_allclose(lat.A[1:, 0], vlat.A[1:, 0] * vt, rtol=1e-12)
    np.testing.assert_allclose(np.sort_complex(lat.eigenvalues()),
                               np.sort_complex(vlat.eigenvalues()), rtol=1e-12)


def test_flow_angle_derivatives_are_folded_not_dropped(rng):
    """A velocity-form set that also holds X_alpha (CG angles) gives the section 4 model of
    the folded set: X_w + X_alpha dalpha/dw etc., in any axes."""
    d = random_set(rng, angles=True)
    folded = d.lumped()
    assert not folded.has_angle_terms
    ref = d.reference
    uw2, den = ref.u0**2 + ref.w0**2, ref.vt**2 * math.sqrt(ref.u0**2 + ref.w0**2)
    # alpha = atan(w/u), beta = asin(v/V) at the CG, differentiated at (U0, V0, W0)
    assert folded["X_w"] == pytest.approx(d["X_w"] + d["X_alpha"] * ref.u0 / uw2
                                          - d["X_beta"] * ref.v0 * ref.w0 / den, rel=1e-12)
    assert folded["M_u"] == pytest.approx(d["M_u"] - d["M_alpha"] * ref.w0 / uw2
                                          - d["M_beta"] * ref.u0 * ref.v0 / den, rel=1e-12)
    assert folded["N_vdot"] == pytest.approx(d["N_vdot"] + d["N_betadot"] * uw2 / den, rel=1e-12)
    np.testing.assert_array_equal(descriptor_model(d).A, descriptor_model(folded).A)


def test_kinematics_option_is_checked(rng):
    with pytest.raises(ValueError, match="kinematics"):
        descriptor_model(random_set(rng), kinematics="approximate")
