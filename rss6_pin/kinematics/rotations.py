"""Rotation matrices: the conventions of SPEC, checks, the SO(3) exp/log maps, quaternions, and the NumPy 3-vector
cross product and its matrix (the compiled cross product is :func:`rss6_pin._jit.cross`).

All functions broadcast: scalar angles give a (3, 3) matrix, arrays of N angles
give an (N, 3, 3) stack.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array, numeric
from rss6_pin.errors import InvalidInputError

ORTHONORMAL_TOL = 1e-9


def _rot(axis: int, angle_rad: ArrayLike, field: str = "angle_rad") -> np.ndarray:
    a = finite_array(field, angle_rad)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((*a.shape, 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic: x→(y, z), y→(z, x), z→(x, y)
    out[..., axis, axis] = 1.0
    out[..., i, i] = c
    out[..., j, j] = c
    out[..., j, i] = s
    out[..., i, j] = -s
    return out


def rot_x(angle_rad: ArrayLike) -> np.ndarray:
    """Rotation about the x axis by ``angle_rad``."""
    return _rot(0, angle_rad)


def rot_y(angle_rad: ArrayLike) -> np.ndarray:
    """Rotation about the y axis by ``angle_rad``."""
    return _rot(1, angle_rad)


def rot_z(angle_rad: ArrayLike) -> np.ndarray:
    """Rotation about the z axis by ``angle_rad``."""
    return _rot(2, angle_rad)


def rpy(roll_rad: ArrayLike, pitch_rad: ArrayLike, yaw_rad: ArrayLike = 0.0) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): the experiments' "φ around x, θ around y" (SPEC)."""
    return _rot(2, yaw_rad, "yaw_rad") @ _rot(1, pitch_rad, "pitch_rad") @ _rot(0, roll_rad, "roll_rad")


def zyz(phi_rad: ArrayLike, theta_rad: ArrayLike, psi_rad: ArrayLike) -> np.ndarray:
    """R = Rz(φ) Ry(θ) Rz(ψ): the Z-Y-Z Euler matrix of Table I (SPEC fixes its (3,1) entry)."""
    return _rot(2, phi_rad, "phi_rad") @ _rot(1, theta_rad, "theta_rad") @ _rot(2, psi_rad, "psi_rad")


def rpy_from_matrix(rotation: ArrayLike) -> np.ndarray:
    """Roll, pitch, yaw [rad] of R = Rz(yaw) Ry(pitch) Rx(roll), shape (..., 3)."""
    r = np.asarray(rotation, dtype=float)
    roll = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    pitch = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0


