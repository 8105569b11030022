"""Compiled per-pose geometry of the 6-RSS (Numba): inverse kinematics, Γ, the Jacobians, J̇, FK and the decoupled
model, and one pose's public calls with their checks compiled in.  (The simulator's per-step arithmetic is in
:mod:`rss6_pin.sim.step_kernels`, the exact model's in :mod:`rss6_pin.dynamics.exact_kernels`.)

NumPy pays 1-12 µs per call on 3-vectors and 6 × 6 matrices, which is most of the cost of one pose.  These
kernels do the same arithmetic as the NumPy reference implementations in :mod:`rss6_pin.kinematics.position` and
:mod:`rss6_pin.kinematics.jacobian` one pose at a time in a compiled loop, and the tests compare them to 1e-12.

Inputs are validated arrays with a leading pose axis, shapes (N, 3), (N, 3, 3), (N, 6), as
:func:`rss6_pin.kinematics.position.as_poses` and :func:`rss6_pin.kinematics.position.as_angles` return them, and the
design's
geometry as a :class:`DesignArrays`, derived once per design by :func:`design_arrays`.  The public functions
raise the same typed errors, with the same messages, as the reference implementations.

Division follows NumPy's rules (``error_model="numpy"``: x/0 is ±inf or NaN, never an exception), as in the
references, so that a singular or unreachable pose reaches the wrappers' checks and their typed errors.

The kernels are compiled on their first call (``@njit(cache=True)``: the machine code is cached on disk
beside this module, so later processes load it instead of compiling); importing this module compiles nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from rss6_pin.design import Design
from rss6_pin.errors import AssemblyModeError, ConvergenceError, UnreachablePoseError

#: Trust region of the FK Newton step (as rss6_pin.kinematics.position.forward_kinematics): 5 cm / 0.05 rad.
FK_TRUST_RADIUS = 0.05
#: Status codes of :func:`fk_kernel` per pose.
FK_CONVERGED, FK_SINGULAR, FK_NOT_CONVERGED, FK_OTHER_BRANCH = 0, 1, 2, 3

# Columns of DesignArrays.packed, one row per leg.
_BASE, _PLATFORM, _TRACK = slice(0, 3), slice(3, 6), slice(6, 15)


@dataclass(frozen=True)
class DesignArrays:
    """The geometry of a design as plain arrays for the kernels (world frame, SI).

    Attributes
    ----------
    base_points_m : ndarray (6, 3)
        Motor points O_i [m].
    platform_points_m : ndarray (6, 3)
        Platform points b_i in the platform frame [m].
    track_rotations : ndarray (6, 3, 3)
        Track frames R_i (columns x⁽ⁱ⁾, y⁽ⁱ⁾, z⁽ⁱ⁾), SPEC.
    l1_m, l2_m : float
        Input-link and coupler lengths [m].
    packed : ndarray (6, 15)
        Per leg [O_i, b_i, R_i row-major]: one contiguous array, so that a kernel call passes one array.
    """

    base_points_m: np.ndarray
    platform_points_m: np.ndarray
    track_rotations: np.ndarray
    l1_m: float
    l2_m: float
    packed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        packed = np.ascontiguousarray(np.concatenate(
            [self.base_points_m, self.platform_points_m, self.track_rotations.reshape(6, 9)], axis=1))
        packed.setflags(write=False)
        object.__setattr__(self, "packed", packed)


def design_arrays(design: Design) -> DesignArrays:
    """The :class:`DesignArrays` of a design, computed once per design object and kept on it (as its hash is:
    a cache keyed by the design would hash and compare it on every one-pose call, a tenth of IK's time)."""
    arrays = design.__dict__.get("_kernel_arrays")
    if arrays is None:
        from .position import base_points, platform_points, track_rotations  # geometry's one home

        arrays = DesignArrays(base_points(design), platform_points(design), track_rotations(design),
                              design.l1, design.l2)
        object.__setattr__(design, "_kernel_arrays", arrays)
    return arrays


# ============================================================================ compiled helpers
@njit(cache=True, inline="always", error_model="numpy")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, error_model="numpy")
def _leg_local(geometry, k, p, r):
    """x, y and |·|² of B_k − O_k in track frame k (Eqs. 3-4), for the pose p, r."""
    d0 = p[0] + r[0, 0] * geometry[k, 3] + r[0, 1] * geometry[k, 4] + r[0, 2] * geometry[k, 5] - geometry[k, 0]
    d1 = p[1] + r[1, 0] * geometry[k, 3] + r[1, 1] * geometry[k, 4] + r[1, 2] * geometry[k, 5] - geometry[k, 1]
    d2 = p[2] + r[2, 0] * geometry[k, 3] + r[2, 1] * geometry[k, 4] + r[2, 2] * geometry[k, 5] - geometry[k, 2]
    # track R_k is stored row-major at columns 6..14: entry (i, j) at 6 + 3 i + j; local = R_kᵀ d
    x = geometry[k, 6] * d0 + geometry[k, 9] * d1 + geometry[k, 12] * d2
    y = geometry[k, 7] * d0 + geometry[k, 10] * d1 + geometry[k, 13] * d2
    z = geometry[k, 8] * d0 + geometry[k, 11] * d1 + geometry[k, 14] * d2
    return x, y, x * x + y * y + z * z


