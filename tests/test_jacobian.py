"""Velocity Jacobians (Eqs. 9-11) and singularity measures (paper §3.2, SPEC).

References, independent of the code under test:

- central finite differences of the closed-form IK along world twists ξ = [v; ω]
  (p ± ε v, R ← exp(±ε ω) R, SciPy for exp), the definition θ̇ = J ξ of SPEC;
- the identity |J_q,ii| = l1 √Γ_i: in track frame i, with B_i at (x, y) and A_i at
  l1 (cos θ, sin θ), z⁽ⁱ⁾ · (r_OA × r_AB) = z⁽ⁱ⁾ · (r_OA × r_OB) = l1 (y cos θ − x sin θ), and
  Eq. (3) x cos θ + y sin θ = p_i gives (y cos θ − x sin θ)² = x² + y² − p_i² = Γ_i;
- invariances: the 120° symmetry of Table I, and geometric scaling (homogeneous J).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rss6_pin import SingularPoseError, UnreachablePoseError
from rss6_pin.kinematics.jacobian import (
    TYPE_ONE_LIMIT,
    check_type_one,
    condition_numbers,
    jacobian,
    jacobian_q,
    jacobian_x,
    singularity_measures,
)
from rss6_pin.kinematics.position import gamma, home_pose, inverse_kinematics

#: Step of the central differences [m for v, rad for ω].  Truncation ~ε² |θ'''| ≤ 1e-12·(2e3 near
#: the sampled box's edge) relative, rounding ~eps / ε ≈ 1e-10; observed ≤ 3e-9 relative.
FD_STEP = 1e-6
#: Relative (Frobenius) agreement of J with finite differences: the brief's 1e-7, 30× observed.
FD_TOL = 1e-7


def finite_difference_jacobian(design, p, r, eps=FD_STEP) -> np.ndarray:
    """Column j: (θ(p + ε v, exp(ε ω) R) − θ(p − ε v, exp(−ε ω) R)) / 2ε for ξ = e_j = [v; ω]."""
    columns = []
    for j in range(6):
        xi = np.eye(6)[j]
        v, w = xi[:3], xi[3:]
        plus = inverse_kinematics(design, p + eps * v, Rotation.from_rotvec(eps * w).as_matrix() @ r)
        minus = inverse_kinematics(design, p - eps * v, Rotation.from_rotvec(-eps * w).as_matrix() @ r)
        columns.append((plus - minus) / (2 * eps))
    return np.stack(columns, axis=1)


def relative_error(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ------------------------------------------------------------------- shapes and structure
def test_shapes_single_and_batch(design, reachable_poses):
    """J, J_x, J_q are (6, 6) for one pose and (N, 6, 6) for N; J_q is diagonal."""
    p, r = reachable_poses(design, np.random.default_rng(30), 5)
    for func in (jacobian, jacobian_x, jacobian_q):
        assert func(design, p[0], r[0]).shape == (6, 6)
        assert func(design, p, r).shape == (5, 6, 6)
    jq = jacobian_q(design, p, r)
    off_diagonal = jq * (1 - np.eye(6))
    assert np.all(off_diagonal == 0)


def test_jacobian_matches_finite_differences_at_home(design):
    """θ̇ = J ξ at home, against central differences of the IK (FD_TOL relative)."""
    p, r = home_pose(design)
    assert relative_error(jacobian(design, p, r), finite_difference_jacobian(design, p, r)) <= FD_TOL


def test_jacobian_matches_finite_differences_at_random_poses(design, reachable_poses):
    """The same at 25 random reachable poses (world-frame twist convention of SPEC)."""
    p, r = reachable_poses(design, np.random.default_rng(31), 25)
    for n in range(len(p)):
        fd = finite_difference_jacobian(design, p[n], r[n])
        assert relative_error(jacobian(design, p[n], r[n]), fd) <= FD_TOL, n


def test_batched_jacobian_equals_per_pose(design, reachable_poses):
    """J of a batch equals J pose by pose (same arithmetic: 1e-14 relative)."""
    p, r = reachable_poses(design, np.random.default_rng(32), 40)
    batch = jacobian(design, p, r)
    for n in range(len(p)):
        np.testing.assert_allclose(batch[n], jacobian(design, p[n], r[n]), rtol=1e-14,
                                   atol=1e-14 * np.abs(batch[n]).max())


def test_jacobian_is_jq_inverse_times_jx(design, reachable_poses):
    """J = J_q⁻¹ J_x (Eq. 11).  J_q is diagonal, so solving is one division per row: 1e-14 relative."""
    p, r = reachable_poses(design, np.random.default_rng(33), 40)
    expected = np.linalg.solve(jacobian_q(design, p, r), jacobian_x(design, p, r))
    np.testing.assert_allclose(jacobian(design, p, r), expected, rtol=1e-14, atol=1e-14 * np.abs(expected).max())


def test_jx_rows_are_eq_9(design):
    """At home, row i of J_x is [r_AB,iᵀ, (r_CB,i × r_AB,i)ᵀ] built from SPEC's points (1e-15 m)."""
    p, r = home_pose(design)
    lb, lp = np.array(design.lambda_b), np.array(design.lambda_p)
    a = (design.r_b + design.l1) * np.stack([np.cos(lb), np.sin(lb), 0 * lb], axis=1)  # θ = 0
    r_cb = design.r_p * np.stack([np.cos(lp), np.sin(lp), 0 * lp], axis=1)
    r_ab = p + r_cb - a
    expected = np.concatenate([r_ab, np.cross(r_cb, r_ab)], axis=1)
    np.testing.assert_allclose(jacobian_x(design, p, r), expected, atol=1e-15)


