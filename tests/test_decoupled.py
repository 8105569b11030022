"""The decoupled model (Eqs. 14-20, 25-26) of rss6_pin.dynamics.decoupled.

References (STYLE.md): hand computations at the home pose from the geometry of
SPEC (closed forms), Eq. (18) against finite differences of the platform twist
along a motor trajectory, and invariants (symmetry, positive definiteness,
batch = per state, pose= = FK).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rss6_pin import (
    ConvergenceError,
    Design,
    InvalidInputError,
    SingularPoseError,
    forward_kinematics,
    inverse_kinematics,
)
from rss6_pin.dynamics.decoupled import DecoupledModel, DecoupledTerms
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.position import gamma, home_pose
from rss6_pin.kinematics.rotations import rpy

DESIGN = Design.paper()
VARIANTS = ("paper", "consistent")


# ------------------------------------------------------------------------- helpers
def _home_vertical_jacobian(design: Design) -> np.ndarray:
    """J's v_z column at home, by hand from SPEC's geometry, shape (6,) [rad/m].

    At θ = 0 the input link points along x⁽ⁱ⁾ = (cos λ_b, sin λ_b, 0), so A_i = O_i + l1 x⁽ⁱ⁾,
    and B_i = (0, 0, z_home) + b_i.  A vertical platform velocity v_z gives Eq. (9):
    θ̇_i = v_z (r_AB · ẑ) / (z⁽ⁱ⁾ · (r_OA × r_AB)).
    """
    lb, lp = np.asarray(design.lambda_b), np.asarray(design.lambda_p)
    radial = np.stack([np.cos(lb), np.sin(lb), np.zeros(6)], axis=1)
    axis = np.stack([np.sin(lb), -np.cos(lb), np.zeros(6)], axis=1)
    o = design.r_b * radial
    a = o + design.l1 * radial
    b = np.array([0.0, 0.0, design.z_home]) + design.r_p * np.stack(
        [np.cos(lp), np.sin(lp), np.zeros(6)], axis=1
    )
    r_oa, r_ab = a - o, b - a
    return r_ab[:, 2] / np.sum(axis * np.cross(r_oa, r_ab), axis=1)


def _hand_link_gravity(design: Design, variant: str) -> float:
    """Link part of G at θ = 0 (cos θ = 1) [N·m]: Eq. (17) as printed, or half the coupler at A_i."""
    d = design
    if variant == "paper":
        return 0.5 * d.l1 * d.m_l1 * d.gravity_mps2 + 0.25 * d.l1 * d.m_l2 * d.gravity_mps2
    return 0.5 * d.l1 * d.m_l1 * d.gravity_mps2 + 0.5 * d.l1 * d.m_l2 * d.gravity_mps2


def _hand_diagonal_inertia(design: Design, variant: str) -> float:
    """The scalar on M̂'s diagonal [kg·m²]: Eq. (15)'s I_J (+ Eq. 25's J_m for "paper")."""
    d = design
    if variant == "paper":
        return d.m_l1 * d.l1**2 / 3 + d.m_l2 * d.l2**2 / 2 + d.rotor_inertia + d.rotor_inertia
    return d.m_l1 * d.l1**2 / 3 + d.m_l2 * d.l1**2 / 2 + d.rotor_inertia


def _hand_platform_inertia(design: Design, variant: str) -> np.ndarray:
    """Diagonal of K [kg, kg·m (paper), kg·m²]; "consistent" uses the 3-fold symmetry of the b_i.

    For three pairs of points 120° apart in a plane, the in-plane inertia is isotropic:
    Σ ½ m_l2 b_x² = Σ ½ m_l2 b_y² = ½ · 3 m_l2 r_p².
    """
    d = design
    m = 3 * d.m_l2 + d.m_p
    if variant == "paper":
        return np.array([m, m, m, m * d.r_p / 4, m * d.r_p / 2, m * d.r_p / 2])
    tilt = d.m_p * (3 * d.r_p**2 + d.platform_thickness**2) / 12 + 1.5 * d.m_l2 * d.r_p**2
    spin = d.m_p * d.r_p**2 / 2 + 3 * d.m_l2 * d.r_p**2
    return np.array([m, m, m, tilt, tilt, spin])


def _random_states(rng: np.random.Generator, count: int):
    """Reachable states (θ, θ̇, θ̈) near home, with their poses."""
    p_home, _ = home_pose(DESIGN)
    offsets = rng.uniform([-0.015, -0.015, -0.015], [0.015, 0.015, 0.025], size=(8 * count, 3))
    angles = rng.uniform(-0.08, 0.08, size=(8 * count, 3))
    rotations = rpy(angles[:, 0], angles[:, 1], angles[:, 2])
    keep = np.flatnonzero(gamma(DESIGN, p_home + offsets, rotations).min(axis=1) > 2e-3)[:count]
    assert len(keep) == count
    positions, rotations = p_home + offsets[keep], rotations[keep]
    theta = inverse_kinematics(DESIGN, positions, rotations)
    return (theta, rng.uniform(-0.5, 0.5, (count, 6)), rng.uniform(-2.0, 2.0, (count, 6)),
            positions, rotations)


# ------------------------------------------------------------------ home, by hand
def test_home_vertical_jacobian_column_is_uniform():
    """By the symmetry of the home pose every leg has the same J_z,i (= 1/l1: r_OA = l1 x⁽ⁱ⁾)."""
    column = _home_vertical_jacobian(DESIGN)
    np.testing.assert_allclose(column, 1.0 / DESIGN.l1, rtol=1e-12)
    np.testing.assert_allclose(jacobian(DESIGN, *home_pose(DESIGN))[:, 2], column, rtol=1e-12)


@pytest.mark.parametrize("variant", VARIANTS)
def test_holding_torque_at_home_matches_hand_computation(variant):
    """G_i = k_g + (J^{-T} K g e_z)_i; each leg carries 1/6 of m g, so the second term is m g / (6 J_z,i).

    (Virtual work: Σ τ_i θ̇_i = m g v_z with θ̇_i = J_z,i v_z and equal shares by symmetry.)
    Tolerance 1e-12 relative: both sides are closed forms, FK converges to 1e-12 m at home.
    """
    model = DecoupledModel(DESIGN, variant)
    m = 3 * DESIGN.m_l2 + DESIGN.m_p
    expected = _hand_link_gravity(DESIGN, variant) + m * DESIGN.gravity_mps2 / (6 * _home_vertical_jacobian(DESIGN))
    zero = np.zeros(6)
    np.testing.assert_allclose(model.gravity_torque(zero), expected, rtol=1e-12)
    np.testing.assert_allclose(model.bias(zero, zero), expected, rtol=1e-12)
    np.testing.assert_allclose(model.torque(zero, zero, zero), expected, rtol=1e-12)


def test_paper_holding_torque_is_about_0_190_nm():
    """The lead's estimate: ½ l1 g (m_l1 + ½ m_l2) + m g l1 / 6 = 0.0911 + 0.0989 = 0.1900 N·m."""
    np.testing.assert_allclose(DecoupledModel(DESIGN, "paper").gravity_torque(np.zeros(6)), 0.19004, atol=1e-5)
    np.testing.assert_allclose(DecoupledModel(DESIGN, "consistent").gravity_torque(np.zeros(6)), 0.20714, atol=1e-5)


@pytest.mark.parametrize("variant", VARIANTS)
def test_mass_matrix_at_home_is_symmetric_positive_definite(variant):
    mass = DecoupledModel(DESIGN, variant).mass_matrix(np.zeros(6))
    assert mass.shape == (6, 6)
    np.testing.assert_array_equal(mass, mass.T)
    assert np.linalg.eigvalsh(mass).min() > 0


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("direction", range(6))
def test_mass_matrix_quadratic_form_at_home(variant, direction):
    """uᵀ M̂ u with u = J e_k: J⁻¹ u = e_k, so it is I_diag |J e_k|² + K_kk (K diagonal at home).

    This checks I_J (Eq. 15, and Eq. 25's second J_m for "paper") and every diagonal entry of K.
    """
    model = DecoupledModel(DESIGN, variant)
    u = jacobian(DESIGN, *home_pose(DESIGN))[:, direction]
    expected = (_hand_diagonal_inertia(DESIGN, variant) * (u @ u)
                + _hand_platform_inertia(DESIGN, variant)[direction])
    assert u @ model.mass_matrix(np.zeros(6)) @ u == pytest.approx(expected, rel=1e-11)


def test_rotor_inertia_is_counted_twice_by_paper_and_once_by_consistent():
    paper, consistent = DecoupledModel(DESIGN, "paper"), DecoupledModel(DESIGN, "consistent")
    assert paper.joint_inertia_kg_m2 - paper.input_inertia_kg_m2 == pytest.approx(DESIGN.rotor_inertia, rel=1e-12)
    assert consistent.joint_inertia_kg_m2 == consistent.input_inertia_kg_m2


def test_consistent_platform_inertia_is_the_spatial_inertia_rotated_to_the_world():
    model = DecoupledModel(DESIGN, "consistent")
    body = model.platform_inertia_platform_frame()
    np.testing.assert_allclose(body, body.T, atol=1e-18)
    np.testing.assert_allclose(np.diag(body), _hand_platform_inertia(DESIGN, "consistent"), rtol=1e-12)
    np.testing.assert_allclose(body[:3, 3:], 0.0, atol=1e-17)  # Table I: Σ b_i = 0, no first moment
    rotation = rpy(0.3, -0.2, 0.5)
    world = model.platform_inertia(rotation)
    np.testing.assert_allclose(world[3:, 3:], rotation @ body[3:, 3:] @ rotation.T, rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(np.linalg.eigvalsh(world), np.linalg.eigvalsh(body), rtol=1e-12)
    np.testing.assert_array_equal(DecoupledModel(DESIGN, "paper").platform_inertia(rotation),
                                  DecoupledModel(DESIGN, "paper").platform_inertia_platform_frame())


@pytest.mark.parametrize("variant", VARIANTS)
def test_gravity_balances_the_platform_weight_at_a_tilted_pose(variant):
    """Jᵀ (G − k_g cos θ) = K g e_z at any pose: the platform's weight, here [0 0 m g 0 0 0] (Σ b_i = 0)."""
    theta, _, _, positions, rotations = _random_states(np.random.default_rng(7), 1)
    model = DecoupledModel(DESIGN, variant)
    platform_part = model.gravity_torque(theta[0]) - model.link_gravity_nm * np.cos(theta[0])
    wrench = jacobian(DESIGN, positions[0], rotations[0]).T @ platform_part
    m = 3 * DESIGN.m_l2 + DESIGN.m_p
    np.testing.assert_allclose(wrench, [0, 0, m * DESIGN.gravity_mps2, 0, 0, 0], atol=1e-9)


# ---------------------------------------------------------------- Eq. (18) in motion
@pytest.mark.parametrize("variant", VARIANTS)
def test_coriolis_term_matches_platform_acceleration_by_finite_differences(variant):
    """τ̂ − G − (c_d + K_v) θ̇ − I_diag θ̈ = J^{-T} K ξ̇ with ξ̇ the true platform acceleration.

    Motor trajectory θ(t) = θ0 + t θ̇ + ½ t² θ̈; ξ(t) = J(t)⁻¹ θ̇(t) at FK poses; ξ̇ by central
    differences with h = 1e-4 s: truncation h² |ξ⃛|/6 ~ 1e-8, FK noise 1e-12 m / h ~ 1e-8;
    tolerance 1e-6 relative to |J^{-T} K ξ̇| plus 1e-9 N·m.
    """
    design = dataclasses.replace(DESIGN, link_damping=0.05)
    model = DecoupledModel(design, variant)
    theta, theta_dot, theta_ddot, _, _ = _random_states(np.random.default_rng(8), 3)
    h = 1e-4
    for q, qd, qdd in zip(theta, theta_dot, theta_ddot, strict=True):
        twists = []
        for t in (-h, h):
            pose = forward_kinematics(design, q + t * qd + 0.5 * t**2 * qdd)
            twists.append(np.linalg.solve(jacobian(design, *pose), qd + t * qdd))
        xi_dot = (twists[1] - twists[0]) / (2 * h)
        terms = model.evaluate(q, qd)
        platform = terms.jacobian_inverse.T @ terms.platform_inertia @ xi_dot
        rest = (model.torque(q, qd, qdd) - terms.gravity_torque - (design.link_damping + design.viscous_friction) * qd
                - model.joint_inertia_kg_m2 * qdd)
        np.testing.assert_allclose(rest, platform, rtol=0, atol=1e-6 * np.abs(platform).max() + 1e-9)


# ------------------------------------------------------------------ vectorisation
@pytest.mark.parametrize("variant", VARIANTS)
def test_batch_equals_per_state(variant):
    model = DecoupledModel(DESIGN, variant)
    theta, theta_dot, theta_ddot, _, _ = _random_states(np.random.default_rng(9), 5)
    torque = model.torque(theta, theta_dot, theta_ddot)
    mass, bias, grav = model.mass_matrix(theta), model.bias(theta, theta_dot), model.gravity_torque(theta)
    assert torque.shape == bias.shape == grav.shape == (5, 6) and mass.shape == (5, 6, 6)
    for k in range(5):
        np.testing.assert_allclose(torque[k], model.torque(theta[k], theta_dot[k], theta_ddot[k]), atol=1e-12)
        np.testing.assert_allclose(mass[k], model.mass_matrix(theta[k]), atol=1e-14)
        np.testing.assert_allclose(bias[k], model.bias(theta[k], theta_dot[k]), atol=1e-12)
        np.testing.assert_allclose(grav[k], model.gravity_torque(theta[k]), atol=1e-12)


@pytest.mark.parametrize("variant", VARIANTS)
def test_passing_the_pose_equals_running_forward_kinematics(variant):
    """FK converges to 1e-12 m, and the FK pose is what ``pose=`` gets: the results agree to round-off."""
    model = DecoupledModel(DESIGN, variant)
    theta, theta_dot, theta_ddot, positions, rotations = _random_states(np.random.default_rng(10), 4)
    by_fk = model.evaluate(theta, theta_dot)
    given = model.evaluate(theta, theta_dot, pose=(positions, rotations))
    for field in DecoupledTerms._fields:
        if field != "closure_residual_m":
            np.testing.assert_allclose(getattr(given, field), getattr(by_fk, field),
                                       rtol=1e-9, atol=1e-10, err_msg=field)
    assert np.all(by_fk.closure_residual_m <= 1e-12) and np.all(given.closure_residual_m <= 1e-12)
    np.testing.assert_allclose(model.torque(theta[0], theta_dot[0], theta_ddot[0],
                                            pose=(positions[0], rotations[0])),
                               model.torque(theta[0], theta_dot[0], theta_ddot[0]), rtol=1e-9, atol=1e-10)


def test_payload_is_ignored():
    heavy = dataclasses.replace(DESIGN, payload_mass=0.2, payload_offset=(0.0, 0.0, 0.03))
    theta, theta_dot, theta_ddot, _, _ = _random_states(np.random.default_rng(11), 2)
    for variant in VARIANTS:
        np.testing.assert_array_equal(DecoupledModel(heavy, variant).torque(theta, theta_dot, theta_ddot),
                                      DecoupledModel(DESIGN, variant).torque(theta, theta_dot, theta_ddot))


def test_friction_enters_the_bias_linearly():
    """At home with θ̇ ≠ 0, N̂ − N̂(c_d = K_v = 0) = (c_d + K_v) θ̇ exactly."""
    rates = np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.2])
    plain = dataclasses.replace(DESIGN, link_damping=0.0, viscous_friction=0.0)
    damped = dataclasses.replace(DESIGN, link_damping=0.05, viscous_friction=0.178)
    for variant in VARIANTS:
        diff = DecoupledModel(damped, variant).bias(np.zeros(6), rates) - DecoupledModel(
            plain, variant).bias(np.zeros(6), rates)
        np.testing.assert_allclose(diff, 0.228 * rates, rtol=1e-12)


