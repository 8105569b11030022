"""Compiled assembly of the open tree on the constraint manifold, and the motor-space terms read off a KKT solve.

Two kernels serve :class:`rss6_pin.exact.ExactModel` (universal joints at A_i), each with a NumPy reference
there that the tests compare it with to rounding:

- :func:`tree_state_kernel`: the tree's (q, v) for motor angles and a platform pose, given the platform twist or
  the motor rates.  q is :meth:`ExactModel._configuration` in closed form; v solves the velocity closures
  G v = 0 (18 rows, world frame) for the dependent joints, as :meth:`ExactModel._projection` does with
  Pinocchio's frame Jacobians.  Here G is written from the geometry: leg i's rows are the velocity of the coupler
  end B_i (motor i about z⁽ⁱ⁾, the first joint at A_i about z⁽ⁱ⁾, the second about its axis a_i) minus that of
  the platform point B_i (the free flyer's [v; ω] in the platform frame).
- :func:`motor_space_kernel`: M(θ) and h(θ, θ̇) of τ = M θ̈ + h from one ``constraintDynamics`` at τ = 0.  The
  motor block of the inverse KKT matrix is M⁻¹ (the tangent-space projection S (SᵀMS)⁻¹ Sᵀ, with S's motor rows
  the identity), and the acceleration at τ = 0 is θ̈₀ = −M⁻¹ h.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .kernels import invert, jacobian_rate_kernel, one_norm

#: Columns of the per-leg index table (:func:`leg_indices`): q and v indices of the motor and the two A_i joints.
MOTOR_Q, FIRST_Q, SECOND_Q, MOTOR_V, FIRST_V, SECOND_V = range(6)
#: The kernels' status: assembled; a quick test failed (a closure block, J or J_q too badly conditioned to decide
#: here: the caller decides with its reference); a leg out of reach (Γ_i < 0).
ASSEMBLED, DOUBTFUL, UNREACHABLE = 0, 1, 2


def leg_indices(chain) -> np.ndarray:
    """Per leg, the q and v indices [motor, first and second joint at A_i] of a universal-joint chain, (6, 6)."""
    passive_v = chain.passive_v.reshape(6, 2)
    return np.ascontiguousarray(np.column_stack([chain.motor_q, chain.gimbal_q, chain.motor_v, passive_v]),
                                dtype=np.int64)


@njit(cache=True, error_model="numpy")
def _quaternion(r, out):
    """out ← (x, y, z, w) of the rotation matrix r, by Eigen's algorithm (so equal to ``pin.Quaternion(r)``)."""
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    if trace > 0.0:
        t = math.sqrt(trace + 1.0)
        out[3] = 0.5 * t
        t = 0.5 / t
        out[0], out[1], out[2] = (r[2, 1] - r[1, 2]) * t, (r[0, 2] - r[2, 0]) * t, (r[1, 0] - r[0, 1]) * t
        return
    i = 0
    if r[1, 1] > r[0, 0]:
        i = 1
    if r[2, 2] > r[i, i]:
        i = 2
    j, k = (i + 1) % 3, (i + 2) % 3
    t = math.sqrt(r[i, i] - r[j, j] - r[k, k] + 1.0)
    out[i] = 0.5 * t
    t = 0.5 / t
    out[3] = (r[k, j] - r[j, k]) * t
    out[j] = (r[j, i] + r[i, j]) * t
    out[k] = (r[k, i] + r[i, k]) * t


@njit(cache=True, error_model="numpy")
def _leg_configuration(geometry, l1, l2, frame, k, theta_k, b_world, columns):
    """The A_i joint angles (α, β) of leg k, and its rows' geometry in ``columns`` (5, 3):
    [z⁽ᵏ⁾, A_k − O_k, second-joint axis a_k, coupler end B_k (from the angles), B_k(platform) − O_k]."""
    c, s = math.cos(theta_k), math.sin(theta_k)
    x_link, y_link, z = np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        x_track, y_track, z[i] = geometry[k, 6 + 3 * i], geometry[k, 7 + 3 * i], geometry[k, 8 + 3 * i]
        x_link[i], y_link[i] = c * x_track + s * y_track, -s * x_track + c * y_track
    d0 = d1 = d2 = 0.0
    for i in range(3):  # the coupler direction in the input link's frame
        step = (b_world[i] - geometry[k, i] - l1 * x_link[i]) / l2
        d0, d1, d2 = d0 + step * x_link[i], d1 + step * y_link[i], d2 + step * z[i]
    gamma = math.atan2(frame[1, 2], frame[0, 2])  # the home coupler frame's z = (cos γ, sin γ, 0)
    wrapped = math.atan2(d0, -d1) - gamma
    alpha = math.atan2(math.sin(wrapped), math.cos(wrapped))
    ca, sa = math.cos(alpha), math.sin(alpha)
    u0, u1 = ca * d0 + sa * d1, -sa * d0 + ca * d1
    beta = math.atan2(u0 * frame[0, 1] + u1 * frame[1, 1] + d2 * frame[2, 1],
                      u0 * frame[0, 0] + u1 * frame[1, 0] + d2 * frame[2, 0])
    cb, sb = math.cos(beta), math.sin(beta)
    f0, f1, f2 = (cb * frame[0, 0] + sb * frame[0, 1], cb * frame[1, 0] + sb * frame[1, 1],
                  cb * frame[2, 0] + sb * frame[2, 1])  # the coupler axis F Rz(β) e_x in the gimbal frame
    along = ca * f0 - sa * f1, sa * f0 + ca * f1, f2  # ... turned by Rz(α) into the link frame
    axis = ca * frame[0, 2] - sa * frame[1, 2], sa * frame[0, 2] + ca * frame[1, 2], frame[2, 2]  # Rz(α) F e_z
    for i in range(3):
        columns[0, i], columns[1, i] = z[i], l1 * x_link[i]
        columns[2, i] = axis[0] * x_link[i] + axis[1] * y_link[i] + axis[2] * z[i]
        columns[3, i] = geometry[k, i] + columns[1, i] + l2 * (along[0] * x_link[i] + along[1] * y_link[i]
                                                                + along[2] * z[i])
        columns[4, i] = b_world[i] - geometry[k, i]
    return alpha, beta


