"""Compiled form of the decoupled model of :mod:`rss6_pin.dynamics.decoupled` (Numba): Eqs. (20), (25)-(26) at
N states, at one measured state warm-started by FK (an SMC period), and at one state with every check compiled in.

:meth:`rss6_pin.dynamics.decoupled.DecoupledModel.evaluate` with ``engine="numpy"`` is the reference; the tests
compare the two to 1e-12.  Compiled on first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin._jit import invert, one_norm
from rss6_pin.design import Design
from rss6_pin.errors import SingularPoseError
from rss6_pin.kinematics import jacobian as jacobian_module
from rss6_pin.kinematics.kernels import (
    _jacobian_dot_pose,
    _jx_jq,
    _legs,
    _raise_for_fk,
    fk_kernel,
    largest_kernel,
    plain,
    poses_check_kernel,
    smallest_abs,
)


class DecoupledInputs(NamedTuple):
    """A :class:`rss6_pin.dynamics.decoupled.DecoupledModel` as the kernels read it
    (:attr:`rss6_pin.dynamics.decoupled.DecoupledModel.kernel_inputs`).

    The kernels take it as ``tuple(inputs)``, its fields as a plain tuple, and name it again on entry
    (``DecoupledInputs(*fields)``): Numba types a plain tuple in its C dispatcher, a NamedTuple in Python (a µs
    per call, a few per cent of an SMC period).
    """

    design: np.ndarray  #: the design as the kinematics kernels read it (``DesignArrays.record``)
    l1_m: float
    l2_m: float
    platform_inertia: np.ndarray  #: (6, 6) K_p, in the platform frame
    joint_inertia_kg_m2: float  #: I_J (+ J_m)
    link_gravity_nm: float  #: k_g
    link_damping: float  #: c_d
    viscous_friction: float  #: K_v
    gravity_mps2: float  #: g
    rotate: bool  #: K turned into the world frame (the consistent variant), else K_p itself
    min_abs_jq_m2: float  #: the type I test on |J_q,ii|: l1 l2 / TYPE_ONE_LIMIT
    min_jq_ratio: float  #: the same on |J_q,ii| / (l1 l2): 1 / TYPE_ONE_LIMIT
    max_condition: float  #: the bound on κ₁(J): SINGULAR_CONDITION / 6 (κ₂ <= 6 κ₁)
    max_coordinate_m: float  #: the one-state input test on the position's coordinates
    orthonormal_tol: float  #: ... and on R's orthonormality
    pose_tolerance_m: float  #: a given pose must close the legs to this
    fk_max_iterations: int  #: the measured model's FK: Newton steps at most
    fk_branch: float  #: ... and its branch (−1: the elbow of the home pose)


@njit(cache=True, error_model="numpy")
def _matmul6(a, b, out, transpose_a=False):
    """out ← a b (or aᵀ b) for 6 × 6 matrices."""
    for i in range(6):
        for j in range(6):
            total = 0.0
            for k in range(6):
                total += (a[k, i] if transpose_a else a[i, k]) * b[k, j]
            out[i, j] = total


@njit(cache=True, error_model="numpy")
def _platform_inertia_world(k_platform, r, rotate, out):
    """K in the world frame: diag(R, R) K_p diag(R, R)ᵀ, or K_p itself when ``rotate`` is False."""
    for i in range(6):
        for j in range(6):
            if not rotate:
                out[i, j] = k_platform[i, j]
                continue
            total = 0.0
            for a in range(3):
                for b in range(3):
                    total += r[i % 3, a] * k_platform[3 * (i // 3) + a, 3 * (j // 3) + b] * r[j % 3, b]
            out[i, j] = total


@njit(cache=True, error_model="numpy")
def decoupled_kernel(fields, theta, theta_dot, position, rotation, out6, out66, out1):
    """The decoupled model (Eqs. 20, 25-26) at N states (θ, θ̇) with their platform poses, for a
    :class:`DecoupledInputs`' ``fields``.

    Fills, per state n,
    out6[n] = [ξ = J⁻¹ θ̇, G, N̂, diag J_q] (4, 6), out66[n] = [J, J⁻¹, d/dt J⁻¹, K, M̂, C] (6, 6, 6) and
    out1[n] = [closure residual max_i ||B_i − A_i| − l2| (m), κ₁(J) = ‖J‖₁ ‖J⁻¹‖₁ (inf if J is singular)],
    as :meth:`rss6_pin.dynamics.decoupled.DecoupledModel.evaluate`.
    """
    model = DecoupledInputs(*fields)
    design, l2, k_platform = model.design, model.l2_m, model.platform_inertia
    joint_inertia, link_gravity, damping = model.joint_inertia_kg_m2, model.link_gravity_nm, model.link_damping
    viscous, g, rotate = model.viscous_friction, model.gravity_mps2, model.rotate
    rcb, roa, rab = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))
    jx, jac_dot, work, work2 = np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6)), np.empty((6, 6))
    for n in range(theta.shape[0]):
        twist, gravity, bias, jq = out6[n, 0], out6[n, 1], out6[n, 2], out6[n, 3]
        jac, jac_inv, jac_inv_dot, k, mass, coriolis = (out66[n, 0], out66[n, 1], out66[n, 2], out66[n, 3],
                                                        out66[n, 4], out66[n, 5])
        _legs(design, position[n], rotation[n], theta[n], rcb, roa, rab)
        residual = 0.0
        for i in range(6):
            residual = max(residual, abs(np.sqrt(rab[i, 0] ** 2 + rab[i, 1] ** 2 + rab[i, 2] ** 2) - l2))
        out1[n, 0] = residual
        _jx_jq(design, rcb, roa, rab, jx, jq)
        for i in range(6):
            for j in range(6):
                jac[i, j] = jx[i, j] / jq[i]
        if not invert(jac, jac_inv):
            out1[n, 1] = np.inf
            continue
        out1[n, 1] = one_norm(jac) * one_norm(jac_inv)
        for i in range(6):
            twist[i] = 0.0
            for j in range(6):
                twist[i] += jac_inv[i, j] * theta_dot[n, j]
        _jacobian_dot_pose(design, rcb, roa, rab, jq, jac, twist, jac_dot)
        _matmul6(jac_inv, jac_dot, work)
        _matmul6(work, jac_inv, jac_inv_dot)
        for i in range(6):
            for j in range(6):
                jac_inv_dot[i, j] = -jac_inv_dot[i, j]
        _platform_inertia_world(k_platform, rotation[n], rotate, k)
        _matmul6(jac_inv, k, work, True)  # J⁻ᵀ K
        _matmul6(work, jac_inv, work2)
        _matmul6(work, jac_inv_dot, coriolis)
        for i in range(6):
            coriolis[i, i] += damping
            gravity[i] = link_gravity * np.cos(theta[n, i])
            for j in range(6):
                mass[i, j] = (joint_inertia if i == j else 0.0) + 0.5 * (work2[i, j] + work2[j, i])
                gravity[i] += jac_inv[j, i] * g * k[j, 2]  # J⁻ᵀ K [0 0 g 0 0 0]ᵀ
        for i in range(6):
            bias[i] = viscous * theta_dot[n, i] + gravity[i]
            for j in range(6):
                bias[i] += coriolis[i, j] * theta_dot[n, j]


@njit(cache=True, error_model="numpy")
def measured_pose_kernel(design, max_iterations, branch, theta, start, tol, position, rotation, fk_out, elbow):
    """The platform pose of ONE measured θ (6,): :func:`~rss6_pin.kinematics.kernels.fk_kernel` of the kinematics
    record ``design`` from the ``start`` pose ((3,), (3, 3)) to ``tol`` [m], at most ``max_iterations`` Newton
    steps on ``branch``, into ``position`` (1, 3) and ``rotation`` (1, 3, 3).  fk_out (1, 3) receives status,
    iterations and residual.  Returns fk_kernel's outcome: negative where FK converged."""
    for i in range(3):
        position[0, i] = start[0][i]
        for j in range(3):
            rotation[0, i, j] = start[1][i, j]
    status, iterations, residual = np.empty(1, dtype=np.int64), np.empty(1, dtype=np.int64), np.empty(1)
    bad = fk_kernel(design, theta.reshape(1, 6), position, rotation, tol, max_iterations, branch, status,
                    iterations, residual, elbow)
    fk_out[0, 0], fk_out[0, 1], fk_out[0, 2] = status[0], iterations[0], residual[0]
    return bad


