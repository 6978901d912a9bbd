"""DAVE-ML (AIAA S-119): every bundled file's own check data through the compiled kernel,
the NESC F-16 trimmed at the F-16 package's published case-11 condition, the named errors
of bad files, and the F-16 flying identically in simulate and the batch kernel."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.aero.daveml_model import ProgramBlock
from flightdyn.bundled import DATA as BUNDLED, bundled_aircraft
from flightdyn.cli import main
from flightdyn.daveml import Program, read_daveml, run_checks
from flightdyn.daveml import kernel as dk
from flightdyn.dynamics.plant import Plant
from flightdyn.errors import InputError
from flightdyn.units import FT, SLUG

from test_batch import assert_matches, run_one

DATA = Path(__file__).parent / "data" / "daveml"
FILES = sorted(BUNDLED.glob("f16/*.dml")) + sorted(DATA.glob("*.dml"))
# Static shots per file (F16_aero.dml Mod P: 16; F16_prop.dml: 9; the others have none)
# features.dml: flightdyn's own file using every feature the reader knows (make_features.py)
SHOTS = {"F16_aero.dml": 16, "F16_prop.dml": 9, "features.dml": 7}


@pytest.fixture(scope="module")
def f16():
    return fd.load_aircraft(bundled_aircraft()["f16"])


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_every_bundled_file_passes_its_check_data(path):
    """Each static shot's outputs within the tolerance the file states (absolute)."""
    report = run_checks(read_daveml(path))
    assert len(report.shots) == SHOTS.get(path.name, 0)
    assert report.ok, report.lines()
    for shot in report.shots:
        for v in shot.values:
            assert abs(v.got - v.expected) <= v.tol


def test_f16_internal_values_agree_to_rounding():
    """F16_aero.dml also lists every intermediate variable of each shot (no tolerance
    stated): all of them agree to 1e-12."""
    model = read_daveml(BUNDLED / "f16" / "F16_aero.dml")
    program = Program(model, list(model.variables))
    n = 0
    for shot in model.checks:
        got = program.evaluate({s.name: s.value for s in shot.inputs})
        for s in shot.internal:
            assert got[model.variable(s.name).varid] == pytest.approx(s.value, abs=1e-12), \
                (shot.name, s.name)
            n += 1
    assert n == 16 * 50            # every variable of the file, in all 16 shots


# F-16 package README, Table 11 (flat Earth, 32.174 ft/s^2): 10,013 ft MSL, 565.6854 ft/s,
# CM at 25 % MAC; pitch attitude 2.6538 deg, stick 12.96 % aft, horizontal tail -3.2410 deg,
# throttle 13.9019 %.  The README does not say how its atmosphere takes the altitude; the
# NESC cases use US 1976 with geometric altitude, i.e. geopotential 10,008.2 ft here.
TRIM_H = 6356766.0 * 10013 * FT / (6356766.0 + 10013 * FT)


def test_f16_trims_to_the_published_case_11_trim(f16):
    tp = fd.trim(f16, fd.Condition(speed=565.6854 * FT, altitude=TRIM_H))
    theta, de = math.degrees(tp.state[7]), math.degrees(tp.controls[1])
    stick = -de / 25.0                          # elevator = -25 deg x stick (F16_control.dml)
    # the published digits: theta and elevator to 5e-4 deg, throttle to 0.005 % (3.6e-4
    # relative), stick to its two decimals
    assert theta == pytest.approx(2.6538, abs=5e-4)
    assert de == pytest.approx(-3.2410, abs=5e-4)
    assert 100 * tp.controls[3] == pytest.approx(13.9019, abs=5e-3)
    assert 100 * stick == pytest.approx(12.96, abs=5e-3)
    assert tp.details["alpha"] == pytest.approx(tp.state[7], abs=1e-15)
    # regression pin of this implementation (tight)
    assert theta == pytest.approx(2.654231, abs=2e-6)
    assert de == pytest.approx(-3.241182, abs=2e-6)


def test_f16_mass_properties_from_its_inertia_file(f16):
    """F16_inertia.dml: 637.1595 slug, Ixx 9,496, Iyy 55,814, Izz 63,100, Ixz 982 slug ft^2."""
    m = f16.mass
    assert m.mass == pytest.approx(637.1595 * SLUG, rel=1e-15)
    for got, want in ((m.ixx, 9496.0), (m.iyy, 55814.0), (m.izz, 63100.0), (m.ixz, 982.0)):
        assert got == pytest.approx(want * SLUG * FT**2, rel=1e-15)


