"""An independent Newton-Euler check of the joint loads of ``rss6_pin.dynamics.loads`` (issue 12).

The reference below was derived from SPEC's mass model alone, without reading ``rss6_pin/loads.py``; it uses
only the geometry (``rss6_pin.kinematics.position``) and the Jacobian and its rate (``rss6_pin.kinematics.jacobian``).

Bodies, forces and signs (world frame, SI; i = 1..6)
----------------------------------------------------
- F_B,i = ``platform_force_n[i]``: the force that coupler i exerts on the platform at B_i (so the platform
  exerts −F_B,i on the coupler);
- F_A,i = ``coupler_force_a_n[i]``: the force that input link i exerts on coupler i at A_i (so the coupler
  exerts −F_A,i on the link);
- F_O,i = ``bearing_force_n[i]`` and M_O,i = ``bearing_moment_nm[i]`` (⟂ z⁽ⁱ⁾): what the base exerts on link i
  at O_i; along z⁽ⁱ⁾ the link gets the motor torque τ_i and the viscous friction −K_v θ̇_i;
- g = (0, 0, −g) is gravity.  The spherical joints transmit no moment.

Accelerations, all analytic
---------------------------
With θ = IK(p, R) (Eqs. 3-6), θ̇ = J ξ and θ̈ = J ξ̇ + J̇ ξ (Eq. 11 and its rate), the link direction
e_i = R_i (cos θ_i, sin θ_i, 0) and f_i = z⁽ⁱ⁾ × e_i:

- A_i = O_i + l1 e_i,  Ȧ_i = l1 θ̇_i f_i,  Ä_i = l1 (θ̈_i f_i − θ̇_i² e_i); link centre O_i + ½ l1 e_i;
- B_i = p + R b_i,  Ḃ_i = v + ω × R b_i,  B̈_i = p̈ + ω̇ × R b_i + ω × (ω × R b_i);
- u_i = (B_i − A_i)/l2 and its rates from those of A_i and B_i; coupler centre (A_i + B_i)/2.  The coupler
  does not spin (SPEC), so ω_c = u × u̇ and ω̇_c = u × ü (u̇ × u̇ = 0);
- the platform's centre of mass with the payload m_L at R o: c = p + (m_L/M) R o, M = m_p + m_L.

Every body obeys m a = Σ F and dH/dt = Σ moments, with, about its own centre, dH/dt = I ω̇ + ω × I ω
(world-frame inertia I; a solid cylinder of radius r and length l: m r²/2 along its axis, m(3r² + l²)/12
across; the solid disc: m(3 r_p² + t²)/12 across and m r_p²/2 about z').  About the common centre of mass c of
the platform and the payload, dH_c/dt = I_disc ω̇ + ω × I_disc ω + Σ_k (c_k − c) × m_k a_k (the term
(Σ m_k (c_k − c)) × a_c vanishes at the centre of mass, and so does the moment of gravity).  About the fixed
point O_i of an input link, dH_O/dt = I_c ω̇ + ω × I_c ω + (c₁ − O) × m_l1 a_c₁ + J_m θ̈ z⁽ⁱ⁾ (the rotor turns
with θ about the fixed motor axis, so its angular momentum is J_m θ̇ z⁽ⁱ⁾).

Tolerance
---------
The balances are checked to ``TOL_N`` = 1e-9 N and ``TOL_NM`` = 1e-9 N·m, as the issue asks.  The terms they
add up are forces up to ~5 N (weights 0.8-7 N, coupler forces ≤ 4.7 N) and moments up to ~1 N·m (motor torques
≤ 1.02 N·m); in the fast motions the smallest inertial term, a coupler's I_t ω̇_c, is 0.013 N·m, and the rotor's
J_m θ̈ 0.014 N·m (``test_inertial_terms_are_not_negligible`` asserts each is above 1e6 × the tolerance).
Double-precision rounding through the 6×6 Jacobian solves (cond J < 30 on these motions) is of order
5 N × 30 × 2.2e-16 ≈ 3e-14 N, and the reference agrees with Pinocchio's exact inverse dynamics to 1.4e-15 N·m
(``test_reference_torques_equal_the_exact_inverse_dynamics``).  So the tolerance leaves a margin above 1e4 for
rounding in any sound implementation, while a missing or wrong inertia (rotor, coupler or link rotation, payload
offset) shows up 1e6-1e7 times above it.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np
import pytest

from rss6_pin import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.loads import JointLoads, joint_loads, joint_loads_from_motion, static_loads
from rss6_pin.kinematics.jacobian import jacobian, jacobian_rate
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.position import (
    base_points,
    home_pose,
    inverse_kinematics,
    motor_axes,
    platform_points,
    track_rotations,
)
from rss6_pin.kinematics.trajectory import SineTrajectory, paper_trajectory
from rss6_pin.paper import CASE_PAYLOAD_KG

#: Balance tolerances (see the module docstring for their justification).
TOL_N = 1e-9
TOL_NM = 1e-9

DESIGN = Design.paper()
CASE_II = dataclasses.replace(DESIGN, payload_mass=CASE_PAYLOAD_KG["II"])
#: A payload off the platform origin, so that its moment arm and its own ω × (ω × R o) count.
OFFSET_PAYLOAD = dataclasses.replace(DESIGN, payload_mass=0.3, payload_offset=(0.03, -0.02, 0.05))
#: A motion 30 times faster than the paper's case I (1.5 Hz), on five axes at once (±20 mm, ±15 mm, 5 mm;
#: ±3.4°, ±2.9°, ±4.6°): accelerations up to 1.8 m/s² and 10 rad/s², so that every inertial term is far above
#: the tolerance, while every Γ_i stays above 0.005 m² (far from type I) and cond J below 30.
FAST = SineTrajectory((0.02, -0.015, 0.005), (0.06, -0.05, 0.08), 3.0 * np.pi)
#: Poses well inside the workspace for the checks at rest.
BOX = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (-0.01, 0.02)), ((-0.1, 0.1), (-0.1, 0.1), (-0.1, 0.1)))
E_Z = np.array([0.0, 0.0, 1.0])


def gravity(design: Design) -> np.ndarray:
    """Gravity acceleration g in the world frame [m/s²]."""
    return np.array([0.0, 0.0, -design.gravity_mps2])


def cylinder_inertia(mass: float, radius: float, length: float, axis: np.ndarray) -> np.ndarray:
    """World inertia about the centre of a solid cylinder with unit ``axis`` (..., 3): shape (..., 3, 3)."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    along = 0.5 * mass * radius**2
    outer = axis[..., :, None] * axis[..., None, :]
    return transverse * (np.eye(3) - outer) + along * outer


