"""flightdyn: aircraft flight dynamics (nonlinear 6-DOF simulation, trim, linear models).

    >>> import flightdyn as fd
    >>> ac = fd.load_aircraft("navion")
    >>> tp = fd.trim(ac, fd.Condition(speed=53.6448, altitude=0.0))
    >>> res = fd.simulate(ac, tp, [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")], 10.0)

Every name below is imported on first use, so ``import flightdyn`` (and the command line)
does not pay for numba, scipy, matplotlib, Dask, pyarrow or optvl before it needs them.
"""

import sys
import types

from .errors import FlightdynError, InputError, SimulationError, TrimError

_LAZY = {
    # aircraft files and the aerodynamic models they load (flightdyn.aircraft, flightdyn.aero)
    "Aircraft": "aircraft", "load_aircraft": "aircraft", "validate_file": "aircraft",
    "StallModel": "aero", "TableAxis": "aero", "TableModel": "aero", "tabulate": "aero",
    # signals, trim, simulation
    "Multistep": "signals", "Pulse": "signals", "Step": "signals", "Sweep": "signals",
    "TimeSeries": "signals", "parse_signal": "signals", "Multisine": "signals",
    "MultisineSet": "signals", "design_multisines": "signals",
    "Condition": "trim", "TrimPoint": "trim", "trim": "trim",
    "Disturbances": "disturbances", "load_disturbances": "disturbances",
    "RK4": "simulate", "Adaptive": "simulate", "InitialState": "simulate",
    "SensorNoise": "simulate", "TimeHistory": "simulate", "simulate": "simulate",
    # linear models, AVL, campaigns
    "Derivatives": "linear", "LinearModel": "linear", "decoupled": "linear",
    "dimensional_derivatives": "linear", "linearize": "linear", "load_linear_model": "linear",
    "modes": "linear",
    "AvlGeometry": "aero.avl", "AvlSession": "aero.avl", "AvlModel": "aero.avl_model",
    "Campaign": "campaign", "DaskExecutor": "campaign", "load_campaign": "campaign",
    "run_campaign": "campaign", "BatchInputs": "dynamics.batch", "run_batch": "dynamics.batch",
    "EarthModel": "earth", "GeodeticStart": "simulate_round", "Scenario": "scenario",
    "load_scenario": "scenario", "run": "scenario",
    "Fcs": "fcs", "load_fcs": "fcs",
    "interpreted": "_jit",        # run the kernels as Python (docs/api.md)
}


_SUBMODULES = ("aero", "aircraft", "atmosphere", "bundled", "campaign", "disturbances",
               "dynamics", "io", "identify", "linear", "signals", "simulate", "trim", "units")


def __getattr__(name):
    import importlib
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:                  # fd.linear.to_control, fd.campaign, ...
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'flightdyn' has no attribute '{name}'")
    globals()[name] = value
    return value


class _Package(types.ModuleType):
    """``fd.trim`` and ``fd.simulate`` are the functions, as when they were imported eagerly:
    importing the submodules of the same name must not rebind them to the modules (which
    stay reachable as ``sys.modules["flightdyn.trim"]`` and by ``from flightdyn.trim import``)."""

    def __setattr__(self, name, value):
        if name in ("trim", "simulate") and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | set(_SUBMODULES))


__version__ = "0.1.0"

__all__ = ["Adaptive", "Aircraft", "Condition", "Disturbances", "FlightdynError",
           "InitialState", "InputError", "Multisine", "MultisineSet", "Multistep", "Pulse",
           "RK4", "SensorNoise", "SimulationError", "Step", "Sweep", "TimeHistory",
           "TimeSeries", "TrimError", "TrimPoint", "design_multisines", "load_aircraft",
           "load_disturbances", "parse_signal", "simulate", "trim", "validate_file",
           "interpreted",
           # linear models (flightdyn.linear)
           "Derivatives", "LinearModel", "decoupled", "dimensional_derivatives", "linearize",
           "load_linear_model", "modes",
           # aerodynamic tables and stall (flightdyn.aero)
           "StallModel", "TableAxis", "TableModel", "tabulate",
           # AVL through optvl (flightdyn.aero.avl, flightdyn.aero.avl_model)
           "AvlGeometry", "AvlModel", "AvlSession",
           # batch kernel and Monte Carlo campaigns (flightdyn.dynamics.batch, flightdyn.campaign)
           "BatchInputs", "Campaign", "DaskExecutor", "load_campaign", "run_batch",
           "run_campaign",
           # round Earth and scenario files (flightdyn.earth, flightdyn.scenario)
           "EarthModel", "GeodeticStart", "Scenario", "load_scenario", "run",
           # flight control systems (flightdyn.fcs)
           "Fcs", "load_fcs"]