def test_moments_move_from_the_reference_centre_to_the_cm(f16):
    """CM 1.132 ft ahead of the 35 % MAC reference: Cm_cm = Cm_ref + Cz dx/cbar and
    Cn_cm = Cn_ref - Cy dx/b, exactly; forces unchanged."""
    b = f16.aero.block
    at_ref = ProgramBlock(b.model, b.inputs, b.outputs, b.force_axes, b.moment_axes)
    assert b.cm_wrt_mrc == pytest.approx((1.132 * FT, 0.0, 0.0), rel=1e-15)
    args = (math.radians(7.0), math.radians(4.0), 150.0, 0.1, -0.05, 0.2, 0.02, -0.03,
            0.04, f16.geometry.b, f16.geometry.cbar, 0.9, 0.5)
    c = dk.daveml_coefficients(b._packed, 0, *args)[0]
    r = dk.daveml_coefficients(at_ref._packed, 0, *args)[0]
    dx = 1.132 * FT
    assert c[:3] == r[:3]
    assert c[4] == pytest.approx(r[4] + r[2] * dx / f16.geometry.cbar, abs=1e-15)
    assert c[5] == pytest.approx(r[5] - r[1] * dx / f16.geometry.b, abs=1e-15)
    assert c[3] == r[3]


def test_f16_controls_follow_flightdyn_sign_conventions(f16):
    """The input map flips the files' aileron (left roll) and rudder (trailing edge left):
    da > 0 rolls right (Cl > 0), dr > 0 yaws nose right (Cn > 0), de > 0 pitches down."""
    blk = f16.aero.block._packed

    def coef(da=0.0, de=0.0, dr=0.0):
        return np.array(dk.daveml_coefficients(blk, 0, 0.05, 0.0, 170.0, 0.0, 0.0, 0.0, da,
                                               de, dr, 9.144, 3.45, 0.9, 0.5)[0])

    base = coef()
    assert coef(da=0.05)[3] > base[3]
    assert coef(dr=0.05)[5] > base[5]
    assert coef(de=0.05)[4] < base[4]


def test_complex_step_goes_through_the_program(f16):
    """d(coefficients)/d(alpha) by complex step equals a central difference inside a
    table interval, and the F-16 thrust's d/d(throttle) likewise."""
    blk = f16.aero.block._packed
    rest = (0.01, 170.0, 0.02, 0.01, -0.01, 0.0, -0.05, 0.0, 9.144, 3.45, 0.9, 0.5)
    a, h = math.radians(2.6), 1e-30
    cs = np.imag(dk.daveml_coefficients(blk, 0, a + 1j * h, *(x + 0j for x in rest))[0]) / h
    d = 1e-7
    fd_ = (np.array(dk.daveml_coefficients(blk, 0, a + d, *rest)[0])
           - np.array(dk.daveml_coefficients(blk, 0, a - d, *rest)[0])) / (2 * d)
    assert np.allclose(cs, fd_, rtol=1e-6, atol=1e-9) and abs(cs[2]) > 1.0
    kp = f16.propulsion.model.block._packed
    t_cs = np.imag(dk.daveml_thrust(kp, 0, 0.9 + 0j, 170.0 + 0j, 0.3 + 1j * h)) / h
    t_fd = (dk.daveml_thrust(kp, 0, 0.9, 170.0, 0.3 + d)
            - dk.daveml_thrust(kp, 0, 0.9, 170.0, 0.3 - d)) / (2 * d)
    assert t_cs == pytest.approx(t_fd, rel=1e-7) and t_cs > 0.0


def test_f16_flies_identically_in_simulate_and_batch(f16):
    tp = fd.trim(f16, fd.Condition(speed=565.6854 * FT, altitude=TRIM_H))
    signals = ("doublet:de:amp=1deg,start=0.5,width=0.5", "pulse:dT:amp=0.2,start=1,width=1",
               "doublet:da:amp=2deg,start=2,width=0.4", "step:dr:amp=1deg,start=3")
    signals = [fd.parse_signal(s) for s in signals]
    hist = fd.simulate(f16, tp, signals, 4.0, integrator=fd.RK4(dt=0.01))
    assert_matches(run_one(f16, tp, signals, n_steps=400), hist)
    assert abs(hist["q"]).max() > math.radians(2.0)        # the inputs did something



def test_evaluations_leave_no_reference_behind(f16):
    """The real-valued block kernels and the interpreter run without reference counting,
    on arrays their callers hold (docs/performance.md, DAVE-ML aircraft).  The compiled
    equations wrap the parameter array for each call and let it go at the end: a reference
    kept (or dropped twice) inside would change its count.  After 100 real and 100 complex
    evaluations of the F-16 it is what it was, and the real evaluation is the complex
    one's real part bit for bit."""
    tp = fd.trim(f16, fd.Condition(speed=565.6854 * FT, altitude=TRIM_H))
    plant = Plant(f16)
    x, c = tp.state * 1.01, tp.controls * 1.02
    before = sys.getrefcount(plant.P)
    for _ in range(100):
        xdot, _ = plant.evaluate(x, c)
        xdot_c, _ = plant.evaluate(x.astype(complex), c.astype(complex))
    after = sys.getrefcount(plant.P)      # not inside the assert: pytest holds its operands
    assert after == before
    assert np.array_equal(xdot, xdot_c.real) and np.any(xdot != 0.0)


