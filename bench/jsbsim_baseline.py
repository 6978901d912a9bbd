"""JSBSim reference numbers for the benchmark (c172x, JSBSim 1.3.x Python bindings).

Three measurements, each a function returning a JSON-serialisable dict:

* :func:`jsbsim_steps_per_second` -- a plain Python loop of ``fdm.run()`` in
  trimmed cruise (100 kt calibrated, 3000 ft, engine running).
* :func:`jsbsim_trim_seconds` -- one full trim (``fdm.do_trim(1)``, i.e.
  ``TrimMode.FULL``) from a freshly reset initial condition.
* :func:`jsbsim_linearization_seconds` -- one ``jsbsim.FGLinearization(fdm)``
  about the trimmed cruise point (the constructor does the whole
  linearisation; the matrices are then read as numpy arrays).

Run as a script (``python bench/jsbsim_baseline.py``) to print one JSON object
on stdout. Anything JSBSim itself writes to the console goes to stderr.

Notes / pitfalls handled here:

* JSBSim 1.3.x sends its console messages (start-up banner, trim reports,
  errors) through a per-thread ``FGLogger``; ``set_debug_level(0)`` is only
  possible after ``FGFDMExec`` is built, so the banner is printed by the
  constructor unless a quiet logger is installed first. We install one for
  the duration of each measurement and restore the previous logger after.
* The bundled c172x declares ``<output>`` elements: a 10 Hz CSV file
  ``JSBout172B.csv`` (written into the output path, by default the current
  directory) and two localhost sockets. The CSV header is created at
  ``load_model`` time even if output is disabled afterwards, so the output
  path is pointed at a temporary directory that is removed afterwards. By
  default output is disabled (``fdm.disable_output()``): with it enabled the
  step loop spends a large share of its time formatting CSV (this is
  measured separately as ``steps_per_second_with_model_output``).
* ``reset_to_initial_conditions(0)`` re-opens the model's already-open CSV,
  fails ("ERROR: unable to open the file ...") and drops that output from then
  on; ``reset_to_initial_conditions(1)`` (start new output: ``_0``, ``_1``...
  suffixed files) is used instead.
* ``reset_to_initial_conditions`` zeroes the FCS commands and leaves the
  piston engine stopped, so the engine is restarted
  (``propulsion/set-running = -1``) after every reset, before trimming.
* A failed trim raises ``jsbsim.TrimFailureError`` (a ``RuntimeError``);
  the property route ``fdm['simulation/do_simple_trim'] = 1`` does the same.
"""

from __future__ import annotations

import contextlib
import json
import os
import statistics
import sys
import tempfile
import time
from typing import Any, Dict, Iterator, List, Optional

try:  # JSBSim is an optional benchmark extra.
    import jsbsim
except ImportError:  # pragma: no cover - exercised only without the extra
    jsbsim = None  # type: ignore[assignment]

AIRCRAFT = "c172x"
CRUISE_KCAS = 100.0
CRUISE_ALT_FT = 3000.0
# Initial guess for the controls before each trim (reset zeroes them anyway;
# setting them explicitly keeps every trim starting from the same point).
_INITIAL_CONTROLS = {
    "fcs/throttle-cmd-norm": 0.7,
    "fcs/mixture-cmd-norm": 1.0,
    "fcs/elevator-cmd-norm": 0.0,
    "fcs/pitch-trim-cmd-norm": 0.0,
    "fcs/aileron-cmd-norm": 0.0,
    "fcs/rudder-cmd-norm": 0.0,
}
TRIM_MODE_FULL = 1  # jsbsim.TrimMode.FULL


def _require_jsbsim() -> None:
    if jsbsim is None:
        raise RuntimeError(
            "jsbsim is not installed; install the benchmark extra "
            "(pip install jsbsim==1.3.3)"
        )


def jsbsim_version() -> Optional[str]:
    return None if jsbsim is None else getattr(jsbsim, "__version__", None)


# --------------------------------------------------------------------------
# Console silencing
# --------------------------------------------------------------------------

_QUIET_LOGGER_CLS = None


