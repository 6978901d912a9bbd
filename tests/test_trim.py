"""Trim: level, climb, turn; residuals; independent solves; staying trimmed."""

import math

import numpy as np
import pytest
from scipy.optimize import fsolve

import flightdyn as fd
from flightdyn.atmosphere import G0, isa
from flightdyn.simulate import RK4, simulate
from flightdyn.units import FT

V_NAVION = 176 * FT


def _navion_level_balance(ac, vt, h):
    """Independent level-flight balance in wind axes with the model's own coefficient
    formulas: L + T sin(alpha) = W, T cos(alpha) = D, Cm = 0 (gamma = 0, wings level)."""
    k = ac.aero.get
    rho = isa(h)[2]
    qs = 0.5 * rho * vt**2 * ac.geometry.s
    a_ref = ac.aero.alpha_ref
    weight = ac.mass.mass * G0
    tmax = ac.propulsion.max_thrust

    def eqs(z):
        alpha, de, dt = z
        cl = k("CL0") + k("CL_alpha") * (alpha - a_ref) + k("CL_de") * de
        cd = k("CD0") + k("CD_alpha") * (alpha - a_ref)
        cm = k("Cm0") + k("Cm_alpha") * (alpha - a_ref) + k("Cm_de") * de
        thrust = tmax * dt
        return [qs * cl + thrust * math.sin(alpha) - weight,
                thrust * math.cos(alpha) - qs * cd, cm]

    return fsolve(eqs, [0.01, 0.0, 0.5], xtol=1e-14), weight / qs


def test_navion_level_trim_equals_independent_balance(navion):
    tp = fd.trim(navion, fd.Condition(speed=V_NAVION, altitude=0.0))
    (alpha, de, dt), cl_required = _navion_level_balance(navion, V_NAVION, 0.0)
    assert tp.alpha == pytest.approx(alpha, abs=1e-8)
    assert tp.controls[1] == pytest.approx(de, abs=1e-8)
    assert tp.controls[3] == pytest.approx(dt, abs=1e-8)
    k = navion.aero.get
    cl = k("CL0") + k("CL_alpha") * (tp.alpha - navion.aero.alpha_ref) + k("CL_de") * tp.controls[1]
    assert cl == pytest.approx(cl_required, rel=0.01)
    assert cl != pytest.approx(cl_required, rel=1e-6)     # the thrust component is really there
    assert np.max(np.abs(tp.residual)) < 1e-9
    assert tp.state[7] == pytest.approx(tp.alpha, abs=1e-12)   # level: theta = alpha
    assert abs(tp.controls[0]) < 1e-12 and abs(tp.controls[2]) < 1e-12 and abs(tp.beta) < 1e-12


def _trims(ac, v, h, climb, bank, rate):
    return {
        "level": fd.trim(ac, fd.Condition(speed=v, altitude=h)),
        "climb": fd.trim(ac, fd.Condition(speed=v, altitude=h, gamma=math.radians(climb))),
        "descent": fd.trim(ac, fd.Condition(speed=v, altitude=h, gamma=math.radians(-3.0))),
        "turn_bank": fd.trim(ac, fd.Condition(speed=v, altitude=h, bank=math.radians(bank))),
        "turn_rate": fd.trim(ac, fd.Condition(speed=v, altitude=h, turn_rate=math.radians(rate))),
    }


@pytest.mark.parametrize("name,v,h,climb,bank,rate", [("navion", V_NAVION, 500.0, 4.0, 30.0, 6.0),
                                                      ("b747", 236.06, 12192.0, 0.5, 15.0, 0.6)])
def test_every_trim_type_has_tiny_residual_and_stays_trimmed(name, v, h, climb, bank, rate,
                                                             request):
    ac = request.getfixturevalue(name)
    for kind, tp in _trims(ac, v, h, climb, bank, rate).items():
        assert np.max(np.abs(tp.residual)) < 1e-9, kind
        # a steady climb is an equilibrium only in a uniform atmosphere
        res = simulate(ac, tp, (), 60.0, integrator=RK4(dt=0.01), atmosphere="frozen", save_every=100)
        for ch in ("Vt", "alpha", "beta", "p", "q", "r"):
            drift = np.max(np.abs(res[ch] - res[ch][0]))
            assert drift < 1e-6, (kind, ch, drift)
        assert res["Vt"][0] == pytest.approx(v, rel=1e-12)
        gamma = tp.details["gamma"]
        assert np.max(np.abs(res["gamma"] - gamma)) < 1e-6, kind