@njit(cache=True, inline="always", error_model="numpy")
def _reach(geometry, l1, l2, k, p, r):
    """Leg k's x, y (track frame), p_i and Γ_k of Eqs. (3)-(4) at the pose p, r."""
    x, y, rho2 = _leg_local(geometry, k, p, r)
    p_i = (rho2 + l1 * l1 - l2 * l2) / (2.0 * l1)
    return x, y, p_i, x * x + y * y - p_i * p_i


@njit(cache=True, error_model="numpy")
def ik_kernel(geometry, l1, l2, position, rotation, branch, theta, gamma):
    """Eqs. (3)-(6) for N poses: fills θ (N, 6) [rad] and Γ (N, 6) [m²]; θ is meaningless where Γ < 0.

    Returns the index of the first pose with some Γ_i < 0 (out of reach), or −1.
    """
    first_bad = -1
    for n in range(position.shape[0]):
        for k in range(6):
            x, y, p_i, g = _reach(geometry, l1, l2, k, position[n], rotation[n])
            gamma[n, k] = g
            if g < 0.0 and first_bad < 0:
                first_bad = n
            root = branch * np.sqrt(max(g, 0.0))
            theta[n, k] = np.arctan2(p_i * y + x * root, p_i * x - y * root)  # common factor 1/(x² + y²)
    return first_bad


@njit(cache=True, error_model="numpy")
def _tip(geometry, l1, k, theta_k, out):
    """out[k] ← A_k − O_k = l1 R_k (cos θ_k, sin θ_k, 0) in the world frame (element-wise: no array copies)."""
    c, s = np.cos(theta_k), np.sin(theta_k)
    for i in range(3):
        out[k, i] = l1 * (c * geometry[k, 6 + 3 * i] + s * geometry[k, 7 + 3 * i])


@njit(cache=True, error_model="numpy")
def _legs(geometry, l1, p, r, theta, rcb, roa, rab):
    """Leg vectors r_CB, r_OA, r_AB (6, 3) of one pose at the motor angles θ (world frame)."""
    for k in range(6):
        _tip(geometry, l1, k, theta[k], roa)
        for i in range(3):
            rcb[k, i] = r[i, 0] * geometry[k, 3] + r[i, 1] * geometry[k, 4] + r[i, 2] * geometry[k, 5]
            rab[k, i] = p[i] + rcb[k, i] - geometry[k, i] - roa[k, i]


@njit(cache=True, error_model="numpy")
def _jx_jq(geometry, rcb, roa, rab, jx, jq):
    """Rows of J_x (Eq. 10) and the diagonal of J_q of one pose from its leg vectors."""
    for k in range(6):
        c0, c1, c2 = _cross(rcb[k, 0], rcb[k, 1], rcb[k, 2], rab[k, 0], rab[k, 1], rab[k, 2])
        jx[k, 0], jx[k, 1], jx[k, 2], jx[k, 3], jx[k, 4], jx[k, 5] = rab[k, 0], rab[k, 1], rab[k, 2], c0, c1, c2
        e0, e1, e2 = _cross(roa[k, 0], roa[k, 1], roa[k, 2], rab[k, 0], rab[k, 1], rab[k, 2])
        jq[k] = geometry[k, 8] * e0 + geometry[k, 11] * e1 + geometry[k, 14] * e2  # z⁽ᵏ⁾ · (r_OA × r_AB)


@njit(cache=True, error_model="numpy")
def jacobian_kernel(geometry, l1, l2, position, rotation, branch, theta, gamma, jx, jq, jac):
    """IK, then J_x, diag J_q and J = J_q⁻¹ J_x (Eqs. 9-11) for N poses; returns ik_kernel's first bad pose."""
    first_bad = ik_kernel(geometry, l1, l2, position, rotation, branch, theta, gamma)
    rcb, roa, rab = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))
    for n in range(position.shape[0]):
        _legs(geometry, l1, position[n], rotation[n], theta[n], rcb, roa, rab)
        _jx_jq(geometry, rcb, roa, rab, jx[n], jq[n])
        for k in range(6):
            for j in range(6):
                jac[n, k, j] = jx[n, k, j] / jq[n, k]
    return first_bad


