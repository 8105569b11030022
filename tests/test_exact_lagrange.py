"""Independent reference derivation of the exact rigid-body dynamics of the 6-RSS manipulator.

This file derives the dynamics of the SPEC mass model from first principles, in NumPy only, and checks
:class:`rss6_pin.dynamics.exact.ExactModel` against it.  It was written without reading the implementation.

Method (Kane's equations / virtual power in platform coordinates)
-----------------------------------------------------------------
The generalized speeds are the platform twist ξ = [v; ω] (world frame, v the velocity of the platform
origin).  Every body b moves with a CoM velocity and an angular velocity that are linear in ξ,
V_b = [v_b; ω_b] = T_b(pose) ξ.  With ideal (frictionless) passive joints, the principle of virtual power
gives, for the motor torques τ (the motor power is τ·θ̇ = τᵀ J ξ):

    Jᵀ τ = Σ_b T_bᵀ [m_b (a_b + g e_z); I_b α_b + ω_b × I_b ω_b] + Jᵀ K_v θ̇  =  M_x ξ̇ + h_x,

where a_b, α_b are the CoM and angular accelerations of body b, computed in closed form from the platform
acceleration ξ̇ = [p̈; ω̇] by differentiating the leg closure |B_i − A_i|² = l2² twice:

    θ̇_i = e_i · v_B,i / (l1 e_i · u'_i),
    θ̈_i = (e_i · a_B,i + l1 θ̇_i² e_i · u_i + |v_B,i − v_A,i|²) / (l1 e_i · u'_i),

with e_i = B_i − A_i, u_i = cos θ_i x⁽ⁱ⁾ + sin θ_i y⁽ⁱ⁾ (input-link direction) and u'_i = z⁽ⁱ⁾ × u_i.
M_x = Σ T_bᵀ M_b T_b and h_x is the same sum evaluated at ξ̇ = 0 (velocity-product, gyroscopic, gravity and
friction terms).  No time finite differences anywhere: the agreement target is 1e-9 relative.

Bodies (SPEC): per leg an input link (solid cylinder along O_iA_i, plus the rotor inertia J_m about the motor
axis, both turning at θ̇_i z⁽ⁱ⁾) and a coupler (solid cylinder along A_iB_i; its idle spin stays zero, so
ω_c = d × ḋ and α_c = d × d̈ with d the unit coupler axis); the platform (solid disc at the platform origin,
axis z'); the payload (a point mass at ``payload_offset`` in the platform frame).  14 bodies in all.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import rss6_pin
from rss6_pin.kinematics.rotations import exp_so3

E_Z = np.array([0.0, 0.0, 1.0])
N_BODIES = 14  # 6 input links, 6 couplers, platform, payload

#: Relative agreement target for the dynamics (brief): both sides are closed-form double-precision
#: computations whose round-off is ~1e-14 relative, amplified by at most cond(J) ~ 1e2 in J⁻ᵀ.
DYNAMICS_RTOL = 1e-9
#: Absolute floor added to max|τ| [N·m] so that near-zero torque vectors are not held to round-off;
#: torques here are ~0.2 N·m, so the floor changes the bound by less than 1 %.
TORQUE_FLOOR_NM = 1e-3


# ============================================================================= reference model
@dataclasses.dataclass(frozen=True)
class BodyMotion:
    """Velocities and accelerations of the 14 bodies for a batch of twists.

    Arrays of shape (..., 14, 3) for the kinematic quantities (world frame), bodies ordered
    input links 1-6, couplers 1-6, platform, payload; ``theta_*`` have shape (..., 6).
    """

    com_m: np.ndarray
    velocity_mps: np.ndarray
    omega_radps: np.ndarray
    acceleration_mps2: np.ndarray
    alpha_radps2: np.ndarray
    theta_rad: np.ndarray
    theta_dot_radps: np.ndarray
    theta_ddot_radps2: np.ndarray


def track_axes(design: rss6_pin.Design) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Motor points O_i and track axes x⁽ⁱ⁾, y⁽ⁱ⁾, z⁽ⁱ⁾ (world frame), each of shape (6, 3)."""
    lb = np.asarray(design.lambda_b)
    c, s, zero = np.cos(lb), np.sin(lb), np.zeros(6)
    x_axis = np.stack([c, s, zero], axis=1)
    y_axis = np.tile(E_Z, (6, 1))
    z_axis = np.stack([s, -c, zero], axis=1)
    return design.r_b * x_axis, x_axis, y_axis, z_axis


