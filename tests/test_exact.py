"""ExactModel: round trips, the motor-coordinate model, the universal/gimbal equivalence, bad input.

The independent (non-Pinocchio) derivation of the same dynamics, and the energy balance of passive motion,
are in test_exact_lagrange.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design, home_pose
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.rotations import exp_so3

DESIGN = Design.paper()
#: A box well inside the reachable workspace, used for random states.
BOX = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (-0.01, 0.015)), ((-0.08, 0.08), (-0.08, 0.08), (-0.05, 0.05)))


@pytest.fixture(scope="module")
def model() -> ExactModel:
    return ExactModel(DESIGN)


def random_states(n: int, seed: int):
    """(position, rotation, twist, twist_dot) tuples: |v| ~ 0.1 m/s, |ω| ~ 0.5 rad/s."""
    rng = np.random.default_rng(seed)
    p, r = poses_from_coordinates(DESIGN, sample_poses(DESIGN, BOX, n, rng))
    scale = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])
    twists = rng.uniform(-1, 1, (n, 6)) * scale
    twist_dots = rng.uniform(-1, 1, (n, 6)) * scale * 10
    return list(zip(p, r, twists, twist_dots, strict=True))


def theta_ddot_exact(position, rotation, twist, twist_dot, h=1e-5):
    """θ̈ = J ξ̇ + J̇ ξ with J̇ by a central difference along the motion (error O(h²) ~ 1e-10)."""
    jac = jacobian(DESIGN, position, rotation)
    forward = jacobian(DESIGN, position + h * twist[:3], exp_so3(h * twist[3:]) @ rotation)
    backward = jacobian(DESIGN, position - h * twist[:3], exp_so3(-h * twist[3:]) @ rotation)
    return jac @ twist_dot + (forward - backward) / (2 * h) @ twist


def test_assembled_states_satisfy_the_closures(model):
    for p, r, xi, _ in random_states(10, seed=0):
        state = model.assemble(p, r, xi)
        assert state.closure_position_m < 1e-14  # closed-form assembly: rounding only
        assert state.closure_velocity_mps < 1e-13
        np.testing.assert_allclose(state.twist, xi, atol=1e-14)
        np.testing.assert_allclose(state.theta_dot, jacobian(DESIGN, p, r) @ xi, atol=1e-12)


def test_assemble_from_motors_equals_assemble_from_pose(model):
    for p, r, xi, _ in random_states(5, seed=1):
        by_pose = model.assemble(p, r, xi)
        by_motor = model.assemble_motors(by_pose.theta, by_pose.theta_dot)
        np.testing.assert_allclose(by_motor.q, by_pose.q, atol=1e-10)
        np.testing.assert_allclose(by_motor.v, by_pose.v, atol=1e-10)


def test_inverse_then_forward_dynamics_round_trip(model):
    """ID then FD recover ξ̇ to 1e-9 (both exact solves; the residual is rounding × conditioning)."""
    for p, r, xi, xid in random_states(15, seed=2):
        tau = model.inverse_dynamics(p, r, xi, xid)
        back = model.forward_dynamics(p, r, xi, tau)
        np.testing.assert_allclose(back, xid, atol=1e-9 * (1 + np.abs(xid).max()))


def test_motor_model_equals_inverse_dynamics(model):
    """M θ̈ + h = inverse_dynamics; tolerance 1e-8 relative covers the O(h²) finite-difference J̇."""
    for p, r, xi, xid in random_states(10, seed=3):
        state = model.assemble(p, r, xi)
        mass, bias = model.motor_dynamics(state.theta, state.theta_dot)
        tau = model.inverse_dynamics(p, r, xi, xid)
        predicted = mass @ theta_ddot_exact(p, r, xi, xid) + bias
        np.testing.assert_allclose(predicted, tau, atol=1e-8 * (1 + np.abs(tau).max()))


def test_platform_model_is_consistent_with_motor_model(model):
    """Jᵀτ = M_x ξ̇ + h_x and M_x = Jᵀ M J: one model, two coordinate systems."""
    for p, r, xi, xid in random_states(5, seed=4):
        state = model.assemble(p, r, xi)
        jac = jacobian(DESIGN, p, r)
        mass_x, bias_x = model.platform_dynamics(p, r, xi)
        mass_q, _ = model.motor_dynamics(state.theta, state.theta_dot)
        np.testing.assert_allclose(mass_x, jac.T @ mass_q @ jac, rtol=1e-10, atol=1e-12)
        tau = model.inverse_dynamics(p, r, xi, xid)
        np.testing.assert_allclose(jac.T @ tau, mass_x @ xid + bias_x, atol=1e-10)


def test_mass_matrix_symmetric_positive_definite_across_the_workspace(model):
    rng = np.random.default_rng(5)
    wide = PoseBox(((-0.04, 0.03), (-0.035, 0.035), (-0.02, 0.05)), ((-0.15, 0.15),) * 3)
    p, r = poses_from_coordinates(DESIGN, sample_poses(DESIGN, wide, 40, rng, margin_m2=2e-4))
    for position, rotation in zip(p, r, strict=True):
        theta = model.assemble(position, rotation).theta
        mass, _ = model.motor_dynamics(theta, np.zeros(6))
        np.testing.assert_allclose(mass, mass.T, atol=1e-15)
        # Lower bound: the rotor inertia alone is on the diagonal, every other term adds energy.
        assert np.linalg.eigvalsh(mass).min() > DESIGN.rotor_inertia


def test_gravity_is_motor_dynamics_at_rest(model):
    theta = model.assemble(*home_pose(DESIGN)).theta
    np.testing.assert_allclose(model.gravity_torque(theta), model.motor_dynamics(theta, np.zeros(6))[1], atol=0)


def test_holding_torque_at_home_by_virtual_work():
    """Gravity torque at home by virtual work, each coupler's mass split between its ends (exact for gravity).

    δU = g Σ m_k δz_k over the point masses; δz of A_i is l1 cos θ_i δθ_i for its leg, and the platform's
    rises by δz = (J⁻¹ δθ)_z.  With the platform's own mass at its origin (the disc is centred there),
    τ = ∂U/∂θ = g [(m_l1/2 + m_l2/2) l1 cos θ] + J⁻ᵀ [0, 0, g (m_p + m_payload + 6 m_l2/2), 0, 0, 0].
    """
    for payload in (0.0, 0.2):
        design = dataclasses.replace(DESIGN, payload_mass=payload)
        p, r = home_pose(design)
        jac = jacobian(design, p, r)
        moving = design.m_p + payload + 3 * design.m_l2
        legs = design.gravity_mps2 * (design.m_l1 / 2 + design.m_l2 / 2) * design.l1
        expected = legs + np.linalg.solve(jac.T, np.array([0, 0, design.gravity_mps2 * moving, 0, 0, 0]))
        model = ExactModel(design)
        np.testing.assert_allclose(model.gravity_torque(np.zeros(6)), expected, rtol=1e-12)
        np.testing.assert_allclose(model.inverse_dynamics(p, r, np.zeros(6), np.zeros(6)), expected, rtol=1e-12)


def test_rotor_inertia_and_viscous_friction_enter_as_motor_terms():
    """J_m adds exactly J_m I to M; K_v adds exactly K_v θ̇ to h."""
    base = dataclasses.replace(DESIGN, rotor_inertia=0.0, viscous_friction=0.0)
    full = ExactModel(DESIGN)
    bare = ExactModel(base)
    theta, rate = np.zeros(6), np.linspace(-0.3, 0.3, 6)
    m_full, h_full = full.motor_dynamics(theta, rate)
    m_bare, h_bare = bare.motor_dynamics(theta, rate)
    np.testing.assert_allclose(m_full - m_bare, DESIGN.rotor_inertia * np.eye(6), atol=1e-15)
    np.testing.assert_allclose(h_full - h_bare, DESIGN.viscous_friction * rate, atol=1e-14)


def test_universal_joint_equals_spherical_gimbal(model):
    """The universal joint with the coupler's axial inertia removed is exactly the spherical joint.

    The gimbal model has a third revolute about each coupler axis and the full coupler inertia; its spin starts
    at zero.  Both give the same platform acceleration under the same torques (to KKT rounding, 1e-10).
    """
    gimbal = ExactModel(DESIGN, a_joint="gimbal")
    for p, r, xi, xid in random_states(6, seed=6):
        tau = model.inverse_dynamics(p, r, xi, xid)
        np.testing.assert_allclose(gimbal.forward_dynamics(p, r, xi, tau), xid, atol=1e-10)
        state = gimbal.assemble(p, r, xi)
        # The coupler spins stay idle: the spin joints' accelerations leave ω · d at zero.
        ddq = gimbal.tree_acceleration(state, tau)
        data = gimbal.data
        pin.forwardKinematics(gimbal.model, data, state.q, state.v, ddq)
        for joint in np.unique([gimbal.model.frames[int(f)].parentJoint for f in gimbal.chain.coupler_frames]):
            axis = data.oMi[int(joint)].rotation[:, 0]
            omega = pin.getVelocity(gimbal.model, data, int(joint), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).angular
            alpha = pin.getAcceleration(gimbal.model, data, int(joint), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            assert abs(axis @ omega) < 1e-12
            assert abs(axis @ alpha.angular) < 1e-9
    np.testing.assert_allclose(gimbal.gravity_torque(np.zeros(6)), model.gravity_torque(np.zeros(6)), atol=1e-14)


def test_constraint_jacobian_matches_pinocchio(model):
    """The world-aligned closure rows span the same space as Pinocchio's own constraint Jacobian."""
    p, r, xi, _ = random_states(1, seed=7)[0]
    state = model.assemble(p, r, xi)
    rows, _ = model._closure_rows(state.q, state.v)
    pin.computeJointJacobians(model.model, model.data, state.q)
    pin.forwardKinematics(model.model, model.data, state.q)
    for c, cd in zip(model.chain.constraints, model.constraint_data, strict=True):
        c.calc(model.model, model.data, cd)
    theirs = pin.getConstraintsJacobian(model.model, model.data, model.chain.constraints, model.constraint_data)
    for leg in range(6):
        mine, other = rows[3 * leg:3 * leg + 3], theirs[3 * leg:3 * leg + 3]
        # Same row space: mine = A @ other with A a rotation (LOCAL vs world-aligned), up to sign.
        a = mine @ np.linalg.pinv(other)
        np.testing.assert_allclose(a @ a.T, np.eye(3), atol=1e-10)
        np.testing.assert_allclose(a @ other, mine, atol=1e-12)


