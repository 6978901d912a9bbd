"""Compiled or interpreted (issue 13, a cold `make demo`): the CLI runs a short job's
kernels as Python when compiling them would take longer than the job, and both engines give
the same results to rounding; a long or cached job runs compiled."""

import contextlib
import io
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import flightdyn as fd
from flightdyn._jit import interpreted
from flightdyn.cli import main
from flightdyn.disturbances import Disturbances, Gust
from flightdyn.disturbances.model import Turbulence
from flightdyn.engine import COMPILE_S, NUMBA_START_S, choose, python_seconds
from flightdyn.io.timehistory import read_time_history
from flightdyn.simulate import RK4
from flightdyn.units import FT

SIMULATE = ("integrators.outputs_at", "integrators.rk4_run")


def same_history(a, b, rtol=1e-9):
    """Every channel agrees to ``rtol`` of its own range (a channel that is zero in one
    engine is zero, or nearly, in the other)."""
    assert a.names == b.names and a.units == b.units
    np.testing.assert_allclose(a.time, b.time, rtol=1e-15, atol=1e-15)
    for name in a.names:
        x, y = a[name], b[name]
        scale = max(1.0, float(np.max(np.abs(y))))
        np.testing.assert_allclose(x, y, rtol=0.0, atol=rtol * scale, err_msg=name)


