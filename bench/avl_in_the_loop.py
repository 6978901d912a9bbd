"""Cost per RK4 step of the bundled lightplane with AVL in the loop (``mode = "direct"``)
versus its AVL table (``mode = "table"``, the default): docs/avl.md.

    python bench/avl_in_the_loop.py

Both start from their own trim at 55 m/s and fly the same 2 s elevator doublet with
RK4(dt = 0.01), i.e. 200 steps of 4 right-hand-side evaluations.  Reports the wall time
of the whole ``simulate`` call per step (best of a few runs, after a warm-up run that
compiles the kernels), the time per AVL solve, and the table kernel's RK4 step alone.
"""

import math
import time

import numpy as np

import flightdyn as fd
from flightdyn.aero import StallModel
from flightdyn.aero.avl_model import AvlModel
from flightdyn.bundled import bundled_aircraft
from flightdyn.dynamics.integrators import rk4_run
from flightdyn.dynamics.params import pack

DURATION, DT = 2.0, 0.01
STEPS = int(round(DURATION / DT))


def direct_variant(ac):
    stall, table = ac.aero, ac.aero.inner
    direct = AvlModel(table.geometry, table.controls, mode="direct", mach=table.mach,
                      grid=table.grid, moment_ref=table.moment_ref)
    return ac.with_changes(aero=StallModel(direct, stall.alpha_stall, stall.sharpness,
                                           stall.alpha_stall_negative, stall.flat_plate_cn,
                                           stall.cd_min)), direct


def timed_run(ac, tp, repeat):
    doublet = [fd.parse_signal("doublet:de:amp=2deg,start=0.5,width=0.5")]
    best, res = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fd.simulate(ac, tp, doublet, DURATION, integrator=fd.RK4(dt=DT))
        best = min(best, time.perf_counter() - t0)
    return best, res


def main():
    table_ac = fd.load_aircraft(bundled_aircraft()["lightplane"])
    direct_ac, direct = direct_variant(table_ac)
    cond = fd.Condition(speed=55.0)
    tp_table, tp_direct = fd.trim(table_ac, cond), fd.trim(direct_ac, cond)

    timed_run(table_ac, tp_table, 1)                     # compile
    t_table, r_table = timed_run(table_ac, tp_table, 5)
    solves0 = direct.avl_solves
    t_direct, r_direct = timed_run(direct_ac, tp_direct, 2)
    solves = (direct.avl_solves - solves0) / 2

    # the table kernel's RK4 step alone (no Python in the loop)
    P = pack(table_ac)
    n = 20000
    ctrl = np.tile(tp_table.controls, (3 * n, 1))
    out = np.empty((n + 1, 12))
    rk4_run(tp_table.state, ctrl[:3], P, DT, 1, 1, out, 0)
    t0 = time.perf_counter()
    rk4_run(tp_table.state, ctrl, P, DT, n, 1, out, 0)
    kernel_step = (time.perf_counter() - t0) / n

    dq = np.max(np.abs(r_table["q"] - r_direct["q"]))
    print(f"lightplane, 55 m/s, 2 deg elevator doublet, {DURATION:g} s, RK4 dt = {DT:g} s "
          f"({STEPS} steps)")
    print(f"  direct (AVL in the loop): {t_direct:8.3f} s per run, "
          f"{1e3 * t_direct / STEPS:9.3f} ms per step, {solves:.0f} AVL solves per run "
          f"({1e3 * t_direct / solves:.2f} ms per solve incl. overhead)")
    print(f"  table (numba kernel):     {t_table:8.3f} s per run, "
          f"{1e3 * t_table / STEPS:9.3f} ms per step (whole simulate call)")
    print(f"  table kernel RK4 step alone: {1e6 * kernel_step:.2f} us")
    print(f"  direct / table: {t_direct / t_table:.0f}x per simulate call, "
          f"{t_direct / STEPS / kernel_step:.0f}x per RK4 step against the kernel alone")
    print(f"  max |q_direct - q_table| = {dq:.2e} rad/s "
          f"(peak |q| {np.max(np.abs(r_table['q'])):.3f} rad/s)")


if __name__ == "__main__":
    main()
