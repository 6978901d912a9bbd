"""flightdyn benchmark against JSBSim, on this machine, in one run (``make bench``).

Measures and prints, with ratios to JSBSim 1.3.3 (c172x, ``bench/jsbsim_baseline.py``) and
to the targets of docs/performance.md:

* single-trajectory RK4 steps/s: the compiled loop ``dynamics.integrators.rk4_run`` and the
  whole ``flightdyn.simulate`` call (outputs included), Navion, dt = 0.01 s;
* batch aircraft-steps/s for N = 1, 100, 10,000, 100,000 (``dynamics.batch.run_batch``,
  all cores, plus one core for N = 10,000), with a libm-cost estimate of the per-core limit;
* the cost of Dryden turbulence with its rotational components in the batch kernel:
  aircraft-steps/s in still air and in turbulence, same aircraft, side by side;
* trim time, exact linearization time (``flightdyn.linearize``), wall time of the process
  ``flightdyn trim FILE --json`` with warm kernel caches;
* peak memory (RSS of the process tree) and runs/s of a 100,000-run summary campaign;
* identification on 30 s of 100 Hz Navion data (multisines on three surfaces): one
  output-error Gauss-Newton iteration with 10 free coefficients over the nonlinear model
  (sensitivities by complex step through the kernels), and an equation-error fit of the
  same 10 coefficients;
* start-up: ``import flightdyn`` in a fresh process (and whether it loaded numba, scipy,
  matplotlib, Dask, pyarrow or optvl), the warm ``flightdyn trim`` wall time (median of
  fresh processes, with the load average and whether the trim imported numba);
* cold compilation: with an empty kernel cache, the wall and CPU time of a first
  ``flightdyn trim``, ``modes``, ``simulate``, ``demo`` and ``montecarlo`` (the batch kernel);
* thread scaling: the batch kernel at 1 and 2 threads in the same process, with the load
  average before each, so a scaling limit can be told from a busy machine.
* the FCS in the loop (``bench/fcs_speed.py``): closed-loop batch against open-loop batch
  aircraft-steps/s in the same run, and a three-loop margins analysis;
* the DAVE-ML F-16 against the derivative Navion, side by side (``bench/daveml_f16.py``;
  target >= 50 % of the derivative model's steps/s), and the cost of its two DAVE-ML blocks
  per call, whole and with the program emptied (``bench/daveml_blocks.py``).
* the WGS-84 rotating-Earth RK4 loop beside the flat one, and each NESC check-case flown
  from its scenario file against SimuPy Flight's published times (``bench/round_earth.py``).

    python bench/run.py [--quick] [--json out/bench/results.json] [--no-jsbsim]
    python bench/run.py --identify-only
    python bench/run.py --only startup,compile,threads       # just these parts
    python bench/run.py --only turbulence [--quick]          # the turbulence cost alone

A script, not a test: it asserts nothing.  The machine may be shared; the load average at
the start is printed with the results, and every rate is the best of several repeats.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "bench"
sys.path.insert(0, str(BENCH))

TARGETS = {"single_vs_jsbsim": 30.0, "batch_steps_per_s": 2.5e6, "trim_s": 2e-3,
           "linearization_s": 1e-3, "cli_trim_s": 0.5, "import_s": 0.2,
           "cold_demo_s": 30.0, "campaign_peak_bytes": 2 * 1024**3,
           "oe_iteration_s": 0.2, "equation_error_s": 0.02}
IDENTIFY_FREE = ("CL_alpha", "CD_alpha", "Cm_alpha", "Cm_q", "Cm_de", "Cl_beta", "Cl_p",
                 "Cl_da", "Cn_beta", "Cn_r")
HEAVY = ("numba", "scipy", "matplotlib", "dask", "distributed", "pyarrow", "optvl", "control")
NAVION_SPEED = 176 * 0.3048


def best_of(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times)


# -- flightdyn ---------------------------------------------------------------------------
def navion_trim():
    import flightdyn as fd
    from flightdyn.bundled import bundled_aircraft
    ac = fd.load_aircraft(bundled_aircraft()["navion"])
    return ac, fd.trim(ac, fd.Condition(speed=NAVION_SPEED, altitude=300.0))


def single_trajectory(n_steps: int, repeats: int) -> dict:
    """rk4_run over n_steps (elevator doublet), and simulate() of the same run."""
    import flightdyn as fd
    from flightdyn.dynamics.integrators import rk4_run
    from flightdyn.dynamics.params import pack
    ac, tp = navion_trim()
    dt = 0.01
    sig = fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")
    t_k = np.arange(n_steps) * dt
    stages = np.column_stack([t_k, t_k + 0.5 * dt, t_k + dt - 1e-9 * dt]).ravel()
    controls = np.tile(tp.controls, (len(stages), 1))
    controls[:, 1] += sig.value(stages)
    P = pack(ac)
    save_every = 100
    states = np.empty((n_steps // save_every + 1, 12))
    rk4_run(tp.state, controls[:30], P, dt, 10, 1, np.empty((11, 12)), 0)       # compile
    best, med = best_of(lambda: rk4_run(tp.state, controls, P, dt, n_steps, save_every,
                                        states, 0), repeats)
    sim_steps = min(n_steps, 20_000)
    fd.simulate(ac, tp, [sig], 1.0)
    sbest, smed = best_of(lambda: fd.simulate(ac, tp, [sig], sim_steps * dt,
                                              integrator=fd.RK4(dt=dt)), repeats)
    return {"rk4_run_steps_per_s": n_steps / best, "rk4_run_steps_per_s_median": n_steps / med,
            "simulate_steps_per_s": sim_steps / sbest,
            "simulate_steps_per_s_median": sim_steps / smed,
            "rk4_run_steps": n_steps, "simulate_steps": sim_steps, "dt": dt}


def batch_rates(sizes, aircraft_steps: float, repeats: int) -> dict:
    """Aircraft-steps/s of the batch kernel: N different aircraft (dispersed mass, Cm_alpha,
    pitch rate, doublet amplitude), campaign-default tracked channels, no recording."""
    import numba
    import flightdyn as fd
    from flightdyn.campaign.inputs import build_inputs
    from flightdyn.dynamics import batch
    from flightdyn.dynamics.params import pack
    ac, tp = navion_trim()
    rng = np.random.default_rng(1)
    track = ("Vt", "alpha", "beta", "p", "q", "r", "phi", "theta", "h", "n_z")
    base = pack(ac)
    out = {"threads": numba.get_num_threads(), "runs": []}

    def problem(n, steps):
        P = np.tile(base, (n, 1))
        P[:, 0] *= rng.uniform(0.95, 1.05, n)
        x0 = np.tile(tp.state, (n, 1))
        x0[:, 4] += rng.normal(0, 0.01, n)
        sig = [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")]
        inputs = build_inputs([sig] * n, dt=0.01, n_steps=steps)
        return P, x0, np.tile(tp.controls, (n, 1)), inputs

    def go(n, steps, parallel, P, x0, c, inputs):
        batch.run_batch(P, x0, c, inputs, dt=0.01, n_steps=steps, lower=ac.limits.lower,
                        upper=ac.limits.upper, track=track, parallel=parallel)

    go(1, 2, True, *problem(1, 2))
    go(1, 2, False, *problem(1, 2))
    cases = [(n, True) for n in sizes] + [(10_000 if 10_000 in sizes else sizes[-1], False)]
    for n, parallel in cases:
        steps = int(max(20, min(100_000, aircraft_steps // n)))
        args = problem(n, steps)
        best, med = best_of(lambda: go(n, steps, parallel, *args), repeats)
        out["runs"].append({"n": n, "steps": steps, "threads": out["threads"] if parallel else 1,
                            "aircraft_steps_per_s": n * steps / best,
                            "aircraft_steps_per_s_median": n * steps / med})
    return out


def _turbulence_batches(n: int, steps: int):
    """(run(P, k, parallel), still-air P, turbulent P) of :func:`turbulence_cost`: N
    Navions, an elevator doublet, the campaign's ten tracked channels."""
    import flightdyn as fd
    from flightdyn.campaign.inputs import build_inputs
    from flightdyn.disturbances import Disturbances, Turbulence, air_block
    from flightdyn.dynamics import batch
    from flightdyn.dynamics.params import pack, with_air
    ac, tp = navion_trim()
    track = ("Vt", "alpha", "beta", "p", "q", "r", "phi", "theta", "h", "n_z")
    still = np.tile(pack(ac), (n, 1))
    air = Disturbances(turbulence=Turbulence("dryden", "moderate", rotational=True))
    rows = [with_air(pack(ac), air_block(air.with_changes(turbulence=Turbulence(
        "dryden", "moderate", rotational=True, seed=i)), speed=tp.vt, altitude=300.0,
        span=ac.geometry.b, dt=0.01)) for i in range(n)]
    turbulent = np.array(rows)
    x0 = np.tile(tp.state, (n, 1))
    c = np.tile(tp.controls, (n, 1))
    doublet = [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")]
    inputs = {(m, k): build_inputs([doublet] * m, dt=0.01, n_steps=k)
              for m, k in ((1, 2), (n, steps))}

    def go(P, k, parallel=True):
        m = P.shape[0]
        batch.run_batch(P, x0[:m], c[:m], inputs[m, k], dt=0.01, n_steps=k,
                        lower=ac.limits.lower, upper=ac.limits.upper, track=track,
                        parallel=parallel)
    go(still[:1], 2)
    go(turbulent[:1], 2)
    return go, still, turbulent


def turbulence_cost(n: int, steps: int, repeats: int) -> dict:
    """Batch aircraft-steps/s of N Navions in still air and in moderate Dryden turbulence
    with p_g, q_g, r_g (each aircraft its own seed), alternating the two so that a shared
    machine's load falls on both alike (target: turbulence costs at most 20 %).  Each rate
    is the best of ``repeats``, by the wall clock (the target's measure) and by the
    process's CPU time (all threads), which other processes' load on the machine does not
    inflate; the load average before and after says how busy the machine was."""
    import numba
    go, still, turbulent = _turbulence_batches(n, steps)

    def timed(P):
        t0, c0 = time.perf_counter(), time.process_time()
        go(P, steps)
        return time.perf_counter() - t0, time.process_time() - c0
    load_before = os.getloadavg()[0]
    t_still, t_turb = [], []
    for _ in range(repeats):
        t_still.append(timed(still))
        t_turb.append(timed(turbulent))
    rate_still, rate_turb = (n * steps / min(t[0] for t in ts) for ts in (t_still, t_turb))
    cpu_still, cpu_turb = (n * steps / min(t[1] for t in ts) for ts in (t_still, t_turb))
    return {"n": n, "steps": steps, "repeats": repeats, "threads": numba.get_num_threads(),
            "still_air_steps_per_s": rate_still, "dryden_rotational_steps_per_s": rate_turb,
            "cost": 1.0 - rate_turb / rate_still,
            "still_air_steps_per_cpu_s": cpu_still, "dryden_rotational_steps_per_cpu_s": cpu_turb,
            "cost_cpu": 1.0 - cpu_turb / cpu_still,
            "loadavg_1min_before": load_before, "loadavg_1min_after": os.getloadavg()[0]}


def turbulence_cost_one_thread(n: int, steps: int, repeats: int) -> dict:
    """:func:`turbulence_cost` on the calling thread alone (the serial batch kernel), timed
    by that thread's CPU time (``time.thread_time``), which neither other processes nor
    the scheduling of numba's threads inflate: nanoseconds per aircraft-step in still air
    and in turbulence, best of ``repeats`` alternating runs, and the cost."""
    go, still, turbulent = _turbulence_batches(n, steps)

    def timed(P):
        t0 = time.thread_time()
        go(P, steps, parallel=False)
        return (time.thread_time() - t0) / (n * steps) * 1e9
    load_before = os.getloadavg()[0]
    ns_still, ns_turb = [], []
    for _ in range(repeats):
        ns_still.append(timed(still))
        ns_turb.append(timed(turbulent))
    a, b = min(ns_still), min(ns_turb)
    return {"n": n, "steps": steps, "repeats": repeats, "still_air_ns_per_step": a,
            "dryden_rotational_ns_per_step": b, "cost_cpu": 1.0 - a / b,
            "loadavg_1min_before": load_before, "loadavg_1min_after": os.getloadavg()[0]}


def turbulence_part(quick: bool) -> dict:
    """:func:`turbulence_cost` at the sizes of ``make bench`` (N = 10,000 x 500, best of 5)."""
    return turbulence_cost(2_000 if quick else 10_000, 200 if quick else 500, 3 if quick else 5)


def _print_turbulence(tc: dict) -> None:
    print(f"  turbulence (Dryden + p_g, q_g, r_g), N = {tc['n']:,}, {tc['steps']} steps, "
          f"{tc['threads']} threads, best of {tc['repeats']}: still air "
          f"{fmt_rate(tc['still_air_steps_per_s'])}, in turbulence "
          f"{fmt_rate(tc['dryden_rotational_steps_per_s'])}: costs {100 * tc['cost']:.1f} % "
          f"(target <= 20 %); per CPU second {fmt_rate(tc['still_air_steps_per_cpu_s'])} and "
          f"{fmt_rate(tc['dryden_rotational_steps_per_cpu_s'])}: {100 * tc['cost_cpu']:.1f} %; "
          f"load average {tc['loadavg_1min_before']:.2f} -> {tc['loadavg_1min_after']:.2f}")


# Calls into the C math library per evaluation of eom.dynamics for a derivative-model
# aircraft (troposphere, thrust without density or speed exponents), read from the code:
# flight_condition once (sqrt, atan2, asin, the ISA pow, sqrt of the speed of sound), the
# cos/sin pair of alpha in the derivative kernel (stability-axis rates), theta, phi, psi,
# and sqrt(u^2 + w^2) twice (eom.flow_angle_trig, which gives the axis rotations alpha's and
# beta's sines and cosines from the velocities, and the alphadot/betadot solve).
LIBM_PER_EVAL = {"sin": 4, "cos": 4, "sqrt": 4, "atan2": 1, "asin": 1, "pow": 1}
# The same equations with each distinct transcendental evaluated once.
LIBM_PER_EVAL_DISTINCT = {"sin": 4, "cos": 4, "sqrt": 3, "atan2": 1, "asin": 1, "pow": 1}


def libm_costs() -> dict:
    """Seconds per call of each libm function in a compiled loop (throughput), on values of
    the ranges a flight kernel sees."""
    from numba import njit

    @njit(error_model="numpy")
    def run(kind, x, y):
        s = 0.0
        for i in range(x.shape[0]):
            if kind == 0:
                s += np.sin(x[i])
            elif kind == 1:
                s += np.cos(x[i])
            elif kind == 2:
                s += np.sqrt(y[i])
            elif kind == 3:
                s += np.arctan2(x[i], y[i])
            elif kind == 4:
                s += np.arctan(x[i])
            elif kind == 5:
                s += np.arcsin(x[i])
            elif kind == 6:
                s += y[i] ** 4.2558
            else:
                s += x[i]
        return s

    n = 2_000_000
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.6, 0.6, n)
    y = rng.uniform(0.8, 1.2, n)
    run(7, x[:10], y[:10])
    base, _ = best_of(lambda: run(7, x, y), 3)
    out = {}
    for k, name in enumerate(("sin", "cos", "sqrt", "atan2", "atan", "asin", "pow")):
        run(k, x[:10], y[:10])
        t, _ = best_of(lambda: run(k, x, y), 3)
        out[name] = max(t - base, 0.0) / n
    return out


