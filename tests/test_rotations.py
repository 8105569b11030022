"""Rotation conventions of SPEC (rpy, Z-Y-Z), the SO(3) exp/log maps and check_rotation.

References are independent of the code under test: elementary matrices written out
here in their textbook right-handed form, SciPy's ``Rotation`` and, where available,
Pinocchio's ``rpy`` module (SPEC names Pinocchio's convention).

Tolerances: a matrix built from the same cos/sin values in another order differs
only by rounding of a few products of numbers ≤ 1, so 1e-14 is ample (eps = 2.2e-16).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rss6_pin import InvalidInputError
from rss6_pin.kinematics.rotations import (
    check_rotation,
    exp_so3,
    from_quaternion,
    log_so3,
    rot_x,
    rot_y,
    rot_z,
    rpy,
    rpy_from_matrix,
    zyz,
)

#: Rounding of products/sums of a few numbers ≤ 1 (see module docstring).
MATRIX_TOL = 1e-14


# ------------------------------------------------------------ textbook references
def ref_rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ref_ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def ref_rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def random_angles(seed: int, n: int, low: float = -np.pi, high: float = np.pi) -> np.ndarray:
    return np.random.default_rng(seed).uniform(low, high, (n, 3))


# ------------------------------------------------------------ elementary rotations
@pytest.mark.parametrize(
    ("func", "ref", "axis"),
    [(rot_x, ref_rx, 0), (rot_y, ref_ry, 1), (rot_z, ref_rz, 2)],
    ids=["rot_x", "rot_y", "rot_z"],
)
def test_elementary_rotation_is_right_handed(func, ref, axis):
    """rot_k(a) is the right-handed rotation by a about axis k: the textbook matrix and exp(a e_k)."""
    for a in np.random.default_rng(1).uniform(-np.pi, np.pi, 20):
        np.testing.assert_allclose(func(a), ref(a), atol=MATRIX_TOL)
        np.testing.assert_allclose(func(a), exp_so3(a * np.eye(3)[axis]), atol=MATRIX_TOL)


def test_quarter_turns_follow_right_hand_rule():
    """+90° about x takes y to z, about y takes z to x, about z takes x to y (cyclic order)."""
    ex, ey, ez = np.eye(3)
    np.testing.assert_allclose(rot_x(np.pi / 2) @ ey, ez, atol=MATRIX_TOL)
    np.testing.assert_allclose(rot_y(np.pi / 2) @ ez, ex, atol=MATRIX_TOL)
    np.testing.assert_allclose(rot_z(np.pi / 2) @ ex, ey, atol=MATRIX_TOL)


# ---------------------------------------------------------------------- rpy, zyz
def test_rpy_is_rz_ry_rx():
    """rpy(roll, pitch, yaw) = Rz(yaw) Ry(pitch) Rx(roll) (SPEC), from textbook matrices."""
    for roll, pitch, yaw in random_angles(2, 20):
        expected = ref_rz(yaw) @ ref_ry(pitch) @ ref_rx(roll)
        np.testing.assert_allclose(rpy(roll, pitch, yaw), expected, atol=MATRIX_TOL)


def test_rpy_matches_scipy_extrinsic_xyz():
    """SciPy's extrinsic 'xyz' Euler angles are the same roll-pitch-yaw convention."""
    angles = random_angles(3, 50)
    expected = Rotation.from_euler("xyz", angles).as_matrix()
    np.testing.assert_allclose(rpy(angles[:, 0], angles[:, 1], angles[:, 2]), expected, atol=MATRIX_TOL)


def test_rpy_matches_pinocchio():
    """SPEC says the experiments use Pinocchio's rpy convention: compare with pin.rpy.rpyToMatrix."""
    pin = pytest.importorskip("pinocchio")
    for roll, pitch, yaw in random_angles(4, 20):
        np.testing.assert_allclose(rpy(roll, pitch, yaw), pin.rpy.rpyToMatrix(roll, pitch, yaw),
                                   atol=MATRIX_TOL)


def test_rpy_default_yaw_is_zero():
    """The experiments' "φ around x, θ around y" has yaw = 0 by default."""
    np.testing.assert_array_equal(rpy(0.2, -0.1), rpy(0.2, -0.1, 0.0))


def test_zyz_is_rz_ry_rz():
    """zyz(φ, θ, ψ) = Rz(φ) Ry(θ) Rz(ψ) (SPEC), from textbook matrices and SciPy intrinsic 'ZYZ'."""
    angles = random_angles(5, 20)
    for phi, theta, psi in angles:
        np.testing.assert_allclose(zyz(phi, theta, psi), ref_rz(phi) @ ref_ry(theta) @ ref_rz(psi),
                                   atol=MATRIX_TOL)
    np.testing.assert_allclose(zyz(*angles.T), Rotation.from_euler("ZYZ", angles).as_matrix(),
                               atol=MATRIX_TOL)


