"""Trim and linearization evaluate real points in the complex-step specialization of the
equations of motion (``Plant.evaluate_point``), so a first ``trim``, ``linearize`` or
``modes`` compiles the airframe once, not twice (docs/performance.md, cold compilation).
That is only allowed because the real parts are the real evaluation bit for bit."""

import json
import subprocess
import sys

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.disturbances import Disturbances
from flightdyn.disturbances.model import Wind
from flightdyn.dynamics import eom
from flightdyn.dynamics.plant import Plant, steady_plant
from flightdyn.linear.routes import _rate_gradients

KINDS = ("navion", "navion_tables", "f16", "b747", "lightplane")   # derivatives, stall over
                                                                     # tables, DAVE-ML, ...


@pytest.mark.parametrize("name", KINDS)
def test_complex_evaluation_has_the_real_evaluation_as_its_real_part(name):
    """Random states around the trim (+-30 % and more, still air and a steady wind with a
    temperature offset): xdot and every auxiliary output equal, bit for bit, with zero
    imaginary parts; and the rate-coefficient gradients of the linearization likewise."""
    ac = fd.load_aircraft(name)
    tp = fd.trim(ac)
    rng = np.random.default_rng(7)
    air = Disturbances(wind=Wind(8.0, 1.0, 0.5), temperature_offset=10.0)
    for plant in (Plant(ac), steady_plant(ac, disturbances=air, altitude=float(tp.state[11]))):
        for _ in range(40):
            x = tp.state * (1 + 0.3 * rng.standard_normal(12)) + 0.2 * rng.standard_normal(12)
            c = tp.controls + 0.1 * rng.standard_normal(4)
            xdot, aux = plant.evaluate(x, c)
            xdot_c, aux_c = plant.evaluate(x.astype(complex), c.astype(complex))
            assert np.array_equal(xdot, xdot_c.real) and not np.any(xdot_c.imag)
            assert np.array_equal(aux, aux_c.real, equal_nan=True)
            point = plant.evaluate_point(x, c)
            assert np.array_equal(point[0], xdot) and np.array_equal(point[1], aux,
                                                                     equal_nan=True)
            real = eom.rate_coefficients(plant.P, aux[eom.A_ALPHA], aux[eom.A_BETA],
                                         aux[eom.A_VT], x[3], x[4], x[5], c[0], c[1], c[2],
                                         aux[eom.A_RHO], aux[eom.A_MACH])
            got = _rate_gradients(plant, x, c, aux)
            assert np.array_equal(got[0], real[0]) and np.array_equal(got[1], real[1])


def test_trim_and_modes_compile_the_equations_once():
    """In a fresh process: trimming and linearizing the Navion leaves one (complex)
    specialization of the equations of motion and of the rate-coefficient kernel, and
    compiles no eom.dynamics entry point."""
    code = """if True:
        import json
        import flightdyn as fd
        from flightdyn.dynamics import eom, integrators
        from flightdyn.linear import dimensional_derivatives, modes
        tp = fd.trim(fd.load_aircraft("navion"), fd.Condition(speed=53.6448))
        modes(dimensional_derivatives(tp))
        print(json.dumps({k: [str(s) for s in f.signatures] for k, f in (
            ("outputs_at", integrators.outputs_at), ("dynamics", eom.dynamics),
            ("rate_coefficients", eom.rate_coefficients))}))
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    sigs = json.loads(out.splitlines()[-1])
    assert sigs["dynamics"] == []
    assert len(sigs["outputs_at"]) == 1 and "complex128" in sigs["outputs_at"][0]
    assert len(sigs["rate_coefficients"]) == 1 and "complex128" in sigs["rate_coefficients"][0]
