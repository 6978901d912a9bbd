"""flightdyn: aircraft flight dynamics (nonlinear 6-DOF simulation, trim, linear models).

    >>> import flightdyn as fd
    >>> ac = fd.load_aircraft("examples/navion.toml")
    >>> tp = fd.trim(ac, fd.Condition(speed=53.6448, altitude=0.0))
    >>> res = fd.simulate(ac, tp, [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")], 10.0)
"""

from . import aero as _aero  # noqa: F401  (registers the aerodynamic model loaders)
from .aircraft import Aircraft, load_aircraft, validate_file
from .errors import FlightdynError, InputError, SimulationError, TrimError
from .signals import Multistep, Pulse, Step, Sweep, TimeSeries, parse_signal
from .simulate import RK4, Adaptive, InitialState, TimeHistory, simulate
from .trim import Condition, TrimPoint, trim

__version__ = "0.1.0"

__all__ = ["Adaptive", "Aircraft", "Condition", "FlightdynError", "InitialState", "InputError",
           "Multistep", "Pulse", "RK4", "SimulationError", "Step", "Sweep", "TimeHistory",
           "TimeSeries", "TrimError", "TrimPoint", "load_aircraft", "parse_signal", "simulate",
           "trim", "validate_file"]