def euler_rate(inertia: np.ndarray, omega: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """dH/dt = I ω̇ + ω × I ω about a body's centre of mass (world frame), shape (..., 3)."""
    return np.einsum("...ij,...j->...i", inertia, alpha) + np.cross(omega, np.einsum("...ij,...j->...i", inertia,
                                                                                        omega))


@dataclass(frozen=True)
class Motion:
    """Positions and analytic accelerations of every body along N platform states (world frame, SI).

    Leg arrays have shape (N, 6, 3) (or (N, 6) for angles); platform arrays (N, 3).
    """

    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    link_dir: np.ndarray       # e_i, unit O_i → A_i
    b_m: np.ndarray            # B_i
    u: np.ndarray              # unit A_i → B_i
    u_dot: np.ndarray          # u̇_i
    u_ddot: np.ndarray         # ü_i
    link_com_acc: np.ndarray   # acceleration of the input link's centre
    coupler_com_acc: np.ndarray
    com_m: np.ndarray          # centre of mass c of platform + payload
    com_acc: np.ndarray
    momentum_rate: np.ndarray  # dH_c/dt of platform + payload about c


def body_motion(design: Design, position, rotation, twist, twist_dot) -> Motion:
    """The accelerations of the module docstring for N states (arrays (N, 3), (N, 3, 3), (N, 6), (N, 6))."""
    v, w = twist[:, None, :3], twist[:, None, 3:]
    p_ddot, w_dot = twist_dot[:, None, :3], twist_dot[:, None, 3:]
    theta = inverse_kinematics(design, position, rotation)
    jac, jac_dot = jacobian_rate(design, position, rotation, twist)
    theta_dot = np.einsum("nij,nj->ni", jac, twist)
    theta_ddot = np.einsum("nij,nj->ni", jac, twist_dot) + np.einsum("nij,nj->ni", jac_dot, twist)
    tracks = track_rotations(design)
    c, s = np.cos(theta)[..., None], np.sin(theta)[..., None]
    e = c * tracks[:, :, 0] + s * tracks[:, :, 1]
    f = np.cross(motor_axes(design), e)
    a_m = base_points(design) + design.l1 * e
    a_dot = design.l1 * theta_dot[..., None] * f
    a_ddot = design.l1 * (theta_ddot[..., None] * f - theta_dot[..., None] ** 2 * e)
    r_cb = np.einsum("nij,kj->nki", rotation, platform_points(design))
    b_m = position[:, None, :] + r_cb
    b_dot = v + np.cross(w, r_cb)
    b_ddot = p_ddot + np.cross(w_dot, r_cb) + np.cross(w, np.cross(w, r_cb))
    u = (b_m - a_m) / design.l2
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), 1.0, atol=1e-12)  # the legs close
    np.testing.assert_allclose(np.sum(u * (b_dot - a_dot), axis=-1), 0.0, atol=1e-12)  # and keep length
    w, w_dot = w[:, 0], w_dot[:, 0]
    offset = np.einsum("nij,j->ni", rotation, np.asarray(design.payload_offset))
    payload_acc = twist_dot[:, :3] + np.cross(w_dot, offset) + np.cross(w, np.cross(w, offset))
    total = design.m_p + design.payload_mass
    com = position + design.payload_mass / total * offset
    disc = np.diag([design.m_p * (3 * design.r_p**2 + design.platform_thickness**2) / 12] * 2
                   + [design.m_p * design.r_p**2 / 2])
    disc_world = rotation @ disc @ np.transpose(rotation, (0, 2, 1))
    momentum_rate = (euler_rate(disc_world, w, w_dot) + np.cross(position - com, design.m_p * twist_dot[:, :3])
                     + np.cross(position + offset - com, design.payload_mass * payload_acc))
    return Motion(
        theta_dot=theta_dot, theta_ddot=theta_ddot, link_dir=e, b_m=b_m, u=u,
        u_dot=(b_dot - a_dot) / design.l2, u_ddot=(b_ddot - a_ddot) / design.l2,
        link_com_acc=0.5 * a_ddot, coupler_com_acc=0.5 * (a_ddot + b_ddot),
        com_m=com, com_acc=(design.m_p * twist_dot[:, :3] + design.payload_mass * payload_acc) / total,
        momentum_rate=momentum_rate,
    )


