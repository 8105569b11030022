"""The paper's decoupled dynamic model of the 6-RSS manipulator (§3.3.2 and §3.4, Eqs. 14-20, 25-26).

The model lumps the platform and half of each coupler into one rigid body at the
platform, and the input link, the other half of the coupler and the rotor into
an inertia I_J about each motor axis.  In the joint space q = θ it reads

    τ̂ = M̂(q) q̈ + N̂(q, q̇),                                         (Eq. 26)
    M̂ = I_J I + (Jᵀ)⁻¹ K J⁻¹ (+ J_m I, Eq. 25),                      (Eq. 20)
    N̂ = (C + K_v I) q̇ + G,  C = c_d I + (Jᵀ)⁻¹ K d/dt(J⁻¹),         (Eqs. 20, 25)
    G = k_g cos θ + (Jᵀ)⁻¹ K [0 0 g 0 0 0]ᵀ,                          (Eqs. 16-17, SPEC's reading of 20)

obtained by substituting Eq. (18), Ẍ = J⁻¹ q̈ + d/dt(J⁻¹) q̇, into Eq. (17).

Velocity representation
-----------------------
The paper writes Ẋ = [V; φ̇ θ̇ ψ̇] with Z-Y-Z Euler-angle rates, a representation
that is singular at the home orientation R = I (θ_zyz = 0).  Here Ẋ is the
world-frame twist ξ = [v; ω] and Ẍ its plain time derivative ξ̇ = [p̈; ω̇], and J
is the twist Jacobian of :mod:`rss6_pin.kinematics.jacobian` (θ̇ = J ξ, SPEC).  The platform
twist is recovered from the motor rates as ξ = J⁻¹ θ̇.  K's rotational block
therefore multiplies ω̇ (world frame), not Euler-angle accelerations.

Variants
--------
``"paper"``
    The equations as printed: m = 3 m_l2 + m_p,
    K = diag(m, m, m, m r_p/4, m r_p/2, m r_p/2) (constant, platform axes taken as
    world axes), I_J = ⅓ m_l1 l1² + ½ m_l2 l2² + I_m (Eq. 15), the link gravity
    k_g = ½ l1 g (m_l1 + ½ m_l2) (Eqs. 16-17), and Eq. (25) adds J_m to M̂ once
    more, so the rotor inertia appears twice.
``"consistent"``
    The fixes SPEC lists.  K is the 6x6 spatial inertia, about the platform
    origin and in the world frame, of the lumped body: the solid disc m_p
    (I_x = I_y = m_p (3 r_p² + t²)/12, I_z = m_p r_p²/2, t = platform_thickness)
    plus a point mass ½ m_l2 at every B_i.  The point masses' inertia tensor
    Σ ½ m_l2 (|b_i|² I − b_i b_iᵀ) and first moment s = Σ ½ m_l2 b_i are computed
    from the actual b_i, so no symmetry is assumed (for Table I, s = 0); in the
    platform frame K_p = [[m I, −[s]×], [[s]×, I_O]], and it is rotated into the
    world frame, K = diag(R, R) K_p diag(R, R)ᵀ, because ξ̇ is a world-frame
    quantity.  I_J = ⅓ m_l1 l1² + ½ m_l2 l1² + I_m (half the coupler mass at A_i),
    k_g = ½ l1 g (m_l1 + m_l2), and the rotor inertia is counted once (Eq. 15's
    I_m; Eq. 25's J_m is not added again).

Findings for the lead
---------------------
- Rotor inertia counted twice (not in SPEC's list): Eq. (15)'s I_J already holds
  I_m, and Eq. (25) adds J_m (the same rotor, 17.65e-5 kg·m²) to M(q) again.
  ``"paper"`` keeps both, ``"consistent"`` counts it once.
- Both variants keep Eq. (20)'s structure C = c_d I + (Jᵀ)⁻¹ K d/dt(J⁻¹): the
  lumped body's velocity-product wrench (ω × I ω, and m ω × (ω × c) for an
  off-centre centre of mass) that a Newton-Euler balance would add is absent
  from Eq. (17) and so from both variants.  It is quadratic in ω and small at the
  experiments' speeds; the exact model (Pinocchio) has it.
- Neither variant knows the payload (``Design.payload_mass``/``payload_offset``
  are ignored on purpose): the controller that uses this model does not know it.

The friction terms are ``Design.link_damping`` (c_d of Eq. 14) and
``Design.viscous_friction`` (K_v of Eq. 25).  Every function is vectorised over
N states (no loops over legs or states).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from types import ModuleType
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import SINGULAR_CONDITION, finite_result
from rss6_pin.design import Design
from rss6_pin.engines import Engine, check_engine, dispatch, kernels
from rss6_pin.errors import InvalidInputError, SingularPoseError
from rss6_pin.kinematics.geometry import design_arrays
from rss6_pin.kinematics.jacobian import TYPE_ONE_LIMIT, pose_kinematics_at
from rss6_pin.kinematics.position import (
    MAX_COORDINATE_M,
    as_angles,
    as_poses,
    closure_residual,
    forward_kinematics,
    forward_kinematics_fast,
    plain_float,
    platform_points,
)
from rss6_pin.kinematics.rotations import ORTHONORMAL_TOL, skew

Variant = Literal["paper", "consistent"]
VARIANTS: tuple[str, ...] = ("paper", "consistent")

#: A pose passed with ``pose=`` must close every leg, ||B_i − A_i| − l2| ≤ this [m].
POSE_TOLERANCE_M = 1e-6
#: Forward kinematics of a measured θ (an SMC period, warm-started from the last pose): Newton steps at most, and
#: the branch (−1: the elbow of the home pose).
MEASURED_FK_MAX_ITERATIONS, MEASURED_FK_BRANCH = 30, -1.0


class DecoupledTerms(NamedTuple):
    """Every term of the decoupled model at N states (leading axis dropped for one state): an immutable record (a
    named tuple: one state's record is built in a tenth of a µs).

    Attributes
    ----------
    theta_rad, theta_dot_rad_s : (N, 6)
        The state q, q̇ it was evaluated at.
    position_m, rotation : (N, 3), (N, 3, 3)
        Platform pose (world frame) used, from FK or from ``pose=``.
    closure_residual_m : (N,)
        max_i ||B_i − A_i| − l2| of that pose and θ: the pose's self-check.
    twist : (N, 6)
        World-frame platform twist ξ = [v; ω] = J⁻¹ q̇ [m/s, rad/s].
    jacobian, jacobian_inverse, jacobian_inverse_dot : (N, 6, 6)
        J (Eq. 11), J⁻¹ and d/dt(J⁻¹) (Eq. 18) along ξ.
    platform_inertia : (N, 6, 6)
        K of Eq. (15) in the world frame [kg, kg·m, kg·m²].
    mass_matrix : (N, 6, 6)
        M̂(q) [kg·m²] (Eqs. 20, 25).
    coriolis : (N, 6, 6)
        C(q, q̇) = c_d I + (Jᵀ)⁻¹ K d/dt(J⁻¹) [N·m·s/rad] (Eq. 20).
    gravity_torque : (N, 6)
        G(q) [N·m] (Eqs. 16-17, 20).
    bias : (N, 6)
        N̂(q, q̇) = (C + K_v I) q̇ + G [N·m] (Eqs. 25-26).
    """

    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    position_m: np.ndarray
    rotation: np.ndarray
    closure_residual_m: np.ndarray
    twist: np.ndarray
    jacobian: np.ndarray
    jacobian_inverse: np.ndarray
    jacobian_inverse_dot: np.ndarray
    platform_inertia: np.ndarray
    mass_matrix: np.ndarray
    coriolis: np.ndarray
    gravity_torque: np.ndarray
    bias: np.ndarray


@dataclass(frozen=True)
class DecoupledModel:
    """The decoupled model M̂(q) q̈ + N̂(q, q̇) = τ̂ of Eqs. (20), (25)-(26); see the module docstring.

    Parameters
    ----------
    design : Design
        Geometry, masses, rotor inertia and friction (the payload is ignored).
    variant : {"paper", "consistent"}
        ``"paper"``: Eqs. (15)-(17), (25) as printed; ``"consistent"``: SPEC's
        fixes (real inertias, half coupler at A_i and B_i, rotor counted once).

    Raises
    ------
    InvalidInputError
        For an unknown ``variant`` or a ``design`` that is not a :class:`Design`.
    """

    design: Design
    variant: Variant = "paper"

    def __post_init__(self) -> None:
        if not isinstance(self.design, Design):
            raise InvalidInputError("design", type(self.design).__name__, "must be a rss6_pin.Design")
        if self.variant not in VARIANTS:
            raise InvalidInputError("variant", self.variant, f"must be one of {VARIANTS}")

    @functools.cached_property
    def kernel_inputs(self):
        """The model as the compiled kernels read it, with the singularity tests' bounds
        (:class:`rss6_pin.dynamics.decoupled_kernels.DecoupledInputs`), built once per model."""
        design, arrays = self.design, design_arrays(self.design)
        return _compiled().DecoupledInputs(
            arrays.record, arrays.l1_m, arrays.l2_m,
            np.ascontiguousarray(self.platform_inertia_platform_frame(), dtype=float),
            float(self.joint_inertia_kg_m2), float(self.link_gravity_nm), float(design.link_damping),
            float(design.viscous_friction), float(design.gravity_mps2), self.variant != "paper",
            float(design.l1 * design.l2 / TYPE_ONE_LIMIT), 1.0 / TYPE_ONE_LIMIT, SINGULAR_CONDITION / 6,
            float(MAX_COORDINATE_M), float(ORTHONORMAL_TOL), float(POSE_TOLERANCE_M), MEASURED_FK_MAX_ITERATIONS,
            MEASURED_FK_BRANCH)

    @functools.cached_property
    def kernel_fields(self) -> tuple:
        """:attr:`kernel_inputs` as a plain tuple, as the kernels take it (Numba types it in C)."""
        return tuple(self.kernel_inputs)

    # ---------------------------------------------------------------- lumped constants
    @property
    def lumped_mass_kg(self) -> float:
        """m = 3 m_l2 + m_p, the platform plus half of each coupler (Eq. 15) [kg]."""
        return 3.0 * self.design.m_l2 + self.design.m_p

    @property
    def input_inertia_kg_m2(self) -> float:
        """I_J of Eq. (15) about a motor axis [kg·m²]; holds I_m = J_m.

        ``"paper"``: ⅓ m_l1 l1² + ½ m_l2 l2² + I_m; ``"consistent"``: ⅓ m_l1 l1² + ½ m_l2 l1² + I_m.
        """
        d = self.design
        coupler_arm = d.l2 if self.variant == "paper" else d.l1
        return d.m_l1 * d.l1**2 / 3.0 + 0.5 * d.m_l2 * coupler_arm**2 + d.rotor_inertia

    @property
    def joint_inertia_kg_m2(self) -> float:
        """The scalar on M̂'s diagonal: I_J, plus J_m again for ``"paper"`` (Eq. 25) [kg·m²]."""
        extra = self.design.rotor_inertia if self.variant == "paper" else 0.0
        return self.input_inertia_kg_m2 + extra

    @property
    def link_gravity_nm(self) -> float:
        """k_g with link gravity k_g cos θ_i [N·m] (Eqs. 16-17).

        ``"paper"``: ½ l1 g (m_l1 + ½ m_l2); ``"consistent"``: ½ l1 g (m_l1 + m_l2).
        """
        d = self.design
        coupler = 0.5 * d.m_l2 if self.variant == "paper" else d.m_l2
        return 0.5 * d.l1 * d.gravity_mps2 * (d.m_l1 + coupler)

    def platform_inertia_platform_frame(self) -> np.ndarray:
        """K of Eq. (15) in the platform frame, about the platform origin, shape (6, 6).

        ``"paper"``: diag(m, m, m, m r_p/4, m r_p/2, m r_p/2) as printed (its last
        three entries are in kg·m, not inertias).  ``"consistent"``: the spatial
        inertia [[m I, −[s]×], [[s]×, I_O]] of the disc plus ½ m_l2 at each b_i.
        """
        d, m = self.design, self.lumped_mass_kg
        if self.variant == "paper":
            return np.diag([m, m, m, m * d.r_p / 4.0, m * d.r_p / 2.0, m * d.r_p / 2.0])
        b = platform_points(d)
        half = 0.5 * d.m_l2
        t = d.platform_thickness
        disc = np.diag([d.m_p * (3.0 * d.r_p**2 + t**2) / 12.0] * 2 + [0.5 * d.m_p * d.r_p**2])
        points = half * (np.sum(b**2) * np.eye(3) - b.T @ b)
        first_moment = half * b.sum(axis=0)
        k = np.zeros((6, 6))
        k[:3, :3] = m * np.eye(3)
        k[:3, 3:] = -skew(first_moment)
        k[3:, :3] = skew(first_moment)
        k[3:, 3:] = disc + points
        return k

    def platform_inertia(self, rotation: ArrayLike) -> np.ndarray:
        """K in the world frame for platform orientations R, shape (6, 6) or (N, 6, 6).

        ``"paper"``: the constant matrix as printed; ``"consistent"``: diag(R, R) K_p diag(R, R)ᵀ.
        """
        r = np.asarray(rotation, dtype=float)
        single = r.ndim == 2
        _, r, _ = as_poses(np.zeros(3), r)
        k = self._platform_inertia_world(r)
        return k[0] if single else k

    def _platform_inertia_world(self, rotation: np.ndarray) -> np.ndarray:
        k_p = self.platform_inertia_platform_frame()
        if self.variant == "paper":
            return np.broadcast_to(k_p, (len(rotation), 6, 6))
        big = np.zeros((len(rotation), 6, 6))
        big[:, :3, :3] = rotation
        big[:, 3:, 3:] = rotation
        return big @ k_p @ np.swapaxes(big, -1, -2)

    # ----------------------------------------------------------------------- model
    def evaluate(
        self,
        theta_rad: ArrayLike,
        theta_dot_rad_s: ArrayLike,
        pose: tuple[ArrayLike, ArrayLike] | None = None,
        engine: Engine = "numba",
    ) -> DecoupledTerms:
        """Every term of the model at the states (q, q̇), computing FK, J and d/dt(J⁻¹) once.

        Parameters
        ----------
        theta_rad : array_like, shape (6,) or (N, 6)
            Motor angles q [rad].
        theta_dot_rad_s : array_like, same shape as ``theta_rad``
            Motor rates q̇ [rad/s].
        pose : (position, rotation), optional
            The platform pose for these q, shapes (3,), (3, 3) or (N, 3), (N, 3, 3);
            by default it is computed with :func:`rss6_pin.forward_kinematics`
            (Newton from home).  It must close the legs to ``POSE_TOLERANCE_M``.
        engine : {"numba", "numpy"}
            The compiled kernel (default; :func:`rss6_pin.kinematics.kernels.decoupled_terms`) or the NumPy reference
            it is
            tested against to rounding.

        Returns
        -------
        DecoupledTerms
            With arrays of the shapes listed there, the leading N dropped for one state.

        Raises
        ------
        InvalidInputError
            For malformed angles, rates or pose, or a pose that does not fit θ.
        SingularPoseError
            Where J (or J_q) is not invertible.
        ConvergenceError
            If forward kinematics fails (only when ``pose`` is not given).
        """
        fast = self._one_state(theta_rad, theta_dot_rad_s, pose, engine)
        if fast is not None:
            return fast
        theta, single = as_angles(theta_rad, "theta_rad")
        theta_dot = _like_theta(theta_dot_rad_s, "theta_dot_rad_s", theta, single)
        terms = dispatch({"numba": self._compiled_terms, "numpy": self._reference_terms}, engine)
        position, rotation, values = terms(theta, theta_dot, pose, single)
        if not _kinematics().all_finite(values["bias"]):
            finite_result("decoupled model bias N̂", values["bias"])  # raises, with its message
        values.update(theta_rad=theta, theta_dot_rad_s=theta_dot, position_m=position, rotation=rotation)
        if single:
            values = {name: value[0] for name, value in values.items()}
        return DecoupledTerms(**values)

    def _one_state(self, theta_rad: ArrayLike, theta_dot_rad_s: ArrayLike, pose, engine: str
                   ) -> DecoupledTerms | None:
        """:meth:`evaluate` of one state given as float arrays (and its pose, or none), in one compiled call after
        FK's (:func:`rss6_pin.kinematics.kernels.decoupled_state`); None for anything else or anything that fails a
        test:
        the checked path then names it."""
        if not (check_engine(engine) == "numba" and plain_float(theta_rad, (6,))
                and plain_float(theta_dot_rad_s, (6,))):
            return None
        if pose is None:
            pose = forward_kinematics_fast(self.design, theta_rad)
        if not (type(pose) in (tuple, list) and len(pose) == 2 and plain_float(pose[0], (3,))
                and plain_float(pose[1], (3, 3))):
            return None
        values = _compiled().decoupled_state(self.kernel_fields, theta_rad, theta_dot_rad_s, *pose)
        return None if values is None else DecoupledTerms._make(values)

    def _pose(self, theta: np.ndarray, pose, single: bool) -> tuple[np.ndarray, np.ndarray]:
        """The platform poses of N states: FK from home, or the given ones, checked to close the legs."""
        if pose is None:
            return forward_kinematics(self.design, theta)
        position, rotation = _checked_pose(pose, len(theta))
        _refuse_open_pose(np.abs(closure_residual(self.design, theta, position, rotation)).max(axis=-1), single)
        return position, rotation

    def _reference_terms(self, theta: np.ndarray, theta_dot: np.ndarray, pose, single: bool
                         ) -> tuple[np.ndarray, np.ndarray, dict]:
        """The poses of N states (:meth:`_pose`) and the NumPy reference's terms there (:meth:`_terms`)."""
        position, rotation = self._pose(theta, pose, single)
        return position, rotation, self._terms(theta, theta_dot, position, rotation)

    def _compiled_terms(self, theta: np.ndarray, theta_dot: np.ndarray, pose, single: bool
                        ) -> tuple[np.ndarray, np.ndarray, dict]:
        """The poses of N states (as :meth:`_pose`) and the compiled kernel's terms there
        (:func:`rss6_pin.kinematics.kernels.decoupled_terms`); a given pose is checked by the residual the kernel
        returns."""
        if pose is None:
            position, rotation = forward_kinematics(self.design, theta)
        else:
            position, rotation = _checked_pose(pose, len(theta))
        try:
            values = _compiled().decoupled_terms(self, theta, theta_dot, position, rotation)
        except SingularPoseError:
            if pose is not None:  # a pose that does not fit θ is named as such, not as a singularity
                self._pose(theta, pose, single)
            raise
        if pose is not None:
            _refuse_open_pose(values["closure_residual_m"], single)
        return position, rotation, values

    def _terms(self, theta: np.ndarray, theta_dot: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> dict:
        """The state-dependent terms of N states at their poses, in NumPy (the reference of the compiled kernel)."""
        d = self.design
        kin = pose_kinematics_at(d, theta, position, rotation)
        jac, jac_inv = kin.jacobian, kin.jacobian_inverse()
        twist = np.einsum("nij,nj->ni", jac_inv, theta_dot)
        jac_inv_dot = -jac_inv @ kin.with_twist(d, twist).jacobian_dot @ jac_inv  # Eq. (18)
        k = self._platform_inertia_world(rotation)
        jac_inv_t = np.swapaxes(jac_inv, -1, -2)
        eye = np.eye(6)
        platform_mass = jac_inv_t @ k @ jac_inv
        mass = self.joint_inertia_kg_m2 * eye + 0.5 * (platform_mass + np.swapaxes(platform_mass, -1, -2))
        coriolis = d.link_damping * eye + jac_inv_t @ k @ jac_inv_dot
        gravity = self.link_gravity_nm * np.cos(theta) + np.einsum(
            "nij,nj->ni", jac_inv_t, d.gravity_mps2 * k[:, :, 2]
        )
        bias = np.einsum("nij,nj->ni", coriolis, theta_dot) + d.viscous_friction * theta_dot + gravity
        return dict(
            closure_residual_m=np.max(np.abs(np.linalg.norm(kin.r_ab, axis=-1) - d.l2), axis=-1), twist=twist,
            jacobian=jac, jacobian_inverse=jac_inv, jacobian_inverse_dot=jac_inv_dot, platform_inertia=np.array(k),
            mass_matrix=mass, coriolis=coriolis, gravity_torque=gravity, bias=bias,
        )

    def mass_matrix(self, theta_rad: ArrayLike, pose: tuple[ArrayLike, ArrayLike] | None = None) -> np.ndarray:
        """M̂(q) = I_J I + (Jᵀ)⁻¹ K J⁻¹ (Eq. 20), plus J_m I for ``"paper"`` (Eq. 25) [kg·m²].

        ``theta_rad`` has shape (6,) or (N, 6); returns (6, 6) or (N, 6, 6).  ``pose`` as in
        :meth:`evaluate`.
        """
        theta = np.asarray(theta_rad, dtype=float)
        return self.evaluate(theta, np.zeros(theta.shape), pose).mass_matrix

    def gravity_torque(self, theta_rad: ArrayLike, pose: tuple[ArrayLike, ArrayLike] | None = None) -> np.ndarray:
        """G(q) = k_g cos θ + (Jᵀ)⁻¹ K [0 0 g 0 0 0]ᵀ (Eqs. 16-17, 20 as SPEC reads it) [N·m].

        Shape (6,) or (N, 6): the holding torques of a platform at rest.
        """
        theta = np.asarray(theta_rad, dtype=float)
        return self.evaluate(theta, np.zeros(theta.shape), pose).gravity_torque

    def bias(
        self,
        theta_rad: ArrayLike,
        theta_dot_rad_s: ArrayLike,
        pose: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> np.ndarray:
        """N̂(q, q̇) = (C + K_v I) q̇ + G, C = c_d I + (Jᵀ)⁻¹ K d/dt(J⁻¹) (Eqs. 20, 25-26) [N·m].

        Shapes (6,) or (N, 6) in and out.
        """
        return self.evaluate(theta_rad, theta_dot_rad_s, pose).bias

    def torque(
        self,
        theta_rad: ArrayLike,
        theta_dot_rad_s: ArrayLike,
        theta_ddot_rad_s2: ArrayLike,
        pose: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> np.ndarray:
        """τ̂ = M̂(q) q̈ + N̂(q, q̇) (Eq. 26) [N·m], shape (6,) or (N, 6)."""
        theta, single = as_angles(theta_rad, "theta_rad")
        theta_ddot = _like_theta(theta_ddot_rad_s2, "theta_ddot_rad_s2", theta, single)
        terms = self.evaluate(theta_rad, theta_dot_rad_s, pose)
        if single:
            return terms.mass_matrix @ theta_ddot[0] + terms.bias
        return np.einsum("nij,nj->ni", terms.mass_matrix, theta_ddot) + terms.bias


def _refuse_open_pose(residual: np.ndarray, single: bool) -> None:
    """Refuse poses whose closure residual max_i ||B_i − A_i| − l2| (N,) exceeds :data:`POSE_TOLERANCE_M`."""
    if any(value > POSE_TOLERANCE_M for value in residual.tolist()):  # for one state, in a fraction of a µs
        k = int(np.argmax(residual))
        where = "pose" if single else f"pose[{k}]"
        raise InvalidInputError(
            where, f"max ||B_i − A_i| − l2| = {residual[k]:.3g} m",
            f"does not close the legs for theta_rad (limit {POSE_TOLERANCE_M:g} m)",
        )


def _like_theta(value: ArrayLike, field: str, theta: np.ndarray, single: bool) -> np.ndarray:
    """Validate an array that must have the shape of the angles (N, 6), returned as (N, 6)."""
    expected = (6,) if single else theta.shape
    if plain_float(value, expected) and _kinematics().all_finite(value):  # the common case, compiled
        return value[None] if single else value
    array = np.asarray(value, dtype=float)
    if array.shape != expected:
        raise InvalidInputError(field, array.shape, f"must have the shape of theta_rad, {expected}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(field, array.tolist() if array.size <= 12 else "array", "must be finite")
    return array.reshape(theta.shape)


def _checked_pose(pose: tuple[ArrayLike, ArrayLike], count: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``pose=(position, rotation)`` for ``count`` states; returns (N, 3), (N, 3, 3)."""
    if not isinstance(pose, tuple | list) or len(pose) != 2:
        raise InvalidInputError("pose", type(pose).__name__, "must be a pair (position, rotation)")
    position, rotation, _ = as_poses(*pose)
    if len(position) != count:
        raise InvalidInputError("pose", len(position), f"holds {len(position)} poses but there are {count} states")
    return position, rotation


def _compiled() -> ModuleType:
    """:mod:`rss6_pin.dynamics.decoupled_kernels`, loaded on first use."""
    return kernels("rss6_pin.dynamics.decoupled_kernels")


def _kinematics() -> ModuleType:
    """:mod:`rss6_pin.kinematics.kernels`, loaded on first use."""
    return kernels("rss6_pin.kinematics.kernels")
