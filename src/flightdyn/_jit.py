"""The one numba decorator every flight kernel uses: cached to disk, numpy error model
(division by zero gives inf/nan instead of raising, and no per-division checks)."""

from numba import njit


def kernel(fn):
    return njit(cache=True, error_model="numpy")(fn)