# --------------------------------------------------------------------- bad input
def test_invalid_variant_and_design_are_refused():
    with pytest.raises(InvalidInputError) as info:
        DecoupledModel(DESIGN, "exact")
    assert info.value.field == "variant"
    with pytest.raises(InvalidInputError) as info:
        DecoupledModel({"l1": 0.082})
    assert info.value.field == "design"
    with pytest.raises(dataclasses.FrozenInstanceError):
        DecoupledModel(DESIGN).variant = "consistent"


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda m: m.gravity_torque(np.zeros(5)), "theta_rad"),
        (lambda m: m.mass_matrix(np.zeros((2, 7))), "theta_rad"),
        (lambda m: m.bias(np.zeros(6), np.zeros((1, 6))), "theta_dot_rad_s"),
        (lambda m: m.bias(np.zeros((2, 6)), np.zeros((3, 6))), "theta_dot_rad_s"),
        (lambda m: m.bias(np.zeros(6), np.full(6, np.nan)), "theta_dot_rad_s"),
        (lambda m: m.torque(np.zeros(6), np.zeros(6), np.zeros(3)), "theta_ddot_rad_s2"),
        (lambda m: m.gravity_torque(np.zeros(6), pose=np.zeros(3)), "pose"),
        (lambda m: m.gravity_torque(np.zeros((2, 6)), pose=home_pose(DESIGN)), "pose"),
        (lambda m: m.gravity_torque(np.zeros(6), pose=(home_pose(DESIGN)[0] + 0.001, np.eye(3))), "pose"),
        (lambda m: m.gravity_torque(np.zeros(6), pose=(np.zeros(4), np.eye(3))), "position"),
        (lambda m: m.gravity_torque(np.zeros(6), pose=(home_pose(DESIGN)[0], 2 * np.eye(3))), "rotation"),
    ],
)
def test_malformed_input_is_refused_naming_the_field(call, field):
    with pytest.raises(InvalidInputError) as info:
        call(DecoupledModel(DESIGN))
    assert info.value.field == field