def platform_anchors(design: rss6_pin.Design) -> np.ndarray:
    """Spherical-joint points b_i in the platform frame [m], shape (6, 3)."""
    lp = np.asarray(design.lambda_p)
    return design.r_p * np.stack([np.cos(lp), np.sin(lp), np.zeros(6)], axis=1)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot product over the last axis."""
    return np.sum(a * b, axis=-1)


def body_motion(
    design: rss6_pin.Design,
    position_m: np.ndarray,
    rotation: np.ndarray,
    twist_world: np.ndarray,
    twist_dot_world: np.ndarray,
) -> BodyMotion:
    """CoM and angular velocities/accelerations of every body, from first principles.

    Parameters
    ----------
    position_m, rotation : ndarray, shapes (3,), (3, 3)
        Platform pose.
    twist_world, twist_dot_world : ndarray, shape (..., 6)
        ξ = [v; ω] and ξ̇ = [p̈; ω̇] (world frame); leading axes are a batch.

    Returns
    -------
    BodyMotion
        Velocities are linear in ξ; accelerations are linear in ξ̇ plus a quadratic term in ξ.
    """
    twist = np.asarray(twist_world, dtype=float)
    twist_dot = np.asarray(twist_dot_world, dtype=float)
    v, w = twist[..., None, :3], twist[..., None, 3:]  # (..., 1, 3)
    a, al = twist_dot[..., None, :3], twist_dot[..., None, 3:]

    origin, x_axis, y_axis, z_axis = track_axes(design)
    r_cb = platform_anchors(design) @ rotation.T  # R b_i, (6, 3)
    b_m = position_m + r_cb
    v_b = v + np.cross(w, r_cb)
    a_b = a + np.cross(al, r_cb) + np.cross(w, np.cross(w, r_cb))

    theta = rss6_pin.inverse_kinematics(design, position_m, rotation)
    cos, sin = np.cos(theta)[:, None], np.sin(theta)[:, None]
    u = cos * x_axis + sin * y_axis  # input-link direction O_i → A_i
    u_perp = -sin * x_axis + cos * y_axis  # = z⁽ⁱ⁾ × u = du/dθ
    a_m = origin + design.l1 * u
    e = b_m - a_m  # A_i → B_i, |e| = l2
    # l1 e·u' = z⁽ⁱ⁾ · ((A − O) × (B − A)): nonzero away from type-I singularities
    denominator = design.l1 * _dot(e, u_perp)

    theta_dot = _dot(e, v_b) / denominator  # (..., 6)
    v_a = design.l1 * theta_dot[..., None] * u_perp
    relative_v = v_b - v_a
    centripetal = design.l1 * theta_dot**2 * _dot(e, u) + _dot(relative_v, relative_v)
    theta_ddot = (_dot(e, a_b) + centripetal) / denominator
    a_a = design.l1 * (theta_ddot[..., None] * u_perp - theta_dot[..., None] ** 2 * u)

    # input links: rotation about the fixed motor axis through O_i
    link_com = origin + 0.5 * design.l1 * u
    link_v = 0.5 * design.l1 * theta_dot[..., None] * u_perp
    link_a = 0.5 * design.l1 * (theta_ddot[..., None] * u_perp - theta_dot[..., None] ** 2 * u)
    link_w = theta_dot[..., None] * z_axis
    link_al = theta_ddot[..., None] * z_axis

    # couplers: CoM at the midpoint, angular velocity d × ḋ (zero spin), angular acceleration d × d̈
    d = e / design.l2
    coupler_com = 0.5 * (a_m + b_m)
    coupler_v = 0.5 * (v_a + v_b)
    coupler_a = 0.5 * (a_a + a_b)
    coupler_w = np.cross(d, relative_v / design.l2)
    coupler_al = np.cross(d, (a_b - a_a) / design.l2)

    # payload: point fixed in the platform
    r_payload = rotation @ np.asarray(design.payload_offset)
    payload_v = v + np.cross(w, r_payload)
    payload_a = a + np.cross(al, r_payload) + np.cross(w, np.cross(w, r_payload))

    batch = twist.shape[:-1]

    def stack(*parts: np.ndarray) -> np.ndarray:
        return np.concatenate([np.broadcast_to(q, (*batch, q.shape[-2], 3)) for q in parts], axis=-2)

    return BodyMotion(
        com_m=np.concatenate([link_com, coupler_com, position_m[None], (position_m + r_payload)[None]]),
        velocity_mps=stack(link_v, coupler_v, v, payload_v),
        omega_radps=stack(link_w, coupler_w, w, w),
        acceleration_mps2=stack(link_a, coupler_a, a, payload_a),
        alpha_radps2=stack(link_al, coupler_al, al, al),
        theta_rad=theta,
        theta_dot_radps=theta_dot,
        theta_ddot_radps2=theta_ddot,
    )


def _cylinder_inertia(mass_kg: float, radius_m: float, length_m: float, axes: np.ndarray) -> np.ndarray:
    """World inertia about the CoM of solid cylinders with unit axes ``axes`` (k, 3), shape (k, 3, 3)."""
    axial = 0.5 * mass_kg * radius_m**2
    transverse = mass_kg * (3.0 * radius_m**2 + length_m**2) / 12.0
    outer = axes[:, :, None] * axes[:, None, :]
    return transverse * (np.eye(3) - outer) + axial * outer


def body_masses(design: rss6_pin.Design) -> np.ndarray:
    """Masses of the 14 bodies [kg], shape (14,)."""
    return np.array([design.m_l1] * 6 + [design.m_l2] * 6 + [design.m_p, design.payload_mass])


def body_inertias(design: rss6_pin.Design, position_m: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """World-frame inertia tensors about each body's CoM [kg·m²], shape (14, 3, 3).

    The input link carries the rotor inertia J_m about the motor axis (same angular velocity θ̇ z⁽ⁱ⁾, rotor
    CoM on that fixed axis, so lumping J_m z zᵀ into the link tensor is exact).
    """
    origin, x_axis, y_axis, z_axis = track_axes(design)
    theta = rss6_pin.inverse_kinematics(design, position_m, rotation)
    u = np.cos(theta)[:, None] * x_axis + np.sin(theta)[:, None] * y_axis
    links = _cylinder_inertia(design.m_l1, design.input_link_radius, design.l1, u)
    links = links + design.rotor_inertia * z_axis[:, :, None] * z_axis[:, None, :]
    b_m = position_m + platform_anchors(design) @ rotation.T
    d = (b_m - origin - design.l1 * u) / design.l2
    couplers = _cylinder_inertia(design.m_l2, design.coupler_radius, design.l2, d)
    radius, thickness = design.r_p, design.platform_thickness
    disc_body = design.m_p * np.diag([(3 * radius**2 + thickness**2) / 12] * 2 + [radius**2 / 2])
    platform = rotation @ disc_body @ rotation.T
    return np.concatenate([links, couplers, platform[None], np.zeros((1, 3, 3))])


def partial_velocities(
    design: rss6_pin.Design, position_m: np.ndarray, rotation: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """T_b split in its linear and angular parts, and the motor Jacobian J, all computed from scratch.

    Returns
    -------
    t_linear, t_angular : ndarray, shape (6, 14, 3)
        Entry [j, b] is the CoM velocity / angular velocity of body b for the unit twist e_j.
    jacobian : ndarray, shape (6, 6)
        θ̇ = J ξ.
    """
    motion = body_motion(design, position_m, rotation, np.eye(6), np.zeros((6, 6)))
    return motion.velocity_mps, motion.omega_radps, motion.theta_dot_radps.T


def generalized_force(
    design: rss6_pin.Design,
    position_m: np.ndarray,
    rotation: np.ndarray,
    twist_world: np.ndarray,
    twist_dot_world: np.ndarray,
) -> np.ndarray:
    """Jᵀ τ [N, N·m] needed to produce ξ̇ at state (pose, ξ): Newton-Euler of each body projected by T_bᵀ.

    Includes gravity (−g e_z on every CoM) and the motor viscous friction (the motor supplies +K_v θ̇).
    """
    t_linear, t_angular, jacobian = partial_velocities(design, position_m, rotation)
    motion = body_motion(design, position_m, rotation, twist_world, twist_dot_world)
    masses = body_masses(design)
    inertias = body_inertias(design, position_m, rotation)
    force = masses[:, None] * (motion.acceleration_mps2 + design.gravity_mps2 * E_Z)
    spin = np.einsum("bij,bj->bi", inertias, motion.omega_radps)
    moment = np.einsum("bij,bj->bi", inertias, motion.alpha_radps2) + np.cross(motion.omega_radps, spin)
    inertial = np.einsum("jbk,bk->j", t_linear, force) + np.einsum("jbk,bk->j", t_angular, moment)
    return inertial + jacobian.T @ (design.viscous_friction * motion.theta_dot_radps)


def reference_platform_dynamics(
    design: rss6_pin.Design, position_m: np.ndarray, rotation: np.ndarray, twist_world: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """M_x = Σ T_bᵀ M_b T_b (6, 6) and h_x (6,) such that Jᵀ τ = M_x ξ̇ + h_x."""
    t_linear, t_angular, _ = partial_velocities(design, position_m, rotation)
    masses = body_masses(design)
    inertias = body_inertias(design, position_m, rotation)
    mass_matrix = np.einsum("b,jbk,lbk->jl", masses, t_linear, t_linear) + np.einsum(
        "jbk,bkm,lbm->jl", t_angular, inertias, t_angular
    )
    bias = generalized_force(design, position_m, rotation, twist_world, np.zeros(6))
    return mass_matrix, bias


def reference_inverse_dynamics(
    design: rss6_pin.Design,
    position_m: np.ndarray,
    rotation: np.ndarray,
    twist_world: np.ndarray,
    twist_dot_world: np.ndarray,
) -> np.ndarray:
    """Motor torques τ_ref = J⁻ᵀ (M_x ξ̇ + h_x) [N·m], shape (6,)."""
    _, _, jacobian = partial_velocities(design, position_m, rotation)
    mass_matrix, bias = reference_platform_dynamics(design, position_m, rotation, twist_world)
    return np.linalg.solve(jacobian.T, mass_matrix @ twist_dot_world + bias)


def reference_forward_dynamics(
    design: rss6_pin.Design,
    position_m: np.ndarray,
    rotation: np.ndarray,
    twist_world: np.ndarray,
    tau_nm: np.ndarray,
) -> np.ndarray:
    """ξ̇ = M_x⁻¹ (Jᵀ τ − h_x), shape (6,)."""
    _, _, jacobian = partial_velocities(design, position_m, rotation)
    mass_matrix, bias = reference_platform_dynamics(design, position_m, rotation, twist_world)
    return np.linalg.solve(mass_matrix, jacobian.T @ tau_nm - bias)


def mechanical_energy(
    design: rss6_pin.Design, position_m: np.ndarray, rotation: np.ndarray, twist_world: np.ndarray
) -> float:
    """Σ ½ m |v|² + ½ ωᵀ I ω + m g z over the 14 bodies [J] (rotor included in the input links)."""
    motion = body_motion(design, position_m, rotation, twist_world, np.zeros(6))
    masses = body_masses(design)
    inertias = body_inertias(design, position_m, rotation)
    kinetic = 0.5 * np.sum(masses * _dot(motion.velocity_mps, motion.velocity_mps))
    kinetic += 0.5 * np.einsum("bi,bij,bj->", motion.omega_radps, inertias, motion.omega_radps)
    potential = design.gravity_mps2 * np.sum(masses * motion.com_m[:, 2])
    return float(kinetic + potential)


def holding_torque_virtual_work(design: rss6_pin.Design, position_m: np.ndarray, rotation: np.ndarray):
    """Static motor torques that hold the platform [N·m], by virtual work with lumped coupler masses.

    Mass points: m_l1 at the input-link midpoint, ½ m_l2 at A_i and ½ m_l2 at B_i (exact for gravity, the
    coupler CoM being the midpoint of A_iB_i), m_p at p, the payload at p + R c.  Equilibrium: the motor work
    balances the change of potential, τ · δθ = δU (i.e. τ·δθ + (−δU) = 0), with U = U_θ(θ) + U_x(x) and
    δθ = J δx, so τ = ∂U_θ/∂θ + J⁻ᵀ ∂U_x/∂x.  Uses the package Jacobian (a code path independent of the
    partial velocities above).
    """
    g = design.gravity_mps2
    theta = rss6_pin.inverse_kinematics(design, position_m, rotation)
    # height of the link CoM is ½ l1 sin θ, of A_i is l1 sin θ (y⁽ⁱ⁾ = e_z)
    du_dtheta = g * (design.m_l1 * 0.5 * design.l1 + 0.5 * design.m_l2 * design.l1) * np.cos(theta)
    r_cb = platform_anchors(design) @ rotation.T
    r_payload = rotation @ np.asarray(design.payload_offset)
    total_mass = design.m_p + design.payload_mass + 6 * 0.5 * design.m_l2
    # δz of a platform point p + r under δx = [δp; δφ] is e_z·δp + δφ·(r × e_z)
    moment = design.payload_mass * np.cross(r_payload, E_Z) + 0.5 * design.m_l2 * np.cross(r_cb, E_Z).sum(0)
    du_dx = g * np.concatenate([total_mass * E_Z, moment])
    jacobian = rss6_pin.kinematics.jacobian.jacobian(design, position_m, rotation)
    return du_dtheta + np.linalg.solve(jacobian.T, du_dx)


# ============================================================================= sampling helpers
def random_pose(rng: np.random.Generator, design: rss6_pin.Design) -> tuple[np.ndarray, np.ndarray]:
    """A reachable pose near home (±15 mm, ±0.08 rad roll/pitch/yaw), Γ_i ≥ 1e-3 m² for every leg."""
    home_m, _ = rss6_pin.home_pose(design)
    while True:
        position_m = home_m + rng.uniform(-0.015, 0.015, 3)
        rotation = rss6_pin.rpy(*rng.uniform(-0.08, 0.08, 3))
        if rss6_pin.gamma(design, position_m, rotation).min() >= 1e-3:
            return position_m, rotation


def _ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    """A random 3-vector of norm uniform in [0, radius]."""
    direction = rng.normal(size=3)
    return rng.uniform(0.0, radius) * direction / np.linalg.norm(direction)


def random_state(rng: np.random.Generator, design: rss6_pin.Design):
    """(position, rotation, twist, twist_dot) with |v| ≤ 0.1 m/s, |ω| ≤ 0.5 rad/s, |p̈| ≤ 1, |ω̇| ≤ 5."""
    position_m, rotation = random_pose(rng, design)
    twist = np.concatenate([_ball(rng, 0.1), _ball(rng, 0.5)])
    twist_dot = np.concatenate([_ball(rng, 1.0), _ball(rng, 5.0)])
    return position_m, rotation, twist, twist_dot


DESIGN = rss6_pin.Design.paper()
DESIGNS = {
    "no_payload": DESIGN,
    "payload_0.2kg": dataclasses.replace(DESIGN, payload_mass=0.2),
    "payload_0.2kg_offset": dataclasses.replace(
        DESIGN, payload_mass=0.2, payload_offset=(0.03, -0.02, 0.015)
    ),
}


def _exact_model(design: rss6_pin.Design):
    """The model under test (imported lazily so that the self-consistency tests run on their own)."""
    from rss6_pin.dynamics.exact import ExactModel

    return ExactModel(design)


def _assert_close(
    actual: np.ndarray, expected: np.ndarray, floor: float, rtol: float = DYNAMICS_RTOL
) -> None:
    """max|actual − expected| ≤ rtol (max|expected| + floor)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    bound = rtol * (np.abs(expected).max() + floor)
    error = np.abs(actual - expected).max()
    scale = np.abs(expected).max()
    assert error <= bound, f"max error {error:.3e} > bound {bound:.3e} (max|expected| = {scale:.3e})"


