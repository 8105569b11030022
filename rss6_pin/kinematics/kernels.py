"""Compiled forms (Numba) of the kinematics of :mod:`rss6_pin.kinematics.position` and
:mod:`rss6_pin.kinematics.jacobian`: inverse kinematics and Γ (Eqs. 3-6), the leg vectors, J_x, J_q and J
(Eqs. 9-11), J̇ along a twist, forward kinematics, the checks of a pose, and one pose's public calls with their
checks compiled in.

NumPy pays 1-12 µs per call on 3-vectors and 6 × 6 matrices, which is most of the cost of one pose.  These
kernels do the arithmetic of the NumPy references one pose at a time in a compiled loop, and the tests compare
them to 1e-12.  The dynamics kernels (:mod:`rss6_pin.dynamics.decoupled_kernels`,
:mod:`rss6_pin.dynamics.exact_kernels`) build on the leg vectors, J and FK here.

Every kernel takes the design as ``design``, the one-record array of
:data:`rss6_pin.kinematics.geometry.DESIGN_RECORD` (O_i, b_i, R_i, l1, l2 by name), and validated arrays with a
leading pose axis, shapes (N, 3), (N, 3, 3), (N, 6), as :func:`rss6_pin.kinematics.position.as_poses` and
:func:`rss6_pin.kinematics.position.as_angles` return them.  A record array crosses into compiled code as fast
as a plain array (a tuple of arrays costs about a microsecond more per call, most of a one-pose IK).  The
public functions take the :class:`~rss6_pin.design.Design` and raise the same typed errors, with the same
messages, as the reference implementations.

Division follows NumPy's rules (``error_model="numpy"``: x/0 is ±inf or NaN, never an exception), as in the
references, so that a singular or unreachable pose reaches the wrappers' checks and their typed errors.

The kernels are compiled on their first call (``@njit(cache=True)``: the machine code is cached on disk
beside this module, so later processes load it instead of compiling); importing this module compiles nothing.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rss6_pin._jit import cross, solve6
from rss6_pin.design import Design
from rss6_pin.errors import AssemblyModeError, ConvergenceError, UnreachablePoseError

from .geometry import design_arrays

#: Trust region of the FK Newton step (as rss6_pin.kinematics.position.forward_kinematics): 5 cm / 0.05 rad.
FK_TRUST_RADIUS = 0.05
#: Status codes of :func:`fk_kernel` per pose.
FK_CONVERGED, FK_SINGULAR, FK_NOT_CONVERGED, FK_OTHER_BRANCH = 0, 1, 2, 3


# ============================================================================ Eqs. (3)-(6): IK and Γ
@njit(cache=True, inline="always", error_model="numpy")
def _reach(design, k, p, r):
    """Leg k's x, y (track frame), p_i and Γ_k of Eqs. (3)-(4) at the pose p, r: B_k − O_k in track frame k."""
    d = design[0]
    b, o, t = d.platform_points_m, d.base_points_m, d.track_rotations
    d0 = p[0] + r[0, 0] * b[k, 0] + r[0, 1] * b[k, 1] + r[0, 2] * b[k, 2] - o[k, 0]
    d1 = p[1] + r[1, 0] * b[k, 0] + r[1, 1] * b[k, 1] + r[1, 2] * b[k, 2] - o[k, 1]
    d2 = p[2] + r[2, 0] * b[k, 0] + r[2, 1] * b[k, 1] + r[2, 2] * b[k, 2] - o[k, 2]
    x = t[k, 0, 0] * d0 + t[k, 1, 0] * d1 + t[k, 2, 0] * d2  # local = R_kᵀ d
    y = t[k, 0, 1] * d0 + t[k, 1, 1] * d1 + t[k, 2, 1] * d2
    z = t[k, 0, 2] * d0 + t[k, 1, 2] * d1 + t[k, 2, 2] * d2
    l1, l2 = d.l1_m, d.l2_m
    p_i = (x * x + y * y + z * z + l1 * l1 - l2 * l2) / (2.0 * l1)
    return x, y, p_i, x * x + y * y - p_i * p_i