# -- bad files -----------------------------------------------------------------------------

HEADER = """<?xml version="1.0"?>
<DAVEfunc xmlns="http://daveml.org/2010/DAVEML">
  <fileHeader name="test"/>
  <variableDef name="angleOfAttack" varID="alpha" units="deg"><isInput/></variableDef>
"""


def write(tmp_path, body, name="bad.dml"):
    path = tmp_path / name
    path.write_text(HEADER + body + "</DAVEfunc>\n")
    return path


def line_of(path, text):
    return next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if text in ln)


def test_a_missing_variable_is_named_with_its_line(tmp_path):
    p = write(tmp_path, """  <variableDef name="x" varID="x" units="nd"><calculation>
    <math xmlns="http://www.w3.org/1998/Math/MathML"><apply><times/><ci>alpha</ci>
    <ci>gamma</ci></apply></math></calculation><isOutput/></variableDef>
""")
    with pytest.raises(InputError) as err:
        read_daveml(p)
    assert err.value.line == line_of(p, "<ci>gamma</ci>") and err.value.file == str(p)
    assert "<ci>gamma</ci>" in str(err.value) and "names no variableDef" in str(err.value)


def test_a_table_shape_that_does_not_match_its_breakpoints(tmp_path):
    p = write(tmp_path, """  <variableDef name="cl" varID="cl" units="nd"><isOutput/></variableDef>
  <breakpointDef bpID="A" units="deg"><bpVals>0, 5, 10</bpVals></breakpointDef>
  <breakpointDef bpID="B" units="deg"><bpVals>0, 1</bpVals></breakpointDef>
  <griddedTableDef gtID="T"><breakpointRefs><bpRef bpID="A"/><bpRef bpID="B"/></breakpointRefs>
    <dataTable>1, 2, 3, 4, 5</dataTable></griddedTableDef>
""")
    with pytest.raises(InputError) as err:
        read_daveml(p)
    assert err.value.line == line_of(p, "<dataTable>")
    assert "holds 5 values" in str(err.value) and "A[3] x B[2] need 6" in str(err.value)


def test_an_unsupported_mathml_element_is_named(tmp_path):
    p = write(tmp_path, """  <variableDef name="x" varID="x" units="nd"><calculation>
    <math xmlns="http://www.w3.org/1998/Math/MathML"><apply>
      <factorial/><ci>alpha</ci></apply></math></calculation><isOutput/></variableDef>
""")
    with pytest.raises(InputError) as err:
        read_daveml(p)
    assert err.value.line == line_of(p, "<factorial/>")
    assert "unsupported MathML element <factorial>" in str(err.value)


def test_a_check_data_failure_fails_the_aircraft_with_exit_2(tmp_path, capsys):
    """A wrong expected value in a copy of F16_prop.dml: loading the F-16 with it is an
    error naming the file, the shot's line, the output and both values; the CLI exits 2."""
    prop = (BUNDLED / "f16" / "F16_prop.dml").read_text()
    bad = prop.replace("<signalValue>1060.0</signalValue>", "<signalValue>1061.0</signalValue>", 1)
    assert bad != prop
    for f in ("F16_aero.dml", "F16_inertia.dml"):
        (tmp_path / f).write_text((BUNDLED / "f16" / f).read_text())
    (tmp_path / "F16_prop.dml").write_text(bad)
    toml = (BUNDLED / "f16.toml").read_text().replace('"f16/', '"')
    (tmp_path / "f16.toml").write_text(toml)
    with pytest.raises(InputError) as err:
        fd.load_aircraft(tmp_path / "f16.toml")
    assert err.value.file == str(tmp_path / "F16_prop.dml")
    assert err.value.line == line_of(tmp_path / "F16_prop.dml", "lower left corner of envelope, idle")
    assert "thrustBodyForce_X = 1060" in str(err.value) and "1061 +- 1e-05" in str(err.value)
    assert main(["validate", str(tmp_path / "f16.toml")]) == 2
    assert "checkData case 'lower left corner of envelope, idle' fails" in capsys.readouterr().err


def test_validate_reports_each_check_case(capsys):
    assert main(["validate", "f16"]) == 0
    out = capsys.readouterr().out
    assert "F16_aero.dml: 16 checkData cases" in out and "F16_prop.dml: 9 checkData cases" in out
    assert out.count(": ok (") == 25 and "FAILED" not in out