@njit(cache=True, error_model="numpy")
def tree_state_kernel(geometry, l1, l2, frames, legs, platform_q, platform_v, home, theta, position, rotation,
                      rates, motor_rates, limit, q, v):
    """(q, v) of the tree on the closures for θ (6,), the pose (3,), (3, 3) and rates (6,); see the module.

    ``rates`` are the motor rates θ̇ when ``motor_rates``, else the platform's world twist [v; ω].  ``legs`` is
    :func:`leg_indices`; ``platform_q``, ``platform_v`` the free flyer's first q and v index; ``home`` its
    placement.  q and v (zero where this chain has no joint) are written in place.  Returns (status,
    max |B_i(coupler) − B_i(platform)| [m], max |G v| [m/s]); status :data:`DOUBTFUL` when the dependent block of
    G has a 1-norm condition number above ``limit``: the caller then decides with its reference.
    """
    columns, b_world = np.empty((6, 5, 3)), np.empty(3)
    closure_m = 0.0
    for k in range(6):
        for i in range(3):
            b_world[i] = position[i] + (rotation[i, 0] * geometry[k, 3] + rotation[i, 1] * geometry[k, 4]
                                        + rotation[i, 2] * geometry[k, 5])
        alpha, beta = _leg_configuration(geometry, l1, l2, frames[k], k, theta[k], b_world, columns[k])
        q[legs[k, MOTOR_Q]], q[legs[k, FIRST_Q]], q[legs[k, SECOND_Q]] = theta[k], alpha, beta
        closure_m = max(closure_m, math.sqrt(((columns[k, 3] - b_world) ** 2).sum()))
    for i in range(3):
        q[platform_q + i] = position[i] - home[i]
    _quaternion(rotation, q[platform_q + 3:platform_q + 7])
    g, free, solved = np.empty((18, 24)), np.empty(6), np.zeros(24)
    _closure_matrix(geometry, position, rotation, columns, g)
    if motor_rates:
        free[:] = rates
    else:
        free[:3], free[3:] = rotation.T @ rates[:3], rotation.T @ rates[3:]  # world twist → local [v; ω]
    condition, residual = _solve_closures(g, motor_rates, free, solved)
    if not condition <= limit:
        return DOUBTFUL, closure_m, residual
    for k in range(6):
        for joint in range(3):
            v[legs[k, MOTOR_V + joint]] = solved[3 * k + joint]
    v[platform_v:platform_v + 6] = solved[18:]
    return ASSEMBLED, closure_m, residual


@njit(cache=True, error_model="numpy")
def platform_state_kernel(geometry, l1, l2, frames, legs, platform_q, platform_v, home, position, rotation, twist,
                          limits, theta, gamma, jq, jac, jac_dot, q, v):
    """One pose (3,), (3, 3) and world twist (6,): inverse kinematics, J and J̇ (written into the (1, ...) arrays
    ``theta``, ``gamma``, ``jq``, ``jac``, ``jac_dot``, as :func:`rss6_pin.kernels.jacobian_rate_kernel`), the
    quick singularity tests, then :func:`tree_state_kernel` along the twist.

    ``limits`` = [l1 l2 / TYPE_ONE_LIMIT (m²), SINGULAR_CONDITION / 6, SINGULAR_CONDITION / 18]: a pose passes if
    every |J_q,ii| exceeds the first, J's 1-norm condition number is within the second and the closure block's
    within the third.  Returns (status, max |B_i(coupler) − B_i(platform)| [m], max |G v| [m/s]).
    """
    if jacobian_rate_kernel(geometry, l1, l2, position.reshape(1, 3), rotation.reshape(1, 3, 3),
                            twist.reshape(1, 6), -1.0, theta, gamma, jq, jac, jac_dot) >= 0:
        return UNREACHABLE, np.inf, np.inf
    inverse = np.empty((6, 6))
    if not (np.abs(jq).min() > limits[0] and invert(jac[0], inverse)
            and one_norm(jac[0]) * one_norm(inverse) <= limits[1]):
        return DOUBTFUL, np.inf, np.inf
    return tree_state_kernel(geometry, l1, l2, frames, legs, platform_q, platform_v, home, theta[0], position,
                             rotation, twist, False, limits[2], q, v)