def coupler_momentum_rate(design: Design, motion: Motion) -> np.ndarray:
    """dH/dt of each coupler about its centre, I ω̇_c + ω_c × I ω_c with ω_c = u × u̇ and ω̇_c = u × ü, shape
    (N, 6, 3).  (ω_c is ⟂ u, so I ω_c = I_t ω_c and the gyroscopic term vanishes: this is I_t u × ü.)"""
    inertia = cylinder_inertia(design.m_l2, design.coupler_radius, design.l2, motion.u)
    return euler_rate(inertia, np.cross(motion.u, motion.u_dot), np.cross(motion.u, motion.u_ddot))


def link_momentum_rate(design: Design, motion: Motion) -> np.ndarray:
    """dH_O/dt of each input link and its rotor about O_i (module docstring), shape (N, 6, 3)."""
    axes = motor_axes(design)
    omega = motion.theta_dot[..., None] * axes
    alpha = motion.theta_ddot[..., None] * axes
    inertia = cylinder_inertia(design.m_l1, design.input_link_radius, design.l1, motion.link_dir)
    arm = 0.5 * design.l1 * motion.link_dir
    return (euler_rate(inertia, omega, alpha) + np.cross(arm, design.m_l1 * motion.link_com_acc)
            + design.rotor_inertia * alpha)


@dataclass(frozen=True)
class ReferenceLoads:
    """The loads that Newton-Euler alone gives (same fields and signs as ``JointLoads``)."""

    platform_force_n: np.ndarray
    coupler_force_a_n: np.ndarray
    bearing_force_n: np.ndarray
    bearing_moment_nm: np.ndarray
    motor_torque_nm: np.ndarray
    coupler_axial_force_n: np.ndarray


