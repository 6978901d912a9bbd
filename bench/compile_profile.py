"""Where a cold ``flightdyn demo`` spends its compile time: the demo's stages, one by one,
on an empty kernel cache (a temporary ``FLIGHTDYN_CACHE_DIR``), with the CPU time of each
stage and, from numba's compile events, of each compiled function (exclusive: less the
functions it compiled in turn; inclusive: with them).

    python bench/compile_profile.py [--top 30]

A script, not a test; minutes of CPU.  docs/performance.md, "Cold compilation".
"""

import argparse
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path


def cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--top", type=int, default=30, help="functions to list (default 30)")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="flightdyn_compile_profile_"))
    os.environ["FLIGHTDYN_CACHE_DIR"] = str(work / "cache")
    from numba.core import event

    stack, rows = [], {}

    class Timer(event.Listener):
        def on_start(self, ev):
            f = ev.data["dispatcher"].py_func
            name = f"{f.__module__.removeprefix('flightdyn.')}.{f.__name__}"
            stack.append([name, str(ev.data.get("args")), time.process_time(), 0.0])

        def on_end(self, ev):
            name, sig, t0, inner = stack.pop()
            spent = time.process_time() - t0
            if stack:
                stack[-1][3] += spent
            row = rows.setdefault((name, sig), [0.0, 0.0])
            row[0] += spent - inner
            row[1] += spent

    event.register("numba:compile", Timer())
    marks = [cpu()]

    def stage(text):
        marks.append(cpu())
        print(f"{text:10s} {marks[-1] - marks[-2]:7.1f} s CPU", flush=True)

    import flightdyn as fd
    from flightdyn import cli_fcs
    from flightdyn.cli_air import demo_gust
    from flightdyn.linear import dimensional_derivatives, modes
    from flightdyn.simulate import RK4
    from flightdyn.units import FT
    ac = fd.load_aircraft("navion")
    stage("load")
    tp = fd.trim(ac, fd.Condition(speed=176 * FT, altitude=0.0))
    stage("trim")
    modes(dimensional_derivatives(tp))
    stage("modes")
    inputs = [fd.parse_signal("doublet:de:amp=2deg,start=1,width=1")]
    fd.simulate(ac, tp, inputs, 1.0, integrator=RK4(dt=0.01))
    stage("simulate")
    demo_gust(ac, tp, work)
    stage("gust")
    cli_fcs.demo_damper(ac, tp, work)
    stage("damper")
    total = sum(r[0] for r in rows.values())
    print(f"total {marks[-1] - marks[0]:.1f} s CPU, of which numba compiling {total:.1f} s; "
          f"load average {os.getloadavg()[0]:.2f}")
    print("  excl s  incl s  function (argument types)")
    for (name, sig), (excl, incl) in sorted(rows.items(), key=lambda kv: -kv[1][0])[:args.top]:
        print(f"  {excl:6.1f}  {incl:6.1f}  {name} {sig[:90]}")
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
