"""Speed of a DAVE-ML aircraft: the NESC F-16 (aero and thrust as flat programs in the
kernels) against the derivative-model Navion, side by side, in the same process.

    python bench/daveml_f16.py
    python bench/daveml_f16.py --cpu     # RK4 loop only, by thread CPU time

Measures the compiled RK4 loop (``rk4_run``) and the batch kernel (N = 100, all cores);
the issue's target is the F-16 at >= 50 % of the derivative model's steps/s.  Prints one
table; ``measure()`` returns the numbers for bench/run.py.  On a shared machine
``--cpu`` is steadier: the RK4 loop (one thread) timed by the thread's CPU time, 50,000
steps, best of 7 (the batch kernel runs on several threads, so it is left out).
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

import flightdyn as fd
from flightdyn.bundled import bundled_aircraft
from flightdyn.campaign.inputs import build_inputs
from flightdyn.dynamics import batch
from flightdyn.dynamics.integrators import rk4_run
from flightdyn.dynamics.params import pack

FT = 0.3048


def _setups():
    nav = fd.load_aircraft(bundled_aircraft()["navion"])
    f16 = fd.load_aircraft(bundled_aircraft()["f16"])
    return {"derivatives (navion)": (nav, fd.trim(nav, fd.Condition(speed=176 * FT))),
            "DAVE-ML F-16 (f16)": (f16, fd.trim(f16, fd.Condition(speed=565.6854 * FT,
                                                                    altitude=10013 * FT)))}


def measure(rounds: int = 5, n_steps: int = 20_000, n_batch: int = 100,
            batch_steps: int = 2_000, clock=time.perf_counter, batch_too: bool = True) -> dict:
    """Best-of-``rounds`` steps/s per aircraft, round-robin (robust on a shared machine);
    ``clock`` times the RK4 loop (``time.thread_time``: CPU time of this thread)."""
    runs = {}
    for name, (ac, tp) in _setups().items():
        P = pack(ac)
        ctrl = np.tile(tp.controls, (3 * n_steps, 1))
        ctrl[: 3 * 100, 1] += math.radians(1.0)          # a 1 s elevator pulse
        out = np.empty((n_steps // 100 + 1, 12))
        rk4_run(tp.state, ctrl[:3], P, 0.01, 1, 1, np.empty((2, 12)), 0)
        sig = [fd.parse_signal("doublet:de:amp=1deg,start=1,width=1")]
        inputs = build_inputs([sig] * n_batch, dt=0.01, n_steps=batch_steps)
        bargs = (np.tile(P, (n_batch, 1)), np.tile(tp.state, (n_batch, 1)),
                 np.tile(tp.controls, (n_batch, 1)), inputs)
        batch.run_batch(*bargs[:3], build_inputs([sig] * n_batch, dt=0.01, n_steps=2),
                        dt=0.01, n_steps=2, lower=ac.limits.lower, upper=ac.limits.upper)
        runs[name] = dict(ac=ac, tp=tp, P=P, ctrl=ctrl, out=out, bargs=bargs,
                          rk4=math.inf, batch=math.inf)
    for _ in range(rounds):
        for r in runs.values():
            t0 = clock()
            rk4_run(r["tp"].state, r["ctrl"], r["P"], 0.01, n_steps, 100, r["out"], 0)
            r["rk4"] = min(r["rk4"], clock() - t0)
            if not batch_too:
                continue
            ac = r["ac"]
            t0 = time.perf_counter()
            batch.run_batch(*r["bargs"], dt=0.01, n_steps=batch_steps, lower=ac.limits.lower,
                            upper=ac.limits.upper)
            r["batch"] = min(r["batch"], time.perf_counter() - t0)
    res = {name: {"rk4_run_steps_per_s": n_steps / r["rk4"],
                  "batch_aircraft_steps_per_s": n_batch * batch_steps / r["batch"]}
           for name, r in runs.items()}
    base, f16 = res["derivatives (navion)"], res["DAVE-ML F-16 (f16)"]
    res["ratio_rk4"] = f16["rk4_run_steps_per_s"] / base["rk4_run_steps_per_s"]
    if batch_too:
        res["ratio_batch"] = (f16["batch_aircraft_steps_per_s"]
                              / base["batch_aircraft_steps_per_s"])
    return res


def main():
    if "--cpu" in sys.argv[1:]:
        res = measure(rounds=7, n_steps=50_000, clock=time.thread_time, batch_too=False)
        for name in ("derivatives (navion)", "DAVE-ML F-16 (f16)"):
            print(f"{name:24s} {res[name]['rk4_run_steps_per_s']:12,.0f} RK4 steps/s "
                  "(thread CPU)")
        print(f"F-16 / derivatives: {res['ratio_rk4']:.3f} (rk4_run); target >= 0.50")
        return
    res = measure()
    print(f"{'aircraft':24s} {'rk4_run steps/s':>16s} {'batch N=100 /s':>16s}")
    for name in ("derivatives (navion)", "DAVE-ML F-16 (f16)"):
        r = res[name]
        print(f"{name:24s} {r['rk4_run_steps_per_s']:16,.0f} "
              f"{r['batch_aircraft_steps_per_s']:16,.0f}")
    print(f"F-16 / derivatives: {res['ratio_rk4']:.2f} (rk4_run), {res['ratio_batch']:.2f} "
          "(batch); target >= 0.50")


if __name__ == "__main__":
    main()