@njit(cache=True, error_model="numpy")
def _jacobian_dot_pose(geometry, rcb, roa, rab, jq, jac, twist, jac_dot):
    """J̇ of one pose along its world twist [v; ω] from its leg vectors, J and diag J_q (Eq. 9 differentiated)."""
    v0, v1, v2, w0, w1, w2 = twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]
    row = np.empty(6)
    for k in range(6):
        rate = 0.0
        for j in range(6):
            rate += jac[k, j] * twist[j]
        z0, z1, z2 = geometry[k, 8], geometry[k, 11], geometry[k, 14]
        a0, a1, a2 = _cross(z0, z1, z2, roa[k, 0], roa[k, 1], roa[k, 2])
        a0, a1, a2 = rate * a0, rate * a1, rate * a2
        d0, d1, d2 = _cross(w0, w1, w2, rcb[k, 0], rcb[k, 1], rcb[k, 2])
        b0, b1, b2 = v0 + d0 - a0, v1 + d1 - a1, v2 + d2 - a2
        e0, e1, e2 = _cross(d0, d1, d2, rab[k, 0], rab[k, 1], rab[k, 2])
        f0, f1, f2 = _cross(rcb[k, 0], rcb[k, 1], rcb[k, 2], b0, b1, b2)
        row[0], row[1], row[2], row[3], row[4], row[5] = b0, b1, b2, e0 + f0, e1 + f1, e2 + f2
        g0, g1, g2 = _cross(a0, a1, a2, rab[k, 0], rab[k, 1], rab[k, 2])
        h0, h1, h2 = _cross(roa[k, 0], roa[k, 1], roa[k, 2], b0, b1, b2)
        jq_dot = z0 * (g0 + h0) + z1 * (g1 + h1) + z2 * (g2 + h2)
        for j in range(6):
            jac_dot[k, j] = (row[j] - jq_dot * jac[k, j]) / jq[k]


@njit(cache=True, error_model="numpy")
def jacobian_rate_kernel(geometry, l1, l2, position, rotation, twist, branch, theta, gamma, jq, jac, jac_dot):
    """J and J̇ along the world twist [v; ω] for N poses (the derivative of the rows of Eq. 9).

    Ȧ_i = θ̇_i z⁽ⁱ⁾ × r_OA,i, ṙ_CB,i = ω × r_CB,i, ṙ_AB,i = v + ṙ_CB,i − Ȧ_i and J̇ = J_q⁻¹ (J̇_x − J̇_q J),
    as :func:`rss6_pin.kinematics.jacobian.jacobian_rate`.
    """
    jx = np.empty((position.shape[0], 6, 6))
    first_bad = jacobian_kernel(geometry, l1, l2, position, rotation, branch, theta, gamma, jx, jq, jac)
    rcb, roa, rab = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 3))
    for n in range(position.shape[0]):
        _legs(geometry, l1, position[n], rotation[n], theta[n], rcb, roa, rab)
        _jacobian_dot_pose(geometry, rcb, roa, rab, jq[n], jac[n], twist[n], jac_dot[n])
    return first_bad


@njit(cache=True, error_model="numpy")
def invert(a, out):
    """out ← a⁻¹ for a square ``a`` (Gauss-Jordan, partial pivoting; ``a`` is not changed); False if singular.

    Row operations skip rows with a zero in the pivot's column, so a block-diagonal or sparse ``a`` is cheap.
    """
    n = a.shape[0]
    work = a.copy()
    for i in range(n):
        for j in range(n):
            out[i, j] = 1.0 if i == j else 0.0
    for c in range(n):
        pivot = c
        for i in range(c + 1, n):
            if abs(work[i, c]) > abs(work[pivot, c]):
                pivot = i
        if work[pivot, c] == 0.0:
            return False
        for j in range(n):
            work[c, j], work[pivot, j] = work[pivot, j], work[c, j]
            out[c, j], out[pivot, j] = out[pivot, j], out[c, j]
        scale = 1.0 / work[c, c]
        for j in range(n):
            work[c, j] *= scale
            out[c, j] *= scale
        for i in range(n):
            if i != c and work[i, c] != 0.0:
                factor = work[i, c]
                for j in range(n):
                    work[i, j] -= factor * work[c, j]
                    out[i, j] -= factor * out[c, j]
    return True


@njit(cache=True, error_model="numpy")
def one_norm(a):
    """max column sum of |a| (the 1-norm of a matrix)."""
    worst = 0.0
    for j in range(a.shape[1]):
        column = 0.0
        for i in range(a.shape[0]):
            column += abs(a[i, j])
        worst = max(worst, column)
    return worst


