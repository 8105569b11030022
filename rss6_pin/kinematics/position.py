"""Position kinematics of the 6-RSS manipulator (paper §3.1): the checks of poses and motor angles, the leg
points, Γ and inverse kinematics in closed form (Eqs. 1-6), the closure residual and forward kinematics by Newton
iteration on the leg closures, each as a NumPy reference beside its compiled form in
:mod:`rss6_pin.kinematics.kernels`.

Frames follow SPEC: world frame at the base centre, z up; track frame i with
axes x⁽ⁱ⁾ (radial), y⁽ⁱ⁾ (up), z⁽ⁱ⁾ (motor axis); θ_i turns the input link from
x⁽ⁱ⁾ toward y⁽ⁱ⁾.  Poses are a position p [m] of the platform origin in the world
frame and a rotation R (platform frame to world frame).  The design's fixed points and frames are in
:mod:`rss6_pin.kinematics.geometry`.

Every pose function accepts one pose, shapes (3,) and (3, 3), or N poses,
shapes (N, 3) and (N, 3, 3), and returns arrays with the matching leading axis.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import count, finite_array, finite_number
from rss6_pin.design import Design, as_design
from rss6_pin.engines import Engine, dispatch, kernels
from rss6_pin.errors import AssemblyModeError, ConvergenceError, InvalidInputError, UnreachablePoseError

from .geometry import base_points, cached_home_pose, motor_axes, platform_points, track_rotations
from .geometry import home_pose as home_pose  # the start of every pose function, exported beside them
from .rotations import ORTHONORMAL_TOL, check_rotation, cross, exp_so3

#: Branch index δ_i of Eq. (5) that gives θ_i = 0 at home (SPEC); −δ is the flipped elbow.
HOME_BRANCH = -1
#: Positions farther than this from the base centre are refused [m]: Γ_i (Eq. 4) grows as the fourth power of a
#: length, so 1e6 m keeps it near 1e24, far from the float range's end (and from any machine).
MAX_COORDINATE_M = 1e6
_FLOAT64 = np.dtype(np.float64)


def check_branch(branch: int) -> int:
    """The branch index δ of Eq. (5): exactly -1 or +1 (an int; True is not +1)."""
    if isinstance(branch, bool) or not isinstance(branch, int | np.integer) or branch not in (-1, 1):
        raise InvalidInputError("branch", branch, "must be the integer -1 or +1")
    return int(branch)


def plain_float(value: object, shape: tuple[int, ...]) -> bool:
    """True for a float64 ndarray of ``shape`` that the kernels take as it is (C-contiguous, aligned, writable):
    the first test of every one-pose fast path (their other tests are compiled into the kernels)."""
    return type(value) is np.ndarray and value.shape == shape and value.dtype == _FLOAT64 and value.flags.carray


def takes_fast_path(design: object, branch: object, engine: str) -> bool:
    """True when a call may take the compiled fast path: a Design, the compiled engine and δ = ±1 as an int."""
    return engine == "numba" and type(branch) is int and branch in (-1, 1) and isinstance(design, Design)


# ----------------------------------------------------------------------------- inputs
def as_poses(position: ArrayLike, rotation: ArrayLike) -> tuple[np.ndarray, np.ndarray, bool]:
    """Validate a pose or a batch of poses.

    Returns
    -------
    position : ndarray, shape (N, 3)
    rotation : ndarray, shape (N, 3, 3)
    single : bool
        True when one pose was given (callers then drop the leading axis).
    """
    valid = _valid_poses(position, rotation)
    if valid is not None:
        return valid
    p = finite_array("position", position)
    if p.ndim not in (1, 2) or p.shape[-1] != 3:
        raise InvalidInputError("position", p.shape, "must have shape (3,) or (N, 3)")
    if np.abs(p).max(initial=0.0) > MAX_COORDINATE_M:
        raise InvalidInputError("position", float(np.abs(p).max()), f"must lie within ±{MAX_COORDINATE_M:g} m of "
                                "the base centre (beyond it the model's fourth powers of lengths overflow)")
    r = check_rotation(rotation)
    if p.ndim == 1 and r.ndim == 2:
        return p[None], r[None], True
    p2 = np.broadcast_to(p, (len(r) if r.ndim == 3 else len(p), 3)) if p.ndim == 1 else p
    r2 = np.broadcast_to(r, (len(p2), 3, 3)) if r.ndim == 2 else r
    if len(p2) != len(r2):
        raise InvalidInputError("position", p.shape, f"holds {len(p2)} poses but rotation holds {len(r2)}")
    return np.ascontiguousarray(p2), np.ascontiguousarray(r2), False


def _valid_poses(position: ArrayLike, rotation: ArrayLike) -> tuple[np.ndarray, np.ndarray, bool] | None:
    """:func:`as_poses`' result for the common case, one pose or N as float arrays (C-contiguous, N >= 1) that pass
    every one of its tests, decided by one compiled check (:func:`rss6_pin.kinematics.kernels.valid_poses`); None for
    anything else, which goes through the NumPy checks, which name what is wrong."""
    if not (type(position) is np.ndarray and type(rotation) is np.ndarray and position.dtype == _FLOAT64
            and rotation.dtype == _FLOAT64 and position.flags.c_contiguous and rotation.flags.c_contiguous):
        return None
    if position.shape == (3,) and rotation.shape == (3, 3):
        position, rotation, single = position[None], rotation[None], True
    elif position.ndim == 2 and len(position) > 0 and position.shape[1:] == (3,) and rotation.shape == (
            len(position), 3, 3):
        single = False
    else:
        return None
    if not kernels("rss6_pin.kinematics.kernels").valid_poses(position, rotation, MAX_COORDINATE_M, ORTHONORMAL_TOL):
        return None
    return position, rotation, single


def as_angles(theta_rad: ArrayLike, field: str = "theta_rad") -> tuple[np.ndarray, bool]:
    """Validate motor angles of shape (6,) or (N, 6); returns (N, 6) and ``single``."""
    if (type(theta_rad) is np.ndarray and theta_rad.dtype == _FLOAT64 and theta_rad.shape[-1:] == (6,)
            and theta_rad.ndim <= 2 and kernels("rss6_pin.kinematics.kernels").all_finite(theta_rad)):  # compiled
        return (theta_rad[None], True) if theta_rad.ndim == 1 else (theta_rad, False)
    theta = finite_array(field, theta_rad)
    if theta.ndim not in (1, 2) or theta.shape[-1] != 6:
        raise InvalidInputError(field, theta.shape, "must have shape (6,) or (N, 6)")
    return (theta[None], True) if theta.ndim == 1 else (theta, False)


# ------------------------------------------------------------------------ leg geometry
def platform_joint_points(design: Design, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """B_i = p + R b_i in the world frame for validated (N, 3), (N, 3, 3) poses, shape (N, 6, 3)."""
    return position[:, None, :] + np.einsum("nij,kj->nki", rotation, platform_points(design))


def input_link_tips(design: Design, theta_rad: np.ndarray) -> np.ndarray:
    """A_i = O_i + l1 R_i (cos θ_i, sin θ_i, 0) in the world frame, shape (N, 6, 3)."""
    tracks = track_rotations(design)
    c, s = np.cos(theta_rad)[..., None], np.sin(theta_rad)[..., None]
    return base_points(design) + design.l1 * (c * tracks[:, :, 0] + s * tracks[:, :, 1])


def gamma(design: Design, position: ArrayLike, rotation: ArrayLike) -> np.ndarray:
    """Reachability Γ_i of Eq. (4) per leg [m²]; the pose is reachable iff every Γ_i ≥ 0.

    Returns shape (6,) for one pose, (N, 6) for N poses.
    """
    p, r, single = as_poses(position, rotation)
    g = _gamma_terms(as_design(design), p, r)[0]
    return g[0] if single else g


def _gamma_terms(design: Design, p: np.ndarray, r: np.ndarray):
    """Γ_i, p_i, x_B, y_B of Eqs. (3)-(4) in the track frames, each of shape (N, 6)."""
    local = np.einsum(
        "kji,nkj->nki", track_rotations(design), platform_joint_points(design, p, r) - base_points(design)
    )
    x, y = local[..., 0], local[..., 1]
    rho2 = np.sum(local**2, axis=-1)
    p_i = (rho2 + design.l1**2 - design.l2**2) / (2.0 * design.l1)
    return x**2 + y**2 - p_i**2, p_i, x, y


def inverse_kinematics(
    design: Design,
    position: ArrayLike,
    rotation: ArrayLike,
    branch: int = HOME_BRANCH,
    engine: Engine = "numba",
) -> np.ndarray:
    """Motor angles θ [rad] for platform poses, in closed form (Eqs. 3-6).

    Parameters
    ----------
    design : Design
    position : array_like, shape (3,) or (N, 3)
        Platform origin p in the world frame [m].
    rotation : array_like, shape (3, 3) or (N, 3, 3)
        Platform orientation R (platform to world).
    branch : {-1, +1}
        Branch index δ_i of Eq. (5), the same for every leg; −1 (default) is the
        assembly that has θ = 0 at home (SPEC).
    engine : {"numba", "numpy"}
        The compiled kernel (default; :func:`rss6_pin.kinematics.kernels.inverse_kinematics`, one pose at a time) or the
        vectorised NumPy reference it is tested against to rounding.  One pose given as float arrays takes one
        compiled call, its checks included (:func:`rss6_pin.kinematics.kernels.inverse_kinematics_pose`); whatever that
        call does not accept goes through the NumPy checks, which name what is wrong.

    Returns
    -------
    ndarray, shape (6,) or (N, 6)
        θ_i in (−π, π].

    Raises
    ------
    UnreachablePoseError
        If Γ_i < 0 for some leg (names the legs and their Γ_i).
    InvalidInputError
        For a malformed position, a non-orthonormal rotation or a NaN.
    """
    if takes_fast_path(design, branch, engine) and plain_float(position, (3,)) and plain_float(rotation, (3, 3)):
        theta = kernels("rss6_pin.kinematics.kernels").inverse_kinematics_pose(
            design, position, rotation, branch, MAX_COORDINATE_M, ORTHONORMAL_TOL)
        if theta is not None:
            return theta
    check_branch(branch)
    design = as_design(design)
    p, r, single = as_poses(position, rotation)
    theta = dispatch(_INVERSE_KINEMATICS, engine)(design, p, r, branch, single)
    return theta[0] if single else theta


def inverse_kinematics_masked(
    design: Design,
    position: ArrayLike,
    rotation: ArrayLike,
    branch: int = HOME_BRANCH,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motor angles of many poses (Eqs. 3-6) that never raise for an unreachable pose: for sweeps.

    One call of the compiled IK kernel (:func:`rss6_pin.kinematics.kernels.theta_and_gamma`).  Parameters are
    those of :func:`inverse_kinematics`; one rotation applies to every position.

    Returns
    -------
    theta : ndarray, shape (6,) or (N, 6)
        θ_i [rad] in (−π, π]; NaN for each leg that cannot reach its pose (Γ_i < 0).
    reachable : ndarray of bool, shape (6,) or (N, 6)
        Γ_i ≥ 0 per pose and leg (Eq. 4); a pose is reachable iff its whole row is True.
    gamma : ndarray, shape (6,) or (N, 6)
        Γ_i of Eq. (4) [m²].

    Raises
    ------
    InvalidInputError
        For a malformed position or rotation or a bad ``branch`` (never for an unreachable pose).
    """
    check_branch(branch)
    design = as_design(design)
    p, r, single = as_poses(position, rotation)
    theta, g = kernels("rss6_pin.kinematics.kernels").theta_and_gamma(design, p, r, branch)
    ok = g >= 0.0
    theta[~ok] = np.nan
    return (theta[0], ok[0], g[0]) if single else (theta, ok, g)