# ======================================================================= self-consistency of the reference
def test_reference_kinematics_match_package():
    """My θ̇ = J ξ row construction equals rss6_pin.kinematics.jacobian, and the legs close (|B − A| = l2).

    Tolerance 1e-12 relative: both are the same closed-form expression up to round-off.
    """
    rng = np.random.default_rng(1)
    for _ in range(10):
        position_m, rotation = random_pose(rng, DESIGN)
        _, _, jacobian = partial_velocities(DESIGN, position_m, rotation)
        _assert_close(jacobian, rss6_pin.kinematics.jacobian.jacobian(DESIGN, position_m, rotation), floor=0.0,
                      rtol=1e-12)
        residual = rss6_pin.kinematics.position.closure_residual(
            DESIGN, rss6_pin.inverse_kinematics(DESIGN, position_m, rotation), position_m, rotation
        )
        assert np.abs(residual).max() < 1e-12


def test_reference_accelerations_match_time_derivative_of_velocities():
    """The analytic θ̈ and body accelerations equal a central difference of the velocities along a path.

    Path: p(t) = p0 + v0 t + ½ a0 t², R(t) = exp(ω0 t + ½ α0 t²) R0 at t = 0 has exactly ξ = (v0, ω0) and
    ξ̇ = (a0, α0) (the angular velocity of exp(φ(t)) R0 at t = 0 is φ̇(0) = ω0 and its derivative is
    α0 + ½ ω0 × ω0 = α0).  Step 1e-5 s: central-difference error O(h²·|d³/dt³|) ~ 1e-10 relative, round-off
    ~1e-16/1e-5 = 1e-11; tolerance 1e-7 relative leaves a wide margin while catching any wrong term (those are
    O(1) relative).
    """
    rng = np.random.default_rng(2)
    step_s = 1e-5
    for design in DESIGNS.values():
        position_m, rotation, twist, twist_dot = random_state(rng, design)

        def velocities_at(t, design=design, position_m=position_m, rotation=rotation, twist=twist,
                          twist_dot=twist_dot):
            phi = twist[3:] * t + 0.5 * twist_dot[3:] * t**2
            pos = position_m + twist[:3] * t + 0.5 * twist_dot[:3] * t**2
            rot = exp_so3(phi) @ rotation
            # world angular velocity of exp(φ) R0: dexp(φ) φ̇ (left Jacobian), to O(|φ|³)
            phi_dot = twist[3:] + twist_dot[3:] * t
            omega = phi_dot + 0.5 * np.cross(phi, phi_dot) + np.cross(phi, np.cross(phi, phi_dot)) / 6.0
            twist_t = np.concatenate([twist[:3] + twist_dot[:3] * t, omega])
            m = body_motion(design, pos, rot, twist_t, np.zeros(6))
            return m.velocity_mps, m.omega_radps, m.theta_dot_radps

        plus, minus = velocities_at(step_s), velocities_at(-step_s)
        motion = body_motion(design, position_m, rotation, twist, twist_dot)
        analytic = (motion.acceleration_mps2, motion.alpha_radps2, motion.theta_ddot_radps2)
        for fd_plus, fd_minus, exact in zip(plus, minus, analytic, strict=True):
            _assert_close((fd_plus - fd_minus) / (2 * step_s), exact, floor=1e-3, rtol=1e-7)


