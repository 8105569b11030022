"""Exact constrained dynamics of the 6-RSS manipulator on Pinocchio.

The open tree of :mod:`rss6_pin.dynamics.model` has nv = 24 velocities; the six loop
closures G v = 0 (18 rows, one 3-D point constraint per leg) leave six.  Two
choices of the six independent velocities give the two faces of one model:

- motor coordinates θ̇:       τ = M(θ) θ̈ + h(θ, θ̇)
- platform coordinates ξ:     Jᵀτ = M_x ξ̇ + h_x,   with θ̇ = J ξ (Eq. 11)

Both are tangent-space (null-space) projections of the tree dynamics: with
v = S u for the independent velocities u (G S = 0) and a = S u̇ + a₀
(G a₀ = −Ġv), the projected equations are Sᵀ(M a + b) = Sᵀ τ_joints.  The time
stepping (:class:`StepSolver`) solves the exact KKT system of
``pinocchio.constraintDynamics`` with zero proximal regularisation (mu = 0): in
compiled code (:mod:`rss6_pin.dynamics.plant_kernels`) or, with ``engine="numpy"``, with
Pinocchio's own solve.

Two implementations of each call, one idea each: the compiled one (default,
:mod:`rss6_pin.dynamics.exact_kernels`: G, S and a₀ from the geometry in one kernel, then one
RNEA/CRBA, or M and h read off one KKT solve) and the NumPy reference
(``engine="numpy"``: G from Pinocchio's frame Jacobians, an 18 × 18 solve, the
projection in NumPy), which the tests compare to rounding.  The gimbal variant
always runs the reference.

Conventions (SPEC): twists ξ = [v; ω] of the platform origin in the world
frame, ξ̇ = [p̈; ω̇] their plain time derivative.  Pinocchio's free-flyer
velocity is the twist in the platform frame and its acceleration the derivative
of that, which differs from R_ᵀ p̈ by −ω × v; the conversion is done here.
Motor torques include rotor inertia (armature), viscous friction K_v θ̇, gravity
and the payload.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import ModuleType
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from rss6_pin.checks import SINGULAR_CONDITION, finite_array, finite_result
from rss6_pin.design import Design, as_design
from rss6_pin.engines import Engine, check_engine, kernels
from rss6_pin.errors import InvalidInputError, SingularPoseError
from rss6_pin.kinematics.jacobian import TYPE_ONE_LIMIT, PoseKinematics, checked_inverse, pose_kinematics
from rss6_pin.kinematics.position import (
    MAX_COORDINATE_M,
    as_angles,
    as_poses,
    forward_kinematics,
    forward_kinematics_fast,
    home_pose,
    input_link_tips,
    plain_float,
    platform_points,
    track_rotations,
)
from rss6_pin.kinematics.rotations import ORTHONORMAL_TOL, cross

from .model import ClosedChainModel, build_model
from .urdf import AJoint, coupler_frames

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class State:
    """An assembled state of the mechanism, with its closure residuals.

    Attributes
    ----------
    q, v : ndarray
        Configuration and velocity of the Pinocchio open tree.
    theta, theta_dot : ndarray, shape (6,)
        Motor angles [rad] and rates [rad/s].
    position, rotation : ndarray, shapes (3,), (3, 3)
        Platform pose in the world frame.
    twist : ndarray, shape (6,)
        Platform twist [v; ω] in the world frame.
    closure_position_m : float
        max_i |B_i(coupler) − B_i(platform)| [m]: zero on the constraint manifold.
    closure_velocity_mps : float
        max |G v| [m/s]: zero when the velocities satisfy the closures.
    """

    q: np.ndarray
    v: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray
    closure_position_m: float
    closure_velocity_mps: float


class PlatformState(NamedTuple):
    """An assembled state of a platform pose and twist with what the platform calls need there: J (6, 6), J⁻¹
    (None unless a type II pose was refused), and the tangent map S (nv, 6) with its drift a₀ (nv,): v = S ξ and
    a = S ξ̇ + a₀ on the closures (ξ̇ = [p̈; ω̇])."""

    state: State
    jacobian: np.ndarray
    jacobian_inverse: np.ndarray | None
    tangent: np.ndarray
    drift: np.ndarray


def twist_dot_from_local(rotation: np.ndarray, v_local: np.ndarray, a_local: np.ndarray) -> np.ndarray:
    """Free-flyer acceleration to the plain derivative [p̈; ω̇] of the world twist."""
    linear = rotation @ (a_local[:3] + cross(v_local[3:], v_local[:3]))
    return np.concatenate([linear, rotation @ a_local[3:]])


class ExactModel:
    """Exact rigid-body dynamics of a :class:`~rss6_pin.Design` (SPEC mass model).

    Parameters
    ----------
    design : Design
    a_joint : {"universal", "gimbal"}
        How the spherical joint at A_i is modelled (see :mod:`rss6_pin.dynamics.urdf`).

    Notes
    -----
    An instance owns one ``pinocchio.Data``: it is not thread-safe; make one per
    worker.
    """

    def __init__(self, design: Design, a_joint: AJoint = "universal") -> None:
        self.design = as_design(design)
        self.chain: ClosedChainModel = build_model(design, a_joint)
        self.model = self.chain.model
        self.data = self.model.createData()
        self.constraint_data = self.chain.create_constraint_data()
        pin.initConstraintDynamics(self.model, self.data, self.chain.constraints, self.constraint_data)
        # mu = 0: no proximal regularisation, the KKT system is solved exactly.
        self.prox_settings = pin.ProximalSettings(1e-14, 0.0, 1)
        nv = self.model.nv
        self._not_motor = np.setdiff1d(np.arange(nv), self.chain.motor_v)
        self._not_platform = np.setdiff1d(np.arange(nv), self.chain.platform_v)
        self._home_position = home_pose(design)[0]
        self._coupler_home = coupler_frames(design)
        self._stepping: StepSolver | None = None  # the time stepping's stabilised closures, built on first use
        self._coupler_bodies = np.array(
            [self.model.frames[int(f)].parentJoint for f in self.chain.coupler_frames]
        )
        # motor_terms' KKT back-substitution: the six unit motor torques, after the closure rows
        size = self.data.constraint_chol.constraintDim()
        self._motor_rows = size + self.chain.motor_v
        self._unit_motor_torques = np.zeros((size + nv, 6))
        self._unit_motor_torques[self._motor_rows, np.arange(6)] = 1.0
        self._no_torque = np.zeros(nv)

    def _compiled(self, engine: Engine) -> bool:
        """Whether a call runs the compiled path (:mod:`rss6_pin.dynamics.exact_kernels`): asked for, and a universal
        joint at
        A_i (the gimbal variant, a check of the model, always runs the NumPy reference)."""
        return check_engine(engine) == "numba" and self.chain.a_joint == "universal"

    @functools.cached_property
    def tree_layout(self):
        """The model as the compiled assembly reads it, with its quick tests' bounds
        (:class:`rss6_pin.dynamics.exact_kernels.TreeLayout`): past them the reference decides, as its own cheap
        tests do (1-norm condition numbers within the limit over the size)."""
        arrays, chain, design = _kinematics().design_arrays(self.design), self.chain, self.design
        return _exact().TreeLayout(
            arrays.record, arrays.packed, arrays.l1_m, arrays.l2_m, np.ascontiguousarray(self._coupler_home),
            _exact().leg_indices(chain), chain.platform_q.start, int(chain.platform_v[0]),
            np.ascontiguousarray(self._home_position), float(design.l1 * design.l2 / TYPE_ONE_LIMIT),
            SINGULAR_CONDITION / 6, SINGULAR_CONDITION / 18, float(MAX_COORDINATE_M), float(ORTHONORMAL_TOL))

    @functools.cached_property
    def _tree_fields(self) -> tuple:
        """:attr:`tree_layout` as a plain tuple, as the kernels take it."""
        return tuple(self.tree_layout)

    @property
    def motor_terms_fields(self) -> tuple[tuple, tuple, tuple]:
        """(the :attr:`tree_layout`, the closures and the work arrays) as
        :func:`rss6_pin.dynamics.plant_kernels.motor_terms_kernel` takes them: :meth:`motor_dynamics_from` for a
        compiled caller (the SMC's loop with the exact estimate)."""
        return self._tree_fields, self._motor_fields, self._motor_buffers

    @functools.cached_property
    def _motor_fields(self) -> tuple:
        """The tree and its closures as the compiled motor-space terms read them
        (:func:`rss6_pin.dynamics.plant_kernels.motor_terms_kernel`: a
        :class:`~rss6_pin.dynamics.plant_kernels.PlantLayout` without stabilisation), as a plain tuple."""
        return tuple(_plant().layout(self.chain, self.chain.constraints))

    @functools.cached_property
    def _motor_buffers(self) -> tuple:
        """The work arrays of the compiled motor-space terms (one model per thread, as its ``pinocchio.Data``)."""
        return tuple(_plant().motor_buffers(self.model.nq, self.model.nv))

    # ------------------------------------------------------------------ assembly
    def assemble(self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike | None = None,
                 engine: Engine = "numba") -> State:
        """Put every joint on the constraint manifold for a platform pose and twist.

        ``engine`` is the compiled assembly (default; :func:`rss6_pin.dynamics.exact_kernels.tree_state_kernel`) or
        the NumPy
        reference it is tested against to rounding (Pinocchio's frame Jacobians and an 18 × 18 solve).

        Raises
        ------
        ResultRangeError
            If the joint rates overflow (a twist beyond the float range of the model).
        """
        if not self._compiled(engine):
            state = self._assemble(self._pose(position, rotation), twist)
        else:
            state = self._platform_state(position, rotation, twist, type_one=False, type_two=False).state
        _finite("assemble joint rates v", state.v)
        return state

    def _compiled_motor_state(self, theta: np.ndarray, p: np.ndarray, r: np.ndarray,
                              theta_dot: np.ndarray) -> tuple[State, np.ndarray, np.ndarray] | None:
        """The state of :func:`rss6_pin.dynamics.exact_kernels.tree_state_kernel` at motor rates θ̇, with its tangent
        map S
        (v = S θ̇) and drift a₀; None where a closure block is too badly conditioned to decide here (the reference
        decides)."""
        compiled, plain = _exact(), _kinematics().plain
        q, v, rates = np.empty(self.model.nq), np.zeros(self.model.nv), plain(theta_dot)
        tangent, drift = np.empty((self.model.nv, 6)), np.empty(self.model.nv)
        status, closure_m, closure_mps = compiled.tree_state_kernel(
            self._tree_fields, plain(theta), plain(p), plain(r), rates, True, (q, v, tangent, drift))
        if status != compiled.ASSEMBLED:
            return None
        twist = (v[self.chain.platform_v].reshape(2, 3) @ r.T).ravel()  # [R v; R ω] of the local [v; ω]
        state = State(q=q, v=v, theta=theta, theta_dot=v[self.chain.motor_v], position=p, rotation=r, twist=twist,
                      closure_position_m=closure_m, closure_velocity_mps=closure_mps)
        return state, tangent, drift

    def _pose(self, position: ArrayLike, rotation: ArrayLike) -> PoseKinematics:
        """The kinematics of one platform pose (inverse kinematics once, J on demand)."""
        p, r, _ = as_poses(position, rotation)
        return pose_kinematics(self.design, p[0], r[0], check_type_one=False)

    def _assemble(self, kin: PoseKinematics, twist: ArrayLike | None) -> State:
        p, r, theta = kin.position[0], kin.rotation[0], kin.theta_rad[0]
        xi = np.zeros(6) if twist is None else _vector6(twist, "twist")
        q = self._configuration(theta, p, r)
        s, _, rows = self._projection(q, np.zeros(self.model.nv), "platform", r)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflowing twist is refused by the callers
            return self._state(q, s @ xi, theta, p, r, rows)

    def assemble_motors(
        self,
        theta_rad: ArrayLike,
        theta_dot: ArrayLike | None = None,
        guess: tuple[ArrayLike, ArrayLike] | None = None,
        engine: Engine = "numba",
    ) -> State:
        """Put every joint on the constraint manifold for motor angles and rates (FK by Newton); ``engine`` as
        in :meth:`assemble`."""
        theta, _ = as_angles(theta_rad)
        theta = theta[0]
        rate = np.zeros(6) if theta_dot is None else _vector6(theta_dot, "theta_dot")
        p, r = forward_kinematics(self.design, theta, guess=guess)
        tree = self._compiled_motor_state(theta, p, r, rate) if self._compiled(engine) else None
        if tree is None:
            q = self._configuration(theta, p, r)
            s, _, rows = self._projection(q, np.zeros(self.model.nv), "motor", r)
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused just below
                tree = (self._state(q, s @ rate, theta, p, r, rows),)
        _finite("assemble_motors joint rates v", tree[0].v)
        return tree[0]

    def _configuration(self, theta: np.ndarray, p: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Tree configuration: θ, the platform pose, and the A_i joint angles in closed form."""
        chain, design = self.chain, self.design
        q = pin.neutral(self.model)
        q[chain.motor_q] = theta
        q[chain.platform_q] = np.concatenate([p - self._home_position, pin.Quaternion(r).coeffs()])
        # Coupler direction in each input-link frame W_i = R_i Rz(θ_i).
        tips = input_link_tips(design, theta[None])[0]
        d_world = (p + platform_points(design) @ r.T - tips) / design.l2
        c, s = np.cos(theta), np.sin(theta)
        tracks = track_rotations(design)
        x_link = c[:, None] * tracks[:, :, 0] + s[:, None] * tracks[:, :, 1]
        y_link = -s[:, None] * tracks[:, :, 0] + c[:, None] * tracks[:, :, 1]
        d = np.stack([np.sum(d_world * x_link, 1), np.sum(d_world * y_link, 1),
                      np.sum(d_world * tracks[:, :, 2], 1)], axis=1)
        frames = self._coupler_home
        gamma = np.arctan2(frames[:, 1, 2], frames[:, 0, 2])  # z_c = (cos γ, sin γ, 0)
        alpha = np.angle(np.exp(1j * (np.arctan2(d[:, 0], -d[:, 1]) - gamma)))
        ca, sa = np.cos(alpha), np.sin(alpha)
        u = np.stack([ca * d[:, 0] + sa * d[:, 1], -sa * d[:, 0] + ca * d[:, 1], d[:, 2]], axis=1)
        beta = np.arctan2(np.sum(u * frames[:, :, 1], 1), np.sum(u * frames[:, :, 0], 1))
        q[chain.gimbal_q[:, 0]] = alpha
        q[chain.gimbal_q[:, 1]] = beta
        return q

    def _state(self, q, v, theta, p, r, rows) -> State:
        """A State from an assembled (q, v); ``rows`` = G(q) of the projection that made v (G is v-free)."""
        positions = self._closure_positions()
        twist = np.concatenate([r @ v[self.chain.platform_v[:3]], r @ v[self.chain.platform_v[3:]]])
        return State(
            q=q, v=v, theta=theta, theta_dot=v[self.chain.motor_v], position=p, rotation=r, twist=twist,
            closure_position_m=float(np.max(positions)),
            closure_velocity_mps=float(np.max(np.abs(rows[:18] @ v))),
        )

    def closure_residual(self, q: ArrayLike, v: ArrayLike | None = None) -> tuple[float, float]:
        """Position [m] and velocity [m/s] closure residuals of any tree state (q, v)."""
        q = np.asarray(q, dtype=float)
        v = np.zeros(self.model.nv) if v is None else np.asarray(v, dtype=float)
        g, _ = self._closure_rows(q, v)
        return float(np.max(self._closure_positions())), float(np.max(np.abs(g[:18] @ v)))

    # --------------------------------------------------------- projections
    def _closure_rows(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity-level closure rows G (world-aligned) and their drift γ = Ġ v.

        With the gimbal A_i joint, six more rows hold each coupler's spin (the
        angular velocity along its axis) at zero, as SPEC says it stays.
        """
        model, data, chain = self.model, self.data, self.chain
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        rows, drift = [], []
        for fc, fp in zip(chain.coupler_frames, chain.platform_frames, strict=True):
            jc = pin.getFrameJacobian(model, data, int(fc), LWA)[:3]
            jp = pin.getFrameJacobian(model, data, int(fp), LWA)[:3]
            rows.append(jc - jp)
            drift.append(
                pin.getFrameClassicalAcceleration(model, data, int(fc), LWA).linear
                - pin.getFrameClassicalAcceleration(model, data, int(fp), LWA).linear
            )
        if chain.a_joint == "gimbal":
            for joint in self._coupler_bodies:
                axis = data.oMi[int(joint)].rotation[:, 0]
                j_ang = pin.getJointJacobian(model, data, int(joint), LWA)[3:]
                acc = pin.getAcceleration(model, data, int(joint), LWA).angular
                rows.append(axis[None] @ j_ang)
                drift.append(np.atleast_1d(axis @ acc))
        return np.vstack(rows), np.concatenate(drift)

    def _closure_positions(self) -> np.ndarray:
        """|B_i(coupler) − B_i(platform)| per leg [m], after :meth:`_closure_rows`."""
        data, chain = self.data, self.chain
        return np.array([
            np.linalg.norm(data.oMf[int(fc)].translation - data.oMf[int(fp)].translation)
            for fc, fp in zip(chain.coupler_frames, chain.platform_frames, strict=True)
        ])

    def _projection(self, q: np.ndarray, v: np.ndarray, independent: str, rotation: np.ndarray):
        """Null-space map S (v = S u), drift acceleration a₀ (a = S u̇ + a₀) and the closure rows G.

        ``independent`` is ``"motor"`` (u = θ̇) or ``"platform"`` (u = ξ, world twist).
        """
        g, drift = self._closure_rows(q, v)
        chain, nv = self.chain, self.model.nv
        if independent == "motor":
            free, dependent = chain.motor_v, self._not_motor
            to_tree, offset = np.eye(6), np.zeros(6)
            kind = "type II (closure Jacobian of the passive joints"
        else:
            free, dependent = chain.platform_v, self._not_platform
            to_tree = np.zeros((6, 6))  # world twist → the free flyer's local [v; ω]: diag(Rᵀ, Rᵀ)
            to_tree[:3, :3] = to_tree[3:, 3:] = rotation.T
            v_local = v[free]
            offset = np.concatenate([-cross(v_local[3:], v_local[:3]), np.zeros(3)])
            kind = "type I (closure Jacobian of the legs"
        solve = checked_inverse(g[None, :, dependent], kind)[0] @ np.hstack([g[:, free], drift[:, None]])
        s_free = np.zeros((nv, 6))
        s_free[free] = np.eye(6)
        s_free[dependent] = -solve[:, :6]
        a0 = s_free @ offset
        a0[dependent] -= solve[:, 6]
        return s_free @ to_tree, a0, g

    # ---------------------------------------------------------------- dynamics
    def _projected(self, state: State, independent: str) -> tuple[np.ndarray, np.ndarray]:
        s, a0, _ = self._projection(state.q, state.v, independent, state.rotation)
        mass = pin.crba(self.model, self.data, state.q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        bias = pin.rnea(self.model, self.data, state.q, state.v, a0)
        return s.T @ mass @ s, s.T @ bias

    def motor_dynamics(self, theta_rad: ArrayLike, theta_dot: ArrayLike,
                       engine: Engine = "numba") -> tuple[np.ndarray, np.ndarray]:
        """Exact dynamics seen by the motors: τ = M(θ) θ̈ + h(θ, θ̇).

        Returns
        -------
        M : ndarray, shape (6, 6)
            Symmetric positive-definite mass matrix [kg·m²], rotor inertia included.
        h : ndarray, shape (6,)
            Gravity, payload, Coriolis/centrifugal and viscous friction K_v θ̇ [N·m].
        """
        if not self._compiled(engine):
            return self._motor_dynamics_reference(self.assemble_motors(theta_rad, theta_dot, engine="numpy"))
        theta = as_angles(theta_rad)[0][0]
        mass, bias, _ = self.motor_dynamics_from(theta, _vector6(theta_dot, "theta_dot"))
        return mass, _finite("motor_dynamics bias h", bias)

    def motor_dynamics_from(
        self, theta: np.ndarray, theta_dot: np.ndarray, guess: tuple[np.ndarray, np.ndarray] | None = None,
        tol_m: float = 1e-12,
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
        """(M, h) of :meth:`motor_dynamics` and the platform pose, with forward kinematics warm-started from the pose
        ``guess`` (home if None) to ``tol_m`` [m]: one Newton step near the last pose, then the compiled assembly
        and solve (:func:`rss6_pin.dynamics.plant_kernels.motor_terms_kernel`).

        It is the per-period call of an SMC whose estimate is this model
        (:class:`rss6_pin.controllers.smc.SMC` with ``estimate="exact"``), so θ (6,) and θ̇ (6,) are taken as
        checked float arrays.

        Raises
        ------
        ConvergenceError
            If forward kinematics does not converge from ``guess``.
        """
        plain = _kinematics().plain  # the kernels' array type (a measurement's read-only view is copied)
        theta, theta_dot = plain(theta), plain(theta_dot)
        if guess is not None:
            guess = (plain(guess[0]), plain(guess[1]))
        pose = forward_kinematics_fast(self.design, theta, guess, tol_m)  # one compiled call, or None: ...
        if pose is None:  # ... the checked one, which names why
            pose = forward_kinematics(self.design, theta, guess=guess, tol_m=tol_m)
        p, r = pose
        mass, bias = np.empty((6, 6)), np.empty(6)
        if not (self._compiled("numba") and _plant().motor_terms_kernel(
                self._tree_fields, self._motor_fields, theta, p, r, theta_dot, self.design.viscous_friction,
                self._motor_buffers, mass, bias)):  # the reference decides
            mass, bias = self._motor_dynamics_reference(self.assemble_motors(theta, theta_dot, (p, r), "numpy"))
        return mass, bias, (p, r)

    def motor_dynamics_along(self, theta: np.ndarray, theta_dot: np.ndarray, position: np.ndarray,
                             rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M, h) of :meth:`motor_dynamics` at K states (θ, θ̇) (K, 6) whose platform poses (K, 3), (K, 3, 3) are
        known (a run's record): the compiled assembly and solve per state, in one call, with no forward kinematics,
        where the compiled path decides (:meth:`motor_dynamics_from` from the given pose elsewhere)."""
        count, plain = len(theta), _kinematics().plain
        theta, theta_dot, position, rotation = (plain(a) for a in (theta, theta_dot, position, rotation))
        mass, bias, assembled = np.empty((count, 6, 6)), np.empty((count, 6)), np.zeros(count, dtype=np.int64)
        if self._compiled("numba"):
            _plant().motor_terms_along_kernel(self._tree_fields, self._motor_fields, theta, position, rotation,
                                              theta_dot, self.design.viscous_friction, self._motor_buffers, mass,
                                              bias, assembled)
        for k in np.flatnonzero(assembled == 0):
            mass[k], bias[k], _ = self.motor_dynamics_from(theta[k], theta_dot[k], (position[k], rotation[k]))
        return mass, bias

    def _motor_dynamics_reference(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        mass, bias = self.motor_terms(state, engine="numpy")
        return mass, finite_result("motor_dynamics bias h", bias)

    def motor_terms(self, state: State, engine: Engine = "numba") -> tuple[np.ndarray, np.ndarray]:
        """(M, h) of :meth:`motor_dynamics` for an already assembled state (no FK).

        ``engine="numba"`` (default) reads them off one ``constraintDynamics`` at τ = 0 and the back-substitution
        of the six unit motor torques (:func:`rss6_pin.dynamics.exact_kernels.motor_space_kernel`); ``"numpy"`` is the
        reference it is tested against, the tangent-space projection Sᵀ M S, Sᵀ(M a₀ + b).
        """
        if self._compiled(engine):
            compiled = _exact()
            acceleration = pin.constraintDynamics(self.model, self.data, state.q, state.v, self._no_torque,
                                                  self.chain.constraints, self.constraint_data, self.prox_settings)
            solved = self.data.constraint_chol.solve(self._unit_motor_torques)
            mass, bias = np.empty((6, 6)), np.empty(6)
            if compiled.motor_space_kernel(solved, self._motor_rows, acceleration, self.chain.motor_v,
                                           self.design.viscous_friction, state.theta_dot, mass, bias):
                return mass, bias
        mass, bias = self._projected(state, "motor")
        return mass, bias + self.design.viscous_friction * state.theta_dot

    def gravity_torque(self, theta_rad: ArrayLike) -> np.ndarray:
        """Motor torques that hold the mechanism at rest at θ [N·m], shape (6,)."""
        return self.motor_dynamics(theta_rad, np.zeros(6))[1]

    def platform_dynamics(
        self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, engine: Engine = "numba"
    ) -> tuple[np.ndarray, np.ndarray]:
        """Exact dynamics in platform coordinates: Jᵀτ = M_x ξ̇ + h_x (world twist ξ).

        The tree dynamics projected on the twist (M_x = Sᵀ M S, h_x = Sᵀ(M a₀ + b) + Jᵀ K_v θ̇ with v = S ξ and
        a = S ξ̇ + a₀ on the closures), S and a₀ compiled (:func:`rss6_pin.dynamics.exact_kernels.tree_state_kernel`)
        or, with
        ``engine="numpy"``, from Pinocchio's frame Jacobians (the reference).
        """
        if not self._compiled(engine):
            mass, bias, _ = self._platform_terms(self._pose(position, rotation), twist)
            return mass, bias
        mass_x, bias_x = np.empty((6, 6)), np.empty(6)
        platform = self._platform_state(position, rotation, twist, type_one=True, type_two=False)
        self._projected_solve(platform.state, platform.jacobian, platform.tangent, platform.drift, np.empty(0), mass_x,
                              bias_x)
        return mass_x, bias_x

    def _platform_state(self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike | None,
                        type_one: bool, type_two: bool) -> PlatformState:
        """The compiled path's state of a platform pose and twist, with J, J⁻¹, S and a₀ there, in two compiled
        calls (:func:`rss6_pin.dynamics.exact_kernels.platform_state_kernel`, then ``tree_state_kernel``).  Refuses a
        type I pose if ``type_one`` and a type II one (J not invertible) if ``type_two``; where the kernel's quick
        tests cannot decide, the reference does (and names the singularity)."""
        compiled, kinematics = _exact(), _kinematics()
        p, r, xi = position, rotation, np.zeros(6) if twist is None else twist
        if not (plain_float(p, (3,)) and plain_float(r, (3, 3)) and plain_float(xi, (6,))):
            p, r = (kinematics.plain(a[0]) for a in as_poses(p, r)[:2])  # the NumPy checks name what is wrong
            xi = kinematics.plain(_vector6(xi, "twist"))
        theta, gamma, jq, jac = np.empty((1, 6)), np.empty((1, 6)), np.empty((1, 6)), np.empty((1, 6, 6))
        jac_inv, q, v, s, a0 = (np.empty((6, 6)), np.empty(self.model.nq), np.zeros(self.model.nv),
                                np.zeros((self.model.nv, 6)), np.zeros(self.model.nv))
        status = compiled.platform_state_kernel(self._tree_fields, p, r, xi, (theta, gamma, jq, jac, jac_inv))
        if status == compiled.ASSEMBLED:
            status, closure_m, closure_mps = compiled.tree_state_kernel(self._tree_fields, theta[0], p, r, xi, False,
                                                                        (q, v, s, a0))
        if status != compiled.ASSEMBLED:
            p, r = (a[0] for a in as_poses(p, r)[:2])  # names a bad input ...
            xi = _vector6(xi, "twist")
            kin = self._pose(p, r)  # ... or an unreachable leg
            if type_one:
                kin.check_type_one(self.design)
            jac_inv = kin.jacobian_inverse()[0] if type_two else None
            state = self._assemble(kin, xi)
            s, a0, _ = self._projection(state.q, state.v, "platform", state.rotation)
            return PlatformState(state, kin.jacobian[0], jac_inv, s, a0)
        state = State(q=q, v=v, theta=theta[0], theta_dot=v[self.chain.motor_v], position=p.copy(), rotation=r.copy(),
                      twist=xi.copy(), closure_position_m=closure_m, closure_velocity_mps=closure_mps)
        return PlatformState(state, jac[0], jac_inv, s, a0)

    def _projected_solve(self, state: State, jacobian: np.ndarray, tangent: np.ndarray, drift: np.ndarray,
                         tau: np.ndarray, mass_out: np.ndarray, bias_out: np.ndarray) -> np.ndarray:
        """The tree dynamics projected on the rates u of ``tangent`` S (v = S u, a = S u̇ + a₀ with a₀ ``drift``):
        Sᵀ M S and Sᵀ(M a₀ + b) + Jᵀ K_v θ̇ written into ``mass_out`` and ``bias_out`` (θ̇ = J u; J is the identity
        for motor rates); for torques ``tau`` (6,), also the u̇ they produce (Sᵀ M S u̇ = Jᵀ τ − bias)."""
        model, data = self.model, self.data
        mass = pin.crba(model, data, state.q)
        force = pin.rnea(model, data, state.q, state.v, drift)
        rates_dot = np.empty(6)
        if not _exact().projected_terms_kernel(tangent, mass, force, jacobian, self.design.viscous_friction,
                                               state.theta_dot, tau, mass_out, bias_out, rates_dot):
            raise SingularPoseError("type II (M_x = Jᵀ M J not invertible)", np.inf, SINGULAR_CONDITION)
        return rates_dot

    def _platform_terms(self, kin: PoseKinematics, twist: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M_x, h_x and J of one pose's kinematics ``kin`` and a twist (the reference: projected tree dynamics)."""
        state = self._assemble(kin, twist)
        mass, bias = self._projected(state, "platform")
        kin.check_type_one(self.design)
        jac = kin.jacobian[0]
        return mass, bias + jac.T @ (self.design.viscous_friction * state.theta_dot), jac

    def inverse_dynamics(
        self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, twist_dot: ArrayLike,
        engine: Engine = "numba",
    ) -> np.ndarray:
        """Motor torques [N·m] that produce the platform motion (pose, ξ, ξ̇ = [p̈; ω̇]).

        Compiled (default): one RNEA along the closures, Jᵀ(τ − K_v θ̇) = Sᵀ RNEA(q, v, S ξ̇ + a₀) with S and a₀ of
        :func:`rss6_pin.dynamics.exact_kernels.tree_state_kernel`; ``engine="numpy"``: Jᵀτ = M_x ξ̇ + h_x solved for τ
        with the
        projected platform terms.

        Raises
        ------
        SingularPoseError
            At a type I or type II singularity (J or its transpose not invertible), with the condition number.
        ResultRangeError
            If the torques overflow (rates beyond the float range of the model).
        """
        twist_dot = _vector6(twist_dot, "twist_dot")
        if self._compiled(engine):
            platform = self._platform_state(position, rotation, twist, type_one=True, type_two=True)
            state = platform.state
            force = pin.rnea(self.model, self.data, state.q, state.v, platform.tangent @ twist_dot + platform.drift)
            torque = np.empty(6)
            _exact().projected_torque_kernel(platform.tangent, force, platform.jacobian_inverse,
                                             self.design.viscous_friction, state.theta_dot, torque)
            return _finite("inverse_dynamics torque", torque)
        kin = self._pose(position, rotation)
        mass, bias, jac = self._platform_terms(kin, twist)
        kin.jacobian_inverse()  # refuses a type II singularity: Jᵀ τ = M_x ξ̇ + h_x has no unique τ there
        return finite_result("inverse_dynamics torque", np.linalg.solve(jac.T, mass @ twist_dot + bias))

    def tree_torque(self, state: State, tau: ArrayLike) -> np.ndarray:
        """Generalised forces on the tree: motor torques minus viscous friction, zero elsewhere."""
        tau_tree = np.zeros(self.model.nv)
        tau_tree[self.chain.motor_v] = _vector6(tau, "tau") - self.design.viscous_friction * state.theta_dot
        return tau_tree

    def tree_acceleration(self, state: State, tau: ArrayLike) -> np.ndarray:
        """Constrained tree acceleration ddq under motor torques (``pinocchio.constraintDynamics``)."""
        return pin.constraintDynamics(
            self.model, self.data, state.q, state.v, self.tree_torque(state, tau),
            self.chain.constraints, self.constraint_data, self.prox_settings,
        )

    def forward_dynamics(
        self, position: ArrayLike, rotation: ArrayLike, twist: ArrayLike, tau: ArrayLike, engine: Engine = "numba"
    ) -> np.ndarray:
        """Platform acceleration ξ̇ = [p̈; ω̇] (world frame) under motor torques τ [N·m].

        Compiled (default): M_x ξ̇ = Jᵀτ − h_x with the projected terms of :meth:`platform_dynamics`;
        ``engine="numpy"``: one ``constraintDynamics`` at the reference's assembled state.

        Raises
        ------
        SingularPoseError
            At a type I or type II singularity, with the condition number.
        ResultRangeError
            If the acceleration overflows (torques or rates beyond the float range of the model).
        """
        tau = _vector6(tau, "tau")
        if self._compiled(engine):
            platform = self._platform_state(position, rotation, twist, type_one=True, type_two=True)
            twist_dot = self._projected_solve(platform.state, platform.jacobian, platform.tangent, platform.drift, tau,
                                              np.empty((6, 6)), np.empty(6))
            return _finite("forward_dynamics acceleration", twist_dot)
        kin = self._pose(position, rotation)
        kin.check_type_one(self.design)
        kin.jacobian_inverse()  # refuses a type II singularity: the platform is not held there
        state = self._assemble(kin, twist)
        ddq = self.tree_acceleration(state, tau)
        idx = self.chain.platform_v
        return finite_result("forward_dynamics acceleration", twist_dot_from_local(state.rotation, state.v[idx],
                                                                                     ddq[idx]))

    # ------------------------------------------------- time stepping (the simulator's public calls)
    def step_solver(self, baumgarte_frequency_hz: float, engine: Engine = "numba") -> StepSolver:
        """The time stepping's solver: this model's own copy of the six closures, Baumgarte-stabilised (critically
        damped at natural frequency ``baumgarte_frequency_hz``: K_p = ω², K_d = 2ω), so that the frozen
        :class:`~rss6_pin.dynamics.model.ClosedChainModel` is never changed; built once per frequency and engine.

        ``engine="numba"`` (default) solves each step in compiled code (:mod:`rss6_pin.dynamics.plant_kernels`);
        ``"numpy"`` with ``pinocchio.constraintDynamics``, the reference (always, for the gimbal variant).
        """
        if not self._compiled(engine):
            engine = "numpy"
        solver = self._stepping
        if solver is None or (solver.frequency_hz, solver.engine) != (baumgarte_frequency_hz, engine):
            frequency_hz = float(baumgarte_frequency_hz)
            if not (np.isfinite(frequency_hz) and frequency_hz > 0):
                raise InvalidInputError("baumgarte_frequency_hz", baumgarte_frequency_hz, "must be finite and > 0")
            chain = build_model(self.design, self.chain.a_joint)
            w = 2 * np.pi * frequency_hz
            gains = pin.BaumgarteCorrectorParameters(w * w, 2 * w)
            for constraint in chain.constraints:
                constraint.setBaumgarteCorrectorParameters(gains)
            solver = self._stepping = StepSolver(self, frequency_hz, chain, engine)
        return solver

    def constrained_acceleration(
        self, q: np.ndarray, v: np.ndarray, motor_torque_nm: np.ndarray, baumgarte_frequency_hz: float,
        engine: Engine = "numba",
    ) -> np.ndarray:
        """Tree acceleration of a plant step under net motor torques, closures held by Baumgarte stabilisation.

        ``motor_torque_nm`` (6,) is every torque at the motor shafts except the viscous friction K_v θ̇, which is
        added here (as in :meth:`tree_torque`).  Exact KKT solve (mu = 0) of :meth:`step_solver`'s closures, with
        its ``engine``.  After the call, :meth:`acceleration_response`, :meth:`motor_inverse_inertia` and
        :meth:`step_closure_residual_m` describe this solve.
        """
        solver = self.step_solver(baumgarte_frequency_hz, engine)
        # the buffer's entries but the motors' stay zero
        _exact().motor_load_kernel(solver.tau_tree, self.chain.motor_v, motor_torque_nm,
                                       self.design.viscous_friction, v)
        return solver.acceleration(q, v)

    def motor_inverse_inertia(self) -> np.ndarray:
        """∂θ̈/∂τ_motor (6, 6) at the configuration of the last :meth:`constrained_acceleration` [1/(kg·m²)].

        The motor block of the constrained inverse inertia, from that solve's factorisation: exactly M(θ)⁻¹ of
        :meth:`motor_dynamics` at that configuration.
        """
        return self._stepping.response(np.eye(6))[self.chain.motor_v]

    def acceleration_response(self, motor_torque_nm: np.ndarray) -> np.ndarray:
        """Tree acceleration added by extra motor torques at the state of the last :meth:`constrained_acceleration`.

        The constrained acceleration is affine in the torques, so this is exactly the difference of two solves,
        ``constrained_acceleration(q, v, τ + δτ) − constrained_acceleration(q, v, τ)``, from that solve's
        factorisation (a small fraction of a solve).  ``motor_torque_nm`` is (6,) or (6, k) for k torque vectors
        at once; returns (nv,) or (nv, k) [rad/s² and m/s²].
        """
        torque = np.asarray(motor_torque_nm, dtype=float)
        response = self._stepping.response(torque.reshape(len(torque), -1))
        return response.reshape((self.model.nv, *torque.shape[1:]))  # one column comes back as a vector

    def step_closure_residual_m(self) -> float:
        """Largest closure residual |B_i(coupler) − B_i(platform)| at the last :meth:`constrained_acceleration` [m]."""
        return self._stepping.closure_residual_m()


class StepSolver:
    """The exact constrained solve of a plant step, on buffers a compiled caller fills in place.

    :meth:`acceleration` solves under the generalised forces :attr:`tau_tree` (nv,) (zero but at the motors,
    whose rows a caller writes); :meth:`responses` then gives the tree accelerations that the two motor-torque
    columns of :attr:`rhs` (6, 2) add at that solve, and :meth:`response` those of any torques.  Made by
    :meth:`ExactModel.step_solver`.

    With ``engine="numba"`` one compiled call does the solve and the responses
    (:func:`rss6_pin.dynamics.plant_kernels.solve_kernel`); where it finds the system singular, and with
    ``engine="numpy"``, ``pinocchio.constraintDynamics`` and its KKT factorisation do.
    """

    def __init__(self, exact: ExactModel, frequency_hz: float, chain: ClosedChainModel, engine: Engine) -> None:
        self.frequency_hz, self.engine = frequency_hz, engine
        self.constraints, self.datas = chain.constraints, chain.create_constraint_data()
        self._model, self._settings, self._motor_v = exact.model, exact.prox_settings, exact.chain.motor_v
        self.data = self._model.createData()  # its own: the exact model's solves in between leave it as it was
        pin.initConstraintDynamics(self._model, self.data, self.constraints, self.datas)
        self.size = self.data.constraint_chol.constraintDim()
        self.motor_rows = np.arange(6)  # the rows of rhs a compiled caller writes
        self.tau_tree = np.zeros(self._model.nv)
        self.rhs = np.zeros((6, 2))
        #: With ``engine="numba"``, the compiled solve's :class:`~rss6_pin.dynamics.plant_kernels.PlantLayout` and its
        #: work buffer, for a compiled caller (:mod:`rss6_pin.sim.loop_kernels`); None otherwise.
        self.layout, self.work = None, None
        self._compiled = None
        if engine == "numba":
            self._compiled = kernels("rss6_pin.dynamics.plant_kernels")
            self.layout = self._compiled.layout(chain, chain.constraints, frequency_hz)
            self._fields = tuple(self.layout)  # as the kernels take it (PlantLayout)
            self.work = self._compiled.work_buffer()
            self._responses = np.empty((self._model.nv, 2))
        self._residual_m = math.nan  # the compiled solve's (nan: the last solve was Pinocchio's)

    def acceleration(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Tree acceleration (nv,) under :attr:`tau_tree` (exact KKT, mu = 0); a new array at every call."""
        if self._compiled is not None:
            acceleration = np.empty(self._model.nv)
            self._residual_m = self._compiled.solve_kernel(self._fields, q, v, self.tau_tree, self.rhs, acceleration,
                                                           self._responses, self.work)
            if self._residual_m >= 0:
                return acceleration
        self._residual_m = math.nan
        return pin.constraintDynamics(self._model, self.data, q, v, self.tau_tree, self.constraints, self.datas,
                                      self._settings)

    def responses(self) -> np.ndarray:
        """The tree accelerations (nv, 2) the two torque columns of :attr:`rhs` add at the last solve."""
        return self._responses if self._residual_m >= 0 else self.response(self.rhs)

    def response(self, torques: np.ndarray) -> np.ndarray:
        """The tree accelerations (nv, k) that motor torques (6, k) add at the last solve."""
        out = np.empty((self._model.nv, torques.shape[1]))
        if self._residual_m >= 0:
            self._compiled.response_kernel(self.layout.indices, self.work, np.ascontiguousarray(torques), out)
            return out
        rhs = np.zeros((self.size + self._model.nv, torques.shape[1]))
        rhs[self.size + self._motor_v] = torques
        return self.data.constraint_chol.solve(rhs)[self.size:]

    def closure_residual_m(self) -> float:
        """Largest closure residual |B_i(coupler) − B_i(platform)| at the last solve [m]."""
        if self._residual_m >= 0:
            return self._residual_m
        return math.sqrt(max(float(e @ e) for e in (cd.contact_placement_error.linear for cd in self.datas)))


def _exact() -> ModuleType:
    """:mod:`rss6_pin.dynamics.exact_kernels`, loaded on first use."""
    return kernels("rss6_pin.dynamics.exact_kernels")


def _plant() -> ModuleType:
    """:mod:`rss6_pin.dynamics.plant_kernels`, loaded on first use."""
    return kernels("rss6_pin.dynamics.plant_kernels")


def _kinematics() -> ModuleType:
    """:mod:`rss6_pin.kinematics.kernels`, loaded on first use."""
    return kernels("rss6_pin.kinematics.kernels")


def _finite(what: str, value: np.ndarray) -> np.ndarray:
    """:func:`rss6_pin.checks.finite_result` with its common case (all finite) decided by a compiled test."""
    return value if _kinematics().all_finite(value) else finite_result(what, value)


def _vector6(value: ArrayLike, field: str) -> np.ndarray:
    """``value`` as a finite float vector of shape (6,); the common case (such an array already) is checked by a
    compiled test in well under a µs, anything else by the NumPy checks that name what is wrong."""
    if plain_float(value, (6,)) and _kinematics().all_finite(value):
        return value
    array = finite_array(field, value)
    if array.shape != (6,):
        raise InvalidInputError(field, array.shape, "must have shape (6,)")
    return array