@njit(cache=True, inline="always", error_model="numpy")
def _angle_terms(x, y, p_i, g, branch):
    """(X, Y) of Eq. (5) with θ = atan2(Y, X): X = p_i x − y δ√Γ, Y = p_i y + x δ√Γ (common factor 1/(x² + y²))."""
    root = branch * np.sqrt(max(g, 0.0))
    return p_i * x - y * root, p_i * y + x * root


@njit(cache=True, error_model="numpy")
def ik_kernel(design, position, rotation, branch, theta, gamma):
    """Eqs. (3)-(6) for N poses: fills θ (N, 6) [rad] and Γ (N, 6) [m²]; θ is meaningless where Γ < 0.

    Returns the index of the first pose with some Γ_i < 0 (out of reach), or −1.
    """
    first_bad = -1
    for n in range(position.shape[0]):
        for k in range(6):
            x, y, p_i, g = _reach(design, k, position[n], rotation[n])
            gamma[n, k] = g
            if g < 0.0 and first_bad < 0:
                first_bad = n
            c, s = _angle_terms(x, y, p_i, g, branch)
            theta[n, k] = np.arctan2(s, c)
    return first_bad


# ============================================================================ Eqs. (9)-(11): legs, J_x, J_q, J
@njit(cache=True, inline="always", error_model="numpy")
def _tip(design, k, c, s, out):
    """out[k] ← A_k − O_k = l1 R_k (cos θ_k, sin θ_k, 0) in the world frame, from c = cos θ_k, s = sin θ_k."""
    d = design[0]
    t = d.track_rotations
    for i in range(3):
        out[k, i] = d.l1_m * (c * t[k, i, 0] + s * t[k, i, 1])


@njit(cache=True, inline="always", error_model="numpy")
def _arm(design, k, r, out):
    """out[k] ← r_CB,k = R b_k in the world frame."""
    b = design[0].platform_points_m
    for i in range(3):
        out[k, i] = r[i, 0] * b[k, 0] + r[i, 1] * b[k, 1] + r[i, 2] * b[k, 2]


@njit(cache=True, inline="always", error_model="numpy")
def _leg(design, k, p, r, c, s, rcb, roa, rab):
    """Leg k's vectors r_CB, r_OA, r_AB (rows k of the (6, 3) arrays, world frame) at cos θ_k = c, sin θ_k = s."""
    o = design[0].base_points_m
    _tip(design, k, c, s, roa)
    _arm(design, k, r, rcb)
    for i in range(3):
        rab[k, i] = p[i] + rcb[k, i] - o[k, i] - roa[k, i]


@njit(cache=True, error_model="numpy")
def _legs(design, p, r, theta, rcb, roa, rab):
    """Leg vectors r_CB, r_OA, r_AB (6, 3) of one pose at the motor angles θ (world frame)."""
    for k in range(6):
        _leg(design, k, p, r, np.cos(theta[k]), np.sin(theta[k]), rcb, roa, rab)


@njit(cache=True, inline="always", error_model="numpy")
def _jx_row(rcb, rab, k, row):
    """row ← row k of J_x (Eq. 10), [r_AB,kᵀ, (r_CB,k × r_AB,k)ᵀ]."""
    c0, c1, c2 = cross((rcb[k, 0], rcb[k, 1], rcb[k, 2]), (rab[k, 0], rab[k, 1], rab[k, 2]))
    row[0], row[1], row[2], row[3], row[4], row[5] = rab[k, 0], rab[k, 1], rab[k, 2], c0, c1, c2


