"""Cost of one right-hand-side evaluation: derivative Navion versus its table and stall
versions (the same aircraft sampled by flightdyn.aero.tabulate).

    python bench/aero_tables.py

Times ``eom.dynamics`` in a compiled loop (no Python overhead) and whole RK4 runs.
"""

import math
import time

import numpy as np
from numba import njit

import flightdyn as fd
from flightdyn.aero import StallModel, TableAxis, TableModel
from flightdyn.bundled import bundled_aircraft
from flightdyn.dynamics import eom
from flightdyn.dynamics.integrators import rk4_run
from flightdyn.dynamics.params import pack

N = 2_000_000


@njit(cache=False)
def many_rhs(x, u, P, n):
    xdot = np.empty(12)
    aux = np.empty(eom.N_AUX)
    acc = 0.0
    w0 = x[2]
    for i in range(n):
        x[2] = w0 + 1e-3 * (i % 100)           # sweep alpha a little: no hoisting
        eom.dynamics(x, u, P, xdot, aux)
        acc += xdot[2]
    return acc


def variants():
    nav = fd.load_aircraft(bundled_aircraft()["navion"])
    tab = fd.load_aircraft(bundled_aircraft()["navion_tables"])
    table = tab.aero.inner
    smooth = TableModel(axes=(TableAxis("alpha", table.axes[0].points, "smooth"),),
                        tables=table.tables)
    mach = np.array([0.05, 0.1, 0.15, 0.2, 0.3])
    two_d = TableModel(axes=(table.axes[0], TableAxis("mach", mach)),
                       tables={k: np.repeat(v[:, None], len(mach), axis=1)
                               for k, v in table.tables.items()})
    return {
        "derivatives (navion.toml)": nav,
        "table, alpha[41], linear": tab.with_changes(aero=table),
        "table, alpha[41], smooth": tab.with_changes(aero=smooth),
        "table, alpha[41] x mach[5], linear": tab.with_changes(aero=two_d),
        "table + stall (navion_tables.toml)": tab,
        "derivatives + stall": nav.with_changes(aero=StallModel(nav.aero, math.radians(18))),
    }


def main(rounds: int = 7):
    """Round-robin over the variants, best of ``rounds``: robust on a shared machine."""
    setups = []
    for name, ac in variants().items():
        tp = fd.trim(ac, fd.Condition(speed=53.6448))
        P = pack(ac)
        x, u = tp.state.copy(), tp.controls.copy()
        many_rhs(x.copy(), u, P, 10)
        n = 20000
        ctrl = np.tile(u, (3 * n, 1))              # three control rows per step
        out = np.empty((n + 1, 12))
        rk4_run(x, ctrl[:3], P, 0.01, 1, 1, out, 0)
        setups.append((name, x, u, P, ctrl, out, n))
    rhs = {name: math.inf for name, *_ in setups}
    step = dict(rhs)
    for _ in range(rounds):
        for name, x, u, P, ctrl, out, n in setups:
            t0 = time.perf_counter()
            many_rhs(x.copy(), u, P, N // rounds)
            rhs[name] = min(rhs[name], (time.perf_counter() - t0) / (N // rounds))
            t0 = time.perf_counter()
            rk4_run(x, ctrl, P, 0.01, n, 1, out, 0)
            step[name] = min(step[name], (time.perf_counter() - t0) / n)
    base = rhs[setups[0][0]]
    print(f"{'model':38s} {'ns/RHS':>8s} {'x deriv':>8s} {'RK4 steps/s':>12s}")
    for name in rhs:
        print(f"{name:38s} {rhs[name] * 1e9:8.1f} {rhs[name] / base:8.2f} {1 / step[name]:12.0f}")


if __name__ == "__main__":
    main()