@njit(cache=True, error_model="numpy")
def solve6(a, b):
    """x with a x = b for a 6 × 6 ``a`` (LU, partial pivoting, as LAPACK's gesv); ``a``, ``b`` overwritten.

    Returns False if a pivot is exactly zero (where ``numpy.linalg.solve`` raises LinAlgError).
    """
    for c in range(6):
        pivot = c
        for i in range(c + 1, 6):
            if abs(a[i, c]) > abs(a[pivot, c]):
                pivot = i
        if a[pivot, c] == 0.0:
            return False
        if pivot != c:
            for j in range(6):
                a[c, j], a[pivot, j] = a[pivot, j], a[c, j]
            b[c], b[pivot] = b[pivot], b[c]
        for i in range(c + 1, 6):
            factor = a[i, c] / a[c, c]
            for j in range(c + 1, 6):
                a[i, j] -= factor * a[c, j]
            b[i] -= factor * b[c]
    for c in range(5, -1, -1):
        total = b[c]
        for j in range(c + 1, 6):
            total -= a[c, j] * b[j]
        b[c] = total / a[c, c]
    return True


@njit(cache=True, error_model="numpy")
def _rotate_by(w0, w1, w2, r):
    """r ← exp([w]×) r, Rodrigues with the series of rss6_pin.kinematics.rotations.exp_so3 below |w| = 1e-4."""
    angle2 = w0 * w0 + w1 * w1 + w2 * w2
    angle = np.sqrt(angle2)
    if angle < 1e-4:
        a, b = 1.0 - angle2 / 6.0, 0.5 - angle2 / 24.0
    else:
        a, b = np.sin(angle) / angle, (1.0 - np.cos(angle)) / (angle * angle)
    d = 1.0 - b * angle2
    e = np.empty((3, 3))
    e[0, 0], e[0, 1], e[0, 2] = d + b * w0 * w0, -a * w2 + b * w0 * w1, a * w1 + b * w0 * w2
    e[1, 0], e[1, 1], e[1, 2] = a * w2 + b * w1 * w0, d + b * w1 * w1, -a * w0 + b * w1 * w2
    e[2, 0], e[2, 1], e[2, 2] = -a * w1 + b * w2 * w0, a * w0 + b * w2 * w1, d + b * w2 * w2
    for j in range(3):
        c0, c1, c2 = r[0, j], r[1, j], r[2, j]
        for i in range(3):
            r[i, j] = e[i, 0] * c0 + e[i, 1] * c1 + e[i, 2] * c2


@njit(cache=True, error_model="numpy")
def _fk_one(geometry, l1, l2, theta, p, r, tol, max_iterations, branch, elbow):
    """Newton on the closures of one pose, in place on p, r; returns (status, iterations, residual)."""
    tips = np.empty((6, 3))
    for k in range(6):
        _tip(geometry, l1, k, theta[k], tips)
        for i in range(3):
            tips[k, i] += geometry[k, i]
    leg, bw, jx, phi = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 6)), np.empty(6)
    residual = 0.0
    iteration = 0
    for iteration in range(max_iterations + 1):
        residual = 0.0
        for k in range(6):
            for i in range(3):
                bw[k, i] = r[i, 0] * geometry[k, 3] + r[i, 1] * geometry[k, 4] + r[i, 2] * geometry[k, 5]
                leg[k, i] = p[i] + bw[k, i] - tips[k, i]
            length2 = leg[k, 0] ** 2 + leg[k, 1] ** 2 + leg[k, 2] ** 2
            residual = max(residual, abs(np.sqrt(length2) - l2))
            phi[k] = -0.5 * (length2 - l2 * l2)
            c0, c1, c2 = _cross(bw[k, 0], bw[k, 1], bw[k, 2], leg[k, 0], leg[k, 1], leg[k, 2])
            jx[k, 0], jx[k, 1], jx[k, 2], jx[k, 3], jx[k, 4], jx[k, 5] = leg[k, 0], leg[k, 1], leg[k, 2], c0, c1, c2
        if residual <= tol or iteration == max_iterations:
            break
        if not solve6(jx, phi):
            return FK_SINGULAR, iteration, residual
        norm = 0.0
        for i in range(6):
            norm += phi[i] * phi[i]
        norm = np.sqrt(norm)
        scale = min(1.0, FK_TRUST_RADIUS / max(norm, 1e-300))
        for i in range(3):
            p[i] += scale * phi[i]
        _rotate_by(scale * phi[3], scale * phi[4], scale * phi[5], r)
    if not residual <= tol:
        return FK_NOT_CONVERGED, iteration, residual
    wrong = 0
    for k in range(6):  # J_q,kk = z⁽ᵏ⁾ · (r_OA × r_AB) = −δ_k l1 √Γ_k: its sign is the elbow branch
        e0, e1, e2 = _cross(tips[k, 0] - geometry[k, 0], tips[k, 1] - geometry[k, 1], tips[k, 2] - geometry[k, 2],
                            leg[k, 0], leg[k, 1], leg[k, 2])
        elbow[k] = geometry[k, 8] * e0 + geometry[k, 11] * e1 + geometry[k, 14] * e2
        wrong += np.sign(elbow[k]) != -branch
    return (FK_CONVERGED if wrong == 0 else FK_OTHER_BRANCH), iteration, residual


