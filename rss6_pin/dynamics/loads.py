"""Joint loads of the closed chain: the force at every joint, from the exact constrained dynamics.

``pinocchio.constraintDynamics`` solves the KKT system of the open tree and its six loop closures
(:mod:`rss6_pin.dynamics.model`); its multipliers are the closure forces.  Pinocchio's sign convention
(``constrained-dynamics.hxx``: the solution's multiplier block is −λ and ``contact_force`` = λ, so that
M ddq + b = τ + Gᵀλ): ``RigidConstraintData.contact_force`` of closure i is the force on the first body
of the constraint, the coupler end ``b_i_coupler``, expressed in that frame's LOCAL axes; the platform
receives −λ at B_i.  The tests prove this on a known answer (the symmetric home pose at rest).

From the force at B_i, Newton-Euler of each body gives the rest (world frame, SI; g = (0, 0, −g)):

- coupler i (mass m₂, centre of mass on its axis at A_i + f (B_i − A_i); spherical joints at both
  ends transmit no moment):  F_A = m₂ (a_c2 − g) + F_B;
- input link i (mass m₁, centre of mass c₁, inertia I_O about O_i, turning about the fixed axis z_i
  with ω = θ̇ z_i, α = θ̈ z_i):  F_O = m₁ (a_c1 − g) + F_A, and about O_i
  M_O + (τ − K_v θ̇ − J_m θ̈) z_i = I_O α + ω × I_O ω + (A_i − O_i) × F_A − (c₁ − O_i) × m₁ g.

The rotor inertia J_m and the viscous friction K_v act about z_i only, as does the motor torque: the
bearing moment reported is M_O with its z_i component removed.  Accelerations come from the solved
motion: a_A = α × r_OA + ω × (ω × r_OA), a_B = p̈ + ω̇_p × r_pB + ω_p × (ω_p × r_pB), and, the
acceleration field of a rigid body being affine, a_c2 = a_A + f (a_B − a_A).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array, vector
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, SingularPoseError
from rss6_pin.kinematics.jacobian import SINGULAR_CONDITION, jacobian
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, reachable, sample_poses
from rss6_pin.kinematics.position import (
    as_poses,
    base_points,
    input_link_tips,
    motor_axes,
    platform_joint_points,
    track_rotations,
)
from rss6_pin.kinematics.rotations import cross

from .exact import ExactModel, State, twist_dot_from_local

#: Largest closure residual [m] of a state whose loads are computed: assembled states close to ~1e-15 m and
#: forward kinematics to 1e-12 m; a state 1 nm off the manifold is not one of the mechanism's.
CLOSURE_LIMIT_M = 1e-9

#: The magnitudes that size the joints, in the order reports list them (see :func:`load_magnitudes`).
PEAK_QUANTITIES = (
    "platform_force_n",
    "coupler_force_a_n",
    "bearing_force_n",
    "bearing_moment_nm",
    "motor_torque_nm",
    "coupler_tension_n",
    "coupler_compression_n",
)


@dataclass(frozen=True)
class JointLoads:
    """Loads at the joints of the six legs (world frame, SI).

    Every array has a leading axis N when evaluated along a motion, none for one state.

    Attributes
    ----------
    platform_force_n : ndarray, shape (..., 6, 3)
        Force that coupler i exerts on the platform at B_i [N].
    coupler_force_a_n : ndarray, shape (..., 6, 3)
        Force that input link i exerts on coupler i at A_i [N].
    bearing_force_n : ndarray, shape (..., 6, 3)
        Force that the base exerts on input link i at its bearing O_i [N].
    bearing_moment_nm : ndarray, shape (..., 6, 3)
        Moment about O_i that the bearing exerts on input link i, its component along the motor axis
        z_i removed (that one is the motor's) [N·m].
    motor_torque_nm : ndarray, shape (..., 6)
        The motor torques τ_i applied [N·m].
    coupler_axial_force_n : ndarray, shape (..., 6)
        Axial force of coupler i, tension > 0, compression < 0: −platform_force_n[i] · u_i with
        u_i = (B_i − A_i) / l2 [N].
    """

    platform_force_n: np.ndarray
    coupler_force_a_n: np.ndarray
    bearing_force_n: np.ndarray
    bearing_moment_nm: np.ndarray
    motor_torque_nm: np.ndarray
    coupler_axial_force_n: np.ndarray


@dataclass(frozen=True)
class _Bodies:
    """Inertial parameters of one leg's moving bodies, as the Pinocchio model holds them."""

    link_mass_kg: float
    link_com_m: np.ndarray          # (3,) centre of mass in the input-link frame R_i Rz(θ_i)
    link_inertia_o_kg_m2: np.ndarray  # (3, 3) rotational inertia about O_i, input-link frame
    coupler_mass_kg: float
    coupler_com_fraction: float     # centre of mass at A_i + f (B_i − A_i)


@dataclass(frozen=True)
class _Motion:
    """Solved motion of N states and the closure forces on the platform, world frame."""

    theta_rad: np.ndarray           # (N, 6)
    theta_dot: np.ndarray           # (N, 6)
    theta_ddot: np.ndarray          # (N, 6)
    position_m: np.ndarray          # (N, 3)
    rotation: np.ndarray            # (N, 3, 3)
    omega_rad_s: np.ndarray         # (N, 3)
    twist_dot: np.ndarray           # (N, 6) [p̈; ω̇]
    platform_force_n: np.ndarray    # (N, 6, 3)
    tau_nm: np.ndarray              # (N, 6)


def joint_loads(exact: ExactModel, state: State, tau_nm: ArrayLike) -> JointLoads:
    """Joint loads of one assembled state under motor torques τ (no leading axis).

    Parameters
    ----------
    exact : ExactModel
    state : State
        An assembled state (:meth:`ExactModel.assemble` or :meth:`ExactModel.assemble_motors`).
    tau_nm : array_like, shape (6,)
        Motor torques [N·m].

    Raises
    ------
    SingularPoseError
        At a type I or type II singularity, where the closure forces are not determined.
    """
    if not isinstance(state, State):
        raise InvalidInputError("state", type(state).__name__, "must be a State (ExactModel.assemble)")
    if not state.closure_position_m <= CLOSURE_LIMIT_M:
        raise InvalidInputError("state.closure_position_m", state.closure_position_m,
                                f"must be <= {CLOSURE_LIMIT_M:g} m: the state is not on the constraint manifold")
    tau = vector("tau_nm", tau_nm, 6)
    jacobian(exact.design, state.position, state.rotation)  # raises SingularPoseError at type I / II
    return _squeeze(_leg_loads(exact.design, _bodies(exact), _solve(exact, [state], [tau])))


def joint_loads_from_motion(
    exact: ExactModel, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, twist_dot: ArrayLike
) -> JointLoads:
    """Joint loads that realise a platform motion exactly (τ from the exact inverse dynamics).

    Parameters
    ----------
    exact : ExactModel
    position, rotation : array_like, shapes (3,), (3, 3) or (N, 3), (N, 3, 3)
        Platform pose(s), world frame [m].
    twist, twist_dot : array_like, shape (6,) or (N, 6)
        World twist ξ = [v; ω] [m/s, rad/s] and its plain time derivative ξ̇ = [p̈; ω̇] (SPEC).

    Returns
    -------
    JointLoads
        With a leading axis N when N poses were given, none for one pose.
    """
    p, r, single = as_poses(position, rotation)
    xi = _twists("twist", twist, len(p), single)
    xi_dot = _twists("twist_dot", twist_dot, len(p), single)
    taus = [exact.inverse_dynamics(p[k], r[k], xi[k], xi_dot[k]) for k in range(len(p))]
    states = [exact.assemble(p[k], r[k], xi[k]) for k in range(len(p))]
    loads = _leg_loads(exact.design, _bodies(exact), _solve(exact, states, taus))
    return _squeeze(loads) if single else loads


def static_loads(exact: ExactModel, position: ArrayLike, rotation: ArrayLike) -> JointLoads:
    """Joint loads at rest (gravity and payload) at one pose or N poses (world frame)."""
    p, _, single = as_poses(position, rotation)
    zero = np.zeros(6) if single else np.zeros((len(p), 6))
    return joint_loads_from_motion(exact, position, rotation, zero, zero)


def _twists(field: str, value: ArrayLike, count: int, single: bool) -> np.ndarray:
    array = finite_array(field, value)
    if single and array.shape == (6,):
        return array[None]
    if array.shape != (count, 6):
        expected = "(6,)" if single else f"({count}, 6), one per pose"
        raise InvalidInputError(field, array.shape, f"must have shape {expected}")
    return array


# ------------------------------------------------------------------------------ the KKT forces
def _solve(exact: ExactModel, states: Sequence[State], taus: Sequence[np.ndarray]) -> _Motion:
    """Constrained dynamics of each state under its torques: accelerations and the forces on the platform."""
    rows = []
    for state, tau in zip(states, taus, strict=True):
        ddq = exact.tree_acceleration(state, tau)
        force = -np.array([cd.oMc1.rotation @ cd.contact_force.linear for cd in exact.constraint_data])
        if not (np.all(np.isfinite(ddq)) and np.all(np.isfinite(force))):
            raise SingularPoseError("type II (closure forces not determined)", np.inf, SINGULAR_CONDITION)
        idx = exact.chain.platform_v
        xi_dot = twist_dot_from_local(state.rotation, state.v[idx], ddq[idx])
        rows.append((state.theta, state.theta_dot, ddq[exact.chain.motor_v], state.position, state.rotation,
                     state.twist[3:], xi_dot, force, np.asarray(tau, dtype=float)))
    return _Motion(*(np.array(column) for column in zip(*rows, strict=True)))


def _bodies(exact: ExactModel) -> _Bodies:
    """The input link's and the coupler's inertial parameters from ``exact.model`` (the same for every leg)."""
    model, chain = exact.model, exact.chain
    by_v = {model.joints[j].idx_v: j for j in range(1, model.njoints)}
    link = model.inertias[by_v[int(chain.motor_v[0])]]
    coupler = model.inertias[model.frames[int(chain.coupler_frames[0])].parentJoint]
    lever = np.array(link.lever)
    inertia_o = np.array(link.inertia) + link.mass * (lever @ lever * np.eye(3) - np.outer(lever, lever))
    return _Bodies(
        link_mass_kg=float(link.mass), link_com_m=lever, link_inertia_o_kg_m2=inertia_o,
        coupler_mass_kg=float(coupler.mass), coupler_com_fraction=float(coupler.lever[0] / exact.design.l2),
    )


# ------------------------------------------------------------------------------ Newton-Euler
def _leg_loads(design: Design, bodies: _Bodies, motion: _Motion) -> JointLoads:
    """Newton-Euler of every coupler and input link, vectorised over (N, 6) (module docstring)."""
    g = np.array([0.0, 0.0, -design.gravity_mps2])
    z = motor_axes(design)
    omega = motion.theta_dot[..., None] * z
    alpha = motion.theta_ddot[..., None] * z
    tips = input_link_tips(design, motion.theta_rad)
    r_oa = tips - base_points(design)
    acc_a = cross(alpha, r_oa) + cross(omega, cross(omega, r_oa))
    joints_b = platform_joint_points(design, motion.position_m, motion.rotation)
    r_pb = joints_b - motion.position_m[:, None]
    w_p, dw_p = motion.omega_rad_s[:, None], motion.twist_dot[:, None, 3:]
    acc_b = motion.twist_dot[:, None, :3] + cross(dw_p, r_pb) + cross(w_p, cross(w_p, r_pb))
    acc_c2 = acc_a + bodies.coupler_com_fraction * (acc_b - acc_a)
    force_b = motion.platform_force_n
    force_a = bodies.coupler_mass_kg * (acc_c2 - g) + force_b
    frames = _link_frames(design, motion.theta_rad)
    r_c1 = frames @ bodies.link_com_m
    acc_c1 = cross(alpha, r_c1) + cross(omega, cross(omega, r_c1))
    force_o = bodies.link_mass_kg * (acc_c1 - g) + force_a
    inertia = frames @ bodies.link_inertia_o_kg_m2 @ np.swapaxes(frames, -1, -2)
    momentum_rate = np.einsum("...ij,...j->...i", inertia, alpha) + cross(
        omega, np.einsum("...ij,...j->...i", inertia, omega))
    moment = momentum_rate + cross(r_oa, force_a) - cross(r_c1, bodies.link_mass_kg * g)
    moment_perp = moment - np.sum(moment * z, axis=-1, keepdims=True) * z
    axial = -np.sum(force_b * (joints_b - tips), axis=-1) / design.l2
    return JointLoads(
        platform_force_n=force_b, coupler_force_a_n=force_a, bearing_force_n=force_o,
        bearing_moment_nm=moment_perp, motor_torque_nm=motion.tau_nm, coupler_axial_force_n=axial,
    )


def _link_frames(design: Design, theta_rad: np.ndarray) -> np.ndarray:
    """Input-link frames R_i Rz(θ_i) in the world frame (columns: along O_iA_i, normal, z_i), (N, 6, 3, 3)."""
    tracks = track_rotations(design)
    c, s = np.cos(theta_rad)[..., None], np.sin(theta_rad)[..., None]
    x = c * tracks[:, :, 0] + s * tracks[:, :, 1]
    y = -s * tracks[:, :, 0] + c * tracks[:, :, 1]
    return np.stack([x, y, np.broadcast_to(tracks[:, :, 2], x.shape)], axis=-1)


def _squeeze(loads: JointLoads) -> JointLoads:
    return JointLoads(**{name: value[0] for name, value in vars(loads).items()})


# ------------------------------------------------------------------------------ magnitudes, peaks
def load_magnitudes(loads: JointLoads) -> dict[str, np.ndarray]:
    """The sizing magnitudes of :data:`PEAK_QUANTITIES`, each of shape (..., 6).

    Vector loads give their Euclidean norm, the motor torque its absolute value, and the coupler's
    axial force its tension max(N, 0) and its compression max(−N, 0) separately.
    """
    axial = loads.coupler_axial_force_n
    return {
        "platform_force_n": np.linalg.norm(loads.platform_force_n, axis=-1),
        "coupler_force_a_n": np.linalg.norm(loads.coupler_force_a_n, axis=-1),
        "bearing_force_n": np.linalg.norm(loads.bearing_force_n, axis=-1),
        "bearing_moment_nm": np.linalg.norm(loads.bearing_moment_nm, axis=-1),
        "motor_torque_nm": np.abs(loads.motor_torque_nm),
        "coupler_tension_n": np.maximum(axial, 0.0),
        "coupler_compression_n": np.maximum(-axial, 0.0),
    }


@dataclass(frozen=True)
class LoadPeaks:
    """Peak magnitude per joint of each quantity along N samples, and the sample where it occurs.

    Attributes
    ----------
    peak : dict of str to ndarray, shape (6,)
        Per quantity of :data:`PEAK_QUANTITIES`, the largest magnitude of each leg's joint [N or N·m].
    sample : dict of str to ndarray of int, shape (6,)
        The index of the sample where it occurs.
    """

    peak: dict[str, np.ndarray]
    sample: dict[str, np.ndarray]

    def to_dict(self) -> dict[str, list[float]]:
        """The peaks as plain lists (JSON), keyed by quantity."""
        return {name: [float(v) for v in values] for name, values in self.peak.items()}


def load_peaks(loads: JointLoads) -> LoadPeaks:
    """Peaks of :func:`load_magnitudes` over the leading axis of loads evaluated along N samples."""
    magnitudes = load_magnitudes(loads)
    if magnitudes["motor_torque_nm"].ndim != 2:
        raise InvalidInputError("loads", magnitudes["motor_torque_nm"].shape, "must hold N samples, shape (N, 6)")
    index = {name: np.argmax(values, axis=0) for name, values in magnitudes.items()}
    return LoadPeaks(
        peak={name: np.take_along_axis(values, index[name][None], 0)[0] for name, values in magnitudes.items()},
        sample=index,
    )


# ------------------------------------------------------------------------------ worst static case
@dataclass(frozen=True)
class WorstStaticLoads:
    """The worst static (at rest) joint loads over a pose box, for sizing.

    Attributes
    ----------
    peaks : LoadPeaks
        Peak magnitude per quantity and joint over the poses searched.
    pose_coordinates : dict of str to ndarray, shape (6, 6)
        Per quantity, for each leg, the pose [dx, dy, dz, roll, pitch, yaw] (offset from home [m],
        angles [rad]) where its peak occurs.
    box : PoseBox
        The box searched.
    pose_count : int
        How many reachable poses were evaluated (the box's reachable corners and centre, then random samples).
    """

    peaks: LoadPeaks
    pose_coordinates: dict[str, np.ndarray]
    box: PoseBox
    pose_count: int

    def to_dict(self) -> dict:
        """A JSON-ready summary (SI)."""
        return {
            "box": self.box.to_dict(), "pose_count": self.pose_count, "peaks": self.peaks.to_dict(),
            "pose_coordinates": {name: c.tolist() for name, c in self.pose_coordinates.items()},
        }


def worst_static_loads(
    design: Design, box: PoseBox, samples: int, rng: np.random.Generator, margin_m2: float = 1e-3,
) -> WorstStaticLoads:
    """Largest static joint loads over the reachable poses of ``box``: its corners and centre, then samples.

    Static loads are smooth in the pose and mostly largest at the box's edges, so every reachable corner of
    the box and its centre are evaluated before ``samples`` uniform random poses
    (:func:`rss6_pin.kinematics.poses.sample_poses`, every leg kept at Γ_i > ``margin_m2`` from its type I
    boundary).  The result is a sampled estimate of the supremum (a lower bound of it), not a proof:
    some loads peak inside the box, between the samples.
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidInputError("rng", type(rng).__name__, "must be a numpy.random.Generator")
    bounds = box.bounds
    corners = np.unique(np.array(np.meshgrid(*bounds, indexing="ij")).reshape(6, -1).T, axis=0)
    corners = np.concatenate([corners, bounds.mean(axis=1)[None]])
    corners = corners[reachable(design, corners, margin_m2)]
    coordinates = np.concatenate([corners, sample_poses(design, box, samples, rng, margin_m2)])
    position, rotation = poses_from_coordinates(design, coordinates)
    peaks = load_peaks(static_loads(ExactModel(design), position, rotation))
    where = {name: coordinates[index] for name, index in peaks.sample.items()}
    return WorstStaticLoads(peaks=peaks, pose_coordinates=where, box=box, pose_count=len(coordinates))