@njit(cache=True, inline="always", error_model="numpy")
def _jq_entry(design, k, roa, rab):
    """J_q,kk of Eq. (10), z⁽ᵏ⁾ · (r_OA,k × r_AB,k)."""
    t = design[0].track_rotations
    e0, e1, e2 = cross((roa[k, 0], roa[k, 1], roa[k, 2]), (rab[k, 0], rab[k, 1], rab[k, 2]))
    return t[k, 0, 2] * e0 + t[k, 1, 2] * e1 + t[k, 2, 2] * e2


@njit(cache=True, error_model="numpy")
def _jx_jq(design, rcb, roa, rab, jx, jq):
    """Rows of J_x (Eq. 10) and the diagonal of J_q of one pose from its leg vectors."""
    for k in range(6):
        _jx_row(rcb, rab, k, jx[k])
        jq[k] = _jq_entry(design, k, roa, rab)


@njit(cache=True, inline="always", error_model="numpy")
def _pose_jacobian(design, p, r, theta, legs, jx, jq, jac):
    """One pose's leg vectors (into ``legs`` (3, 6, 3): r_CB, r_OA, r_AB), J_x, diag J_q and J = J_q⁻¹ J_x."""
    _legs(design, p, r, theta, legs[0], legs[1], legs[2])
    _jx_jq(design, legs[0], legs[1], legs[2], jx, jq)
    for k in range(6):
        for j in range(6):
            jac[k, j] = jx[k, j] / jq[k]


@njit(cache=True, error_model="numpy")
def jacobian_at_kernel(design, position, rotation, theta, jx, jq, jac):
    """J_x, diag J_q and J = J_q⁻¹ J_x (Eqs. 9-11) of N poses at their known motor angles θ (N, 6)."""
    legs = np.empty((3, 6, 3))
    for n in range(position.shape[0]):
        _pose_jacobian(design, position[n], rotation[n], theta[n], legs, jx[n], jq[n], jac[n])


@njit(cache=True, error_model="numpy")
def jacobian_kernel(design, position, rotation, branch, theta, gamma, jx, jq, jac):
    """IK, then J_x, diag J_q and J = J_q⁻¹ J_x (Eqs. 9-11) for N poses; returns ik_kernel's first bad pose."""
    first_bad = ik_kernel(design, position, rotation, branch, theta, gamma)
    jacobian_at_kernel(design, position, rotation, theta, jx, jq, jac)
    return first_bad


@njit(cache=True, error_model="numpy")
def jacobian_only_kernel(design, position, rotation, branch, gamma, jq, jac):
    """J = J_q⁻¹ J_x (Eqs. 9-11) and diag J_q of N poses without θ itself: fills Γ (N, 6), jq (N, 6), J (N, 6, 6).

    The input link's direction is read off Eq. (5) directly: with X, Y of :func:`_angle_terms`,
    X² + Y² = (x² + y²)², so cos θ = X / (x² + y²) and sin θ = Y / (x² + y²), with no arctan2, cos or sin
    (where x² + y² = 0 they come from θ = arctan2(Y, X), as :func:`ik_kernel`).  Returns the index of the first
    pose with some Γ_i < 0 (out of reach), or −1.
    """
    first_bad = -1
    legs = np.empty((3, 6, 3))
    rcb, roa, rab = legs[0], legs[1], legs[2]
    for n in range(position.shape[0]):
        p, r = position[n], rotation[n]
        for k in range(6):
            x, y, p_i, g = _reach(design, k, p, r)
            gamma[n, k] = g
            if g < 0.0 and first_bad < 0:
                first_bad = n
            c, s = _angle_terms(x, y, p_i, g, branch)
            planar = x * x + y * y
            if planar > 0.0:
                c, s = c / planar, s / planar
            else:
                angle = np.arctan2(s, c)
                c, s = np.cos(angle), np.sin(angle)
            _leg(design, k, p, r, c, s, rcb, roa, rab)
            _jx_row(rcb, rab, k, jac[n, k])
            diagonal = _jq_entry(design, k, roa, rab)
            jq[n, k] = diagonal
            for j in range(6):
                jac[n, k, j] /= diagonal
    return first_bad