@njit(cache=True, error_model="numpy")
def fk_kernel(geometry, l1, l2, theta, position, rotation, tol, max_iterations, branch, status, iterations,
              residual, elbow):
    """Forward kinematics of N poses in place on the start poses ``position`` (N, 3), ``rotation`` (N, 3, 3).

    Per pose: the Newton iteration of :func:`rss6_pin.kinematics.position.forward_kinematics` (residual
    φ_i = ½(|B_i − A_i|² − l2²), step J_x ξ = −φ, trust region, p ← p + v, R ← exp(ω) R), stopping when
    max_i | |B_i − A_i| − l2 | ≤ tol; fills status, iterations, residual [m] and the J_q diagonal ``elbow``
    (whose signs are the elbow branches).  Returns the first pose whose status is not FK_CONVERGED, or −1.
    """
    first_bad = -1
    for n in range(theta.shape[0]):
        s, it, res = _fk_one(geometry, l1, l2, theta[n], position[n], rotation[n], tol, max_iterations, branch,
                             elbow[n])
        status[n], iterations[n], residual[n] = s, it, res
        if s != FK_CONVERGED and first_bad < 0:
            first_bad = n
    return first_bad


@njit(cache=True, error_model="numpy")
def rotation_check_kernel(rotation, tol):
    """Index of the first of N matrices (N, 3, 3) with max |RᵀR − I| or |det R − 1| above tol (NaN too), or −1."""
    for n in range(rotation.shape[0]):
        r = rotation[n]
        worst = 0.0
        for i in range(3):
            for j in range(3):
                gram = r[0, i] * r[0, j] + r[1, i] * r[1, j] + r[2, i] * r[2, j] - (1.0 if i == j else 0.0)
                worst = max(worst, abs(gram))
        det = (r[0, 0] * (r[1, 1] * r[2, 2] - r[1, 2] * r[2, 1]) - r[0, 1] * (r[1, 0] * r[2, 2] - r[1, 2] * r[2, 0])
               + r[0, 2] * (r[1, 0] * r[2, 1] - r[1, 1] * r[2, 0]))
        if not (worst <= tol and abs(det - 1.0) <= tol):  # NaN fails both comparisons
            return n
    return -1


@njit(cache=True, error_model="numpy")
def smallest_abs_kernel(values):
    """min |x| over a 1-D array (NaN if one is NaN, as np.min(np.abs(...)))."""
    smallest = np.inf
    for x in values:
        if np.isnan(x):
            return np.nan
        smallest = min(smallest, abs(x))
    return smallest


@njit(cache=True, error_model="numpy")
def largest_kernel(values):
    """max x over a 1-D array (NaN if one is NaN, as np.max(...))."""
    largest = -np.inf
    for x in values:
        if np.isnan(x):
            return np.nan
        largest = max(largest, x)
    return largest


@njit(cache=True, error_model="numpy")
def finite_kernel(values):
    """True if every entry of a 1-D array is finite."""
    for x in values:
        if not np.isfinite(x):
            return False
    return True


# ============================================================================ public functions
def inverse_kinematics(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
                       single: bool = False) -> np.ndarray:
    """θ [rad], (N, 6), of validated poses (N, 3), (N, 3, 3) (Eqs. 3-6).

    Raises
    ------
    UnreachablePoseError
        If some Γ_i < 0, as :func:`rss6_pin.kinematics.position.inverse_kinematics` (``single`` words it for one pose).
    """
    n = len(position)
    theta, g = np.empty((n, 6)), np.empty((n, 6))
    position, rotation = plain(position), plain(rotation)
    bad = ik_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, position, rotation, float(branch), theta, g)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta


def plain(values: np.ndarray) -> np.ndarray:
    """A C-contiguous, writable float array (a copy only if needed): the one array type the kernels are compiled
    for, so that a read-only or strided input does not compile (and cache) another specialisation."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.flags.c_contiguous and (
            values.flags.writeable):
        return values
    return np.array(values, dtype=float, order="C")


def gamma(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Reachability Γ_i of Eq. (4) [m²], (N, 6), of validated poses; no error for Γ < 0."""
    n = len(position)
    theta, out = np.empty((n, 6)), np.empty((n, 6))
    ik_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, plain(position), plain(rotation), -1.0, theta, out)
    return out