def test_jq_diagonal_is_l1_sqrt_gamma(design, reachable_poses):
    """|J_q,ii| = l1 √Γ_i (module docstring), at 200 poses; 1e-12 relative (a square root of a
    difference of O(0.1 m²) terms against a triple product)."""
    p, r = reachable_poses(design, np.random.default_rng(34), 200)
    diag = np.diagonal(jacobian_q(design, p, r), axis1=1, axis2=2)
    np.testing.assert_allclose(np.abs(diag), design.l1 * np.sqrt(gamma(design, p, r)), rtol=1e-12)


# ------------------------------------------------------------------- singularity measures
def test_singularity_measures_at_home(design):
    """At home the measures are finite and sensible.

    At θ = 0, A_i = O_i + l1 x⁽ⁱ⁾ and B_i is z_home above A_i's plane, so J_q,ii = l1 z_home and
    det J_q = (l1 z_home)⁶ exactly (rounding: 1e-13 relative).  det J_x = det of the matrix
    built by this test's own J_x; the condition number is that of [J_v, J_ω / r_p], ≥ 1 and
    modest (the paper's home is well-conditioned).
    """
    p, r = home_pose(design)
    m = singularity_measures(design, p, r)
    assert m.det_jq == pytest.approx((design.l1 * design.z_home) ** 6, rel=1e-13)
    assert m.det_jx == pytest.approx(np.linalg.det(jacobian_x(design, p, r)), rel=1e-13)
    assert m.det_jx != 0.0 and np.isfinite(m.det_jx)
    j = jacobian(design, p, r)
    homogeneous = np.concatenate([j[:, :3], j[:, 3:] / design.r_p], axis=1)
    assert m.condition == pytest.approx(np.linalg.cond(homogeneous), rel=1e-12)
    assert 1.0 <= m.condition < 10.0
    assert m.length_m == design.r_p


def test_singularity_measures_batch_equals_single(design, reachable_poses):
    """Batched measures are arrays (N,) equal to the one-pose floats."""
    p, r = reachable_poses(design, np.random.default_rng(35), 10)
    m = singularity_measures(design, p, r)
    assert m.det_jq.shape == m.det_jx.shape == m.condition.shape == (10,)
    for n in range(10):
        one = singularity_measures(design, p[n], r[n])
        assert isinstance(one.condition, float)
        assert one.condition == pytest.approx(m.condition[n], rel=1e-13)
        assert one.det_jq == pytest.approx(m.det_jq[n], rel=1e-13)
        assert one.det_jx == pytest.approx(m.det_jx[n], rel=1e-13)