def _quiet_logger_cls():
    """A FGLogger that swallows everything but remembers ERROR/FATAL text."""
    global _QUIET_LOGGER_CLS
    if _QUIET_LOGGER_CLS is None:

        class _QuietLogger(jsbsim.FGLogger):  # type: ignore[misc, name-defined]
            def __init__(self) -> None:
                super().__init__()
                self.errors: List[str] = []
                self._level = 0
                self._buf: List[str] = []

            def set_level(self, level) -> None:
                self._level = int(level)
                self._buf = []

            def file_location(self, filename, line) -> None:
                pass

            def message(self, message) -> None:
                if self._level >= int(jsbsim.LogLevel.ERROR):
                    self._buf.append(str(message))

            def format(self, fmt) -> None:
                pass

            def flush(self) -> None:
                if self._buf:
                    text = " ".join("".join(self._buf).split())
                    if text:
                        self.errors.append(text)
                    self._buf = []

        _QUIET_LOGGER_CLS = _QuietLogger
    return _QUIET_LOGGER_CLS


@contextlib.contextmanager
def _quiet_jsbsim() -> Iterator[Any]:
    """Route JSBSim's log records to a silent logger, restoring the old one."""
    previous = jsbsim.get_logger()
    logger = _quiet_logger_cls()()
    jsbsim.set_logger(logger)
    try:
        yield logger
    finally:
        jsbsim.set_logger(previous)