def trim_time(repeats: int) -> dict:
    import flightdyn as fd
    ac, _ = navion_trim()
    cond = fd.Condition(speed=NAVION_SPEED, altitude=300.0)
    fd.trim(ac, cond)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fd.trim(ac, cond)
        times.append(time.perf_counter() - t0)
    return {"trim_s_best": min(times), "trim_s_median": statistics.median(times)}


def linearization_time(repeats: int) -> dict:
    try:
        from flightdyn import linearize
    except ImportError as exc:
        return {"available": False, "reason": f"flightdyn.linearize not importable: {exc}"}
    _, tp = navion_trim()
    linearize(tp)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        linearize(tp)
        times.append(time.perf_counter() - t0)
    return {"available": True, "api": "flightdyn.linearize(trim_point)  # descriptor, exact",
            "linearization_s_best": min(times), "linearization_s_median": statistics.median(times)}


def _flightdyn_command():
    script = Path(sys.executable).with_name("flightdyn")
    return [str(script)] if script.exists() else [sys.executable, "-m", "flightdyn.cli"]


_LOADED = ("import sys; import flightdyn.cli as c; c.main(['trim', 'navion', '--speed', "
           "'176ft/s', '--json']); print(sorted(m for m in ('numba', 'scipy') "
           "if m in sys.modules), file=sys.stderr)")