def _solve_ik(design: Design, p: np.ndarray, r: np.ndarray, branch: int, single: bool) -> np.ndarray:
    """Eqs. (3)-(6) for validated (N, 3), (N, 3, 3) poses; returns (N, 6)."""
    g, p_i, x, y = _gamma_terms(design, p, r)
    _raise_if_unreachable(g, single)
    root = branch * np.sqrt(np.maximum(g, 0.0))
    return np.arctan2(p_i * y + x * root, p_i * x - y * root)  # common factor 1/(x² + y²) > 0


#: :func:`inverse_kinematics` on validated poses, by engine: (design, p, r, branch, single) -> θ (N, 6).
_INVERSE_KINEMATICS = {
    "numba": lambda *args: kernels("rss6_pin.kinematics.kernels").inverse_kinematics(*args),
    "numpy": _solve_ik,
}


def _raise_if_unreachable(g: np.ndarray, single: bool) -> None:
    bad_pose = np.flatnonzero(np.any(g < 0.0, axis=1))
    if bad_pose.size:
        n = int(bad_pose[0])
        legs = np.flatnonzero(g[n] < 0.0)
        raise UnreachablePoseError(legs + 1, g[n, legs], None if single else n)


def closure_residual(
    design: Design, theta_rad: ArrayLike, position: ArrayLike, rotation: ArrayLike
) -> np.ndarray:
    """Leg closure |B_i − A_i| − l2 [m], shape (6,) or (N, 6): zero on the mechanism."""
    p, r, single = as_poses(position, rotation)
    theta, _ = as_angles(theta_rad)
    res = np.linalg.norm(platform_joint_points(design, p, r) - input_link_tips(design, theta), axis=-1) - design.l2
    return res[0] if single else res