@contextlib.contextmanager
def _stdout_fd_to_stderr() -> Iterator[None]:
    """Send anything written to fd 1 (e.g. by C++ code) to stderr instead."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
    finally:
        os.close(saved)


# --------------------------------------------------------------------------
# Model set-up
# --------------------------------------------------------------------------


@contextlib.contextmanager
def _c172x(model_output: bool = False) -> Iterator[Any]:
    """Yield a loaded c172x FGFDMExec with debug level 0.

    The model's output path points to a temporary directory (removed on exit)
    so the bundled <output> CSV never lands in the working directory.
    """
    _require_jsbsim()
    with tempfile.TemporaryDirectory(prefix="jsbsim_bench_") as outdir:
        # None -> the package's bundled data (aircraft/, engine/, systems/).
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.set_output_path(outdir)
        if not model_output:
            fdm.disable_output()
        if not fdm.load_model(AIRCRAFT):
            raise RuntimeError(f"JSBSim could not load {AIRCRAFT!r}")
        if not model_output:
            fdm.disable_output()
        try:
            yield fdm
        finally:
            # POSIX: the open CSV (if any) is unlinked with the directory.
            pass


def _set_cruise_ic(fdm) -> None:
    ic = {
        "ic/vc-kts": CRUISE_KCAS,
        "ic/h-sl-ft": CRUISE_ALT_FT,
        "ic/gamma-deg": 0.0,
        "ic/alpha-deg": 0.0,
        "ic/beta-deg": 0.0,
        "ic/phi-deg": 0.0,
        "ic/psi-true-deg": 0.0,
        "ic/p-rad_sec": 0.0,
        "ic/q-rad_sec": 0.0,
        "ic/r-rad_sec": 0.0,
        "ic/lat-geod-deg": 0.0,
        "ic/long-gc-deg": 0.0,
    }
    for name, value in ic.items():
        fdm[name] = value


def _reset_to_cruise(fdm, first: bool = False) -> None:
    """Apply the cruise IC (reset), restart the engine, set control guesses."""
    _set_cruise_ic(fdm)
    if first:
        fdm.run_ic()
    else:
        # Mode 1 (START_NEW_OUTPUT): with mode 0, JSBSim re-opens the model's
        # already-open CSV, logs "unable to open the file" and silently drops
        # that output for the rest of the run.
        fdm.reset_to_initial_conditions(1)
    fdm["propulsion/set-running"] = -1  # -1: all engines
    for name, value in _INITIAL_CONTROLS.items():
        fdm[name] = value


def _trim(fdm) -> None:
    fdm.do_trim(TRIM_MODE_FULL)  # raises jsbsim.TrimFailureError on failure


def _trim_point(fdm) -> Dict[str, float]:
    return {
        "vc_kts": fdm["velocities/vc-kts"],
        "h_sl_ft": fdm["position/h-sl-ft"],
        "alpha_deg": fdm["aero/alpha-deg"],
        "theta_deg": fdm["attitude/theta-deg"],
        "throttle_cmd_norm": fdm["fcs/throttle-cmd-norm"],
        "pitch_trim_cmd_norm": fdm["fcs/pitch-trim-cmd-norm"],
        "engine_rpm": fdm["propulsion/engine/engine-rpm"],
    }


def _summary(values: List[float]) -> Dict[str, float]:
    return {
        "median": statistics.median(values),
        "best": min(values),
        "max": max(values),
    }


# --------------------------------------------------------------------------
# Benchmarks
# --------------------------------------------------------------------------


def jsbsim_steps_per_second(
    duration_s: float = 2.0, repeats: int = 5, model_output: bool = False
) -> Dict[str, Any]:
    """Steps/s of a plain Python ``for`` loop over ``fdm.run()``.

    Each repeat resets to the cruise IC and trims (untimed), then times a
    fixed number of steps chosen from a short calibration run so that one
    repeat lasts about ``duration_s``.
    """
    _require_jsbsim()
    with _quiet_jsbsim() as log, _c172x(model_output=model_output) as fdm:
        _reset_to_cruise(fdm, first=True)
        _trim(fdm)
        dt = fdm.get_delta_t()
        trim_point = _trim_point(fdm)

        run = fdm.run
        # Calibration / warm-up.
        n_cal = 2000
        t0 = time.perf_counter()
        for _ in range(n_cal):
            run()
        rate = n_cal / (time.perf_counter() - t0)
        n_steps = max(1000, int(rate * duration_s))

        rates: List[float] = []
        end_state: Dict[str, float] = {}
        for _ in range(repeats):
            _reset_to_cruise(fdm)
            _trim(fdm)
            t_start = fdm.get_sim_time()
            run = fdm.run
            t0 = time.perf_counter()
            for _ in range(n_steps):
                run()
            elapsed = time.perf_counter() - t0
            rates.append(n_steps / elapsed)
            end_state = {
                "sim_seconds_per_repeat": fdm.get_sim_time() - t_start,
                "vc_kts_at_end": fdm["velocities/vc-kts"],
                "h_sl_ft_at_end": fdm["position/h-sl-ft"],
            }

        return {
            "steps_per_second_best": max(rates),
            "steps_per_second_median": statistics.median(rates),
            "steps_per_second_all": rates,
            "steps_per_repeat": n_steps,
            "repeats": repeats,
            "dt_s": dt,
            "model_output": "enabled" if model_output else "disabled",
            "trim_point": trim_point,
            "end_state_last_repeat": end_state,
            "jsbsim_errors": log.errors,
        }


def jsbsim_trim_seconds(repeats: int = 20) -> Dict[str, Any]:
    """Wall time of one full trim (``fdm.do_trim(1)``) from a reset IC.

    Every repeat re-applies the cruise IC, calls
    ``reset_to_initial_conditions(1)``, restarts the engine, sets the same
    control guesses, and times only ``do_trim``.
    """
    _require_jsbsim()
    with _quiet_jsbsim() as log, _c172x() as fdm:
        _reset_to_cruise(fdm, first=True)
        _trim(fdm)  # warm-up (also checks that trimming works)
        times: List[float] = []
        for _ in range(repeats):
            _reset_to_cruise(fdm)
            t0 = time.perf_counter()
            _trim(fdm)
            times.append(time.perf_counter() - t0)
        trim_point = _trim_point(fdm)
        out = {f"trim_seconds_{k}": v for k, v in _summary(times).items()}
        out.update(
            {
                "trim_seconds_all": times,
                "repeats": repeats,
                "api": "fdm.do_trim(1)  # TrimMode.FULL",
                "trim_completed": fdm["simulation/trim-completed"],
                "trim_point": trim_point,
                "jsbsim_errors": log.errors,
            }
        )
        return out


def jsbsim_linearization_seconds(repeats: int = 3) -> Dict[str, Any]:
    """Wall time of ``jsbsim.FGLinearization(fdm)`` about trimmed cruise.

    The constructor performs the linearisation (JSBSim's FGStateSpace finite
    differences); reading the A/B/C/D matrices afterwards is included in the
    reported time too, since the result is not usable otherwise. Trim before
    each repeat is untimed.
    """
    _require_jsbsim()
    lin_cls = getattr(jsbsim, "FGLinearization", None)
    if lin_cls is None:
        return {
            "available": False,
            "reason": (
                f"jsbsim {jsbsim_version()} Python bindings do not expose "
                "FGLinearization (no attribute jsbsim.FGLinearization)"
            ),
        }

    import numpy as np

    with _quiet_jsbsim() as log, _c172x() as fdm:
        times: List[float] = []
        info: Dict[str, Any] = {}
        for i in range(repeats):
            _reset_to_cruise(fdm, first=(i == 0))
            _trim(fdm)
            t0 = time.perf_counter()
            lin = lin_cls(fdm)
            a = np.asarray(lin.system_matrix)
            b = np.asarray(lin.input_matrix)
            c = np.asarray(lin.output_matrix)
            d = np.asarray(lin.feedforward_matrix)
            times.append(time.perf_counter() - t0)
            if i == 0:
                info = {
                    "x_names": list(lin.x_names),
                    "u_names": list(lin.u_names),
                    "y_names": list(lin.y_names),
                    "A_shape": list(a.shape),
                    "B_shape": list(b.shape),
                    "C_shape": list(c.shape),
                    "D_shape": list(d.shape),
                    "all_finite": bool(
                        all(np.isfinite(m).all() for m in (a, b, c, d))
                    ),
                }
            del lin
        out: Dict[str, Any] = {"available": True}
        out.update({f"linearization_seconds_{k}": v for k, v in _summary(times).items()})
        out.update(
            {
                "linearization_seconds_all": times,
                "repeats": repeats,
                "api": "jsbsim.FGLinearization(fdm) after fdm.do_trim(1); "
                ".system_matrix/.input_matrix/.output_matrix/.feedforward_matrix",
                "jsbsim_errors": log.errors,
            }
        )
        out.update(info)
        return out


def run_all(
    duration_s: float = 2.0,
    step_repeats: int = 5,
    trim_repeats: int = 20,
    lin_repeats: int = 3,
) -> Dict[str, Any]:
    _require_jsbsim()
    t0 = time.perf_counter()
    steps = jsbsim_steps_per_second(duration_s=duration_s, repeats=step_repeats)
    steps_out = jsbsim_steps_per_second(
        duration_s=min(1.0, duration_s), repeats=3, model_output=True
    )
    trim = jsbsim_trim_seconds(repeats=trim_repeats)
    lin = jsbsim_linearization_seconds(repeats=lin_repeats)
    return {
        "jsbsim_version": jsbsim_version(),
        "aircraft": AIRCRAFT,
        "initial_condition": {
            "vc_kts": CRUISE_KCAS,
            "h_sl_ft": CRUISE_ALT_FT,
            "engine_running": True,
            "trim_mode": "full (1)",
        },
        "dt_s": steps["dt_s"],
        "steps_per_second_best": steps["steps_per_second_best"],
        "steps_per_second_median": steps["steps_per_second_median"],
        "steps_per_second_with_model_output_best": steps_out["steps_per_second_best"],
        "steps_per_second_with_model_output_median": steps_out["steps_per_second_median"],
        "trim_seconds_median": trim["trim_seconds_median"],
        "trim_seconds_best": trim["trim_seconds_best"],
        "linearization_available": lin["available"],
        "linearization_seconds_median": lin.get("linearization_seconds_median"),
        "linearization_seconds_best": lin.get("linearization_seconds_best"),
        "linearization_unavailable_reason": lin.get("reason"),
        "details": {
            "steps": steps,
            "steps_with_model_output": steps_out,
            "trim": trim,
            "linearization": lin,
        },
        "python": sys.version.split()[0],
        "wall_seconds": time.perf_counter() - t0,
    }


def main() -> int:
    with _stdout_fd_to_stderr():
        result = run_all()
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
