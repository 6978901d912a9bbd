"""The one numba decorator every flight kernel uses, and where its disk cache lives.

Kernels are cached to disk (``cache=True``) with the numpy error model (division by zero
gives inf/nan instead of raising, no per-division checks).  numba invalidates a cached
function only when its own source file changes, not when a kernel it calls (in another
module) does; so the cache directory is keyed by a hash of the compute core's sources:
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
    """Hash of every module that defines kernels, plus dynamics/ and the atmosphere (whose
    constants the kernels compile in): the code numba compiles."""
    digest = hashlib.sha1()
    core = ("dynamics",)
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        rel = path.relative_to(_PACKAGE)
        if (b"@kernel" in text or rel.parts[0] in core
                or rel.name in ("_jit.py", "atmosphere.py")):
            digest.update(path.relative_to(_PACKAGE).as_posix().encode())
            digest.update(text)
    return digest.hexdigest()[:16]


def _prune(root: Path, keep: Path, max_age_days: float = 14.0) -> None:
    """Remove kernel caches of other source versions unused for ``max_age_days``."""
    import shutil
    import time
    try:
        for old in root.glob("kernels-*"):
            if old != keep and time.time() - old.stat().st_mtime > max_age_days * 86400:
                shutil.rmtree(old, ignore_errors=True)
    except OSError:
        pass


def cache_dir() -> Path:
    root = os.environ.get("FLIGHTDYN_CACHE_DIR")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "flightdyn"
    return Path(root) / f"kernels-{_source_hash()}"


CACHE_DIR = cache_dir()
numba.config.CACHE_DIR = str(CACHE_DIR)
_prune(CACHE_DIR.parent, CACHE_DIR)


def kernel(fn=None, *, inline="never"):
    """``@kernel``, or ``@kernel(inline="always")`` for a hot kernel that numba inlines into
    its callers (numba IR level).  Every array argument of a compiled call costs an atomic
    reference-count increment and decrement that numba cannot prune across the call; in the
    RK4 loops these were about half of the time per step (docs/performance.md)."""
    if fn is None:
        return lambda f: njit(cache=True, error_model="numpy", inline=inline)(f)
    return njit(cache=True, error_model="numpy", inline=inline)(fn)
