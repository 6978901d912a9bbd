"""Aerodynamic models behind one contract (:mod:`flightdyn.aero.base`).

Importing this package registers each model's ``[aero] model = ...`` file loader.
"""

from ..aircraft.loader import (register_aero_loader, register_increments_reader,
                               register_model_file_reader)
from .base import AeroCoefficients, AeroModel, NoAero
from .derivatives import DerivativeModel, load_derivative_model
from .increments import load_increments
from .stall import StallModel, apply_stall, with_stall
from .tables import TableAxis, TableModel, load_table_model, tabulate

# AVL (optvl) and DAVE-ML (an XML reader) are imported when a file uses them: start-up time.
_LAZY = {"AvlModel": "avl_model", "STALL_DEFAULTS": "avl_model", "load_avl_model": "avl_model",
         "DavemlAero": "daveml_model", "load_daveml_aero": "daveml_model",
         "load_daveml_mass": "daveml_model", "load_daveml_propulsion": "daveml_model"}


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value


def _lazy(name):
    """A loader that imports the one it stands for on its first call."""
    def load(*args, **kwargs):
        return __getattr__(name)(*args, **kwargs)
    return load


def _load_avl(sec, context):
    # AVL has no stall: on unless [aero.stall] says otherwise (docs/avl.md).
    return with_stall(__getattr__("load_avl_model"), enabled=True,
                      **__getattr__("STALL_DEFAULTS"))(sec, context)


register_aero_loader("none", NoAero.load)
# Every model accepts an [aero.stall] sub-table (off unless the file enables it).
register_aero_loader("derivatives", with_stall(load_derivative_model))
register_aero_loader("tables", with_stall(load_table_model))
register_aero_loader("avl", _load_avl)
register_aero_loader("daveml", with_stall(_lazy("load_daveml_aero")))
# Any model that runs in the kernels accepts [aero.increments] (added to its coefficients).
register_increments_reader(load_increments)
register_model_file_reader("mass", _lazy("load_daveml_mass"))
register_model_file_reader("propulsion", _lazy("load_daveml_propulsion"))

__all__ = ["AeroCoefficients", "AeroModel", "AvlModel", "DavemlAero", "DerivativeModel", "NoAero",
           "StallModel", "TableAxis", "TableModel", "apply_stall", "tabulate", "with_stall"]