def jacobians(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
              single: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """θ (N, 6), J_x (N, 6, 6) [m], diag J_q (N, 6) [m²] and J = J_q⁻¹ J_x (N, 6, 6) (Eqs. 9-11).

    The type I check on diag J_q is the caller's (``rss6_pin.kinematics.jacobian.check_type_one``).

    Raises
    ------
    UnreachablePoseError
        As :func:`inverse_kinematics`.
    """
    n = len(position)
    theta, g, jq = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    jx, jac = np.empty((n, 6, 6)), np.empty((n, 6, 6))
    bad = jacobian_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, plain(position), plain(rotation), float(branch),
                          theta, g, jx, jq, jac)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta, jx, jq, jac


def jacobian_rate(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray,
                  branch: int = -1, single: bool = False
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """θ (N, 6), J (N, 6, 6), its derivative J̇ along validated world twists (N, 6), and diag J_q (N, 6).

    Raises
    ------
    UnreachablePoseError
        As :func:`inverse_kinematics`.
    """
    n = len(position)
    theta, g, jq = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
    jac, jac_dot = np.empty((n, 6, 6)), np.empty((n, 6, 6))
    bad = jacobian_rate_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, plain(position), plain(rotation),
                               plain(twist), float(branch), theta, g, jq, jac, jac_dot)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta, jac, jac_dot, jq