# ---------------------------------------------------------------------- forward kinematics
def forward_kinematics(
    design: Design,
    theta_rad: ArrayLike,
    guess: tuple[ArrayLike, ArrayLike] | None = None,
    tol_m: float = 1e-12,
    max_iterations: int = 30,
    branch: int = HOME_BRANCH,
    engine: Engine = "numba",
) -> tuple[np.ndarray, np.ndarray]:
    """Platform pose for motor angles, by Newton iteration on the leg closures.

    The residual of leg i is φ_i = ½(|B_i − A_i|² − l2²); its derivative along the
    world twist [v; ω] is the row i of J_x (Eq. 9), so one step solves J_x ξ = −φ
    and moves the pose by p ← p + v, R ← exp(ω) R.

    Parameters
    ----------
    theta_rad : array_like, shape (6,) or (N, 6)
    guess : (position, rotation), optional
        Start pose (one for all, or one per θ); home by default.
    tol_m : float
        Convergence threshold on max_i | |B_i − A_i| − l2 | [m].
    branch : {-1, +1}
        The elbow branch the result must lie on; a converged pose on another
        branch (a different assembly mode) is refused, never returned.
    engine : {"numba", "numpy"}
        The compiled kernel (default; :func:`rss6_pin.kinematics.kernels.forward_kinematics`, one pose at a time, so a
        batch's converged poses take no further steps) or the vectorised NumPy reference it is tested against to
        rounding, which iterates a batch until its slowest pose has converged.  One θ given as a float array,
        with the default or a float-array guess, takes one compiled call, its checks included
        (:func:`rss6_pin.kinematics.kernels.forward_kinematics_pose`); whatever that call does not accept (bad input, or
        a pose that does not converge) goes through the checked path, which names what is wrong.

    Returns
    -------
    position : ndarray, shape (3,) or (N, 3)
    rotation : ndarray, shape (3, 3) or (N, 3, 3)

    Raises
    ------
    ConvergenceError
        If a pose does not converge, or converges to another assembly mode (AssemblyModeError, naming the
        legs); in a batch, for the first pose that fails, named by its index.
    InvalidInputError
        For malformed angles, guess, tolerance, iteration count, branch or engine.
    """
    fast = forward_kinematics_fast(design, theta_rad, guess, tol_m, max_iterations, branch, engine)
    if fast is not None:
        return fast
    design = as_design(design)
    check_branch(branch)
    tol_m = finite_number("tol_m", tol_m, positive=True)
    max_iterations = count("max_iterations", max_iterations)
    theta, single = as_angles(theta_rad)
    p, r = _start_poses(design, guess, len(theta))
    p, r = dispatch(_FORWARD_KINEMATICS, engine)(design, theta, p, r, tol_m, max_iterations, branch, single)
    return (p[0], r[0]) if single else (p, r)


