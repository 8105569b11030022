"""The capability maps: the largest tilt and torsion against the core's IK pose by pose, the transmission against
finite differences of the IK.

References: ``gamma`` (Eq. 4, the single-pose NumPy path) and the NumPy reference of the limit margins
(``limits_at_pose``) at every scanned orientation; J_v by central differences of ``inverse_kinematics``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rss6_pin import Design
from rss6_pin.analysis.sweeps import capability as cap
from rss6_pin.kinematics.limits import JointLimits, limits_at_pose
from rss6_pin.kinematics.position import gamma, home_pose, inverse_kinematics
from rss6_pin.kinematics.rotations import exp_so3, rpy

DESIGN = Design.paper()
HOME = home_pose(DESIGN)[0]
#: Home, two positions inside the workspace and one out of it (offsets from home, m).
POSITIONS = HOME + np.array([[0.0, 0.0, 0.0], [0.01, -0.01, 0.02], [-0.015, 0.01, 0.03], [0.25, 0.0, 0.0]])


def _admissible(position: np.ndarray, rotation: np.ndarray, limits: JointLimits | None) -> bool:
    """One pose, by the single-pose NumPy paths: every Γ_i ≥ 0 and, given limits, every margin > 0."""
    if np.any(gamma(DESIGN, position.tolist(), rotation.tolist()) < 0):
        return False
    if limits is None:
        return True
    theta = inverse_kinematics(DESIGN, position.tolist(), rotation.tolist(), engine="numpy")
    return limits_at_pose(DESIGN, limits, position, rotation, theta).admissible


def _tilt(angle: float, k: int) -> np.ndarray:
    phi = 2 * math.pi * k / cap.AZIMUTHS
    return exp_so3(angle * np.array([math.cos(phi), math.sin(phi), 0.0]))


@pytest.mark.parametrize("limits", [None, JointLimits()], ids=["gamma only", "joint limits"])
def test_the_largest_tilt_and_torsion_hold_up_to_the_angle_and_fail_one_step_beyond(limits) -> None:
    found = cap.capability_chunk(DESIGN, limits, np.eye(3), POSITIONS)
    assert np.all(np.isnan([found[name][3] for name in cap.COLUMNS]))  # out of reach: no map value
    step = cap.ANGLE_STEP_RAD
    for p, tilt, torsion in zip(POSITIONS[:3], found["max_tilt_rad"][:3], found["max_torsion_rad"][:3], strict=True):
        assert 0.0 < tilt < cap.MAX_ANGLE_RAD and 0.0 < torsion < cap.MAX_ANGLE_RAD
        angles = np.arange(0.0, tilt + step / 2, step)
        assert all(_admissible(p, _tilt(a, k), limits) for a in angles for k in range(cap.AZIMUTHS))
        assert not all(_admissible(p, _tilt(tilt + step, k), limits) for k in range(cap.AZIMUTHS))
        assert all(_admissible(p, rpy(0.0, 0.0, s * a), limits) for a in np.arange(0.0, torsion + step / 2, step)
                   for s in (1, -1))
        assert not all(_admissible(p, rpy(0.0, 0.0, s * (torsion + step)), limits) for s in (1, -1))


def test_the_transmission_is_the_singular_values_of_the_ik_derivative() -> None:
    """1/σ of J_v are the platform speeds per unit motor rate, σ the forces per unit torque (power balance); J_v by
    central differences of the IK (h = 1e-6 m, truncation ~1e-12)."""
    found = cap.capability_chunk(DESIGN, None, np.eye(3), POSITIONS[:3])
    h = 1e-6
    for n, p in enumerate(POSITIONS[:3]):
        columns = [(inverse_kinematics(DESIGN, (p + h * e).tolist(), np.eye(3).tolist(), engine="numpy")
                    - inverse_kinematics(DESIGN, (p - h * e).tolist(), np.eye(3).tolist(), engine="numpy")) / (2 * h)
                   for e in np.eye(3)]
        sigma = np.linalg.svd(np.stack(columns, axis=1), compute_uv=False)
        np.testing.assert_allclose([found["force_gain_max_n_per_nm"][n], found["force_gain_min_n_per_nm"][n]],
                                   sigma[[0, -1]], rtol=1e-7)
        np.testing.assert_allclose([found["speed_gain_min_m_per_rad"][n], found["speed_gain_max_m_per_rad"][n]],
                                   1.0 / sigma[[0, -1]], rtol=1e-7)


def test_largest_angle_reads_the_first_failure_of_every_scan() -> None:
    flags = np.array([[[1, 1, 1, 0, 1], [1, 1, 1, 1, 1]],   # the first scan fails at step 3: 2 steps hold
                      [[0, 1, 1, 1, 1], [1, 1, 1, 1, 1]],   # angle 0 fails: not admissible
                      [[1, 1, 1, 1, 1], [1, 1, 1, 1, 1]]], dtype=bool)  # every step holds
    np.testing.assert_allclose(cap.largest_angle(flags), [2 * cap.ANGLE_STEP_RAD, np.nan, 4 * cap.ANGLE_STEP_RAD])