@njit(cache=True, error_model="numpy")
def _jacobian_dot_pose(design, rcb, roa, rab, jq, jac, twist, jac_dot):
    """J̇ of one pose along its world twist [v; ω] from its leg vectors, J and diag J_q (Eq. 9 differentiated)."""
    t = design[0].track_rotations
    v0, v1, v2, w0, w1, w2 = twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]
    row = np.empty(6)
    for k in range(6):
        rate = 0.0
        for j in range(6):
            rate += jac[k, j] * twist[j]
        z0, z1, z2 = t[k, 0, 2], t[k, 1, 2], t[k, 2, 2]
        a0, a1, a2 = cross((z0, z1, z2), (roa[k, 0], roa[k, 1], roa[k, 2]))
        a0, a1, a2 = rate * a0, rate * a1, rate * a2
        d0, d1, d2 = cross((w0, w1, w2), (rcb[k, 0], rcb[k, 1], rcb[k, 2]))
        b0, b1, b2 = v0 + d0 - a0, v1 + d1 - a1, v2 + d2 - a2
        e0, e1, e2 = cross((d0, d1, d2), (rab[k, 0], rab[k, 1], rab[k, 2]))
        f0, f1, f2 = cross((rcb[k, 0], rcb[k, 1], rcb[k, 2]), (b0, b1, b2))
        row[0], row[1], row[2], row[3], row[4], row[5] = b0, b1, b2, e0 + f0, e1 + f1, e2 + f2
        g0, g1, g2 = cross((a0, a1, a2), (rab[k, 0], rab[k, 1], rab[k, 2]))
        h0, h1, h2 = cross((roa[k, 0], roa[k, 1], roa[k, 2]), (b0, b1, b2))
        jq_dot = z0 * (g0 + h0) + z1 * (g1 + h1) + z2 * (g2 + h2)
        for j in range(6):
            jac_dot[k, j] = (row[j] - jq_dot * jac[k, j]) / jq[k]


@njit(cache=True, error_model="numpy")
def jacobian_rate_kernel(design, position, rotation, twist, branch, theta, gamma, jq, jac, jac_dot):
    """J and J̇ along the world twist [v; ω] for N poses (the derivative of the rows of Eq. 9).

    Ȧ_i = θ̇_i z⁽ⁱ⁾ × r_OA,i, ṙ_CB,i = ω × r_CB,i, ṙ_AB,i = v + ṙ_CB,i − Ȧ_i and J̇ = J_q⁻¹ (J̇_x − J̇_q J),
    as :func:`rss6_pin.kinematics.jacobian.jacobian_rate`.
    """
    first_bad = ik_kernel(design, position, rotation, branch, theta, gamma)
    legs, jx = np.empty((3, 6, 3)), np.empty((6, 6))
    for n in range(position.shape[0]):
        _pose_jacobian(design, position[n], rotation[n], theta[n], legs, jx, jq[n], jac[n])
        _jacobian_dot_pose(design, legs[0], legs[1], legs[2], jq[n], jac[n], twist[n], jac_dot[n])
    return first_bad


# ============================================================================ forward kinematics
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
def _newton_step(phi, p, r):
    """p ← p + v, R ← exp(ω) R for the Newton step ξ = [v; ω] = ``phi``, shortened to the trust region."""
    norm = 0.0
    for i in range(6):
        norm += phi[i] * phi[i]
    norm = np.sqrt(norm)
    scale = min(1.0, FK_TRUST_RADIUS / max(norm, 1e-300))
    for i in range(3):
        p[i] += scale * phi[i]
    _rotate_by(scale * phi[3], scale * phi[4], scale * phi[5], r)


