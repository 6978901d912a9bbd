"""Shared fixtures: bundled aircraft and small synthetic ones."""

from pathlib import Path

import numpy as np
import pytest

import flightdyn as fd
from flightdyn.aero import DerivativeModel, NoAero
from flightdyn.aircraft import Aircraft, Geometry, MassProperties, Propulsion
from flightdyn.bundled import bundled_aircraft

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def navion():
    return fd.load_aircraft(bundled_aircraft()["navion"])


@pytest.fixture(scope="session")
def b747():
    return fd.load_aircraft(bundled_aircraft()["b747"])


def rigid_body(ixz=150.0, h_eng=40.0):
    """No aerodynamics: a rigid body with a product of inertia and a spinning rotor."""
    return Aircraft("rigid body", MassProperties(1000.0, 1200.0, 2500.0, 3100.0, ixz),
                    Geometry(16.0, 10.0, 1.6), NoAero(), Propulsion(h_eng=h_eng))


def synthetic(values=None, **kw):
    base = {"CL0": 0.3, "CL_alpha": 5.0, "CD0": 0.03, "CD_CL2": 0.05, "Cm_alpha": -1.0,
            "Cm_q": -12.0, "Cm_de": -1.2, "CL_de": 0.4, "Cm_alphadot": -4.0, "CL_alphadot": 1.5,
            "CY_beta": -0.5, "Cl_beta": -0.08, "Cn_beta": 0.1, "Cl_p": -0.45, "Cn_r": -0.15,
            "Cl_da": 0.15, "Cn_dr": 0.08, "CY_dr": -0.15, "Cl_r": 0.1, "Cn_p": -0.05,
            "CY_betadot": 0.05, "Cn_betadot": -0.01}
    base.update(values or {})
    return Aircraft("synthetic", MassProperties(1200.0, 1500.0, 3000.0, 4000.0, 120.0),
                    Geometry(16.0, 10.5, 1.55), DerivativeModel(values=base, **kw),
                    Propulsion(max_thrust=4000.0, h_eng=60.0))


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
