"""Fixed-step RK4 over the nonlinear kernel.

The controls are sampled beforehand, three rows per step k (so the loop never calls back
into Python): ``controls[3k]`` = u(t_k+), ``[3k+1]`` = u(t_k + dt/2), ``[3k+2]`` =
u(t_{k+1}-), one-sided at the step's ends so that an input jumping on a step boundary
(steps, doublets) acts over whole steps and RK4 keeps its order.
"""

from __future__ import annotations

import numpy as np

from .._jit import kernel
from . import eom
from .state import N_STATE

STATUS_OK = 0
STATUS_GIMBAL = 1        # |Theta| reached the Euler-angle singularity
STATUS_NONFINITE = 2     # the state became NaN or infinite
GIMBAL_COS = 1e-6        # cos(Theta) below this: within ~0.00006 deg of +-90 deg


@kernel
def rk4_step(x, c0, c_half, c1, P, dt, k1, k2, k3, k4, tmp, out):
    """One classical Runge-Kutta step from x to ``out`` (controls at t, t+dt/2, t+dt)."""
    eom.rhs(x, c0, P, k1)
    for i in range(N_STATE):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    eom.rhs(tmp, c_half, P, k2)
    for i in range(N_STATE):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    eom.rhs(tmp, c_half, P, k3)
    for i in range(N_STATE):
        tmp[i] = x[i] + dt * k3[i]
    eom.rhs(tmp, c1, P, k4)
    for i in range(N_STATE):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@kernel
def rk4_run(x0, controls, P, dt, n_steps, save_every, states_out, step0):
    """Integrate ``n_steps`` from x0 with ``controls`` (3 rows per step, module docstring);
    write every ``save_every``-th state (the first one included) into ``states_out``,
    counting steps from ``step0``.  Returns (status, steps done, final state)."""
    k1 = np.empty(N_STATE)
    k2 = np.empty(N_STATE)
    k3 = np.empty(N_STATE)
    k4 = np.empty(N_STATE)
    tmp = np.empty(N_STATE)
    x = x0.copy()
    nxt = np.empty(N_STATE)
    for k in range(n_steps):
        j = step0 + k
        if j % save_every == 0:
            states_out[j // save_every, :] = x
        c = 3 * k
        rk4_step(x, controls[c], controls[c + 1], controls[c + 2], P, dt, k1, k2, k3, k4,
                 tmp, nxt)
        x[:] = nxt
        if np.abs(np.cos(x[7])) < GIMBAL_COS:
            return STATUS_GIMBAL, k + 1, x
        for i in range(N_STATE):
            if not np.isfinite(x[i]):
                return STATUS_NONFINITE, k + 1, x
    j = step0 + n_steps
    if j % save_every == 0 and j // save_every < states_out.shape[0]:
        states_out[j // save_every, :] = x
    return STATUS_OK, n_steps, x


@kernel
def outputs_at(states, controls, P, xdot_out, aux_out):
    """Evaluate the dynamics at each saved state (rows) for the derived outputs."""
    for k in range(states.shape[0]):
        eom.dynamics(states[k], controls[k], P, xdot_out[k], aux_out[k])
