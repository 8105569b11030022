"""Geometry conventions, closed-form IK, Newton FK and their error reporting (paper §3.1, SPEC).

References used here, all independent of the code under test:

- SPEC's formulas typed out again (O_i, b_i, R_i, A_i) and the law of cosines for the home height;
- the sphere–circle picture of §3.1: leg i is reachable iff the distance from B_i to the circle
  of A_i (radius l1 about O_i, in the plane normal to the motor axis) can equal l2.  With ρ the
  in-plane and h the out-of-plane distance of B_i from O_i, that distance ranges over
  [d_min, d_max], d²_min/max = (ρ ∓ l1)² + h², and Γ_i = (d²_max − l2²)(l2² − d²_min) / (4 l1²);
- round trips IK ∘ FK and FK ∘ IK, and the 120° symmetry of Table I's offsets.

Rotations are built with SciPy so that these tests do not lean on ``rss6_pin.kinematics.rotations``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import rss6_pin
from rss6_pin import ConvergenceError, InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics.geometry import base_points, home_pose, motor_axes, platform_points, track_rotations
from rss6_pin.kinematics.position import (
    closure_residual,
    forward_kinematics,
    gamma,
    input_link_tips,
    inverse_kinematics,
)

#: FK stops when every closure | |B_i − A_i| − l2 | ≤ 1e-12 m.  The pose error is that
#: residual amplified by J_x⁻¹ (condition ≲ 10 in the sampled box), i.e. ≲ 1e-11; 1e-10
#: (the brief's figure) keeps a 10× margin.  Observed: < 1e-12.
ROUND_TRIP_TOL = 1e-10

#: IK(FK(θ)) = θ [rad]: the pose error above amplified by |J| (≲ 100 rad/m in the sampled boxes; 84 observed
#: among 4000 poses), i.e. ≲ 1e-10; 1e-9 keeps a 10× margin.
THETA_ROUND_TRIP_TOL = 1e-9

#: FK's default closure tolerance [m], plus rounding of |B − A| (~0.3 m × eps ≈ 1e-16).
CLOSURE_TOL = 1e-12 + 1e-15

#: Closed-form IK: θ from atan2 of O(0.1) quantities, so |B − A| − l2 ≈ a few eps × 0.3 m.
IK_CLOSURE_TOL = 1e-14

#: A pose a FK accepts must reproduce θ by IK to this [rad]: FK's own branch test uses 1e-6.
BRANCH_TOL = 1e-6

def hypothesis_settings(max_examples: int) -> settings:
    """Reproducible property tests: derandomized, no example database, no timing deadline."""
    return settings(derandomize=True, deadline=None, database=None, max_examples=max_examples)


# ----------------------------------------------------------------- independent references
def ref_base_points(design) -> np.ndarray:
    """O_i = r_b (cos λ_b, sin λ_b, 0) (SPEC)."""
    lb = np.array(design.lambda_b)
    return design.r_b * np.stack([np.cos(lb), np.sin(lb), 0 * lb], axis=1)


def ref_joint_points(design, p, r) -> np.ndarray:
    """B_i = p + R b_i, b_i = r_p (cos λ_p, sin λ_p, 0), for poses (N, 3), (N, 3, 3) → (N, 6, 3)."""
    lp = np.array(design.lambda_p)
    b = design.r_p * np.stack([np.cos(lp), np.sin(lp), 0 * lp], axis=1)
    return np.asarray(p)[:, None, :] + np.einsum("nij,kj->nki", np.asarray(r), b)


def ref_motor_axes(design) -> np.ndarray:
    """z⁽ⁱ⁾ = (sin λ_b, −cos λ_b, 0) (SPEC)."""
    lb = np.array(design.lambda_b)
    return np.stack([np.sin(lb), -np.cos(lb), 0 * lb], axis=1)


def sphere_circle_gamma(design, p, r) -> np.ndarray:
    """Γ_i from the sphere–circle distances (module docstring), shape (N, 6) [m²]."""
    d = ref_joint_points(design, p, r) - ref_base_points(design)
    h = np.einsum("nkj,kj->nk", d, ref_motor_axes(design))
    rho = np.linalg.norm(d - h[..., None] * ref_motor_axes(design), axis=-1)
    d2_min = (rho - design.l1) ** 2 + h**2
    d2_max = (rho + design.l1) ** 2 + h**2
    return (d2_max - design.l2**2) * (design.l2**2 - d2_min) / (4 * design.l1**2)


def offset_pose(design, dx=0.0, dy=0.0, dz=0.0, rotvec=(0.0, 0.0, 0.0)):
    """Home translated by (dx, dy, dz) [m] and rotated by exp(rotvec) (world frame)."""
    p_home, _ = home_pose(design)
    return p_home + np.array([dx, dy, dz]), Rotation.from_rotvec(rotvec).as_matrix()


def rotation_error(r_a, r_b) -> float:
    return float(np.abs(np.asarray(r_a) - np.asarray(r_b)).max())


# ----------------------------------------------------------------- geometry conventions
def test_base_and_platform_points_follow_spec(design):
    """O_i at radius r_b and angle λ_b,i in z = 0; b_i at radius r_p, angle λ_p,i (platform frame)."""
    np.testing.assert_allclose(base_points(design), ref_base_points(design), atol=1e-15)
    np.testing.assert_allclose(ref_joint_points(design, np.zeros((1, 3)), np.eye(3)[None])[0],
                               platform_points(design), atol=1e-15)


def test_track_frames_follow_spec(design):
    """R_i has columns x⁽ⁱ⁾ = radial, y⁽ⁱ⁾ = world z (the fixed misprint), z⁽ⁱ⁾ = motor axis; R_i ∈ SO(3)."""
    tracks = track_rotations(design)
    lb = np.array(design.lambda_b)
    radial = np.stack([np.cos(lb), np.sin(lb), 0 * lb], axis=1)
    np.testing.assert_allclose(tracks[:, :, 0], radial, atol=1e-15)
    np.testing.assert_allclose(tracks[:, :, 1], np.tile([0.0, 0.0, 1.0], (6, 1)), atol=0)
    np.testing.assert_allclose(tracks[:, :, 2], ref_motor_axes(design), atol=1e-15)
    np.testing.assert_allclose(np.swapaxes(tracks, 1, 2) @ tracks, np.tile(np.eye(3), (6, 1, 1)), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(tracks), np.ones(6), atol=1e-15)


def test_motor_axes_are_tangent_to_the_base_circle(design):
    """z⁽ⁱ⁾ = (sin λ_b, −cos λ_b, 0): unit, horizontal, perpendicular to O_i, and x⁽ⁱ⁾ × y⁽ⁱ⁾."""
    axes = motor_axes(design)
    np.testing.assert_allclose(axes, ref_motor_axes(design), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), np.ones(6), atol=1e-15)
    np.testing.assert_allclose(np.einsum("kj,kj->k", axes, base_points(design)), np.zeros(6), atol=1e-15)
    tracks = track_rotations(design)
    np.testing.assert_allclose(np.cross(tracks[:, :, 0], tracks[:, :, 1]), axes, atol=1e-15)


@pytest.mark.parametrize(
    ("theta", "direction"),
    [(0.0, "radial"), (np.pi / 2, "up"), (-np.pi / 2, "down"), (np.pi, "inward")],
)
def test_input_link_direction_at_quarter_turns(design, theta, direction):
    """θ = 0 points the input link radially outward, +90° straight up, −90° down, 180° inward (SPEC)."""
    lb = np.array(design.lambda_b)
    radial = np.stack([np.cos(lb), np.sin(lb), 0 * lb], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (6, 1))
    expected_dir = {"radial": radial, "up": up, "down": -up, "inward": -radial}[direction]
    tips = input_link_tips(design, np.full((1, 6), theta))[0]
    np.testing.assert_allclose(tips, ref_base_points(design) + design.l1 * expected_dir, atol=1e-15)


def test_input_link_turns_right_handed_about_motor_axis(design):
    """A_i − O_i = l1 · Rot(z⁽ⁱ⁾, θ_i) x⁽ⁱ⁾ for random θ: θ turns x⁽ⁱ⁾ toward y⁽ⁱ⁾ about z⁽ⁱ⁾."""
    theta = np.random.default_rng(20).uniform(-np.pi, np.pi, (5, 6))
    tips = input_link_tips(design, theta)
    lb = np.array(design.lambda_b)
    radial = np.stack([np.cos(lb), np.sin(lb), 0 * lb], axis=1)
    for n in range(5):
        turn = Rotation.from_rotvec(theta[n][:, None] * ref_motor_axes(design)).as_matrix()
        expected = ref_base_points(design) + design.l1 * np.einsum("kij,kj->ki", turn, radial)
        np.testing.assert_allclose(tips[n], expected, atol=1e-15)


# ----------------------------------------------------------------- home pose
def law_of_cosines_home_height(design) -> np.ndarray:
    """Height z of B_i above A_i at θ_i = 0, R = I, per leg, from |A_i − B_i| = l2 [m]."""
    lb, lp = np.array(design.lambda_b), np.array(design.lambda_p)
    a = design.r_b + design.l1  # A_i is on the base plane at radius r_b + l1 when θ_i = 0
    horizontal2 = a**2 + design.r_p**2 - 2 * a * design.r_p * np.cos(lb - lp)
    return np.sqrt(design.l2**2 - horizontal2)


def test_home_pose_height_from_geometry(design):
    """home_pose is (0, 0, z_home), R = I, with z_home solving |A_i − B_i| = l2 at θ = 0 for all legs.

    Tolerance 1e-15 m: one square root of the same quantity computed in another order.
    """
    heights = law_of_cosines_home_height(design)
    np.testing.assert_allclose(heights, heights[0], atol=1e-15)  # Table I: the six legs agree
    p, r = home_pose(design)
    np.testing.assert_allclose(p, [0.0, 0.0, heights[0]], atol=1e-15)
    np.testing.assert_array_equal(r, np.eye(3))
    assert design.z_home == pytest.approx(heights[0], abs=1e-15)
    # SPEC quotes "about 0.17657 m": a consistency check of SPEC, not the reference.
    assert heights[0] == pytest.approx(0.17657, abs=5e-6)


def test_every_theta_is_zero_at_home(design):
    """IK at home gives θ_i = 0 on the default branch δ = −1 (SPEC).

    Tolerance 1e-13 rad: atan2 of O(0.1 m²) terms whose exact value is 0 (observed ~1e-15).
    """
    np.testing.assert_allclose(inverse_kinematics(design, *home_pose(design)), np.zeros(6), atol=1e-13)


def test_home_is_the_forward_kinematics_of_zero(design):
    """FK(θ = 0) is home, to the round-trip tolerance."""
    p, r = forward_kinematics(design, np.zeros(6))
    p_home, r_home = home_pose(design)
    np.testing.assert_allclose(p, p_home, atol=ROUND_TRIP_TOL)
    assert rotation_error(r, r_home) <= ROUND_TRIP_TOL


# ----------------------------------------------------------------- reachability and workspace
def test_gamma_matches_sphere_circle_geometry(design):
    """Eq. (4)'s Γ_i equals the sphere–circle expression, for reachable and unreachable poses alike.

    Tolerance 1e-15 m² absolute: both are differences of O(0.1 m²) terms (eps × 0.1 ≈ 2e-17,
    a few of them).
    """
    rng = np.random.default_rng(21)
    p = home_pose(design)[0] + rng.uniform(-0.08, 0.08, (200, 3))
    r = Rotation.from_rotvec(rng.uniform(-0.3, 0.3, (200, 3))).as_matrix()
    g = gamma(design, p, r)
    assert (g < 0).any() and (g > 0).any()
    np.testing.assert_allclose(g, sphere_circle_gamma(design, p, r), atol=1e-15)
    assert gamma(design, p[0], r[0]).shape == (6,)


def reference_reachable(design, p) -> bool:
    return bool(sphere_circle_gamma(design, np.asarray(p)[None], np.eye(3)[None]).min() >= 0)


def workspace_limit(design, axis: int, sign: float) -> float:
    """Offset from home along a world axis at R = I where some leg leaves reach, by bisection
    on the sphere–circle reference (to the last bit)."""
    p_home, _ = home_pose(design)
    inside, outside = 0.0, sign * 0.3
    unit = np.eye(3)[axis]
    while True:
        middle = 0.5 * (inside + outside)
        if middle in (inside, outside):
            return inside
        if reference_reachable(design, p_home + middle * unit):
            inside = middle
        else:
            outside = middle


@pytest.mark.parametrize(("dx", "reachable"), [(-0.045, True), (0.040, True), (0.050, False)])
def test_x_workspace_is_asymmetric(design, dx, reachable):
    """At R = I, x = −45 mm is reachable but x = +50 mm is not (SPEC: "roughly −50…+40 mm").

    Both the code's Γ and the sphere–circle reference are asked.
    """
    p, r = offset_pose(design, dx=dx)
    assert bool(gamma(design, p, r).min() >= 0) is reachable
    assert reference_reachable(design, p) is reachable


def test_x_workspace_limits_agree_with_geometry(design):
    """The code's Γ changes sign where the sphere–circle reference does, along ±x (to 1e-9 m).

    Derived limits: x ≈ −60.0 mm and +45.2 mm; SPEC's "roughly −50…+40" lies inside, and
    the workspace reaches farther toward −x than +x.
    """
    x_min, x_max = workspace_limit(design, 0, -1.0), workspace_limit(design, 0, +1.0)
    for limit, outward in ((x_min, -1.0), (x_max, 1.0)):
        assert gamma(design, *offset_pose(design, dx=limit - outward * 1e-9)).min() >= 0
        assert gamma(design, *offset_pose(design, dx=limit + outward * 1e-9)).min() < 0
    assert x_min < -0.050 and 0.040 < x_max < 0.050
    assert -x_min > x_max + 0.005


@pytest.mark.parametrize("sign", [-1.0, 1.0], ids=["down", "up"])
def test_z_workspace_limits_agree_with_geometry(design, sign):
    """Along ±z at R = I the code's Γ changes sign where the reference does (to 1e-9 m).

    Derived limits: z ≈ −33.0 mm (all legs folded) and +155.9 mm (all legs stretched, θ ≈ 111°)
    about home.  Note: SPEC's "−40…+70 mm in z" is not this Γ-workspace (−40 mm is out of
    reach by Eq. (4)); the discrepancy is reported, not asserted.
    """
    limit = workspace_limit(design, 2, sign)
    assert gamma(design, *offset_pose(design, dz=limit - sign * 1e-9)).min() >= 0
    assert gamma(design, *offset_pose(design, dz=limit + sign * 1e-9)).min() < 0


# ----------------------------------------------------------------- IK
def test_ik_closes_every_leg(design, reachable_poses):
    """The closed-form θ puts A_i at distance l2 from B_i, for every leg of 500 poses (IK_CLOSURE_TOL)."""
    p, r = reachable_poses(design, np.random.default_rng(22), 500)
    theta = inverse_kinematics(design, p, r)
    tips = input_link_tips(design, theta)
    np.testing.assert_allclose(np.linalg.norm(ref_joint_points(design, p, r) - tips, axis=-1),
                               design.l2, atol=IK_CLOSURE_TOL, rtol=0)
    assert np.all(theta > -np.pi) and np.all(theta <= np.pi)


def test_ik_flipped_branch_also_closes_the_legs(design, reachable_poses):
    """δ = +1 is the other intersection of sphere and circle: it closes the legs too, at other θ."""
    p, r = reachable_poses(design, np.random.default_rng(23), 100)
    theta_home_branch = inverse_kinematics(design, p, r)
    theta_flipped = inverse_kinematics(design, p, r, branch=+1)
    np.testing.assert_allclose(closure_residual(design, theta_flipped, p, r), 0.0, atol=IK_CLOSURE_TOL)
    assert np.abs(theta_flipped - theta_home_branch).min() > 0.1


def test_vectorised_ik_equals_single_pose_ik(design, reachable_poses):
    """IK of a batch equals IK pose by pose (same arithmetic, so 1e-14 rad at most)."""
    p, r = reachable_poses(design, np.random.default_rng(24), 300)
    batch = inverse_kinematics(design, p, r)
    single = np.array([inverse_kinematics(design, p[n], r[n]) for n in range(len(p))])
    np.testing.assert_allclose(batch, single, atol=1e-14, rtol=0)


def test_ik_broadcasts_one_rotation_or_one_position(design, reachable_poses):
    """One rotation with N positions (or the reverse) is N poses (small box: every mix is reachable)."""
    p, r = reachable_poses(design, np.random.default_rng(25), 4, half_width_m=0.003, half_angle_rad=0.01)
    np.testing.assert_array_equal(inverse_kinematics(design, p, r[0]),
                                  inverse_kinematics(design, p, np.tile(r[0], (4, 1, 1))))
    np.testing.assert_array_equal(inverse_kinematics(design, p[0], r),
                                  inverse_kinematics(design, np.tile(p[0], (4, 1)), r))


def leg_permutation_for_120_degrees(design) -> np.ndarray:
    """σ with λ_σ(i) = λ_i + 120° for both offset sets (Table I's three-fold symmetry)."""
    def match(angles):
        a = np.rad2deg(np.array(angles))
        return np.array([int(np.argmin(np.abs((a - (x + 120.0) + 180.0) % 360.0 - 180.0))) for x in a])
    sigma = match(design.lambda_b)
    np.testing.assert_array_equal(sigma, match(design.lambda_p))
    return sigma


def test_ik_respects_three_fold_symmetry(design, reachable_poses):
    """Turning the pose by Q = Rz(120°) (p → Q p, R → Q R Qᵀ) permutes the legs: θ'_σ(i) = θ_i.

    Tolerance 1e-12 rad: both sides are closed forms of rotated data (rounding only).
    """
    sigma = leg_permutation_for_120_degrees(design)
    q = Rotation.from_rotvec([0.0, 0.0, 2 * np.pi / 3]).as_matrix()
    p, r = reachable_poses(design, np.random.default_rng(26), 50)
    theta = inverse_kinematics(design, p, r)
    theta_turned = inverse_kinematics(design, p @ q.T, q @ r @ q.T)
    np.testing.assert_allclose(theta_turned[:, sigma], theta, atol=1e-12)


# ----------------------------------------------------------------- round trips
pose_offsets = st.tuples(
    *[st.floats(-0.015, 0.015) for _ in range(3)],
    *[st.floats(-0.08, 0.08) for _ in range(3)],
)


@hypothesis_settings(1000)
@given(offsets=pose_offsets)
def test_fk_of_ik_returns_the_pose(design, offsets):
    """FK(IK(pose)) = pose for reachable poses near home (ROUND_TRIP_TOL on p [m] and R)."""
    p, r = offset_pose(design, *offsets[:3], rotvec=offsets[3:])
    assume(gamma(design, p, r).min() > 1e-3)
    p_back, r_back = forward_kinematics(design, inverse_kinematics(design, p, r))
    np.testing.assert_allclose(p_back, p, atol=ROUND_TRIP_TOL, rtol=0)
    assert rotation_error(r_back, r) <= ROUND_TRIP_TOL


@hypothesis_settings(500)
@given(theta=st.lists(st.floats(-0.3, 0.3), min_size=6, max_size=6))
def test_ik_of_fk_returns_theta(design, theta):
    """IK(FK(θ)) = θ for θ in a ±0.3 rad box (every θ there assembles; ROUND_TRIP_TOL in rad:
    |δθ| ≈ |J| |δpose| with |J| ≲ 20 rad/m at these poses)."""
    theta = np.array(theta)
    p, r = forward_kinematics(design, theta)
    np.testing.assert_allclose(inverse_kinematics(design, p, r), theta, atol=ROUND_TRIP_TOL, rtol=0)


def test_round_trips_vectorised_batch(design, reachable_poses):
    """One batch of 4000 poses: FK(IK(pose)) = pose (ROUND_TRIP_TOL) and IK(FK(θ)) = θ (THETA_ROUND_TRIP_TOL)."""
    p, r = reachable_poses(design, np.random.default_rng(27), 4000)
    theta = inverse_kinematics(design, p, r)
    p_back, r_back = forward_kinematics(design, theta)
    assert p_back.shape == (4000, 3) and r_back.shape == (4000, 3, 3)
    np.testing.assert_allclose(p_back, p, atol=ROUND_TRIP_TOL, rtol=0)
    assert rotation_error(r_back, r) <= ROUND_TRIP_TOL
    np.testing.assert_allclose(inverse_kinematics(design, p_back, r_back), theta, atol=THETA_ROUND_TRIP_TOL, rtol=0)


def test_vectorised_fk_equals_single_pose_fk(design, reachable_poses):
    """FK of a batch equals FK pose by pose.  Not bit-equal: the batch iterates until the slowest
    pose converges, so others take extra Newton steps; both are within 1e-12 m of closure, so
    they agree to ~1e-11 (tolerance 1e-11)."""
    p, r = reachable_poses(design, np.random.default_rng(28), 50)
    theta = inverse_kinematics(design, p, r)
    p_batch, r_batch = forward_kinematics(design, theta)
    for n in range(len(p)):
        p_single, r_single = forward_kinematics(design, theta[n])
        np.testing.assert_allclose(p_batch[n], p_single, atol=1e-11, rtol=0)
        assert rotation_error(r_batch[n], r_single) <= 1e-11


@hypothesis_settings(300)
@given(theta=st.lists(st.floats(-np.pi, np.pi), min_size=6, max_size=6))
def test_fk_never_returns_a_wrong_pose(design, theta):
    """For any θ, FK either raises ConvergenceError or returns a pose that closes every leg
    (CLOSURE_TOL) and gives back θ by IK on the requested branch (BRANCH_TOL)."""
    theta = np.array(theta)
    try:
        p, r = forward_kinematics(design, theta)
    except ConvergenceError:
        return
    assert np.abs(closure_residual(design, theta, p, r)).max() <= CLOSURE_TOL
    back = inverse_kinematics(design, p, r)
    assert np.abs(np.angle(np.exp(1j * (back - theta)))).max() <= BRANCH_TOL


# ----------------------------------------------------------------- bad input: IK
def test_unreachable_pose_names_each_failing_leg_and_gamma(design):
    """A pose out of reach of legs 2 and 3 names both legs and their Γ < 0 (Eq. 4)."""
    p, r = offset_pose(design, dx=-0.03, dy=0.06)
    g_ref = sphere_circle_gamma(design, p[None], r[None])[0]
    failing = tuple(int(k) + 1 for k in np.flatnonzero(g_ref < 0))
    assert failing == (2, 3)  # the geometry of this pose, from the reference
    with pytest.raises(UnreachablePoseError) as info:
        inverse_kinematics(design, p, r)
    error = info.value
    assert error.legs == failing
    np.testing.assert_allclose(error.gammas, g_ref[np.array(failing) - 1], atol=1e-15)
    assert error.pose_index is None
    message = str(error)
    assert "leg 2" in message and "leg 3" in message and "Γ" in message
    assert "leg 1" not in message
    assert f"Γ = {error.gammas[0] * 1e6:.4g} mm²" in message  # the reference Γ, in mm² as the reports print it
    assert isinstance(error, ValueError)


def test_unreachable_pose_in_batch_names_pose_index(design):
    """In a batch, the first unreachable pose is named by its index (and its failing legs)."""
    good, r = offset_pose(design)
    bad, _ = offset_pose(design, dx=-0.06, dy=0.03)  # leg 2 only
    with pytest.raises(UnreachablePoseError) as info:
        inverse_kinematics(design, np.stack([good, good, bad, bad]), r)
    assert info.value.pose_index == 2
    assert info.value.legs == (2,)
    assert str(info.value).startswith("pose 2:")
    assert "leg 2" in str(info.value)


def test_gamma_does_not_raise_for_unreachable_pose(design):
    """gamma() is the measure, not the check: it returns negative Γ without raising."""
    p, r = offset_pose(design, dx=-0.06, dy=0.03)
    assert gamma(design, p, r)[1] < 0


def test_nan_position_refused(design):
    """A NaN in the position is an InvalidInputError naming 'position' and showing the value."""
    with pytest.raises(InvalidInputError, match="finite") as info:
        inverse_kinematics(design, [np.nan, 0.0, 0.17], np.eye(3))
    assert info.value.field == "position"
    assert "position" in str(info.value) and "nan" in str(info.value)


@pytest.mark.parametrize("shape", [(2,), (4,), (5, 2), (2, 3, 3)])
def test_wrong_position_shape_refused(design, shape):
    """Positions not of shape (3,) or (N, 3) are refused, the message giving the shape."""
    with pytest.raises(InvalidInputError, match="shape") as info:
        inverse_kinematics(design, np.zeros(shape), np.eye(3))
    assert info.value.field == "position"
    assert str(shape) in str(info.value)


def test_wrong_rotation_shape_refused(design):
    """A (4, 4) homogeneous matrix is not a rotation argument."""
    with pytest.raises(InvalidInputError, match="shape") as info:
        inverse_kinematics(design, home_pose(design)[0], np.eye(4))
    assert info.value.field == "rotation"
    assert "(4, 4)" in str(info.value)


def test_batch_length_mismatch_refused(design):
    """3 positions with 4 rotations: the message gives both counts."""
    p_home, _ = home_pose(design)
    with pytest.raises(InvalidInputError, match="3 poses but rotation holds 4"):
        inverse_kinematics(design, np.tile(p_home, (3, 1)), np.tile(np.eye(3), (4, 1, 1)))


def test_non_orthonormal_rotation_refused(design):
    """A scaled identity is refused by IK, naming the rotation and the limit."""
    with pytest.raises(InvalidInputError, match="not a rotation") as info:
        inverse_kinematics(design, home_pose(design)[0], 1.01 * np.eye(3))
    assert info.value.field == "rotation"
    assert "limit" in str(info.value)


def test_invalid_branch_refused(design):
    """The branch index δ is ±1 only."""
    with pytest.raises(InvalidInputError, match="branch") as info:
        inverse_kinematics(design, *home_pose(design), branch=0)
    assert info.value.field == "branch"


# ----------------------------------------------------------------- bad input: FK
@pytest.mark.parametrize("shape", [(5,), (7,), (2, 3)])
def test_wrong_theta_shape_refused(design, shape):
    """Motor angles not of shape (6,) or (N, 6) are refused, the message giving the shape."""
    with pytest.raises(InvalidInputError, match="shape") as info:
        forward_kinematics(design, np.zeros(shape))
    assert info.value.field == "theta_rad"
    assert str(shape) in str(info.value)


def test_nan_theta_refused(design):
    """A NaN motor angle is refused, naming the field."""
    theta = np.zeros(6)
    theta[4] = np.nan
    with pytest.raises(InvalidInputError, match="finite") as info:
        forward_kinematics(design, theta)
    assert info.value.field == "theta_rad"


def test_fk_that_cannot_close_raises(design):
    """θ = (90°, 0, …, 0) leaves the Newton iteration with a closure residual of mm: it raises
    ConvergenceError (with iterations, residual and tolerance), never returns a pose."""
    theta = np.array([np.pi / 2, 0, 0, 0, 0, 0])
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        forward_kinematics(design, theta)
    error = info.value
    assert error.residual > error.tolerance == 1e-12
    assert error.iterations > 0
    assert "closure" in str(error)
    assert isinstance(error, RuntimeError)


def test_fk_out_of_iterations_raises(design):
    """θ = 0.5 rad for all legs is 50.6 mm above home: one trust-region step (≤ 5 cm) cannot
    reach it, so max_iterations = 1 must raise, not return the intermediate pose."""
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        forward_kinematics(design, np.full(6, 0.5), max_iterations=1)
    assert info.value.iterations == 1


def test_fk_far_out_theta_raises(design):
    """θ = 3 rad for all legs (input links nearly folded inward) has no pose on the home
    branch: ConvergenceError."""
    with pytest.raises(ConvergenceError):
        forward_kinematics(design, np.full(6, 3.0))


def test_fk_refuses_other_assembly_branch(design):
    """θ of the flipped elbow (δ = +1) at home is refused by FK on the default branch, and accepted
    (as home) when that branch is asked for."""
    p_home, r_home = home_pose(design)
    theta_flipped = inverse_kinematics(design, p_home, r_home, branch=+1)
    with pytest.raises(ConvergenceError, match="assembly mode"):
        forward_kinematics(design, theta_flipped)
    p, r = forward_kinematics(design, theta_flipped, branch=+1)
    np.testing.assert_allclose(p, p_home, atol=ROUND_TRIP_TOL)
    assert rotation_error(r, r_home) <= ROUND_TRIP_TOL


def test_fk_batch_failure_names_pose_index(design):
    """In a batch, the ConvergenceError names the first pose that failed."""
    theta = np.zeros((3, 6))
    theta[1, 0] = np.pi / 2
    with pytest.raises(ConvergenceError, match="pose 1"):
        forward_kinematics(design, theta)


def test_package_exports_match_modules():
    """The top-level names are the kinematics functions themselves (guard of the public API)."""
    assert rss6_pin.inverse_kinematics is inverse_kinematics
    assert rss6_pin.forward_kinematics is forward_kinematics
    assert rss6_pin.gamma is gamma
    assert rss6_pin.home_pose is home_pose


# ------------------------------------------- the compiled fast paths against the NumPy reference
#: A compiled call against the NumPy reference doing the same arithmetic in another order: rounding of O(1)
#: quantities (θ in rad, p in m, R), far below any tolerance of the algorithms.
ROUNDING = 1e-12


def _other_kinds(array: np.ndarray) -> list:
    """The same values as a list, read-only, as a non-contiguous view, as a Fortran-ordered copy: inputs the
    compiled fast paths do not take, which go through the checked path."""
    frozen = array.copy()
    frozen.setflags(write=False)
    strided = np.repeat(array[..., None], 2, axis=-1)[..., 0]
    return [array.tolist(), frozen, strided, np.asfortranarray(array)]


def theta_of(design, position, rotation):
    """θ of the NumPy reference IK."""
    return inverse_kinematics(design, position, rotation, engine="numpy")


def test_one_pose_ik_and_fk_agree_with_the_numpy_reference(design, reachable_poses):
    """One pose at a time (the compiled fast path): IK on both branches, FK from home and warm-started, to
    ROUNDING of engine="numpy"."""
    p, r = reachable_poses(design, np.random.default_rng(41), 40, half_width_m=0.02, half_angle_rad=0.1)
    for n in range(len(p)):
        for branch in (-1, 1):
            theta = inverse_kinematics(design, p[n], r[n], branch)
            assert np.abs(theta - inverse_kinematics(design, p[n], r[n], branch, engine="numpy")).max() <= ROUNDING
        for guess in (None, (p[n - 1], r[n - 1])):
            ours = forward_kinematics(design, theta_of(design, p[n], r[n]), guess)
            reference = forward_kinematics(design, theta_of(design, p[n], r[n]), guess, engine="numpy")
            for value, expected in zip(ours, reference, strict=True):
                assert value.shape == expected.shape and np.abs(value - expected).max() <= ROUNDING


def test_batched_fk_agrees_with_the_numpy_reference(design, reachable_poses):
    """A batch on the compiled engine is FK pose by pose: exactly the single-pose call, to ROUNDING the NumPy
    reference pose by pose, and to 1e-11 its vectorised batch (which iterates until the slowest pose has
    converged, so the others take extra steps; all are within 1e-12 m of closure)."""
    p, r = reachable_poses(design, np.random.default_rng(42), 30, half_width_m=0.02, half_angle_rad=0.1)
    theta = theta_of(design, p, r)
    for guess in (None, (p[0], r[0]), (p[::-1].copy(), r[::-1].copy())):
        p_fk, r_fk = forward_kinematics(design, theta, guess)
        p_np, r_np = forward_kinematics(design, theta, guess, engine="numpy")
        assert np.abs(p_fk - p_np).max() <= 1e-11 and np.abs(r_fk - r_np).max() <= 1e-11
        for n in range(len(p)):
            one = None if guess is None else (guess[0] if guess[0].ndim == 1 else guess[0][n],
                                              guess[1] if guess[1].ndim == 2 else guess[1][n])
            p_one, r_one = forward_kinematics(design, theta[n], one)
            assert np.array_equal(p_fk[n], p_one) and np.array_equal(r_fk[n], r_one)
            p_ref, r_ref = forward_kinematics(design, theta[n], one, engine="numpy")
            assert np.abs(p_fk[n] - p_ref).max() <= ROUNDING and np.abs(r_fk[n] - r_ref).max() <= ROUNDING


@pytest.mark.parametrize("case", ["not converged", "other branch", "out of iterations"])
def test_batched_fk_raises_the_numpy_reference_errors(design, case):
    """A batch whose pose 1 fails: the same error, with the same message naming pose 1, on both engines."""
    theta = np.zeros((3, 6))
    kwargs = {}
    if case == "not converged":
        theta[1, 0] = np.pi / 2
    elif case == "other branch":
        theta[1] = inverse_kinematics(design, *home_pose(design), branch=+1)
    else:
        theta[1] = 0.5
        kwargs = {"max_iterations": 2}
    errors = []
    for engine in ("numba", "numpy"):
        with pytest.raises(ConvergenceError, match="pose 1") as info:
            forward_kinematics(design, theta, engine=engine, **kwargs)
        errors.append(info.value)
    assert type(errors[0]) is type(errors[1]) and str(errors[0]) == str(errors[1])


@pytest.mark.parametrize("case", ["unreachable", "not converged", "other branch", "bad guess"])
def test_one_pose_errors_are_the_numpy_reference_errors(design, case):
    """One pose that the fast path does not accept: the checked path raises the reference's error."""
    p_home, r_home = home_pose(design)
    calls = {
        "unreachable": lambda engine: inverse_kinematics(design, p_home + np.array([-0.06, 0.03, 0.0]), r_home,
                                                         engine=engine),
        "not converged": lambda engine: forward_kinematics(design, np.array([np.pi / 2, 0, 0, 0, 0, 0]),
                                                           engine=engine),
        "other branch": lambda engine: forward_kinematics(design, inverse_kinematics(design, p_home, r_home, 1),
                                                          engine=engine),
        "bad guess": lambda engine: forward_kinematics(design, np.zeros(6), (p_home, 1.01 * r_home),
                                                       engine=engine),
    }
    errors = []
    for engine in ("numba", "numpy"):
        with pytest.raises((ConvergenceError, UnreachablePoseError, InvalidInputError)) as info:
            calls[case](engine)
        errors.append(info.value)
    assert type(errors[0]) is type(errors[1]) and str(errors[0]) == str(errors[1])


def test_inputs_of_other_kinds_give_the_same_result(design, reachable_poses):
    """Lists, read-only, strided and Fortran-ordered arrays take the checked path: the same values exactly."""
    p, r = reachable_poses(design, np.random.default_rng(43), 1)
    p, r = p[0], r[0]
    theta = inverse_kinematics(design, p, r)
    p_fk, r_fk = forward_kinematics(design, theta)
    for position, rotation in zip(_other_kinds(p), _other_kinds(r), strict=True):
        assert np.array_equal(inverse_kinematics(design, position, rotation), theta)
    for angles in _other_kinds(theta):
        p_other, r_other = forward_kinematics(design, angles)
        assert np.array_equal(p_other, p_fk) and np.array_equal(r_other, r_fk)
    for position, rotation in zip(_other_kinds(p_fk), _other_kinds(r_fk), strict=True):
        p_other, _ = forward_kinematics(design, theta, guess=(position, rotation), tol_m=1e-12, max_iterations=30)
        assert np.abs(p_other - p_fk).max() <= ROUNDING
    assert np.array_equal(forward_kinematics(design, theta, tol_m=1e-12, max_iterations=np.int64(30))[0], p_fk)


def test_guess_of_another_count_refused(design):
    """Two guesses for three sets of angles: an InvalidInputError naming the guess (not NumPy's broadcast error)."""
    p_home, r_home = home_pose(design)
    with pytest.raises(InvalidInputError, match="one pose or one per θ") as info:
        forward_kinematics(design, np.zeros((3, 6)), guess=(np.tile(p_home, (2, 1)), np.tile(r_home, (2, 1, 1))))
    assert info.value.field == "guess"


@pytest.mark.parametrize(("field", "spoil"), [
    ("position", lambda p, r: p.__setitem__((5, 1), np.nan)),
    ("position", lambda p, r: p.__setitem__((5, 2), 2e6)),
    ("rotation[7]", lambda p, r: r.__setitem__((7, 0, 1), r[7, 0, 1] + 1e-6)),
    ("rotation[7]", lambda p, r: r.__setitem__(7, -r[7])),
])
def test_batched_checks_refuse_what_the_numpy_checks_refuse(design, reachable_poses, field, spoil):
    """A batch decided by the compiled checks: a good one is taken as it is (no copy); one bad entry (a NaN, a
    coordinate beyond MAX_COORDINATE_M, a rotation off by 1e-6, a mirror) is refused by the NumPy checks, which
    name the field (and the pose, for a rotation)."""
    from rss6_pin.kinematics.position import as_poses

    p, r = reachable_poses(design, np.random.default_rng(45), 10)
    p_checked, r_checked, single = as_poses(p, r)
    assert p_checked is p and r_checked is r and not single
    spoil(p, r)
    with pytest.raises(InvalidInputError) as info:
        as_poses(p, r)
    assert info.value.field == field
