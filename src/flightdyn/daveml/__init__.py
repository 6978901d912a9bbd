"""DAVE-ML (AIAA S-119) models: read a file, lower it to a flat program, run it in the
flight kernels, and verify it against the file's own check data (docs/daveml.md).

    >>> model = read_daveml("F16_aero.dml")          # doctest: +SKIP
    >>> run_checks(model).ok                          # doctest: +SKIP
    True
"""

_LAZY = {"DaveModel": "model", "read_daveml": "model", "CheckReport": "program",
         "Program": "program", "run_checks": "program"}


def __getattr__(name):
    """The reader and the program on first use: the flight kernels import
    :mod:`flightdyn.daveml.kernel` alone, without the XML reader (start-up time)."""
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value


__all__ = ["CheckReport", "DaveModel", "Program", "read_daveml", "run_checks"]
