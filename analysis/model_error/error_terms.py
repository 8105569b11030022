"""Δf = τ̂ − τ (Eq. 36) of the decoupled variants against the exact model, and its exact supremum at one pose.

With τ = M θ̈ + h the exact model (:class:`~rss6_pin.dynamics.exact.ExactModel`) and τ̂ = M̂ θ̈ + N̂
the decoupled one (Eq. 34), three exact structures leave only the pose to be searched
numerically (:mod:`rss6_pin.analysis.model_error.bounds_search`):

1. **ξ̇ in closed form.**  With θ̈ = J ξ̇ + J̇ ξ (Eq. 18), Δf = a ξ̇ + c, a = (M̂ − M) J,
   c = (M̂ − M) J̇ ξ + N̂ − h, so sup over the ξ̇ box is |c_i| + Σ_j |a_ij| ξ̇max_j
   (:func:`rate_supremum`).
2. **Payload at an endpoint.**  The exact M and h are affine in the point mass, so
   |Δf_i| (convex in m) peaks at m_lo or m_hi: ExactModel is built at both ends
   (:class:`ErrorEvaluator`).
3. **ξ by a global box QP.**  At a fixed pose, a depends on the pose only and c is a
   quadratic polynomial in ξ (Coriolis terms are quadratic in the rates, J̇ is linear
   in ξ), identified exactly from 28 evaluations (polarisation); its extremes over
   the ξ box are found by enumerating the 3⁶ faces (:func:`box_quadratic_extrema`).

So F_i(pose) = sup |Δf_i| over (ξ, ξ̇, payload) (:func:`pose_supremum`) is exact at every evaluated pose.

Besides the two decoupled variants, the estimate may be ``"exact"`` (:data:`ESTIMATES`): the exact model with the
nominal payload (none), as an SMC whose M̂, N̂ are the exact model would use.  Its Δf is then the payload's
torque alone, and the same three structures hold (the estimate is rigid-body exact, quadratic in ξ).
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from tqdm import tqdm

from rss6_pin.design import Design
from rss6_pin.dynamics.decoupled import VARIANTS, DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.jacobian import pose_kinematics
from rss6_pin.kinematics.poses import poses_from_coordinates

from .error_region import DOF, ErrorRegion

#: The estimates τ̂ whose error Δf = τ̂ − τ can be bounded: the decoupled variants and the exact model itself
#: (with the nominal payload, none: its Δf is the unknown payload's torque).
ESTIMATES: tuple[str, ...] = (*VARIANTS, "exact")


class EstimateTerms(NamedTuple):
    """M̂ [kg·m²], N̂ [N·m] and the holding torque Ĝ [N·m] of :class:`ExactEstimate`, as :class:`DecoupledModel`'s
    terms name them."""

    mass_matrix: np.ndarray
    bias: np.ndarray
    gravity_torque: np.ndarray


class ExactEstimate:
    """The exact model with no payload as an estimate, with the two calls of :class:`DecoupledModel` that the
    worst cases use (:meth:`evaluate`, :meth:`torque`) for one state."""

    def __init__(self, design: Design) -> None:
        self.design = dataclasses.replace(design, payload_mass=0.0)
        self.exact = ExactModel(self.design)

    def evaluate(self, theta: np.ndarray, theta_dot: np.ndarray, pose: tuple[np.ndarray, np.ndarray]) -> EstimateTerms:
        """M̂, N̂ and Ĝ at (θ, θ̇) with the platform pose ``pose`` (FK starts there)."""
        state = self.exact.assemble_motors(theta, theta_dot, guess=pose)
        mass, bias = self.exact.motor_terms(state)
        return EstimateTerms(mass, bias, self.exact.gravity_torque(theta))

    def torque(self, theta: np.ndarray, theta_dot: np.ndarray, theta_ddot: np.ndarray,
               pose: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """τ̂ = M̂ θ̈ + N̂ [N·m]."""
        terms = self.evaluate(theta, theta_dot, pose)
        return terms.mass_matrix @ theta_ddot + terms.bias


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ErrorTerms:
    """Exact and decoupled terms at N states (pose, twist), for E payload ends and V variants.

    Arrays: ``mass_exact`` (E, N, 6, 6), ``bias_exact`` (E, N, 6) [h of τ = M θ̈ + h],
    ``gravity_exact`` (E, N, 6) or None, ``mass_model`` (V, N, 6, 6), ``bias_model``
    (V, N, 6) [N̂], ``gravity_model`` (V, N, 6) [G], ``jacobian`` (N, 6, 6) and
    ``accel_offset`` (N, 6) = J̇ ξ, so that θ̈ = J ξ̇ + J̇ ξ (Eq. 18).
    """

    coordinates: np.ndarray
    twist: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    jacobian: np.ndarray
    accel_offset: np.ndarray
    mass_exact: np.ndarray
    bias_exact: np.ndarray
    gravity_exact: np.ndarray | None
    mass_model: np.ndarray
    bias_model: np.ndarray
    gravity_model: np.ndarray

    @property
    def mass_error(self) -> np.ndarray:
        """M̂ − M, shape (V, E, N, 6, 6) [kg·m²]."""
        return self.mass_model[:, None] - self.mass_exact[None]

    @property
    def rate_gain(self) -> np.ndarray:
        """a = (M̂ − M) J with Δf = a ξ̇ + c, shape (V, E, N, 6, 6)."""
        return self.mass_error @ self.jacobian

    @property
    def offset(self) -> np.ndarray:
        """c = (M̂ − M) J̇ ξ + N̂ − h, shape (V, E, N, 6) [N·m]."""
        inertial = np.einsum("veNij,Nj->veNi", self.mass_error, self.accel_offset)
        return inertial + self.bias_model[:, None] - self.bias_exact[None]


class ErrorEvaluator:
    """Evaluates Δf = τ̂ − τ (Eq. 36) of decoupled variants against the exact model.

    Parameters
    ----------
    design : Design
        The manipulator; its ``payload_mass`` is ignored (the range comes from ``payload_range_kg``),
        its ``payload_offset`` places the payload of the exact model.
    payload_range_kg : (lo, hi)
        ExactModel is built at both ends (one model if lo == hi): M and h are affine in the mass.
    variants : sequence of {"paper", "consistent", "exact"}
        The estimates (:data:`ESTIMATES`); ``"exact"`` needs a payload range from 0 kg (its nominal payload).
    """

    def __init__(self, design: Design, payload_range_kg: tuple[float, float], variants: Sequence[str]) -> None:
        self.design = dataclasses.replace(design, payload_mass=0.0)
        self.payloads_kg = tuple(sorted({float(m) for m in payload_range_kg}))
        self.exact = tuple(ExactModel(dataclasses.replace(design, payload_mass=m)) for m in self.payloads_kg)
        self.variants = tuple(variants)
        if "exact" in self.variants and self.payloads_kg[0] != 0.0:
            raise InvalidInputError("payload_mass_range_kg", list(payload_range_kg),
                                    "must start at 0 kg for the 'exact' estimate (it knows no payload)")
        self.models = tuple(ExactEstimate(self.design) if v == "exact" else DecoupledModel(self.design, v)
                            for v in self.variants)
        first = self.exact[0]
        # A payload is a fixed link merged into the platform body: the tree layout is the same, so
        # one assembled state serves every payload model.
        self._shared_state = all(
            m.model.nq == first.model.nq and m.model.nv == first.model.nv
            and np.array_equal(m.chain.motor_v, first.chain.motor_v) for m in self.exact
        )
        self.exact_states = 0

    def terms(
        self, coordinates: np.ndarray, twists: np.ndarray, with_gravity: bool = False, progress: bool = False
    ) -> ErrorTerms:
        """Every term at (N, 6) pose coordinates [dx, dy, dz, roll, pitch, yaw] and (N, 6) world twists."""
        coords = np.atleast_2d(np.asarray(coordinates, dtype=float))
        xi = np.atleast_2d(np.asarray(twists, dtype=float))
        position, rotation = poses_from_coordinates(self.design, coords)
        kin = pose_kinematics(self.design, position, rotation, xi)
        theta, jac, jac_dot = kin.theta_rad, kin.jacobian, kin.jacobian_dot
        theta_dot = np.einsum("nij,nj->ni", jac, xi)
        mass, bias, gravity = self._exact_terms(position, rotation, xi, with_gravity, progress)
        # The exact estimate's terms are the exact model's at payload 0 (its first end); its holding torque is
        # only computed with the gravity terms (NaN otherwise: no caller reads it then).
        no_gravity = np.full_like(bias[0], np.nan)
        models = [EstimateTerms(mass[0], bias[0], no_gravity if gravity is None else gravity[0]) if v == "exact"
                  else m.evaluate(theta, theta_dot, pose=(position, rotation))
                  for v, m in zip(self.variants, self.models, strict=True)]
        return ErrorTerms(
            coordinates=coords, twist=xi, theta=theta, theta_dot=theta_dot, jacobian=jac,
            accel_offset=np.einsum("nij,nj->ni", jac_dot, xi),
            mass_exact=mass, bias_exact=bias, gravity_exact=gravity,
            mass_model=np.stack([t.mass_matrix for t in models]),
            bias_model=np.stack([t.bias for t in models]),
            gravity_model=np.stack([t.gravity_torque for t in models]),
        )

    def _exact_terms(self, position, rotation, xi, with_gravity: bool, progress: bool):
        count, ends = len(position), len(self.exact)
        mass, bias = np.empty((ends, count, 6, 6)), np.empty((ends, count, 6))
        gravity = np.empty((ends, count, 6)) if with_gravity else None
        rows = tqdm(range(count), desc="exact model", unit="state", disable=not progress, leave=False)
        for n in rows:
            state = self.exact[0].assemble(position[n], rotation[n], xi[n])
            rest = dataclasses.replace(state, v=np.zeros_like(state.v), theta_dot=np.zeros(6),
                                       twist=np.zeros(6), closure_velocity_mps=0.0)
            for e, model in enumerate(self.exact):
                if e and not self._shared_state:
                    state = model.assemble(position[n], rotation[n], xi[n])
                    rest = model.assemble(position[n], rotation[n])
                mass[e, n], bias[e, n] = model.motor_terms(state)
                if gravity is not None:
                    gravity[e, n] = model.motor_terms(rest)[1]
        self.exact_states += count
        return mass, bias, gravity


def rate_supremum(rate_gain: np.ndarray, offset: np.ndarray, twist_dot_max: ArrayLike) -> np.ndarray:
    """sup over |ξ̇_j| ≤ ξ̇max_j of |Δf_i| = |(a ξ̇ + c)_i|: |c_i| + Σ_j |a_ij| ξ̇max_j (Eqs. 36-37).

    ``rate_gain`` (..., 6, 6), ``offset`` (..., 6); returns (..., 6) [N·m].
    """
    return np.abs(offset) + np.abs(rate_gain) @ np.asarray(twist_dot_max, dtype=float)


def worst_rate(rate_gain: np.ndarray, offset: np.ndarray, twist_dot_max: ArrayLike) -> np.ndarray:
    """The ξ̇ vertex attaining :func:`rate_supremum` for each output i: (..., 6 outputs, 6 components)."""
    sign_c = np.where(offset >= 0, 1.0, -1.0)[..., :, None]
    sign_a = np.where(rate_gain >= 0, 1.0, -1.0)
    return sign_c * sign_a * np.asarray(twist_dot_max, dtype=float)


def polarisation_points(dimension: int = DOF) -> np.ndarray:
    """Points u at which a quadratic c0 + L u + uᵀ Q u is sampled by :func:`fit_quadratic`.

    Rows: 0, then +e_j, then −e_j, then e_j + e_k (j < k): 1 + 2n + n(n−1)/2 rows (28 for n = 6).
    """
    eye = np.eye(dimension)
    pairs = [eye[j] + eye[k] for j, k in itertools.combinations(range(dimension), 2)]
    return np.vstack([np.zeros(dimension), eye, -eye, *pairs]) if pairs else np.vstack([np.zeros(dimension), eye,
                                                                                        -eye])


def fit_quadratic(values: np.ndarray, dimension: int = DOF) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients of the quadratic through ``values`` (..., P) at :func:`polarisation_points`.

    Returns c0 (...), L (..., n) and symmetric Q (..., n, n) with f(u) = c0 + L·u + uᵀ Q u;
    exact (up to round-off) when f is a polynomial of degree ≤ 2.
    """
    n = dimension
    c0 = values[..., 0]
    plus, minus = values[..., 1:1 + n], values[..., 1 + n:1 + 2 * n]
    lin = 0.5 * (plus - minus)
    diag = 0.5 * (plus + minus) - c0[..., None]
    quad = np.zeros((*values.shape[:-1], n, n))
    idx = np.arange(n)
    quad[..., idx, idx] = diag
    for p, (j, k) in enumerate(itertools.combinations(range(n), 2)):
        both = values[..., 1 + 2 * n + p]
        off = 0.5 * (both - c0 - lin[..., j] - lin[..., k] - diag[..., j] - diag[..., k])
        quad[..., j, k] = quad[..., k, j] = off
    return c0, lin, quad


