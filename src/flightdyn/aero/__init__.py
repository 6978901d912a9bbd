"""Aerodynamic models behind one contract (:mod:`flightdyn.aero.base`).

Importing this package registers each model's ``[aero] model = ...`` file loader.
"""

from ..aircraft.loader import register_aero_loader
from .base import AeroCoefficients, AeroModel, NoAero
from .derivatives import DerivativeModel, load_derivative_model

register_aero_loader("derivatives", load_derivative_model)

__all__ = ["AeroCoefficients", "AeroModel", "DerivativeModel", "NoAero"]