def forward_kinematics(arrays: DesignArrays, theta: np.ndarray, position: np.ndarray, rotation: np.ndarray,
                       tol_m: float = 1e-12, max_iterations: int = 30, branch: int = -1,
                       single: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Platform poses (N, 3), (N, 3, 3) for validated motor angles (N, 6), from one start pose or N.

    The algorithm, its trust region and its assembly-mode check are those of
    :func:`rss6_pin.kinematics.position.forward_kinematics`, one pose at a time (so a batch's converged poses take no
    further steps while others converge).

    Raises
    ------
    ConvergenceError
        If a pose meets a singular J_x, does not converge, or converges on another elbow branch.
    """
    n = len(theta)
    p, r = np.empty((n, 3)), np.empty((n, 3, 3))
    p[:], r[:] = position, rotation
    status, iterations = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    residual, elbow = np.empty(n), np.empty((n, 6))
    bad = fk_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, plain(theta), p, r, float(tol_m), int(max_iterations),
                    float(branch), status, iterations, residual, elbow)
    if bad >= 0:
        _raise_for_fk(bad, int(status[bad]), int(iterations[bad]), float(residual[bad]), elbow[bad], tol_m,
                      branch, single)
    return p, r


def first_non_rotation(rotation: np.ndarray, tol: float) -> int:
    """Index of the first matrix of a float stack (N, 3, 3) that is not a rotation to ``tol``, or −1.

    The test of :func:`rss6_pin.kinematics.rotations.check_rotation` (max |RᵀR − I| and |det R − 1| ≤ tol; NaN fails),
    compiled: its fast path, without the per-call cost of five NumPy calls.
    """
    return int(rotation_check_kernel(plain(rotation), float(tol)))


def all_finite(values: np.ndarray) -> bool:
    """True if every entry of a float array is finite (``np.all(np.isfinite(values))``, compiled)."""
    return bool(finite_kernel(plain(values).reshape(-1)))


def smallest_abs(values: np.ndarray) -> float:
    """``np.min(np.abs(values))`` of a float array, compiled (the type I test of ``rss6_pin.kinematics.jacobian``)."""
    return float(smallest_abs_kernel(plain(values).reshape(-1)))


def _raise_unreachable(g: np.ndarray, n: int, single: bool) -> None:
    legs = np.flatnonzero(g[n] < 0.0)
    raise UnreachablePoseError(legs + 1, g[n, legs], None if single else n)


def _raise_for_fk(k, status, iterations, residual, elbow, tol_m, branch, single) -> None:
    """The errors of rss6_pin.kinematics.position.forward_kinematics for pose k, from the kernel's results."""
    where = "" if single else f" of pose {k}"
    if status == FK_SINGULAR:
        raise ConvergenceError("forward kinematics (J_x singular on the way: a type II singularity)",
                               iterations, residual, tol_m)
    if status == FK_NOT_CONVERGED:
        raise ConvergenceError(f"forward kinematics{where} (closure |B_i − A_i| − l2, m)", iterations, residual, tol_m)
    legs = np.flatnonzero(np.sign(elbow) != -branch) + 1
    raise AssemblyModeError(f"forward kinematics{where}", legs, branch, iterations)


# ============================================================================ fast paths of the public calls
@njit(cache=True, error_model="numpy")
def poses_check_kernel(position, rotation, limit, tol):
    """True if the poses (N, 3), (N, 3, 3) pass every test of :func:`rss6_pin.kinematics.position.as_poses`: each
    |p_j| <= limit (NaN and inf fail) and each R a rotation to ``tol`` (:func:`rotation_check_kernel`)."""
    for n in range(position.shape[0]):
        for j in range(3):
            if not abs(position[n, j]) <= limit:
                return False
    return rotation_check_kernel(rotation, tol) < 0


@njit(cache=True, error_model="numpy")
def ik_pose_kernel(geometry, l1, l2, position, rotation, limit, tol, branch, theta):
    """ONE pose (3,), (3, 3): the tests of :func:`poses_check_kernel`, then :func:`ik_kernel` into θ (6,).

    Returns True if the pose passed them and is within reach of every leg.
    """
    p, r = position.reshape(1, 3), rotation.reshape(1, 3, 3)
    if not poses_check_kernel(p, r, limit, tol):
        return False
    return ik_kernel(geometry, l1, l2, p, r, branch, theta.reshape(1, 6), np.empty((1, 6))) < 0


@njit(cache=True, error_model="numpy")
def jacobian_only_kernel(geometry, l1, l2, position, rotation, branch, gamma, jq, jac):
    """J = J_q⁻¹ J_x (Eqs. 9-11) and diag J_q of N poses without θ itself: fills Γ (N, 6), jq (N, 6), J (N, 6, 6).

    The input link's direction is read off Eq. (5) directly: with X = p_i x − y δ√Γ and Y = p_i y + x δ√Γ,
    X² + Y² = (x² + y²)², so cos θ = X / (x² + y²) and sin θ = Y / (x² + y²), with no arctan2, cos or sin
    (where x² + y² = 0 they come from θ = arctan2(Y, X), as :func:`ik_kernel`).  Returns the index of the first
    pose with some Γ_i < 0 (out of reach), or −1.
    """
    first_bad = -1
    for n in range(position.shape[0]):
        p, r = position[n], rotation[n]
        for k in range(6):
            x, y, p_i, g = _reach(geometry, l1, l2, k, p, r)
            gamma[n, k] = g
            if g < 0.0 and first_bad < 0:
                first_bad = n
            root = branch * np.sqrt(max(g, 0.0))
            c, s, planar = p_i * x - y * root, p_i * y + x * root, x * x + y * y
            if planar > 0.0:
                c, s = c / planar, s / planar
            else:
                angle = np.arctan2(s, c)
                c, s = np.cos(angle), np.sin(angle)
            _jacobian_row(geometry, l1, k, p, r, c, s, jq[n], jac[n])
    return first_bad


@njit(cache=True, inline="always", error_model="numpy")
def _jacobian_row(geometry, l1, k, p, r, c, s, jq, jac):
    """Row k of J and J_q,kk of one pose from cos θ_k, sin θ_k (the leg vectors of :func:`_legs`, Eq. 10)."""
    g = geometry[k]
    cb0 = r[0, 0] * g[3] + r[0, 1] * g[4] + r[0, 2] * g[5]
    cb1 = r[1, 0] * g[3] + r[1, 1] * g[4] + r[1, 2] * g[5]
    cb2 = r[2, 0] * g[3] + r[2, 1] * g[4] + r[2, 2] * g[5]
    oa0, oa1, oa2 = l1 * (c * g[6] + s * g[7]), l1 * (c * g[9] + s * g[10]), l1 * (c * g[12] + s * g[13])
    ab0, ab1, ab2 = p[0] + cb0 - g[0] - oa0, p[1] + cb1 - g[1] - oa1, p[2] + cb2 - g[2] - oa2
    e0, e1, e2 = _cross(oa0, oa1, oa2, ab0, ab1, ab2)
    diagonal = g[8] * e0 + g[11] * e1 + g[14] * e2  # z⁽ᵏ⁾ · (r_OA × r_AB)
    jq[k] = diagonal
    c0, c1, c2 = _cross(cb0, cb1, cb2, ab0, ab1, ab2)
    jac[k, 0], jac[k, 1], jac[k, 2] = ab0 / diagonal, ab1 / diagonal, ab2 / diagonal
    jac[k, 3], jac[k, 4], jac[k, 5] = c0 / diagonal, c1 / diagonal, c2 / diagonal


@njit(cache=True, error_model="numpy")
def jacobian_pose_kernel(geometry, l1, l2, position, rotation, limit, tol, branch, type_one, jac):
    """ONE pose (3,), (3, 3): the tests of :func:`poses_check_kernel`, then :func:`jacobian_only_kernel` into J
    (6, 6).

    Returns True if the pose passed them, is within reach, and every |J_q,ii| / (l1 l2) > ``type_one`` (the
    test of :func:`rss6_pin.kinematics.jacobian.check_type_one`, in the same arithmetic).
    """
    p, r = position.reshape(1, 3), rotation.reshape(1, 3, 3)
    if not poses_check_kernel(p, r, limit, tol):
        return False
    jq = np.empty((1, 6))
    if jacobian_only_kernel(geometry, l1, l2, p, r, branch, np.empty((1, 6)), jq, jac.reshape(1, 6, 6)) >= 0:
        return False
    for k in range(6):
        if not abs(jq[0, k]) / (l1 * l2) > type_one:  # NaN fails
            return False
    return True


@njit(cache=True, error_model="numpy")
def fk_pose_kernel(geometry, l1, l2, theta, position, rotation, limit, rotation_tol, tol, max_iterations, branch):
    """ONE θ (6,) from the start pose ``position`` (3,), ``rotation`` (3, 3), in place: :func:`fk_kernel`'s Newton.

    Returns True if θ is finite, the start pose passes :func:`poses_check_kernel` and the iteration converged on
    the elbow branch ``branch``.
    """
    for x in theta:
        if not np.isfinite(x):
            return False
    if not poses_check_kernel(position.reshape(1, 3), rotation.reshape(1, 3, 3), limit, rotation_tol):
        return False
    status, _, _ = _fk_one(geometry, l1, l2, theta, position, rotation, tol, max_iterations, branch, np.empty(6))
    return status == FK_CONVERGED


def valid_poses(position: np.ndarray, rotation: np.ndarray, limit: float, tol: float) -> bool:
    """True if float poses (N, 3), (N, 3, 3) pass every test of :func:`rss6_pin.kinematics.position.as_poses` (compiled:
    :func:`poses_check_kernel`); False says only that the NumPy checks must run to name what is wrong."""
    return bool(poses_check_kernel(plain(position), plain(rotation), float(limit), float(tol)))


def inverse_kinematics_pose(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, branch: int,
                            limit: float, tol: float) -> np.ndarray | None:
    """θ (6,) [rad] of ONE pose given as plain float arrays (3,), (3, 3) (:func:`plain`), its checks included.

    None if the pose fails a test of ``as_poses`` (``limit``, ``tol``) or is out of reach: the caller's checked
    path then raises the error that names it.
    """
    theta = np.empty(6)
    ok = ik_pose_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, position, rotation, limit, tol, float(branch), theta)
    return theta if ok else None


