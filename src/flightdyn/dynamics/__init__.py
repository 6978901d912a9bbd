"""Numba kernels of the nonlinear equations of motion, integrators and state layout."""

from pathlib import Path


def kernels_cached() -> bool:
    """Whether numba has compiled the flight kernels to its disk cache already."""
    cache = Path(__file__).parent / "__pycache__"
    return any(cache.glob("eom.dynamics-*.nbi")) and any(cache.glob("integrators.rk4_run-*.nbi"))