def test_reference_mass_matrix_symmetric_positive_definite_and_linear():
    """M_x is symmetric PD, and generalized_force is affine in ξ̇ with slope M_x (M_x ξ̇ + h_x).

    Tolerances: symmetry holds by construction (Σ TᵀMT) to round-off (1e-14 relative); the affine identity
    is a re-association of the same sums, 1e-12 relative.
    """
    rng = np.random.default_rng(3)
    for design in DESIGNS.values():
        position_m, rotation, twist, twist_dot = random_state(rng, design)
        mass_matrix, bias = reference_platform_dynamics(design, position_m, rotation, twist)
        np.testing.assert_allclose(mass_matrix, mass_matrix.T, rtol=0, atol=1e-14 * np.abs(mass_matrix).max())
        assert np.linalg.eigvalsh(mass_matrix).min() > 0.0
        _assert_close(
            generalized_force(design, position_m, rotation, twist, twist_dot),
            mass_matrix @ twist_dot + bias, floor=1e-3, rtol=1e-12,
        )


def test_reference_kinetic_energy_is_quadratic_form_of_mass_matrix():
    """Σ ½ m v² + ½ ωᵀ I ω equals ½ ξᵀ M_x ξ (1e-12 relative: same sums, different order)."""
    rng = np.random.default_rng(4)
    zero_g = dataclasses.replace(DESIGNS["payload_0.2kg_offset"], gravity_mps2=0.0)
    position_m, rotation, twist, _ = random_state(rng, zero_g)
    mass_matrix, _ = reference_platform_dynamics(zero_g, position_m, rotation, twist)
    kinetic = mechanical_energy(zero_g, position_m, rotation, twist)
    assert abs(kinetic - 0.5 * twist @ mass_matrix @ twist) <= 1e-12 * kinetic


