"""Compiled per-step arithmetic of the simulator (Numba): the encoders, the plant's generalised forces and torque
columns (with :class:`PlantStep`, what a plant's steps share), the limits' check and the second-order step's
update.

Each kernel does, on the simulator's own buffers, what a NumPy expression in :mod:`rss6_pin.sim.simulation`
would do in several calls on 6-vectors; the tests compare them with those references to rounding.  Compiled on
first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin.dynamics.motor_kernels import DriveConstants, drive_kernel


class PlantStep(NamedTuple):
    """What every step of one plant shares (:class:`rss6_pin.sim.simulation.Plant`), as :func:`plant_load_kernel`
    reads it.  The kernels take it as ``tuple(step)``, its fields as a plain tuple, and name it again on entry:
    Numba types a plain tuple in its C dispatcher, a NamedTuple in Python (a µs per call)."""

    drive: tuple  #: the drive's :class:`~rss6_pin.dynamics.motor_kernels.DriveConstants`, as a plain tuple
    step_s: float  #: the plant step h [s]
    motor_v: np.ndarray  #: (6,) the motors' v indices
    viscous_nms_per_rad: float  #: K_v
    tau_tree: np.ndarray  #: (nv,) the solver's generalised forces
    rhs: np.ndarray  #: (6, 2) the solver's motor-torque columns
    motor_rows: np.ndarray  #: (6,) the rows of ``rhs`` the motors fill
    weight: float  #: 1 / substeps: a step's share of the period's mean torque


@njit(cache=True, error_model="numpy")
def encoder_kernel(q, motor_q, noise_rad, resolution_rad, previous, sample_time_s, first, theta, measured, rate):
    """The encoders of one sample (:func:`rss6_pin.sim.simulation.simulate`): θ = q[motor_q], the quantised reading
    rint((θ + noise)/resolution)·resolution and its backward-difference rate (0 at the first sample)."""
    for j in range(motor_q.shape[0]):
        theta[j] = q[motor_q[j]]
        measured[j] = np.rint((theta[j] + noise_rad[j]) / resolution_rad) * resolution_rad
        rate[j] = 0.0 if first else (measured[j] - previous[j]) / sample_time_s


@njit(cache=True, error_model="numpy")
def plant_load_kernel(i_q, i_d, held, command, switch_s, v, extra_nm, previous_mean, first, fields, period_mean,
                      out):
    """Everything a plant step needs before its solve (:class:`rss6_pin.sim.simulation.Plant`), in one call, with
    the :class:`PlantStep` ``fields``.

    The drive's step from the currents i_q, i_d (:func:`drive_kernel` into ``out``: ``held`` until ``switch_s``,
    then ``command``, with the rotor speeds v[motor_v]); the generalised forces tau_tree[motor_v] = τ̄ + extra
    − K_v θ̇ (:meth:`rss6_pin.dynamics.exact.ExactModel.constrained_acceleration`); the ``"ab2"`` step's two torque
    columns in the solver's right-hand side, rows ``motor_rows``: τ̄ − τ̄_prev (the jump since the previous step;
    0 on the ``first``) and τ̃ − τ̄ (the position weighting's excess); and period_mean += weight · τ̄ (the control
    period's mean torque, weight = 1 / substeps).
    """
    step = PlantStep(*fields)
    motor_v, viscous, tau_tree, rhs, motor_rows = step.motor_v, step.viscous_nms_per_rad, step.tau_tree, step.rhs, \
        step.motor_rows
    omega = np.empty(motor_v.shape[0])
    for j in range(motor_v.shape[0]):
        omega[j] = v[motor_v[j]]
    drive_kernel(i_q, i_d, held, command, switch_s, step.step_s, DriveConstants(*step.drive), omega, out)
    for j in range(motor_v.shape[0]):
        mean = out[2, j]
        tau_tree[motor_v[j]] = mean + extra_nm[j] - viscous * omega[j]
        rhs[motor_rows[j], 0] = 0.0 if first else mean - previous_mean[j]
        rhs[motor_rows[j], 1] = out[3, j] - mean
        period_mean[j] += step.weight * mean


@njit(cache=True, error_model="numpy")
def within_limits_kernel(theta, theta_ref, command, max_error):
    """True if every |θ − θ_d| <= max_error and every command is finite (NaN fails): a sample may go on."""
    for j in range(theta.shape[0]):
        if not (abs(theta[j] - theta_ref[j]) <= max_error and np.isfinite(command[j])):
            return False
    return True


#: The active-set iterations :func:`box_qp_kernel` allows: each adds or drops one bound, and six variables settle
#: in a few; far more means a Hessian that is not positive definite.
BOX_QP_ITERATIONS = 64


@njit(cache=True, error_model="numpy")
def _solve_free(hessian, gradient, state, x, work):
    """The Newton step p on the free variables (state 0) at x into work[6]: H_FF p_F = −(H x + g)_F and p = 0 on
    the bounds, by a Cholesky factorisation of H_FF in work[:6] (work[7] holds the free indices' right-hand side)."""
    n = x.shape[0]
    free = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        if state[i] == 0:
            free[m] = i
            m += 1
    chol, step, compact = work[:6], work[6], work[7]
    for a in range(m):
        i = free[a]
        residual = gradient[i]
        for j in range(n):
            residual += hessian[i, j] * x[j]
        compact[a] = -residual
        for b in range(a + 1):
            total = hessian[i, free[b]]
            for k in range(b):
                total -= chol[a, k] * chol[b, k]
            chol[a, b] = math.sqrt(total) if a == b else total / chol[b, b]
    for a in range(m):  # L y = r, then Lᵀ p = y
        for k in range(a):
            compact[a] -= chol[a, k] * compact[k]
        compact[a] /= chol[a, a]
    for a in range(m - 1, -1, -1):
        for k in range(a + 1, m):
            compact[a] -= chol[k, a] * compact[k]
        compact[a] /= chol[a, a]
    for i in range(n):
        step[i] = 0.0
    for a in range(m):
        step[free[a]] = compact[a]


@njit(cache=True, error_model="numpy")
def box_qp_kernel(hessian, gradient, bound, x, work):
    """min ½ xᵀ H x + gᵀ x subject to −bound ≤ x_i ≤ bound, H (6, 6) symmetric positive definite, exactly: the
    compiled form of :func:`rss6_pin.sim.simulation.coulomb_friction_torque` (whose reference solve is proxsuite's).

    A primal active-set method (Nocedal & Wright, Algorithm 16.3) from x = 0: the Newton step on the free variables,
    cut at the first bound it reaches (which joins the working set); at the minimiser of a working set, the bound
    whose multiplier has the wrong sign (the gradient pushing x back inside) leaves it.  Finite for a strictly
    convex QP.  ``work`` (8, 6) holds the factorisation and the step.  Returns the iterations used, or −1 if
    :data:`BOX_QP_ITERATIONS` did not settle it.
    """
    n = x.shape[0]
    state = np.zeros(n, np.int64)  # 0 free, +1 at +bound, −1 at −bound
    step = work[6]
    for i in range(n):
        x[i] = 0.0
    at_minimum = False
    for iteration in range(BOX_QP_ITERATIONS):
        if not at_minimum:
            _solve_free(hessian, gradient, state, x, work)
            length, blocking = 1.0, -1
            for i in range(n):
                if state[i] == 0 and step[i] != 0.0:
                    room = ((bound if step[i] > 0 else -bound) - x[i]) / step[i]
                    if room < length:
                        length, blocking = room, i
            for i in range(n):
                x[i] += length * step[i]
            if blocking >= 0:
                state[blocking] = 1 if step[blocking] > 0 else -1
                x[blocking] = state[blocking] * bound
            else:
                at_minimum = True
            continue
        worst, leaving = 0.0, -1
        for i in range(n):  # the multiplier of a bound: −s_i (H x + g)_i must be >= 0
            if state[i] != 0:
                residual = gradient[i]
                for j in range(n):
                    residual += hessian[i, j] * x[j]
                if state[i] * residual > worst:
                    worst, leaving = state[i] * residual, i
        if leaving < 0:
            return iteration
        state[leaving] = 0
        at_minimum = False
    return -1


@njit(cache=True, error_model="numpy")
def second_order_step_kernel(a, response, previous_a, v, h, first, out):
    """The update of :mod:`rss6_pin.sim.simulation`'s ``"ab2"`` step, per tree velocity.

    ``response`` (nv, 2) holds W Δτ (the torque's jump since the previous step) and W (τ̃ − τ̄).  out[0] = the
    smooth part's rate ḟ = (a − W Δτ − a_prev)/h (0 on the first step), out[1] = the configuration increment
    h v + ½ h² (a + W (τ̃ − τ̄)) + ⅙ h³ ḟ, out[2] = the new velocity v + h a + ½ h² ḟ.
    """
    for j in range(a.shape[0]):
        rate = 0.0 if first else (a[j] - response[j, 0] - previous_a[j]) / h
        out[0, j] = rate
        out[1, j] = h * v[j] + 0.5 * h * h * (a[j] + response[j, 1]) + h * h * h / 6.0 * rate
        out[2, j] = v[j] + h * a[j] + 0.5 * h * h * rate


