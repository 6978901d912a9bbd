"""``[aero.increments]``: coefficient increments on any aerodynamic model that runs in the
kernels (docs/aircraft-format.md).

The table is a stability-derivative model (the keys and settings of ``[aero] model =
"derivatives"``, docs/equations.md section 2) whose six coefficients are added, in body
axes, to those of the ``[aero]`` model: the model update a flight-test engineer makes to a
table database, and what ``flightdyn identify`` writes for ``delta.<coefficient>``
estimates.  The equations of motion add them (``dynamics/eom.py``), so ``simulate``, trim,
linearization, the batch kernel and identification all see them.
"""

from __future__ import annotations

from .base import AeroModel
from .derivatives import DerivativeModel, load_derivative_model


def load_increments(sec, context, aero: AeroModel) -> DerivativeModel:
    """Read ``[aero.increments]`` for the model ``aero`` that the rest of ``[aero]`` loaded."""
    if sec.has("model"):
        raise sec.error("model", "[aero.increments] takes no 'model': it is a stability-"
                                 "derivative model added to the [aero] model's coefficients")
    if isinstance(aero, DerivativeModel):
        raise sec.error(None, "[aero.increments] adds to a model that is not a stability-"
                              "derivative model; with model = \"derivatives\" change its "
                              "coefficients themselves")
    if aero.kernel_kind < 0:
        raise sec.error(None, f"[aero.increments] is added in the compiled equations of "
                              f"motion; {aero.describe()} is evaluated in Python (tabulate "
                              "it to use increments)")
    return load_derivative_model(sec, context)