@njit(cache=True, error_model="numpy")
def _closure_matrix(geometry, position, rotation, columns, g):
    """G (18, 24) in the world frame from the legs' ``columns`` of :func:`_leg_configuration`: leg k's rows are
    d/dt (B_k(coupler) − B_k(platform)) over [motor, first, second joint of each leg (0-17), platform v, ω (18-23)],
    the free flyer's v and ω being in the platform frame."""
    g[:] = 0.0
    for k in range(6):
        z, a = columns[k, 0], columns[k, 2]
        arm_o = columns[k, 3] - geometry[k, :3]  # B_k(coupler) − O_k
        arm_a = arm_o - columns[k, 1]  # B_k(coupler) − A_k
        rb = columns[k, 4] + geometry[k, :3] - position  # R b_k
        for i in range(3):
            j, m = (i + 1) % 3, (i + 2) % 3
            row = 3 * k + i
            g[row, 3 * k] = z[j] * arm_o[m] - z[m] * arm_o[j]
            g[row, 3 * k + 1] = z[j] * arm_a[m] - z[m] * arm_a[j]
            g[row, 3 * k + 2] = a[j] * arm_a[m] - a[m] * arm_a[j]
            for c in range(3):  # minus the platform point's velocity R v + (R b) × (R ω)
                g[row, 18 + c] = -rotation[i, c]
                g[row, 21 + c] = rb[j] * rotation[m, c] - rb[m] * rotation[j, c]


@njit(cache=True, error_model="numpy")
def _solve_closures(g, motor_rates, free, solved):
    """solved (24,) ← the velocities with G solved = 0 whose independent columns (the motors' when
    ``motor_rates``, else the platform's) are ``free``; returns the dependent block's 1-norm condition number (inf
    if singular) and max |G solved|."""
    independent = np.empty(6, dtype=np.int64)
    dependent = np.empty(18, dtype=np.int64)
    n_free = n_dependent = 0
    for c in range(24):
        if (c < 18 and c % 3 == 0) if motor_rates else c >= 18:
            independent[n_free], n_free = c, n_free + 1
        else:
            dependent[n_dependent], n_dependent = c, n_dependent + 1
    block, inverse = np.empty((18, 18)), np.empty((18, 18))
    for row in range(18):
        for c in range(18):
            block[row, c] = g[row, dependent[c]]
    if not invert(block, inverse):
        return np.inf, np.inf
    rhs = np.zeros(18)
    for row in range(18):
        for j in range(6):
            rhs[row] -= g[row, independent[j]] * free[j]
    for c in range(6):
        solved[independent[c]] = free[c]
    for row in range(18):
        total = 0.0
        for c in range(18):
            total += inverse[row, c] * rhs[c]
        solved[dependent[row]] = total
    residual = 0.0
    for row in range(18):
        total = 0.0
        for c in range(24):
            total += g[row, c] * solved[c]
        residual = max(residual, abs(total))
    return one_norm(block) * one_norm(inverse), residual


@njit(cache=True, error_model="numpy")
def motor_space_kernel(solved, rows, acceleration, motor_v, viscous, theta_dot, mass, bias):
    """M (6, 6) and h (6,) in place from the KKT back-substitution ``solved`` of the six unit motor torques (its
    motor ``rows`` are M⁻¹) and the tree ``acceleration`` at τ = 0: M = (M⁻¹)⁻¹ symmetrised, h = −M θ̈₀ + K_v θ̇.
    Returns False if M⁻¹ is singular."""
    inverse, full = np.empty((6, 6)), np.empty((6, 6))
    for i in range(6):
        for j in range(6):
            inverse[i, j] = 0.5 * (solved[rows[i], j] + solved[rows[j], i])
    if not invert(inverse, full):
        return False
    for i in range(6):
        for j in range(6):
            mass[i, j] = 0.5 * (full[i, j] + full[j, i])
    for i in range(6):
        total = 0.0
        for j in range(6):
            total += mass[i, j] * acceleration[motor_v[j]]
        bias[i] = viscous * theta_dot[i] - total
    return True
