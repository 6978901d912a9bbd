"""Compiled or interpreted: which engine runs a command's kernels.

Every flight kernel is one Python function that numba compiles (``@kernel``,
:mod:`flightdyn._jit`) or that runs as plain Python with numpy inside
:func:`flightdyn._jit.interpreted`: the same equations in the same order, agreeing to
rounding.  The two engines cost very differently:

* compiled, a first run on an empty kernel cache compiles the entry points it calls (a
  minute or more of CPU each on a small machine; the disk cache keeps them), and every
  run imports numba and loads the cached machine code (about 1.5 s); an evaluation of the
  equations then costs well under a microsecond;
* interpreted, nothing is compiled or loaded, and an evaluation costs about 0.2 ms for
  stability derivatives (more for tables and DAVE-ML programs, :data:`PYTHON_S`).

``"auto"`` (what the CLI does unless told otherwise) estimates both costs for the job at
hand and takes the smaller: a trim, a linearization or a short simulation on a cold cache
runs interpreted, a long one or a cached one compiled; batch runs and campaigns are always
compiled.  The estimate is in :func:`choose`; docs/performance.md ("Which engine runs")
has the measurements behind the constants.
"""

from __future__ import annotations

import sys
from contextlib import nullcontext
from dataclasses import dataclass

ENGINES = ("auto", "compiled", "python")

# Seconds per evaluation of the equations of motion run interpreted, RK4 and outputs
# included, by aerodynamic kernel kind (flightdyn.aero.kernels: none, derivatives, tables,
# DAVE-ML); a stall model adds a tenth to its inner model, a DAVE-ML thrust program its
# own cost.  30 s RK4 flights of the bundled aircraft, idle 2-core machine, 2026-12-17
# (docs/performance.md); tables: the slowest bundled one (AVL tables over alpha and beta).
PYTHON_S = {0: 2.0e-4, 1: 2.1e-4, 2: 7.5e-4, 4: 1.9e-3}
NUMBA_START_S = 1.5     # importing numba, its CPU target and the cached code of a command
COMPILE_S = 30.0        # the least one entry point has taken to compile on an empty cache
POINT_EVALUATIONS = 400  # a trim with its Jacobians, or a linearization about one


@dataclass(frozen=True)
class Choice:
    """The engine for a job (``"compiled"`` or ``"python"``), the estimates behind it
    (seconds; None when the engine was asked for) and the entry points not compiled yet."""
    engine: str
    python_s: float | None = None
    compiled_s: float | None = None
    uncached: tuple[str, ...] = ()

    def scope(self):
        """The context the job runs in: :func:`~flightdyn._jit.interpreted` or nothing."""
        if self.engine == "python":
            from ._jit import interpreted
            return interpreted()
        return nullcontext()

    def describe(self) -> str:
        """One line for the terminal: what runs how, and why ('' when there is nothing to
        say: compiled code already cached)."""
        if self.engine == "python":
            if self.python_s is None:
                return "running the kernels interpreted (--engine python)"
            if self.uncached:
                n = len(self.uncached)
                why = (f"compiling the {n} entry points it needs would take a minute or more"
                       if n > 1 else "compiling its entry point would take a minute or more")
                return (f"running the kernels interpreted, about {self.python_s:.2g} s for "
                        f"this job ({why}, once; --engine compiled compiles and caches them)")
            return (f"running the kernels interpreted, about {self.python_s:.2g} s for this "
                    "job (less than loading numba and the compiled kernels)")
        if self.uncached:
            from ._jit import cache_path
            from .dynamics import KERNELS
            todo = "; ".join(f"{KERNELS.get(n, n)} ({n})" for n in self.uncached)
            return (f"compiling, first run only (cached in {cache_path().parent}): {todo}; tens "
                    "of seconds each (docs/performance.md) ...")
        return ""


def python_seconds(aircraft, evaluations: int) -> float:
    """Estimated seconds for ``evaluations`` evaluations of the equations of ``aircraft``
    run interpreted (``aircraft=None``: stability derivatives)."""
    if aircraft is None:
        return evaluations * PYTHON_S[1]
    inner = getattr(aircraft.aero, "inner", None)
    aero = aircraft.aero if inner is None else inner
    cost = PYTHON_S.get(aero.kernel_kind, PYTHON_S[4]) * (1.0 if inner is None else 1.1)
    if aircraft.propulsion.model is not None:
        cost += PYTHON_S[4]
    return evaluations * cost


def choose(engine: str, kernels, evaluations: int = POINT_EVALUATIONS,
           aircraft=None) -> Choice:
    """The engine that runs a job calling the compiled entry points ``kernels`` (names of
    :data:`flightdyn.dynamics.KERNELS`) for about ``evaluations`` evaluations of the
    equations: ``engine`` itself unless it is ``"auto"``, then the one with the smaller
    estimated time (module docstring).  An aerodynamic model evaluated in Python (AVL in
    the loop) always runs compiled kernels around it."""
    from .errors import InputError
    if engine not in ENGINES:
        raise InputError(f"--engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    from .dynamics import uncached
    todo = tuple(uncached(tuple(kernels)))
    if engine != "auto":
        return Choice(engine, uncached=todo if engine == "compiled" else ())
    if aircraft is not None and getattr(aircraft.aero, "kernel_kind", 0) < 0:
        return Choice("compiled", uncached=todo)
    python_s = python_seconds(aircraft, evaluations)
    compiled_s = (0.0 if "numba" in sys.modules else NUMBA_START_S) + COMPILE_S * len(todo)
    pick = "python" if python_s < compiled_s else "compiled"
    return Choice(pick, python_s, compiled_s, todo)
