"""The interpreted trim (issue 13): the kernels' own Python source, run with numpy, trims
exactly as their compiled code does, and a lone `flightdyn trim` never imports numba."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.bundled import bundled_aircraft
from flightdyn.complex_step import arcsin, atan2, exp, power, reciprocal, sin_cos, sqrt
from flightdyn.disturbances import Disturbances
from flightdyn.disturbances.model import Wind
from flightdyn.trim import TOLERANCE, engine_for
from flightdyn.units import FT

CONDITIONS = {
    "level": dict(),
    "climb": dict(gamma=math.radians(0.5)),      # the 747 at 40,000 ft has little excess
    "bank": dict(bank=math.radians(20.0)),
    "climbing turn": dict(gamma=math.radians(0.2), turn_rate=math.radians(0.6)),
}


@pytest.fixture(scope="module")
def aircraft():
    return {name: fd.load_aircraft(bundled_aircraft()[name])
            for name in ("navion", "b747", "navion_tables")}


def assert_same_trim(a, b, rtol=1e-12):
    """State, controls and every detail agree to ~1e-12 (relative, with an absolute floor
    of 1e-12 times the vector's scale for components near zero)."""
    for x, y in ((a.state, b.state), (a.controls, b.controls)):
        np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * max(1.0, np.max(np.abs(y))))
    assert a.details.keys() == b.details.keys()
    for key, value in b.details.items():
        assert a.details[key] == pytest.approx(value, rel=rtol, abs=rtol), key
    assert np.max(np.abs(a.residual)) < TOLERANCE


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("name", ["navion", "b747", "navion_tables"])
def test_interpreted_trim_equals_the_compiled_trim(aircraft, name, condition):
    ac = aircraft[name]
    c = ac.condition
    cond = fd.Condition(speed=c.speed, altitude=c.altitude, **CONDITIONS[condition])
    compiled = fd.trim(ac, cond)
    python = fd.trim(ac, cond, engine="python")
    assert_same_trim(python, compiled)
    assert python.iterations == compiled.iterations


def test_interpreted_trim_in_wind_and_a_hot_day(aircraft):
    """The air stage (body_wind, the temperature offset) runs interpreted too."""
    air = Disturbances(temperature_offset=15.0, wind=Wind(12.0, math.radians(240.0)))
    cond = fd.Condition(speed=60.0, altitude=1500.0, bank=math.radians(20.0))
    compiled = fd.trim(aircraft["navion"], cond, disturbances=air)
    python = fd.trim(aircraft["navion"], cond, disturbances=air, engine="python")
    assert "wind_u" in compiled.details
    assert_same_trim(python, compiled)


def test_both_engines_refuse_a_trim_beyond_the_throttle_alike(aircraft):
    """The error path (the thrust available, from the thrust kernel) runs interpreted too."""
    cond = fd.Condition(speed=235.9152, altitude=12192.0, gamma=math.radians(3.0))
    messages = []
    for engine in ("compiled", "python"):
        with pytest.raises(fd.TrimError, match="needs throttle dT = 1.549") as info:
            fd.trim(aircraft["b747"], cond, engine=engine)
        messages.append(str(info.value))
    assert messages[0] == messages[1]


def test_an_unknown_engine_is_refused(aircraft):
    with pytest.raises(fd.InputError, match="trim engine must be one of compiled, python"):
        fd.trim(aircraft["navion"], fd.Condition(speed=50.0), engine="jit")


CHOICES = """
import json, flightdyn as fd
from flightdyn.trim import engine_for
print(json.dumps({n: engine_for(fd.load_aircraft(n))
                  for n in ("navion", "b747", "navion_tables", "f16")}))
"""


def test_the_command_line_trims_interpreted_except_dave_ml_programs(aircraft):
    """In a fresh process, with the equations in the kernel cache: interpreted, unless the
    aircraft file is a DAVE-ML program (loading it ran its check cases compiled, numba is
    loaded); in this process, where numba is loaded, compiled for all."""
    fd.trim(aircraft["navion"], fd.Condition(speed=60.0))        # the equations are cached
    p = subprocess.run([sys.executable, "-c", CHOICES], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout) == {"navion": "python", "b747": "python",
                                     "navion_tables": "python", "f16": "compiled"}
    assert {engine_for(ac) for ac in aircraft.values()} == {"compiled"}


@pytest.mark.parametrize("x", [0.3, 0.3 + 1e-30j, -2.0 + 3e-30j])
def test_complex_step_functions_python_forms(x):
    """Interpreted, each helper is numpy's function for real arguments, and for a complex
    step a + ib the first-order form f(a) + i b f'(a) (what numba's overloads compute)."""
    a, b = x.real, x.imag
    checks = [
        (sin_cos(x), (np.sin(a), np.cos(a)), (np.cos(a), -np.sin(a))),
        (exp(x), np.exp(a), np.exp(a)),
        (reciprocal(x), 1.0 / a, -1.0 / a**2),
        (power(abs(a) + (x - a), 1.7), abs(a) ** 1.7, 1.7 * abs(a) ** 0.7),
        (atan2(x, 0.5), np.arctan2(a, 0.5), 0.5 / (0.25 + a * a)),
    ]
    if a > 0:
        checks += [(sqrt(x), np.sqrt(a), 0.5 / np.sqrt(a)),
                   (arcsin(x), np.arcsin(a), 1.0 / np.sqrt(1.0 - a * a))]
    for got, value, slope in checks:
        got, value, slope = np.atleast_1d(got), np.atleast_1d(value), np.atleast_1d(slope)
        np.testing.assert_array_equal(np.real(got), value)
        np.testing.assert_allclose(np.imag(got), b * slope, rtol=1e-15, atol=0.0)
        assert np.iscomplexobj(got) == isinstance(x, complex)


WRAPPER = """
import contextlib, io, json, sys
from flightdyn.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(["trim", "navion", "--speed", "176ft/s", "--json"])
loaded = sorted(m for m in ("numba", "scipy", "llvmlite") if m in sys.modules)
print(json.dumps({"code": code, "loaded": loaded, "trim": json.loads(out.getvalue())}))
"""


def test_a_lone_command_line_trim_does_not_import_numba(aircraft):
    p = subprocess.run([sys.executable, "-c", WRAPPER], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0 and p.stderr == "", p.stderr
    got = json.loads(p.stdout)
    assert got["code"] in (0, None)
    assert got["loaded"] == []
    ac = aircraft["navion"]
    expected = json.loads(json.dumps(fd.trim(ac, fd.Condition(speed=176 * FT)).as_dict()))
    trim = got["trim"]
    assert trim.keys() == expected.keys()
    for key, value in expected.items():
        if isinstance(value, dict):       # the residual: both below 1e-12, not equal
            floor = 1e-12 if key == "residual" else 1e-15
            assert trim[key].keys() == value.keys()
            for k, v in value.items():
                assert trim[key][k] == (v if isinstance(v, str) or v is None else
                                        pytest.approx(v, rel=1e-12, abs=floor)), (key, k)
        else:
            assert trim[key] == (value if isinstance(value, str) else
                                 pytest.approx(value, rel=1e-12)), key