# The same trim through the compiled kernels (what the command ran before issue 13): numba's
# import, its CPU target's initialisation and the cached machine code, in a fresh process.
_COMPILED = ("import json, flightdyn as fd; from flightdyn.bundled import resolve_aircraft; "
             "ac = fd.load_aircraft(resolve_aircraft('navion')); "
             "print(json.dumps(fd.trim(ac, fd.Condition(speed=53.6448)).as_dict()))")


def cli_trim_wall(repeats: int) -> dict:
    """The wall time of ``flightdyn trim navion ... --json`` in fresh processes with warm
    caches (kernels, Python bytecode), with the CPU time of each (user + system, which other
    processes' load does not inflate as it does the wall time), the load average around
    the runs, and what the trim process imported."""
    import resource
    cmd = _flightdyn_command() + ["trim", "navion", "--speed", "176ft/s", "--json"]

    def run(args):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)

    run(cmd)                                        # warm the caches
    run([sys.executable, "-c", _COMPILED])
    load_before = os.getloadavg()
    trims = [run(cmd) for _ in range(repeats)]
    load_after = os.getloadavg()
    times = [w for w, _ in trims]
    imp = [run([sys.executable, "-c", "import flightdyn"])[0] for _ in range(repeats)]
    bare = [run([sys.executable, "-c", "pass"])[0] for _ in range(repeats)]
    numpy = [run([sys.executable, "-c", "import numpy"]) for _ in range(repeats)]
    compiled = [run([sys.executable, "-c", _COMPILED]) for _ in range(repeats)]
    loaded = subprocess.run([sys.executable, "-c", _LOADED], check=True, capture_output=True,
                            text=True).stderr.strip().splitlines()[-1]
    return {"command": " ".join(["flightdyn"] + cmd[-5:]),
            "wall_s_best": min(times), "wall_s_median": statistics.median(times),
            "wall_s_all": times, "cpu_s_median": statistics.median(c for _, c in trims),
            "loadavg_before": " ".join(f"{v:.2f}" for v in load_before),
            "loadavg_after": " ".join(f"{v:.2f}" for v in load_after),
            "heavy_modules_loaded": loaded,
            "import_flightdyn_wall_s_median": statistics.median(imp),
            "python_startup_wall_s_median": statistics.median(bare),
            "import_numpy_wall_s_median": statistics.median(w for w, _ in numpy),
            "import_numpy_cpu_s_median": statistics.median(c for _, c in numpy),
            "compiled_trim_process_wall_s_median": statistics.median(w for w, _ in compiled),
            "compiled_trim_process_cpu_s_median": statistics.median(c for _, c in compiled)}


