"""The physical limits of rss6_pin.kinematics.limits against computations written another way.

- the joints' tilts from the placements of the assembled Pinocchio model (frames ``input_link_i``, ``coupler_i``
  and ``platform`` after ``forwardKinematics``), the housings' axes read off the same model at home;
- the least distance between two segments against a fine brute-force search over both parameters, and against
  closed forms (parallel, crossing and end-to-end segments);
- each limit's effect on a pose (or a design) built to break it, and its margin's value there.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design, home_pose, inverse_kinematics
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.limits import JointLimits, admissible, joint_tilts, limit_margins, segment_distances

#: Tilts agree with Pinocchio's placements to rounding of a unit vector's angle (arctan2 keeps it near 0).
TILT_TOL_RAD = 1e-12


def _pinocchio_tilts(design: Design, position: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tilts at A_i and B_i from the assembled model's frames, the housing axes taken at its home state."""
    exact = ExactModel(design)
    model = exact.chain.model
    data = model.createData()

    def frames(p, r):
        q = exact.assemble(p, r).q
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        get = lambda name: data.oMf[model.getFrameId(name)].rotation.copy()  # noqa: E731
        return ([get(f"input_link_{i + 1}") for i in range(6)], [get(f"coupler_{i + 1}")[:, 0] for i in range(6)],
                get("platform"))

    links0, couplers0, platform0 = frames(*home_pose(design))
    axis_a = [links0[i].T @ couplers0[i] for i in range(6)]  # the coupler at home, in its input link's frame
    axis_b = [platform0.T @ couplers0[i] for i in range(6)]
    links, couplers, platform = frames(position, rotation)
    angle = lambda u, v: math.atan2(np.linalg.norm(np.cross(u, v)), u @ v)  # noqa: E731
    return (np.array([angle(couplers[i], links[i] @ axis_a[i]) for i in range(6)]),
            np.array([angle(couplers[i], platform @ axis_b[i]) for i in range(6)]))


def test_tilts_equal_those_of_the_assembled_pinocchio_model(design, reachable_poses):
    positions, rotations = reachable_poses(design, np.random.default_rng(3), 8, half_width_m=0.03,
                                           half_angle_rad=0.15)
    theta = inverse_kinematics(design, positions, rotations)
    tilt_a, tilt_b = joint_tilts(design, JointLimits(), positions, rotations, theta)
    assert tilt_a.max() > 0.05 and tilt_b.max() > 0.05  # the poses do tilt the joints
    for n in range(len(positions)):
        ref_a, ref_b = _pinocchio_tilts(design, positions[n], rotations[n])
        np.testing.assert_allclose(tilt_a[n], ref_a, rtol=0, atol=TILT_TOL_RAD)
        np.testing.assert_allclose(tilt_b[n], ref_b, rtol=0, atol=TILT_TOL_RAD)


def test_default_housings_are_centred_on_the_home_pose(design):
    p, r = home_pose(design)
    tilt_a, tilt_b = joint_tilts(design, JointLimits(), p[None], r[None], np.zeros((1, 6)))
    np.testing.assert_allclose(tilt_a, 0.0, atol=TILT_TOL_RAD)
    np.testing.assert_allclose(tilt_b, 0.0, atol=TILT_TOL_RAD)


def _brute_force_distance(p0, p1, q0, q1, n=1001):
    s = np.linspace(0.0, 1.0, n)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1)).min()


def test_segment_distance_against_a_brute_force_search():
    rng = np.random.default_rng(7)
    ends = rng.normal(size=(200, 4, 3))
    exact = segment_distances(ends[:, 0], ends[:, 1], ends[:, 2], ends[:, 3])
    for k in range(len(ends)):
        brute = _brute_force_distance(*ends[k])
        # The grid's points lie within half a spacing of the true closest points: the search overshoots by at
        # most (|d1| + |d2|) / (2 (n - 1)); it can never undershoot the exact minimum.
        slack = (np.linalg.norm(ends[k, 1] - ends[k, 0]) + np.linalg.norm(ends[k, 3] - ends[k, 2])) / 2000
        assert exact[k] <= brute + 1e-12
        assert brute - exact[k] <= slack


