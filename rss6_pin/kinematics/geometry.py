"""The fixed geometry of a design as arrays: motor points O_i, platform points b_i, track frames R_i, motor axes
z⁽ⁱ⁾, the home pose, and :class:`DesignArrays`, the same geometry as the compiled kernels read it.

Frames follow SPEC: world frame at the base centre, z up; track frame i with axes x⁽ⁱ⁾ (radial), y⁽ⁱ⁾ (up),
z⁽ⁱ⁾ (motor axis).  Every array is computed once per (hashable, frozen) design and is read-only.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from rss6_pin.design import Design, as_design

#: One design as the compiled kernels read it, by field name (a Numba record: a kernel call passes one array).
DESIGN_RECORD = np.dtype([
    ("base_points_m", np.float64, (6, 3)),  # O_i, world frame [m]
    ("platform_points_m", np.float64, (6, 3)),  # b_i, platform frame [m]
    ("track_rotations", np.float64, (6, 3, 3)),  # R_i, columns x⁽ⁱ⁾, y⁽ⁱ⁾, z⁽ⁱ⁾
    ("l1_m", np.float64),  # input-link length [m]
    ("l2_m", np.float64),  # coupler length [m]
])


def _cached_constant(function):
    """Cache a geometry function of the (hashable, frozen) design; its arrays are read-only."""

    @functools.lru_cache(maxsize=64)
    def cached(design: Design) -> np.ndarray:
        array = function(design)
        array.setflags(write=False)
        return array

    return functools.wraps(function)(cached)


@_cached_constant
def base_points(design: Design) -> np.ndarray:
    """Motor points O_i in the world frame [m], shape (6, 3)."""
    lb = np.asarray(design.lambda_b)
    return design.r_b * np.stack([np.cos(lb), np.sin(lb), np.zeros(6)], axis=1)


@_cached_constant
def platform_points(design: Design) -> np.ndarray:
    """Spherical-joint points b_i in the platform frame [m], shape (6, 3)."""
    lp = np.asarray(design.lambda_p)
    return design.r_p * np.stack([np.cos(lp), np.sin(lp), np.zeros(6)], axis=1)


@_cached_constant
def track_rotations(design: Design) -> np.ndarray:
    """Track-frame orientations R_i (columns x⁽ⁱ⁾, y⁽ⁱ⁾, z⁽ⁱ⁾), shape (6, 3, 3); SPEC."""
    lb = np.asarray(design.lambda_b)
    c, s, zero, one = np.cos(lb), np.sin(lb), np.zeros(6), np.ones(6)
    rows = [[c, zero, s], [s, zero, -c], [zero, one, zero]]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


@_cached_constant
def motor_axes(design: Design) -> np.ndarray:
    """Motor axes z⁽ⁱ⁾ = (sin λ_b,i, −cos λ_b,i, 0) in the world frame, shape (6, 3)."""
    return np.array(track_rotations(design)[:, :, 2])


def home_pose(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """The home pose (R = I, p = (0, 0, z_home)), at which every θ_i = 0 (SPEC)."""
    position, rotation = cached_home_pose(as_design(design))
    return position.copy(), rotation.copy()


@functools.lru_cache(maxsize=64)
def cached_home_pose(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """:func:`home_pose` as read-only arrays computed once per design (the start of forward kinematics)."""
    position, rotation = np.array([0.0, 0.0, design.z_home]), np.eye(3)
    position.setflags(write=False)
    rotation.setflags(write=False)
    return position, rotation


class DesignArrays(NamedTuple):
    """The geometry of a design as the compiled kernels read it (world frame, SI), built by :func:`design_arrays`.

    Nothing writes to its arrays.  They are writable all the same, as an unpickled copy is (a design sent to a
    worker process carries them), so that every process runs the one specialisation of each kernel.

    Attributes
    ----------
    record : ndarray (1,) of :data:`DESIGN_RECORD`
        O_i, b_i, R_i, l1 and l2 by name: the ``design`` argument of every kernel of
        :mod:`rss6_pin.kinematics.kernels`.
    packed : ndarray (6, 15)
        Per leg [O_i, b_i, R_i row-major], the rows the exact model's kernels index.
    l1_m, l2_m : float
        Input-link and coupler lengths [m].
    """

    record: np.ndarray
    packed: np.ndarray
    l1_m: float
    l2_m: float


def design_arrays(design: Design) -> DesignArrays:
    """The :class:`DesignArrays` of a design, computed once per design object and kept on it (as its hash is:
    a cache keyed by the design would hash and compare it on every one-pose call, a tenth of IK's time)."""
    arrays = design.__dict__.get("_kernel_arrays")
    if arrays is None:
        record = np.zeros(1, dtype=DESIGN_RECORD)
        record["base_points_m"] = base_points(design)
        record["platform_points_m"] = platform_points(design)
        record["track_rotations"] = track_rotations(design)
        record["l1_m"], record["l2_m"] = design.l1, design.l2
        packed = np.ascontiguousarray(np.concatenate(
            [base_points(design), platform_points(design), track_rotations(design).reshape(6, 9)], axis=1))
        arrays = DesignArrays(record, packed, float(design.l1), float(design.l2))
        object.__setattr__(design, "_kernel_arrays", arrays)
    return arrays
