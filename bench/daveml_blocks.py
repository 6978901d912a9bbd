"""Where a DAVE-ML right-hand side spends its time: the NESC F-16's aerodynamic and thrust
blocks (:mod:`flightdyn.daveml.kernel`) timed per call in a compiled loop, each whole and
with its program emptied (instruction count set to 0: the fixed cost of the block, its
channel map, outputs and calls), by thread CPU time, best of ``rounds``.

    python bench/daveml_blocks.py

The difference between the two, divided by the instruction count, is the interpreter's
cost per instruction.  Prints one table; ``measure()`` returns the numbers for
bench/run.py.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

import flightdyn as fd
from flightdyn.bundled import bundled_aircraft
from flightdyn.daveml import kernel as dk


@njit(cache=False)
def _aero_loop(K, n):
    acc = 0.0
    for i in range(n):
        e = 1e-9 * (i & 1023)            # inputs that move a little: nothing is hoisted
        c, _, _ = dk.daveml_coefficients(K, 0, 0.05 + e, 0.01 - e, 172.0 + e, 0.01, 0.02 - e,
                                         0.003, 0.01, -0.02 + e, 0.005, 9.144, 3.45, 0.9 + e,
                                         0.5)
        acc += c[0] + c[1] + c[2] + c[3] + c[4] + c[5]
    return acc


@njit(cache=False)
def _thrust_loop(K, n):
    acc = 0.0
    for i in range(n):
        e = 1e-9 * (i & 1023)
        acc += dk.daveml_thrust(K, 0, 0.9 + e, 172.0 + e, 0.3 + e)
    return acc


def _emptied(K: np.ndarray) -> np.ndarray:
    K = K.copy()
    K[int(K[dk.B_PROGRAM]) + dk.PR_NOPS] = 0.0
    return K


def _n_ops(K: np.ndarray) -> int:
    return int(K[int(K[dk.B_PROGRAM]) + dk.PR_NOPS])


def measure(rounds: int = 9, n_calls: int = 200_000) -> dict:
    """ns per call of each block, whole and emptied, round-robin best of ``rounds``."""
    f16 = fd.load_aircraft(bundled_aircraft()["f16"])
    blocks = {"aero": (_aero_loop, f16.aero.block.kernel_params()),
              "thrust": (_thrust_loop, f16.propulsion.model.block.kernel_params())}
    cases = {}
    for name, (loop, K) in blocks.items():
        cases[name] = (loop, K)
        cases[name + " (program emptied)"] = (loop, _emptied(K))
    best = dict.fromkeys(cases, math.inf)
    for loop, K in cases.values():
        loop(K, 10)
    for _ in range(rounds):
        for name, (loop, K) in cases.items():
            t0 = time.thread_time()
            loop(K, n_calls)
            best[name] = min(best[name], time.thread_time() - t0)
    res = {name: {"ns_per_call": t / n_calls * 1e9} for name, t in best.items()}
    for name, (_, K) in blocks.items():
        n = _n_ops(K)
        whole, fixed = res[name]["ns_per_call"], res[name + " (program emptied)"]["ns_per_call"]
        res[name].update(instructions=n, fixed_ns=fixed, ns_per_instruction=(whole - fixed) / n)
    return res


def main():
    res = measure()
    print(f"{'block':28s} {'ns/call':>8s} {'instructions':>13s} {'ns/instruction':>15s}")
    for name, r in res.items():
        extra = (f"{r['instructions']:13d} {r['ns_per_instruction']:15.1f}"
                 if "instructions" in r else "")
        print(f"{name:28s} {r['ns_per_call']:8.1f} {extra}")


if __name__ == "__main__":
    main()
