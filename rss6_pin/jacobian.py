"""Velocity Jacobians and singularity measures (paper §3.2, Eqs. 9-11).

Twists are ξ = [v; ω]: the linear velocity of the platform origin and the
angular velocity, both in the world frame (SPEC).  Eq. (9) for leg i,

    r_AB · v + ω · (r_CB × r_AB) = θ̇_i z⁽ⁱ⁾ · (r_OA × r_AB),

stacked over the legs is J_x ξ = J_q θ̇ (Eq. 10), so θ̇ = J ξ with J = J_q⁻¹ J_x
(Eq. 11).  The paper writes Ẋ with Euler-angle rates; this module uses the
twist, which has no representation singularity at the home orientation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .design import Design
from .errors import InvalidInputError, SingularPoseError
from .kinematics import (
    as_poses,
    base_points,
    input_link_tips,
    inverse_kinematics,
    motor_axes,
    platform_points,
)
from .rotations import cross

#: Above this condition number a Jacobian is treated as singular (type II).
SINGULAR_CONDITION = 1e8
#: Type I limit on l1 l2 / |J_q,ii| = 1 / sin(angle between input link and coupler).  Γ_i carries a
#: rounding error of ~1e-16 m², so |J_q,ii| = l1 √Γ_i is accurate to ~1e-16 / Γ_i; at this limit
#: (Γ_i ≈ (1e-5 l2)² ≈ 8e-12 m²) that is still ~1e-5 relative.  Closer poses are refused.
TYPE_ONE_LIMIT = 1e5


@dataclass(frozen=True)
class LegVectors:
    """World-frame leg vectors of N poses, each of shape (N, 6, 3) [m].

    ``theta`` (N, 6) holds the motor angles they were built from.
    """

    theta: np.ndarray
    r_cb: np.ndarray  # R b_i: platform origin C to B_i
    r_oa: np.ndarray  # O_i to A_i
    r_ab: np.ndarray  # A_i to B_i


def leg_vectors(design: Design, position: np.ndarray, rotation: np.ndarray, single: bool = False) -> LegVectors:
    """Leg vectors for validated poses of shapes (N, 3), (N, 3, 3); ``single`` words errors for one pose."""
    theta = inverse_kinematics(design, position[0], rotation[0])[None] if single else (
        inverse_kinematics(design, position, rotation))
    r_cb = np.einsum("nij,kj->nki", rotation, platform_points(design))
    tips = input_link_tips(design, theta)
    r_ab = position[:, None, :] + r_cb - tips
    return LegVectors(theta=theta, r_cb=r_cb, r_oa=tips - base_points(design), r_ab=r_ab)


def _jx(legs: LegVectors) -> np.ndarray:
    return np.concatenate([legs.r_ab, cross(legs.r_cb, legs.r_ab)], axis=-1)


def _jq_diagonal(design: Design, legs: LegVectors) -> np.ndarray:
    return np.einsum("kj,nkj->nk", motor_axes(design), cross(legs.r_oa, legs.r_ab))


def _squeeze(array: np.ndarray, single: bool) -> np.ndarray:
    return array[0] if single else array


def jacobian_x(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_x of Eq. (10): row i is [r_AB,iᵀ, (r_CB,i × r_AB,i)ᵀ] [m], shape (6, 6) or (N, 6, 6)."""
    p, r, single = as_poses(position, rotation)
    return _squeeze(_jx(leg_vectors(design, p, r, single)), single)