def test_bad_inputs_are_refused_with_names(model):
    p, r = home_pose(DESIGN)
    with pytest.raises(InvalidInputError, match="twist"):
        model.inverse_dynamics(p, r, np.zeros(5), np.zeros(6))
    with pytest.raises(InvalidInputError, match="twist_dot"):
        model.inverse_dynamics(p, r, np.zeros(6), np.full(6, np.nan))
    with pytest.raises(InvalidInputError, match="tau"):
        model.forward_dynamics(p, r, np.zeros(6), np.zeros(3))
    with pytest.raises(UnreachablePoseError, match="leg"):
        model.inverse_dynamics(p + np.array([0, 0, 0.2]), r, np.zeros(6), np.zeros(6))
    with pytest.raises(InvalidInputError, match="theta_rad"):
        model.motor_dynamics(np.zeros(7), np.zeros(6))


def test_motor_dynamics_along_a_record_and_from_a_warm_start_equal_the_reference(model):
    """The two compiled paths of a run's states (a batch at known poses; one state from a guess) give the NumPy
    reference's M and h (the tangent-space projection, its own forward kinematics): at the same pose to rounding
    (1e-12 of the largest entry, as the kernels' tests)."""
    from rss6_pin import forward_kinematics

    def rounding(value, reference):
        return np.abs(value - reference).max() <= 1e-12 * np.abs(reference).max()

    rng = np.random.default_rng(3)
    theta, theta_dot = rng.uniform(-0.08, 0.08, (40, 6)), rng.uniform(-1.0, 1.0, (40, 6))
    poses = [forward_kinematics(DESIGN, t) for t in theta]
    position, rotation = np.array([p for p, _ in poses]), np.array([r for _, r in poses])
    mass, bias = model.motor_dynamics_along(theta, theta_dot, position, rotation)
    for k in range(0, 40, 7):
        reference_mass, reference_bias = model.motor_dynamics(theta[k], theta_dot[k], engine="numpy")
        assert rounding(mass[k], reference_mass) and rounding(bias[k], reference_bias)
        # from a guess 0.1 mm off, FK stops within its 1e-12 m closure tolerance of the pose: M and h then agree
        # to the pose error times their sensitivity, about 1e-11 of their largest entries (measured 2e-12)
        warm_mass, warm_bias, (p, _) = model.motor_dynamics_from(theta[k], theta_dot[k],
                                                                 (position[k] + 1e-4, rotation[k]))
        for value, reference in ((warm_mass, reference_mass), (warm_bias, reference_bias)):
            assert np.abs(value - reference).max() <= 1e-10 * np.abs(reference).max()
        np.testing.assert_allclose(p, position[k], rtol=0, atol=1e-11)