def test_an_unmapped_input_is_an_error(tmp_path):
    """An input no channel feeds and without initialValue: named, with where to map it."""
    p = write(tmp_path, """  <variableDef name="flapDeflection" varID="df" units="deg"><isInput/></variableDef>
  <variableDef name="aeroBodyForceCoefficient_Z" varID="cz" units="nd"><calculation>
    <math xmlns="http://www.w3.org/1998/Math/MathML"><apply><times/><cn>-0.1</cn>
    <apply><plus/><ci>alpha</ci><ci>df</ci></apply></apply></math></calculation>
    <isOutput/></variableDef>
""", name="flap.dml")
    (tmp_path / "ac.toml").write_text("""[aircraft]
name = "flap"
[mass]
mass = 1000.0
Ixx = 1000.0
Iyy = 2000.0
Izz = 2500.0
[geometry]
S = 10.0
b = 10.0
cbar = 1.0
[aero]
model = "daveml"
file = "flap.dml"
""")
    with pytest.raises(InputError) as err:
        fd.load_aircraft(tmp_path / "ac.toml")
    assert err.value.line == line_of(p, "flapDeflection")
    assert "'flapDeflection' (deg) is not fed" in str(err.value)
    assert "[aero.inputs]" in str(err.value)


def test_a_campaign_cg_shift_moves_the_moments(f16):
    """campaign cg.x = +0.1 m (forward): Cm gains Cz 0.1/cbar and Cn loses Cy 0.1/b, the
    forces stay (the same transfer as the derivative and table models')."""
    from flightdyn.campaign.parameters import cg_transfer
    g = f16.geometry
    moved = cg_transfer(f16.aero, (0.1, 0.0, 0.0), g.b, g.cbar)
    args = (math.radians(6.0), math.radians(3.0), 160.0, 0.1, 0.05, -0.1, 0.01, -0.02, 0.03,
            g.b, g.cbar, 0.9, 0.5)
    c = dk.daveml_coefficients(f16.aero.block._packed, 0, *args)[0]
    m = dk.daveml_coefficients(moved.block._packed, 0, *args)[0]
    assert m[:4] == c[:4]
    assert m[4] == pytest.approx(c[4] + c[2] * 0.1 / g.cbar, abs=1e-15)
    assert m[5] == pytest.approx(c[5] - c[1] * 0.1 / g.b, abs=1e-15)


def test_complex_step_through_tables_extrapolation_and_functions():
    """features.dml: exact derivatives through a 3-D table (d/dx of 1 + x + 0.1 x y + z y is
    1 + 0.1 y inside a cell), linear extrapolation beyond the breakpoints (slope 3), a held
    input (slope 0) and atan2."""
    program = Program(read_daveml(DATA / "features.dml"))
    h = 1e-30
    x, y, z = 0.5, 2.5, 0.2
    d = program.evaluate({"x": x + 1j * h, "y": y + 0j, "z": z + 0j})
    assert d["t3"].imag / h == pytest.approx(1 + 0.1 * y, rel=1e-14)
    far = program.evaluate({"x": 3.0 + 1j * h, "y": y + 0j, "z": z + 0j})
    assert far["ext"].imag / h == pytest.approx(3.0, rel=1e-14)
    assert far["clamp"].imag / h == 0.0 and far["ext"].real == pytest.approx(7.0, abs=1e-15)
    # m_atan2 = atan2(z, -x): d/dx = z / (x^2 + z^2)
    assert d["m_atan2"].imag / h == pytest.approx(z / (x * x + z * z), rel=1e-12)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_fused_instructions_compute_what_the_unfused_program_does(path, monkeypatch):
    """Fusing a producer with the multiply-add that reads it changes no value: every
    variable of the program bit for bit equal to the unfused program's, for real inputs
    and with a complex step on each input (random values around the file's check shots)."""
    model = read_daveml(path)
    fused = Program(model, list(model.variables))
    import flightdyn.daveml.program as pg
    monkeypatch.setattr(pg, "_fuse", lambda ops, data: ops)
    plain = Program(model, list(model.variables))
    if path.name == "F16_aero.dml":
        assert (len(plain.ops), len(fused.ops)) == (63, 41)
    rng = np.random.default_rng(3)
    shots = [{s.name: s.value for s in shot.inputs} for shot in model.checks] or [{}]
    names = [v.name for v in model.inputs]
    for k in range(40):
        base = shots[k % len(shots)]
        x = {n: base.get(n, 1.0) * rng.uniform(0.5, 1.5) + rng.normal(0.0, 0.5)
             for n in names}
        cases = [x] + ([{**x, names[k % len(names)]: x[names[k % len(names)]] + 1e-20j}]
                       if names else [])
        for inputs in cases:
            a, b = fused.evaluate(inputs), plain.evaluate(inputs)
            for v in a:
                same = np.array_equal(np.asarray(a[v]), np.asarray(b[v]), equal_nan=True)
                assert same, (path.name, v, a[v], b[v])
