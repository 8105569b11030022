"""Joint loads (rss6_pin.dynamics.loads): the sign of the closure multipliers, statics, Newton-Euler, the CLI job.

References, each computed another way than the code under test:

- a known answer: the paper's design is symmetric (three-fold, with mirror pairs), so at home at rest
  every leg carries the same load; platform and coupler statics then give each F_B in closed form;
- at rest, anywhere: the loads of a statics solve written here (a 6x6 system for the coupler forces),
  and its motor torques against virtual work (finite differences of the potential energy along FK);
- in motion: Newton-Euler of the platform, inertia written here from the SPEC mass model;
- Pinocchio's own recursive Newton-Euler (``rnea`` with the closure forces as external forces): its
  joint wrenches are the loads at A_i and O_i, and its generalised forces must be the applied ones,
  which holds only with the right sign of the multipliers.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from rss6_pin import Design, forward_kinematics, home_pose, inverse_kinematics
from rss6_pin.analysis.loads.job import EXPERIMENTS, QUICK_SAMPLES
from rss6_pin.cli.app import main
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.loads import (
    PEAK_QUANTITIES,
    JointLoads,
    joint_loads,
    joint_loads_from_motion,
    load_magnitudes,
    load_peaks,
    static_loads,
    worst_static_loads,
)
from rss6_pin.errors import InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics.jacobian import jacobian_x
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory

PAPER = Design.paper()
#: Case II's payload, moved off the platform origin so that it loads the legs unevenly.
OFFSET_PAYLOAD = Design(payload_mass=0.2, payload_offset=(0.012, -0.02, 0.008))
BOX = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (-0.01, 0.015)), ((-0.08, 0.08), (-0.08, 0.08), (-0.05, 0.05)))
G = 9.81
#: Loads are a few newtons and come from one KKT solve of a system with condition number ~1e3-1e4 in
#: double precision (and, in motion, the inverse dynamics' solve before it): rounding leaves ~1e-13 N.
#: 1e-9 N (and N·m) is the issue's tolerance, four orders above that and far below any modelling term
#: (the smallest, a coupler's weight share m₂ g / 2, is 0.42 N).
TOL_N = 1e-9


@pytest.fixture(scope="module")
def exact_paper() -> ExactModel:
    return ExactModel(PAPER)


@pytest.fixture(scope="module")
def exact_offset() -> ExactModel:
    return ExactModel(OFFSET_PAYLOAD)


def random_motion(design: Design, n: int, seed: int):
    """n poses in BOX with random world twists (|v| ~ 0.1 m/s, |ω| ~ 0.5 rad/s) and 10x their rates."""
    rng = np.random.default_rng(seed)
    p, r = poses_from_coordinates(design, sample_poses(design, BOX, n, rng))
    scale = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])
    return p, r, rng.uniform(-1, 1, (n, 6)) * scale, rng.uniform(-1, 1, (n, 6)) * scale * 10


def leg_points(design: Design, position: np.ndarray, rotation: np.ndarray, theta: np.ndarray):
    """O_i, A_i, B_i (world, (6, 3)) and the motor axes z_i, from SPEC's formulas written out here."""
    lb, lp = np.asarray(design.lambda_b), np.asarray(design.lambda_p)
    zero = np.zeros(6)
    radial = np.stack([np.cos(lb), np.sin(lb), zero], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (6, 1))
    axis = np.stack([np.sin(lb), -np.cos(lb), zero], axis=1)
    base = design.r_b * radial
    tips = base + design.l1 * (np.cos(theta)[:, None] * radial + np.sin(theta)[:, None] * up)
    b_platform = design.r_p * np.stack([np.cos(lp), np.sin(lp), zero], axis=1)
    return base, tips, position + b_platform @ rotation.T, axis


