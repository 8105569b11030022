"""The compiled kernels (rss6_pin.kinematics.kernels) against their NumPy reference implementations.

Each kernel does the arithmetic of a NumPy function in another order (loops instead of einsum, a hand-written
LU instead of LAPACK's), so the two agree to rounding, not bit for bit.  Tolerances are 1e-12 of the scale of
the quantity: angles are O(1) rad, Γ is O(0.03) m², and J, J̇ are compared relative to their largest entry
(J up to ~50 rad/m here, J̇ up to ~1e4 for the 1 m/s twists drawn), since rounding is relative.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rss6_pin.dynamics import decoupled_kernels
from rss6_pin.errors import ConvergenceError, InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics import geometry, kernels
from rss6_pin.kinematics import jacobian as reference_jacobian
from rss6_pin.kinematics import position as kinematics

#: Agreement of a kernel with its NumPy reference, relative to the quantity's scale (see module docstring).
ROUNDING = 1e-12
POSES = 200


def _relative_error(value: np.ndarray, reference: np.ndarray) -> float:
    return float(np.abs(value - reference).max() / max(1.0, np.abs(reference).max()))


@pytest.fixture(scope="module")
def poses(design, reachable_poses):
    p, r = reachable_poses(design, np.random.default_rng(8), POSES, half_width_m=0.02, half_angle_rad=0.1)
    return kinematics.as_poses(p, r)[:2]


def test_design_arrays_hold_the_reference_geometry(design):
    """The record's fields and the packed rows are O_i, b_i, R_i, l1 and l2 of rss6_pin.kinematics.geometry,
    exactly."""
    arrays = geometry.design_arrays(design)
    record = arrays.record[0]
    for field, value in (("base_points_m", geometry.base_points(design)),
                         ("platform_points_m", geometry.platform_points(design)),
                         ("track_rotations", geometry.track_rotations(design))):
        np.testing.assert_array_equal(record[field], value)
    assert (record["l1_m"], record["l2_m"]) == (arrays.l1_m, arrays.l2_m) == (design.l1, design.l2)
    np.testing.assert_array_equal(arrays.packed[:, :3], geometry.base_points(design))
    np.testing.assert_array_equal(arrays.packed[:, 3:6], geometry.platform_points(design))
    np.testing.assert_array_equal(arrays.packed[:, 6:].reshape(6, 3, 3), geometry.track_rotations(design))
    assert geometry.design_arrays(design) is arrays  # derived once per design


def test_a_pickled_design_hands_the_kernels_the_same_types(design):
    """A design sent to a worker process carries its arrays; the kernels see the same Numba types there, so no
    process compiles a second specialisation."""
    import pickle

    import numba

    arrays = geometry.design_arrays(design)
    copied = geometry.design_arrays(pickle.loads(pickle.dumps(design)))
    assert numba.typeof(copied.record) == numba.typeof(arrays.record)
    assert numba.typeof(copied.packed) == numba.typeof(arrays.packed)


@pytest.mark.parametrize("branch", [-1, 1])
def test_inverse_kinematics_matches_numpy(design, poses, branch):
    p, r = poses
    theta = kernels.inverse_kinematics(design, p, r, branch)
    assert np.abs(theta - kinematics.inverse_kinematics(design, p, r, branch, engine="numpy")).max() <= ROUNDING
    single = kernels.inverse_kinematics(design, p[:1], r[:1], branch, single=True)[0]
    assert np.abs(single - kinematics.inverse_kinematics(design, p[0], r[0], branch, engine="numpy")).max() <= ROUNDING


def test_gamma_matches_numpy_and_does_not_raise(design, poses):
    p, r = poses
    far = p + np.array([-0.06, 0.03, 0.0])  # out of reach of some legs: Γ < 0 is returned, not raised
    for position in (p, far):
        assert np.abs(kernels.gamma(design, position, r) - kinematics.gamma(design, position, r)).max() <= ROUNDING
    assert kernels.gamma(design, far, r).min() < 0


def test_unreachable_pose_raises_the_reference_error(design, poses):
    """The same UnreachablePoseError (legs, Γ, pose index, message) as kinematics.inverse_kinematics."""
    p, r = poses
    p = p[:4].copy()
    p[2] += np.array([-0.06, 0.03, 0.0])
    for single, (position, rotation) in ((False, (p, r[:4])), (True, (p[2:3], r[2:3]))):
        with pytest.raises(UnreachablePoseError) as ours:
            kernels.inverse_kinematics(design, position, rotation, single=single)
        with pytest.raises(UnreachablePoseError) as theirs:
            kinematics.inverse_kinematics(design, position[0] if single else position,
                                          rotation[0] if single else rotation, engine="numpy")
        assert str(ours.value) == str(theirs.value)
        assert ours.value.legs == theirs.value.legs and ours.value.pose_index == theirs.value.pose_index


def test_jacobians_match_numpy(design, poses):
    p, r = poses
    theta, jx, jq, jac = kernels.jacobians(design, p, r)
    assert np.abs(theta - kinematics.inverse_kinematics(design, p, r, engine="numpy")).max() <= ROUNDING
    assert _relative_error(jx, reference_jacobian.jacobian_x(design, p, r)) <= ROUNDING
    jq_reference = reference_jacobian.jacobian_q(design, p, r)
    assert _relative_error(jq[..., None] * np.eye(6), jq_reference) <= ROUNDING
    assert _relative_error(jac, reference_jacobian.jacobian(design, p, r, engine="numpy")) <= ROUNDING


def test_jacobian_at_known_angles_matches_numpy_and_the_ik_kernel(design, poses):
    """J at given θ (no IK) is the NumPy reference pose_kinematics_at's and, at IK's θ, the IK + J kernel's exactly
    (the same compiled arithmetic)."""
    p, r = poses
    theta, _, jq_ik, jac_ik = kernels.jacobians(design, p, r)
    jq, jac = kernels.jacobian_at(design, p, r, theta)
    np.testing.assert_array_equal(jq, jq_ik)
    np.testing.assert_array_equal(jac, jac_ik)
    reference = reference_jacobian.pose_kinematics_at(design, theta, p, r)
    assert _relative_error(jac, reference.jacobian) <= ROUNDING
    assert _relative_error(jq, reference.jacobian_q_diagonal) <= ROUNDING


def test_theta_and_gamma_do_not_raise_and_match_the_checked_ik(design, poses):
    """The unchecked IK kernel call gives the checked call's θ and the reference Γ, and nothing for a pose out of
    reach (its Γ < 0 says so)."""
    p, r = poses
    theta, g = kernels.theta_and_gamma(design, p, r)
    np.testing.assert_array_equal(theta, kernels.inverse_kinematics(design, p, r))
    assert np.abs(g - kinematics.gamma(design, p, r)).max() <= ROUNDING
    far = p[:2] + np.array([0.0, 0.0, 1.0])
    assert kernels.theta_and_gamma(design, far, r[:2])[1].min() < 0


def test_jacobian_matrices_match_numpy(design, poses):
    """J and diag J_q without θ (cos θ, sin θ read off Eq. 5, no trigonometry): the reference's to rounding."""
    p, r = poses
    jq, jac = kernels.jacobian_matrices(design, p, r)
    assert _relative_error(jq[..., None] * np.eye(6), reference_jacobian.jacobian_q(design, p, r)) <= ROUNDING
    assert _relative_error(jac, reference_jacobian.jacobian(design, p, r, engine="numpy")) <= ROUNDING
    flipped = kernels.jacobian_matrices(design, p, r, branch=1)[1]
    assert _relative_error(flipped, kernels.jacobians(design, p, r, branch=1)[3]) <= ROUNDING
    far = p[:4].copy()
    far[2] += np.array([-0.06, 0.03, 0.0])
    _same_error(lambda: kernels.jacobian_matrices(design, far, r[:4]),
                lambda: kinematics.inverse_kinematics(design, far, r[:4], engine="numpy"), UnreachablePoseError)


