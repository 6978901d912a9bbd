"""Numba kernels of the nonlinear equations of motion, integrators and state layout."""

# The compiled entry points a command may need, and what each is for (the CLI names the
# ones it is about to compile, so a first run says what it waits for).
KERNELS = {
    "integrators.outputs_at": "the equations of motion (trim, linearization, the outputs of "
                              "simulate)",
    "integrators.rk4_run": "the RK4 loop (simulate)",
    "fcs_kernel.cl_run": "the closed-loop RK4 loop (simulate with an FCS)",
    "batch.batch_parallel": "the batch kernel (Monte Carlo, all cores)",
    "batch.batch_serial": "the batch kernel (Monte Carlo on Dask workers)",
    "fcs_kernel.cl_batch_parallel": "the closed-loop batch kernel (Monte Carlo with an FCS, "
                                    "all cores)",
    "fcs_kernel.cl_batch_serial": "the closed-loop batch kernel (Monte Carlo with an FCS on "
                                  "Dask workers)",
    "kernels.disturbance_history": "the turbulence and gust generator (flight in disturbed "
                                   "air)",
    "round_earth.rhs": "the round-Earth equations of motion (round-Earth trim)",
    "round_fcs.batch_parallel": "the DAVE-ML control-law batch (law campaigns, all cores)",
    "round_fcs.batch_serial": "the DAVE-ML control-law batch (law campaigns on Dask workers)",
}


def uncached(names=tuple(KERNELS)) -> list[str]:
    """The entry points among ``names`` that numba has not compiled to its disk cache
    (looking creates nothing; one pass over the cache's index files)."""
    from .._jit import cache_path
    where = cache_path()
    indexed = ({p.name.rsplit("-", 1)[0] for p in where.rglob("*.nbi")} if where.is_dir()
               else set())
    return [n for n in names if n not in indexed]