# ----------------------------------------------------------------------------- the sign convention
def test_symmetric_home_at_rest_has_the_known_leg_force():
    """Known answer: at home at rest every F_B,i = (M/6 + m₂/2) g u_i / u_z − (m₂/2) g ẑ.

    Derivation.  Coupler i is loaded only at its two spherical joints and by its weight at its midpoint;
    its moments about A_i give u × (G_B + m₂ g_vec / 2) = 0 for the force G_B = −F_B on it at B_i, so
    F_B,i = s_i u_i + (m₂/2) g_vec with one unknown s_i per leg.  Platform statics are six equations for
    the six s_i, uniquely solvable off a type II singularity (checked below).  The design maps onto
    itself under rotations by 120° and the mirror about the 50° line (checked below), so at home the
    unique solution is the same for every leg; the vertical platform balance then gives
    6 (s u_z − m₂ g / 2) = M g, where M is the platform mass and a payload at its origin.  A flipped sign
    of the multipliers would hang the platform from the legs: F_B · ẑ = −M g / 6.
    """
    lb, lp = np.degrees(PAPER.lambda_b), np.degrees(PAPER.lambda_p)
    np.testing.assert_allclose(lb[2:] - lb[:-2], 120.0, atol=1e-12)  # three-fold symmetry
    np.testing.assert_allclose(lp[2:] - lp[:-2], 120.0, atol=1e-12)
    np.testing.assert_allclose(lb[0] + lb[1], lp[0] + lp[1], atol=1e-12)  # mirror of legs 1, 2 about 50°
    p, r = home_pose(PAPER)
    assert np.linalg.cond(jacobian_x(PAPER, p, r)) < 1e3  # far from type II: the statics are well posed
    for payload in (0.0, 0.2):
        design = dataclasses.replace(PAPER, payload_mass=payload)
        loads = static_loads(ExactModel(design), p, r)
        _, tips, joints_b, _ = leg_points(design, p, r, np.zeros(6))
        u = (joints_b - tips) / design.l2
        share = (design.m_p + payload) / 6 + design.m_l2 / 2
        expected = share * G * u / u[:, 2:3] - np.array([0.0, 0.0, design.m_l2 * G / 2])
        np.testing.assert_allclose(loads.platform_force_n, expected, rtol=0, atol=TOL_N)
        np.testing.assert_allclose(loads.platform_force_n[:, 2], (design.m_p + payload) * G / 6, atol=TOL_N)
        assert np.all(loads.coupler_axial_force_n < 0)  # the couplers push the platform up: compression


def test_pinocchio_recursive_newton_euler_agrees_with_the_loads(exact_offset):
    """RNEA of the open tree with the closure forces applied as external forces: joint wrenches = loads.

    Its generalised forces must equal the applied ones (τ − K_v θ̇ at the motors, zero at every passive
    joint and at the free platform), which holds only with the right sign of the multipliers; its joint
    wrenches are the forces at A_i (no moment: spherical) and the bearing force and moment at O_i, whose
    axial part is τ − K_v θ̇ − J_m θ̈ (the rotor is armature, outside the RNEA bodies).
    """
    exact, design = exact_offset, OFFSET_PAYLOAD
    model, data = exact.model, exact.data
    rng = np.random.default_rng(5)
    p, r, twist, _ = random_motion(design, 3, seed=4)
    for k in range(3):
        state = exact.assemble(p[k], r[k], twist[k])
        tau = rng.uniform(-0.5, 0.5, 6)
        loads = joint_loads(exact, state, tau)
        ddq = exact.tree_acceleration(state, tau)
        pin.updateFramePlacements(model, data)  # the solve placed the joints at state.q; the frames follow them
        world = [pin.Force.Zero() for _ in range(model.njoints)]
        for i, (fc, fp) in enumerate(zip(exact.chain.coupler_frames, exact.chain.platform_frames, strict=True)):
            force, point = loads.platform_force_n[i], data.oMf[int(fp)].translation
            world[model.frames[int(fp)].parentJoint] += pin.Force(force, np.cross(point, force))
            world[model.frames[int(fc)].parentJoint] += pin.Force(-force, np.cross(point, -force))
        fext = pin.StdVec_Force()
        for j in range(model.njoints):
            fext.append(data.oMi[j].actInv(world[j]))
        generalised = pin.rnea(model, data, state.q, state.v, ddq, fext)
        np.testing.assert_allclose(generalised, exact.tree_torque(state, tau), rtol=0, atol=TOL_N)
        wrench = [data.oMi[j].act(data.f[j]) for j in range(model.njoints)]
        origin = [data.oMi[j].translation for j in range(model.njoints)]
        for i, fc in enumerate(exact.chain.coupler_frames):
            j = model.frames[int(fc)].parentJoint
            np.testing.assert_allclose(wrench[j].linear, loads.coupler_force_a_n[i], rtol=0, atol=TOL_N)
            np.testing.assert_allclose(wrench[j].angular - np.cross(origin[j], wrench[j].linear), 0, atol=TOL_N)
        motors = {model.joints[j].idx_v: j for j in range(1, model.njoints)}
        for i, v in enumerate(exact.chain.motor_v):
            j = motors[int(v)]
            axis = data.oMi[j].rotation[:, 2]
            moment = wrench[j].angular - np.cross(origin[j], wrench[j].linear)
            axial = tau[i] - design.viscous_friction * state.theta_dot[i] - design.rotor_inertia * ddq[v]
            np.testing.assert_allclose(wrench[j].linear, loads.bearing_force_n[i], rtol=0, atol=TOL_N)
            np.testing.assert_allclose(moment - (moment @ axis) * axis, loads.bearing_moment_nm[i], atol=TOL_N)
            assert abs(moment @ axis - axial) < TOL_N