def test_jacobian_rate_matches_numpy(design, poses):
    p, r = poses
    twist = np.random.default_rng(9).uniform(-1.0, 1.0, (len(p), 6))  # [m/s, rad/s]
    _, jac, jac_dot, _ = kernels.jacobian_rate(design, p, r, twist)
    jac_ref, jac_dot_ref = reference_jacobian.jacobian_rate(design, p, r, twist)
    assert _relative_error(jac, jac_ref) <= ROUNDING
    assert _relative_error(jac_dot, jac_dot_ref) <= ROUNDING


def test_jacobian_rate_is_the_derivative_of_the_jacobian(design, poses):
    """Independent check: J̇ ξ against a central difference of J along the motion p + t v, exp(t ω) R.

    Step 1e-6 s: the truncation error (~h² |J'''|) and the rounding (~1e-16 |J| / h) are both below 1e-8
    relative to |J̇|.
    """
    from scipy.spatial.transform import Rotation

    p, r = poses
    p, r = p[:5], r[:5]
    twist = np.random.default_rng(10).uniform(-0.2, 0.2, (5, 6))
    h = 1e-6

    def moved(t):
        rot = Rotation.from_rotvec(t * twist[:, 3:]).as_matrix() @ r
        return kernels.jacobians(design, p + t * twist[:, :3], rot)[3]

    numeric = (moved(h) - moved(-h)) / (2 * h)
    jac_dot = kernels.jacobian_rate(design, p, r, twist)[2]
    assert _relative_error(jac_dot, numeric) <= 1e-8


