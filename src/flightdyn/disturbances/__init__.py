"""The air the aircraft flies in: non-standard temperature, steady wind, wind shear,
discrete gusts and Dryden / von Karman turbulence (docs/disturbances.md).

``load_disturbances(path)`` reads a disturbance file; :func:`air_block` packs it for the
kernels, which evaluate it with :mod:`.kernels`.
"""

from .filters import FormingFilter, dryden_psd, forming_filter, von_karman_psd
from .loader import embedded_or_file, load_disturbances, parse_disturbances
from .model import STILL_AIR, Disturbances, Gust, Shear, Turbulence, Wind
from .pack import ResolvedTurbulence, air_block, resolve_turbulence

__all__ = ["Disturbances", "FormingFilter", "Gust", "ResolvedTurbulence", "STILL_AIR",
           "Shear", "Turbulence", "Wind", "air_block", "dryden_psd", "embedded_or_file",
           "forming_filter", "load_disturbances", "parse_disturbances", "resolve_turbulence",
           "von_karman_psd"]