def jacobian_matrices(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
                      single: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """diag J_q (N, 6) [m²] and J = J_q⁻¹ J_x (N, 6, 6) of validated poses (Eqs. 9-11), without θ
    (:func:`jacobian_only_kernel`: no trigonometry).  The type I check on diag J_q is the caller's.

    Raises
    ------
    UnreachablePoseError
        As :func:`inverse_kinematics`.
    """
    n = len(position)
    g, jq, jac = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6, 6))
    bad = jacobian_only_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, plain(position), plain(rotation),
                               float(branch), g, jq, jac)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return jq, jac


def jacobian_pose(arrays: DesignArrays, position: np.ndarray, rotation: np.ndarray, branch: int, limit: float,
                  tol: float, type_one: float) -> np.ndarray | None:
    """J (6, 6) of ONE pose given as plain float arrays (3,), (3, 3), its checks and the type I test included.

    None if the pose fails a test, is out of reach or is doubtful for type I: the caller's checked path then
    raises the error that names it.
    """
    jac = np.empty((6, 6))
    ok = jacobian_pose_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, position, rotation, limit, tol, float(branch),
                              type_one, jac)
    return jac if ok else None


def forward_kinematics_pose(arrays: DesignArrays, theta: np.ndarray, position: np.ndarray, rotation: np.ndarray,
                            tol_m: float, max_iterations: int, branch: int, limit: float, rotation_tol: float) -> bool:
    """FK of ONE θ (6,) in place on a copy of the start pose (3,), (3, 3), all plain float arrays.

    True if θ and the start pose pass the checks and FK converged on ``branch``; False otherwise (the caller's
    checked path then raises the error that names the input or the failure).
    """
    return bool(fk_pose_kernel(arrays.packed, arrays.l1_m, arrays.l2_m, theta, position, rotation, limit,
                               rotation_tol, tol_m, max_iterations, float(branch)))