@njit(cache=True, error_model="numpy")
def _fk_one(design, theta, p, r, tol, max_iterations, branch, elbow):
    """Newton on the closures of one pose, in place on p, r; returns (status, iterations, residual)."""
    o, l2 = design[0].base_points_m, design[0].l2_m
    tips = np.empty((6, 3))
    for k in range(6):
        _tip(design, k, np.cos(theta[k]), np.sin(theta[k]), tips)
        for i in range(3):
            tips[k, i] += o[k, i]
    leg, bw, jx, phi = np.empty((6, 3)), np.empty((6, 3)), np.empty((6, 6)), np.empty(6)
    residual = 0.0
    iteration = 0
    for iteration in range(max_iterations + 1):
        residual = 0.0
        for k in range(6):
            _arm(design, k, r, bw)
            for i in range(3):
                leg[k, i] = p[i] + bw[k, i] - tips[k, i]
            length2 = leg[k, 0] ** 2 + leg[k, 1] ** 2 + leg[k, 2] ** 2
            residual = max(residual, abs(np.sqrt(length2) - l2))
            phi[k] = -0.5 * (length2 - l2 * l2)
            _jx_row(bw, leg, k, jx[k])
        if residual <= tol or iteration == max_iterations:
            break
        if not solve6(jx, phi):
            return FK_SINGULAR, iteration, residual
        _newton_step(phi, p, r)
    if not residual <= tol:
        return FK_NOT_CONVERGED, iteration, residual
    for k in range(6):  # J_q,kk = z⁽ᵏ⁾ · (r_OA × r_AB) = −δ_k l1 √Γ_k: its sign is the elbow branch
        for i in range(3):
            tips[k, i] -= o[k, i]
    wrong = 0
    for k in range(6):
        elbow[k] = _jq_entry(design, k, tips, leg)
        wrong += np.sign(elbow[k]) != -branch
    return (FK_CONVERGED if wrong == 0 else FK_OTHER_BRANCH), iteration, residual


@njit(cache=True, error_model="numpy")
def fk_kernel(design, theta, position, rotation, tol, max_iterations, branch, status, iterations, residual,
              elbow):
    """Forward kinematics of N poses in place on the start poses ``position`` (N, 3), ``rotation`` (N, 3, 3).

    Per pose: the Newton iteration of :func:`rss6_pin.kinematics.position.forward_kinematics` (residual
    φ_i = ½(|B_i − A_i|² − l2²), step J_x ξ = −φ, trust region, p ← p + v, R ← exp(ω) R), stopping when
    max_i | |B_i − A_i| − l2 | ≤ tol; fills status, iterations, residual [m] and the J_q diagonal ``elbow``
    (whose signs are the elbow branches).  Returns the first pose whose status is not FK_CONVERGED, or −1.
    """
    first_bad = -1
    for n in range(theta.shape[0]):
        s, it, res = _fk_one(design, theta[n], position[n], rotation[n], tol, max_iterations, branch, elbow[n])
        status[n], iterations[n], residual[n] = s, it, res
        if s != FK_CONVERGED and first_bad < 0:
            first_bad = n
    return first_bad


# ============================================================================ checks of the inputs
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



@njit(cache=True, error_model="numpy")
def poses_check_kernel(position, rotation, limit, tol):
    """True if the poses (N, 3), (N, 3, 3) pass every test of :func:`rss6_pin.kinematics.position.as_poses`: each
    |p_j| <= limit (NaN and inf fail) and each R a rotation to ``tol`` (:func:`rotation_check_kernel`)."""
    for n in range(position.shape[0]):
        for j in range(3):
            if not abs(position[n, j]) <= limit:
                return False
    return rotation_check_kernel(rotation, tol) < 0


# ============================================================================ one pose, its checks compiled in
@njit(cache=True, error_model="numpy")
def ik_pose_kernel(design, position, rotation, limit, tol, branch, theta):
    """ONE pose (3,), (3, 3): the tests of :func:`poses_check_kernel`, then :func:`ik_kernel` into θ (6,).

    Returns True if the pose passed them and is within reach of every leg.
    """
    p, r = position.reshape(1, 3), rotation.reshape(1, 3, 3)
    if not poses_check_kernel(p, r, limit, tol):
        return False
    return ik_kernel(design, p, r, branch, theta.reshape(1, 6), np.empty((1, 6))) < 0