# ----------------------------------------------------------------------------- statics, virtual work
def independent_statics(design: Design, position: np.ndarray, rotation: np.ndarray, theta: np.ndarray):
    """F_B, F_A, F_O, M_O⊥ and τ at rest from the bodies' statics (SPEC mass model, written out here)."""
    base, tips, joints_b, axis = leg_points(design, position, rotation, theta)
    g = np.array([0.0, 0.0, -G])
    u = (joints_b - tips) / design.l2
    # F_B,i = s_i u_i + (m₂/2) g (coupler statics); the platform's force and moment balance about p.
    lever_b = joints_b - position
    offset = rotation @ np.asarray(design.payload_offset)
    matrix = np.vstack([u.T, np.cross(lever_b, u).T])
    half = design.m_l2 / 2 * g
    rhs = np.concatenate([
        -(design.m_p + design.payload_mass) * g - 6 * half,
        -np.cross(offset, design.payload_mass * g) - np.cross(lever_b, half).sum(0),
    ])
    force_b = np.linalg.solve(matrix, rhs)[:, None] * u + half
    force_a = force_b - design.m_l2 * g
    force_o = force_a - design.m_l1 * g
    moment = np.cross(tips - base, force_a) - np.cross((tips - base) / 2, design.m_l1 * g)
    tau = np.sum(moment * axis, axis=1)
    return force_b, force_a, force_o, moment - tau[:, None] * axis, tau


def potential_energy(design: Design, theta: np.ndarray, guess) -> tuple[float, tuple]:
    """Gravitational potential [J] of the mechanism at motor angles θ (pose by forward kinematics)."""
    p, r = forward_kinematics(design, theta, guess=guess)
    _, tips, joints_b, _ = leg_points(design, p, r, theta)
    payload_z = (p + r @ np.asarray(design.payload_offset))[2]
    heights = design.m_l1 * tips[:, 2].sum() / 2 + design.m_l2 * (tips[:, 2] + joints_b[:, 2]).sum() / 2
    return G * (heights + design.m_p * p[2] + design.payload_mass * payload_z), (p, r)