def same_json(a, b, rtol=1e-9, where=""):
    if isinstance(b, dict):
        assert a.keys() == b.keys(), where
        for k in b:
            same_json(a[k], b[k], rtol, f"{where}.{k}")
    elif isinstance(b, list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            same_json(x, y, rtol, f"{where}[{i}]")
    elif isinstance(b, float):
        assert a == pytest.approx(b, rel=rtol, abs=1e-12), where
    else:
        assert a == b, where


def same_modes(a, b, rtol=1e-9):
    """Eigenvalues and mode figures to ``rtol``; eigenvector components to ``rtol`` of the
    vector's largest, their phases where they are not rounding noise (modulo 360 deg)."""
    assert [m["name"] for m in a] == [m["name"] for m in b]
    for ma, mb in zip(a, b):
        same_json({k: v for k, v in ma.items() if k != "eigenvector"},
                  {k: v for k, v in mb.items() if k != "eigenvector"}, rtol, mb["name"])
        va, vb = ma["eigenvector"], mb["eigenvector"]
        assert va.keys() == vb.keys()
        big = max(c["magnitude"] for c in vb.values())
        for k, c in vb.items():
            assert va[k]["magnitude"] == pytest.approx(c["magnitude"], abs=rtol * big), k
            if c["magnitude"] > 1e-6 * big:
                turn = (va[k]["phase_deg"] - c["phase_deg"] + 180.0) % 360.0 - 180.0
                assert abs(turn) < 1e-6, (mb["name"], k)


def test_the_demo_is_the_same_interpreted_and_compiled(tmp_path):
    """Every file of `flightdyn demo` (the trim, the modes, 30 s of doublets, a 1 - cos
    gust, the yaw damper's closed loop and its margins) from the interpreted kernels equals
    the compiled kernels' to 1e-9 of each channel's range."""
    dirs = {}
    for engine in ("compiled", "python"):
        dirs[engine] = tmp_path / engine
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            assert main(["demo", "--engine", engine, "-o", str(dirs[engine])]) == 0
        dirs[engine, "text"] = out.getvalue().replace(str(dirs[engine]), "OUT")
    assert dirs["compiled", "text"] == dirs["python", "text"]      # the printed summary
    for name in ("navion_doublets.csv", "navion_gust.csv"):
        same_history(read_time_history(dirs["python"] / name),
                     read_time_history(dirs["compiled"] / name))
    same_modes(json.loads((dirs["python"] / "modes.json").read_text())["modes"],
               json.loads((dirs["compiled"] / "modes.json").read_text())["modes"])
    for name in ("trim.json", "yaw_damper_margins.json", "navion_gust.json",
                 "navion_doublets.json"):
        same_json(json.loads((dirs["python"] / name).read_text()),
                  json.loads((dirs["compiled"] / name).read_text()), where=name)


def test_turbulence_and_the_closed_loop_interpreted(navion):
    """The seeded Dryden generator (64-bit counter hashing) and the FCS interpreter give the
    compiled kernels' numbers: the same noise sequence, the same flight."""
    tp = fd.trim(navion, fd.Condition(speed=176 * FT, altitude=300.0))
    air = Disturbances(turbulence=Turbulence(model="dryden", intensity="moderate", seed=7),
                       gusts=(Gust(axis="v", amplitude=2.0, length=25.0, start=0.5),))
    fcs = fd.load_fcs("navion_yaw_damper")
    pulse = [fd.parse_signal("pulse:dr:amp=3deg,start=0.5,width=0.5")]
    runs = {}
    for engine in ("compiled", "python"):
        with interpreted() if engine == "python" else contextlib.nullcontext():
            runs[engine] = fd.simulate(navion, tp, pulse, 4.0, integrator=RK4(dt=0.01),
                                       disturbances=air, fcs=fcs, seed=3)
    assert np.std(runs["compiled"]["w_g"]) > 0.1          # there is turbulence to compare
    same_history(runs["python"], runs["compiled"])


def test_the_choice_weighs_the_job_against_compiling(navion):
    """The estimate: interpreted when its time is below numba's start-up plus compiling
    what is not cached, else compiled; asked-for engines are taken as they are."""
    steps = 3000 * 4 + 3000
    assert python_seconds(navion, steps) == pytest.approx(steps * 2.1e-4)
    long = choose("auto", SIMULATE, 10_000_000, navion)
    assert long.engine == "compiled"
    assert long.python_s == pytest.approx(2100.0)
    assert long.compiled_s <= NUMBA_START_S + len(SIMULATE) * COMPILE_S
    assert choose("python", SIMULATE, 10_000_000, navion).engine == "python"
    assert choose("compiled", SIMULATE, 10, navion).engine == "compiled"
    with pytest.raises(fd.InputError, match="--engine must be one of auto, compiled, python"):
        choose("jit", SIMULATE)


WRAPPER = """
import contextlib, io, json, sys
from flightdyn.cli import main
from flightdyn.engine import choose
import flightdyn as fd
err = io.StringIO()
with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
    code = main(sys.argv[1:])
ac = fd.load_aircraft("navion")
picks = {n: choose("auto", ("integrators.outputs_at", "integrators.rk4_run"), n, ac).engine
         for n in (400, 15_000, 2_000_000)}
print(json.dumps({"code": code, "numba": "numba" in sys.modules, "stderr": err.getvalue(),
                  "picks": picks}))
"""


def run_fresh(args, cache=None):
    env = dict(os.environ)
    if cache is not None:
        env["FLIGHTDYN_CACHE_DIR"] = str(cache)
    p = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True,
                       text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_on_a_cold_cache_a_short_simulation_runs_interpreted(tmp_path, navion):
    """A fresh process on an empty kernel cache: `flightdyn simulate` of 3 s runs the
    kernels as Python (numba never imported, no cache directory made) and writes the
    compiled run's numbers; the choice for a 2,000,000-evaluation job is to compile."""
    cache = tmp_path / "cache"
    got = run_fresh(["simulate", "navion", "--speed", "176ft/s", "--duration", "3",
                     "--input", "doublet:de:amp=2deg,start=0.5,width=1", "-o",
                     str(tmp_path / "sim")], cache)
    assert got["code"] == 0 and not got["numba"] and not cache.exists(), got
    assert got["picks"] == {"400": "python", "15000": "python", "2000000": "compiled"}
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    compiled = fd.simulate(navion, tp, [fd.parse_signal("doublet:de:amp=2deg,start=0.5,"
                                                        "width=1")], 3.0, integrator=RK4())
    same_history(read_time_history(tmp_path / "sim" / "navion.csv"), compiled)


def test_with_the_kernels_cached_a_flight_runs_compiled(tmp_path, navion):
    """Once the equations and the RK4 loop are in the cache (this process compiled them),
    a fresh process flies a 30 s simulation compiled (numba is loaded, nothing said), while
    a trim still runs interpreted: loading numba would cost it more than it takes."""
    tp = fd.trim(navion, fd.Condition(speed=176 * FT))
    fd.simulate(navion, tp, [], 0.1, integrator=RK4())           # both in the cache now
    got = run_fresh(["simulate", "navion", "--speed", "176ft/s", "--duration", "30", "-o",
                     str(tmp_path / "sim")])
    assert got["code"] == 0 and got["numba"] and got["stderr"] == "", got
    assert got["picks"]["15000"] == "compiled"
    got = run_fresh(["trim", "navion", "--speed", "176ft/s"])
    assert got["code"] == 0 and got["picks"]["400"] == "python"


def test_a_bad_engine_is_a_user_error(monkeypatch, capsys):
    monkeypatch.setenv("FLIGHTDYN_ENGINE", "fast")
    assert main(["trim", "navion", "--speed", "176ft/s"]) == 2
    assert "FLIGHTDYN_ENGINE must be one of auto, compiled, python, got 'fast'" in \
        capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        main(["trim", "navion", "--engine", "fast"])
    assert info.value.code == 2


NOTICES = """
from flightdyn import cli
kernels = ("integrators.outputs_at", "integrators.rk4_run")
cli._choose_engine(*kernels, evaluations=10**9)          # a long job: compiled
cli._choose_engine(*kernels, evaluations=10**4)          # 2.1 s of work: interpreted
cli._choose_engine(*kernels, evaluations=10**3)          # too short to mention
"""


def test_the_terminal_says_what_it_compiles_or_why_it_interprets(tmp_path):
    """On an empty cache the CLI names the entry points it is about to compile, or says
    that it runs interpreted and why (jobs of a second or more); choosing makes no cache."""
    cache = tmp_path / "cache"
    p = subprocess.run([sys.executable, "-c", NOTICES], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "FLIGHTDYN_CACHE_DIR": str(cache)})
    assert p.returncode == 0, p.stderr
    first, second = p.stderr.splitlines()
    assert first.startswith(f"flightdyn: compiling, first run only (cached in {cache}):")
    assert ("the equations of motion (trim, linearization, the outputs of simulate) "
            "(integrators.outputs_at); the RK4 loop (simulate) (integrators.rk4_run)") in first
    assert second == ("flightdyn: running the kernels interpreted, about 2.1 s for this job "
                      "(compiling the 2 entry points it needs would take a minute or more, "
                      "once; --engine compiled compiles and caches them)")
    assert not cache.exists()