def test_measures_invariant_under_three_fold_symmetry(design, reachable_poses):
    """Turning the pose by Q = Rz(120°) (p → Q p, R → Q R Qᵀ) maps the mechanism onto itself with
    legs permuted (two 3-cycles, an even permutation), so J' = P J diag(Qᵀ, Qᵀ): det J_q, det J_x
    and the homogeneous condition number are unchanged (1e-10 relative: rounding of the turned data
    amplified by the condition number)."""
    q = Rotation.from_rotvec([0.0, 0.0, 2 * np.pi / 3]).as_matrix()
    p, r = reachable_poses(design, np.random.default_rng(36), 30)
    m = singularity_measures(design, p, r)
    turned = singularity_measures(design, p @ q.T, q @ r @ q.T)
    np.testing.assert_allclose(turned.condition, m.condition, rtol=1e-10)
    np.testing.assert_allclose(turned.det_jq, m.det_jq, rtol=1e-10)
    np.testing.assert_allclose(turned.det_jx, m.det_jx, rtol=1e-10)


def test_measures_scale_with_geometry(design, reachable_poses):
    """Scaling every length by s (design and position) leaves θ and the homogeneous condition
    number unchanged, and scales det J_q by s¹² [m¹²] and det J_x by s⁹ [m⁹] (units of SPEC's
    docstrings).  Tolerance 1e-12 relative: rounding only."""
    s = 2.5
    scaled = dataclasses.replace(design, l1=s * design.l1, l2=s * design.l2, r_b=s * design.r_b,
                                 r_p=s * design.r_p)
    p, r = reachable_poses(design, np.random.default_rng(37), 20)
    m, m_scaled = singularity_measures(design, p, r), singularity_measures(scaled, s * p, r)
    np.testing.assert_allclose(inverse_kinematics(scaled, s * p, r), inverse_kinematics(design, p, r),
                               atol=1e-12)
    np.testing.assert_allclose(m_scaled.condition, m.condition, rtol=1e-12)
    np.testing.assert_allclose(m_scaled.det_jq, s**12 * m.det_jq, rtol=1e-12)
    np.testing.assert_allclose(m_scaled.det_jx, s**9 * m.det_jx, rtol=1e-12)


# ------------------------------------------------------------------- type I singularity
def bisect_to_boundary(design, direction, leg):
    """Offset t along ``direction`` from home (R = I) at which Γ_leg reaches 0, bisected to adjacent
    floats; returns (t_inside with Γ ≥ 0, pose there)."""
    p_home, r = home_pose(design)
    inside, outside = 0.0, 0.2
    assert gamma(design, p_home + outside * direction, r)[leg] < 0
    while True:
        middle = 0.5 * (inside + outside)
        if middle in (inside, outside):
            return inside, (p_home + inside * direction, r)
        if gamma(design, p_home + middle * direction, r)[leg] >= 0:
            inside = middle
        else:
            outside = middle


def test_type_one_singularity_approach_along_x(design):
    """Moving the platform along +x at R = I, leg 6 leaves reach first (Γ_6 → 0: its input link and
    coupler align).  On the way det J_q → 0 like √Γ_6 and the condition number grows like 1/√Γ_6,
    i.e. like 1/√(distance): cond · √d stays within 10 % as d goes from 1 mm to 1 nm.  At the last
    float before the boundary, ``jacobian`` raises SingularPoseError with its condition number,
    while ``singularity_measures`` reports it (≥ 1e7) without raising."""
    x_hat = np.array([1.0, 0.0, 0.0])
    r = np.eye(3)
    leg = int(np.argmin(gamma(design, home_pose(design)[0] + 0.045 * x_hat, r)))
    assert leg == 5  # leg 6: λ_p = 307.5° is the joint that +x drags outward most
    t_edge, (p_edge, r_edge) = bisect_to_boundary(design, x_hat, leg)
    distances = np.array([1e-3, 1e-5, 1e-7, 1e-9])
    p_home = home_pose(design)[0]
    measures = [singularity_measures(design, p_home + (t_edge - d) * x_hat, r) for d in distances]
    det_jq = np.array([m.det_jq for m in measures])
    condition = np.array([m.condition for m in measures])
    assert np.all(np.diff(det_jq) < 0) and np.all(det_jq > 0)
    assert np.all(np.diff(condition) > 0)
    scaled = condition * np.sqrt(distances)
    np.testing.assert_allclose(scaled, scaled[0], rtol=0.1)
    with pytest.raises(SingularPoseError, match="condition number") as info:
        jacobian(design, p_edge, r_edge)
    assert "type I" in info.value.kind
    assert info.value.condition_number > info.value.limit == TYPE_ONE_LIMIT
    assert singularity_measures(design, p_edge, r_edge).condition >= 1e7


