"""The one numba decorator every flight kernel uses, and where its disk cache lives.

A kernel is compiled on its first compiled use, not when it is defined: ``@kernel`` keeps
the Python function in a :class:`Kernel`, and numba is imported (0.5-0.7 s) and its CPU
target initialised (0.6-0.7 s more) only when a kernel is first called compiled.  The same
Python function is what numba compiles and, inside :func:`interpreted`, what runs as plain
Python with numpy: one copy of the physics, two ways to execute it.  A lone trim runs it
interpreted (docs/performance.md, "Command wall time"), so it never imports numba.

numba sees a :class:`Kernel` as the dispatcher it stands for (``_numba_type_``), wherever it
is held: a module global, a module attribute, a tuple.  Compiled code never calls back into
the Python object, and a call from Python goes through ``Kernel.__call__`` to the
dispatcher (about 0.5 us more than calling the dispatcher itself, ~1 us).

Kernels are cached to disk with the numpy error model (division by zero gives inf/nan
instead of raising, no per-division checks).  numba invalidates a cached function only
when its own source file changes, not when a kernel it calls (in another module) does; so
the cache directory is keyed by a hash of the compute core's sources: any change to any
kernel starts a fresh cache instead of running stale machine code.  The directory is
``$FLIGHTDYN_CACHE_DIR`` or ``$XDG_CACHE_HOME/flightdyn`` (default ``~/.cache/flightdyn``),
one subfolder per source hash.

Two rules keep the machine code honest (:mod:`flightdyn._kernel_cache`):

* the hashed directory is the only place kernels are cached: when it cannot be written
  (read-only, under a file, in /proc), the kernels compile without a persistent cache and
  one warning says so (when the first kernel compiles); numba's own fall-back to the
  package's ``__pycache__`` (keyed by one file's time stamp only, so it can run code
  compiled from other sources) is never used;
* every cache file carries a SHA-256 of its contents: a truncated, zeroed or scrambled file
  is discarded with a one-line notice and the kernel recompiled.

The few modules that use numba directly (``prange``, a plain ``njit``) import it from here
(``from flightdyn._jit import njit, prange``), so the cache directory is set before they
decorate anything; a module that must import without numba binds ``prange`` with
:func:`bind_prange` instead.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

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
                or rel.name in ("_jit.py", "_kernel_cache.py", "atmosphere.py",
                                "complex_step.py")):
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


@functools.cache
def cache_path() -> Path:
    """The hashed cache directory of this process, found on first use (hashing the sources
    takes 10-40 ms, which a run that compiles nothing need not pay) and not created."""
    return cache_dir()


@functools.cache
def _cache_state() -> tuple[Path, str]:
    """(the hashed cache directory, why it cannot be written or ''): the module's
    ``CACHE_DIR`` and ``CACHE_ENABLED`` (which creates the directory)."""
    path = cache_path()
    return path, _unwritable(path)


_LOCK = threading.RLock()
_NUMBA = None           # the numba module, once configured (:func:`_numba`)
_HOOKS = []             # run once numba is imported, before anything compiles


class _Mode(threading.local):
    python = False          # kernels called in this thread run interpreted (the class
                            # default: a missing thread-local attribute costs ~5 us a call)


_MODE = _Mode()
_INTERPRETING = 0           # threads inside interpreted() now: 0 spares compiled calls the
                            # thread-local look-up


def on_numba_import(hook):
    """Decorator: run ``hook()`` once numba is imported, before the first compile (at once
    if it is already): where numba ``overload``s of the kernels' helper functions are
    registered (:mod:`flightdyn.complex_step`)."""
    with _LOCK:
        if _NUMBA is None:
            _HOOKS.append(hook)
        else:
            hook()
    return hook


def bind_prange(namespace: dict) -> None:
    """Bind ``prange`` in a kernel module's ``namespace`` (its ``globals()``): ``range``
    until numba is imported, numba's ``prange`` from then on, before anything compiles.  So
    a module of parallel batch kernels imports without numba, and a run that only
    interprets kernels never loads it."""
    namespace["prange"] = range

    @on_numba_import
    def _bind():
        from numba import prange
        namespace["prange"] = prange


def _numba():
    """numba, imported and pointed at the hashed cache directory (once per process)."""
    global _NUMBA
    if _NUMBA is None:
        with _LOCK:
            if _NUMBA is None:
                import numba
                where, problem = _cache_state()
                if not problem:
                    numba.config.CACHE_DIR = str(where)
                    _prune(where.parent, where)
                else:
                    _say(f"warning: the kernel cache directory {where} cannot be written "
                         f"({problem}); compiling without a persistent cache (set "
                         "FLIGHTDYN_CACHE_DIR to a writable directory to keep compiled "
                         "kernels)")
                for hook in _HOOKS:
                    hook()
                _HOOKS.clear()
                _NUMBA = numba
    return _NUMBA


def __getattr__(name):
    """``CACHE_DIR`` (the hashed directory) and ``CACHE_ENABLED`` (whether it can be
    written), found on first use; ``numba``, ``njit`` and ``prange`` for the modules that
    use numba directly, configured first (module docstring)."""
    if name == "CACHE_DIR":
        return _cache_state()[0]
    if name == "CACHE_ENABLED":
        return not _cache_state()[1]
    if name in ("numba", "njit", "prange"):
        numba = _numba()
        return numba if name == "numba" else getattr(numba, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@contextmanager
def interpreted():
    """Inside, every kernel called from Python (in this thread) runs its Python source with
    numpy instead of compiled machine code, and so do the kernels it calls: numba is neither
    imported nor asked to compile.  Floating-point errors give inf/nan silently, as numba's
    numpy error model does.  Results agree with the compiled kernels to rounding (the
    elementary functions are numpy's rather than numba's)."""
    import numpy as np
    global _INTERPRETING
    before = _MODE.python
    with _LOCK:
        _INTERPRETING += 1
    _MODE.python = True
    try:
        with np.errstate(all="ignore"):
            yield
    finally:
        _MODE.python = before
        with _LOCK:
            _INTERPRETING -= 1


class Kernel:
    """A flight kernel: the Python function (``py_func``) and, made on first compiled use,
    its numba dispatcher with the sealed disk cache (``dispatcher``).  Calling it calls the
    dispatcher, or the Python function inside :func:`interpreted`; numba types it as the
    dispatcher; other attributes (``signatures``, ``stats``, ``_cache``, ...) are the
    dispatcher's."""

    def __init__(self, fn, options):
        functools.update_wrapper(self, fn)
        self.py_func = fn
        self._options = options
        self._dispatcher = None

    @property
    def dispatcher(self):
        d = self._dispatcher
        if d is None:
            with _LOCK:
                if self._dispatcher is None:
                    njit = _numba().njit
                    self._dispatcher = _with_cache(njit(**self._options)(self.py_func))
                d = self._dispatcher
        return d

    @property
    def _numba_type_(self):
        return self.dispatcher._numba_type_

    @property
    def targetoptions(self):            # what numba's inlining pass reads
        return self.dispatcher.targetoptions

    @property
    def __call__(self):
        """What a call of the kernel calls: the dispatcher, or the Python function inside
        :func:`interpreted`.  A property, so that a compiled call costs about 0.5 us more
        than the dispatcher's own, not the 1.2 us of a Python frame that repacks the
        arguments."""
        if _INTERPRETING and _MODE.python:
            return self.py_func
        d = self._dispatcher
        return self.dispatcher if d is None else d

    def __getattr__(self, name):
        if name.startswith("__") or name in ("py_func", "_options", "_dispatcher"):
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __reduce__(self):               # pickled by reference, as functions are
        return self.__qualname__

    def __repr__(self):
        return f"<flightdyn kernel {self.__module__}.{self.__qualname__}>"


def _with_cache(dispatcher):
    if not _cache_state()[1]:
        from ._kernel_cache import KernelCache
        try:
            dispatcher._cache = KernelCache(dispatcher.py_func, _say)
        except RuntimeError:        # no usable directory for this function after all
            pass
    return dispatcher


def kernel(fn=None, *, inline="never", **options):
    """``@kernel``, or ``@kernel(inline="always")`` for a hot kernel that numba inlines into
    its callers (numba IR level).  Every array argument of a compiled call costs an atomic
    reference-count increment and decrement that numba cannot prune across the call; in the
    RK4 loops these were about half of the time per step (docs/performance.md).  Other
    ``options`` (``parallel``, ``nogil``) go to numba.  Compiled on first use (module
    docstring)."""
    def wrap(f):
        return Kernel(f, {"error_model": "numpy", "inline": inline, **options})
    return wrap if fn is None else wrap(fn)
