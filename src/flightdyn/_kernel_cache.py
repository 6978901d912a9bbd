"""numba's disk cache for the kernels, in the hashed directory of :mod:`flightdyn._jit`
only, with every file sealed by the SHA-256 of its contents (that module's docstring says
why).  Imported when the first kernel is compiled, never for a run that compiles nothing."""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

from numba.core import caching

_MAGIC = b"flightdyn-kernel-cache-1\n"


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


class KernelCache(caching.FunctionCache):
    """A FunctionCache in the hashed directory with sealed files (module docstring)."""

    _impl_class = _Impl

    def __init__(self, py_func, say):
        super().__init__(py_func)
        self._say = say
        base = self._cache_file
        self._cache_file = _CheckedCacheFile(cache_path=self._cache_path,
                                             filename_base=self._impl.filename_base,
                                             source_stamp=base._source_stamp)

    def load_overload(self, sig, target_context):
        try:
            return super().load_overload(sig, target_context)
        except Exception as exc:                   # corrupt, truncated, from another numba
            where = exc.args[0] if isinstance(exc, _Corrupt) else self._cache_file._index_path
            self._say(f"notice: discarded a corrupt kernel cache file ({where}); recompiling")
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