def table_one_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Table I's orientation matrix, entry by entry, with SPEC's fix (3,1) = −sθcψ."""
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.array([
        [cf * ct * cp - sf * sp, -cf * ct * sp - sf * cp, cf * st],
        [sf * ct * cp + cf * sp, -sf * ct * sp + cf * cp, sf * st],
        [-st * cp, st * sp, ct],
    ])


def test_zyz_matches_table_one_entries():
    """Every entry of zyz equals the entry printed in Table I (with SPEC's fixed (3,1))."""
    for phi, theta, psi in random_angles(6, 20):
        np.testing.assert_allclose(zyz(phi, theta, psi), table_one_matrix(phi, theta, psi), atol=MATRIX_TOL)


def test_table_one_misprint_is_really_a_misprint():
    """The printed (3,1) entry −sφcψ would not give an orthonormal matrix: SPEC's fix is needed."""
    phi, theta, psi = 0.7, 0.4, -0.3
    printed = table_one_matrix(phi, theta, psi)
    printed[2, 0] = -np.sin(phi) * np.cos(psi)
    assert np.abs(printed.T @ printed - np.eye(3)).max() > 1e-2
    fixed = table_one_matrix(phi, theta, psi)
    np.testing.assert_allclose(fixed.T @ fixed, np.eye(3), atol=MATRIX_TOL)


def test_angle_arrays_broadcast_to_stacks():
    """Scalar angles give (3, 3); arrays of N angles give (N, 3, 3) equal to the one-by-one results."""
    angles = random_angles(7, 5)
    assert rpy(0.1, 0.2, 0.3).shape == (3, 3)
    stack = rpy(angles[:, 0], angles[:, 1], angles[:, 2])
    assert stack.shape == (5, 3, 3)
    for k, (roll, pitch, yaw) in enumerate(angles):
        np.testing.assert_array_equal(stack[k], rpy(roll, pitch, yaw))
    assert zyz(*angles.T).shape == (5, 3, 3)


# ---------------------------------------------------------------------- rpy_from_matrix
def test_rpy_from_matrix_reads_textbook_rpy():
    """rpy_from_matrix recovers (roll, pitch, yaw) of Rz Ry Rx built from textbook matrices.

    |pitch| < π/2 − 0.1 keeps away from gimbal lock, where the angles are not unique;
    there the result is good to ~eps / cos(pitch) ≲ 1e-14.  Tolerance 1e-12.
    """
    for roll, pitch, yaw in random_angles(8, 50) * np.array([1.0, (np.pi / 2 - 0.1) / np.pi, 1.0]):
        got = rpy_from_matrix(ref_rz(yaw) @ ref_ry(pitch) @ ref_rx(roll))
        np.testing.assert_allclose(got, [roll, pitch, yaw], atol=1e-12)


def test_rpy_from_matrix_inverts_rpy():
    """rpy_from_matrix(rpy(r, p, y)) = (r, p, y) away from gimbal lock (tolerance as above, 1e-12)."""
    angles = random_angles(9, 50) * np.array([1.0, (np.pi / 2 - 0.1) / np.pi, 1.0])
    got = rpy_from_matrix(rpy(angles[:, 0], angles[:, 1], angles[:, 2]))
    np.testing.assert_allclose(got, angles, atol=1e-12)


def test_rpy_of_rpy_from_matrix_reproduces_any_rotation():
    """For any rotation R (SciPy, random), rpy(*rpy_from_matrix(R)) = R (1e-12: see above)."""
    rotations = Rotation.random(50, random_state=np.random.default_rng(10)).as_matrix()
    angles = rpy_from_matrix(rotations)
    np.testing.assert_allclose(rpy(angles[:, 0], angles[:, 1], angles[:, 2]), rotations, atol=1e-12)


# ---------------------------------------------------------------------- exp / log
def test_exp_so3_matches_scipy_rotvec():
    """Rodrigues' formula against SciPy, for |w| from 1e-12 (small-angle series) to 3 rad."""
    rng = np.random.default_rng(11)
    axes = rng.normal(size=(60, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    w = axes * np.geomspace(1e-12, 3.0, 60)[:, None]
    np.testing.assert_allclose(exp_so3(w), Rotation.from_rotvec(w).as_matrix(), atol=MATRIX_TOL)


def test_log_so3_inverts_exp_so3():
    """log(exp(w)) = w for |w| ∈ [1e-12, 3] rad.

    Tolerance: the vee of R − Rᵀ is 2 sin|w| · axis with rounding ~eps, so w is good
    to ~eps |w| / sin|w| ≤ 1e-15 · 21 at 3 rad; 1e-12 absolute covers it with margin.
    """
    rng = np.random.default_rng(12)
    axes = rng.normal(size=(60, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    w = axes * np.geomspace(1e-12, 3.0, 60)[:, None]
    np.testing.assert_allclose(log_so3(exp_so3(w)), w, atol=1e-12)


def test_exp_so3_of_log_so3_is_identity_on_rotations():
    """exp(log(R)) = R for random rotations (SciPy), away from angle π (same tolerance, 1e-12)."""
    rotations = Rotation.random(100, random_state=np.random.default_rng(13))
    rotations = rotations[rotations.magnitude() < 3.0].as_matrix()
    np.testing.assert_allclose(exp_so3(log_so3(rotations)), rotations, atol=1e-12)


@pytest.mark.parametrize("gap", [1e-4, 1e-6, 1e-7, 1e-9])
def test_log_so3_near_pi(gap):
    """log(R) for a rotation by π − gap (inside the documented |w| < π) must still invert exp.

    A vee-only formula loses ~eps / gap relative accuracy there; a correct log (using the
    symmetric part of R near π) keeps exp(log R) = R to ~1e-8.  Tolerance 1e-6 is generous.
    """
    w = (np.pi - gap) * np.array([1.0, 0.0, 0.0])
    rotation = exp_so3(w)
    np.testing.assert_allclose(exp_so3(log_so3(rotation)), rotation, atol=1e-6)
    np.testing.assert_allclose(log_so3(rotation), w, atol=1e-6)


# ---------------------------------------------------------------------- check_rotation
def test_check_rotation_accepts_rotations():
    """A rotation and a stack of rotations come back unchanged as float arrays."""
    single = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    stack = Rotation.random(4, random_state=np.random.default_rng(14)).as_matrix()
    np.testing.assert_array_equal(check_rotation(single), single)
    np.testing.assert_array_equal(check_rotation(stack), stack)
    assert check_rotation(np.eye(3, dtype=int)).dtype == float


def test_check_rotation_refuses_non_orthonormal():
    """1.01 I is not orthonormal: InvalidInputError naming the field and the limit."""
    with pytest.raises(InvalidInputError, match="not a rotation") as info:
        check_rotation(1.01 * np.eye(3), field="target_rotation")
    assert info.value.field == "target_rotation"
    assert "target_rotation" in str(info.value)
    assert "limit" in str(info.value)


def test_check_rotation_refuses_reflection():
    """diag(1, 1, −1) is orthonormal but has det −1: not a rotation."""
    with pytest.raises(InvalidInputError, match="not a rotation") as info:
        check_rotation(np.diag([1.0, 1.0, -1.0]))
    assert "rotation" in str(info.value)


def test_check_rotation_names_the_bad_matrix_of_a_stack():
    """In a stack, the message names the index of the first bad matrix."""
    stack = np.stack([np.eye(3), np.eye(3), 1.1 * np.eye(3), np.eye(3)])
    with pytest.raises(InvalidInputError) as info:
        check_rotation(stack)
    assert info.value.field == "rotation[2]"
    assert "rotation[2]" in str(info.value)


@pytest.mark.parametrize("shape", [(3,), (3, 4), (2, 2), (2, 2, 3, 3)])
def test_check_rotation_refuses_wrong_shape(shape):
    """Shapes other than (3, 3) and (N, 3, 3) are refused, the message giving the shape."""
    with pytest.raises(InvalidInputError, match="shape") as info:
        check_rotation(np.zeros(shape), field="R")
    assert info.value.field == "R"
    assert str(shape) in str(info.value)


@pytest.mark.parametrize("bad", [np.nan, np.inf], ids=["nan", "inf"])
def test_check_rotation_refuses_non_finite(bad):
    """A NaN or inf entry is refused with a message naming the field."""
    rotation = np.eye(3)
    rotation[1, 2] = bad
    with pytest.raises(InvalidInputError, match="finite") as info:
        check_rotation(rotation, field="rotation")
    assert "rotation" in str(info.value)


def test_from_quaternion_is_pinocchios_conversion_and_normalises():
    """Stacks of quaternions (x, y, z, w), scaled away from unit length, give Pinocchio's rotation matrices."""
    import pinocchio as pin

    rng = np.random.default_rng(2)
    quaternions = rng.normal(size=(20, 4)) * rng.uniform(0.5, 2.0, (20, 1))
    expected = [pin.Quaternion(q).normalized().toRotationMatrix() for q in quaternions]
    np.testing.assert_allclose(from_quaternion(quaternions), expected, atol=1e-15)
    np.testing.assert_allclose(from_quaternion(quaternions[3]), expected[3], atol=1e-15)