def test_jacobian_refuses_last_float_before_stretched_singularity(design):
    """Moving straight up at R = I, all six legs stretch out together (Γ_i → 0 at ≈ +156 mm).
    At the last float of z below that boundary the pose is singular to within one rounding unit
    of z, and the computed Γ_i (~1e-16 m²) is dominated by rounding (~1e-17 m² per term): checked
    with 60-digit arithmetic, the J_q,ii computed there are 43-245 % off, so every row of J is
    wrong in its first digit.  ``singularity_measures`` does not flag it either: all rows scale
    together, so the homogeneous condition number stays ≈ 4 (only det J_q ≈ 2e-55 m¹² shows it).
    SingularPoseError's contract ("a pose at, or numerically at, a singularity") asks
    ``jacobian`` to refuse this pose; it returns J with entries ~6e8 instead."""
    z_hat = np.array([0.0, 0.0, 1.0])
    _, (p_edge, r_edge) = bisect_to_boundary(design, z_hat, 0)
    assert gamma(design, p_edge, r_edge).max() < 1e-15
    with pytest.raises(SingularPoseError):
        jacobian(design, p_edge, r_edge)


def test_jacobian_of_unreachable_batch_names_pose(design):
    """J of a batch with an unreachable pose raises UnreachablePoseError naming that pose."""
    p_home, r = home_pose(design)
    p = np.stack([p_home, p_home + np.array([-0.06, 0.03, 0.0])])
    with pytest.raises(UnreachablePoseError, match="pose 1"):
        jacobian(design, p, r)


def test_compiled_jacobian_agrees_with_the_numpy_reference(design, reachable_poses):
    """J on the compiled default, one pose at a time (the fast path) and batched, against engine="numpy":
    relative to J's largest entry (rounding is relative), to 1e-12."""
    p, r = reachable_poses(design, np.random.default_rng(44), 40, half_width_m=0.02, half_angle_rad=0.1)
    reference = jacobian(design, p, r, engine="numpy")
    scale = np.abs(reference).max()
    assert np.abs(jacobian(design, p, r) - reference).max() <= 1e-12 * scale
    for n in range(len(p)):
        assert np.abs(jacobian(design, p[n], r[n]) - reference[n]).max() <= 1e-12 * scale


def test_compiled_jacobian_refuses_type_one_as_the_reference(design):
    """At the last float before leg 6's type I boundary both engines raise the same SingularPoseError, one pose
    and in a batch."""
    _, (p_edge, r_edge) = bisect_to_boundary(design, np.array([1.0, 0.0, 0.0]), 5)
    p_home, r_home = home_pose(design)
    for position, rotation in ((p_edge, r_edge), (np.stack([p_home, p_edge]), np.stack([r_home, r_edge]))):
        errors = []
        for engine in ("numba", "numpy"):
            with pytest.raises(SingularPoseError, match="type I") as info:
                jacobian(design, position, rotation, engine=engine)
            errors.append(str(info.value))
        assert errors[0] == errors[1]


def test_type_one_check_names_an_infinite_condition_for_a_zero_or_nan_diagonal(design):
    """A diagonal of J_q that is zero or not a number is refused with κ = inf, never 'nan' or 1e300."""
    for bad in (0.0, np.nan):
        diagonal = np.full(6, 1e-3)
        diagonal[2] = bad
        with pytest.raises(SingularPoseError) as caught:
            check_type_one(design, diagonal)
        assert caught.value.condition_number == np.inf


def test_condition_numbers_are_the_svd_ratio_and_inf_where_singular_or_not_finite():
    """The one condition number of the package (singularity_measures, the workspace sweep): np.linalg.cond of each
    matrix, exactly, and inf for a singular matrix or one with a NaN or inf entry (never an exception)."""
    rng = np.random.default_rng(3)
    stack = rng.normal(size=(5, 6, 6))
    np.testing.assert_array_equal(condition_numbers(stack), np.linalg.cond(stack))
    special = np.stack([np.eye(6), np.zeros((6, 6)), np.eye(6), np.eye(6)])
    special[2, 0, 0], special[3, 1, 1] = np.nan, np.inf
    np.testing.assert_array_equal(condition_numbers(special), [1.0, np.inf, np.inf, np.inf])