def reference_loads(design: Design, motion: Motion) -> ReferenceLoads:
    """Solve the Newton-Euler equations of every body for the loads.

    A coupler's force balance gives F_A = F_B + m_l2 (a_c − g); its moment balance about its centre,
    (A − c) × F_A − (B − c) × F_B = −(l2/2) u × (F_A + F_B) = dH₂/dt (= I_t u × ü), fixes F_B's part across u:
    u × F_B = k = −(dH₂/dt)/l2 − (m_l2/2) u × (a_c − g), hence F_B = s u + k × u with an unknown axial s.
    The platform's six balances, Σ s_i u_i = M (a_com − g) − Σ k_i × u_i and
    Σ s_i (B_i − c) × u_i = dH_c/dt − Σ (B_i − c) × (k_i × u_i), then give the six s_i (the matrix has the rows
    of J_x of Eq. 10 over l2, moments about c: invertible away from type II singularities).  The input link
    gives F_O = F_A + m_l1 (a_c₁ − g) and, about O, M_O + (τ − K_v θ̇) z = dH_O/dt − l1 e × (−F_A)
    − (l1/2) e × m_l1 g: its part ⟂ z is M_O, its part along z gives τ.
    """
    g = gravity(design)
    total = design.m_p + design.payload_mass
    coupler_rate = coupler_momentum_rate(design, motion)
    k = -(coupler_rate / design.l2 + 0.5 * design.m_l2 * np.cross(motion.u, motion.coupler_com_acc - g))
    transverse = np.cross(k, motion.u)
    arms = motion.b_m - motion.com_m[:, None, :]
    matrix = np.concatenate([motion.u, np.cross(arms, motion.u)], axis=-1)  # (N, 6 legs, 6 rows)
    rhs = np.concatenate([
        total * (motion.com_acc - g) - transverse.sum(axis=1),
        motion.momentum_rate - np.cross(arms, transverse).sum(axis=1),
    ], axis=-1)
    axial = np.linalg.solve(np.transpose(matrix, (0, 2, 1)), rhs[..., None])[..., 0]
    f_b = axial[..., None] * motion.u + transverse
    f_a = f_b + design.m_l2 * (motion.coupler_com_acc - g)
    f_o = f_a + design.m_l1 * (motion.link_com_acc - g)
    e, axes = motion.link_dir, motor_axes(design)
    moment = (link_momentum_rate(design, motion) + design.l1 * np.cross(e, f_a)
              - 0.5 * design.l1 * np.cross(e, design.m_l1 * g))
    along = np.sum(moment * axes, axis=-1)
    return ReferenceLoads(f_b, f_a, f_o, moment - along[..., None] * axes,
                          along + design.viscous_friction * motion.theta_dot, -axial)


# ------------------------------------------------------------------------------------------- balances
def balance_residuals(design: Design, motion: Motion, loads) -> dict[str, tuple[np.ndarray, float]]:
    """Residual of every Newton-Euler balance for the loads ``loads`` (any object with JointLoads' fields).

    Returns name → (residual array whose last axis is a vector or a scalar, tolerance).  Each residual is
    Σ forces − m a or Σ moments − dH/dt of one body, in the signs of the module docstring:

    - platform: Σ_i F_B,i + M g − M a_com and Σ_i (B_i − c) × F_B,i − dH_c/dt;
    - coupler i: F_A,i − F_B,i + m_l2 g − m_l2 a_c and (A_i − c) × F_A,i − (B_i − c) × F_B,i − I ω̇_c;
    - input link i: F_O,i − F_A,i + m_l1 g − m_l1 a_c₁ and
      M_O,i + (τ_i − K_v θ̇_i) z⁽ⁱ⁾ + l1 e_i × (−F_A,i) + (l1/2) e_i × m_l1 g − dH_O/dt (rotor included);
    - the bearing moment has no part along the motor axis: M_O,i · z⁽ⁱ⁾;
    - the axial force is its definition, −F_B,i · u_i.
    """
    g = gravity(design)
    total = design.m_p + design.payload_mass
    f_b, f_a = np.asarray(loads.platform_force_n), np.asarray(loads.coupler_force_a_n)
    f_o, m_o = np.asarray(loads.bearing_force_n), np.asarray(loads.bearing_moment_nm)
    tau = np.asarray(loads.motor_torque_nm)
    axes, e, half = motor_axes(design), motion.link_dir, 0.5 * design.l2 * motion.u
    arms = motion.b_m - motion.com_m[:, None, :]
    link_moments = (m_o + (tau - design.viscous_friction * motion.theta_dot)[..., None] * axes
                    - design.l1 * np.cross(e, f_a) + 0.5 * design.l1 * np.cross(e, design.m_l1 * g))
    return {
        "platform force": (f_b.sum(axis=1) + total * (g - motion.com_acc), TOL_N),
        "platform moment": (np.cross(arms, f_b).sum(axis=1) - motion.momentum_rate, TOL_NM),
        "coupler force": (f_a - f_b + design.m_l2 * (g - motion.coupler_com_acc), TOL_N),
        "coupler moment": (np.cross(-half, f_a) - np.cross(half, f_b) - coupler_momentum_rate(design, motion),
                           TOL_NM),
        "input link force": (f_o - f_a + design.m_l1 * (g - motion.link_com_acc), TOL_N),
        "input link moment": (link_moments - link_momentum_rate(design, motion), TOL_NM),
        "bearing moment along the axis": (np.sum(m_o * axes, axis=-1), TOL_NM),
        "axial force definition": (np.asarray(loads.coupler_axial_force_n) + np.sum(f_b * motion.u, axis=-1),
                                   TOL_N),
    }


