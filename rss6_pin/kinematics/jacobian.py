"""Velocity kinematics of the 6-RSS (paper §3.2, Eqs. 7-11 and 18): the per-pose kinematics record, J_x, J_q
and J, their time derivatives along a twist, the singularity measures and the checks of type I and type II poses,
as NumPy references beside their compiled forms in :mod:`rss6_pin.kinematics.kernels`.

Twists are ξ = [v; ω]: the linear velocity of the platform origin and the
angular velocity, both in the world frame (SPEC).  Eq. (9) for leg i,

    r_AB · v + ω · (r_CB × r_AB) = θ̇_i z⁽ⁱ⁾ · (r_OA × r_AB),

stacked over the legs is J_x ξ = J_q θ̇ (Eq. 10), so θ̇ = J ξ with J = J_q⁻¹ J_x
(Eq. 11).  The paper writes Ẋ with Euler-angle rates; this module uses the
twist, which has no representation singularity at the home orientation.

:class:`PoseKinematics` holds everything one pose implies (θ, the leg vectors, J_x, J_q, J and, when
asked, J̇), vectorised over N poses and computed once: the functions below and every model build on it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import SINGULAR_CONDITION, finite_number, finite_result
from rss6_pin.design import Design, as_design
from rss6_pin.engines import Engine, dispatch, kernels
from rss6_pin.errors import InvalidInputError, SingularPoseError

from .geometry import base_points, motor_axes, platform_points
from .position import (
    HOME_BRANCH,
    MAX_COORDINATE_M,
    as_poses,
    input_link_tips,
    inverse_kinematics,
    plain_float,
    takes_fast_path,
)
from .rotations import ORTHONORMAL_TOL, cross

#: Type I limit on l1 l2 / |J_q,ii| = 1 / sin(angle between input link and coupler).  Γ_i carries a
#: rounding error of ~1e-16 m², so |J_q,ii| = l1 √Γ_i is accurate to ~1e-16 / Γ_i; at this limit
#: (Γ_i ≈ (1e-5 l2)² ≈ 8e-12 m²) that is still ~1e-5 relative.  Closer poses are refused.
TYPE_ONE_LIMIT = 1e5


@dataclass(frozen=True, eq=False)  # holds arrays
class PoseKinematics:
    """The kinematics of N platform poses, computed once: what every Jacobian, model and report needs.

    Build it with :func:`pose_kinematics` (from poses, by inverse kinematics) or :func:`pose_kinematics_at`
    (from motor angles and the poses they close on, e.g. forward kinematics'); every array has a leading N.

    Attributes
    ----------
    position : (N, 3) platform origin p, world frame [m]
    rotation : (N, 3, 3) platform orientation R (platform to world)
    theta_rad : (N, 6) motor angles θ (Eqs. 3-6)
    r_cb, r_oa, r_ab : (N, 6, 3) world-frame leg vectors R b_i (C to B_i), O_i to A_i and A_i to B_i [m]
    jacobian_x : (N, 6, 6) J_x of Eq. (10), row i [r_AB,iᵀ, (r_CB,i × r_AB,i)ᵀ] [m]
    jacobian_q_diagonal : (N, 6) the diagonal of J_q (Eq. 10), z⁽ⁱ⁾ · (r_OA,i × r_AB,i) [m²]
    jacobian : (N, 6, 6) J = J_q⁻¹ J_x of Eq. (11), θ̇ = J ξ (columns 0-2 rad/m, 3-5 rad/rad)
    twist : (N, 6) or None, the world twist ξ = [v; ω] the rates are taken along [m/s, rad/s]
    jacobian_dot : (N, 6, 6) or None, dJ/dt along ``twist`` (θ̈ = J ξ̇ + J̇ ξ, Eq. 18)
    single : bool, one pose was given (:meth:`squeeze` then drops the leading axis)
    """

    position: np.ndarray
    rotation: np.ndarray
    theta_rad: np.ndarray
    r_cb: np.ndarray
    r_oa: np.ndarray
    r_ab: np.ndarray
    jacobian_x: np.ndarray
    jacobian_q_diagonal: np.ndarray
    jacobian: np.ndarray
    twist: np.ndarray | None = None
    jacobian_dot: np.ndarray | None = None
    single: bool = False

    def squeeze(self, array: np.ndarray) -> np.ndarray:
        """``array`` without its leading axis when one pose was given."""
        return array[0] if self.single else array

    def check_type_one(self, design: Design) -> None:
        """Refuse a type I singularity: some l1 l2 / |J_q,ii| above :data:`TYPE_ONE_LIMIT`.

        Raises
        ------
        SingularPoseError
            With the worst l1 l2 / |J_q,ii| as its condition number.
        """
        check_type_one(design, self.jacobian_q_diagonal)

    def jacobian_inverse(self) -> np.ndarray:
        """J⁻¹ (N, 6, 6), ξ = J⁻¹ θ̇, refusing a J whose condition number exceeds :data:`SINGULAR_CONDITION`.

        Raises
        ------
        SingularPoseError
            Type II (J not invertible), with the 2-norm condition number and the limit.
        """
        return checked_inverse(self.jacobian)

    def with_twist(self, design: Design, twist: np.ndarray) -> PoseKinematics:
        """The same poses with their rates along the world twists ``twist`` (N, 6): :attr:`jacobian_dot` set."""
        return dataclasses.replace(self, twist=twist, jacobian_dot=_jacobian_rate(design, self, twist))


def pose_kinematics(
    design: Design, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike | None = None, *,
    check_type_one: bool = True,
) -> PoseKinematics:
    """:class:`PoseKinematics` of platform poses: inverse kinematics (Eqs. 3-6), J_x, J_q and J (Eqs. 9-11).

    Parameters
    ----------
    design : Design
    position : array_like, shape (3,) or (N, 3)
        Platform origin p in the world frame [m].
    rotation : array_like, shape (3, 3) or (N, 3, 3)
        Platform orientation R (platform to world).
    twist : array_like, shape (6,) or (N, 6), optional
        World twist ξ = [v; ω] of the rates (:func:`jacobian_rate`); one twist applies to every pose and
        one pose to every twist.
    check_type_one : bool
        Refuse a type I singularity (:meth:`PoseKinematics.check_type_one`).

    Raises
    ------
    UnreachablePoseError
        If some leg cannot reach its pose (Γ_i < 0).
    SingularPoseError
        At a type I singularity, when ``check_type_one``.
    InvalidInputError
        For malformed poses or twists.
    """
    p, r, single = as_poses(position, rotation)
    xi = None
    if twist is not None:
        xi, single = as_twists(twist, len(p), single)
        if len(p) != len(xi):
            p = np.ascontiguousarray(np.broadcast_to(p, (len(xi), 3)))
            r = np.ascontiguousarray(np.broadcast_to(r, (len(xi), 3, 3)))
        xi = np.ascontiguousarray(xi)
    theta = inverse_kinematics(design, p[0], r[0])[None] if single else inverse_kinematics(design, p, r)
    kin = pose_kinematics_at(design, theta, p, r, single=single, check_type_one=check_type_one)
    return kin if xi is None else kin.with_twist(design, xi)


def pose_kinematics_at(
    design: Design, theta_rad: np.ndarray, position: np.ndarray, rotation: np.ndarray, *, single: bool = False,
    check_type_one: bool = True,
) -> PoseKinematics:
    """:class:`PoseKinematics` of validated motor angles (N, 6) and the poses (N, 3), (N, 3, 3) they close on.

    No inverse kinematics: θ is used as it is (with the pose of forward kinematics, say).
    """
    r_cb = np.einsum("nij,kj->nki", rotation, platform_points(design))
    tips = input_link_tips(design, theta_rad)
    r_ab = position[:, None, :] + r_cb - tips
    r_oa = tips - base_points(design)
    jx = np.concatenate([r_ab, cross(r_cb, r_ab)], axis=-1)
    diag = np.einsum("kj,nkj->nk", motor_axes(design), cross(r_oa, r_ab))
    with np.errstate(divide="ignore", invalid="ignore"):
        jac = jx / diag[..., None]
    kin = PoseKinematics(position=position, rotation=rotation, theta_rad=theta_rad, r_cb=r_cb, r_oa=r_oa,
                         r_ab=r_ab, jacobian_x=jx, jacobian_q_diagonal=diag, jacobian=jac, single=single)
    if check_type_one:
        kin.check_type_one(design)
    return kin


def jacobian_x(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_x of Eq. (10): row i is [r_AB,iᵀ, (r_CB,i × r_AB,i)ᵀ] [m], shape (6, 6) or (N, 6, 6)."""
    kin = pose_kinematics(design, position, rotation, check_type_one=False)
    return kin.squeeze(kin.jacobian_x)


def jacobian_q(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """J_q of Eq. (10): diag(z⁽ⁱ⁾ · (r_OA,i × r_AB,i)) [m²], shape (6, 6) or (N, 6, 6)."""
    kin = pose_kinematics(design, position, rotation, check_type_one=False)
    return kin.squeeze(kin.jacobian_q_diagonal[..., None] * np.eye(6))


def jacobian(design: Design, position: ArrayLike, rotation: ArrayLike, engine: Engine = "numba") -> np.ndarray:
    """J = J_q⁻¹ J_x of Eq. (11), mapping the world twist [v; ω] to θ̇.

    Returns shape (6, 6) or (N, 6, 6); columns 0-2 in rad/m, 3-5 in rad/rad.  ``engine`` is the compiled kernel
    (default; :func:`rss6_pin.kinematics.kernels.jacobian_matrices`) or the NumPy reference (:class:`PoseKinematics`)
    it is tested
    against to rounding.  One pose given as float arrays takes one compiled call, its checks and the type I test
    included (:func:`rss6_pin.kinematics.kernels.jacobian_pose`); whatever that call does not accept goes through the
    checked path, which names what is wrong.

    Raises
    ------
    SingularPoseError
        At a type I singularity (some l1 l2 / |J_q,ii| above TYPE_ONE_LIMIT).
    """
    if takes_fast_path(design, HOME_BRANCH, engine) and plain_float(position, (3,)) and plain_float(rotation, (3, 3)):
        jac = kernels("rss6_pin.kinematics.kernels").jacobian_pose(
            design, position, rotation, HOME_BRANCH, MAX_COORDINATE_M, ORTHONORMAL_TOL, 1.0 / TYPE_ONE_LIMIT)
        if jac is not None:
            return jac
    return dispatch(_JACOBIAN, engine)(design, position, rotation)


def _jacobian_numpy(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """:func:`jacobian` by the NumPy reference (:class:`PoseKinematics`)."""
    kin = pose_kinematics(design, position, rotation)
    return kin.squeeze(kin.jacobian)


def _jacobian_compiled(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """:func:`jacobian` by the compiled kernel (:func:`rss6_pin.kinematics.kernels.jacobian_matrices`)."""
    compiled = kernels("rss6_pin.kinematics.kernels")
    design = as_design(design)
    p, r, single = as_poses(position, rotation)
    jq, jac = compiled.jacobian_matrices(design, p, r, single=single)
    if not compiled.smallest_abs(jq) / (design.l1 * design.l2) > 1.0 / TYPE_ONE_LIMIT:  # check_type_one's test
        check_type_one(design, jq)  # raises, with its message
    return jac[0] if single else jac


#: :func:`jacobian` past its one-pose fast path, by engine: (design, position, rotation) -> J.
_JACOBIAN = {"numba": _jacobian_compiled, "numpy": _jacobian_numpy}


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
    kin = pose_kinematics(design, position, rotation, check_type_one=False)
    diag, jx, single = kin.jacobian_q_diagonal, kin.jacobian_x, kin.single
    length = design.r_p if length_m is None else finite_number("length_m", length_m, positive=True)
    homogeneous = jx / diag[..., None]
    homogeneous[..., 3:] /= length
    values = (np.prod(diag, axis=-1), np.linalg.det(jx), condition_numbers(homogeneous))
    if single:
        values = tuple(float(v[0]) for v in values)
    return SingularityMeasures(*values, length_m=length)


def condition_numbers(matrices: np.ndarray) -> np.ndarray:
    """2-norm condition numbers σ_max / σ_min of a stack of square matrices (..., n, n), shape (...).

    inf where σ_min = 0 or an entry is not finite (a leg exactly at Γ_i = 0 has J_q,ii = 0: type I).
    """
    finite = np.all(np.isfinite(matrices), axis=(-2, -1))
    cond = np.full(matrices.shape[:-2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond[finite] = np.linalg.cond(matrices[finite])
    return np.where(np.isfinite(cond), cond, np.inf)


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


def _jacobian_rate(design: Design, kin: PoseKinematics, twist: np.ndarray) -> np.ndarray:
    """dJ/dt along the world twist ``twist`` (N, 6) at the N poses of ``kin``, shape (N, 6, 6).

    Differentiates the rows of Eq. (9): with θ̇ = J ξ,

    - Ȧ_i = θ̇_i z⁽ⁱ⁾ × r_OA,i (so ṙ_OA,i = Ȧ_i, O_i being fixed),
    - Ḃ_i = v + ω × r_CB,i and ṙ_CB,i = ω × r_CB,i,
    - ṙ_AB,i = Ḃ_i − Ȧ_i,

    gives J̇_x (rows [ṙ_AB, ṙ_CB × r_AB + r_CB × ṙ_AB]) and J̇_q (diagonal
    z⁽ⁱ⁾ · (ṙ_OA × r_AB + r_OA × ṙ_AB)), and then J̇ = J_q⁻¹ (J̇_x − J̇_q J),
    the derivative of J_q J = J_x.
    """
    v, w = twist[:, None, :3], twist[:, None, 3:]
    jac = kin.jacobian
    theta_dot = np.einsum("nij,nj->ni", jac, twist)
    axes = motor_axes(design)
    a_dot = theta_dot[..., None] * cross(axes, kin.r_oa)
    r_cb_dot = cross(w, kin.r_cb)
    r_ab_dot = v + r_cb_dot - a_dot
    jx_dot = np.concatenate(
        [r_ab_dot, cross(r_cb_dot, kin.r_ab) + cross(kin.r_cb, r_ab_dot)], axis=-1
    )
    jq_dot = np.einsum("kj,nkj->nk", axes, cross(a_dot, kin.r_ab) + cross(kin.r_oa, r_ab_dot))
    return (jx_dot - jq_dot[..., None] * jac) / kin.jacobian_q_diagonal[..., None]


def check_type_one(design: Design, jacobian_q_diagonal: np.ndarray) -> None:
    """Refuse a type I singularity: some l1 l2 / |J_q,ii| of the diagonals (..., 6) above :data:`TYPE_ONE_LIMIT`.

    Raises
    ------
    SingularPoseError
        With the worst l1 l2 / |J_q,ii| as its condition number.
    """
    worst = np.min(np.abs(jacobian_q_diagonal), initial=np.inf) / (design.l1 * design.l2)
    if not worst > 1.0 / TYPE_ONE_LIMIT:  # NaN (a diagonal that is not a number) fails too, and reads as inf
        raise SingularPoseError("type I (input link and coupler aligned)", 1.0 / worst if worst > 0 else np.inf,
                                TYPE_ONE_LIMIT)


def checked_inverse(matrix: np.ndarray, kind: str = "type II (J = J_q⁻¹ J_x not invertible") -> np.ndarray:
    """The inverses of a stack (N, n, n), refusing a matrix whose condition number exceeds SINGULAR_CONDITION.

    ``kind`` names the singularity in the error, without its closing parenthesis (the pose index is added for a
    batch).  The 1-norm condition number κ₁ is cheap once the inverse exists, and κ₂ ≤ n κ₁: κ₁ ≤ limit / n
    proves κ₂ ≤ limit without an SVD; only a doubtful matrix pays for the exact κ₂.
    """
    size = matrix.shape[-1]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        try:
            inverse = np.linalg.inv(matrix)
            cheap = np.abs(matrix).sum(axis=-2).max(axis=-1) * np.abs(inverse).sum(axis=-2).max(axis=-1)
        except np.linalg.LinAlgError:
            inverse, cheap = None, np.full(len(matrix), np.inf)
    if inverse is not None and np.all(cheap <= SINGULAR_CONDITION / size):
        return inverse
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.linalg.cond(matrix)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    bad = np.flatnonzero(cond > SINGULAR_CONDITION)
    if bad.size:
        k = int(bad[0])
        where = "" if len(matrix) == 1 else f", pose {k}"
        raise SingularPoseError(f"{kind}{where})", cond[k], SINGULAR_CONDITION)
    return np.linalg.inv(matrix)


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
        dJ/dt along the motion (analytic, see :func:`_jacobian_rate`), in
        the units of J per second.  θ̈ = J ξ̇ + J̇ ξ with ξ̇ = [p̈; ω̇].

    Raises
    ------
    SingularPoseError
        At a type I singularity (J_q not invertible), as :func:`jacobian`.
    InvalidInputError
        For malformed poses or twists.
    """
    kin = pose_kinematics(design, position, rotation, twist)
    return kin.squeeze(kin.jacobian), kin.squeeze(finite_result("jacobian_rate J̇", kin.jacobian_dot))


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
    kin = pose_kinematics(design, position, rotation, twist)
    jac_inv = kin.jacobian_inverse()
    jac_inv_dot = finite_result("jacobian_inverse_rate d/dt(J⁻¹)", -jac_inv @ kin.jacobian_dot @ jac_inv)
    return kin.squeeze(jac_inv), kin.squeeze(jac_inv_dot)