def campaign_memory(n: int, dispersions: Path, extra=()) -> dict:
    """Run ``flightdyn montecarlo`` as a child process; poll the RSS of its process tree."""
    import psutil
    out = Path(tempfile.mkdtemp(prefix="flightdyn_bench_mc_"))
    cmd = _flightdyn_command() + ["montecarlo", "navion", "--dispersions", str(dispersions),
                                  "--n", str(n), "--seed", "1", "-o", str(out / "mc"),
                                  *extra]
    peak = {"rss": 0}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    root = psutil.Process(proc.pid)
    done = threading.Event()

    def poll():
        while not done.is_set():
            try:
                procs = [root] + root.children(recursive=True)
                rss = 0
                for p in procs:
                    try:
                        rss += p.memory_info().rss
                    except psutil.Error:
                        pass
                peak["rss"] = max(peak["rss"], rss)
            except psutil.Error:
                pass
            done.wait(0.05)

    thread = threading.Thread(target=poll, daemon=True)
    thread.start()
    stdout, stderr = proc.communicate()
    done.set()
    thread.join()
    wall = time.perf_counter() - t0
    report = {}
    if proc.returncode == 0:
        report = json.loads((out / "mc" / "report.json").read_text())
    shutil.rmtree(out, ignore_errors=True)
    return {"command": "flightdyn " + " ".join(cmd[len(_flightdyn_command()):]).replace(
                str(out / "mc"), "OUT").replace(str(ROOT) + "/", ""),
            "returncode": proc.returncode, "stderr_tail": stderr[-400:] if proc.returncode else "",
            "peak_rss_bytes": peak["rss"], "wall_s": wall, "runs_per_s": n / wall,
            "status": report.get("status"), "n": n}


def startup(repeats: int) -> dict:
    """``import flightdyn`` timed inside a fresh interpreter, and what it pulled in."""
    code = ("import sys, time; t = time.perf_counter(); import flightdyn; "
            "d = time.perf_counter() - t; heavy = sorted({m.split('.')[0] for m in sys.modules} "
            f"& set({HEAVY!r})); print(d, ','.join(heavy))")
    times, heavy = [], ""
    for _ in range(repeats):
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                             text=True).stdout.split()
        times.append(float(out[0]))
        heavy = out[1] if len(out) > 1 else ""
    return {"import_s_best": min(times), "import_s_median": statistics.median(times),
            "heavy_modules_loaded": heavy or "none"}


