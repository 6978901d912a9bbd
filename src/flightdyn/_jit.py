"""The one numba decorator every flight kernel uses, and where its disk cache lives.

Kernels are cached to disk (``cache=True``) with the numpy error model (division by zero
gives inf/nan instead of raising, no per-division checks).  numba invalidates a cached
function only when its own source file changes, not when a kernel it calls (in another
module) does; so the cache directory is keyed by a hash of all of flightdyn's sources:
any change to any kernel starts a fresh cache instead of running stale machine code.
The directory is ``$FLIGHTDYN_CACHE_DIR`` or ``$XDG_CACHE_HOME/flightdyn`` (default
``~/.cache/flightdyn``), one subfolder per source hash.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
from numba import njit

_PACKAGE = Path(__file__).parent


def _source_hash() -> str:
    digest = hashlib.sha1()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    root = os.environ.get("FLIGHTDYN_CACHE_DIR")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "flightdyn"
    return Path(root) / f"kernels-{_source_hash()}"


CACHE_DIR = cache_dir()
numba.config.CACHE_DIR = str(CACHE_DIR)


def kernel(fn):
    return njit(cache=True, error_model="numpy")(fn)