def forward_kinematics_fast(design: Design, theta_rad: ArrayLike, guess: tuple[ArrayLike, ArrayLike] | None = None,
                            tol_m: float = 1e-12, max_iterations: int = 30, branch: int = HOME_BRANCH,
                            engine: Engine = "numba") -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`forward_kinematics` of one θ in one compiled call when every argument is of the common kind (float
    arrays, a float tolerance, an int count and branch) and passes the kernel's checks; None otherwise, for bad
    input and for a pose that does not converge alike (never raises: :func:`forward_kinematics` names why)."""
    if not (takes_fast_path(design, branch, engine) and plain_float(theta_rad, (6,)) and type(tol_m) is float
            and 0.0 < tol_m < math.inf and type(max_iterations) is int and max_iterations >= 0):
        return None
    if guess is None:
        p, r = cached_home_pose(design)
    elif (type(guess) in (tuple, list) and len(guess) == 2 and plain_float(guess[0], (3,))
          and plain_float(guess[1], (3, 3))):
        p, r = guess
    else:
        return None
    p, r = p.copy(), r.copy()
    if kernels("rss6_pin.kinematics.kernels").forward_kinematics_pose(design, theta_rad, p, r, tol_m, max_iterations,
                                                                      branch, MAX_COORDINATE_M, ORTHONORMAL_TOL):
        return p, r
    return None


def _start_poses(design: Design, guess: tuple[ArrayLike, ArrayLike] | None,
                 n_theta: int) -> tuple[np.ndarray, np.ndarray]:
    """FK's start poses for ``n_theta`` sets of angles, (n_theta, 3), (n_theta, 3, 3): home, or the guess (one pose
    for all or one per θ)."""
    if guess is None:
        guess = cached_home_pose(design)
    elif not isinstance(guess, tuple | list) or len(guess) != 2:
        raise InvalidInputError("guess", type(guess).__name__, "must be a pair (position, rotation) or None")
    p, r, _ = as_poses(*guess)
    if len(p) not in (1, n_theta):
        raise InvalidInputError("guess", f"{len(p)} poses", f"must hold one pose or one per θ ({n_theta})")
    return np.array(np.broadcast_to(p, (n_theta, 3))), np.array(np.broadcast_to(r, (n_theta, 3, 3)))


def _forward_kinematics_numpy(design: Design, theta: np.ndarray, p: np.ndarray, r: np.ndarray, tol_m: float,
                              max_iterations: int, branch: int, single: bool) -> tuple[np.ndarray, np.ndarray]:
    """The NumPy reference of :func:`forward_kinematics` on validated (N, 6) angles and (N, 3), (N, 3, 3) starts."""
    tips = input_link_tips(design, theta)
    p, r, leg, residual, iteration = _newton(design, tips, p, r, tol_m, max_iterations)
    failed = np.flatnonzero(~(residual <= tol_m))
    if failed.size:
        k = int(failed[0])
        raise ConvergenceError(
            f"forward kinematics{'' if single else f' of pose {k}'} (closure |B_i − A_i| − l2, m)",
            iteration, residual[k], tol_m,
        )
    _check_assembly_mode(design, tips, leg, branch, iteration, single)
    return p, r


#: :func:`forward_kinematics` on validated angles and start poses, by engine:
#: (design, θ, p, r, tol_m, max_iterations, branch, single) -> (p, r).
_FORWARD_KINEMATICS = {
    "numba": lambda *args: kernels("rss6_pin.kinematics.kernels").forward_kinematics(*args),
    "numpy": _forward_kinematics_numpy,
}


def _newton(design: Design, tips: np.ndarray, p: np.ndarray, r: np.ndarray, tol_m: float, max_iterations: int):
    """Newton on the closures from (p, r) with a trust region; returns p, r, the legs B_i − A_i, the residual."""
    b_local = platform_points(design)
    for iteration in range(max_iterations + 1):
        b_world = np.einsum("nij,kj->nki", r, b_local)
        leg = p[:, None, :] + b_world - tips
        residual = np.abs(np.linalg.norm(leg, axis=-1) - design.l2).max(axis=1)
        if np.all(residual <= tol_m) or iteration == max_iterations:
            break
        phi = 0.5 * (np.sum(leg**2, axis=-1) - design.l2**2)
        jx = np.concatenate([leg, cross(b_world, leg)], axis=-1)
        try:
            step = -np.linalg.solve(jx, phi[..., None])[..., 0]
        except np.linalg.LinAlgError as exc:
            raise ConvergenceError("forward kinematics (J_x singular on the way: a type II "
                                   "singularity)", iteration, float(residual.max()), tol_m) from exc
        step_norm = np.linalg.norm(step, axis=-1, keepdims=True)
        step *= np.minimum(1.0, 0.05 / np.maximum(step_norm, 1e-300))  # trust region: 5 cm / 0.05 rad
        p = p + step[:, :3]
        r = exp_so3(step[:, 3:]) @ r
    return p, r, leg, residual, iteration


def _check_assembly_mode(design: Design, tips: np.ndarray, leg: np.ndarray, branch: int, iteration: int,
                         single: bool) -> None:
    """Refuse a converged pose on another elbow branch: δ_i is the sign of J_q,ii = −δ_i l1 √Γ_i."""
    elbow = np.einsum("kj,nkj->nk", motor_axes(design), cross(tips - base_points(design), leg))
    wrong = np.flatnonzero(np.any(np.sign(elbow) != -branch, axis=1))
    if wrong.size:
        k = int(wrong[0])
        legs = np.flatnonzero(np.sign(elbow[k]) != -branch) + 1
        raise AssemblyModeError(f"forward kinematics{'' if single else f' of pose {k}'}", legs, branch, iteration)
