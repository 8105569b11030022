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
from .errors import SingularPoseError
from .kinematics import (
    as_poses,
    base_points,
    input_link_tips,
    inverse_kinematics,
    motor_axes,
    platform_points,
)

#: Above this condition number a Jacobian is treated as singular.
SINGULAR_CONDITION = 1e8


@dataclass(frozen=True)
class LegVectors:
    """World-frame leg vectors of N poses, each of shape (N, 6, 3) [m].

    ``theta`` (N, 6) holds the motor angles they were built from.
    """

    theta: np.ndarray
    r_cb: np.ndarray  # R b_i: platform origin C to B_i
    r_oa: np.ndarray  # O_i to A_i
    r_ab: np.ndarray  # A_i to B_i


def leg_vectors(design: Design, position: np.ndarray, rotation: np.ndarray) -> LegVectors:
    """Leg vectors for validated poses of shapes (N, 3), (N, 3, 3)."""
    theta = inverse_kinematics(design, position, rotation)
    r_cb = np.einsum("nij,kj->nki", rotation, platform_points(design))
    tips = input_link_tips(design, theta)
    r_ab = position[:, None, :] + r_cb - tips
    return LegVectors(theta=theta, r_cb=r_cb, r_oa=tips - base_points(design), r_ab=r_ab)


def _jx(legs: LegVectors) -> np.ndarray:
    return np.concatenate([legs.r_ab, np.cross(legs.r_cb, legs.r_ab)], axis=-1)


def _jq_diagonal(design: Design, legs: LegVectors) -> np.ndarray:
    return np.einsum("kj,nkj->nk", motor_axes(design), np.cross(legs.r_oa, legs.r_ab))


def _squeeze(array: np.ndarray, single: bool) -> np.ndarray:
    return array[0] if single else array


def jacobian_x(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_x of Eq. (10): row i is [r_AB,iᵀ, (r_CB,i × r_AB,i)ᵀ] [m], shape (6, 6) or (N, 6, 6)."""
    p, r, single = as_poses(position, rotation)
    return _squeeze(_jx(leg_vectors(design, p, r)), single)


def jacobian_q(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_q of Eq. (10): diag(z⁽ⁱ⁾ · (r_OA,i × r_AB,i)) [m²], shape (6, 6) or (N, 6, 6)."""
    p, r, single = as_poses(position, rotation)
    diag = _jq_diagonal(design, leg_vectors(design, p, r))
    return _squeeze(diag[..., None] * np.eye(6), single)


def jacobian(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J = J_q⁻¹ J_x of Eq. (11), mapping the world twist [v; ω] to θ̇.

    Returns shape (6, 6) or (N, 6, 6); columns 0-2 in rad/m, 3-5 in rad/rad.

    Raises
    ------
    SingularPoseError
        At a type I singularity (some |J_q,ii| relative to l1 l2 below 1/SINGULAR_CONDITION).
    """
    p, r, single = as_poses(position, rotation)
    legs = leg_vectors(design, p, r)
    diag = _jq_diagonal(design, legs)
    _check_type_one(design, diag)
    return _squeeze(_jx(legs) / diag[..., None], single)


def _check_type_one(design: Design, jq_diagonal: np.ndarray) -> None:
    scale = design.l1 * design.l2
    worst = np.min(np.abs(jq_diagonal)) / scale
    if worst < 1.0 / SINGULAR_CONDITION:
        raise SingularPoseError("type I (input link and coupler aligned)", 1.0 / max(worst, 1e-300),
                                SINGULAR_CONDITION)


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
    legs = leg_vectors(design, p, r)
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
