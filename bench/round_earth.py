"""Round-Earth and check-case timings for bench/run.py.

* the compiled RK4 loops side by side: the flat-Earth ``integrators.rk4_run`` and the
  WGS-84 rotating-Earth ``round_earth.rk4_run`` (J2 gravity), the same trimmed Navion and
  the same controls, best of several repeats, in one process;
* each NESC check-case flown end to end from its scenario file (``run_case``: reading the
  scenario and aircraft files, integrating, computing the outputs), warm kernels, against
  NASA's published SimuPy Flight times (3.9 s for case 02, 86 s for case 11);
* the F-16 with its DAVE-ML control law (case 13p1's loop): one aircraft by the single
  run's ``round_fcs.cl_run`` against N aircraft by the law batch ``run_batch_law``, on one
  thread and on all, aircraft-steps per second side by side.
"""

from __future__ import annotations

import time

import numpy as np

SIMUPY_SECONDS = {"02": 3.9, "11": 86.0}     # NASA's figures quoted in flightdyn issue 12


def flat_vs_round(n_steps: int, repeats: int) -> dict:
    import flightdyn as fd
    from flightdyn.bundled import bundled_aircraft
    from flightdyn.dynamics import round_earth
    from flightdyn.dynamics.integrators import rk4_run
    from flightdyn.dynamics.params import pack
    from flightdyn.simulate_round import initial_state
    ac = fd.load_aircraft(bundled_aircraft()["navion"])
    tp = fd.trim(ac, fd.Condition(speed=176 * 0.3048, altitude=300.0))
    dt = 0.01
    controls = np.tile(tp.controls, (3 * n_steps, 1))
    P = pack(ac)
    earth = fd.EarthModel.wgs84()
    start = fd.GeodeticStart(np.radians(36.0), np.radians(-75.0), 300.0,
                             v_ned=(176 * 0.3048, 0.0, 0.0), euler=(0.0, tp.state[7], 0.0),
                             controls=tp.controls)
    x0, E = initial_state(start, earth), earth.pack()
    flat_out = np.empty((n_steps // 100 + 1, 12))
    round_out = np.empty((n_steps // 100 + 1, round_earth.N_STATE))

    def flat():
        rk4_run(tp.state, controls, P, dt, n_steps, 100, flat_out, 0)

    def rnd():
        round_earth.rk4_run(x0, controls, P, E, dt, n_steps, 100, round_out, 0)

    rk4_run(tp.state, controls[:30], P, dt, 10, 1, np.empty((11, 12)), 0)
    round_earth.rk4_run(x0, controls[:30], P, E, dt, 10, 1, np.empty((11, 14)), 0)
    best = {"flat": np.inf, "round": np.inf}
    for _ in range(repeats):                  # interleaved, so both see the same load
        for name, fn in (("flat", flat), ("round", rnd)):
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return {"steps": n_steps, "flat_steps_per_s": n_steps / best["flat"],
            "wgs84_rotating_steps_per_s": n_steps / best["round"],
            "ratio": best["flat"] / best["round"]}


def checkcases(repeats: int) -> dict:
    from flightdyn.bundled import bundled_aircraft
    from flightdyn.checkcase import run_case
    cases = ["01", "02", "03", "04", "05", "09"] + (["11", "13p1", "15", "16"]
                                                    if "f16" in bundled_aircraft() else [])
    run_case("02")
    out = {}
    for case in cases:
        run_case(case)
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            run_case(case)
            best = min(best, time.perf_counter() - t0)
        entry = {"seconds": best}
        if case in SIMUPY_SECONDS:
            entry["simupy_seconds"] = SIMUPY_SECONDS[case]
            entry["speedup"] = SIMUPY_SECONDS[case] / best
        out[case] = entry
    return out


def law_batch(n_aircraft: int, n_steps: int, repeats: int) -> dict:
    """Case 13p1's closed loop (F-16, F16_control.dml): cl_run against run_batch_law, in
    still air and in moderate Dryden turbulence (each aircraft its own seed), side by side."""
    import flightdyn as fd
    from flightdyn.checkcase import case_scenario
    from flightdyn.disturbances import Disturbances, Turbulence
    from flightdyn.dynamics import round_fcs as rf
    from flightdyn.scenario import bind_law, trim_start
    from flightdyn.simulate_round import air_parameters, initial_state
    sc = fd.load_scenario(case_scenario("13p1"))
    start = trim_start(sc)
    law = bind_law(sc, start)
    P, _ = air_parameters(sc.aircraft, start, sc.earth, None)
    P_turb = np.array([air_parameters(sc.aircraft, start, sc.earth, Disturbances(
        turbulence=Turbulence("dryden", "moderate", seed=s)), 0.01)[0]
        for s in range(n_aircraft)])
    E, X0 = sc.earth.pack(), initial_state(start, sc.earth)
    delta = np.zeros((3 * n_steps + 1, len(law.base)))
    rows = n_steps // 100 + 1

    def single():
        rf.cl_run(X0, law.base, delta, P, E, law.L, 0.01, n_steps, 100,
                  np.empty((rows, 14)), np.empty((rows, 4)))

    def batch(parallel, Ps):
        rf.run_batch_law(Ps, E, np.tile(X0, (n_aircraft, 1)),
                         np.tile(law.L, (n_aircraft, 1)), np.tile(law.base, (n_aircraft, 1)),
                         delta, dt=0.01, n_steps=n_steps, save_every=100, parallel=parallel)

    still = np.tile(P, (n_aircraft, 1))
    runs = {"single": single, "batch_serial": lambda: batch(False, still),
            "batch_parallel": lambda: batch(True, still),
            "batch_serial_turbulence": lambda: batch(False, P_turb),
            "batch_parallel_turbulence": lambda: batch(True, P_turb)}
    for fn in runs.values():
        fn()
    best = dict.fromkeys(runs, np.inf)
    for _ in range(repeats):                  # interleaved, so all see the same load
        for name, fn in runs.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    out = {"aircraft": n_aircraft, "steps": n_steps,
           "single_steps_per_s": n_steps / best["single"]}
    for name in runs:
        if name != "single":
            out[f"{name}_aircraft_steps_per_s"] = n_aircraft * n_steps / best[name]
    out["turbulence_ratio_serial"] = best["batch_serial"] / best["batch_serial_turbulence"]
    return out


def report(r: dict) -> list[str]:
    fr = r["flat_vs_round"]
    lines = [f"round Earth (WGS-84, rotating, J2) vs flat, rk4_run, Navion: "
             f"{fr['wgs84_rotating_steps_per_s']:,.0f} vs {fr['flat_steps_per_s']:,.0f} "
             f"steps/s = {100 * fr['ratio']:.0f} % (target >= 60 %)"]
    for case, e in r["checkcases"].items():
        extra = (f"; SimuPy Flight {e['simupy_seconds']:g} s -> {e['speedup']:,.0f}x "
                 "(target >= 100x)" if "speedup" in e else "")
        lines.append(f"check-case {case}: {1e3 * e['seconds']:.1f} ms{extra}")
    lb = r.get("law_batch")
    if lb:
        lines.append(f"F-16 + DAVE-ML law (13p1 loop): single {lb['single_steps_per_s']:,.0f} "
                     f"steps/s; batch of {lb['aircraft']} "
                     f"{lb['batch_serial_aircraft_steps_per_s']:,.0f} aircraft-steps/s on one "
                     f"thread, {lb['batch_parallel_aircraft_steps_per_s']:,.0f} on all")
        lines.append(f"  in moderate Dryden turbulence (own seed per aircraft): "
                     f"{lb['batch_serial_turbulence_aircraft_steps_per_s']:,.0f} on one "
                     f"thread ({100 * lb['turbulence_ratio_serial']:.0f} % of still air), "
                     f"{lb['batch_parallel_turbulence_aircraft_steps_per_s']:,.0f} on all")
    return lines


if __name__ == "__main__":
    import json
    res = {"flat_vs_round": flat_vs_round(200_000, 5), "checkcases": checkcases(5),
           "law_batch": law_batch(64, 2000, 5)}
    print("\n".join(report(res)))
    print(json.dumps(res, indent=1))