def test_static_loads_match_statics_and_virtual_work(exact_offset):
    """At rest, at random poses: every load against the statics solve, τ against virtual work.

    τ_i = ∂V/∂θ_i by central differences with h = 1e-4 rad: truncation h² V''' / 6 ~ 1e-9 N·m, FK
    (converged to ~1e-15 m) adds ~m g 1e-15 / h ~ 1e-10 N·m; 1e-7 N·m bounds both (τ ≈ 0.2 N·m).
    """
    design = OFFSET_PAYLOAD
    p, r, _, _ = random_motion(design, 4, seed=11)
    loads = static_loads(exact_offset, p, r)
    h = 1e-4
    for k in range(len(p)):
        theta = inverse_kinematics(design, p[k], r[k])
        expected = independent_statics(design, p[k], r[k], theta)
        names = ("platform_force_n", "coupler_force_a_n", "bearing_force_n", "bearing_moment_nm", "motor_torque_nm")
        for name, value in zip(names, expected, strict=True):
            np.testing.assert_allclose(getattr(loads, name)[k], value, rtol=0, atol=TOL_N, err_msg=name)
        virtual_work = np.zeros(6)
        for i in range(6):
            step = h * np.eye(6)[i]
            virtual_work[i] = (potential_energy(design, theta + step, (p[k], r[k]))[0]
                               - potential_energy(design, theta - step, (p[k], r[k]))[0]) / (2 * h)
        np.testing.assert_allclose(loads.motor_torque_nm[k], virtual_work, rtol=0, atol=1e-7)


# ----------------------------------------------------------------------------- Newton-Euler in motion
def platform_residual(design: Design, loads: JointLoads, position, rotation, twist, twist_dot):
    """Newton-Euler of the platform and payload (disc inertia from SPEC): force [N], moment about p [N·m]."""
    g = np.array([0.0, 0.0, -G])
    m, radius, thick = design.m_p, design.r_p, design.platform_thickness
    disc = rotation @ np.diag([m * (3 * radius**2 + thick**2) / 12] * 2 + [m * radius**2 / 2]) @ rotation.T
    omega, alpha, acc_p = twist[3:], twist_dot[3:], twist_dot[:3]
    offset = rotation @ np.asarray(design.payload_offset)
    acc_payload = acc_p + np.cross(alpha, offset) + np.cross(omega, np.cross(omega, offset))
    joints_b = leg_points(design, position, rotation, np.zeros(6))[2]
    forces = loads.platform_force_n
    force = forces.sum(0) + (m + design.payload_mass) * g - m * acc_p - design.payload_mass * acc_payload
    moment = (np.cross(joints_b - position, forces).sum(0) + np.cross(offset, design.payload_mass * g)
              - disc @ alpha - np.cross(omega, disc @ omega) - np.cross(offset, design.payload_mass * acc_payload))
    return force, moment


def test_platform_newton_euler_along_a_motion(exact_offset):
    """The B_i forces, gravity and the payload give m a and the rate of angular momentum, to 1e-9 N."""
    p, r, twist, twist_dot = random_motion(OFFSET_PAYLOAD, 5, seed=3)
    loads = joint_loads_from_motion(exact_offset, p, r, twist, twist_dot)
    for k in range(len(p)):
        one = JointLoads(**{name: value[k] for name, value in vars(loads).items()})
        force, moment = platform_residual(OFFSET_PAYLOAD, one, p[k], r[k], twist[k], twist_dot[k])
        np.testing.assert_allclose(force, 0, atol=TOL_N)
        np.testing.assert_allclose(moment, 0, atol=TOL_N)


def test_platform_newton_euler_under_any_torques(exact_offset):
    """joint_loads(state, τ) for torques that do not hold the path: the platform's ξ̇ from forward dynamics."""
    rng = np.random.default_rng(8)
    p, r, twist, _ = random_motion(OFFSET_PAYLOAD, 3, seed=9)
    for k in range(len(p)):
        tau = rng.uniform(-0.6, 0.6, 6)
        loads = joint_loads(exact_offset, exact_offset.assemble(p[k], r[k], twist[k]), tau)
        twist_dot = exact_offset.forward_dynamics(p[k], r[k], twist[k], tau)
        force, moment = platform_residual(OFFSET_PAYLOAD, loads, p[k], r[k], twist[k], twist_dot)
        np.testing.assert_allclose(force, 0, atol=TOL_N)
        np.testing.assert_allclose(moment, 0, atol=TOL_N)
        np.testing.assert_array_equal(loads.motor_torque_nm, tau)