def test_forward_kinematics_matches_numpy_pose_by_pose(design, poses):
    """Same Newton iteration, same trust region: each pose agrees with the single-pose reference to rounding."""
    p, r = poses
    theta = kinematics.inverse_kinematics(design, p, r)
    home = kinematics.home_pose(design)
    p_fk, r_fk = kernels.forward_kinematics(design, theta, *home)
    for n in range(0, POSES, 20):
        p_ref, r_ref = kinematics.forward_kinematics(design, theta[n], engine="numpy")
        assert np.abs(p_fk[n] - p_ref).max() <= ROUNDING
        assert np.abs(r_fk[n] - r_ref).max() <= ROUNDING
    # and it found the poses IK started from (closure tolerance 1e-12 m, J_x well conditioned here)
    assert np.abs(p_fk - p).max() <= 1e-9


def test_forward_kinematics_warm_start_matches_numpy(design, poses):
    p, r = poses
    theta = kinematics.inverse_kinematics(design, p[:10], r[:10])
    guess = (p[10:20], r[10:20])
    p_fk, r_fk = kernels.forward_kinematics(design, theta, *guess)
    for n in range(10):
        p_ref, r_ref = kinematics.forward_kinematics(design, theta[n], guess=(guess[0][n], guess[1][n]),
                                                     engine="numpy")
        assert np.abs(p_fk[n] - p_ref).max() <= ROUNDING and np.abs(r_fk[n] - r_ref).max() <= ROUNDING


def _same_error(call_kernel, call_reference, kind=ConvergenceError):
    with pytest.raises(kind) as ours:
        call_kernel()
    with pytest.raises(kind) as theirs:
        call_reference()
    assert str(ours.value) == str(theirs.value)


def test_forward_kinematics_raises_the_reference_errors(design, poses):
    """Not converged within max_iterations, and converged on another elbow branch: the same errors."""
    p, r = poses
    theta = kinematics.inverse_kinematics(design, p[:1], r[:1])
    home = kinematics.home_pose(design)
    _same_error(lambda: kernels.forward_kinematics(design, theta, *home, max_iterations=1, single=True),
                lambda: kinematics.forward_kinematics(design, theta[0], max_iterations=1, engine="numpy"))
    flipped = kinematics.inverse_kinematics(design, p[:1], r[:1], branch=1)
    _same_error(lambda: kernels.forward_kinematics(design, flipped, p[:1], r[:1], single=True),
                lambda: kinematics.forward_kinematics(design, flipped[0], guess=(p[0], r[0]), engine="numpy"))
    # on the branch it asks for, the flipped assembly is accepted
    p_fk, _ = kernels.forward_kinematics(design, flipped, p[:1], r[:1], branch=1)
    assert np.abs(p_fk[0] - p[0]).max() <= 1e-9


