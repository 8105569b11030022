"""The compiled exact-model paths (rss6_pin.dynamics.exact_kernels) against the NumPy references they replace.

Every ExactModel call that has a compiled path takes ``engine="numpy"`` for its reference: the assembly from
Pinocchio's frame Jacobians and an 18 × 18 solve, the tangent-space projection Sᵀ M S, Sᵀ(M a₀ + b), and the
platform terms projected on the twist.  The compiled path writes G from the geometry and reads M and h off a
KKT solve, so agreement to rounding checks two derivations against each other; the oracle-grade checks
(Lagrange, virtual work, energy) in test_exact_lagrange.py run on the compiled path, the default.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.exact_kernels import quaternion_kernel, tree_state_kernel
from rss6_pin.errors import ResultRangeError, SingularPoseError, UnreachablePoseError
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.rotations import exp_so3

DESIGN = Design.paper()
#: Wider than the experiments' region: near-singular poses are the references' own domain (and the fallback's).
BOX = PoseBox(((-0.03, 0.03), (-0.03, 0.03), (-0.015, 0.02)), ((-0.15, 0.15), (-0.15, 0.15), (-0.3, 0.3)))
TOL = 1e-12


@pytest.fixture(scope="module")
def model() -> ExactModel:
    return ExactModel(DESIGN)


def random_states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    p, r = poses_from_coordinates(DESIGN, sample_poses(DESIGN, BOX, n, rng))
    scale = np.array([0.2, 0.2, 0.2, 1.0, 1.0, 1.0])
    return list(zip(p, r, rng.uniform(-1, 1, (n, 6)) * scale, rng.uniform(-1, 1, (n, 6)) * 10 * scale,
                    rng.uniform(-0.5, 0.5, (n, 6)), strict=True))


def relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def test_compiled_assembly_equals_the_reference(model):
    for p, r, xi, _, _ in random_states(20, seed=0):
        mine, ref = model.assemble(p, r, xi), model.assemble(p, r, xi, engine="numpy")
        np.testing.assert_allclose(mine.q, ref.q, rtol=0, atol=TOL)
        np.testing.assert_allclose(mine.v, ref.v, rtol=0, atol=TOL)
        np.testing.assert_allclose(mine.twist, ref.twist, rtol=0, atol=TOL)
        np.testing.assert_allclose(mine.theta_dot, ref.theta_dot, rtol=0, atol=TOL)
        assert mine.closure_position_m < 1e-14 and mine.closure_velocity_mps < 1e-13


def test_compiled_assembly_from_motor_rates_equals_the_reference(model):
    for p, r, xi, _, _ in random_states(10, seed=1):
        theta_dot = model.assemble(p, r, xi).theta_dot
        theta = model.assemble(p, r).theta
        mine, ref = model.assemble_motors(theta, theta_dot), model.assemble_motors(theta, theta_dot, engine="numpy")
        np.testing.assert_allclose(mine.q, ref.q, rtol=0, atol=TOL)
        np.testing.assert_allclose(mine.v, ref.v, rtol=0, atol=TOL)
        np.testing.assert_allclose(mine.twist, xi, rtol=0, atol=1e-10)  # through FK's 1e-12 m tolerance
        (mass, bias), (ref_mass, ref_bias) = (model.motor_dynamics(theta, theta_dot, engine=engine)
                                              for engine in ("numba", "numpy"))
        assert relative(mass, ref_mass) < TOL and relative(bias, ref_bias) < TOL


@pytest.mark.parametrize("motor_rates", [False, True])
def test_tangent_map_and_drift_equal_the_projection(model, motor_rates):
    """S (v = S u) and a₀ (a = S u̇ + a₀) from the geometry's G and the analytic drift Ġ v, against
    ExactModel._projection (Pinocchio's frame Jacobians and classical accelerations), u = θ̇ or the world twist."""
    for p, r, xi, _, _ in random_states(10, seed=6):
        ref = model.assemble(p, r, xi, engine="numpy")
        tangent, drift, _ = model._projection(ref.q, ref.v, "motor" if motor_rates else "platform", r)
        q, v, s, a0 = np.empty(model.model.nq), np.zeros(model.model.nv), np.zeros((24, 6)), np.zeros(24)
        status, _, _ = tree_state_kernel(tuple(model.tree_layout), ref.theta, p, np.ascontiguousarray(r),
                                         ref.theta_dot if motor_rates else xi, motor_rates, (q, v, s, a0))
        assert status == 0
        assert relative(s, tangent) < TOL and relative(a0, drift) < TOL
        np.testing.assert_allclose(v, ref.v, rtol=0, atol=TOL)


def test_motor_terms_from_one_kkt_solve_equal_the_projection(model):
    for p, r, xi, _, _ in random_states(20, seed=2):
        state = model.assemble(p, r, xi)
        mass, bias = model.motor_terms(state)
        ref_mass, ref_bias = model.motor_terms(state, engine="numpy")
        assert relative(mass, ref_mass) < TOL and relative(bias, ref_bias) < TOL
        np.testing.assert_array_equal(mass, mass.T)


def test_platform_calls_equal_their_references(model):
    for p, r, xi, xi_dot, tau in random_states(10, seed=3):
        assert relative(model.inverse_dynamics(p, r, xi, xi_dot),
                        model.inverse_dynamics(p, r, xi, xi_dot, engine="numpy")) < TOL
        # a KKT solve either way: accelerations agree to the solve's rounding, relative to the gravity they carry
        np.testing.assert_allclose(model.forward_dynamics(p, r, xi, tau),
                                   model.forward_dynamics(p, r, xi, tau, engine="numpy"), rtol=0, atol=1e-11)
        mass, bias = model.platform_dynamics(p, r, xi)
        ref_mass, ref_bias = model.platform_dynamics(p, r, xi, engine="numpy")
        assert relative(mass, ref_mass) < TOL and relative(bias, ref_bias) < TOL


def test_where_the_quick_tests_fail_the_reference_decides(model, monkeypatch):
    """Limits no pose passes send every call to the reference: the same results, and its refusals."""
    p, r, xi, xi_dot, tau = random_states(1, seed=4)[0]
    expected = (model.assemble(p, r, xi, engine="numpy").v, model.inverse_dynamics(p, r, xi, xi_dot),
                model.forward_dynamics(p, r, xi, tau))
    strict = ExactModel(DESIGN)
    strict_layout = strict.tree_layout._replace(min_abs_jq_m2=np.inf, max_condition=0.0, max_closure_condition=0.0)
    monkeypatch.setitem(strict.__dict__, "_tree_fields", tuple(strict_layout))
    np.testing.assert_allclose(strict.assemble(p, r, xi).v, expected[0], rtol=0, atol=TOL)
    assert relative(strict.inverse_dynamics(p, r, xi, xi_dot), expected[1]) < TOL
    np.testing.assert_allclose(strict.forward_dynamics(p, r, xi, tau), expected[2], rtol=0, atol=1e-11)
    theta = model.assemble(p, r).theta
    np.testing.assert_allclose(strict.assemble_motors(theta).v, model.assemble_motors(theta, engine="numpy").v,
                               rtol=0, atol=TOL)


def test_a_type_one_pose_is_refused_by_both_engines_alike(model):
    """A leg with input link and coupler aligned (Γ_i = 0): the platform calls name the singularity either way
    (each engine names the test that tripped first: J_q's diagonal or the legs' closure block)."""
    p, r = poses_from_coordinates(DESIGN, np.zeros((1, 6)))
    direction = np.array([0.0, 0.0, 1.0])
    lo, hi = 0.0, 0.2  # lift the platform until leg 1 is just reachable (bisection on Γ_1 ≥ 0)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        try:
            model.assemble(p[0] + mid * direction, r[0], engine="numpy")
            lo = mid
        except (UnreachablePoseError, SingularPoseError):  # too far
            hi = mid
    edge = p[0] + lo * direction
    for engine in ("numba", "numpy"):
        for call in (model.inverse_dynamics, model.forward_dynamics):
            with pytest.raises(SingularPoseError, match="type I "):
                call(edge, r[0], np.zeros(6), np.zeros(6), engine=engine)


@pytest.mark.parametrize("seed", range(4))
def test_the_quaternion_kernel_is_pinocchios(seed):
    """Eigen's branches (trace > 0, and each diagonal entry the largest) give pin.Quaternion's very coefficients."""
    rng = np.random.default_rng(seed)
    for axis_angle in [rng.normal(size=3), np.pi * np.eye(3)[seed % 3] * 0.999, rng.normal(size=3) * 3]:
        rotation = np.ascontiguousarray(exp_so3(axis_angle))
        mine = np.empty(4)
        quaternion_kernel(rotation, mine)
        np.testing.assert_allclose(mine, pin.Quaternion(rotation).coeffs(), rtol=0, atol=1e-15)


def test_the_gimbal_variant_runs_the_reference():
    gimbal = ExactModel(DESIGN, a_joint="gimbal")
    p, r, xi, _, _ = random_states(1, seed=5)[0]
    state = gimbal.assemble(p, r, xi)
    np.testing.assert_array_equal(state.v, gimbal.assemble(p, r, xi, engine="numpy").v)
    np.testing.assert_array_equal(gimbal.motor_terms(state)[0], gimbal.motor_terms(state, engine="numpy")[0])


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_an_overflowing_twist_is_refused_not_assembled(model, engine):
    """Rates beyond the float range give no state with inf or NaN velocities: both engines refuse them alike."""
    p, r = poses_from_coordinates(DESIGN, np.zeros((1, 6)))
    with pytest.raises(ResultRangeError, match="joint rates"):
        model.assemble(p[0], r[0], np.full(6, 1e308), engine=engine)
    theta = model.assemble(p[0], r[0]).theta
    for rate in (1e308, 1.7e308):  # finite joint rates, or refused: never inf or NaN ones
        try:
            assert np.all(np.isfinite(model.assemble_motors(theta, np.full(6, rate), engine=engine).v))
        except ResultRangeError as exc:
            assert "joint rates" in str(exc)