BALANCES = ("platform force", "platform moment", "coupler force", "coupler moment", "input link force",
            "input link moment", "bearing moment along the axis", "axial force definition")


# ------------------------------------------------------------------------------------------- cases
#: Motions checked: the paper's experiments (slow: the loads are nearly static) and a fast, large one, without
#: and with a payload off the platform origin.
MOTIONS = {
    "case I translation": (DESIGN, paper_trajectory("I", "translation")),
    "case II orientation": (CASE_II, paper_trajectory("II", "orientation")),
    "fast": (DESIGN, FAST),
    "fast, offset payload": (OFFSET_PAYLOAD, FAST),
}
#: Samples per period; a quarter-step phase keeps them off the turning points and zero crossings.
SAMPLES = 12


@functools.cache
def exact_model(design: Design) -> ExactModel:
    """One ExactModel per design (designs are hashable)."""
    return ExactModel(design)


@pytest.fixture(scope="module", params=list(MOTIONS))
def motion_case(request):
    """(name, design, (position, rotation, twist, twist_dot), Motion) along one period of a motion of MOTIONS."""
    design, trajectory = MOTIONS[request.param]
    samples = trajectory.sample(design, (np.arange(SAMPLES) + 0.25) * trajectory.period_s / SAMPLES)
    state = (samples.position, samples.rotation, samples.twist, samples.twist_dot)
    return request.param, design, state, body_motion(design, *state)


@pytest.fixture(scope="module")
def moving_loads(motion_case):
    """``joint_loads_from_motion`` along the motion of ``motion_case``."""
    _, design, state, _ = motion_case
    return joint_loads_from_motion(exact_model(design), *state)


def worst(residual: np.ndarray) -> float:
    """Largest norm of a residual vector (or largest absolute scalar residual)."""
    return float(np.max(np.linalg.norm(residual, axis=-1) if residual.shape[-1] == 3 else np.abs(residual)))


# ----------------------------------------------------------------------------- the reference itself
def test_reference_torques_equal_the_exact_inverse_dynamics(motion_case):
    """The Newton-Euler torques equal Pinocchio's exact inverse dynamics (null-space projection of the open
    tree), a different derivation: this checks the reference, not rss6_pin.dynamics.loads."""
    _, design, state, motion = motion_case
    reference = reference_loads(design, motion)
    exact = exact_model(design)
    for k in range(0, SAMPLES, 3):
        tau = exact.inverse_dynamics(*(x[k] for x in state))
        np.testing.assert_allclose(reference.motor_torque_nm[k], tau, rtol=0, atol=TOL_NM)


def test_reference_solve_satisfies_every_balance(motion_case):
    """The solve of ``reference_loads`` and the residuals of ``balance_residuals`` agree (their algebra)."""
    _, design, _, motion = motion_case
    for name, (residual, tol) in balance_residuals(design, motion, reference_loads(design, motion)).items():
        assert worst(residual) <= tol, f"{name}: {worst(residual):.3g}"


def test_inertial_terms_are_not_negligible():
    """In the fast motions every inertial term exceeds 1e6 × the tolerance, so a missing one fails the checks:
    platform m a and dH/dt, coupler m a and I_t ω̇_c, link m a, rotor J_m θ̈."""
    for name in ("fast", "fast, offset payload"):
        design, trajectory = MOTIONS[name]
        samples = trajectory.sample(design, np.linspace(0, trajectory.period_s, SAMPLES, endpoint=False))
        motion = body_motion(design, samples.position, samples.rotation, samples.twist, samples.twist_dot)
        terms = {
            "platform m a": (design.m_p + design.payload_mass) * motion.com_acc,
            "platform dH/dt": motion.momentum_rate,
            "coupler m a": design.m_l2 * motion.coupler_com_acc,
            "coupler dH/dt": coupler_momentum_rate(design, motion),
            "link m a": design.m_l1 * motion.link_com_acc,
            "rotor J_m θ̈": design.rotor_inertia * motion.theta_ddot,
        }
        for term, value in terms.items():
            assert worst(value) > 1e6 * TOL_N, f"{name}: {term} is only {worst(value):.3g}"