@njit(cache=True, error_model="numpy")
def measured_model_kernel(fields, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs):
    """ONE state θ, θ̇ (6,) of a :class:`DecoupledInputs`' ``fields``: :func:`measured_pose_kernel` from the
    ``start`` pose to ``tol`` [m] into ``position`` (1, 3) and ``rotation`` (1, 3, 3), then
    :func:`decoupled_kernel` there into ``outs`` (its out6, out66, out1: an SMC period).

    Returns 0 if FK failed (the decoupled terms are not set); else −1 if the pose passes the quick tests of
    :func:`_check_decoupled` (min |J_q,ii| > ``min_abs_jq_m2``, bound of κ(J) <= ``max_condition``), −2 if not
    (the caller decides exactly)."""
    model = DecoupledInputs(*fields)
    out6, out66, out1 = outs
    bad = measured_pose_kernel(model.design, model.fk_max_iterations, model.fk_branch, theta, start, tol, position,
                               rotation, fk_out, elbow)
    if bad >= 0:
        return bad
    decoupled_kernel(fields, theta.reshape(1, 6), theta_dot.reshape(1, 6), position, rotation, out6, out66, out1)
    for j in range(6):
        if not abs(out6[0, 3, j]) > model.min_abs_jq_m2:  # NaN fails
            return -2
    if not out1[0, 1] <= model.max_condition:
        return -2
    return -1