def test_a_pose_that_does_not_close_is_named_alike_by_both_engines():
    """In a batch, the pose that does not fit θ is named by its index, with the same message on both engines
    (the compiled engine checks the closure residual its kernel returns; the reference computes it first)."""
    p_home, r_home = home_pose(DESIGN)
    position = np.tile(p_home, (3, 1))
    position[2, 0] += 1e-3
    errors = []
    for engine in ("numba", "numpy"):
        with pytest.raises(InvalidInputError, match="does not close the legs") as info:
            DecoupledModel(DESIGN).evaluate(np.zeros((3, 6)), np.zeros((3, 6)), (position, np.tile(r_home, (3, 1, 1))),
                                            engine=engine)
        errors.append(info.value)
    assert errors[0].field == errors[1].field == "pose[2]" and str(errors[0]) == str(errors[1])


def test_inputs_of_other_kinds_give_the_same_terms():
    """Lists and read-only arrays take the checked path: the same terms exactly as float arrays, in the same
    immutable record."""
    p, r = home_pose(DESIGN)
    p = p + np.array([0.004, -0.003, 0.002])
    theta = inverse_kinematics(DESIGN, p, r)
    theta_dot = np.linspace(-1.0, 1.0, 6)
    model = DecoupledModel(DESIGN, "consistent")
    frozen = theta_dot.copy()
    frozen.setflags(write=False)
    expected = model.evaluate(theta, theta_dot, (p, r))
    listed = model.evaluate(theta.tolist(), frozen, (p.tolist(), r.tolist()))
    for field in DecoupledTerms._fields:
        fast, checked = getattr(expected, field), getattr(listed, field)
        assert np.shape(fast) == np.shape(checked) and np.array_equal(fast, checked), field
    assert type(expected) is type(listed) is DecoupledTerms
    with pytest.raises(AttributeError):
        expected.bias = checked