# ----------------------------------------------------------------------------- API shapes and errors
def test_batch_equals_one_state_at_a_time_and_joint_loads_at_that_state(exact_paper):
    p, r, twist, twist_dot = random_motion(PAPER, 3, seed=21)
    batch = joint_loads_from_motion(exact_paper, p, r, twist, twist_dot)
    assert batch.platform_force_n.shape == (3, 6, 3) and batch.coupler_axial_force_n.shape == (3, 6)
    one = joint_loads_from_motion(exact_paper, p[1], r[1], twist[1], twist_dot[1])
    assert one.platform_force_n.shape == (6, 3) and one.motor_torque_nm.shape == (6,)
    state = exact_paper.assemble(p[1], r[1], twist[1])
    at_state = joint_loads(exact_paper, state, one.motor_torque_nm)
    for name, value in vars(one).items():
        np.testing.assert_allclose(value, getattr(batch, name)[1], rtol=0, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(getattr(at_state, name), value, rtol=0, atol=1e-12, err_msg=name)
    axial = -np.sum(one.platform_force_n * (leg_points(PAPER, p[1], r[1], state.theta)[2]
                                            - leg_points(PAPER, p[1], r[1], state.theta)[1]), axis=1) / PAPER.l2
    np.testing.assert_allclose(one.coupler_axial_force_n, axial, atol=1e-12)


def test_bad_input_is_a_typed_error(exact_paper):
    p, r = home_pose(PAPER)
    state = exact_paper.assemble(p, r)
    with pytest.raises(InvalidInputError, match="tau_nm"):
        joint_loads(exact_paper, state, np.zeros(5))
    with pytest.raises(InvalidInputError, match="tau_nm"):
        joint_loads(exact_paper, state, [0, 0, 0, 0, 0, np.nan])
    with pytest.raises(InvalidInputError, match="state"):
        joint_loads(exact_paper, (state.q, state.v), np.zeros(6))
    with pytest.raises(InvalidInputError, match="closure_position_m"):
        joint_loads(exact_paper, dataclasses.replace(state, closure_position_m=1e-6), np.zeros(6))
    with pytest.raises(InvalidInputError, match="twist_dot"):
        joint_loads_from_motion(exact_paper, np.tile(p, (2, 1)), np.tile(r, (2, 1, 1)), np.zeros((2, 6)),
                                np.zeros((3, 6)))
    with pytest.raises(InvalidInputError, match="twist"):
        joint_loads_from_motion(exact_paper, p, r, np.full(6, np.inf), np.zeros(6))
    with pytest.raises(UnreachablePoseError):
        static_loads(exact_paper, p + np.array([0.0, 0.0, 0.5]), r)
    with pytest.raises(InvalidInputError, match="loads"):
        load_peaks(static_loads(exact_paper, p, r))


# ----------------------------------------------------------------------------- peaks, worst static case
def test_worst_static_case_carries_its_poses():
    """Each reported peak is recomputed at the pose it names; the box's centre (home) is among the poses."""
    box = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (0.0, 0.0)), ((-0.05, 0.05), (0.0, 0.0), (0.0, 0.0)))
    worst = worst_static_loads(PAPER, box, 20, np.random.default_rng(1))
    exact = ExactModel(PAPER)
    assert worst.pose_count == 8 + 1 + 20  # the 2³ corners of a box with three non-degenerate axes, its centre
    home = load_magnitudes(static_loads(exact, *home_pose(PAPER)))
    for name in PEAK_QUANTITIES:
        coordinates = worst.pose_coordinates[name]
        assert np.all(coordinates >= box.bounds[:, 0]) and np.all(coordinates <= box.bounds[:, 1])
        assert np.all(home[name] <= worst.peaks.peak[name])
        for leg in range(6):
            p, r = poses_from_coordinates(PAPER, coordinates[leg])
            value = load_magnitudes(static_loads(exact, p[0], r[0]))[name][leg]
            assert value == pytest.approx(worst.peaks.peak[name][leg], abs=1e-12)
    json.dumps(worst.to_dict())
    with pytest.raises(InvalidInputError, match="rng"):
        worst_static_loads(PAPER, box, 5, 0)