def jacobian_q(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_q of Eq. (10): diag(z⁽ⁱ⁾ · (r_OA,i × r_AB,i)) [m²], shape (6, 6) or (N, 6, 6)."""
    p, r, single = as_poses(position, rotation)
    diag = _jq_diagonal(design, leg_vectors(design, p, r, single))
    return _squeeze(diag[..., None] * np.eye(6), single)


def jacobian(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J = J_q⁻¹ J_x of Eq. (11), mapping the world twist [v; ω] to θ̇.

    Returns shape (6, 6) or (N, 6, 6); columns 0-2 in rad/m, 3-5 in rad/rad.

    Raises
    ------
    SingularPoseError
        At a type I singularity (some l1 l2 / |J_q,ii| above TYPE_ONE_LIMIT).
    """
    p, r, single = as_poses(position, rotation)
    legs = leg_vectors(design, p, r, single)
    diag = _jq_diagonal(design, legs)
    _check_type_one(design, diag)
    return _squeeze(_jx(legs) / diag[..., None], single)


def _check_type_one(design: Design, jq_diagonal: np.ndarray) -> None:
    scale = design.l1 * design.l2
    worst = np.min(np.abs(jq_diagonal)) / scale
    if not worst > 1.0 / TYPE_ONE_LIMIT:
        raise SingularPoseError("type I (input link and coupler aligned)", 1.0 / max(worst, 1e-300),
                                TYPE_ONE_LIMIT)


@dataclass(frozen=True)
class SingularityMeasures:
    """Singularity measures of N poses, each an array of shape (N,) (or a float for one pose).

    Attributes
    ----------
    det_jq : type I measure det J_q [m¹²]; zero when a leg's input link and coupler align.
    det_jx : type II measure det J_x [m⁹]; zero when the platform gains a freedom.
    condition : 2-norm condition number of the homogeneous Jacobian
        J_h = [J_v, J_ω / L], whose rotational columns are scaled by the
        characteristic length L = ``length_m`` (default the platform radius r_p).
    length_m : the characteristic length L used [m].
    """

    det_jq: np.ndarray
    det_jx: np.ndarray
    condition: np.ndarray
    length_m: float


def singularity_measures(
    design: Design,
    position: ArrayLike,
    rotation: ArrayLike,
    length_m: float | None = None,
) -> SingularityMeasures:
    """det J_q, det J_x and the condition number of the homogeneous J (see :class:`SingularityMeasures`)."""
    p, r, single = as_poses(position, rotation)
    legs = leg_vectors(design, p, r, single)
    diag = _jq_diagonal(design, legs)
    jx = _jx(legs)
    length = design.r_p if length_m is None else float(length_m)
    homogeneous = jx / diag[..., None]
    homogeneous[..., 3:] /= length
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.linalg.cond(homogeneous)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    values = (np.prod(diag, axis=-1), np.linalg.det(jx), cond)
    if single:
        values = tuple(float(v[0]) for v in values)
    return SingularityMeasures(*values, length_m=length)


# ------------------------------------------------------------------- time derivatives
def as_twists(twist: ArrayLike, count: int, single_pose: bool) -> tuple[np.ndarray, bool]:
    """Validate world-frame twists [v; ω] of shape (6,) or (N, 6) against ``count`` poses.

    A single twist is applied to every pose, and a single pose (``single_pose``)
    to every twist.  Returns the twists as (M, 6) and whether the result is single
    (one pose and one twist).
    """
    xi = np.asarray(twist, dtype=float)
    if xi.ndim not in (1, 2) or xi.shape[-1] != 6:
        raise InvalidInputError("twist", xi.shape, "must have shape (6,) or (N, 6)")
    if not np.all(np.isfinite(xi)):
        raise InvalidInputError("twist", xi.tolist() if xi.size <= 12 else "array", "must be finite")
    if xi.ndim == 1:
        return np.broadcast_to(xi, (count, 6)), single_pose
    if not single_pose and len(xi) != count:
        raise InvalidInputError("twist", xi.shape, f"holds {len(xi)} twists but there are {count} poses")
    return xi, False


def _jacobian_rate_from_legs(
    design: Design, legs: LegVectors, jq_diagonal: np.ndarray, jac: np.ndarray, twist: np.ndarray
) -> np.ndarray:
    """dJ/dt along the world twist ``twist`` (N, 6) for leg vectors of N poses, shape (N, 6, 6).

    Differentiates the rows of Eq. (9): with θ̇ = J ξ,

    - Ȧ_i = θ̇_i z⁽ⁱ⁾ × r_OA,i (so ṙ_OA,i = Ȧ_i, O_i being fixed),
    - Ḃ_i = v + ω × r_CB,i and ṙ_CB,i = ω × r_CB,i,
    - ṙ_AB,i = Ḃ_i − Ȧ_i,

    gives J̇_x (rows [ṙ_AB, ṙ_CB × r_AB + r_CB × ṙ_AB]) and J̇_q (diagonal
    z⁽ⁱ⁾ · (ṙ_OA × r_AB + r_OA × ṙ_AB)), and then J̇ = J_q⁻¹ (J̇_x − J̇_q J),
    the derivative of J_q J = J_x.
    """
    v, w = twist[:, None, :3], twist[:, None, 3:]
    theta_dot = np.einsum("nij,nj->ni", jac, twist)
    axes = motor_axes(design)
    a_dot = theta_dot[..., None] * cross(axes, legs.r_oa)
    r_cb_dot = cross(w, legs.r_cb)
    r_ab_dot = v + r_cb_dot - a_dot
    jx_dot = np.concatenate(
        [r_ab_dot, cross(r_cb_dot, legs.r_ab) + cross(legs.r_cb, r_ab_dot)], axis=-1
    )
    jq_dot = np.einsum("kj,nkj->nk", axes, cross(a_dot, legs.r_ab) + cross(legs.r_oa, r_ab_dot))
    return (jx_dot - jq_dot[..., None] * jac) / jq_diagonal[..., None]


def _checked_inverse(jac: np.ndarray) -> np.ndarray:
    """J⁻¹ of a stack (N, 6, 6), refusing a J whose condition number exceeds SINGULAR_CONDITION."""
    # The 1-norm condition number κ₁ is cheap once J⁻¹ exists, and κ₂ ≤ n κ₁ (n = 6): κ₁ ≤ limit / 6
    # proves κ₂ ≤ limit without an SVD; only a doubtful J pays for the exact κ₂.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        try:
            inverse = np.linalg.inv(jac)
            cheap = np.abs(jac).sum(axis=-2).max(axis=-1) * np.abs(inverse).sum(axis=-2).max(axis=-1)
        except np.linalg.LinAlgError:
            inverse, cheap = None, np.full(len(jac), np.inf)
    if inverse is not None and np.all(cheap <= SINGULAR_CONDITION / 6):
        return inverse
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.linalg.cond(jac)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    bad = np.flatnonzero(cond > SINGULAR_CONDITION)
    if bad.size:
        k = int(bad[0])
        where = "" if len(jac) == 1 else f", pose {k}"
        raise SingularPoseError(f"type II (J = J_q⁻¹ J_x not invertible{where})", cond[k], SINGULAR_CONDITION)
    return np.linalg.inv(jac)


def _rate_inputs(design: Design, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike):
    p, r, single_pose = as_poses(position, rotation)
    xi, single = as_twists(twist, len(p), single_pose)
    if len(p) != len(xi):
        p = np.ascontiguousarray(np.broadcast_to(p, (len(xi), 3)))
        r = np.ascontiguousarray(np.broadcast_to(r, (len(xi), 3, 3)))
    legs = leg_vectors(design, p, r, single)
    diag = _jq_diagonal(design, legs)
    _check_type_one(design, diag)
    jac = _jx(legs) / diag[..., None]
    return legs, diag, jac, np.ascontiguousarray(xi), single


def jacobian_rate(
    design: Design, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """J of Eq. (11) and its exact time derivative J̇ along the platform twist.

    Parameters
    ----------
    design : Design
    position : array_like, shape (3,) or (N, 3)
        Platform origin p in the world frame [m].
    rotation : array_like, shape (3, 3) or (N, 3, 3)
        Platform orientation R (platform to world).
    twist : array_like, shape (6,) or (N, 6)
        World-frame twist ξ = [v; ω] of the platform [m/s, rad/s]; one twist is
        applied to every pose and one pose to every twist.

    Returns
    -------
    jacobian : ndarray, shape (6, 6) or (N, 6, 6)
        J = J_q⁻¹ J_x, θ̇ = J ξ (columns 0-2 in rad/m, 3-5 in rad/rad).
    jacobian_dot : ndarray, shape (6, 6) or (N, 6, 6)
        dJ/dt along the motion (analytic, see ``_jacobian_rate_from_legs``), in
        the units of J per second.  θ̈ = J ξ̇ + J̇ ξ with ξ̇ = [p̈; ω̇].

    Raises
    ------
    SingularPoseError
        At a type I singularity (J_q not invertible), as :func:`jacobian`.
    InvalidInputError
        For malformed poses or twists.
    """
    legs, diag, jac, xi, single = _rate_inputs(design, position, rotation, twist)
    jac_dot = _jacobian_rate_from_legs(design, legs, diag, jac, xi)
    return _squeeze(jac, single), _squeeze(jac_dot, single)


def jacobian_inverse_rate(
    design: Design, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """J⁻¹ and its exact time derivative d(J⁻¹)/dt = −J⁻¹ J̇ J⁻¹ along the twist (Eq. 18).

    Parameters are those of :func:`jacobian_rate`.

    Returns
    -------
    jacobian_inverse : ndarray, shape (6, 6) or (N, 6, 6)
        J⁻¹, ξ = J⁻¹ θ̇ (rows 0-2 in m/rad, 3-5 in rad/rad).
    jacobian_inverse_dot : ndarray, shape (6, 6) or (N, 6, 6)
        d(J⁻¹)/dt, so that ξ̇ = J⁻¹ θ̈ + d(J⁻¹)/dt θ̇ (Eq. 18 with the twist).

    Raises
    ------
    SingularPoseError
        At a type I singularity, or where J is not invertible: its 2-norm
        condition number exceeds ``SINGULAR_CONDITION`` (type II); the error
        carries the condition number.
    """
    legs, diag, jac, xi, single = _rate_inputs(design, position, rotation, twist)
    jac_inv = _checked_inverse(jac)
    jac_dot = _jacobian_rate_from_legs(design, legs, diag, jac, xi)
    jac_inv_dot = -jac_inv @ jac_dot @ jac_inv
    return _squeeze(jac_inv, single), _squeeze(jac_inv_dot, single)