def test_one_state_refusals_are_the_reference_refusals():
    """One state as float arrays (the compiled fast path) where it must be refused: a type I pose (leg 6's input
    link and coupler aligned, found by bisection along x from home), a NaN rate, a pose 1 mm off, angles that
    forward kinematics cannot close: the same error and message as engine="numpy"."""
    p_home, r_home = home_pose(DESIGN)
    inside, outside = 0.0, 0.5
    for _ in range(200):
        middle = 0.5 * (inside + outside)
        reachable = gamma(DESIGN, p_home + np.array([middle, 0.0, 0.0]), r_home).min() > 0
        inside, outside = (middle, outside) if reachable else (inside, middle)
    edge = p_home + np.array([inside, 0.0, 0.0])
    theta_edge = inverse_kinematics(DESIGN, edge, r_home)
    cases = [(theta_edge, np.zeros(6), (edge, r_home)), (np.zeros(6), np.full(6, np.nan), None),
             (np.zeros(6), np.zeros(6), (p_home + 1e-3, r_home)),
             (np.array([np.pi / 2, 0, 0, 0, 0, 0]), np.zeros(6), None)]
    for theta, theta_dot, pose in cases:
        errors = []
        for engine in ("numba", "numpy"):
            with pytest.raises((SingularPoseError, InvalidInputError, ConvergenceError)) as info:
                DecoupledModel(DESIGN).evaluate(theta, theta_dot, pose, engine=engine)
            errors.append(info.value)
        assert type(errors[0]) is type(errors[1]) and str(errors[0]) == str(errors[1])