def test_turn_rate_matches_bank_of_the_resultant_force(navion):
    """Coordinated level turn: horizontal specific force = Omega V and vertical = g, so the
    force's bank phi_f obeys Omega = g tan(phi_f) / V exactly; the Euler bank differs from
    phi_f only by the small alpha and beta effects (Omega = g tan(phi) cos(alpha) / V at
    beta = 0)."""
    for bank in (15.0, 30.0, 45.0, 60.0):
        tp = fd.trim(navion, fd.Condition(speed=V_NAVION, altitude=0.0, bank=math.radians(bank)))
        omega = tp.details["turn_rate"]
        xdot, aux = fd.dynamics.plant.Plant(navion).evaluate(tp.state, tp.controls)
        from flightdyn.dynamics import eom
        f_b = np.array([aux[eom.A_FX], aux[eom.A_FY], aux[eom.A_FZ]])
        phi, theta = tp.state[6], tp.state[7]
        assert abs(f_b[1]) < 1e-12                       # ball centred
        # body -> earth (psi = 0): vertical and horizontal parts of the specific force
        cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        R = np.array([[cth, sph * sth, cph * sth], [0, cph, -sph], [-sth, sph * cth, cph * cth]])
        f_e = R @ f_b
        assert -f_e[2] == pytest.approx(G0, rel=1e-9)     # vertical support = g (level)
        phi_f = math.atan2(math.hypot(f_e[0], f_e[1]), -f_e[2])
        assert omega == pytest.approx(G0 * math.tan(phi_f) / V_NAVION, rel=1e-9)
        alpha = tp.alpha
        assert omega == pytest.approx(G0 * math.tan(phi) * math.cos(alpha) / V_NAVION, rel=2e-3)
        assert omega == pytest.approx(G0 * math.tan(phi) / V_NAVION, rel=1e-2)
        assert np.linalg.norm(f_b) / G0 == pytest.approx(1 / math.cos(phi_f), rel=1e-9)


def test_turn_rate_and_bank_specifications_agree(navion):
    a = fd.trim(navion, fd.Condition(speed=V_NAVION, bank=math.radians(30.0)))
    b = fd.trim(navion, fd.Condition(speed=V_NAVION, turn_rate=a.details["turn_rate"]))
    np.testing.assert_allclose(b.state, a.state, atol=1e-10)
    np.testing.assert_allclose(b.controls, a.controls, atol=1e-10)


def test_climb_attitude_is_gamma_plus_alpha(navion):
    tp = fd.trim(navion, fd.Condition(speed=V_NAVION, gamma=math.radians(5.0)))
    assert tp.state[7] == pytest.approx(tp.alpha + math.radians(5.0), abs=1e-12)
    xdot, _ = fd.dynamics.plant.Plant(navion).evaluate(tp.state, tp.controls)
    assert xdot[11] == pytest.approx(V_NAVION * math.sin(math.radians(5.0)), rel=1e-12)


def test_trim_fails_with_the_limit_that_binds(navion):
    with pytest.raises(fd.TrimError, match=r"throttle dT = [\d.]+, outside \[0, 1\]"):
        fd.trim(navion, fd.Condition(speed=V_NAVION, gamma=math.radians(20.0)))
    slow = navion.with_changes(limits=fd.aircraft.ControlLimits(
        (-0.3, math.radians(-5.0), -0.3, 0.0), (0.3, math.radians(5.0), 0.3, 1.0)))
    with pytest.raises(fd.TrimError, match=r"elevator de = -?[\d.]+ deg, beyond its limit "
                                           r"\[-5, 5\] deg; the Cm the elevator must supply"):
        fd.trim(slow, fd.Condition(speed=30.0))


def test_glider_solves_its_glide_angle(navion):
    glider = navion.with_changes(propulsion=fd.aircraft.Propulsion())
    tp = fd.trim(glider, fd.Condition(speed=V_NAVION))
    k = navion.aero.get
    cl = k("CL0") + k("CL_alpha") * (tp.alpha - navion.aero.alpha_ref) + k("CL_de") * tp.controls[1]
    cd = k("CD0") + k("CD_alpha") * (tp.alpha - navion.aero.alpha_ref)
    assert math.tan(-tp.details["gamma"]) == pytest.approx(cd / cl, rel=1e-9)   # glide ratio
    with pytest.raises(fd.TrimError, match="no propulsion"):
        fd.trim(glider, fd.Condition(speed=V_NAVION, gamma=0.05))