@njit(cache=True, error_model="numpy")
def jacobian_pose_kernel(design, position, rotation, limit, tol, branch, type_one, jac):
    """ONE pose (3,), (3, 3): the tests of :func:`poses_check_kernel`, then :func:`jacobian_only_kernel` into J
    (6, 6).

    Returns True if the pose passed them, is within reach, and every |J_q,ii| / (l1 l2) > ``type_one`` (the
    test of :func:`rss6_pin.kinematics.jacobian.check_type_one`, in the same arithmetic).
    """
    p, r = position.reshape(1, 3), rotation.reshape(1, 3, 3)
    if not poses_check_kernel(p, r, limit, tol):
        return False
    jq = np.empty((1, 6))
    if jacobian_only_kernel(design, p, r, branch, np.empty((1, 6)), jq, jac.reshape(1, 6, 6)) >= 0:
        return False
    scale = design[0].l1_m * design[0].l2_m
    for k in range(6):
        if not abs(jq[0, k]) / scale > type_one:  # NaN fails
            return False
    return True


@njit(cache=True, error_model="numpy")
def fk_pose_kernel(design, theta, position, rotation, limit, rotation_tol, tol, max_iterations, branch):
    """ONE θ (6,) from the start pose ``position`` (3,), ``rotation`` (3, 3), in place: :func:`fk_kernel`'s Newton.

    Returns True if θ is finite, the start pose passes :func:`poses_check_kernel` and the iteration converged on
    the elbow branch ``branch``.
    """
    for x in theta:
        if not np.isfinite(x):
            return False
    if not poses_check_kernel(position.reshape(1, 3), rotation.reshape(1, 3, 3), limit, rotation_tol):
        return False
    status, _, _ = _fk_one(design, theta, position, rotation, tol, max_iterations, branch, np.empty(6))
    return status == FK_CONVERGED


# ============================================================================ public functions
def plain(values: np.ndarray) -> np.ndarray:
    """A C-contiguous, writable float array (a copy only if needed): the one array type the kernels are compiled
    for, so that a read-only or strided input does not compile (and cache) another specialisation."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.flags.c_contiguous and (
            values.flags.writeable):
        return values
    return np.array(values, dtype=float, order="C")


def theta_and_gamma(design: Design, position: np.ndarray, rotation: np.ndarray,
                    branch: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """θ [rad] and Γ_i [m²] (Eqs. 3-6), each (N, 6), of validated poses (N, 3), (N, 3, 3); θ is meaningless where
    Γ_i < 0, and nothing is raised for it."""
    n = len(position)
    theta, g = np.empty((n, 6)), np.empty((n, 6))
    ik_kernel(design_arrays(design).record, plain(position), plain(rotation), float(branch), theta, g)
    return theta, g


def inverse_kinematics(design: Design, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
                       single: bool = False) -> np.ndarray:
    """θ [rad], (N, 6), of validated poses (N, 3), (N, 3, 3) (Eqs. 3-6).

    Raises
    ------
    UnreachablePoseError
        If some Γ_i < 0, as :func:`rss6_pin.kinematics.position.inverse_kinematics` (``single`` words it for one pose).
    """
    n = len(position)
    theta, g = np.empty((n, 6)), np.empty((n, 6))
    bad = ik_kernel(design_arrays(design).record, plain(position), plain(rotation), float(branch), theta, g)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta


def gamma(design: Design, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Reachability Γ_i of Eq. (4) [m²], (N, 6), of validated poses; no error for Γ < 0."""
    return theta_and_gamma(design, position, rotation)[1]


