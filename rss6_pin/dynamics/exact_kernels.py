"""Compiled exact-model paths: the open tree assembled on the constraint manifold, its tangent map, and the
motor-space terms read off a KKT solve.

The kernels serve :class:`rss6_pin.dynamics.exact.ExactModel` (universal joints at A_i), which hands them its
:class:`TreeLayout`; each call keeps its NumPy reference there (``engine="numpy"``), which the tests compare with
to rounding:

- :func:`tree_state_kernel`: the tree's (q, v) for motor angles and a platform pose, given the platform twist or
  the motor rates, with the tangent map S (v = S u) and the drift a₀ (a = S u̇ + a₀ on the closures).  q is
  :meth:`ExactModel._configuration` in closed form; S and a₀ are :meth:`ExactModel._projection`'s, with G written
  from the geometry (the reference reads Pinocchio's frame Jacobians): leg i's rows are the velocity of the
  coupler end B_i (motor i about z⁽ⁱ⁾, the first joint at A_i about z⁽ⁱ⁾, the second about its axis a_i) minus
  that of the platform point B_i, and the drift γ = Ġ v is the difference of the two points' accelerations at
  zero joint accelerations, in closed form.
- :func:`platform_state_kernel`: one pose's inverse kinematics, J and its quick singularity tests, before the
  tree state along the twist; :func:`projected_torque_kernel` and :func:`projected_terms_kernel` then give the
  inverse and forward dynamics from one RNEA (and a CRBA): Jᵀ(τ − K_v θ̇) = Sᵀ RNEA(q, v, S ξ̇ + a₀).
- :func:`motor_space_kernel`: M(θ) and h(θ, θ̇) of τ = M θ̈ + h from one ``constraintDynamics`` at τ = 0.  The
  motor block of the inverse KKT matrix is M⁻¹ (the tangent-space projection S (SᵀMS)⁻¹ Sᵀ, with S's motor rows
  the identity), and the acceleration at τ = 0 is θ̈₀ = −M⁻¹ h.

No array is assigned to a slice here (each such assignment compiles a shape check with its message, seconds of
compile time): the copies are loops.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin._jit import cross, invert, one_norm, solve6
from rss6_pin.kinematics.kernels import finite_kernel, jacobian_kernel, poses_check_kernel

#: Columns of the per-leg index table (:func:`leg_indices`): q and v indices of the motor and the two A_i joints.
MOTOR_Q, FIRST_Q, SECOND_Q, MOTOR_V, FIRST_V, SECOND_V = range(6)
#: The kernels' status: assembled; a quick test failed (a closure block, J or J_q too badly conditioned to decide
#: here: the caller decides with its reference); a leg out of reach (Γ_i < 0); an input that fails the checks of
#: rss6_pin.kinematics.position.as_poses (the caller runs them, for their message).
ASSEMBLED, DOUBTFUL, UNREACHABLE, INVALID = 0, 1, 2, 3


class TreeLayout(NamedTuple):
    """A universal-joint :class:`rss6_pin.dynamics.exact.ExactModel` as :func:`tree_state_kernel` and
    :func:`platform_state_kernel` read it, with their quick tests' bounds
    (:attr:`rss6_pin.dynamics.exact.ExactModel.tree_layout`).

    The kernels take it as ``tuple(layout)``, its fields as a plain tuple, and name it again on entry: Numba types
    a plain tuple in its C dispatcher, a NamedTuple in Python (a µs per call).
    """

    design: np.ndarray  #: the design as the kinematics kernels read it (``DesignArrays.record``)
    geometry: np.ndarray  #: (6, 15) the design's packed geometry, per leg [O_i, b_i, R_i row-major]
    l1_m: float
    l2_m: float
    frames: np.ndarray  #: (6, 3, 3) the couplers' home frames (:func:`rss6_pin.dynamics.urdf.coupler_frames`)
    legs: np.ndarray  #: (6, 6) :func:`leg_indices`
    platform_q: int  #: the free flyer's first q index
    platform_v: int  #: ... and its first v index
    home: np.ndarray  #: (3,) the free flyer's placement
    min_abs_jq_m2: float  #: a pose passes if every |J_q,ii| exceeds this (l1 l2 / TYPE_ONE_LIMIT) ...
    max_condition: float  #: ... J's 1-norm condition number is within this (SINGULAR_CONDITION / 6) ...
    max_closure_condition: float  #: ... and the closure block's within this (SINGULAR_CONDITION / 18)
    max_coordinate_m: float  #: the inputs pass if finite, their coordinates within this ...
    orthonormal_tol: float  #: ... and R a rotation to this (as ``as_poses``)


def leg_indices(chain) -> np.ndarray:
    """Per leg, the q and v indices [motor, first and second joint at A_i] of a universal-joint chain, (6, 6)."""
    passive_v = chain.passive_v.reshape(6, 2)
    return np.ascontiguousarray(np.column_stack([chain.motor_q, chain.gimbal_q, chain.motor_v, passive_v]),
                                dtype=np.int64)


@njit(cache=True, error_model="numpy")
def quaternion_kernel(r, out):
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
def tree_states_kernel(fields, theta, position, rotation, rates, q, v, s, a0, status):
    """:func:`tree_state_kernel` with motor rates at K states in one call: θ, θ̇ (K, 6) and the poses (K, 3),
    (K, 3, 3) into q (K, nq), v (K, nv), s (K, nv, 6), a0 (K, nv) and each state's status (K,) (a run's record: the
    dispatch of K single calls costs more than their arithmetic)."""
    for k in range(theta.shape[0]):
        status[k] = tree_state_kernel(fields, theta[k], position[k], rotation[k], rates[k], True,
                                      (q[k], v[k], s[k], a0[k]))[0]


@njit(cache=True, error_model="numpy")
def tree_state_kernel(fields, theta, position, rotation, rates, motor_rates, out):
    """The tree on the closures of a :class:`TreeLayout`'s ``fields`` for θ (6,), the pose (3,), (3, 3) and rates
    (6,); see the module.

    ``rates`` are the motor rates θ̇ when ``motor_rates``, else the platform's world twist [v; ω].  Writes in place
    ``out`` = (q, v, s, a0): q, v (zero where this chain has no joint), and the tangent-space map s (nv, 6) with
    its drift a0 (nv,): v = s u and every closed-chain acceleration is a = s u̇ + a0, u being the rates (the world
    twist, whose u̇ is [p̈; ω̇]), as :meth:`rss6_pin.dynamics.exact.ExactModel._projection`.  Returns (status,
    max |B_i(coupler) − B_i(platform)| [m], max |G v| [m/s]); status :data:`DOUBTFUL` when the dependent block of
    G has a 1-norm condition number above ``max_closure_condition``: the caller then decides with its reference.
    """
    model = TreeLayout(*fields)
    geometry, l1, l2, frames, legs = model.geometry, model.l1_m, model.l2_m, model.frames, model.legs
    platform_q, platform_v, home, limit = model.platform_q, model.platform_v, model.home, model.max_closure_condition
    q, v, s, a0 = out
    columns, b_world = np.empty((6, 5, 3)), np.empty(3)
    closure_m = 0.0
    for k in range(6):
        for i in range(3):
            b_world[i] = position[i] + (rotation[i, 0] * geometry[k, 3] + rotation[i, 1] * geometry[k, 4]
                                        + rotation[i, 2] * geometry[k, 5])
        alpha, beta = _leg_configuration(geometry, l1, l2, frames[k], k, theta[k], b_world, columns[k])
        q[legs[k, MOTOR_Q]], q[legs[k, FIRST_Q]], q[legs[k, SECOND_Q]] = theta[k], alpha, beta
        square = 0.0
        for i in range(3):
            square += (columns[k, 3, i] - b_world[i]) ** 2
        closure_m = max(closure_m, math.sqrt(square))
    for i in range(3):
        q[platform_q + i] = position[i] - home[i]
    quaternion_kernel(rotation, q[platform_q + 3:platform_q + 7])
    g, free = np.empty((18, 24)), np.empty(6)
    _closure_matrix(geometry, position, rotation, columns, g)
    if motor_rates:
        for i in range(6):
            free[i] = rates[i]
    else:  # world twist → local [v; ω]
        linear, angular = rotation.T @ rates[:3], rotation.T @ rates[3:]
        for i in range(3):
            free[i], free[3 + i] = linear[i], angular[i]
    solved, s_local, inverse, dependent = np.zeros(24), np.zeros((24, 6)), np.empty((18, 18)), np.empty(18, np.int64)
    condition, residual = _solve_closures(g, motor_rates, free, solved, s_local, inverse, dependent)
    if not condition <= limit:
        return DOUBTFUL, closure_m, residual
    gamma, offset, drift = np.empty(18), np.zeros(6), np.zeros(24)
    _drift(geometry, rotation, columns, solved, gamma)
    if not motor_rates:  # the local acceleration of zero [p̈; ω̇], −ω × v; and u = [Rᵀ, Rᵀ] ξ
        offset[0], offset[1], offset[2] = -(free[4] * free[2] - free[5] * free[1]), -(
            free[5] * free[0] - free[3] * free[2]), -(free[3] * free[1] - free[4] * free[0])
    for row in range(24):  # a₀ = s_local offset − (dependent block)⁻¹ γ in the dependent rows
        for j in range(3):
            drift[row] += s_local[row, j] * offset[j]
    for row in range(18):
        for c in range(18):
            drift[dependent[row]] -= inverse[row, c] * gamma[c]
    _scatter(legs, platform_v, rotation, motor_rates, solved, s_local, drift, v, s, a0)
    return ASSEMBLED, closure_m, residual


@njit(cache=True, error_model="numpy")
def platform_state_kernel(fields, position, rotation, twist, kinematics):
    """One pose (3,), (3, 3) and world twist (6,) of a :class:`TreeLayout`'s ``fields``: inverse kinematics and J
    (written into the (1, ...) arrays of ``kinematics`` = (θ, Γ, J_q, J, J⁻¹ (6, 6)) as
    :func:`rss6_pin.kinematics.kernels.jacobian_kernel` does) and the quick singularity tests, for
    :func:`tree_state_kernel` along the twist after it.

    The inputs pass if finite, within ``max_coordinate_m`` and, for R, a rotation to ``orthonormal_tol`` (as
    ``as_poses``); a pose passes if every |J_q,ii| exceeds ``min_abs_jq_m2`` and J's 1-norm condition number is
    within ``max_condition``.  Returns :data:`ASSEMBLED` if both pass (the tree state is then to be computed),
    else the status.
    """
    model = TreeLayout(*fields)
    theta, gamma, jq, jac, jac_inv = kinematics
    if not (finite_kernel(twist)
            and poses_check_kernel(position.reshape(1, 3), rotation.reshape(1, 3, 3), model.max_coordinate_m,
                                   model.orthonormal_tol)):
        return INVALID
    if jacobian_kernel(model.design, position.reshape(1, 3), rotation.reshape(1, 3, 3), -1.0, theta, gamma,
                       np.empty((1, 6, 6)), jq, jac) >= 0:
        return UNREACHABLE
    if not (np.abs(jq).min() > model.min_abs_jq_m2 and invert(jac[0], jac_inv)
            and one_norm(jac[0]) * one_norm(jac_inv) <= model.max_condition):
        return DOUBTFUL
    return ASSEMBLED


@njit(cache=True, error_model="numpy")
def projected_torque_kernel(s, force, jac_inv, viscous, theta_dot, torque):
    """τ (6,) in place from the tree's generalised forces ``force`` (nv,) = RNEA(q, v, s ξ̇ + a0) of a platform
    motion: Jᵀ(τ − K_v θ̇) = sᵀ f (the virtual work of the motors equals the tree's along the closures)."""
    projected = s.T @ force
    for i in range(6):
        total = 0.0
        for j in range(6):
            total += jac_inv[j, i] * projected[j]
        torque[i] = total + viscous * theta_dot[i]


@njit(cache=True, error_model="numpy")
def projected_terms_kernel(s, mass, bias_force, jac, viscous, theta_dot, tau, mass_x, bias_x, twist_dot):
    """The dynamics projected on the rates u of s (v = s u, a = s u̇ + a0): M_u = sᵀ M s and h_u = sᵀ f₀ + Jᵀ K_v θ̇
    (in place) from the tree's M (its upper triangle is read) and f₀ = RNEA(q, v, a0), θ̇ = J u (J is the identity
    for motor rates); then, unless ``tau`` is empty, u̇ (6,) with M_u u̇ = Jᵀ τ − h_u.  Returns False if M_u is
    singular."""
    full = np.empty_like(mass)
    for i in range(mass.shape[0]):
        for j in range(mass.shape[0]):
            full[i, j] = mass[i, j] if i <= j else mass[j, i]
    product = s.T @ full @ s
    projected = s.T @ bias_force
    for i in range(6):
        total = 0.0
        for j in range(6):
            mass_x[i, j] = 0.5 * (product[i, j] + product[j, i])
            total += jac[j, i] * viscous * theta_dot[j]
        bias_x[i] = projected[i] + total
    if tau.size == 0:
        return True
    for i in range(6):
        total = 0.0
        for j in range(6):
            total += jac[j, i] * tau[j]
        twist_dot[i] = total - bias_x[i]
    return solve6(mass_x.copy(), twist_dot)


@njit(cache=True, error_model="numpy")
def _closure_matrix(geometry, position, rotation, columns, g):
    """G (18, 24) in the world frame from the legs' ``columns`` of :func:`_leg_configuration`: leg k's rows are
    d/dt (B_k(coupler) − B_k(platform)) over [motor, first, second joint of each leg (0-17), platform v, ω (18-23)],
    the free flyer's v and ω being in the platform frame."""
    g[:] = 0.0
    arm_o, arm_a, rb = np.empty(3), np.empty(3), np.empty(3)
    for k in range(6):
        z, a = columns[k, 0], columns[k, 2]
        for i in range(3):
            arm_o[i] = columns[k, 3, i] - geometry[k, i]  # B_k(coupler) − O_k
            arm_a[i] = arm_o[i] - columns[k, 1, i]  # B_k(coupler) − A_k
            rb[i] = columns[k, 4, i] + geometry[k, i] - position[i]  # R b_k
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
def _solve_closures(g, motor_rates, free, solved, s_local, inverse, dependent):
    """The velocities ``solved`` (24,) with G solved = 0 whose independent columns (the motors' when
    ``motor_rates``, else the platform's) are ``free``, and the map s_local (24, 6) of the independent rates to
    them; ``inverse`` (18, 18) gets the dependent block's inverse, ``dependent`` its columns.  Returns the block's
    1-norm condition number (inf if singular) and max |G solved|."""
    independent = np.empty(6, dtype=np.int64)
    n_free = n_dependent = 0
    for c in range(24):
        if (c < 18 and c % 3 == 0) if motor_rates else c >= 18:
            independent[n_free], n_free = c, n_free + 1
        else:
            dependent[n_dependent], n_dependent = c, n_dependent + 1
    block = np.empty((18, 18))
    for row in range(18):
        for c in range(18):
            block[row, c] = g[row, dependent[c]]
    if not invert(block, inverse):
        return np.inf, np.inf
    for j in range(6):
        s_local[independent[j], j] = 1.0
        solved[independent[j]] = free[j]
    for row in range(18):
        for j in range(6):
            total = 0.0
            for c in range(18):
                total -= inverse[row, c] * g[c, independent[j]]
            s_local[dependent[row], j] = total
            solved[dependent[row]] += total * free[j]
    residual = 0.0
    for row in range(18):
        total = 0.0
        for c in range(24):
            total += g[row, c] * solved[c]
        residual = max(residual, abs(total))
    return one_norm(block) * one_norm(inverse), residual


@njit(cache=True, error_model="numpy")
def _scatter(legs, platform_v, rotation, motor_rates, solved, s_local, drift, v, s, a0):
    """v, s and a0 in the tree's order from the compact one (per leg motor, first, second; the platform), s's
    columns turned from the local [v; ω] to the world twist unless ``motor_rates``."""
    tree = np.empty(24, dtype=np.int64)
    for k in range(6):
        tree[3 * k], tree[3 * k + 1], tree[3 * k + 2] = legs[k, MOTOR_V], legs[k, FIRST_V], legs[k, SECOND_V]
    for c in range(6):
        tree[18 + c] = platform_v + c
    for row in range(24):
        v[tree[row]], a0[tree[row]] = solved[row], drift[row]
        for c in range(6):
            if motor_rates:
                s[tree[row], c] = s_local[row, c]
            else:  # u = [Rᵀ v; Rᵀ ω]: column c of s_local diag(Rᵀ, Rᵀ)
                base = 0 if c < 3 else 3
                s[tree[row], c] = (s_local[row, base] * rotation[c - base, 0] + s_local[row, base + 1]
                                   * rotation[c - base, 1] + s_local[row, base + 2] * rotation[c - base, 2])


@njit(cache=True, error_model="numpy")
def _drift(geometry, rotation, columns, solved, gamma):
    """γ (18,) = d/dt (velocity of B_i(coupler) − velocity of B_i(platform)) at zero joint accelerations (the free
    flyer's local one included), leg by leg, from the compact velocities ``solved``: the drift G a = −γ balances.
    The vectors are 3-tuples (registers, no temporaries)."""
    linear, angular = np.zeros(3), np.zeros(3)  # ṗ, ω (world)
    for i in range(3):
        for j in range(3):
            linear[i] += rotation[i, j] * solved[18 + j]
            angular[i] += rotation[i, j] * solved[21 + j]
    rate_p, omega = (linear[0], linear[1], linear[2]), (angular[0], angular[1], angular[2])
    for k in range(6):
        rate, first, second = solved[3 * k], solved[3 * k + 1], solved[3 * k + 2]
        z, a = (columns[k, 0, 0], columns[k, 0, 1], columns[k, 0, 2]), (columns[k, 2, 0], columns[k, 2, 1],
                                                                        columns[k, 2, 2])
        link = (columns[k, 1, 0], columns[k, 1, 1], columns[k, 1, 2])
        arm = (columns[k, 3, 0] - geometry[k, 0] - link[0], columns[k, 3, 1] - geometry[k, 1] - link[1],
               columns[k, 3, 2] - geometry[k, 2] - link[2])  # B(coupler) − A
        v_a = _scale3(rate, cross(z, link))  # A's velocity
        t2, t3 = cross(z, arm), cross(a, arm)
        v_b = _add3(_add3(v_a, _scale3(rate + first, t2)), _scale3(second, t3))  # B(coupler)'s velocity
        relative = _sub3(v_b, v_a)
        acc = _scale3(rate, cross(z, v_b))
        acc = _add3(acc, _scale3(first, cross(z, relative)))
        z_v = cross(z, a)
        acc = _add3(acc, _scale3(second, _add3(cross(_scale3(rate + first, z_v), arm), cross(a, relative))))
        b = (geometry[k, 3], geometry[k, 4], geometry[k, 5])
        rb = (rotation[0, 0] * b[0] + rotation[0, 1] * b[1] + rotation[0, 2] * b[2],
              rotation[1, 0] * b[0] + rotation[1, 1] * b[1] + rotation[1, 2] * b[2],
              rotation[2, 0] * b[0] + rotation[2, 1] * b[1] + rotation[2, 2] * b[2])
        turn = cross(omega, cross(omega, rb))
        coriolis = cross(omega, rate_p)
        for i in range(3):  # minus the platform point's ω × ṗ + ω × (ω × R b)
            gamma[3 * k + i] = acc[i] - turn[i] - coriolis[i]


@njit(cache=True, error_model="numpy")
def _add3(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True, error_model="numpy")
def _sub3(a, b):
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@njit(cache=True, error_model="numpy")
def _scale3(s, a):
    return s * a[0], s * a[1], s * a[2]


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


@njit(cache=True, error_model="numpy")
def motor_load_kernel(tau_tree, motor_v, torque, viscous, v):
    """tau_tree[motor_v] = torque − viscous · v[motor_v]: the generalised forces of a plant step
    (:meth:`rss6_pin.dynamics.exact.ExactModel.constrained_acceleration`; the other entries are left as they are)."""
    for j in range(motor_v.shape[0]):
        tau_tree[motor_v[j]] = torque[j] - viscous * v[motor_v[j]]