def cold_compile(each: bool = True) -> dict:
    """First runs on an empty kernel cache (FLIGHTDYN_CACHE_DIR in a temporary directory):
    each command in its own fresh cache (``each``), and the sequence demo -> montecarlo in
    one (what a new user meets: ``make demo``, then a first campaign).  The commands choose
    their engine as they do for a user (on an empty cache the demo runs interpreted);
    ``demo --engine compiled`` measures what compiling the demo's kernels costs."""
    disp = BENCH / "dispersions_summary.toml"
    work = Path(tempfile.mkdtemp(prefix="flightdyn_bench_cold_"))
    commands = {
        "trim": ["trim", "navion", "--speed", "176ft/s", "--json"],
        "modes": ["modes", "navion", "--speed", "176ft/s", "--json"],
        "simulate": ["simulate", "navion", "--speed", "176ft/s", "--input",
                     "doublet:de:amp=2deg,start=1,width=1", "--duration", "2", "-o",
                     str(work / "sim")],
        "demo": ["demo", "-o", str(work / "demo")],
        "demo_compiled": ["demo", "--engine", "compiled", "-o", str(work / "demo_compiled")],
        "montecarlo": ["montecarlo", "navion", "--dispersions", str(disp), "--n", "200",
                       "--seed", "1", "-o", str(work / "mc"), "--no-plots"],
    }

    def run(name, cache):
        import resource
        env = {**os.environ, "FLIGHTDYN_CACHE_DIR": str(cache)}
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run(_flightdyn_command() + commands[name], env=env,
                              capture_output=True, text=True)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        return {"wall_s": time.perf_counter() - t0, "cpu_s": cpu,
                "returncode": done.returncode,
                "said": [line for line in done.stderr.splitlines() if "compil" in line]}

    out = {"loadavg_before": " ".join(f"{v:.2f}" for v in os.getloadavg())}
    for name in commands if each else ():
        out[name] = run(name, work / f"cache-{name}")
    shared = work / "cache-shared"
    out["demo_then_montecarlo"] = {"demo": run("demo", shared),
                                   "montecarlo": run("montecarlo", shared)}
    out["loadavg_after"] = " ".join(f"{v:.2f}" for v in os.getloadavg())
    shutil.rmtree(work, ignore_errors=True)
    return out


