"""The exact boundary of rss6_pin.kinematics.boundary against computations written another way.

- the ranges through home against SPEC's figures and against a scalar bisection on ``inverse_kinematics``'s own
  refusal (UnreachablePoseError), written here;
- the inscribed ball against a constrained minimisation of the distance to the Γ_i = 0 surfaces (SLSQP from many
  starts), and both ball and cube against dense samples of their volume and surface;
- the limits' effect on the ranges (the A_i cones stop the platform's rise), and bad input.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from rss6_pin import Design, UnreachablePoseError, gamma, home_pose, inverse_kinematics
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics import boundary
from rss6_pin.kinematics.limits import JointLimits

#: The ray search's bisection stops at 1e-9 m; two bisections of the same boundary agree to twice that.
BOUNDARY_TOL_M = 2e-9
#: |Γ_i| where a ray's bisection stops: 1e-9 m times |∇Γ_i| (below about 1 m for this design's 0.1-0.4 m
#: lengths), with a factor 10 of margin [m²].
GAMMA_AT_BOUNDARY_M2 = 1e-8
#: The ball's and cube's nearest direction is polished to boundary.POLISH_RAD = 1e-5 rad: a cube touching at
#: its corner (a kink) holds its size to about that fraction, so its volume is checked at that much less.
SIZE_RTOL = 1e-5


@pytest.fixture(scope="module")
def paper_ranges(design):
    return boundary.ranges(design)


def test_ranges_through_home_are_specs(paper_ranges):
    """SPEC: at R = I about −59…+45 mm in x, −51…+45 mm in y and −33…+155 mm in z around home."""
    spec = {"x_m": (-59e-3, 45e-3), "y_m": (-51e-3, 45e-3), "z_m": (-33e-3, 155e-3)}
    for name, (low, high) in spec.items():
        got = getattr(paper_ranges, name)
        assert got[0] == pytest.approx(low, abs=1e-3) and got[1] == pytest.approx(high, abs=1e-3), name


def _bisect_ik(design: Design, direction: np.ndarray) -> float:
    """The first unreachable offset along ``direction`` from home, by IK's own refusal (march 1 mm, bisect)."""
    p, r = home_pose(design)

    def reachable(t: float) -> bool:
        try:
            inverse_kinematics(design, p + t * direction, r)
        except UnreachablePoseError:
            return False
        return True

    inside = 0.0
    while reachable(inside + 1e-3):
        inside += 1e-3
    outside = inside + 1e-3
    while outside - inside > 1e-10:
        mid = 0.5 * (inside + outside)
        inside, outside = (mid, outside) if reachable(mid) else (inside, mid)
    return inside


def test_ranges_through_home_equal_a_bisection_on_inverse_kinematics(design, paper_ranges):
    for k, name in enumerate(("x_m", "y_m", "z_m")):
        axis = np.eye(3)[k]
        low, high = getattr(paper_ranges, name)
        assert high == pytest.approx(_bisect_ik(design, axis), abs=BOUNDARY_TOL_M), name
        assert -low == pytest.approx(_bisect_ik(design, -axis), abs=BOUNDARY_TOL_M), name


def test_the_orientation_ranges_end_where_a_leg_stops_reaching(design, paper_ranges):
    p, r = home_pose(design)
    for k, name in enumerate(("roll_rad", "pitch_rad", "yaw_rad")):
        for t in getattr(paper_ranges, name):
            turn = boundary.exp_so3(np.eye(3)[k] * t) @ r
            just_in = boundary.exp_so3(np.eye(3)[k] * t * (1 - 1e-6)) @ r
            assert gamma(design, p, turn).min() < 1e-9, name
            assert gamma(design, p, just_in).min() >= 0.0, name


def _distance_to_unreachable(design: Design, centre: np.ndarray, rotation: np.ndarray, starts: int) -> float:
    """min |p − c| subject to min_i Γ_i(p) = 0, by SLSQP from points spread on a sphere around c."""
    best = math.inf
    for direction in boundary.fibonacci_directions(starts):
        result = minimize(lambda x: float((x - centre) @ (x - centre)), centre + 0.03 * direction, method="SLSQP",
                          constraints=[{"type": "eq", "fun": lambda x: gamma(design, x, rotation).min()}],
                          options={"ftol": 1e-14, "maxiter": 200})
        if result.success and abs(gamma(design, result.x, rotation).min()) < 1e-10:
            best = min(best, math.sqrt(result.fun))
    return best