# -------------------------------------------------------------------------------- along a motion
@pytest.mark.parametrize("balance", BALANCES)
def test_newton_euler_balances_along_motions(motion_case, moving_loads, balance):
    """Every body's Newton-Euler balance (see ``balance_residuals``) holds for the loads along the motion."""
    name, design, _, motion = motion_case
    residual, tol = balance_residuals(design, motion, moving_loads)[balance]
    assert worst(residual) <= tol, f"{name}, {balance}: residual {worst(residual):.3g} > {tol:g}"


def test_loads_equal_the_reference_along_motions(motion_case, moving_loads):
    """Field by field, the loads equal the Newton-Euler solve (a diagnosis of which field differs)."""
    name, design, _, motion = motion_case
    reference = reference_loads(design, motion)
    for field in dataclasses.fields(reference):
        got, want = np.asarray(getattr(moving_loads, field.name)), getattr(reference, field.name)
        assert got.shape == want.shape, f"{field.name}: shape {got.shape}, expected {want.shape}"
        assert worst(got - want) <= TOL_N, f"{name}, {field.name}: off by {worst(got - want):.3g}"


def test_one_state_gives_one_record(motion_case, moving_loads):
    """One state in, one state's loads out ((6, 3) and (6,)), equal to that row of the batch."""
    _, design, state, _ = motion_case
    single = joint_loads_from_motion(exact_model(design), *(x[1] for x in state))
    for field in dataclasses.fields(ReferenceLoads):
        got, batch = np.asarray(getattr(single, field.name)), np.asarray(getattr(moving_loads, field.name))[1]
        assert got.shape == batch.shape
        assert worst(got - batch) <= TOL_N, field.name


# ------------------------------------------------------------------------------------------- at rest
#: Designs checked at rest: the paper's (symmetric), its case II payload (at the origin: still symmetric), and a
#: payload off the origin.
REST_DESIGNS = {"paper": DESIGN, "case II": CASE_II, "offset payload": OFFSET_PAYLOAD}