def test_tension_and_compression_split_the_axial_force():
    loads = JointLoads(*(np.zeros((2, 6, 3)),) * 4, np.zeros((2, 6)), np.array([[1.0, -2, 0, 3, -4, 0]] * 2))
    magnitudes = load_magnitudes(loads)
    np.testing.assert_array_equal(magnitudes["coupler_tension_n"][0], [1, 0, 0, 3, 0, 0])
    np.testing.assert_array_equal(magnitudes["coupler_compression_n"][0], [0, 2, 0, 0, 4, 0])
    assert tuple(load_peaks(loads).peak) == PEAK_QUANTITIES


# ----------------------------------------------------------------------------- the job
def test_loads_job_quick_end_to_end(tmp_path, capsys):
    """rss6 loads --quick: every file, the Parquet columns, and peaks.json consistent with the histories."""
    out = tmp_path / "loads"
    assert main(["loads", "--out", str(out), "--quick"]) == 0
    assert "bearing force" in capsys.readouterr().out
    table = pd.read_parquet(out / "histories.parquet")
    vectors = ("platform_force", "coupler_force_a", "bearing_force")
    expected = ["case", "trajectory", "time_s", "leg", *(f"{v}_{a}_n" for v in vectors for a in "xyz"),
                *(f"bearing_moment_{a}_nm" for a in "xyz"), "motor_torque_nm", "coupler_axial_force_n"]
    assert list(table.columns) == expected
    assert len(table) == len(EXPERIMENTS) * QUICK_SAMPLES * 6
    peaks = json.loads((out / "peaks.json").read_text())
    assert [(e["case"], e["trajectory"]) for e in peaks["experiments"]] == list(EXPERIMENTS)
    for experiment in peaks["experiments"]:
        rows = table[(table.case == experiment["case"]) & (table.trajectory == experiment["trajectory"])]
        by_leg = rows.groupby("leg")
        assert set(experiment["peaks"]) == set(PEAK_QUANTITIES)
        np.testing.assert_allclose(experiment["peaks"]["motor_torque_nm"],
                                   by_leg.motor_torque_nm.apply(lambda s: s.abs().max()), rtol=1e-12)
        np.testing.assert_allclose(experiment["peaks"]["coupler_compression_n"],
                                   np.maximum(-by_leg.coupler_axial_force_n.min(), 0), rtol=1e-12)
        # The paths are slow (accelerations ≤ A ω² ≈ 3 mm/s²): what the motion adds to the torques is the viscous
        # friction K_v θ̇ (θ̇ from kinematics alone) plus inertial torques ‖M‖ θ̈ ≲ 1e-2 kg·m² × 0.05 rad/s² = 5e-4 N·m.
        path = paper_trajectory(experiment["case"], experiment["trajectory"])
        reference = joint_reference(PAPER, path.sample(PAPER, rows.time_s.unique()))
        friction = PAPER.viscous_friction * np.abs(reference.theta_dot).max()
        assert set(experiment["motion_part"]) == {f.name for f in dataclasses.fields(JointLoads)}
        assert abs(experiment["motion_part"]["motor_torque_nm"] - friction) < 1e-3
        force = np.linalg.norm(rows[[f"bearing_force_{a}_n" for a in "xyz"]].to_numpy(), axis=1)
        np.testing.assert_allclose(experiment["peaks"]["bearing_force_n"],
                                   pd.Series(force, index=rows.index).groupby(rows.leg).max(), rtol=1e-12)
    home = rows_at_home = table[(table.case == "II") & (table.time_s == 0.0)]
    assert len(rows_at_home) == 12  # both case II paths start at home
    assert set(peaks["static_home"]) == {"I", "II"} and set(peaks["static_worst"]) == {"I", "II"}
    worst, rest = peaks["static_worst"]["II"], peaks["static_home"]["II"]
    assert all(w >= h for name in PEAK_QUANTITIES for w, h in zip(worst["peaks"][name], rest[name], strict=True))
    assert home.platform_force_z_n.gt(0).all()
    report = (out / "report.md").read_text()
    assert "| quantity | I translation |" in report and "loads_peaks.png" in report
    for case, kind in EXPERIMENTS:
        assert (out / f"loads_case{case}_{kind}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "loads_peaks.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