@pytest.mark.parametrize("name", list(DESIGNS))
def test_reference_rest_torque_equals_virtual_work(name):
    """τ_ref at rest (ξ = ξ̇ = 0) equals the lumped-mass virtual-work holding torque, at home and elsewhere.

    Two independent derivations (Newton-Euler of distributed bodies vs. potential gradient of lumped
    points) of the same quantity; 1e-10 relative covers round-off amplified by cond(J).
    """
    design = DESIGNS[name]
    rng = np.random.default_rng(5)
    poses = [rss6_pin.home_pose(design)] + [random_pose(rng, design) for _ in range(5)]
    for position_m, rotation in poses:
        tau_ref = reference_inverse_dynamics(design, position_m, rotation, np.zeros(6), np.zeros(6))
        expected = holding_torque_virtual_work(design, position_m, rotation)
        _assert_close(tau_ref, expected, floor=0.0, rtol=1e-10)


def test_holding_torque_values_at_home():
    """At home the holding torque has a closed form; record its values.

    At θ = 0, R = I every input link is horizontal and, by the 3-fold symmetry, every leg carries one sixth
    of the platform-side weight W = g (m_p + m_payload + 6 · ½ m_l2) (payload at p).  The coupler force then
    has a vertical component W/6 and a torque arm l1 about the motor axis, so
    τ_i = g l1 (½ m_l1 + ½ m_l2) + l1 W / 6.
    Values: 0.2071381 N·m per motor without payload (the lead's ≈0.207), 0.2339521 N·m with 0.2 kg at p.
    Tolerance 1e-12 relative: two closed forms of the same number.
    """
    for name, expected_nm in (("no_payload", 0.2071381), ("payload_0.2kg", 0.2339521)):
        design = DESIGNS[name]
        weight_n = design.gravity_mps2 * (design.m_p + design.payload_mass + 3 * design.m_l2)
        link_part_nm = design.gravity_mps2 * design.l1 * 0.5 * (design.m_l1 + design.m_l2)
        closed_form_nm = link_part_nm + design.l1 * weight_n / 6
        tau = holding_torque_virtual_work(design, *rss6_pin.home_pose(design))
        _assert_close(tau, np.full(6, closed_form_nm), floor=0.0, rtol=1e-12)
        assert abs(closed_form_nm - expected_nm) < 1e-7