def _face_systems(dimension: int) -> tuple[np.ndarray, np.ndarray]:
    """Every face of [−1, 1]ⁿ: (3ⁿ, n) masks of free coordinates and values of the fixed ones."""
    choices = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=dimension)))
    return choices == 0.0, choices


def box_quadratic_extrema(
    c0: np.ndarray, lin: np.ndarray, quad: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Global max and min of f(u) = c0 + L·u + uᵀ Q u over the box [−1, 1]ⁿ.

    The extremes of a quadratic over a box are stationary points of f restricted to
    the relative interior of some face; each of the 3ⁿ faces gives a linear system
    (2 Q_FF u_F = −L_F − 2 Q_FB u_B on the free coordinates F, u_B = ±1 fixed).  A
    singular system is skipped: f is then constant along a direction of that face,
    and its extreme there is also attained on a face of lower dimension.

    Parameters
    ----------
    c0 : (...), lin : (..., n), quad : (..., n, n) symmetric

    Returns
    -------
    f_max, u_max, f_min, u_min : (...), (..., n), (...), (..., n)
    """
    n = lin.shape[-1]
    free, fixed = _face_systems(n)
    eye = np.eye(n)
    lhs = np.where(free[:, :, None], 2.0 * quad[..., None, :, :], eye)       # (..., F, n, n)
    rhs = np.where(free, -lin[..., None, :], fixed)                           # (..., F, n)
    # Hadamard ratio |det A| / Π_i |row_i| ∈ [0, 1]: a cheap conditioning test (1 for orthogonal rows).
    rows = np.prod(np.linalg.norm(lhs, axis=-1), axis=-1)
    ok = np.abs(np.linalg.det(lhs)) > 1e-12 * rows
    u = np.linalg.solve(np.where(ok[..., None, None], lhs, eye), np.where(ok[..., None], rhs, fixed)[..., None])[..., 0]
    ok &= np.all(np.abs(u) <= 1.0 + 1e-9, axis=-1)
    u = np.clip(u, -1.0, 1.0)
    f = c0[..., None] + np.einsum("...j,...fj->...f", lin, u) + np.einsum("...fj,...jk,...fk->...f", u, quad, u)
    upper = np.where(ok, f, -np.inf)
    lower = np.where(ok, f, np.inf)
    i_max, i_min = np.argmax(upper, axis=-1), np.argmin(lower, axis=-1)
    take = np.take_along_axis
    return (take(upper, i_max[..., None], -1)[..., 0], take(u, i_max[..., None, None], -2)[..., 0, :],
            take(lower, i_min[..., None], -1)[..., 0], take(u, i_min[..., None, None], -2)[..., 0, :])


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class PoseSupremum:
    """Exact sup of |Δf_i| over (ξ, ξ̇, payload) at one pose, for V variants (arrays with leading V).

    Attributes
    ----------
    coordinates : (6,)  pose [dx, dy, dz, roll, pitch, yaw] [m, rad]
    value_nm : (V, 6)   sup |Δf_i| at this pose
    delta_f_nm : (V, 6) the signed Δf_i at the maximiser
    twist, twist_dot : (V, 6, 6)  maximising ξ and ξ̇ for each joint i (row i)
    payload_kg : (V, 6) maximising payload mass
    """

    coordinates: np.ndarray
    value_nm: np.ndarray
    delta_f_nm: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    payload_kg: np.ndarray


def pose_supremum(evaluator: ErrorEvaluator, coordinates: ArrayLike, region: ErrorRegion) -> PoseSupremum:
    """sup |Δf_i| over the twist box, the twist-rate box and the payload range at one pose.

    Δf = a ξ̇ + c(ξ) with a = (M̂ − M) J independent of ξ and c quadratic in ξ; c is
    identified at the 28 :func:`polarisation_points` scaled by ``twist_max``, and its
    extremes are found by :func:`box_quadratic_extrema`; ξ̇ is closed form and the
    payload an endpoint (module docstring).
    """
    x = np.asarray(coordinates, dtype=float)
    units = polarisation_points()
    scale = np.asarray(region.twist_max)
    terms = evaluator.terms(np.repeat(x[None], len(units), axis=0), units * scale)
    gain = terms.rate_gain[:, :, 0]                                     # (V, E, 6, 6)
    c0, lin, quad = fit_quadratic(np.moveaxis(terms.offset, 2, -1))      # (V, E, 6), (.., 6), (.., 6, 6)
    f_max, u_max, f_min, u_min = box_quadratic_extrema(c0, lin, quad)
    use_max = np.abs(f_max) >= np.abs(f_min)
    c_star = np.where(use_max, f_max, f_min)                             # (V, E, 6)
    u_star = np.where(use_max[..., None], u_max, u_min)                  # (V, E, 6, 6)
    rates = np.abs(gain) @ np.asarray(region.twist_dot_max)              # (V, E, 6)
    values = np.abs(c_star) + rates
    end = np.argmax(values, axis=1)                                      # (V, 6)
    pick = np.take_along_axis
    value = pick(values, end[:, None], 1)[:, 0]
    c_best = pick(c_star, end[:, None], 1)[:, 0]
    u_best = pick(u_star, end[:, None, :, None], 1)[:, 0]
    gain_best = pick(gain, end[:, None, :, None], 1)[:, 0]               # (V, 6, 6)
    twist_dot = worst_rate(gain_best, c_best, region.twist_dot_max)
    sign = np.where(c_best >= 0, 1.0, -1.0)
    return PoseSupremum(
        coordinates=x, value_nm=value, delta_f_nm=sign * value, twist=u_best * scale,
        twist_dot=twist_dot, payload_kg=np.asarray(evaluator.payloads_kg)[end],
    )