def thread_scaling(n: int = 10_000, steps: int = 200, repeats: int = 3) -> dict:
    """Batch aircraft-steps/s at 1 and 2 threads, same process, same problem; the load
    average before each tells a busy machine from a scaling limit."""
    import numba
    import flightdyn as fd
    from flightdyn.campaign.inputs import build_inputs
    from flightdyn.dynamics import batch
    from flightdyn.dynamics.params import pack
    ac, tp = navion_trim()
    rng = np.random.default_rng(2)
    P = np.tile(pack(ac), (n, 1))
    P[:, 0] *= rng.uniform(0.95, 1.05, n)
    x0 = np.tile(tp.state, (n, 1))
    inputs = build_inputs([[fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=0.5")]] * n,
                          dt=0.01, n_steps=steps)
    c0 = np.tile(tp.controls, (n, 1))
    track = ("Vt", "alpha", "beta", "p", "q", "r", "phi", "theta", "h", "n_z")

    def go():
        batch.run_batch(P, x0, c0, inputs, dt=0.01, n_steps=steps, lower=ac.limits.lower,
                        upper=ac.limits.upper, track=track, parallel=True)

    go()
    most = numba.config.NUMBA_NUM_THREADS
    rows = []
    for threads in [t for t in (1, 2) if t <= most] * 2:      # 1, 2, 1, 2: drift shows
        numba.set_num_threads(threads)
        load = os.getloadavg()[0]
        best, med = best_of(go, repeats)
        rows.append({"threads": threads, "loadavg_1min_before": load,
                     "aircraft_steps_per_s": n * steps / best,
                     "aircraft_steps_per_s_median": n * steps / med})
    numba.set_num_threads(most)
    by = {t: max(r["aircraft_steps_per_s"] for r in rows if r["threads"] == t)
          for t in {r["threads"] for r in rows}}
    return {"n": n, "steps": steps, "cpus": os.cpu_count(), "runs": rows,
            "speedup_2_over_1": by.get(2, float("nan")) / by[1]}


# -- report --------------------------------------------------------------------------------
def identification_time(repeats: int) -> dict:
    """One output-error iteration (nominal run and sensitivities of 10 coefficients,
    information matrix, Levenberg-Marquardt step, the trial run) and one equation-error
    fit, 30 s at 100 Hz.  The iteration is timed on all of numba's threads (the
    sensitivity trajectories run in parallel) and on one, in alternating rounds, so the
    two see the same machine load; the load average is recorded around them."""
    import numba
    import flightdyn as fd
    from flightdyn.identify import NonlinearModel, equation_error, from_time_history
    from flightdyn.identify.output_error import _information, _noise_covariance
    ac, tp = navion_trim()
    ms = fd.design_multisines(["de", "da", "dr"], duration=30.0, band=(0.1, 1.5),
                              amplitude=[0.03, 0.04, 0.05])
    data = from_time_history(fd.simulate(ac, tp, [ms], 30.0))
    model = NonlinearModel(ac, [data], IDENTIFY_FREE)
    theta = model.initial * 1.1
    z = model.measured()

    def iteration():
        y, S = model.evaluate(theta, True)
        v = [zi - yi for zi, yi in zip(z, y)]
        w = 1.0 / _noise_covariance(v, z)
        M, g = _information(S, v, w)
        step = np.linalg.solve(M + 1e-4 * np.diag(np.diag(M)), g)
        model.evaluate(theta + step, False)

    iteration()
    equation_error(ac, data, IDENTIFY_FREE)
    threads = numba.config.NUMBA_NUM_THREADS
    load_before = os.getloadavg()[0]
    times = {threads: [], 1: []}
    for _ in range(repeats):
        for n in times:
            numba.set_num_threads(n)
            times[n].append(best_of(iteration, 1)[0])
    numba.set_num_threads(threads)
    load_after = os.getloadavg()[0]
    ee_best, ee_median = best_of(lambda: equation_error(ac, data, IDENTIFY_FREE), 5 * repeats)
    one = times[1]
    return {"samples": data.n, "free": len(IDENTIFY_FREE), "outputs": len(model.outputs),
            "threads": threads,
            "oe_iteration_s_best": min(times[threads]),
            "oe_iteration_s_median": statistics.median(times[threads]),
            "oe_iteration_1_thread_s_best": min(one),
            "oe_iteration_1_thread_s_median": statistics.median(one),
            "loadavg_1min_before": load_before, "loadavg_1min_after": load_after,
            "equation_error_s_best": ee_best, "equation_error_s_median": ee_median}


def _identify_line(ident: dict) -> str:
    return (f"identification, {ident['samples']} samples, {ident['free']} free coefficients: "
            f"output-error iteration {ident['oe_iteration_s_best'] * 1e3:.0f} ms best, "
            f"{ident['oe_iteration_s_median'] * 1e3:.0f} ms median on {ident['threads']} "
            f"threads (1 thread: {ident['oe_iteration_1_thread_s_best'] * 1e3:.0f} ms best, "
            f"{ident['oe_iteration_1_thread_s_median'] * 1e3:.0f} ms median; target < "
            f"{TARGETS['oe_iteration_s'] * 1e3:.0f} ms); equation error "
            f"{ident['equation_error_s_best'] * 1e3:.1f} ms best, "
            f"{ident['equation_error_s_median'] * 1e3:.1f} ms median (target < "
            f"{TARGETS['equation_error_s'] * 1e3:.0f} ms); load average (1 min) "
            f"{ident['loadavg_1min_before']:.2f} before, {ident['loadavg_1min_after']:.2f} after")


def fmt_rate(v):
    return f"{v / 1e6:.3f} M/s" if v >= 1e5 else f"{v:,.0f} /s"


def _print_core(r: dict, js) -> None:
    s = r["single"]
    print(f"single trajectory RK4 (Navion)   rk4_run {fmt_rate(s['rk4_run_steps_per_s'])} "
          f"(median {fmt_rate(s['rk4_run_steps_per_s_median'])}); simulate() "
          f"{fmt_rate(s['simulate_steps_per_s'])}")
    if js:
        j = js["steps_per_second_best"]
        print(f"  JSBSim {js['jsbsim_version']} c172x fdm.run() loop: {fmt_rate(j)}  ->  "
              f"rk4_run {s['rk4_run_steps_per_s'] / j:.1f}x, simulate() "
              f"{s['simulate_steps_per_s'] / j:.1f}x JSBSim   (target >= "
              f"{TARGETS['single_vs_jsbsim']:.0f}x)")
    b = r["batch"]
    print(f"batch kernel, aircraft-steps/s ({b['threads']} threads; target >= "
          f"{TARGETS['batch_steps_per_s'] / 1e6:.1f} M/s)")
    for run in b["runs"]:
        print(f"  N = {run['n']:>7,}  {run['steps']:>6} steps  {run['threads']} thread(s)  "
              f"{fmt_rate(run['aircraft_steps_per_s']):>12}  (median "
              f"{fmt_rate(run['aircraft_steps_per_s_median'])})  "
              f"{run['aircraft_steps_per_s'] / TARGETS['batch_steps_per_s']:.2f}x target")
    if r.get("turbulence"):
        _print_turbulence(r["turbulence"])
    lim = r["limit"]
    print(f"  libm per RK4 step: {lim['libm_calls_per_step']} calls = "
          f"{lim['libm_s_per_step'] * 1e9:.0f} ns -> scalar-libm bound "
          f"{fmt_rate(lim['libm_bound_steps_per_s_per_core'])} per core; measured one core "
          f"{fmt_rate(lim['measured_steps_per_s_per_core'])} "
          f"({100 * lim['measured_over_bound']:.0f} % of the bound); distinct-call bound "
          f"{fmt_rate(lim['distinct_bound_steps_per_s_per_core'])} per core")
    t = r["trim"]
    print(f"trim (Navion, level)   {t['trim_s_best'] * 1e3:.3f} ms best, "
          f"{t['trim_s_median'] * 1e3:.3f} ms median (target < {TARGETS['trim_s'] * 1e3:.0f} ms)"
          + (f";  JSBSim do_trim(1) {js['trim_seconds_median'] * 1e3:.2f} ms median -> "
             f"{js['trim_seconds_median'] / t['trim_s_median']:.1f}x faster" if js else ""))
    lin = r["linearization"]
    if lin.get("available"):
        print(f"exact linearization    {lin['linearization_s_best'] * 1e3:.3f} ms best, "
              f"{lin['linearization_s_median'] * 1e3:.3f} ms median (target < "
              f"{TARGETS['linearization_s'] * 1e3:.0f} ms)"
              + (f";  JSBSim FGLinearization {js['linearization_seconds_median']:.3f} s -> "
                 f"{js['linearization_seconds_median'] / lin['linearization_s_median']:.0f}x "
                 "faster" if js and js.get("linearization_available") else ""))
    else:
        print(f"exact linearization    not available ({lin.get('reason')})")
    ident = r.get("identify")
    if ident:
        print(_identify_line(ident))
    d = r.get("daveml")
    if d:
        nav, f16 = d["derivatives (navion)"], d["DAVE-ML F-16 (f16)"]
        print(f"DAVE-ML F-16 vs derivatives (side by side)   rk4_run "
              f"{fmt_rate(f16['rk4_run_steps_per_s'])} vs {fmt_rate(nav['rk4_run_steps_per_s'])}"
              f" ({100 * d['ratio_rk4']:.0f} %), batch N=100 "
              f"{fmt_rate(f16['batch_aircraft_steps_per_s'])} vs "
              f"{fmt_rate(nav['batch_aircraft_steps_per_s'])} ({100 * d['ratio_batch']:.0f} %)"
              "   (target >= 50 %)")
    blocks = r.get("daveml_blocks")
    if blocks:
        print("DAVE-ML F-16 blocks per call   " + ", ".join(
            f"{name} {b['ns_per_call']:.0f} ns ({b['instructions']} instructions, fixed "
            f"{b['fixed_ns']:.0f} ns, {b['ns_per_instruction']:.1f} ns each)"
            for name, b in blocks.items() if "instructions" in b))


def print_report(r: dict) -> None:
    js = r.get("jsbsim")
    line = "-" * 92
    print(line)
    print(f"flightdyn benchmark   {r['machine']}   load average at start {r['loadavg']}")
    print(line)
    if "single" in r:
        _print_core(r, js)
    else:
        if "identify" in r:
            print(_identify_line(r["identify"]))
        if "turbulence" in r:
            _print_turbulence(r["turbulence"])
    m = r.get("campaign")
    if m:
        print(f"campaign {m['n']:,} runs (summary only)  peak RSS {m['peak_rss_bytes'] / 2**20:.0f} "
              f"MiB (target < {TARGETS['campaign_peak_bytes'] / 2**30:.0f} GiB), "
              f"{m['wall_s']:.1f} s wall, {m['runs_per_s']:,.0f} runs/s  [{m['status']}]"
              + (f"  FAILED: {m['stderr_tail']}" if m["returncode"] else ""))
    c = r.get("cli_trim")
    if c:
        print(f"`{c['command']}`  {c['wall_s_best']:.3f} s best, {c['wall_s_median']:.3f} s "
              f"median wall (target < {TARGETS['cli_trim_s']:.1f} s), load average "
              f"{c['loadavg_before']} -> {c['loadavg_after']}, {c['cpu_s_median']:.3f} s "
              f"CPU median; numba, scipy loaded: {c['heavy_modules_loaded']}; the process `import "
              f"flightdyn` {c['import_flightdyn_wall_s_median']:.3f} s, `import numpy` "
              f"{c['import_numpy_wall_s_median']:.3f} s ({c['import_numpy_cpu_s_median']:.3f} s "
              f"CPU), bare python {c['python_startup_wall_s_median']:.3f} s; the same trim "
              f"compiled in a fresh process {c['compiled_trim_process_wall_s_median']:.3f} s "
              f"({c['compiled_trim_process_cpu_s_median']:.3f} s CPU)")
    st = r.get("startup")
    if st:
        print(f"import flightdyn   {st['import_s_median']:.3f} s median in a fresh interpreter "
              f"(target < {TARGETS['import_s']:.1f} s); heavy modules loaded: "
              f"{st['heavy_modules_loaded']}")
    cc = r.get("compile")
    if cc:
        print(f"cold kernel cache (load average {cc['loadavg_before']}): first run wall time")
        for name in [n for n in ("trim", "modes", "simulate", "demo", "demo_compiled",
                                 "montecarlo") if n in cc]:
            label = "demo --engine compiled" if name == "demo_compiled" else name
            print(f"  flightdyn {label:<10} {cc[name]['wall_s']:7.1f} s wall, "
                  f"{cc[name]['cpu_s']:6.1f} s CPU"
                  + (f"   (target < {TARGETS['cold_demo_s']:.0f} s)" if name == "demo" else "")
                  + (f"   said: {cc[name]['said'][0]}" if cc[name]["said"] else ""))
        seq = cc["demo_then_montecarlo"]
        print(f"  demo, then montecarlo on the same cache: {seq['demo']['wall_s']:.1f} s + "
              f"{seq['montecarlo']['wall_s']:.1f} s wall ({seq['demo']['cpu_s']:.1f} s + "
              f"{seq['montecarlo']['cpu_s']:.1f} s CPU; the second is the batch kernel); load "
              f"average after {cc['loadavg_after']}")
    th = r.get("threads")
    if th:
        print(f"thread scaling, batch N = {th['n']:,} x {th['steps']} steps "
              f"({th['cpus']} CPUs): 2 threads / 1 thread = {th['speedup_2_over_1']:.2f}x")
        for run in th["runs"]:
            print(f"  {run['threads']} thread(s)  {fmt_rate(run['aircraft_steps_per_s']):>12}  "
                  f"(median {fmt_rate(run['aircraft_steps_per_s_median'])})  load average "
                  f"before {run['loadavg_1min_before']:.2f}")
    print(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a minute or two)")
    ap.add_argument("--no-jsbsim", action="store_true", help="skip the JSBSim baseline")
    ap.add_argument("--no-campaign", action="store_true", help="skip the campaign run")
    ap.add_argument("--campaign-n", type=int, default=None)
    ap.add_argument("--identify-only", action="store_true",
                    help="only the identification measures")
    ap.add_argument("--json", default=str(ROOT / "out" / "bench" / "results.json"))
    ap.add_argument("--only", default="", metavar="PARTS",
                    help="run only these of startup, compile, threads, identify, turbulence "
                         "(comma-separated)")
    args = ap.parse_args(argv)
    quick = args.quick
    r = {"machine": f"{os.cpu_count()} CPUs, python {sys.version.split()[0]}",
         "loadavg": " ".join(f"{v:.2f}" for v in os.getloadavg())}
    if args.identify_only:
        r["identify"] = identification_time(7)
        print(_identify_line(r["identify"]))
        return 0
    only = {p.strip() for p in args.only.split(",") if p.strip()}
    unknown = only - {"startup", "compile", "threads", "identify", "turbulence"}
    if unknown:
        ap.error(f"--only: unknown part(s) {', '.join(sorted(unknown))}")
    if only:
        return _finish(r, only, args.json, quick)
    if not args.no_jsbsim:
        try:
            import jsbsim_baseline as jb
            with jb._stdout_fd_to_stderr():
                r["jsbsim"] = jb.run_all(duration_s=1.0 if quick else 2.0,
                                         step_repeats=3 if quick else 5,
                                         trim_repeats=10 if quick else 20,
                                         lin_repeats=2 if quick else 3)
            r["jsbsim"].pop("details", None)
        except (ImportError, RuntimeError) as exc:
            print(f"JSBSim baseline skipped: {exc}", file=sys.stderr)
    r["single"] = single_trajectory(100_000 if quick else 400_000, 3 if quick else 5)
    r["batch"] = batch_rates([1, 100, 10_000, 100_000], 2e6 if quick else 6e6,
                             2 if quick else 3)
    r["turbulence"] = turbulence_part(quick)
    costs = libm_costs()
    per_step = {k: 4 * v for k, v in LIBM_PER_EVAL.items()}
    libm_s = sum(costs[k] * v for k, v in per_step.items())
    distinct_s = sum(costs[k] * 4 * v for k, v in LIBM_PER_EVAL_DISTINCT.items())
    one_core = [x for x in r["batch"]["runs"] if x["threads"] == 1][-1]
    r["limit"] = {"libm_s_per_call": costs, "libm_calls_per_step": sum(per_step.values()),
                  "libm_calls_per_eval": LIBM_PER_EVAL, "libm_s_per_step": libm_s,
                  "libm_bound_steps_per_s_per_core": 1.0 / libm_s,
                  "distinct_bound_steps_per_s_per_core": 1.0 / distinct_s,
                  "measured_steps_per_s_per_core": one_core["aircraft_steps_per_s"],
                  "measured_over_bound": one_core["aircraft_steps_per_s"] * libm_s}
    r["trim"] = trim_time(200 if quick else 1000)
    r["linearization"] = linearization_time(50 if quick else 200)
    r["cli_trim"] = cli_trim_wall(3 if quick else 5)
    r["identify"] = identification_time(3 if quick else 5)
    import fcs_speed
    r["fcs"] = fcs_speed.run(quick)
    import daveml_f16
    r["daveml"] = daveml_f16.measure(rounds=3 if quick else 5)
    import daveml_blocks
    r["daveml_blocks"] = daveml_blocks.measure(rounds=3 if quick else 9)
    if not args.no_campaign:
        n = args.campaign_n or (10_000 if quick else 100_000)
        r["campaign"] = campaign_memory(n, BENCH / "dispersions_summary.toml",
                                        extra=("--chunk-size", "2000", "--no-plots"))
    import round_earth as rb
    r["round_earth"] = {"flat_vs_round": rb.flat_vs_round(100_000 if quick else 400_000,
                                                          3 if quick else 5),
                        "checkcases": rb.checkcases(3 if quick else 5),
                        "law_batch": rb.law_batch(16 if quick else 64, 2000, 3 if quick else 5)}
    return _finish(r, {"startup", "compile", "threads"}, args.json, quick)


def _finish(r, parts, json_path, quick) -> int:
    if "turbulence" in parts:
        r["turbulence"] = turbulence_part(quick)
    if "startup" in parts:
        r["startup"] = startup(3 if quick else 5)
        if "cli_trim" not in r:
            r["cli_trim"] = cli_trim_wall(3 if quick else 5)
    if "threads" in parts:
        r["threads"] = thread_scaling(steps=100 if quick else 200)
    if "compile" in parts:
        r["compile"] = cold_compile(each=not quick)
    if "identify" in parts and "identify" not in r:
        r["identify"] = identification_time(3 if quick else 7)
    print_report(r)
    if "round_earth" in r:
        import round_earth as rb
        print("\n".join(rb.report(r["round_earth"])))
    if "fcs" in r:
        import fcs_speed
        fcs_speed.report(r["fcs"])
    path = Path(json_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(r, indent=2) + "\n")
    print(f"results: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
