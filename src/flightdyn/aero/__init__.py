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
from .avl_model import STALL_DEFAULTS, AvlModel, load_avl_model
from .daveml_model import (DavemlAero, load_daveml_aero, load_daveml_mass,
                           load_daveml_propulsion)

register_aero_loader("none", NoAero.load)
# Every model accepts an [aero.stall] sub-table (off unless the file enables it).
register_aero_loader("derivatives", with_stall(load_derivative_model))
register_aero_loader("tables", with_stall(load_table_model))
# AVL has no stall: on unless [aero.stall] says otherwise (docs/avl.md).
register_aero_loader("avl", with_stall(load_avl_model, enabled=True, **STALL_DEFAULTS))
register_aero_loader("daveml", with_stall(load_daveml_aero))
# Any model that runs in the kernels accepts [aero.increments] (added to its coefficients).
register_increments_reader(load_increments)
register_model_file_reader("mass", load_daveml_mass)
register_model_file_reader("propulsion", load_daveml_propulsion)

__all__ = ["AeroCoefficients", "AeroModel", "AvlModel", "DavemlAero", "DerivativeModel", "NoAero",
           "StallModel", "TableAxis", "TableModel", "apply_stall", "tabulate", "with_stall"]