def test_the_package_and_its_kinematics_import_no_numba():
    """Numba (1.5 s to import) is loaded by the first compiled call, never by importing the package's modules."""
    code = ("import sys, rss6_pin, rss6_pin.kinematics.position, rss6_pin.kinematics.jacobian, "
            "rss6_pin.kinematics.trajectory, rss6_pin.kinematics.poses, rss6_pin.kinematics.geometry; "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_import_compiles_nothing():
    """Compilation happens at the first call (and is cached on disk), never at import."""
    code = ("import rss6_pin.kinematics.kernels as k; "
            "print(sum(len(f.signatures) for f in (k.ik_kernel, k.jacobian_kernel, k.fk_kernel)))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


def test_rotation_check_matches_check_rotation(poses):
    """first_non_rotation accepts what rotations.check_rotation accepts and finds the first matrix it refuses."""
    from rss6_pin.kinematics.rotations import ORTHONORMAL_TOL, check_rotation

    _, r = poses
    assert kernels.first_non_rotation(r, ORTHONORMAL_TOL) == -1
    check_rotation(r)  # the reference accepts them too
    for bad_entry in (1e-8, np.nan, np.inf):
        bent = r[:5].copy()
        bent[3, 0, 1] += bad_entry
        assert kernels.first_non_rotation(bent, ORTHONORMAL_TOL) == 3
        with pytest.raises(InvalidInputError):
            check_rotation(bent)
    mirrored = r[:2].copy()
    mirrored[1] = -mirrored[1]  # orthogonal, det −1
    assert kernels.first_non_rotation(mirrored, ORTHONORMAL_TOL) == 1
    within = r[:1] + 1e-12  # inside the tolerance: accepted by both
    assert kernels.first_non_rotation(within, ORTHONORMAL_TOL) == -1
    check_rotation(within)


def test_all_finite_matches_numpy(poses):
    p, _ = poses
    assert kernels.all_finite(p)
    for bad in (np.nan, np.inf, -np.inf):
        q = p.copy()
        q[7, 1] = bad
        assert not kernels.all_finite(q) and not np.all(np.isfinite(q))


def test_smallest_abs_matches_numpy(design, poses):
    p, r = poses
    jq = kernels.jacobians(design, p, r)[2]
    assert kernels.smallest_abs(jq) == np.min(np.abs(jq))
    jq[3, 2] = np.nan
    assert np.isnan(kernels.smallest_abs(jq)) and np.isnan(np.min(np.abs(jq)))


@pytest.mark.parametrize("variant", ["paper", "consistent"])
def test_decoupled_terms_match_the_decoupled_model(design, poses, variant):
    """Every state-dependent term of DecoupledModel.evaluate (M̂, N̂, C, G, J⁻¹, d/dt J⁻¹, K, ξ) to rounding."""
    from rss6_pin.dynamics.decoupled import DecoupledModel

    p, r = poses
    p, r = p[:50], r[:50]
    theta = kinematics.inverse_kinematics(design, p, r)
    theta_dot = np.random.default_rng(11).uniform(-2.0, 2.0, theta.shape)  # [rad/s]
    model = DecoupledModel(design, variant)
    reference = model.evaluate(theta, theta_dot, pose=(p, r), engine="numpy")
    terms = decoupled_kernels.decoupled_terms(model, theta, theta_dot, p, r)
    for name, value in terms.items():
        assert _relative_error(value, getattr(reference, name)) <= ROUNDING, name


@pytest.mark.parametrize("variant", ["paper", "consistent"])
def test_measured_model_is_fk_then_the_decoupled_model(design, poses, variant):
    """The SMC period's fused call: FK warm-started a few mm and mrad away, then M̂ and N̂ there, equal to the NumPy
    model evaluated with its own (NumPy) forward kinematics, and the pose to FK's tolerance."""
    from rss6_pin.dynamics.decoupled import DecoupledModel
    from rss6_pin.kinematics.rotations import exp_so3

    p, r = poses
    model = DecoupledModel(design, variant)
    rng = np.random.default_rng(5)
    for k in range(5):
        theta = kinematics.inverse_kinematics(design, p[k], r[k])
        theta_dot = rng.uniform(-2.0, 2.0, 6)
        start_p, start_r = p[k] + rng.uniform(-3e-3, 3e-3, 3), exp_so3(rng.uniform(-3e-3, 3e-3, 3)) @ r[k]
        mass, bias, position, rotation = decoupled_kernels.measured_model(model, theta, theta_dot, start_p, start_r,
                                                                          1e-12)
        reference = model.evaluate(theta, theta_dot, engine="numpy")
        assert _relative_error(mass, reference.mass_matrix) <= ROUNDING
        assert _relative_error(bias, reference.bias) <= ROUNDING
        np.testing.assert_allclose(position, p[k], atol=1e-10)
        np.testing.assert_allclose(rotation, r[k], atol=1e-9)


@pytest.mark.parametrize("swing_rad", [(0, 0, 0, 0, 0, 2.5), (2, -2, 2, -2, 2, -2)])
def test_measured_model_raises_fk_errors_as_forward_kinematics(design, swing_rad):
    """Input links swung from home until FK from home fails (no convergence in 30 steps; another assembly mode):
    the fused call raises forward kinematics' error, with its message."""
    from rss6_pin import ConvergenceError, home_pose
    from rss6_pin.dynamics.decoupled import DecoupledModel

    home_p, home_r = home_pose(design)
    theta = kinematics.inverse_kinematics(design, home_p, home_r) + np.array(swing_rad, dtype=float)
    with pytest.raises(ConvergenceError) as alone:
        kernels.forward_kinematics(design, theta[None], home_p, home_r, 1e-12, single=True)
    with pytest.raises(ConvergenceError) as fused:
        decoupled_kernels.measured_model(DecoupledModel(design), theta, np.zeros(6), home_p, home_r, 1e-12)
    assert type(fused.value) is type(alone.value) and str(fused.value) == str(alone.value)


def test_decoupled_terms_refuse_a_type_one_pose_as_the_model_does():
    """At a pose where leg 6's input link and coupler align (Γ₆ = 0, found by bisection along x from home), the
    compiled decoupled model, alone and after FK, raises the reference's SingularPoseError (the SMC's fallback
    catches exactly that)."""
    from rss6_pin import Design, SingularPoseError, gamma, home_pose, inverse_kinematics
    from rss6_pin.dynamics.decoupled import DecoupledModel

    design = Design.paper()
    home_p, home_r = home_pose(design)
    along_x = np.array([1.0, 0.0, 0.0])
    inside, outside = 0.0, 0.5
    for _ in range(200):
        middle = 0.5 * (inside + outside)
        reachable = gamma(design, home_p + middle * along_x, home_r).min() > 0
        inside, outside = (middle, outside) if reachable else (inside, middle)
    position = home_p + inside * along_x
    theta = inverse_kinematics(design, position, home_r)[None]
    model = DecoupledModel(design)
    with pytest.raises(SingularPoseError, match="type I") as reference:
        model.evaluate(theta, np.zeros((1, 6)), (position[None], home_r[None]), engine="numpy")
    with pytest.raises(SingularPoseError, match="type I") as compiled:
        decoupled_kernels.decoupled_terms(model, theta, np.zeros((1, 6)), position[None], home_r[None])
    assert str(compiled.value) == str(reference.value)
    with pytest.raises(SingularPoseError, match="type I") as fused:  # the SMC period's call, warm-started there
        decoupled_kernels.measured_model(model, theta[0], np.zeros(6), position, home_r, 1e-9)
    assert str(fused.value) == str(reference.value)


@pytest.mark.parametrize("given_pose", [True, False])
def test_decoupled_model_engines_agree_field_by_field(design, poses, given_pose):
    """DecoupledModel.evaluate on its compiled default and on the NumPy reference: every field to rounding, for a
    batch and for one state, with the pose given or found by forward kinematics."""
    from rss6_pin.dynamics.decoupled import DecoupledModel

    p, r = poses
    p, r = p[:20], r[:20]
    theta = kinematics.inverse_kinematics(design, p, r, engine="numpy")
    theta_dot = np.random.default_rng(12).uniform(-2.0, 2.0, theta.shape)
    model = DecoupledModel(design, "consistent")
    for args in ((theta, theta_dot, (p, r)), (theta[3], theta_dot[3], (p[3], r[3]))):
        pose = args[2] if given_pose else None
        compiled, reference = (model.evaluate(args[0], args[1], pose, engine=e) for e in ("numba", "numpy"))
        for name in reference._fields:
            value, expected = getattr(compiled, name), getattr(reference, name)
            assert np.shape(value) == np.shape(expected), name
            if name == "closure_residual_m":  # both are rounding (~1e-17 m) of a pose that closes: no relative scale
                assert np.abs(np.asarray(value) - expected).max() <= 1e-15
            else:
                assert _relative_error(np.asarray(value), np.asarray(expected)) <= ROUNDING, name
