"""Sliding-mode control on the decoupled model (paper §4.2, Eqs. 31-39).

Law
---
With the tracking error q̃ = q − q_d (Eq. 31) and SPEC's stable surface

    s = q̃̇ + λ q̃                                 (Eq. 32 with the sign fixed),

so that on s = 0 the error decays as q̃̇ = −λ q̃, the reference acceleration is
q̈_r = q̈_d − λ q̃̇ (then ṡ = q̈ − q̈_r), and the torque is

    τ = M̂(q) q̈_r + N̂(q, q̇) − A s − F sat(s/Φ)     (Eqs. 34-35, sgn → sat),

with sat(x) = x for |x| ≤ 1 and sgn(x) outside.  On the true plant M q̈ + N = τ
this gives M ṡ = −A s − F sat(s/Φ) + Δf, Δf = (M̂ − M) q̈_r + (N̂ − N) (Eq. 36 with
SPEC's reading of Δf), so wherever |Δf_i| ≤ F_i − η_i and |s_i| > Φ_i the paper's
Lyapunov argument (Eqs. 38-39) gives Σ s_i (Δf_i − F_i sgn s_i) ≤ −Σ η_i |s_i|:
η [N·m] is the margin by which F exceeds the model-error bound, F = bound + η.
All six joints are handled at once (vectorised, λ, A, F, Φ diagonal).

Estimate
--------
M̂ and N̂ are evaluated at the MEASURED state (θ, θ̇) by the model named by ``estimate``:
:class:`rss6_pin.dynamics.decoupled.DecoupledModel` (``"paper"`` by default, as the paper used; or
``"consistent"``), or the exact model itself (``"exact"``, with no payload:
:meth:`rss6_pin.dynamics.exact.ExactModel.motor_dynamics_from`, about 25 µs a period), so that the one class covers
every estimate and F is the bound of its own error.  The platform pose it needs comes from forward kinematics of
the measured θ, warm-started from the pose of the previous sample (the reference pose after a
:meth:`SMC.reset`), so that Newton takes one or two steps and stays on the
assembly mode being tracked.  In ``simulate`` the whole loop runs compiled with this law (:meth:`SMC.compiled_law`,
:func:`rss6_pin.controllers.smc_kernels.smc_samples_kernel`: no Python between two samples); called from Python,
every period is two compiled calls: FK with the decoupled model at its pose
(:func:`rss6_pin.dynamics.decoupled_kernels.measured_model`; for the exact estimate FK, then
:func:`rss6_pin.dynamics.plant_kernels.motor_terms_kernel`), then the law
(:func:`rss6_pin.controllers.smc_kernels.smc_torque_kernel`); about one
``constraintDynamics`` in all, against about a millisecond through the checked NumPy path they are tested against
to rounding.
If forward kinematics fails (``ConvergenceError``) or the measured pose is singular
(``SingularPoseError``), the model is evaluated at the reference angles θ_d with the reference pose (which closes by
construction) and the measured rates; the event is logged as a warning, counted in
:attr:`SMC.fallback_count`, and the next sample warm-starts from the reference pose.

Choice of A and Φ (sample time T = 1 ms)
-----------------------------------------
Inside the boundary layer the switching term is linear, F sat(s/Φ) = (F/Φ) s, so
the law acts on s with the gain k = A + F/Φ [N·m·s/rad]; as a PD on q̃ it has
K_p = k λ and K_d = k + M̂ λ.  A sampled loop with a zero-order hold and
backward-difference rates stays stable and well damped while k T / M stays
below about one; the smallest eigenvalue of the exact motor-space mass matrix at
home is M ≈ 1.23e-3 kg·m² (diagonal ≈ 1.8e-3).  The paper gives neither A nor Φ; their declared rules
(:func:`rss6_pin.sim.assumptions.smc_damping_rule`, :func:`rss6_pin.sim.assumptions.smc_boundary_layer_rule`, the
defaults of :class:`rss6_pin.sim.assumptions.Assumptions`, so that :meth:`SMCGains.paper` is the reproduction's SMC):

    A = ρ M_ref / (3 T),  ρ = 0.5, M_ref = 1.2e-3 kg·m²        →  A = 0.2 N·m·s/rad at 1 ms,
    Φ = F q_ω / η,  q_ω = 2π/16384 / T = 0.38 rad/s             →  Φ = 6.14 rad/s for F = 1.6,

so that a one-count flicker of the measured rate moves the switching torque by at most η.  Then k = 0.46 N·m·s/rad
and k T / M_ref = 0.38, and the linear loop per joint (plant inertia 1.23e-3 … 2.6e-3 kg·m², model inertia in K_d
up to the "paper" M̂'s largest diagonal entry, 8.3e-3) has its sampled poles inside the unit circle, the slowest at
e^(−λT) ≈ 0.982, the surface itself (:meth:`SMCGains.boundary_layer_poles` computes them).
:meth:`SMCGains.retuned` either scales Φ with F (the constant-slope retune: F/Φ, and so the sampled loop inside the
layer, unchanged) or holds Φ at the paper's (the literal retune: a smaller F is a softer switching term).

Record
------
With ``record=True`` the controller keeps, per call, the estimate τ̂ = M̂ q̈_r + N̂, q̈_r and the pose it used
(:meth:`SMC.history`): what the certificate of Eqs. 38-39 compares with the exact model along a run.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.design import Design
from rss6_pin.dynamics.decoupled import MEASURED_FK_BRANCH, MEASURED_FK_MAX_ITERATIONS, DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.engines import kernels
from rss6_pin.errors import ConvergenceError, InvalidInputError, SingularPoseError
from rss6_pin.paper import ASSUMED_SAMPLE_TIME_S as DEFAULT_SAMPLE_TIME_S
from rss6_pin.paper import LEGS, SMC_ETA_NM, SMC_LAMBDA_PER_S, SMC_SWITCHING_GAIN_NM
from rss6_pin.sim.assumptions import smc_boundary_layer_rule, smc_damping_rule
from rss6_pin.sim.control import JointReference, Measurement

from .base import VelocityMeasurement, per_joint, positive_scalar, rigid_joint, sampled_loop_poles

logger = logging.getLogger(__name__)

#: What M̂, N̂ come from: the paper's decoupled model, SPEC's consistent one, or the exact model (no payload).
Estimate = Literal["paper", "consistent", "exact"]
ESTIMATES: tuple[str, ...] = ("paper", "consistent", "exact")
#: How a retune sets Φ: scaled with F (F/Φ kept) or held at the paper's Φ.
BoundaryLayer = Literal["scaled", "held"]

#: Closure tolerance of the per-sample FK of the measured angles [m]: far below the encoders' ~30 µm at the
#: platform, and one warm-started Newton step reaches it (1e-12 would take two).
FK_TOLERANCE_M = 1e-9



def sat(x: ArrayLike) -> np.ndarray:
    """Saturation sat(x) = x for |x| ≤ 1, sgn(x) for |x| > 1 (the smooth stand-in for sgn of Eq. 35)."""
    return np.minimum(np.maximum(np.asarray(x, dtype=float), -1.0), 1.0)


def sliding_variable(theta_error_rad: ArrayLike, theta_dot_error: ArrayLike, lambda_per_s: ArrayLike) -> np.ndarray:
    """s = q̃̇ + λ q̃ [rad/s] (Eq. 32 with SPEC's stable sign), elementwise."""
    return np.asarray(theta_dot_error, dtype=float) + np.asarray(lambda_per_s) * np.asarray(theta_error_rad)


@dataclass(frozen=True)
class SMCGains:
    """Diagonal SMC parameters, one value per joint (scalars broadcast to six).

    Parameters
    ----------
    lambda_per_s : float or array_like (6,)
        λ of Eq. (32) [1/s], > 0: the error's decay rate on the surface.
    switching_gain_nm : float or array_like (6,)
        F of Eq. (35) [N·m], >= 0: bound on the model error plus η.
    damping_nms_per_rad : float or array_like (6,)
        A of Eq. (34) [N·m·s/rad], >= 0.
    boundary_layer_rad_s : float or array_like (6,)
        Φ [rad/s], > 0: width of the boundary layer of sat(s/Φ).
    eta_nm : float or array_like (6,)
        η of Eq. (33) [N·m], > 0: the margin of F over the model-error bound.
    sample_time_s : float
        Sample period T [s] the gains are tuned for.

    Raises
    ------
    InvalidInputError
        Naming the field, for a wrong length, a non-finite value or a wrong sign.
    """

    lambda_per_s: np.ndarray
    switching_gain_nm: np.ndarray
    damping_nms_per_rad: np.ndarray
    boundary_layer_rad_s: np.ndarray
    eta_nm: np.ndarray = SMC_ETA_NM
    sample_time_s: float = DEFAULT_SAMPLE_TIME_S

    def __post_init__(self) -> None:
        checks = {
            "lambda_per_s": {"positive": True},
            "switching_gain_nm": {"non_negative": True},
            "damping_nms_per_rad": {"non_negative": True},
            "boundary_layer_rad_s": {"positive": True},
            "eta_nm": {"positive": True},
        }
        for name, kw in checks.items():
            object.__setattr__(self, name, per_joint(name, getattr(self, name), **kw))
        object.__setattr__(self, "sample_time_s", positive_scalar("sample_time_s", self.sample_time_s))

    # ------------------------------------------------------------------------- presets
    @classmethod
    def from_switching_gain(
        cls,
        switching_gain_nm: ArrayLike,
        *,
        lambda_per_s: ArrayLike = SMC_LAMBDA_PER_S,
        eta_nm: ArrayLike = SMC_ETA_NM,
        sample_time_s: float = DEFAULT_SAMPLE_TIME_S,
    ) -> SMCGains:
        """Gains for F with A and Φ from the sample time by their declared rules (module docstring), Φ scaled with F
        (Φ_i = F_i q_ω / η: the paper SMC's slope F/Φ on every joint); a joint with F_i = 0 gets Φ_i = 1 rad/s (its
        switching term is then zero anyway)."""
        t = positive_scalar("sample_time_s", sample_time_s)
        f = per_joint("switching_gain_nm", switching_gain_nm, non_negative=True)
        phi = np.where(f > 0.0, smc_boundary_layer_rule(t, 1.0) * f, 1.0)
        return cls(lambda_per_s=lambda_per_s, switching_gain_nm=f, damping_nms_per_rad=smc_damping_rule(t),
                   boundary_layer_rad_s=phi, eta_nm=eta_nm, sample_time_s=t)

    @classmethod
    def paper(cls, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, **kwargs) -> SMCGains:
        """λ = 18, η = 0.1, F = 1.6 (§5); A = 0.2 N·m·s/rad and Φ = 6.14 rad/s at T = 1 ms (the reproduction's SMC
        under the default assumptions)."""
        return cls.from_switching_gain(SMC_SWITCHING_GAIN_NM, sample_time_s=sample_time_s, **kwargs)

    @classmethod
    def retuned(
        cls,
        bounds_F_per_joint_nm: Sequence[float] | np.ndarray,
        eta: ArrayLike = SMC_ETA_NM,
        *,
        boundary_layer: BoundaryLayer = "scaled",
        **kwargs,
    ) -> SMCGains:
        """F_i = bound_i + η from a per-joint model-error bound |Δf_i| ≤ bound_i [N·m] (Eq. 37).

        ``boundary_layer="scaled"`` keeps the slope F/Φ of :meth:`from_switching_gain` (Φ_i ∝ F_i);
        ``"held"`` keeps the paper's Φ (:meth:`paper`) on every joint, so that a smaller F is a softer switching
        term.
        """
        if np.ndim(bounds_F_per_joint_nm) != 1:
            raise InvalidInputError("bounds_F_per_joint_nm", np.shape(bounds_F_per_joint_nm),
                                    f"must hold {LEGS} bounds, one per joint")
        if boundary_layer not in ("scaled", "held"):
            raise InvalidInputError("boundary_layer", boundary_layer, "must be 'scaled' or 'held'")
        bounds = per_joint("bounds_F_per_joint_nm", bounds_F_per_joint_nm, non_negative=True)
        eta_nm = per_joint("eta", eta, positive=True)
        gains = cls.from_switching_gain(bounds + eta_nm, eta_nm=eta_nm, **kwargs)
        if boundary_layer == "scaled":
            return gains
        held = cls.paper(**kwargs).boundary_layer_rad_s
        return dataclasses.replace(gains, boundary_layer_rad_s=held)

    # ------------------------------------------------------------------------- checks
    @property
    def linear_gain_nms_per_rad(self) -> np.ndarray:
        """k = A + F/Φ [N·m·s/rad], the gain on s inside the boundary layer, shape (6,)."""
        return self.damping_nms_per_rad + self.switching_gain_nm / self.boundary_layer_rad_s

    @property
    def model_error_bound_nm(self) -> np.ndarray:
        """F − η [N·m]: the |Δf| the switching term can reject with margin η (Eqs. 33, 37)."""
        return self.switching_gain_nm - self.eta_nm

    def boundary_layer_poles(
        self,
        plant_inertia_kg_m2: float,
        model_inertia_kg_m2: float | None = None,
        velocity: VelocityMeasurement = "backward_difference",
        plant_damping_nms_per_rad: float = 0.0,
    ) -> np.ndarray:
        """z-plane poles of each joint's linear loop inside the boundary layer, shape (6, 2 or 3).

        For one joint I θ̈ = τ − c θ̇ with the model's inertia M̂ in the law, the law inside
        the layer is a PD on q̃ with K_p = k λ, K_d = k + M̂ λ (k = A + F/Φ), sampled with
        a ZOH at T; see :func:`~rss6_pin.controllers.base.sampled_loop_poles`.
        ``model_inertia_kg_m2`` defaults to the plant inertia (a perfect model).
        """
        m_hat = plant_inertia_kg_m2 if model_inertia_kg_m2 is None else model_inertia_kg_m2
        a, b = rigid_joint(plant_inertia_kg_m2, plant_damping_nms_per_rad)
        k = self.linear_gain_nms_per_rad
        gains = np.stack([k * self.lambda_per_s, k + m_hat * self.lambda_per_s], axis=-1)
        return sampled_loop_poles(a, b, gains, self.sample_time_s, velocity)


def smc_torque(
    mass_matrix: np.ndarray,
    bias_nm: np.ndarray,
    theta_error_rad: np.ndarray,
    theta_dot_error: np.ndarray,
    theta_ddot_desired: np.ndarray,
    gains: SMCGains,
) -> tuple[np.ndarray, np.ndarray]:
    """τ = M̂ q̈_r + N̂ − A s − F sat(s/Φ), q̈_r = q̈_d − λ q̃̇ (Eqs. 32, 34-35).

    Parameters
    ----------
    mass_matrix : ndarray, shape (6, 6)
        M̂ [kg·m²] at the measured state.
    bias_nm : ndarray, shape (6,)
        N̂ [N·m] at the measured state.
    theta_error_rad, theta_dot_error, theta_ddot_desired : ndarray, shape (6,)
        q̃ = q − q_d [rad], q̃̇ [rad/s], q̈_d [rad/s²].
    gains : SMCGains

    Returns
    -------
    torque_nm : ndarray, shape (6,)
    s : ndarray, shape (6,)
        The sliding variable [rad/s].
    """
    s = sliding_variable(theta_error_rad, theta_dot_error, gains.lambda_per_s)
    qdd_r = theta_ddot_desired - gains.lambda_per_s * theta_dot_error
    torque = (mass_matrix @ qdd_r + bias_nm - gains.damping_nms_per_rad * s
              - gains.switching_gain_nm * sat(s / gains.boundary_layer_rad_s))
    return torque, s


#: The shape of one row of each :class:`SMCHistory` field.
HISTORY_SHAPES = ((6,), (6,), (6,), (6,), (3,), (3, 3))


class SMCHistory(NamedTuple):
    """What a recording :class:`SMC` estimated at each call (:meth:`SMC.history`), one row per call."""

    theta_rad: np.ndarray  #: (K, 6) the measured θ it was called with
    theta_dot: np.ndarray  #: (K, 6) the measured θ̇ [rad/s]
    estimate_nm: np.ndarray  #: (K, 6) τ̂ = M̂ q̈_r + N̂ at the measured state
    reference_acceleration: np.ndarray  #: (K, 6) q̈_r = q̈_d − λ q̃̇ [rad/s²]
    position_m: np.ndarray  #: (K, 3) the platform pose the estimate used
    rotation: np.ndarray  #: (K, 3, 3)


class SMC:
    """Sliding-mode controller of §4.2; see the module docstring.

    Parameters
    ----------
    design : Design
        The manipulator the model describes (the payload is not known to the model).
    gains : SMCGains
        λ, F, A, Φ, η and the sample time; :meth:`paper` and :meth:`retuned` build them.
    estimate : {"paper", "consistent", "exact"}
        Where M̂, N̂ come from (default "paper", the decoupled model as the paper used it; module docstring).
    name : str
    record : bool
        Keep what each call estimated (:meth:`history`).

    Attributes
    ----------
    fallback_count : int
        Samples since :meth:`reset` at which forward kinematics of the measured θ failed and
        the reference pose was used instead.
    last_sliding_variable : numpy.ndarray or None
        s [rad/s] at the last Python call (for diagnostics; the compiled loop does not set it).
    """

    def __init__(self, design: Design, gains: SMCGains, *, estimate: Estimate = "paper", name: str = "SMC",
                 record: bool = False) -> None:
        if not isinstance(gains, SMCGains):
            raise InvalidInputError("gains", type(gains).__name__, "must be an SMCGains")
        if estimate not in ESTIMATES:
            raise InvalidInputError("estimate", estimate, f"must be one of {ESTIMATES}")
        self.estimate = estimate
        nominal = dataclasses.replace(design, payload_mass=0.0)
        self.model = ExactModel(nominal) if estimate == "exact" else DecoupledModel(design, estimate)
        self.gains = gains
        self._law = kernels("rss6_pin.controllers.smc_kernels")
        self._gains = tuple(self._law.law_gains(gains))  # once: the law runs every period
        self.name = name
        self.record = record
        self.reset()

    @property
    def design(self) -> Design:
        """The manipulator of the model."""
        return self.model.design

    @property
    def sample_time_s(self) -> float:
        """Sample period T [s] (from the gains)."""
        return self.gains.sample_time_s

    # ------------------------------------------------------------------------- presets
    @classmethod
    def paper(
        cls, design: Design, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, *, estimate: Estimate = "paper"
    ) -> SMC:
        """λ = 18, η = 0.1, F = 1.6 (§5) with A, Φ from the sample time (:meth:`SMCGains.paper`)."""
        return cls(design, SMCGains.paper(sample_time_s), estimate=estimate, name="SMC (paper)")

    @classmethod
    def retuned(
        cls,
        design: Design,
        bounds_F_per_joint_nm: Sequence[float] | np.ndarray,
        eta: ArrayLike = SMC_ETA_NM,
        *,
        sample_time_s: float = DEFAULT_SAMPLE_TIME_S,
        estimate: Estimate = "paper",
        lambda_per_s: ArrayLike = SMC_LAMBDA_PER_S,
        boundary_layer: BoundaryLayer = "scaled",
    ) -> SMC:
        """F_i = bound_i + η from six bounds [N·m] on the error of ``estimate`` (:meth:`SMCGains.retuned`)."""
        gains = SMCGains.retuned(bounds_F_per_joint_nm, eta, boundary_layer=boundary_layer,
                                 sample_time_s=sample_time_s, lambda_per_s=lambda_per_s)
        return cls(design, gains, estimate=estimate, name="SMC (retuned)")

    # ------------------------------------------------------------------------- protocol
    def reset(self) -> None:
        """Forget the warm-start pose, the fallback count, the last s and the record."""
        self._pose: tuple[np.ndarray, np.ndarray] | None = None
        self.fallback_count = 0
        self.last_sliding_variable: np.ndarray | None = None
        self._history: list[tuple[np.ndarray, ...]] = []
        self._compiled_history: tuple[np.ndarray, ...] = tuple(np.empty((0, *shape)) for shape in HISTORY_SHAPES)

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        """τ = M̂ q̈_r + N̂ − A s − F sat(s/Φ) at the measured state [N·m], shape (6,)."""
        theta, theta_dot = measurement.theta_rad, measurement.theta_dot
        guess = self._pose if self._pose is not None else (reference.position, reference.rotation)
        try:
            mass, bias, self._pose = self._measured_model(theta, theta_dot, guess)
        except (ConvergenceError, SingularPoseError) as exc:
            self.fallback_count += 1
            self._pose = None
            logger.warning("%s at t = %.4f s: model at the measured state failed (%s); using the "
                           "reference angles and pose", self.name, measurement.time_s, exc)
            guess = (reference.position, reference.rotation)
            mass, bias = self._reference_model(reference, theta_dot)
        out = np.empty((2, 6))
        self._law.smc_torque_kernel(mass, bias, theta, reference.theta_rad, theta_dot, reference.theta_dot,
                                    reference.theta_ddot, self._gains, out)
        self.last_sliding_variable = out[1]
        if self.record:
            qdd_r = reference.theta_ddot - self.gains.lambda_per_s * (theta_dot - reference.theta_dot)
            pose = self._pose or guess
            self._history.append((theta.copy(), theta_dot.copy(), mass @ qdd_r + bias, qdd_r, pose[0], pose[1]))
        return out[0]

    def history(self) -> SMCHistory:
        """What each call since :meth:`reset` estimated (``record=True``; empty arrays otherwise): the samples of
        the compiled loop first, then those of Python calls."""
        columns = zip(*self._history, strict=True) if self._history else ([] for _ in HISTORY_SHAPES)
        called = [np.array(c).reshape(-1, *shape) for c, shape in zip(columns, HISTORY_SHAPES, strict=True)]
        return SMCHistory(*(np.concatenate([early, late]) for early, late in
                            zip(self._compiled_history, called, strict=True)))

    # ------------------------------------------------------------------------- the compiled loop
    def compiled_law(self, samples: dict[str, np.ndarray], offsets_rad: np.ndarray) -> tuple | None:
        """What ``simulate`` needs to run the whole loop compiled with this law
        (:func:`~rss6_pin.controllers.smc_kernels.smc_samples_kernel`): the kernel, its law and its references, from
        the run's reference arrays (keyed as :class:`~rss6_pin.sim.control.JointReference`'s fields) and the
        encoders' offsets per sample (K, 6) [rad]."""
        size = len(samples["theta_rad"]) if self.record else 0
        self._keep = self._law.LawState(np.empty((1, 3)), np.empty((1, 3, 3)), np.zeros(1, np.int64),
                                        np.empty((size, 6)), np.empty((size, 6)), np.empty((size, 12)),
                                        np.empty((size, 12)), self.record, FK_TOLERANCE_M)
        references = (samples["theta_rad"], samples["theta_dot"], samples["theta_ddot"], offsets_rad,
                      samples["position"], samples["rotation"])
        return self._law.smc_samples_kernel, (self._estimate_fields, self._gains, tuple(self._keep)), references

    @functools.cached_property
    def _estimate_fields(self) -> tuple:
        """The estimate as the compiled loop reads it (:func:`~rss6_pin.controllers.smc_kernels.measured_estimate`)."""
        if self.estimate != "exact":
            return self.model.kernel_fields
        return tuple(self._law.ExactEstimate(*self.model.motor_terms_fields, float(self.design.viscous_friction),
                                             MEASURED_FK_MAX_ITERATIONS, MEASURED_FK_BRANCH))

    def compiled_handover(self, sample: int) -> None:
        """The compiled loop stopped before ``sample``: take over its warm-start pose and its records."""
        keep = self._keep
        if keep.has_pose[0]:
            self._pose = (keep.position[0].copy(), keep.rotation[0].copy())
        if self.record:
            self._compiled_history = (keep.measured[:sample, :6].copy(), keep.measured[:sample, 6:].copy(),
                                      keep.estimate[:sample].copy(),
                                      keep.reference_acceleration[:sample].copy(), keep.poses[:sample, :3].copy(),
                                      keep.poses[:sample, 3:].reshape(-1, 3, 3).copy())

    def _reference_model(self, reference: JointReference, theta_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(M̂, N̂) at the reference angles and pose (which close by construction) with the measured rates: the
        fallback where the measured state has no model."""
        pose = (reference.position, reference.rotation)
        if self.estimate == "exact":
            return self.model.motor_dynamics_from(reference.theta_rad, theta_dot, pose)[:2]
        terms = self.model.evaluate(reference.theta_rad, theta_dot, pose)
        return terms.mass_matrix, terms.bias

    def _measured_model(self, theta: np.ndarray, theta_dot: np.ndarray, guess: tuple[np.ndarray, np.ndarray]):
        """(M̂, N̂, pose) at (θ, θ̇): FK warm-started from ``guess``, then the estimate, in one compiled call for the
        decoupled model (:func:`rss6_pin.dynamics.decoupled_kernels.measured_model`)."""
        if self.estimate == "exact":
            return self.model.motor_dynamics_from(theta, theta_dot, guess, FK_TOLERANCE_M)
        mass, bias, position, rotation = kernels("rss6_pin.dynamics.decoupled_kernels").measured_model(
            self.model, theta, theta_dot, *guess, FK_TOLERANCE_M)
        return mass, bias, (position, rotation)