def cross(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """a × b over the last axis (broadcast); ``np.cross`` without its per-call overhead on small stacks."""
    return np.einsum("ijk,...j,...k->...i", _LEVI_CIVITA, a, b)


def skew(vector: ArrayLike) -> np.ndarray:
    """The cross-product matrix [w]× of vectors of shape (..., 3)."""
    w = np.asarray(vector, dtype=float)
    out = np.zeros((*w.shape, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def exp_so3(rotation_vector: ArrayLike) -> np.ndarray:
    """Rodrigues' formula: the rotation by |w| about w, for w of shape (..., 3).

    R = (1 − b|w|²) I + a [w]× + b w wᵀ with a = sin|w|/|w|, b = (1 − cos|w|)/|w|² (series near 0).
    """
    w = finite_array("rotation_vector", rotation_vector)
    if w.ndim == 0 or w.shape[-1] != 3:
        raise InvalidInputError("rotation_vector", w.shape, "must have shape (..., 3)")
    largest = np.abs(w).max(initial=0.0)
    if largest > 1e100:  # |w|² would overflow: the same rotation by the angle modulo 2π
        scale = np.max(np.abs(w), axis=-1, keepdims=True)
        angle = scale * np.linalg.norm(w / np.where(scale > 0, scale, 1.0), axis=-1, keepdims=True)
        w = w / np.where(angle > 0, angle, 1.0) * np.fmod(angle, 2 * np.pi)
    angle2 = np.einsum("...i,...i->...", w, w)[..., None, None]
    angle = np.sqrt(angle2)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    return ((1.0 - b * angle2) * np.eye(3) - a * np.einsum("ijk,...k->...ij", _LEVI_CIVITA, w)
            + b * w[..., :, None] * w[..., None, :])


def from_quaternion(quaternion_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) in Pinocchio's (x, y, z, w) order, normalised first."""
    q = np.asarray(quaternion_xyzw, dtype=float)
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def log_so3(rotation: ArrayLike) -> np.ndarray:
    """Rotation vector w with exp_so3(w) = R and |w| ≤ π, for R of shape (..., 3, 3).

    The angle comes from atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2), accurate over [0, π]; near π,
    where R − Rᵀ vanishes, the axis is read from the symmetric part R + Rᵀ − (tr R − 1) I = 2(1 − cos) n nᵀ.
    """
    r = finite_array("rotation", rotation)
    if r.ndim < 2 or r.shape[-2:] != (3, 3):
        raise InvalidInputError("rotation", r.shape, "must have shape (..., 3, 3)")
    vee = np.stack(
        [r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]],
        axis=-1,
    )
    trace = np.trace(r, axis1=-2, axis2=-1)
    sin2 = np.linalg.norm(vee, axis=-1)  # 2 sin(angle)
    angle = np.arctan2(sin2, trace - 1.0)
    small = angle < 1e-4
    factor = np.where(small, 0.5 + angle**2 / 12.0, angle / np.where(sin2 > 0, sin2, 1.0))
    w = factor[..., None] * vee
    near_pi = angle > np.pi - 1e-3
    if np.any(near_pi):
        sym = r + np.swapaxes(r, -1, -2) - (trace - 1.0)[..., None, None] * np.eye(3)
        column = np.argmax(np.diagonal(sym, axis1=-2, axis2=-1), axis=-1)
        axis = np.take_along_axis(sym, column[..., None, None], axis=-1)[..., 0]
        axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
        sign = np.where(np.sum(axis * vee, axis=-1) < 0, -1.0, 1.0)
        w = np.where(near_pi[..., None], (sign * angle)[..., None] * axis, w)
    return w


def check_rotation(rotation: ArrayLike, field: str = "rotation") -> np.ndarray:
    """Return ``rotation`` as a float array after checking it is in SO(3).

    Raises
    ------
    InvalidInputError
        If the shape is not (3, 3) or (N, 3, 3), an entry is not finite, or
        ‖RᵀR − I‖ or |det R − 1| exceeds ``ORTHONORMAL_TOL``.
    """
    r = numeric(field, rotation)
    if r.ndim not in (2, 3) or r.shape[-2:] != (3, 3):
        raise InvalidInputError(field, r.shape, "must have shape (3, 3) or (N, 3, 3)")
    if r.size == 0:
        return r  # an empty batch (a sweep's chunk with nothing left to check): nothing to refuse
    with np.errstate(invalid="ignore", over="ignore"):  # NaN/inf input fails the test below, then is named
        gram = np.swapaxes(r, -1, -2) @ r - np.eye(3)
        det = np.einsum("ijk,...i,...j,...k->...", _LEVI_CIVITA, r[..., 0, :], r[..., 1, :], r[..., 2, :])
        det_error = np.abs(det - 1.0)
    if np.abs(gram).max() <= ORTHONORMAL_TOL and det_error.max() <= ORTHONORMAL_TOL:
        return r  # the common case in one test (NaN fails it)
    if not np.all(np.isfinite(r)):
        raise InvalidInputError(field, "NaN/inf", "every entry must be finite")
    error = np.max(np.abs(gram), axis=(-2, -1))
    bad = np.flatnonzero(np.atleast_1d((error > ORTHONORMAL_TOL) | (det_error > ORTHONORMAL_TOL)))
    if bad.size:
        k = int(bad[0])
        worst = float(np.atleast_1d(np.maximum(error, det_error))[k])
        where = f"{field}[{k}]" if r.ndim == 3 else field
        raise InvalidInputError(
            where, f"‖RᵀR − I‖ or |det R − 1| = {worst:.3g}",
            f"is not a rotation (limit {ORTHONORMAL_TOL:g})",
        )
    return r