def test_inscribed_ball_is_the_distance_to_the_nearest_unreachable_pose(design):
    p, r = home_pose(design)
    ball = boundary.inscribed_ball(design)
    assert ball.size_m == pytest.approx(_distance_to_unreachable(design, p, r, 12), rel=1e-6)
    touching = p + ball.size_m * ball.nearest_direction
    assert abs(gamma(design, touching, r).min()) < GAMMA_AT_BOUNDARY_M2  # on the boundary
    rng = np.random.default_rng(5)
    inside = rng.normal(size=(4000, 3))
    inside *= (ball.size_m * rng.uniform(0, 1, (4000, 1)) ** (1 / 3)) / np.linalg.norm(inside, axis=1)[:, None]
    assert gamma(design, p + inside, np.broadcast_to(r, (4000, 3, 3))).min() >= 0.0


def test_inscribed_cube_is_admissible_and_touches_the_boundary(design):
    p, r = home_pose(design)
    cube = boundary.inscribed_cube(design)
    grid = np.linspace(-1.0, 1.0, 21)
    u, v = np.meshgrid(grid, grid)
    faces = []
    for axis in range(3):
        for side in (-1.0, 1.0):
            face = np.zeros((u.size, 3))
            others = [a for a in range(3) if a != axis]
            face[:, axis], face[:, others[0]], face[:, others[1]] = side, u.ravel(), v.ravel()
            faces.append(face)
    surface = p + cube.size_m * (1 - SIZE_RTOL) * np.vstack(faces)
    assert gamma(design, surface, np.broadcast_to(r, (len(surface), 3, 3))).min() >= 0.0
    d = cube.nearest_direction
    touching = p + cube.size_m / np.abs(d).max() * d  # on the cube's surface, on the boundary
    assert abs(gamma(design, touching, r).min()) < GAMMA_AT_BOUNDARY_M2
    assert np.abs(touching - p).max() == pytest.approx(cube.size_m, rel=1e-12)


def test_the_joint_cones_stop_the_rise_of_the_platform(design, paper_ranges):
    limited = boundary.ranges(design, limits=JointLimits())
    assert limited.z_m[1] < paper_ranges.z_m[1] - 0.05
    p, r = home_pose(design)
    top = p + np.array([0.0, 0.0, limited.z_m[1]])
    assert boundary.admissible_mask(design, (top - np.array([0, 0, 1e-6]))[None], r[None], JointLimits())[0]
    assert not boundary.admissible_mask(design, (top + np.array([0, 0, 1e-6]))[None], r[None], JointLimits())[0]
    wide = JointLimits(cone_a_rad=math.pi, cone_b_rad=math.pi, theta_min_rad=-math.pi, theta_max_rad=math.pi)
    assert boundary.ranges(design, limits=wide).z_m[1] == pytest.approx(paper_ranges.z_m[1], abs=BOUNDARY_TOL_M)


def test_the_largest_ball_anywhere_is_at_least_the_ball_around_home(design):
    anywhere = boundary.largest_inscribed(design, "ball", directions=200)
    assert anywhere.size_m >= boundary.inscribed_ball(design).size_m
    touching = anywhere.centre_m + anywhere.size_m * anywhere.nearest_direction
    assert abs(gamma(design, touching, np.eye(3)).min()) < GAMMA_AT_BOUNDARY_M2


def test_bad_input_is_refused(design):
    p, r = home_pose(design)
    with pytest.raises(InvalidInputError, match="centre_m"):
        boundary.inscribed_ball(design, centre_m=p + np.array([0.5, 0, 0]))  # out of reach
    with pytest.raises(InvalidInputError, match="directions"):
        boundary.inscribed_ball(design, directions=3)
    with pytest.raises(InvalidInputError, match="kind"):
        boundary.largest_inscribed(design, "sphere")
    with pytest.raises(InvalidInputError, match="directions"):
        boundary.position_reach(design, p, r, np.zeros((2, 3)))
