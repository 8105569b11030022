"""Reference trajectories: exact derivatives against finite differences in time."""

from __future__ import annotations

import numpy as np
import pytest

from rss6_pin import Design, home_pose, inverse_kinematics
from rss6_pin.errors import InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics.rotations import log_so3
from rss6_pin.kinematics.trajectory import SineTrajectory, joint_reference, paper_trajectory

DESIGN = Design.paper()
#: Central differences with h = 1e-4 s on motions of ω ≤ 0.5 rad/s: truncation ~ (ωh)² ~ 1e-9, rounding ~ 1e-12/h.
H = 1e-4
TOL = 1e-8

MIXED = SineTrajectory((0.01, -0.02, 0.005), (0.05, -0.04, 0.03), 0.5)


@pytest.mark.parametrize("trajectory", [MIXED, paper_trajectory("I", "orientation")])
def test_twist_is_the_derivative_of_the_pose(trajectory):
    t = np.linspace(0.3, 9.0, 7)
    now, ahead, behind = (trajectory.sample(DESIGN, t + dt) for dt in (0.0, H, -H))
    np.testing.assert_allclose(now.twist[:, :3], (ahead.position - behind.position) / (2 * H), atol=TOL)
    omega = log_so3(ahead.rotation @ np.swapaxes(behind.rotation, 1, 2)) / (2 * H)
    np.testing.assert_allclose(now.twist[:, 3:], omega, atol=TOL)
    np.testing.assert_allclose(now.twist_dot, (ahead.twist - behind.twist) / (2 * H), atol=TOL)


def test_joint_reference_is_the_derivative_of_the_inverse_kinematics():
    t = np.linspace(0.1, 5.0, 6)
    ref = joint_reference(DESIGN, MIXED.sample(DESIGN, t))
    ahead = joint_reference(DESIGN, MIXED.sample(DESIGN, t + H))
    behind = joint_reference(DESIGN, MIXED.sample(DESIGN, t - H))
    np.testing.assert_allclose(ref.theta_dot, (ahead.theta_rad - behind.theta_rad) / (2 * H), atol=1e-7)
    np.testing.assert_allclose(ref.theta_ddot, (ahead.theta_dot - behind.theta_dot) / (2 * H), atol=1e-7)
    np.testing.assert_allclose(ref.theta_rad, inverse_kinematics(DESIGN, ref.poses.position, ref.poses.rotation))


@pytest.mark.parametrize("engine", ["numba", "numpy"])
def test_joint_reference_engines_agree_and_refuse_the_same_poses(engine):
    """The compiled path (default) equals the NumPy reference to rounding; both refuse an out-of-reach sample."""
    poses = MIXED.sample(DESIGN, np.linspace(0.0, 7.0, 50))
    ref, compiled = joint_reference(DESIGN, poses, engine="numpy"), joint_reference(DESIGN, poses)
    for name in ("theta_rad", "theta_dot", "theta_ddot"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(ref, name), rtol=1e-12, atol=1e-13)
    far = SineTrajectory((0.5, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0).sample(DESIGN, np.array([0.0, np.pi / 2]))
    with pytest.raises(UnreachablePoseError):
        joint_reference(DESIGN, far, engine=engine)


def test_paper_trajectories_start_at_home_and_have_the_papers_periods():
    for case, period in (("I", 20.0), ("II", 30.0)):
        for kind in ("translation", "orientation"):
            trajectory = paper_trajectory(case, kind)
            assert trajectory.period_s == pytest.approx(period)
            start = trajectory.sample(DESIGN, 0.0)
            np.testing.assert_allclose(start.position[0], home_pose(DESIGN)[0], atol=1e-15)
    quarter = paper_trajectory("I", "translation").sample(DESIGN, 5.0)
    np.testing.assert_allclose(quarter.position[0] - home_pose(DESIGN)[0], [0.03, 0.03, 0.0], atol=1e-15)


def test_bad_trajectories_are_refused():
    with pytest.raises(InvalidInputError, match="frequency_rad_s"):
        SineTrajectory(frequency_rad_s=-1.0)
    with pytest.raises(InvalidInputError, match="amplitude_position_m"):
        SineTrajectory((0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError, match="case"):
        paper_trajectory("III", "translation")
    with pytest.raises(InvalidInputError, match="kind"):
        paper_trajectory("I", "spiral")
