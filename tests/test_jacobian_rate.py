"""jacobian_rate and jacobian_inverse_rate: exact time derivatives of J (Eq. 11) and J⁻¹ (Eq. 18).

References (STYLE.md): central finite differences in time along a motion with a
constant world twist, the IK angles' second derivative along that motion, and
the linearity of J̇ in the twist.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rss6_pin import Design, InvalidInputError, SingularPoseError, inverse_kinematics
from rss6_pin.kinematics.jacobian import jacobian, jacobian_inverse_rate, jacobian_rate
from rss6_pin.kinematics.position import gamma, home_pose
from rss6_pin.kinematics.rotations import exp_so3, rpy

DESIGN = Design.paper()
# ``rss6_pin.kinematics.jacobian`` the attribute is the function; the module is in sys.modules.
jacobian_module = importlib.import_module("rss6_pin.kinematics.jacobian")

#: Step of the central differences in time [s].  With twists of at most 0.1 m/s and
#: 1 rad/s the pose moves ~1e-6 m / 1e-5 rad per step.  Truncation error h²/6 |J'''|
#: is ~1e-11 relative (J varies on a length scale ~ l1 = 0.08 m); round-off
#: ε |J| / h ≈ 2e-16 · 12 / 1e-5 ≈ 3e-10 relative to |J̇| ~ 1-30.  Observed: ~2e-10.
STEP_S = 1e-5
#: Relative (Frobenius) tolerance for J̇ and d(J⁻¹)/dt against the differences:
#: ~300x the expected error, while any missing or wrong term gives an O(1) error.
FD_RTOL = 1e-7
#: Samples keep this distance from the workspace boundary Γ_i = 0 [m²], so that ±h motions stay inside.
GAMMA_MARGIN = 2e-3


def _random_states(rng: np.random.Generator, count: int):
    """Reachable poses near home (Γ_i ≥ GAMMA_MARGIN for every leg) and twists [v; ω] (world frame)."""
    p_home, _ = home_pose(DESIGN)
    offsets = rng.uniform([-0.02, -0.02, -0.02], [0.02, 0.02, 0.03], size=(8 * count, 3))
    angles = rng.uniform(-0.1, 0.1, size=(8 * count, 3)) * [1.0, 1.0, 2.0]
    rotations = rpy(angles[:, 0], angles[:, 1], angles[:, 2])
    keep = np.flatnonzero(gamma(DESIGN, p_home + offsets, rotations).min(axis=1) > GAMMA_MARGIN)[:count]
    assert len(keep) == count, "too few reachable samples"
    twists = np.concatenate(
        [rng.uniform(-0.1, 0.1, size=(count, 3)), rng.uniform(-1.0, 1.0, size=(count, 3))], axis=1
    )
    return p_home + offsets[keep], rotations[keep], twists


def _motion(p0, r0, twist, t):
    """Pose at time t of p(t) = p0 + t v, R(t) = exp(t ω) R0: the twist [v; ω] is constant."""
    return p0 + t * twist[:3], exp_so3(t * twist[3:]) @ r0


def _relative_error(approx, exact):
    return np.linalg.norm(approx - exact) / np.linalg.norm(exact)


def test_jacobian_rate_matches_central_differences():
    positions, rotations, twists = _random_states(np.random.default_rng(1), 8)
    for p0, r0, xi in zip(positions, rotations, twists, strict=True):
        jac, jac_dot = jacobian_rate(DESIGN, p0, r0, xi)
        np.testing.assert_allclose(jac, jacobian(DESIGN, p0, r0, engine="numpy"), rtol=0, atol=1e-14)
        forward = jacobian(DESIGN, *_motion(p0, r0, xi, STEP_S))
        backward = jacobian(DESIGN, *_motion(p0, r0, xi, -STEP_S))
        assert _relative_error((forward - backward) / (2 * STEP_S), jac_dot) < FD_RTOL


def test_jacobian_inverse_rate_matches_central_differences():
    positions, rotations, twists = _random_states(np.random.default_rng(2), 8)
    for p0, r0, xi in zip(positions, rotations, twists, strict=True):
        jac_inv, jac_inv_dot = jacobian_inverse_rate(DESIGN, p0, r0, xi)
        np.testing.assert_allclose(jac_inv @ jacobian(DESIGN, p0, r0), np.eye(6), atol=1e-12)
        forward = np.linalg.inv(jacobian(DESIGN, *_motion(p0, r0, xi, STEP_S)))
        backward = np.linalg.inv(jacobian(DESIGN, *_motion(p0, r0, xi, -STEP_S)))
        assert _relative_error((forward - backward) / (2 * STEP_S), jac_inv_dot) < FD_RTOL


def test_motor_acceleration_along_constant_twist_is_jdot_xi():
    """θ̈ = J ξ̇ + J̇ ξ = J̇ ξ for a constant twist; θ(t) from closed-form IK, second differences.

    h = 2e-4 s: the truncation error h²/12 |θ⁗| was measured to scale as 2e-4 rad/s² at
    h = 1e-3, so ~1e-5 here; IK round-off (~1e-14 rad) adds 4e-14/h² ≈ 1e-6.  The tolerance
    5e-5 rad/s² is ~1e-5 of |J̇ ξ| ~ 1-6 rad/s², far below a wrong term's O(0.1-1) effect.
    """
    h = 2e-4
    positions, rotations, twists = _random_states(np.random.default_rng(3), 6)
    for p0, r0, xi in zip(positions, rotations, twists, strict=True):
        _, jac_dot = jacobian_rate(DESIGN, p0, r0, xi)
        theta = [inverse_kinematics(DESIGN, *_motion(p0, r0, xi, t)) for t in (-h, 0.0, h)]
        theta_ddot = (theta[2] - 2 * theta[1] + theta[0]) / h**2
        np.testing.assert_allclose(theta_ddot, jac_dot @ xi, rtol=0, atol=5e-5)


def test_batched_equals_per_pose():
    positions, rotations, twists = _random_states(np.random.default_rng(4), 5)
    jac, jac_dot = jacobian_rate(DESIGN, positions, rotations, twists)
    jac_inv, jac_inv_dot = jacobian_inverse_rate(DESIGN, positions, rotations, twists)
    assert jac.shape == jac_dot.shape == jac_inv.shape == jac_inv_dot.shape == (5, 6, 6)
    for k in range(5):
        one = jacobian_rate(DESIGN, positions[k], rotations[k], twists[k])
        one_inv = jacobian_inverse_rate(DESIGN, positions[k], rotations[k], twists[k])
        assert one[0].shape == one[1].shape == (6, 6)
        np.testing.assert_allclose(jac[k], one[0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(jac_dot[k], one[1], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(jac_inv[k], one_inv[0], rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(jac_inv_dot[k], one_inv[1], rtol=1e-13, atol=1e-13)


def test_one_twist_for_many_poses_and_one_pose_for_many_twists():
    positions, rotations, twists = _random_states(np.random.default_rng(5), 3)
    _, many_poses = jacobian_rate(DESIGN, positions, rotations, twists[0])
    _, many_twists = jacobian_rate(DESIGN, positions[0], rotations[0], twists)
    for k in range(3):
        np.testing.assert_allclose(many_poses[k], jacobian_rate(DESIGN, positions[k], rotations[k],
                                                                twists[0])[1], atol=1e-13)
        np.testing.assert_allclose(many_twists[k], jacobian_rate(DESIGN, positions[0], rotations[0],
                                                                 twists[k])[1], atol=1e-13)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    a=st.floats(-3.0, 3.0, allow_nan=False),
    b=st.floats(-3.0, 3.0, allow_nan=False),
)
def test_rates_are_linear_in_the_twist(seed, a, b):
    positions, rotations, twists = _random_states(np.random.default_rng(seed), 2)
    p, r = positions[0], rotations[0]
    combined = jacobian_rate(DESIGN, p, r, a * twists[0] + b * twists[1])[1]
    parts = a * jacobian_rate(DESIGN, p, r, twists[0])[1] + b * jacobian_rate(DESIGN, p, r, twists[1])[1]
    np.testing.assert_allclose(combined, parts, rtol=1e-11, atol=1e-10)
    _, zero = jacobian_inverse_rate(DESIGN, p, r, np.zeros(6))
    assert np.all(zero == 0.0)


@pytest.mark.parametrize(
    ("twist", "reason"),
    [(np.zeros(5), "shape"), (np.zeros((2, 6, 1)), "shape"), (np.full(6, np.nan), "finite"),
     (np.zeros((3, 6)), "twists but")],
)
def test_bad_twist_is_refused_naming_the_field(twist, reason):
    positions, rotations, _ = _random_states(np.random.default_rng(6), 2)
    for function in (jacobian_rate, jacobian_inverse_rate):
        with pytest.raises(InvalidInputError, match=reason) as info:
            function(DESIGN, positions, rotations, twist)
        assert info.value.field == "twist"


def test_non_invertible_jacobian_raises_with_condition_number(monkeypatch):
    """No type II singularity lies near home, so lower the limit below cond(J(home)) ≈ 12.3.

    At home the type I measure is l1 l2 / min|J_q,ii| = l2/z_home ≈ 1.6: the J_q check has its own limit
    (TYPE_ONE_LIMIT), which 1.6 passes, while lowering it to 1.2 makes the type I check fire.
    """
    p, r = home_pose(DESIGN)
    cond = np.linalg.cond(jacobian(DESIGN, p, r))
    monkeypatch.setattr(jacobian_module, "SINGULAR_CONDITION", 3.0)
    jacobian_rate(DESIGN, p, r, np.ones(6))  # J_q invertible: J̇ exists
    with pytest.raises(SingularPoseError, match="type II") as info:
        jacobian_inverse_rate(DESIGN, p, r, np.ones(6))
    assert info.value.condition_number == pytest.approx(cond, rel=1e-12)
    assert info.value.limit == 3.0
    monkeypatch.setattr(jacobian_module, "TYPE_ONE_LIMIT", 1.2)
    with pytest.raises(SingularPoseError, match="type I"):
        jacobian_rate(DESIGN, p, r, np.ones(6))
