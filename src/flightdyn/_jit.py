"""The one numba decorator every flight kernel uses, and where its disk cache lives.

Kernels are cached to disk with the numpy error model (division by zero gives inf/nan
instead of raising, no per-division checks).  numba invalidates a cached function only
when its own source file changes, not when a kernel it calls (in another module) does; so
the cache directory is keyed by a hash of the compute core's sources: any change to any
kernel starts a fresh cache instead of running stale machine code.  The directory is
``$FLIGHTDYN_CACHE_DIR`` or ``$XDG_CACHE_HOME/flightdyn`` (default ``~/.cache/flightdyn``),
one subfolder per source hash.

Two rules keep the machine code honest:

* the hashed directory is the only place kernels are cached: when it cannot be written
  (read-only, under a file, in /proc), the kernels compile without a persistent cache and
  one warning says so; numba's own fall-back to the package's ``__pycache__`` (keyed by
  one file's time stamp only, so it can run code compiled from other sources) is never used;
* every cache file carries a SHA-256 of its contents: a truncated, zeroed or scrambled file
  is discarded with a one-line notice and the kernel recompiled.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import sys
import tempfile
from pathlib import Path

import numba
from numba import njit
from numba.core import caching

_PACKAGE = Path(__file__).parent
_MAGIC = b"flightdyn-kernel-cache-1\n"


def _source_hash() -> str:
    """Hash of every module that defines kernels, plus dynamics/ and the atmosphere (whose
    constants the kernels compile in): the code numba compiles."""
    digest = hashlib.sha1()
    core = ("dynamics",)
    for path in sorted(_PACKAGE.rglob("*.py")):
        text = path.read_bytes()
        rel = path.relative_to(_PACKAGE)
        if (b"@kernel" in text or rel.parts[0] in core
                or rel.name in ("_jit.py", "atmosphere.py", "complex_step.py")):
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


def _unwritable(path: Path) -> str:
    """Why ``path`` cannot hold the cache ('' when it can)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError as exc:
        return exc.strerror or str(exc)
    return ""


def _say(text: str) -> None:
    print(f"flightdyn: {text}", file=sys.stderr, flush=True)


CACHE_DIR = cache_dir()
_PROBLEM = _unwritable(CACHE_DIR)
CACHE_ENABLED = not _PROBLEM
if CACHE_ENABLED:
    numba.config.CACHE_DIR = str(CACHE_DIR)
    _prune(CACHE_DIR.parent, CACHE_DIR)
else:
    _say(f"warning: the kernel cache directory {CACHE_DIR} cannot be written ({_PROBLEM}); "
         "compiling without a persistent cache (set FLIGHTDYN_CACHE_DIR to a writable "
         "directory to keep compiled kernels)")


class _Corrupt(Exception):
    pass


def _seal(payload: bytes) -> bytes:
    return _MAGIC + hashlib.sha256(payload).digest() + payload


def _unseal(raw: bytes, path: str) -> bytes:
    n = len(_MAGIC)
    payload = raw[n + 32:]
    if raw[:n] != _MAGIC or hashlib.sha256(payload).digest() != raw[n:n + 32]:
        raise _Corrupt(path)
    return payload


class _CheckedCacheFile(caching.IndexDataCacheFile):
    """numba's index and data files, each sealed with the SHA-256 of its contents."""

    def _load_index(self):
        try:
            with open(self._index_path, "rb") as f:
                raw = f.read()
        except FileNotFoundError:
            return {}
        version, stamp, overloads = pickle.loads(_unseal(raw, self._index_path))
        return overloads if (version, stamp) == (self._version, self._source_stamp) else {}

    def _save_index(self, overloads):
        payload = pickle.dumps((self._version, self._source_stamp, overloads), protocol=-1)
        with self._open_for_write(self._index_path) as f:
            f.write(_seal(payload))

    def _load_data(self, name):
        path = self._data_path(name)
        with open(path, "rb") as f:
            return pickle.loads(_unseal(f.read(), path))

    def _save_data(self, name, data):
        with self._open_for_write(self._data_path(name)) as f:
            f.write(_seal(self._dump(data)))

    def discard(self):
        """Remove this function's index and data files."""
        prefix = self._index_name[:-len(".nbi")]
        for entry in os.scandir(self._cache_path):
            if entry.name.startswith(prefix):
                Path(entry.path).unlink(missing_ok=True)


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = [caching.UserProvidedCacheLocator]     # the hashed directory only


class _KernelCache(caching.FunctionCache):
    """A FunctionCache in the hashed directory with sealed files (module docstring)."""

    _impl_class = _Impl

    def __init__(self, py_func):
        super().__init__(py_func)
        base = self._cache_file
        self._cache_file = _CheckedCacheFile(cache_path=self._cache_path,
                                             filename_base=self._impl.filename_base,
                                             source_stamp=base._source_stamp)

    def load_overload(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except Exception as exc:                   # corrupt, truncated, from another numba
            where = exc.args[0] if isinstance(exc, _Corrupt) else self._cache_file._index_path
            _say(f"notice: discarded a corrupt kernel cache file ({where}); recompiling")
            try:
                self._cache_file.discard()
            except OSError:
                pass
            return None

    def save_overload(self, sig, data):
        try:
            super().save_overload(sig, data)
        except OSError:             # the directory went away or filled up: run uncached
            pass


def _with_cache(dispatcher):
    if CACHE_ENABLED:
        try:
            dispatcher._cache = _KernelCache(dispatcher.py_func)
        except RuntimeError:        # no usable directory for this function after all
            pass
    return dispatcher


def kernel(fn=None, *, inline="never", **options):
    """``@kernel``, or ``@kernel(inline="always")`` for a hot kernel that numba inlines into
    its callers (numba IR level).  Every array argument of a compiled call costs an atomic
    reference-count increment and decrement that numba cannot prune across the call; in the
    RK4 loops these were about half of the time per step (docs/performance.md).  Other
    ``options`` (``parallel``, ``nogil``) go to numba."""
    def wrap(f):
        return _with_cache(njit(error_model="numpy", inline=inline, **options)(f))
    return wrap if fn is None else wrap(fn)