@pytest.mark.parametrize(("segments", "distance"), [
    (((0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)), 1.0),          # parallel, overlapping
    (((0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0)), math.sqrt(2)),  # parallel, end to end
    (((0, 0, 0), (2, 0, 0), (1, -1, 0.5), (1, 1, 0.5)), 0.5),     # crossing at a height
    (((0, 0, 0), (1, 0, 0), (3, 0, 0), (3, 2, 0)), 2.0),          # end to end, perpendicular
    (((0, 0, 0), (1, 1, 1), (1, 1, 1), (2, 0, 5)), 0.0),          # sharing an end
])
def test_segment_distance_closed_forms(segments, distance):
    p0, p1, q0, q1 = (np.array(v, dtype=float) for v in segments)
    assert segment_distances(p0, p1, q0, q1) == pytest.approx(distance, abs=1e-12)
    assert segment_distances(q0, q1, p0, p1) == pytest.approx(distance, abs=1e-12)


def _corner(design):
    """A corner of the paper's translation experiments, x = y = +30 mm: the largest tilt at A (29°) and θ."""
    p, r = home_pose(design)
    p = p + np.array([0.03, 0.03, 0.0])
    return p[None], r[None], inverse_kinematics(design, p, r)[None]


def test_home_and_the_paper_experiments_are_admissible_with_the_defaults(design):
    p, r, theta = _corner(design)
    assert admissible(limit_margins(design, JointLimits(), p, r, theta)).all()


def test_each_limit_breaks_a_pose_built_to_violate_it(design):
    p, r, theta = _corner(design)
    tilt_a, tilt_b = joint_tilts(design, JointLimits(), p, r, theta)
    cases = {
        "cone_a_rad": JointLimits(cone_a_rad=float(tilt_a.max()) - 1e-3),
        "cone_b_rad": JointLimits(cone_b_rad=float(tilt_b.max()) - 1e-3),
        "travel_rad": JointLimits(theta_max_rad=float(theta.max()) - 1e-3),
    }
    for name, limits in cases.items():
        margins = limit_margins(design, limits, p, r, theta)
        assert getattr(margins, name)[0] == pytest.approx(-1e-3, abs=1e-9), name
        assert not admissible(margins)[0]
        others = [m for f, m in zip(margins._fields, margins, strict=True) if f != name]
        assert all(m[0] > 0 for m in others), name


def test_thick_links_interfere(design):
    """Couplers (or input links) thick enough to touch: the clearance margins go negative by the excess."""
    p, r = home_pose(design)
    theta = np.zeros((1, 6))
    base = limit_margins(design, JointLimits(), p[None], r[None], theta)
    gap = float(base.coupler_clearance_m[0]) + 2 * design.coupler_radius + 0.002  # the couplers' axis distance
    thick = Design(coupler_radius=gap / 2 + 0.001)
    margins = limit_margins(thick, JointLimits(), p[None], r[None], theta)
    assert margins.coupler_clearance_m[0] == pytest.approx(-0.002 - 0.002, abs=1e-12)
    link_gap = float(base.link_clearance_m[0]) + design.coupler_radius + design.input_link_radius + 0.002
    fat = Design(input_link_radius=link_gap - design.coupler_radius + 0.001)
    assert limit_margins(fat, JointLimits(), p[None], r[None], theta).link_clearance_m[0] == pytest.approx(
        -0.003, abs=1e-12)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"cone_a_rad": 0.0}, "cone_a_rad"),
    ({"cone_b_rad": math.radians(181)}, "cone_b_rad"),
    ({"cone_a_rad": float("nan")}, "cone_a_rad"),
    ({"clearance_m": -0.001}, "clearance_m"),
    ({"theta_min_rad": 0.5, "theta_max_rad": 0.2}, "theta_max_rad"),
    ({"axis_a_link": np.ones((5, 3))}, "axis_a_link"),
    ({"axis_b_platform": np.zeros((6, 3))}, "axis_b_platform"),
])
def test_bad_limits_are_refused_with_their_field(kwargs, field):
    with pytest.raises(InvalidInputError, match=field):
        JointLimits(**kwargs)


def test_the_compiled_margins_equal_the_reference(design, reachable_poses):
    """limits_kernels.margins_kernel against the NumPy reference, on poses that tilt and turn every leg."""
    positions, rotations = reachable_poses(design, np.random.default_rng(11), 300, half_width_m=0.03,
                                           half_angle_rad=0.15)
    theta = inverse_kinematics(design, positions, rotations)
    axes = np.random.default_rng(2).normal(size=(6, 3))
    for limits in (JointLimits(), JointLimits(axis_a_link=axes, axis_b_platform=axes[::-1], clearance_m=0.0)):
        compiled = limit_margins(design, limits, positions, rotations, theta)
        reference = limit_margins(design, limits, positions, rotations, theta, engine="numpy")
        for name, a, b in zip(compiled._fields, compiled, reference, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