def jacobians(design: Design, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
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
    bad = jacobian_kernel(design_arrays(design).record, plain(position), plain(rotation), float(branch), theta, g,
                          jx, jq, jac)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta, jx, jq, jac


def jacobian_at(design: Design, position: np.ndarray, rotation: np.ndarray,
                theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """diag J_q (N, 6) [m²] and J = J_q⁻¹ J_x (N, 6, 6) (Eqs. 9-11) of validated poses at known motor angles θ
    (N, 6) (no inverse kinematics, no check: J is ±inf or NaN where J_q,ii = 0)."""
    n = len(position)
    jx, jq, jac = np.empty((n, 6, 6)), np.empty((n, 6)), np.empty((n, 6, 6))
    jacobian_at_kernel(design_arrays(design).record, plain(position), plain(rotation), plain(theta), jx, jq, jac)
    return jq, jac


def jacobian_matrices(design: Design, position: np.ndarray, rotation: np.ndarray, branch: int = -1,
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
    bad = jacobian_only_kernel(design_arrays(design).record, plain(position), plain(rotation), float(branch), g, jq,
                               jac)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return jq, jac


def jacobian_rate(design: Design, position: np.ndarray, rotation: np.ndarray, twist: np.ndarray,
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
    bad = jacobian_rate_kernel(design_arrays(design).record, plain(position), plain(rotation), plain(twist),
                               float(branch), theta, g, jq, jac, jac_dot)
    if bad >= 0:
        _raise_unreachable(g, bad, single)
    return theta, jac, jac_dot, jq


def forward_kinematics(design: Design, theta: np.ndarray, position: np.ndarray, rotation: np.ndarray,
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
    bad = fk_kernel(design_arrays(design).record, plain(theta), p, r, float(tol_m), int(max_iterations),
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


def valid_poses(position: np.ndarray, rotation: np.ndarray, limit: float, tol: float) -> bool:
    """True if float poses (N, 3), (N, 3, 3) pass every test of :func:`rss6_pin.kinematics.position.as_poses` (compiled:
    :func:`poses_check_kernel`); False says only that the NumPy checks must run to name what is wrong."""
    return bool(poses_check_kernel(plain(position), plain(rotation), float(limit), float(tol)))


def inverse_kinematics_pose(design: Design, position: np.ndarray, rotation: np.ndarray, branch: int,
                            limit: float, tol: float) -> np.ndarray | None:
    """θ (6,) [rad] of ONE pose given as plain float arrays (3,), (3, 3) (:func:`plain`), its checks included.

    None if the pose fails a test of ``as_poses`` (``limit``, ``tol``) or is out of reach: the caller's checked
    path then raises the error that names it.
    """
    theta = np.empty(6)
    ok = ik_pose_kernel(design_arrays(design).record, position, rotation, limit, tol, float(branch), theta)
    return theta if ok else None


def jacobian_pose(design: Design, position: np.ndarray, rotation: np.ndarray, branch: int, limit: float,
                  tol: float, type_one: float) -> np.ndarray | None:
    """J (6, 6) of ONE pose given as plain float arrays (3,), (3, 3), its checks and the type I test included.

    None if the pose fails a test, is out of reach or is doubtful for type I: the caller's checked path then
    raises the error that names it.
    """
    jac = np.empty((6, 6))
    ok = jacobian_pose_kernel(design_arrays(design).record, position, rotation, limit, tol, float(branch), type_one,
                              jac)
    return jac if ok else None


def forward_kinematics_pose(design: Design, theta: np.ndarray, position: np.ndarray, rotation: np.ndarray,
                            tol_m: float, max_iterations: int, branch: int, limit: float, rotation_tol: float) -> bool:
    """FK of ONE θ (6,) in place on a copy of the start pose (3,), (3, 3), all plain float arrays.

    True if θ and the start pose pass the checks and FK converged on ``branch``; False otherwise (the caller's
    checked path then raises the error that names the input or the failure).
    """
    return bool(fk_pose_kernel(design_arrays(design).record, theta, position, rotation, limit, rotation_tol, tol_m,
                               max_iterations, float(branch)))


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