def _dexp_inverse(phi: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """φ̇ from the world angular velocity ω for R = exp(φ) R_n, truncated after the φ² term.

    The truncation error is O(|φ|⁴ |ω|) = O(h⁴) within one step, i.e. O(h⁵) local, which keeps RKMK 4th order.
    """
    return omega - 0.5 * np.cross(phi, omega) + np.cross(phi, np.cross(phi, omega)) / 12.0


def integrate_rkmk4(dynamics, position_m, rotation, twist, step_s: float, n_steps: int):
    """Runge-Kutta-Munthe-Kaas (RK4) on (p, R, ξ): R stays exactly on SO(3).

    ``dynamics(p, R, ξ)`` returns ξ̇.  Each step integrates (p, φ, ξ) with R = exp(φ) R_n, φ(0) = 0,
    by classic RK4, then sets R_{n+1} = exp(φ) R_n.  Returns the list of states (p, R, ξ).
    """

    def rate(state, base_rotation):
        pos, phi, xi = state[:3], state[3:6], state[6:]
        xi_dot = dynamics(pos, exp_so3(phi) @ base_rotation, xi)
        return np.concatenate([xi[:3], _dexp_inverse(phi, xi[3:]), xi_dot])

    states = [(position_m, rotation, twist)]
    for _ in range(n_steps):
        pos, rot, xi = states[-1]
        y = np.concatenate([pos, np.zeros(3), xi])
        k1 = rate(y, rot)
        k2 = rate(y + 0.5 * step_s * k1, rot)
        k3 = rate(y + 0.5 * step_s * k2, rot)
        k4 = rate(y + step_s * k3, rot)
        y = y + step_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append((y[:3], exp_so3(y[3:6]) @ rot, y[6:]))
    return states


def passive_energy_drift(dynamics, design: rss6_pin.Design, step_s: float, duration_s: float = 0.05) -> float:
    """Largest |E(t) − E(0)| [J] along an unactuated motion from home with a small initial twist.

    The system with τ = 0 and K_v = 0 is conservative: gravity is the only applied force and the joints are
    ideal, so E = KE + PE (evaluated with the reference formulas) is a constant of the exact motion.  In
    0.05 s the platform sinks ≈ 10 mm and min Γ stays ≈ 0.02 m², well inside the workspace.
    """
    position_m, rotation = rss6_pin.home_pose(design)
    twist = np.array([0.02, -0.01, 0.05, 0.2, -0.1, 0.3])
    states = integrate_rkmk4(dynamics, position_m, rotation, twist, step_s, round(duration_s / step_s))
    energy_j = np.array([mechanical_energy(design, *state) for state in states])
    assert min(rss6_pin.gamma(design, p, r).min() for p, r, _ in states) > 1e-3
    return float(np.abs(energy_j - energy_j[0]).max())


PASSIVE_DESIGN = dataclasses.replace(DESIGNS["payload_0.2kg_offset"], viscous_friction=0.0)


def _check_fourth_order_energy_conservation(dynamics) -> None:
    """RK4 energy drift at h = 2.5 ms and 1.25 ms: ratio ≥ 8 (4th order gives 16) and < 1e-8 J at 1.25 ms.

    Measured for the reference model: 9.7e-9 J and 6.0e-10 J (ratio 16.1), while the kinetic energy grows
    from 0.004 J to 0.17 J (total E ≈ 1.66 J).  A wrong term in ξ̇ of relative size ε shows as an O(ε) drift
    independent of h, which breaks the ratio; the 1e-8 J bound leaves a factor 16 over the measured drift.
    """
    coarse = passive_energy_drift(dynamics, PASSIVE_DESIGN, 2.5e-3)
    fine = passive_energy_drift(dynamics, PASSIVE_DESIGN, 1.25e-3)
    assert fine < 1e-8, f"energy drift {fine:.3e} J"
    assert coarse / fine >= 8.0, f"drift ratio {coarse / fine:.2f} (coarse {coarse:.3e} J, fine {fine:.3e} J)"


def test_reference_passive_motion_conserves_energy():
    """Self-consistency: my own forward dynamics (M_x⁻¹(−h_x), τ = 0, K_v = 0) conserves KE + PE."""
    _check_fourth_order_energy_conservation(
        lambda p, r, xi: reference_forward_dynamics(PASSIVE_DESIGN, p, r, xi, np.zeros(6))
    )


# ======================================================================= ExactModel against the reference
@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_inverse_dynamics_matches_reference(name):
    """ExactModel.inverse_dynamics equals τ_ref = J⁻ᵀ(M_x ξ̇ + h_x) on 20 random states (DYNAMICS_RTOL)."""
    design = DESIGNS[name]
    model = _exact_model(design)
    rng = np.random.default_rng(10)
    for _ in range(20):
        position_m, rotation, twist, twist_dot = random_state(rng, design)
        tau_ref = reference_inverse_dynamics(design, position_m, rotation, twist, twist_dot)
        tau = model.inverse_dynamics(position_m, rotation, twist, twist_dot)
        _assert_close(tau, tau_ref, floor=TORQUE_FLOOR_NM)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_platform_dynamics_matches_reference(name):
    """platform_dynamics gives my M_x [kg, kg·m, kg·m²] and h_x [N, N·m] (DYNAMICS_RTOL).

    Floors: 1e-3 of the typical size of each (M_x entries ~1 kg, h_x ~ 10 N), so the floor is < 1 % of the
    bound.
    """
    design = DESIGNS[name]
    model = _exact_model(design)
    rng = np.random.default_rng(11)
    for _ in range(10):
        position_m, rotation, twist, _ = random_state(rng, design)
        mass_ref, bias_ref = reference_platform_dynamics(design, position_m, rotation, twist)
        mass, bias = model.platform_dynamics(position_m, rotation, twist)
        _assert_close(mass, mass_ref, floor=1e-3)
        _assert_close(bias, bias_ref, floor=1e-2)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_forward_dynamics_matches_reference(name):
    """forward_dynamics gives my M_x⁻¹(Jᵀτ − h_x) for torques around the holding torque.

    Tolerance DYNAMICS_RTOL relative to max|ξ̇| plus a floor of 1e-2 (ξ̇ entries are ~1-10 m/s², rad/s²);
    one extra solve with M_x (cond ~3e2) keeps the round-off below 1e-12.
    """
    design = DESIGNS[name]
    model = _exact_model(design)
    rng = np.random.default_rng(12)
    for _ in range(10):
        position_m, rotation, twist, _ = random_state(rng, design)
        tau_nm = holding_torque_virtual_work(design, position_m, rotation) + rng.uniform(-0.05, 0.05, 6)
        expected = reference_forward_dynamics(design, position_m, rotation, twist, tau_nm)
        _assert_close(model.forward_dynamics(position_m, rotation, twist, tau_nm), expected, floor=1e-2)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_motor_dynamics_matches_reference(name):
    """motor_dynamics(θ, θ̇) gives M = J⁻ᵀ M_x J⁻¹ and h = J⁻ᵀ(h_x − M_x J⁻¹ J̇ξ), with ξ = J⁻¹ θ̇.

    (From θ̈ = J ξ̇ + J̇ξ, where J̇ξ is my θ̈ at ξ̇ = 0.)  The model finds the pose by forward kinematics,
    which converges to round-off (Newton, closure tolerance 1e-12 m); its effect on M and h is ≲1e-10
    relative, inside DYNAMICS_RTOL.
    """
    design = DESIGNS[name]
    model = _exact_model(design)
    rng = np.random.default_rng(13)
    for _ in range(10):
        position_m, rotation, twist, _ = random_state(rng, design)
        theta_rad = rss6_pin.inverse_kinematics(design, position_m, rotation)
        _, _, jacobian = partial_velocities(design, position_m, rotation)
        theta_dot = jacobian @ twist
        mass_x, bias_x = reference_platform_dynamics(design, position_m, rotation, twist)
        jdot_xi = body_motion(design, position_m, rotation, twist, np.zeros(6)).theta_ddot_radps2
        inverse = np.linalg.inv(jacobian)
        mass_ref = inverse.T @ mass_x @ inverse
        bias_ref = inverse.T @ (bias_x - mass_x @ inverse @ jdot_xi)
        mass, bias = model.motor_dynamics(theta_rad, theta_dot)
        _assert_close(mass, mass_ref, floor=1e-5)  # entries ~1e-3 kg·m²
        _assert_close(bias, bias_ref, floor=TORQUE_FLOOR_NM)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_exact_holding_torque_matches_virtual_work(name):
    """gravity(θ_home) and inverse_dynamics(home, 0, 0) equal the virtual-work holding torque to 1e-10.

    Also at 5 random poses for gravity(θ).  1e-10 relative: closed forms, round-off ×cond(J) ~1e-13.
    """
    design = DESIGNS[name]
    model = _exact_model(design)
    position_m, rotation = rss6_pin.home_pose(design)
    expected = holding_torque_virtual_work(design, position_m, rotation)
    theta_home = rss6_pin.inverse_kinematics(design, position_m, rotation)
    _assert_close(model.gravity_torque(theta_home), expected, floor=0.0, rtol=1e-10)
    at_rest = model.inverse_dynamics(position_m, rotation, np.zeros(6), np.zeros(6))
    _assert_close(at_rest, expected, floor=0.0, rtol=1e-10)
    rng = np.random.default_rng(14)
    for _ in range(5):
        position_m, rotation = random_pose(rng, design)
        theta_rad = rss6_pin.inverse_kinematics(design, position_m, rotation)
        expected = holding_torque_virtual_work(design, position_m, rotation)
        _assert_close(model.gravity_torque(theta_rad), expected, floor=0.0, rtol=1e-10)


def test_exact_passive_motion_conserves_energy():
    """ExactModel.forward_dynamics with τ = 0, K_v = 0 conserves KE + PE (computed by the reference)."""
    model = _exact_model(PASSIVE_DESIGN)
    _check_fourth_order_energy_conservation(
        lambda p, r, xi: model.forward_dynamics(p, r, xi, np.zeros(6))
    )