def decoupled_terms(model, theta: np.ndarray, theta_dot: np.ndarray, position: np.ndarray,
                    rotation: np.ndarray) -> dict[str, np.ndarray]:
    """The terms of :meth:`rss6_pin.dynamics.decoupled.DecoupledModel.evaluate` at validated states (N, 6) and poses.

    Parameters
    ----------
    model : rss6_pin.dynamics.decoupled.DecoupledModel
        Supplies the geometry, K_p, I_J, k_g, c_d, K_v, g and the variant as the kernels read them
        (:attr:`~rss6_pin.dynamics.decoupled.DecoupledModel.kernel_inputs`).
    theta, theta_dot : ndarray (N, 6)
    position, rotation : ndarray (N, 3), (N, 3, 3)
        The platform poses of θ (the closure residual is returned for the caller's check).

    Returns
    -------
    dict
        The arrays of ``DecoupledTerms`` that depend on the state, keyed by its field names (twist, jacobian,
        jacobian_inverse, jacobian_inverse_dot, platform_inertia, mass_matrix, coriolis, gravity_torque, bias,
        closure_residual_m), each with the leading N.

    Raises
    ------
    SingularPoseError
        At a type I singularity or where J is not invertible, as ``evaluate`` (the exact condition number decides
        only when the cheap bound κ₂ ≤ 6 κ₁ cannot).
    """
    out6, out66, out1 = _decoupled_outputs(len(theta))
    decoupled_kernel(model.kernel_fields, plain(theta), plain(theta_dot), plain(position), plain(rotation), out6,
                     out66, out1)
    _check_decoupled(model.design, out6, out66, out1)
    names6 = ("twist", "gravity_torque", "bias")
    names66 = ("jacobian", "jacobian_inverse", "jacobian_inverse_dot", "platform_inertia", "mass_matrix",
               "coriolis")
    terms = {name: out6[:, i] for i, name in enumerate(names6)}
    terms.update({name: out66[:, i] for i, name in enumerate(names66)})
    terms["closure_residual_m"] = out1[:, 0]
    return terms