def rest_poses(design: Design, count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Home and ``count`` − 1 poses drawn from BOX, shapes (count, 3), (count, 3, 3)."""
    p, r = poses_from_coordinates(design, sample_poses(design, BOX, count - 1, np.random.default_rng(seed)))
    p_home, r_home = home_pose(design)
    return np.concatenate([p_home[None], p]), np.concatenate([r_home[None], r])


@pytest.fixture(scope="module", params=list(REST_DESIGNS))
def rest_case(request):
    """(name, design, (position, rotation), Motion at rest) at home and five other poses."""
    design = REST_DESIGNS[request.param]
    position, rotation = rest_poses(design, 6, seed=12)
    zero = np.zeros((len(position), 6))
    return request.param, design, (position, rotation), body_motion(design, position, rotation, zero, zero)


@pytest.fixture(scope="module")
def resting_loads(rest_case):
    """``static_loads`` at the poses of ``rest_case``."""
    _, design, pose, _ = rest_case
    return static_loads(exact_model(design), *pose)


def virtual_work_torques(design: Design, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Motor torques that hold N poses at rest, from virtual work alone (no forces inside the chain), (N, 6).

    For any admissible velocity ξ, θ̇ = J ξ, the power of the motor torques and of gravity is zero at rest
    (the joints are ideal and K_v θ̇ is not yet acting): τ·J ξ + Σ_k m_k g·ċ_k = 0.  The centres move with
    ċ = v + ω × r for a point r = c − p of the platform (platform, payload at R o, and the B_i end of each
    coupler), ċ = (l1/2) θ̇_i f_i for link i's centre and ċ = (Ȧ_i + Ḃ_i)/2 = ½ (l1 θ̇_i f_i + v + ω × R b_i)
    for coupler i's.  Collecting ξ: Jᵀ τ = −W with the platform wrench of the weights
    W = [(m_p + m_L + 3 m_l2) g; m_L R o × g + Σ_i (m_l2/2) R b_i × g] (using g·(ω × r) = ω·(r × g)), and
    τ_i picks up −(l1/2)(m_l1 + m_l2) f_i·g from the legs' own weights.
    """
    g = gravity(design)
    theta = inverse_kinematics(design, position, rotation)
    tracks = track_rotations(design)
    f = -np.sin(theta)[..., None] * tracks[:, :, 0] + np.cos(theta)[..., None] * tracks[:, :, 1]
    r_cb = np.einsum("nij,kj->nki", rotation, platform_points(design))
    offset = np.einsum("nij,j->ni", rotation, np.asarray(design.payload_offset))
    mass = design.m_p + design.payload_mass + 6 * design.m_l2 / 2
    wrench = np.concatenate([
        np.broadcast_to(mass * g, offset.shape),
        design.payload_mass * np.cross(offset, g) + 0.5 * design.m_l2 * np.cross(r_cb, g).sum(axis=1),
    ], axis=-1)
    platform_part = -np.linalg.solve(np.transpose(jacobian(design, position, rotation), (0, 2, 1)),
                                     wrench[..., None])[..., 0]
    return platform_part - 0.5 * design.l1 * (design.m_l1 + design.m_l2) * np.einsum("nkj,j->nk", f, g)


def home_closed_forms(design: Design) -> dict[str, float]:
    """Loads at rest at home of a design with the paper's symmetry (a 3-fold rotation and a mirror about z map
    the legs onto each other, and a payload at the origin keeps it): every leg carries the same.

    - vertical force on the platform: M g/6 per leg (Σ_i F_B,i = −M g);
    - a resting coupler has F_B = s u + (m_l2/2)(g − (g·u) u) (its moment balance about its centre, ü = 0), so
      6 (s u_z + (m_l2/2) g (u_z² − 1)) = M g with u_z = z_home/l2 and the axial force −F_B·u = −s is
      −g [M + 3 m_l2 (1 − u_z²)] / (6 u_z) (negative: the couplers are in compression);
    - at θ = 0, e = x⁽ⁱ⁾ and z⁽ⁱ⁾ × e = y⁽ⁱ⁾ = up, so τ = l1 F_A,z + (l1/2) m_l1 g with F_A,z = F_B,z + m_l2 g:
      τ = l1 g (M/6 + m_l2 + m_l1/2), a sixth of the platform, a whole coupler and half the link;
    - the bearing carries the rest vertically: F_O,z = F_A,z + m_l1 g = g (M/6 + m_l2 + m_l1).
    """
    g, total = design.gravity_mps2, design.m_p + design.payload_mass
    u_z = design.z_home / design.l2
    return {
        "platform_force_z": total * g / 6,
        "axial": -g * (total + 3 * design.m_l2 * (1 - u_z**2)) / (6 * u_z),
        "torque": design.l1 * g * (total / 6 + design.m_l2 + design.m_l1 / 2),
        "bearing_force_z": g * (total / 6 + design.m_l2 + design.m_l1),
    }


def check_home_closed_forms(design: Design, loads, k: int) -> None:
    """Assert that state ``k`` of ``loads`` (at home) has the loads of :func:`home_closed_forms`."""
    closed = home_closed_forms(design)
    got = {
        "platform_force_z": np.asarray(loads.platform_force_n)[k, :, 2],
        "axial": np.asarray(loads.coupler_axial_force_n)[k],
        "torque": np.asarray(loads.motor_torque_nm)[k],
        "bearing_force_z": np.asarray(loads.bearing_force_n)[k, :, 2],
    }
    for name, value in got.items():
        np.testing.assert_allclose(value, closed[name], rtol=0, atol=TOL_N, err_msg=name)


@pytest.mark.parametrize("name", ["paper", "case II"])
def test_reference_at_home_has_the_closed_forms(name):
    """The reference solve at rest at home against the hand-derived closed forms (a check of the reference)."""
    design = REST_DESIGNS[name]
    position, rotation = home_pose(design)
    zero = np.zeros((1, 6))
    check_home_closed_forms(design, reference_loads(design, body_motion(design, position[None], rotation[None],
                                                                        zero, zero)), 0)


def test_reference_torques_at_rest_equal_virtual_work(rest_case):
    """The Newton-Euler torques at rest equal those of virtual work (a check of the reference)."""
    _, design, pose, motion = rest_case
    np.testing.assert_allclose(reference_loads(design, motion).motor_torque_nm,
                               virtual_work_torques(design, *pose), rtol=0, atol=TOL_NM)


@pytest.mark.parametrize("name", ["paper", "case II"])
def test_static_loads_at_home_have_the_closed_forms(name):
    """``static_loads`` at home: every leg the same, the hand-derived values (see ``home_closed_forms``)."""
    design = REST_DESIGNS[name]
    position, rotation = home_pose(design)
    check_home_closed_forms(design, static_loads(exact_model(design), position[None], rotation[None]), 0)


def test_static_torques_equal_virtual_work(rest_case, resting_loads):
    """``static_loads``' motor torques are those of virtual work."""
    name, design, pose, _ = rest_case
    np.testing.assert_allclose(resting_loads.motor_torque_nm, virtual_work_torques(design, *pose),
                               rtol=0, atol=TOL_NM, err_msg=name)


def test_static_platform_carries_its_weight(rest_case, resting_loads):
    """At rest the couplers hold up the platform and payload, Σ_i F_B,i = (0, 0, M g), and across each coupler
    F_B carries half the coupler's weight: F_B − (F_B·u) u = (m_l2/2)(g − (g·u) u)."""
    name, design, _, motion = rest_case
    f_b = np.asarray(resting_loads.platform_force_n)
    weight = (design.m_p + design.payload_mass) * design.gravity_mps2 * E_Z
    assert worst(f_b.sum(axis=1) - weight) <= TOL_N, name
    g = gravity(design)
    across = f_b - np.sum(f_b * motion.u, axis=-1)[..., None] * motion.u
    half_weight = 0.5 * design.m_l2 * (g - np.sum(g * motion.u, axis=-1)[..., None] * motion.u)
    assert worst(across - half_weight) <= TOL_N, name


@pytest.mark.parametrize("balance", BALANCES)
def test_newton_euler_balances_at_rest(rest_case, resting_loads, balance):
    """Every body's balance at rest (zero accelerations, so the static equilibrium of each body)."""
    name, design, _, motion = rest_case
    residual, tol = balance_residuals(design, motion, resting_loads)[balance]
    assert worst(residual) <= tol, f"{name}, {balance}: residual {worst(residual):.3g} > {tol:g}"


# --------------------------------------------------------------------------------- under given torques
def as_batch(loads) -> ReferenceLoads:
    """The loads of one state as a batch of one (a leading axis on every field)."""
    return ReferenceLoads(**{f.name: np.asarray(getattr(loads, f.name))[None]
                             for f in dataclasses.fields(ReferenceLoads)})


def test_joint_loads_under_given_torques():
    """``joint_loads(exact, state, tau)`` for torques that are not those of a prescribed motion: the platform then
    accelerates as the exact forward dynamics say, and every balance holds along that acceleration, with the
    motor torques the ones given.  States of the fast motion with the offset payload; τ is its inverse dynamics
    plus a seeded perturbation of ±0.3 N·m, so the accelerations differ from the prescribed ones."""
    design, trajectory = MOTIONS["fast, offset payload"]
    exact = exact_model(design)
    samples = trajectory.sample(design, np.linspace(0.1, 0.5, 3) * trajectory.period_s)
    rng = np.random.default_rng(7)
    for k in range(len(samples.time_s)):
        pose_twist = (samples.position[k], samples.rotation[k], samples.twist[k])
        tau = exact.inverse_dynamics(*pose_twist, samples.twist_dot[k]) + rng.uniform(-0.3, 0.3, 6)
        twist_dot = exact.forward_dynamics(*pose_twist, tau)
        state = exact.assemble(*pose_twist)
        loads = as_batch(joint_loads(exact, state, tau))
        motion = body_motion(design, *(x[None] for x in pose_twist), twist_dot[None])
        np.testing.assert_allclose(loads.motor_torque_nm[0], tau, rtol=0, atol=TOL_NM)
        for balance, (residual, tol) in balance_residuals(design, motion, loads).items():
            assert worst(residual) <= tol, f"state {k}, {balance}: residual {worst(residual):.3g} > {tol:g}"


def test_joint_loads_record_is_frozen_and_named():
    """The record is a frozen dataclass holding (at least) the fields this check relies on."""
    assert dataclasses.is_dataclass(JointLoads) and JointLoads.__dataclass_params__.frozen
    names = {f.name for f in dataclasses.fields(JointLoads)}
    assert {f.name for f in dataclasses.fields(ReferenceLoads)} <= names