def measured_model(model, theta: np.ndarray, theta_dot: np.ndarray, position: np.ndarray, rotation: np.ndarray,
                   tol_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M̂ (6, 6) and N̂ (6,) of the decoupled model at ONE measured state (6,), (6,), and its pose (3,), (3, 3).

    Forward kinematics warm-started at the pose (``position``, ``rotation``) to ``tol_m``, then the decoupled
    model there: :func:`forward_kinematics` and :func:`decoupled_terms` in one compiled call (an SMC period).

    Raises
    ------
    ConvergenceError
        As :func:`forward_kinematics`.
    SingularPoseError
        As :func:`decoupled_terms`.
    """
    p, r, fk_out, elbow = np.empty((1, 3)), np.empty((1, 3, 3)), np.empty((1, 3)), np.empty((1, 6))
    out6, out66, out1 = _decoupled_outputs(1)
    status = measured_model_kernel(model.kernel_fields, plain(theta), plain(theta_dot),
                                   (plain(position), plain(rotation)), float(tol_m), p, r, fk_out, elbow,
                                   (out6, out66, out1))
    if status >= 0:
        _raise_for_fk(0, int(fk_out[0, 0]), int(fk_out[0, 1]), float(fk_out[0, 2]), elbow[0], tol_m, -1, True)
    if status == -2:  # a quick test failed: decide as decoupled_terms does
        _check_decoupled(model.design, out6, out66, out1)
    return out66[0, 4], out6[0, 2], p[0], r[0]


def _decoupled_outputs(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.empty((n, 4, 6)), np.empty((n, 6, 6, 6)), np.empty((n, 2))


def _check_decoupled(design: Design, out6: np.ndarray, out66: np.ndarray, out1: np.ndarray) -> None:
    """The refusals of ``evaluate`` on the kernel's outputs: a type I pose, or J not invertible."""
    if not smallest_abs(out6[:, 3]) / (design.l1 * design.l2) > 1.0 / jacobian_module.TYPE_ONE_LIMIT:
        jacobian_module.check_type_one(design, out6[:, 3])  # raises, with its message
    if not largest_kernel(out1[:, 1].copy()) <= jacobian_module.SINGULAR_CONDITION / 6:
        jacobian_module.checked_inverse(out66[:, 0])  # decides exactly: raises, or J is invertible
        bad = ~(out1[:, 1] <= jacobian_module.SINGULAR_CONDITION / 6)
        if np.any(~np.isfinite(out1[bad, 1])):  # singular in the kernel's pivoting yet not refused above
            raise SingularPoseError("type II (J = J_q⁻¹ J_x not invertible)", np.inf,
                                    jacobian_module.SINGULAR_CONDITION)


@njit(cache=True, error_model="numpy")
def decoupled_state_kernel(fields, theta, theta_dot, position, rotation, out):
    """ONE state θ, θ̇ (6,) at its pose (3,), (3, 3) of a :class:`DecoupledInputs`' ``fields``:
    :func:`decoupled_kernel` into ``out`` (7, 6, 6), with every test of
    :meth:`rss6_pin.dynamics.decoupled.DecoupledModel.evaluate`'s checked path.

    ``out`` holds the kernel's out66 in out[:6], its out6 in out[6, :4] and its out1 in out[6, 4, :2] (one
    allocation for the one-state call of a few µs).

    Returns True if θ and θ̇ are finite, the pose passes :func:`poses_check_kernel` (``max_coordinate_m``,
    ``orthonormal_tol``) and closes the legs to ``pose_tolerance_m``, every |J_q,ii| / (l1 l2) and κ₁(J) are
    within their bounds (the quick tests of :func:`_check_decoupled`, in the same arithmetic) and N̂ is finite.
    """
    model = DecoupledInputs(*fields)
    l1, l2 = model.l1_m, model.l2_m
    for j in range(6):
        if not (np.isfinite(theta[j]) and np.isfinite(theta_dot[j])):
            return False
    p, r = position.reshape(1, 3), rotation.reshape(1, 3, 3)
    if not poses_check_kernel(p, r, model.max_coordinate_m, model.orthonormal_tol):
        return False
    out6, out1 = out[6, :4], out[6, 4, :2]
    decoupled_kernel(fields, theta.reshape(1, 6), theta_dot.reshape(1, 6), p, r, out6.reshape(1, 4, 6),
                     out[:6].reshape(1, 6, 6, 6), out1.reshape(1, 2))
    if not (out1[0] <= model.pose_tolerance_m and out1[1] <= model.max_condition):  # NaN fails
        return False
    for j in range(6):
        if not (abs(out6[3, j]) / (l1 * l2) > model.min_jq_ratio and np.isfinite(out6[2, j])):
            return False
    return True


def decoupled_state(fields: tuple, theta: np.ndarray, theta_dot: np.ndarray, position: np.ndarray,
                    rotation: np.ndarray) -> tuple | None:
    """The terms of :func:`decoupled_terms` at ONE state (6,), (6,) and its pose (3,), (3, 3), plain float arrays,
    in one compiled call with every check (:func:`decoupled_state_kernel`, the model as the fields of its
    :class:`DecoupledInputs`).

    Returns every field of ``DecoupledTerms`` without the leading axis, the inputs included, in the order of its
    fields, or None if a test failed: the caller's checked path then raises the error that names it.
    """
    out = np.empty((7, 6, 6))
    if not decoupled_state_kernel(fields, theta, theta_dot, position, rotation, out):
        return None
    vectors = out[6]  # [twist, G, N̂, diag J_q, (closure residual, κ₁)] (decoupled_kernel's out6 and out1)
    return (theta, theta_dot, position, rotation, vectors[4, 0], vectors[0], out[0], out[1], out[2], out[3], out[4],
            out[5], vectors[1], vectors[2])
