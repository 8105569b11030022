"""Bounds on the decoupled model's torque error over a declared region (Eqs. 26, 34-37).

The sliding-mode controller of §4.2 computes τ̂ = M̂ q̈ + N̂ (Eq. 34) from the
decoupled model and needs a bound F_i ≥ |Δf_i| (Eq. 37) on the estimation error

    Δf = τ̂ − τ = (M̂ − M) q̈ + (N̂ − h)                                   (Eq. 36, SPEC's (M̂ − M))

where τ = M q̈ + h is the exact model (:class:`~rss6_pin.exact.ExactModel`).  This
module computes F_i = sup |Δf_i| over an :class:`ErrorRegion`: platform poses in a
:class:`~rss6_pin.workspace.PoseBox` (reachable ones only), world twists
|ξ_j| ≤ twist_max_j, twist rates |ξ̇_j| ≤ twist_dot_max_j and a payload the
controller does not know, m ∈ [m_lo, m_hi].

The search exploits three exact structures, so that only the pose is searched numerically:

1. **ξ̇ in closed form.**  With θ̈ = J ξ̇ + J̇ ξ (Eq. 18), Δf = a ξ̇ + c, a = (M̂ − M) J,
   c = (M̂ − M) J̇ ξ + N̂ − h, so sup over the ξ̇ box is |c_i| + Σ_j |a_ij| ξ̇max_j.
2. **Payload at an endpoint.**  The exact M and h are affine in the point mass, so
   |Δf_i| (convex in m) peaks at m_lo or m_hi: ExactModel is built at both ends.
3. **ξ by a global box QP.**  At a fixed pose, a depends on the pose only and c is a
   quadratic polynomial in ξ (Coriolis terms are quadratic in the rates, J̇ is linear
   in ξ), identified exactly from 28 evaluations (polarisation); its extremes over
   the ξ box are found by enumerating the 3⁶ faces (:func:`box_quadratic_extrema`).

So F_i(pose) is exact at every evaluated pose, and only the pose (six coordinates)
is searched: dense sampling (the box's vertices, face centres and centre plus
seeded uniform draws), then SLSQP refinement with every leg's reachability
Γ_k ≥ margin (Eq. 4) as a constraint, started from spread-out worst samples and
from the samples whose leg is nearest its type I boundary (where J̇ ξ, and with it
the worst case, grows), alternating with the exact twist supremum.  Refinements run
in ``SearchSettings.workers`` forked processes.  The reported F_i is the largest
exact F_i(pose) found: an estimate of the true supremum from below that can only
increase with more search, and that a larger region can only increase when the
smaller region's worst poses are passed as ``warm_start`` (:func:`compute_bounds`).

Output: :func:`run_model_error` writes ``bounds.json`` (one object per variant: an
object when one variant was run, a list of objects in the order run when several
were; :func:`load_bounds` reads either), ``report.md`` and its PNG figures, all
atomically and only after every result has been computed.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import logging
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize
from tqdm import tqdm

from ..decoupled import VARIANTS, DecoupledModel
from ..design import Design
from ..errors import InvalidInputError, Rss6Error
from ..exact import ExactModel
from ..files import write_bytes_atomic, write_text_atomic
from ..jacobian import jacobian_rate
from ..kinematics import gamma, inverse_kinematics
from ..workspace import PoseBox, gamma_margin, poses_from_coordinates, sample_poses

logger = logging.getLogger(__name__)

_SIX = 6
#: Schema tag written into bounds.json.
SCHEMA = "rss6-model-error-bounds/1"


# =============================================================================== region
def _bound_vector(name: str, value: ArrayLike) -> tuple[float, ...]:
    array = np.asarray(value, dtype=float)
    if array.shape != (_SIX,):
        raise InvalidInputError(name, np.asarray(value).tolist(), "must hold six values (world frame [v; ω])")
    for j, entry in enumerate(array):
        if not math.isfinite(entry):
            raise InvalidInputError(f"{name}[{j}]", float(entry), "must be finite")
        if entry < 0:
            raise InvalidInputError(f"{name}[{j}]", float(entry), "must be >= 0 (it bounds an absolute value)")
    return tuple(float(v) for v in array)


def _payload_range(value: ArrayLike) -> tuple[float, float]:
    array = np.asarray(value, dtype=float)
    name = "payload_mass_range_kg"
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise InvalidInputError(name, np.asarray(value).tolist(), "must be a finite pair [lo, hi] in kg")
    lo, hi = (float(v) for v in array)
    if lo < 0:
        raise InvalidInputError(name, [lo, hi], "lo must be >= 0 kg (a payload mass)")
    if lo > hi:
        raise InvalidInputError(name, [lo, hi], "is reversed: lo must be <= hi")
    return lo, hi


@dataclass(frozen=True)
class ErrorRegion:
    """The region over which the torque error Δf is bounded (SI, world frame).

    Parameters
    ----------
    box : PoseBox
        Position offsets from home [m] and roll/pitch/yaw ranges [rad]; only the poses
        with every Γ_i (Eq. 4) at or above ``gamma_margin_m2`` belong to the region.
    twist_max : six floats
        Bounds |ξ_j| ≤ twist_max_j on the world twist [v; ω] [m/s ×3, rad/s ×3].
    twist_dot_max : six floats
        Bounds |ξ̇_j| ≤ twist_dot_max_j on ξ̇ = [p̈; ω̇] [m/s² ×3, rad/s² ×3].
    payload_mass_range_kg : (lo, hi)
        Point mass at ``Design.payload_offset`` on the platform, unknown to the controller [kg].
    gamma_margin_m2 : float
        Reachability margin [m²]: keeps the region off the type I boundary Γ_i = 0.

    Raises
    ------
    InvalidInputError
        Naming the field, the value and the limit, for a negative or non-finite bound,
        a reversed or negative payload range, or a negative margin.
    """

    box: PoseBox
    twist_max: tuple[float, ...]
    twist_dot_max: tuple[float, ...]
    payload_mass_range_kg: tuple[float, float] = (0.0, 0.2)
    gamma_margin_m2: float = 1e-3

    def __post_init__(self) -> None:
        if not isinstance(self.box, PoseBox):
            raise InvalidInputError("box", type(self.box).__name__, "must be a rss6_pin.workspace.PoseBox")
        object.__setattr__(self, "twist_max", _bound_vector("twist_max", self.twist_max))
        object.__setattr__(self, "twist_dot_max", _bound_vector("twist_dot_max", self.twist_dot_max))
        object.__setattr__(self, "payload_mass_range_kg", _payload_range(self.payload_mass_range_kg))
        margin = float(self.gamma_margin_m2)
        if not (math.isfinite(margin) and margin >= 0):
            raise InvalidInputError("gamma_margin_m2", self.gamma_margin_m2, "must be finite and >= 0 m²")
        object.__setattr__(self, "gamma_margin_m2", margin)

    def contains(self, other: ErrorRegion) -> bool:
        """True if ``other`` lies inside this region (box, rate bounds, payload range, margin)."""
        return bool(
            self.box.contains(other.box)
            and np.all(np.asarray(other.twist_max) <= self.twist_max)
            and np.all(np.asarray(other.twist_dot_max) <= self.twist_dot_max)
            and self.payload_mass_range_kg[0] <= other.payload_mass_range_kg[0]
            and other.payload_mass_range_kg[1] <= self.payload_mass_range_kg[1]
            and self.gamma_margin_m2 <= other.gamma_margin_m2
        )

    def to_dict(self) -> dict:
        return {
            **self.box.to_dict(),
            "twist_max": list(self.twist_max),
            "twist_dot_max": list(self.twist_dot_max),
            "payload_mass_range_kg": list(self.payload_mass_range_kg),
            "gamma_margin_m2": self.gamma_margin_m2,
            "frame": "world; twist = [v; omega] of the platform origin, twist_dot its time derivative",
            "units": {"position_box_m": "m", "rpy_box_rad": "rad", "twist_max": "m/s x3, rad/s x3",
                      "twist_dot_max": "m/s^2 x3, rad/s^2 x3", "payload_mass_range_kg": "kg"},
        }

    @classmethod
    def from_dict(cls, table: dict) -> ErrorRegion:
        box = PoseBox(table["position_box_m"], table["rpy_box_rad"])
        return cls(box, table["twist_max"], table["twist_dot_max"], table["payload_mass_range_kg"],
                   table.get("gamma_margin_m2", 1e-3))


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ExperimentEnvelope:
    """Per-component maxima of |·| over the paper's four experiment trajectories (§5).

    Case I (no load, ω = π/10 rad/s) and case II (0.2 kg, ω = π/15): translation
    x_d = y_d = 0.03 sin(ωt) m with R = I, and orientation roll = pitch = 5° sin(ωt)
    (R = Ry(pitch) Rx(roll), SPEC) at the home position.
    """

    offset_m: np.ndarray       # |dx|, |dy|, |dz|
    rpy_rad: np.ndarray        # |roll|, |pitch|, |yaw|
    twist: np.ndarray          # |v|, |ω| (world)
    twist_dot: np.ndarray      # |p̈|, |ω̇|

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("offset_m", "rpy_rad", "twist", "twist_dot")}


def experiment_envelope(samples: int = 4001) -> ExperimentEnvelope:
    """The envelope of the four trajectories of §5, sampled over one period each.

    The world angular velocity of R = Ry(p) Rx(r) is ω = (ṙ cos p, ṗ, −ṙ sin p), and
    ω̇ its derivative; the translation has ξ = (ẋ, ẏ, 0, 0, 0, 0).
    """
    amplitude_m, amplitude_rad = 0.03, math.radians(5.0)
    offset, angles = np.zeros(3), np.zeros(3)
    twist, twist_dot = np.zeros(6), np.zeros(6)
    for rate in (math.pi / 10.0, math.pi / 15.0):
        t = np.linspace(0.0, 2.0 * math.pi / rate, samples)
        s, c = np.sin(rate * t), np.cos(rate * t)
        # translation
        offset = np.maximum(offset, amplitude_m * np.abs(np.array([s, s, 0 * s])).max(axis=1))
        twist[:2] = np.maximum(twist[:2], amplitude_m * rate * np.abs(c).max())
        twist_dot[:2] = np.maximum(twist_dot[:2], amplitude_m * rate**2 * np.abs(s).max())
        # orientation: roll = pitch = a sin(rate t)
        ang, ang_d, ang_dd = amplitude_rad * s, amplitude_rad * rate * c, -amplitude_rad * rate**2 * s
        angles = np.maximum(angles, np.abs(np.array([ang, ang, 0 * ang])).max(axis=1))
        omega = np.array([ang_d * np.cos(ang), ang_d, -ang_d * np.sin(ang)])
        omega_dot = np.array([ang_dd * np.cos(ang) - ang_d**2 * np.sin(ang), ang_dd,
                              -ang_dd * np.sin(ang) - ang_d**2 * np.cos(ang)])
        twist[3:] = np.maximum(twist[3:], np.abs(omega).max(axis=1))
        twist_dot[3:] = np.maximum(twist_dot[3:], np.abs(omega_dot).max(axis=1))
    return ExperimentEnvelope(offset, angles, twist, twist_dot)


@dataclass(frozen=True)
class SafetyFactors:
    """How :func:`default_region` widens the experiment envelope.

    Pose box half-widths are max(pose_factor × envelope, allowance) per axis: the
    allowances (5 mm, 1°) cover the axes the trajectories do not move (z, yaw) with
    more than twice the largest tracking errors of Tables II-III (2.2 mm, 0.39°).
    Rate bounds are rate_factor × the largest component of their group (linear or
    angular), applied to every component of the group, so that unexcited directions
    are covered too.
    """

    pose_factor: float = 1.2
    position_allowance_m: float = 0.005
    angle_allowance_rad: float = math.radians(1.0)
    rate_factor: float = 2.0
    payload_mass_range_kg: tuple[float, float] = (0.0, 0.2)

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "rule": (
            "pose half-width = max(pose_factor * envelope, allowance) per axis; rate bound = rate_factor * "
            "max over the group (v or omega, p_ddot or omega_dot) of the envelope, for every component")}


def default_region(safety: SafetyFactors | None = None, envelope: ExperimentEnvelope | None = None) -> ErrorRegion:
    """The region of the paper's experiments (:func:`experiment_envelope`) widened by ``safety``."""
    safety = safety or SafetyFactors()
    env = envelope or experiment_envelope()
    half_p = np.maximum(safety.pose_factor * env.offset_m, safety.position_allowance_m)
    half_r = np.maximum(safety.pose_factor * env.rpy_rad, safety.angle_allowance_rad)
    box = PoseBox(np.stack([-half_p, half_p], 1), np.stack([-half_r, half_r], 1))

    def grouped(values: np.ndarray) -> np.ndarray:
        return safety.rate_factor * np.repeat([values[:3].max(), values[3:].max()], 3)

    return ErrorRegion(box, grouped(env.twist), grouped(env.twist_dot), safety.payload_mass_range_kg)


def check_region(design: Design, region: ErrorRegion, probes: int = 4096) -> None:
    """Refuse a region without a reachable pose, cheaply (Γ_i only), before any model is built.

    Probes the box's centre, vertices and ``probes`` seeded uniform points.

    Raises
    ------
    InvalidInputError
        ``region.box`` with the largest min_i Γ_i found and the margin it had to exceed.
    """
    bounds = region.box.bounds
    corners = np.array(list(itertools.product(*bounds)))
    rng = np.random.default_rng(0)
    coords = np.vstack([bounds.mean(axis=1), corners, rng.uniform(bounds[:, 0], bounds[:, 1], (probes, _SIX))])
    best = float(np.max(gamma_margin(design, coords)))
    if not best > region.gamma_margin_m2:
        raise InvalidInputError(
            "region.box", region.box.to_dict(),
            f"holds no reachable pose: the largest min_i Γ_i over {len(coords)} probe poses is {best:.3g} m², "
            f"the limit is > {region.gamma_margin_m2:g} m² (gamma_margin_m2)",
        )


# ============================================================================ settings
@dataclass(frozen=True)
class SearchSettings:
    """Effort of the supremum search.

    Attributes
    ----------
    samples : int
        Uniform random poses (each with a random twist) besides the box's vertices,
        face centres and centre.
    refine_starts : int
        Worst samples per (variant, joint) refined by local maximisation.
    refine_rounds : int
        Alternations of (pose refinement at fixed ξ) and (exact sup over ξ).
    refine_iterations : int
        SLSQP iterations per refinement run.
    map_points : int
        Grid points per axis of each error map of the report.
    workers : int
        Processes for the refinements (each builds its own models); 1 runs them in this process.
    """

    samples: int = 4000
    refine_starts: int = 6
    refine_rounds: int = 2
    refine_iterations: int = 40
    map_points: int = 21
    workers: int = 1

    def __post_init__(self) -> None:
        for name in ("samples", "refine_starts", "refine_rounds", "refine_iterations", "map_points", "workers"):
            value = getattr(self, name)
            low = 0 if name in ("samples", "refine_rounds") else 1
            if int(value) != value or value < low:
                raise InvalidInputError(name, value, f"must be an integer >= {low}")


#: The full search: about 3 minutes in one process on this project's reference machine, half that on two.
FULL = SearchSettings(workers=min(2, os.cpu_count() or 1))
#: A coarse search for smoke runs (--quick): about 10 s.
QUICK = SearchSettings(samples=300, refine_starts=1, refine_rounds=1, refine_iterations=15, map_points=9)


# ========================================================================== evaluation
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
    variants : sequence of {"paper", "consistent"}
    """

    def __init__(self, design: Design, payload_range_kg: tuple[float, float], variants: Sequence[str]) -> None:
        self.design = dataclasses.replace(design, payload_mass=0.0)
        self.payloads_kg = tuple(sorted({float(m) for m in payload_range_kg}))
        self.exact = tuple(ExactModel(dataclasses.replace(design, payload_mass=m)) for m in self.payloads_kg)
        self.variants = tuple(variants)
        self.models = tuple(DecoupledModel(self.design, v) for v in self.variants)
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
        theta = inverse_kinematics(self.design, position, rotation)
        jac, jac_dot = jacobian_rate(self.design, position, rotation, xi)
        theta_dot = np.einsum("nij,nj->ni", jac, xi)
        models = [m.evaluate(theta, theta_dot, pose=(position, rotation)) for m in self.models]
        mass, bias, gravity = self._exact_terms(position, rotation, xi, with_gravity, progress)
        return ErrorTerms(
            coordinates=coords, twist=xi, theta=theta, theta_dot=theta_dot, jacobian=jac,
            accel_offset=np.einsum("nij,nj->ni", jac_dot, xi),
            mass_exact=mass, bias_exact=bias, gravity_exact=gravity,
            mass_model=np.stack([t.mass_matrix for t in models]),
            bias_model=np.stack([t.bias for t in models]),
            gravity_model=np.stack([t.gravity for t in models]),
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


# ---------------------------------------------------------------- quadratic in the twist
def polarisation_points(dimension: int = _SIX) -> np.ndarray:
    """Points u at which a quadratic c0 + L u + uᵀ Q u is sampled by :func:`fit_quadratic`.

    Rows: 0, then +e_j, then −e_j, then e_j + e_k (j < k): 1 + 2n + n(n−1)/2 rows (28 for n = 6).
    """
    eye = np.eye(dimension)
    pairs = [eye[j] + eye[k] for j, k in itertools.combinations(range(dimension), 2)]
    return np.vstack([np.zeros(dimension), eye, -eye, *pairs]) if pairs else np.vstack([np.zeros(dimension), eye,
                                                                                        -eye])


def fit_quadratic(values: np.ndarray, dimension: int = _SIX) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
    value_Nm : (V, 6)   sup |Δf_i| at this pose
    delta_f_Nm : (V, 6) the signed Δf_i at the maximiser
    twist, twist_dot : (V, 6, 6)  maximising ξ and ξ̇ for each joint i (row i)
    payload_kg : (V, 6) maximising payload mass
    """

    coordinates: np.ndarray
    value_Nm: np.ndarray
    delta_f_Nm: np.ndarray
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
        coordinates=x, value_Nm=value, delta_f_Nm=sign * value, twist=u_best * scale,
        twist_dot=twist_dot, payload_kg=np.asarray(evaluator.payloads_kg)[end],
    )


# ============================================================================== bounds
@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class WorstCase:
    """Where sup |Δf_i| is attained for one joint, with a direct recomputation of Δf_i there.

    ``coordinates`` are [dx, dy, dz, roll, pitch, yaw] from home [m, rad]; ``twist`` and
    ``twist_dot`` are world-frame ξ = [v; ω] and ξ̇; θ̈ = J ξ̇ + J̇ ξ.  ``contributions_Nm``
    splits Δf_i into ``inertia_twist_dot`` (M̂ − M) J ξ̇, ``inertia_twist`` (M̂ − M) J̇ ξ,
    ``gravity`` Ĝ − g and ``velocity`` (the rest of N̂ − h: Coriolis, centrifugal).
    ``check_delta_f_Nm`` is Δf_i recomputed from ExactModel.motor_terms and
    DecoupledModel.torque at this state (it must equal ``delta_f_Nm``); ``leg_gamma_m2``
    the Γ_i of every leg there (Eq. 4; small Γ_i: leg i near its type I boundary).
    """

    joint: int
    delta_f_Nm: float
    coordinates: np.ndarray
    position_m: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    payload_mass_kg: float
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    theta_ddot_rad_s2: np.ndarray
    contributions_Nm: dict
    check_delta_f_Nm: float
    leg_gamma_m2: np.ndarray

    def to_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        out["offset_from_home_m"] = out["coordinates"][:3]
        out["rpy_rad"] = out["coordinates"][3:]
        return out

    @classmethod
    def from_dict(cls, table: dict) -> WorstCase:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v)
                  for k, v in table.items() if k in names}
        return cls(**values)


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class Bounds:
    """F_i = sup |Δf_i| over a region for one decoupled variant (Eq. 37), with its worst cases.

    Attributes
    ----------
    variant : "paper" or "consistent"
    region : ErrorRegion
    F_per_joint_Nm : (6,) the bounds [N·m]
    worst_cases : six :class:`WorstCase`, one per joint
    sample_max_per_joint_Nm : (6,) the largest sampled |Δf_i| before the exact twist
        supremum and the refinement (how much the refinement added)
    seed : int
    details : dict  search effort, runtime, region origin, definitions
    """

    variant: str
    region: ErrorRegion
    F_per_joint_Nm: np.ndarray
    worst_cases: tuple[WorstCase, ...]
    sample_max_per_joint_Nm: np.ndarray
    seed: int
    details: dict = field(default_factory=dict)

    @property
    def worst_joint(self) -> int:
        """One-based joint with the largest F_i."""
        return int(np.argmax(self.F_per_joint_Nm)) + 1

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "variant": self.variant,
            "region": self.region.to_dict(),
            "F_per_joint_Nm": self.F_per_joint_Nm.tolist(),
            "F_max_Nm": float(np.max(self.F_per_joint_Nm)),
            "worst_case": {
                "joint": self.worst_joint,
                **self.worst_cases[self.worst_joint - 1].to_dict(),
                "per_joint": [w.to_dict() for w in self.worst_cases],
            },
            "sample_max_per_joint_Nm": self.sample_max_per_joint_Nm.tolist(),
            "seed": self.seed,
            "definition": ("F_i = sup |delta_f_i| over the region, delta_f = tau_hat - tau_exact = "
                           "(M_hat - M) theta_ddot + (N_hat - h) (Eq. 36 with (M_hat - M)); theta_ddot = "
                           "J twist_dot + J_dot twist; the decoupled model knows no payload"),
            **self.details,
        }

    @classmethod
    def from_dict(cls, table: dict) -> Bounds:
        worst = table["worst_case"]
        cases = tuple(WorstCase.from_dict(w) for w in worst.get("per_joint", [worst]))
        known = {"schema", "variant", "region", "F_per_joint_Nm", "F_max_Nm", "worst_case",
                 "sample_max_per_joint_Nm", "seed", "definition"}
        return cls(
            variant=table["variant"], region=ErrorRegion.from_dict(table["region"]),
            F_per_joint_Nm=np.asarray(table["F_per_joint_Nm"], dtype=float), worst_cases=cases,
            sample_max_per_joint_Nm=np.asarray(table.get("sample_max_per_joint_Nm", table["F_per_joint_Nm"]),
                                               dtype=float),
            seed=int(table.get("seed", 0)), details={k: v for k, v in table.items() if k not in known},
        )


def load_bounds(path: str | os.PathLike, variant: str = "paper") -> Bounds:
    """Read the bounds of ``variant`` from a ``bounds.json`` written by :func:`run_model_error`.

    The file holds one object (one variant run) or a list of objects (several).

    Raises
    ------
    InvalidInputError
        If the file is not valid JSON, holds no bounds for ``variant``, or they lack a key.
    """
    try:
        content = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InvalidInputError("path", str(path), f"is not valid JSON: {exc}") from exc
    entries = content if isinstance(content, list) else [content]
    for entry in entries:
        if isinstance(entry, dict) and entry.get("variant") == variant:
            try:
                return Bounds.from_dict(entry)
            except (KeyError, TypeError, ValueError) as exc:
                raise InvalidInputError("path", str(path), f"is not a bounds file of this schema ({exc!r})") from exc
    found = [e.get("variant") for e in entries if isinstance(e, dict)]
    raise InvalidInputError("variant", variant, f"has no bounds in {path} (it holds {found})")


# ============================================================================== search
@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class SampleSummary:
    """What the dense stage saw, for the report: per-sample error measures (V variants, E payload ends).

    ``leg_gamma_m2`` (N, 6) holds Γ_i (Eq. 4) of each sample pose;
    ``delta_f_Nm`` (V, N, 6) is Δf at a random (ξ, ξ̇, payload) per sample pose;
    ``mass_relative_error`` (V, E, N) is ‖M̂ − M‖_F/‖M‖_F; ``mass_generalised_eig`` (V, E, N, 2)
    the extreme eigenvalues of M⁻¹M̂; ``mass_entry_error_max`` (V, E, 6, 6) the largest |M̂ − M|_ij;
    ``bias_error_max``, ``gravity_error_max`` (V, E, 6) the largest |N̂ − h|, |Ĝ − g|.
    """

    coordinates: np.ndarray
    leg_gamma_m2: np.ndarray
    delta_f_Nm: np.ndarray
    sample_sup_Nm: np.ndarray
    mass_relative_error: np.ndarray
    mass_generalised_eig: np.ndarray
    mass_entry_error_max: np.ndarray
    bias_error_max: np.ndarray
    gravity_error_max: np.ndarray


def structural_points(box: PoseBox) -> np.ndarray:
    """Centre, face centres and vertices of the pose box (its free axes), shape (K, 6)."""
    bounds = box.bounds
    centre = bounds.mean(axis=1)
    free = np.flatnonzero(bounds[:, 1] > bounds[:, 0])
    points = [centre]
    for j in free:
        for end in (0, 1):
            p = centre.copy()
            p[j] = bounds[j, end]
            points.append(p)
    for corner in itertools.product((0, 1), repeat=len(free)):
        p = centre.copy()
        p[free] = bounds[free, corner]
        points.append(p)
    return np.unique(np.array(points), axis=0)


def _generalised_extreme_eigenvalues(mass_model: np.ndarray, mass_exact: np.ndarray) -> np.ndarray:
    """min and max eigenvalue of M⁻¹ M̂ (both SPD), shapes broadcast (..., 6, 6) -> (..., 2)."""
    chol = np.linalg.cholesky(mass_exact)
    inv = np.linalg.inv(chol)
    eig = np.linalg.eigvalsh(inv @ mass_model @ np.swapaxes(inv, -1, -2))
    return np.stack([eig[..., 0], eig[..., -1]], axis=-1)


def _dense_stage(evaluator, region, coordinates, rng, progress) -> tuple[SampleSummary, ErrorTerms]:
    """Evaluate every sample pose at a random twist; summarise the errors."""
    count = len(coordinates)
    twists = rng.uniform(-1.0, 1.0, (count, _SIX)) * np.asarray(region.twist_max)
    terms = evaluator.terms(coordinates, twists, with_gravity=True, progress=progress)
    gain, offset = terms.rate_gain, terms.offset                          # (V, E, N, 6, 6), (V, E, N, 6)
    sample_sup = rate_supremum(gain, offset, region.twist_dot_max).max(axis=1)  # (V, N, 6)
    # Δf at random ξ̇ and payload, by the payload-affinity of M and h (module docstring).
    rates = rng.uniform(-1.0, 1.0, (count, _SIX)) * np.asarray(region.twist_dot_max)
    delta = np.einsum("veNij,Nj->veNi", gain, rates) + offset
    lo, hi = region.payload_mass_range_kg
    share = (rng.uniform(lo, hi, count) - lo) / (hi - lo) if hi > lo else np.zeros(count)
    delta_f = delta[:, 0] + share[None, :, None] * (delta[:, -1] - delta[:, 0])
    error = terms.mass_error
    summary = SampleSummary(
        coordinates=coordinates, leg_gamma_m2=gamma(evaluator.design, *poses_from_coordinates(evaluator.design,
                                                                                                coordinates)),
        delta_f_Nm=delta_f, sample_sup_Nm=sample_sup,
        mass_relative_error=np.linalg.norm(error, axis=(-2, -1)) / np.linalg.norm(terms.mass_exact, axis=(-2, -1)),
        mass_generalised_eig=_generalised_extreme_eigenvalues(terms.mass_model[:, None], terms.mass_exact[None]),
        mass_entry_error_max=np.abs(error).max(axis=2),
        bias_error_max=np.abs(terms.bias_model[:, None] - terms.bias_exact[None]).max(axis=2),
        gravity_error_max=np.abs(terms.gravity_model[:, None] - terms.gravity_exact[None]).max(axis=2),
    )
    return summary, terms


class _BoxMap:
    """Normalised coordinates s ∈ [0, 1]^k of the box's free axes <-> pose coordinates."""

    def __init__(self, box: PoseBox) -> None:
        self.bounds = box.bounds
        self.free = np.flatnonzero(self.bounds[:, 1] > self.bounds[:, 0])
        self.width = self.bounds[self.free, 1] - self.bounds[self.free, 0]

    def to_pose(self, s: np.ndarray, base: np.ndarray) -> np.ndarray:
        x = base.copy()
        x[self.free] = self.bounds[self.free, 0] + np.clip(s, 0.0, 1.0) * self.width
        return x

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        return (x[self.free] - self.bounds[self.free, 0]) / self.width


def _refine_pose(
    evaluator: ErrorEvaluator, region: ErrorRegion, variant: int, joint: int, start: PoseSupremum,
    max_iterations: int, step: float = 1e-6,
) -> np.ndarray:
    """Local maximisation of sup_{ξ̇, m} |Δf_joint| over the pose, at the fixed twist ``start.twist[variant, joint]``.

    SLSQP in the box's normalised coordinates, with the reachability of every leg,
    Γ_k(x) ≥ margin (Eq. 4), as smooth inequality constraints, so that the search can
    slide along the margin surface where the worst cases lie.  The objective's
    gradient is a one-sided finite difference whose 1 + k poses are evaluated in one
    batch.  Returns the best reachable pose met (the start if none was better).
    """
    box_map = _BoxMap(region.box)
    if box_map.free.size == 0:
        return start.coordinates
    twist = start.twist[variant, joint]
    best = {"value": float(start.value_Nm[variant, joint]), "pose": start.coordinates}

    def poses(points: np.ndarray) -> np.ndarray:
        return np.array([box_map.to_pose(s, start.coordinates) for s in points])

    def values(points: np.ndarray) -> np.ndarray:
        coords = poses(points)
        out = np.full(len(points), np.nan)
        reach = gamma_margin(evaluator.design, coords) > 0.0  # IK and J exist; the margin is a constraint
        if np.any(reach):
            try:
                terms = evaluator.terms(coords[reach], np.broadcast_to(twist, (int(reach.sum()), _SIX)))
            except Rss6Error:  # a singular pose in the batch
                return out
            sup = rate_supremum(terms.rate_gain[variant], terms.offset[variant], region.twist_dot_max)
            out[reach] = sup[..., joint].max(axis=0)
        return out

    def objective(s: np.ndarray) -> tuple[float, np.ndarray]:
        eye = step * np.eye(len(s))
        backward = (s + step) > 1.0
        points = np.vstack([s, np.where(backward[:, None], s - eye, s + eye)])
        f = values(points)
        if np.isnan(f[0]):
            return 0.0, np.zeros(len(s))
        x = poses(s[None])[0]
        if f[0] > best["value"] and gamma_margin(evaluator.design, x[None])[0] >= region.gamma_margin_m2:
            best.update(value=float(f[0]), pose=x)
        grad = np.where(np.isnan(f[1:]), 0.0, np.where(backward, -1.0, 1.0) * (f[1:] - f[0]) / step)
        return -float(f[0]), -grad

    def legs(s: np.ndarray) -> np.ndarray:  # Γ_k − margin ≥ 0, scaled to O(1)
        p, r = poses_from_coordinates(evaluator.design, poses(s[None]))
        return (gamma(evaluator.design, p, r)[0] - region.gamma_margin_m2) / region.gamma_margin_m2

    def legs_jacobian(s: np.ndarray) -> np.ndarray:
        points = np.vstack([s, s + step * np.eye(len(s))])
        p, r = poses_from_coordinates(evaluator.design, poses(points))
        g = gamma(evaluator.design, p, r) / region.gamma_margin_m2
        return ((g[1:] - g[0]) / step).T

    minimize(
        objective, box_map.to_unit(start.coordinates), jac=True, method="SLSQP",
        bounds=[(0.0, 1.0)] * box_map.free.size,
        constraints=[{"type": "ineq", "fun": legs, "jac": legs_jacobian}],
        options={"maxiter": max_iterations, "ftol": 1e-6},  # [N·m]: F is reported to 1e-4
    )
    return best["pose"]


def _reachable_rows(design: Design, region: ErrorRegion, coordinates: np.ndarray) -> np.ndarray:
    if len(coordinates) == 0:
        return coordinates.reshape(0, _SIX)
    inside = np.all((coordinates >= region.box.bounds[:, 0]) & (coordinates <= region.box.bounds[:, 1]), axis=1)
    keep = inside & (gamma_margin(design, coordinates) >= region.gamma_margin_m2)  # the region is closed
    return coordinates[keep]


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class SearchResult:
    """Bounds per variant and what the search saw (for the report)."""

    bounds: tuple[Bounds, ...]
    samples: SampleSummary
    evaluated: tuple[PoseSupremum, ...]
    exact_states: int
    runtime_s: float


def compute_bounds(
    design: Design,
    region: ErrorRegion,
    variants: Sequence[str] = VARIANTS,
    settings: SearchSettings = FULL,
    seed: int = 0,
    progress: bool = False,
    warm_start: Sequence[Bounds] = (),
) -> SearchResult:
    """F_i = sup |Δf_i| over ``region`` for each decoupled variant (Eqs. 36-37); see the module docstring.

    Parameters
    ----------
    design : Design
        The manipulator (its payload_mass is replaced by ``region.payload_mass_range_kg``).
    region : ErrorRegion
    variants : sequence of {"paper", "consistent"}
    settings : SearchSettings
        :data:`FULL` or :data:`QUICK` or your own.
    seed : int
        Seed of ``np.random.default_rng`` for the samples (recorded in the bounds).
    progress : bool
        Show tqdm progress bars (on stderr).
    warm_start : sequence of Bounds
        Earlier results whose worst-case poses (those inside ``region``) join the
        candidates: if ``region`` contains their region, F can then only be larger.

    Raises
    ------
    InvalidInputError
        For an unknown variant or a region without a reachable pose, before any model is built.
    """
    started = time.perf_counter()
    variants = _checked_variants(variants)
    _check_seed(seed)
    check_region(design, region)
    rng = np.random.default_rng(seed)
    evaluator = ErrorEvaluator(design, region.payload_mass_range_kg, variants)
    coords = _reachable_rows(design, region, structural_points(region.box))
    if settings.samples:
        drawn = sample_poses(evaluator.design, region.box, settings.samples, rng, region.gamma_margin_m2)
        coords = np.vstack([coords, drawn])
    logger.info("dense stage: %d poses", len(coords))
    samples, _ = _dense_stage(evaluator, region, coords, rng, progress)
    previous = np.array([w.coordinates for b in warm_start for w in b.worst_cases]).reshape(-1, _SIX)
    evaluated = _supremum_stage(evaluator, region, samples, _reachable_rows(design, region, previous), settings,
                                progress)
    runtime = time.perf_counter() - started
    bounds = tuple(
        _bounds_for_variant(evaluator, region, v, samples, evaluated, seed, settings, runtime)
        for v in range(len(variants))
    )
    return SearchResult(bounds, samples, tuple(evaluated), evaluator.exact_states, runtime)


def _check_seed(seed: int) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInputError("seed", seed, "must be an integer >= 0 (a seed of np.random.default_rng)")


def _checked_variants(variants: Sequence[str]) -> tuple[str, ...]:
    chosen = tuple(variants)
    if not chosen:
        raise InvalidInputError("variants", list(chosen), f"must name at least one of {VARIANTS}")
    for v in chosen:
        if v not in VARIANTS:
            raise InvalidInputError("variant", v, f"must be one of {VARIANTS}")
    return chosen


def _supremum_stage(evaluator, region, samples, extra, settings, progress) -> list[PoseSupremum]:
    """Exact per-pose suprema at the worst samples, then alternating pose refinement from spread-out starts."""
    n_var = len(evaluator.variants)
    starts = settings.refine_starts
    box_map = _BoxMap(region.box)
    units = np.array([box_map.to_unit(x) for x in samples.coordinates])
    # Per (variant, joint): the worst samples, and the samples whose leg i is nearest its type I
    # boundary (J and J̇ grow like Γ_i^(-1/2) and Γ_i^(-3/2) there, so θ̈ = J ξ̇ + J̇ ξ does).
    picked = [_spread_top(samples.sample_sup_Nm[v, :, i], units, starts) for v in range(n_var) for i in range(_SIX)]
    picked += [_spread_top(-samples.leg_gamma_m2[:, i], units, starts) for i in range(_SIX)]
    candidates = np.vstack([samples.coordinates[np.unique(np.concatenate(picked))], extra])
    evaluated = [found for x in candidates if (found := _try_pose_supremum(evaluator, x, region)) is not None]
    found_units = np.array([box_map.to_unit(e.coordinates) for e in evaluated])
    tasks = [(v, i, evaluated[k]) for v in range(n_var) for i in range(_SIX)
             for k in _spread_top(np.array([e.value_Nm[v, i] for e in evaluated]), found_units, starts)]
    for found, states in _run_refinements(evaluator, region, tasks, settings, progress):
        evaluated.extend(found)
        evaluator.exact_states += states
    return evaluated


def _spread_top(values: np.ndarray, units: np.ndarray, count: int, min_distance: float = 0.2) -> np.ndarray:
    """Indices of up to ``count`` largest ``values`` whose normalised poses are ``min_distance`` apart.

    Starts spread over the box reach different local maxima; if too few are far enough
    apart, the largest remaining values fill up.
    """
    order = np.argsort(-values)
    chosen: list[int] = []
    for k in order:
        if len(chosen) == count:
            break
        if all(np.max(np.abs(units[k] - units[j]), initial=0.0) >= min_distance for j in chosen):
            chosen.append(int(k))
    for k in order:
        if len(chosen) == count:
            break
        if int(k) not in chosen:
            chosen.append(int(k))
    return np.array(chosen, dtype=int)


def _refine_from(
    evaluator: ErrorEvaluator, region: ErrorRegion, v: int, i: int, start: PoseSupremum, settings: SearchSettings
) -> list[PoseSupremum]:
    """Alternate pose refinement at fixed ξ and the exact sup over ξ, while the value grows."""
    found, current = [], start
    for _ in range(settings.refine_rounds):
        x = _refine_pose(evaluator, region, v, i, current, settings.refine_iterations)
        if np.allclose(x, current.coordinates, rtol=0.0, atol=1e-12):
            break
        better = _try_pose_supremum(evaluator, x, region)
        if better is None:
            break
        found.append(better)
        if better.value_Nm[v, i] <= current.value_Nm[v, i]:
            break
        current = better
    return found


#: The evaluator of a worker process (see :func:`_run_refinements`).
_WORKER: dict = {}


def _init_worker(design: Design, payload_range_kg: tuple[float, float], variants: tuple[str, ...]) -> None:
    _WORKER["evaluator"] = ErrorEvaluator(design, payload_range_kg, variants)


def _refine_task(region: ErrorRegion, v: int, i: int, start: PoseSupremum, settings: SearchSettings):
    evaluator = _WORKER["evaluator"]
    before = evaluator.exact_states
    found = _refine_from(evaluator, region, v, i, start, settings)
    return found, evaluator.exact_states - before


def _run_refinements(evaluator, region, tasks, settings, progress):
    """Yield (suprema found, exact states used) per task, in ``settings.workers`` processes.

    Workers are forked (``spawn`` would re-import the caller's main module, which a
    script without a ``__main__`` guard cannot survive) and build their own models, an
    ExactModel owning its Pinocchio data.  Where ``fork`` is not available the tasks run
    in this process.
    """
    import multiprocessing

    workers = min(settings.workers, len(tasks))
    if "fork" not in multiprocessing.get_all_start_methods():
        workers = 1
    def bar() -> tqdm:
        return tqdm(total=len(tasks), desc="refining worst cases", unit="start", disable=not progress, leave=False)

    if workers <= 1:
        with bar() as shown:
            for v, i, start in tasks:
                yield _refine_from(evaluator, region, v, i, start, settings), 0  # counted by ``evaluator`` itself
                shown.update()
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = multiprocessing.get_context("fork")
    init = (evaluator.design, region.payload_mass_range_kg, evaluator.variants)
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker, initargs=init) as pool:
        # Submitting forks the workers: do it before any progress bar starts tqdm's monitor thread.
        futures = [pool.submit(_refine_task, region, v, i, start, settings) for v, i, start in tasks]
        with bar() as shown:
            for future in as_completed(futures):
                yield future.result()
                shown.update()


def _try_pose_supremum(evaluator: ErrorEvaluator, x: np.ndarray, region: ErrorRegion) -> PoseSupremum | None:
    """:func:`pose_supremum`, or None (logged) at a pose where a model is singular."""
    try:
        return pose_supremum(evaluator, x, region)
    except Rss6Error as exc:
        logger.warning("pose %s skipped: %s", np.round(x, 6).tolist(), exc)
        return None


def _bounds_for_variant(evaluator, region, v, samples, evaluated, seed, settings, runtime) -> Bounds:
    values = np.array([s.value_Nm[v] for s in evaluated])                    # (K, 6)
    best = np.argmax(values, axis=0)
    cases = tuple(_worst_case(evaluator, v, i, evaluated[best[i]]) for i in range(_SIX))
    details = {
        "method": {
            "twist_dot": "closed form |c_i| + sum_j |a_ij| twist_dot_max_j (a = (M_hat - M) J)",
            "payload": "endpoints of the range (exact M, h affine in the payload mass)",
            "twist": "exact: c quadratic in the twist (28-point polarisation), global box QP over 3^6 faces",
            "pose": "dense sampling (box centre, face centres, vertices, seeded uniform draws) + SLSQP "
                    "refinement (Gamma_k >= margin as constraints) of the worst samples and of those nearest the "
                    "type I boundary, alternating with the exact twist supremum",
            "settings": dataclasses.asdict(settings),
            "sample_poses": len(samples.coordinates),
            "exact_pose_suprema": len(evaluated),
            "exact_states": evaluator.exact_states,
        },
        "runtime_s": runtime,
        "design": {**{k: list(v) if isinstance(v, tuple) else v
                      for k, v in dataclasses.asdict(evaluator.design).items()}, "z_home_m": evaluator.design.z_home},
    }
    return Bounds(
        variant=evaluator.variants[v], region=region, F_per_joint_Nm=values[best, np.arange(_SIX)],
        worst_cases=cases, sample_max_per_joint_Nm=samples.sample_sup_Nm[v].max(axis=0), seed=seed,
        details=details,
    )


def _worst_case(evaluator: ErrorEvaluator, v: int, joint: int, found: PoseSupremum) -> WorstCase:
    """The worst case of ``joint``, recomputed directly from ExactModel and DecoupledModel.torque."""
    x, xi, rate = found.coordinates, found.twist[v, joint], found.twist_dot[v, joint]
    payload = float(found.payload_kg[v, joint])
    exact = evaluator.exact[evaluator.payloads_kg.index(payload)]
    model = evaluator.models[v]
    position, rotation = poses_from_coordinates(evaluator.design, x[None])
    theta = inverse_kinematics(evaluator.design, position[0], rotation[0])
    jac, jac_dot = jacobian_rate(evaluator.design, position[0], rotation[0], xi)
    theta_dot, theta_ddot = jac @ xi, jac @ rate + jac_dot @ xi
    mass, bias = exact.motor_terms(exact.assemble(position[0], rotation[0], xi))
    gravity = exact.motor_terms(exact.assemble(position[0], rotation[0]))[1]  # at rest: holding torques
    tau_exact = mass @ theta_ddot + bias
    tau_model = model.torque(theta, theta_dot, theta_ddot, pose=(position[0], rotation[0]))
    terms = model.evaluate(theta, theta_dot, pose=(position[0], rotation[0]))
    mass_error = terms.mass_matrix - mass
    parts = {
        "inertia_twist_dot": (mass_error @ jac @ rate)[joint],
        "inertia_twist": (mass_error @ jac_dot @ xi)[joint],
        "gravity": (terms.gravity - gravity)[joint],
    }
    delta = tau_model - tau_exact
    parts["velocity"] = delta[joint] - sum(parts.values())
    return WorstCase(
        joint=joint + 1, delta_f_Nm=float(found.delta_f_Nm[v, joint]), coordinates=x, position_m=position[0],
        twist=xi, twist_dot=rate, payload_mass_kg=payload, theta_rad=theta, theta_dot_rad_s=theta_dot,
        theta_ddot_rad_s2=theta_ddot, contributions_Nm={k: float(val) for k, val in parts.items()},
        check_delta_f_Nm=float(delta[joint]), leg_gamma_m2=gamma(evaluator.design, position[0], rotation[0]),
    )


# ========================================================================= comparisons
@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class HomeComparison:
    """M̂ and G against the exact M and g at the home pose (payload ends of the region).

    ``holding_exact_Nm`` (E, 6) is the exact holding torque for each payload end,
    ``holding_model_Nm`` (V, 6) the decoupled G (Eq. 20, SPEC's reading); ``mass_exact``
    (E, 6, 6) and ``mass_model`` (V, 6, 6) the mass matrices [kg·m²].
    """

    payloads_kg: tuple[float, ...]
    variants: tuple[str, ...]
    holding_exact_Nm: np.ndarray
    holding_model_Nm: np.ndarray
    mass_exact: np.ndarray
    mass_model: np.ndarray


def home_comparison(evaluator: ErrorEvaluator) -> HomeComparison:
    """Holding torques and mass matrices at home (θ = 0, R = I): the known check 0.190 vs 0.207 N·m."""
    terms = evaluator.terms(np.zeros((1, _SIX)), np.zeros((1, _SIX)), with_gravity=True)
    return HomeComparison(
        payloads_kg=evaluator.payloads_kg, variants=evaluator.variants,
        holding_exact_Nm=terms.gravity_exact[:, 0], holding_model_Nm=terms.gravity_model[:, 0],
        mass_exact=terms.mass_exact[:, 0], mass_model=terms.mass_model[:, 0],
    )


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ErrorMap:
    """Errors on a 2-D slice of the pose box at rest (ξ = 0), lowest payload of the region.

    ``axes`` names the two swept coordinates (indices into [dx, dy, dz, roll, pitch, yaw]),
    ``grid`` (2, n) their values; ``mass_relative_error`` (V, n, n) is ‖M̂ − M‖_F/‖M‖_F and
    ``gravity_error_Nm`` (V, n, n) max_i |Ĝ_i − g_i|; NaN where the pose is out of the region.
    Rows follow the second axis, columns the first.
    """

    axes: tuple[int, int]
    grid: np.ndarray
    mass_relative_error: np.ndarray
    gravity_error_Nm: np.ndarray


def error_map(evaluator: ErrorEvaluator, region: ErrorRegion, axes: tuple[int, int], points: int) -> ErrorMap:
    """:class:`ErrorMap` over the box's range of ``axes``, the other coordinates at the box centre."""
    bounds = region.box.bounds
    grid = np.array([np.linspace(*bounds[a], points) for a in axes])
    first, second = np.meshgrid(grid[0], grid[1])
    coords = np.repeat(bounds.mean(axis=1)[None], first.size, axis=0)
    coords[:, axes[0]], coords[:, axes[1]] = first.ravel(), second.ravel()
    keep = gamma_margin(evaluator.design, coords) > region.gamma_margin_m2
    mass = np.full((len(evaluator.variants), first.size), np.nan)
    grav = np.full_like(mass, np.nan)
    if np.any(keep):
        terms = evaluator.terms(coords[keep], np.zeros((int(keep.sum()), _SIX)), with_gravity=True)
        error = terms.mass_model - terms.mass_exact[0][None]
        mass[:, keep] = np.linalg.norm(error, axis=(-2, -1)) / np.linalg.norm(terms.mass_exact[0], axis=(-2, -1))
        grav[:, keep] = np.abs(terms.gravity_model - terms.gravity_exact[0][None]).max(axis=-1)
    shape = (len(evaluator.variants), points, points)
    return ErrorMap(tuple(axes), grid, mass.reshape(shape), grav.reshape(shape))


# ============================================================================== report
_AXIS_LABELS = ("dx [mm]", "dy [mm]", "dz [mm]", "roll [deg]", "pitch [deg]", "yaw [deg]")
_AXIS_SCALE = (1e3, 1e3, 1e3, 180.0 / math.pi, 180.0 / math.pi, 180.0 / math.pi)
#: The switching gain the paper used in its experiments (§5) [N·m].
PAPER_F_NM = 1.6


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ModelErrorReport:
    """Everything :func:`run_model_error` computed, before anything is written."""

    design: Design
    result: SearchResult
    home: HomeComparison
    maps: tuple[ErrorMap, ...]
    region_origin: dict | None
    settings: SearchSettings
    quick: bool
    centre: PoseSupremum
    sensitivity: tuple[SearchResult, ...]
    runtime_s: float


def _png(draw: Callable, size: tuple[float, float]) -> bytes:
    """Render ``draw(figure)`` with the Agg canvas (no display, no global backend state) to PNG bytes."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(figure)
    draw(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def _figure_maps(report: ModelErrorReport, quantity: str, label: str) -> bytes:
    variants = report.result.bounds

    def draw(figure) -> None:
        axes = figure.subplots(len(report.maps), len(variants), squeeze=False)
        for row, emap in enumerate(report.maps):
            a, b = emap.axes
            x, y = emap.grid[0] * _AXIS_SCALE[a], emap.grid[1] * _AXIS_SCALE[b]
            for col, bounds in enumerate(variants):
                ax = axes[row, col]
                data = getattr(emap, quantity)[col]
                mesh = ax.pcolormesh(x, y, data, shading="nearest", cmap="viridis")
                figure.colorbar(mesh, ax=ax, label=label)
                ax.set_xlabel(_AXIS_LABELS[a])
                ax.set_ylabel(_AXIS_LABELS[b])
                ax.set_title(f"{bounds.variant} variant")
    return _png(draw, (5.2 * len(variants), 4.0 * len(report.maps)))


def _figure_histograms(report: ModelErrorReport) -> bytes:
    samples = report.result.samples

    def draw(figure) -> None:
        axes = figure.subplots(2, 3).ravel()
        for i, ax in enumerate(axes):
            reach = 1.05 * max(float(b.F_per_joint_Nm[i]) for b in report.result.bounds)
            bins = np.linspace(-reach, reach, 121)  # shared by the variants: same scale, ±F_i inside
            for v, bounds in enumerate(report.result.bounds):
                data = samples.delta_f_Nm[v, :, i]
                ax.hist(data, bins=bins, histtype="stepfilled", alpha=0.55, label=f"{bounds.variant}", color=f"C{v}")
                for sign in (-1, 1):
                    ax.axvline(sign * bounds.F_per_joint_Nm[i], color=f"C{v}", ls="--", lw=1)
            ax.set_title(f"joint {i + 1}")
            ax.set_xlabel("Δf_i [N·m]")
            ax.set_yscale("log")
        axes[0].legend(title="dashed: ±F_i")
    return _png(draw, (12.0, 6.5))


def _figure_bounds(report: ModelErrorReport) -> bytes:
    bounds = report.result.bounds

    def draw(figure) -> None:
        ax_f, ax_g = figure.subplots(1, 2)
        width = 0.8 / len(bounds)
        joints = np.arange(1, _SIX + 1)
        for v, b in enumerate(bounds):
            ax_f.bar(joints + (v - (len(bounds) - 1) / 2) * width, b.F_per_joint_Nm, width, label=f"F, {b.variant}")
            ax_f.plot(joints + (v - (len(bounds) - 1) / 2) * width, b.sample_max_per_joint_Nm, "k_", ms=12)
        ax_f.set_xlabel("joint")
        ax_f.set_ylabel("F_i = sup |Δf_i| [N·m]")
        ax_f.set_title("bounds (black: largest sampled value)")
        ax_f.legend()
        evaluated = report.result.evaluated
        coords = np.array([s.coordinates for s in evaluated])
        gammas = gamma(report.design, *poses_from_coordinates(report.design, coords))       # (K, 6)
        for v, b in enumerate(bounds):
            values = np.array([s.value_Nm[v] for s in evaluated])                          # (K, 6)
            ax_g.loglog(gammas.ravel() * 1e6, values.ravel(), ".", color=f"C{v}", ms=4, label=b.variant)
        ax_g.axvline(report.result.bounds[0].region.gamma_margin_m2 * 1e6, color="k", ls=":", label="margin")
        ax_g.set_xlabel("Γ_i of the leg [mm²]")
        ax_g.set_ylabel("exact sup over (ξ, ξ̇, m) of |Δf_i| [N·m]")
        ax_g.set_title("per-pose suprema vs distance to type I")
        ax_g.legend()
    return _png(draw, (12.0, 4.5))



def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A markdown table; a '|' inside a cell (|Δf|) is escaped so that it does not split the cell."""

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(headers), "|" + "|".join("---" for _ in headers) + "|", *(line(r) for r in rows)])


def _region_section(report: ModelErrorReport) -> str:
    region = report.result.bounds[0].region
    bounds = region.box.bounds
    rows = [[_AXIS_LABELS[j], f"{bounds[j, 0] * _AXIS_SCALE[j]:.2f}", f"{bounds[j, 1] * _AXIS_SCALE[j]:.2f}"]
            for j in range(_SIX)]
    rates = [["v_x, v_y, v_z [mm/s]", ", ".join(f"{1e3 * v:.2f}" for v in region.twist_max[:3]),
              ", ".join(f"{1e3 * v:.2f}" for v in region.twist_dot_max[:3]) + " [mm/s²]"],
             ["ω_x, ω_y, ω_z [deg/s]", ", ".join(f"{math.degrees(v):.3f}" for v in region.twist_max[3:]),
              ", ".join(f"{math.degrees(v):.3f}" for v in region.twist_dot_max[3:]) + " [deg/s²]"]]
    text = ["## Region", "",
            "Poses in the box below whose every leg has Γ_i (Eq. 4) ≥ "
            f"{region.gamma_margin_m2 * 1e6:.0f} mm² (the reachability margin); world-frame twist ξ = [v; ω] and "
            "ξ̇ = [p̈; ω̇] bounded per component; payload (point mass at the platform origin, unknown to the "
            f"controller) {region.payload_mass_range_kg[0]:g}–{region.payload_mass_range_kg[1]:g} kg.", "",
            _table(["pose coordinate (from home)", "lo", "hi"], rows), "",
            _table(["rates", "|ξ_j| ≤", "|ξ̇_j| ≤"], rates), ""]
    if report.region_origin is not None:
        safety = report.region_origin["safety"]
        env = report.region_origin["envelope"]
        text += [
            "Default region: the envelope of the paper's four experiment trajectories (§5: x_d = y_d = 0.03 sin(ωt) m "
            "and roll = pitch = 5° sin(ωt), ω = π/10 and π/15 rad/s), whose maxima are "
            f"|x|, |y| ≤ {1e3 * env['offset_m'][0]:.0f} mm, |roll|, |pitch| ≤ {math.degrees(env['rpy_rad'][0]):.0f}°, "
            f"|v| ≤ {1e3 * max(env['twist'][:3]):.2f} mm/s, |ω| ≤ {math.degrees(max(env['twist'][3:])):.2f} deg/s, "
            f"|p̈| ≤ {1e3 * max(env['twist_dot'][:3]):.2f} mm/s², |ω̇| ≤ {math.degrees(max(env['twist_dot'][3:])):.3f} "
            f"deg/s², widened by the safety factors: pose box × {safety['pose_factor']:g} with at least "
            f"± {1e3 * safety['position_allowance_m']:g} mm and ± {math.degrees(safety['angle_allowance_rad']):g}° on "
            "every axis (covering z and yaw, which the trajectories do not move, with more than twice the tracking "
            f"errors of Tables II-III), and rate bounds × {safety['rate_factor']:g} of the largest component of their "
            "group, applied to every component. The box bounds the union of the four trajectories, so it also holds "
            "combinations (full offset *and* full tilt) that no experiment visits; about a fifth of it is beyond the "
            "reachability margin.", ""]
    return "\n".join(text)


def _bounds_section(report: ModelErrorReport) -> str:
    bounds = report.result.bounds
    headers = ["joint", *(f"F_i {b.variant} [N·m]" for b in bounds), *(f"largest sample, {b.variant}" for b in bounds),
               *(f"sup at box centre, {b.variant}" for b in bounds)]
    rows = [[str(i + 1), *(f"{b.F_per_joint_Nm[i]:.4f}" for b in bounds),
             *(f"{b.sample_max_per_joint_Nm[i]:.4f}" for b in bounds),
             *(f"{report.centre.value_Nm[v, i]:.4f}" for v in range(len(bounds)))] for i in range(_SIX)]
    text = ["## Bounds F_i = sup |Δf_i| (Eq. 37)", "",
            "Δf = τ̂ − τ = (M̂ − M) θ̈ + (N̂ − h) (Eq. 36 with SPEC's (M̂ − M)), θ̈ = J ξ̇ + J̇ ξ. The sup over ξ̇ is in "
            "closed form, over the payload at an end of its range, over ξ exact (box QP of the quadratic c(ξ)), and "
            "over the pose by dense sampling and SLSQP refinement: F_i is the largest exact per-pose supremum "
            "found, an estimate of the true supremum from below. The 'largest sample' column is the largest "
            "value at the sampled (pose, random ξ) pairs before the refinement; the 'box centre' column the exact "
            "sup over (ξ, ξ̇, payload) at the centre of the pose box (home for the default region).", "",
            _table(headers, rows), "",
            f"The paper's experiments used F = {PAPER_F_NM:g} N·m on every joint.", "",
            "![bounds](bounds.png)", ""]
    for b in bounds:
        text += [f"### Worst cases, {b.variant} variant", "", _worst_table(b), ""]
    return "\n".join(text)


def _worst_table(bounds: Bounds) -> str:
    rows = []
    for w in bounds.worst_cases:
        c = w.contributions_Nm
        rows.append([
            str(w.joint), f"{w.delta_f_Nm:+.4f}",
            ", ".join(f"{1e3 * v:.1f}" for v in w.coordinates[:3]),
            ", ".join(f"{math.degrees(v):.2f}" for v in w.coordinates[3:]),
            f"{1e6 * w.leg_gamma_m2[w.joint - 1]:.0f}", f"{w.payload_mass_kg:g}",
            ", ".join(f"{1e3 * v:.1f}" for v in w.twist[:3]) + " / "
            + ", ".join(f"{math.degrees(v):.2f}" for v in w.twist[3:]),
            ", ".join(f"{1e3 * v:.2f}" for v in w.twist_dot[:3]) + " / "
            + ", ".join(f"{math.degrees(v):.2f}" for v in w.twist_dot[3:]),
            f"{w.theta_ddot_rad_s2[w.joint - 1]:.1f}",
            " / ".join(f"{c[k]:+.4f}" for k in ("inertia_twist_dot", "inertia_twist", "gravity", "velocity")),
        ])
    headers = ["joint", "Δf_i [N·m]", "offset [mm]", "roll, pitch, yaw [deg]", "Γ_i [mm²]", "payload [kg]",
               "v [mm/s] / ω [deg/s]", "p̈ [mm/s²] / ω̇ [deg/s²]", "θ̈_i [rad/s²]",
               "(M̂−M)Jξ̇ / (M̂−M)J̇ξ / Ĝ−g / velocity [N·m]"]
    return _table(headers, rows)


def _sensitivity_section(report: ModelErrorReport) -> str:
    text = ["## Sensitivity to the reachability margin", ""]
    if not report.sensitivity:
        return "\n".join([*text, "Not computed in this run (it is part of the full run, not of --quick).", ""])
    bounds = report.result.bounds
    rows = []
    runs = [(bounds[0].region.gamma_margin_m2, bounds, " (this run's region)")]
    runs += [(r.bounds[0].region.gamma_margin_m2, r.bounds, "") for r in report.sensitivity]
    for margin, entries, note in sorted(runs, key=lambda run: run[0]):
        rows.append([f"{1e6 * margin:.0f}{note}", *(", ".join(f"{x:.3f}" for x in b.F_per_joint_Nm) for b in entries)])
    settings = report.sensitivity[0].bounds[0].details["method"]["settings"]
    return "\n".join([
        *text,
        "The worst cases of the paper variant lie on the margin surface Γ_i = margin of their own leg, where J and "
        "J̇ grow like Γ_i^(-1/2) and Γ_i^(-3/2): F depends on how close to its type I boundary the region lets a "
        "leg come. F per joint for smaller regions (larger margins; a lighter search, "
        f"{settings['samples']} samples and {settings['refine_starts']} starts per joint, warm-started in turn so "
        "that F can only grow as the margin shrinks):", "",
        _table(["margin Γ [mm²]", *(f"F_1..F_6 {b.variant} [N·m]" for b in bounds)], rows), "",
        "The right panel of bounds.png shows every exact per-pose supremum of the search against Γ_i.", ""])


def _home_section(report: ModelErrorReport) -> str:
    home = report.home
    rows = [[f"exact, payload {m:g} kg", f"{home.holding_exact_Nm[e, 0]:.7f}", "—"]
            for e, m in enumerate(home.payloads_kg)]
    rows += [[f"decoupled, {v} (Eq. 20)", f"{home.holding_model_Nm[k, 0]:.7f}",
              f"{home.holding_model_Nm[k, 0] - home.holding_exact_Nm[0, 0]:+.7f}"]
             for k, v in enumerate(home.variants)]
    eig_rows = [[f"exact, payload {m:g} kg", ", ".join(f"{1e3 * x:.3f}" for x in np.linalg.eigvalsh(mass)), "—"]
                for m, mass in zip(home.payloads_kg, home.mass_exact, strict=True)]
    for k, v in enumerate(home.variants):
        rel = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        eig_rows.append([f"decoupled, {v}", ", ".join(f"{1e3 * x:.3f}" for x in np.linalg.eigvalsh(home.mass_model[k])),
                         f"{100 * rel:.1f} %"])
    entry_rows = [[f"exact, payload {m:g} kg", *(f"{1e3 * x:+.4f}" for x in home.mass_exact[e, 0])]
                  for e, m in enumerate(home.payloads_kg)]
    entry_rows += [[f"decoupled, {v}", *(f"{1e3 * x:+.4f}" for x in home.mass_model[k, 0])]
                   for k, v in enumerate(home.variants)]
    return "\n".join([
        "## At home (θ = 0, R = I)", "",
        "Holding torque of every joint (all six are equal at home by the 3-fold symmetry) [N·m]; the error is "
        "against the exact value without payload (the known check: Eq. 20 gives 0.190 N·m where the exact model "
        "gives 0.2071381 N·m).", "",
        _table(["model", "holding torque [N·m]", "model − exact [N·m]"], rows), "",
        "Mass matrix M (motor coordinates, rotor inertia included) [10⁻³ kg·m²]: eigenvalues and "
        "‖M̂ − M‖_F / ‖M‖_F (against the exact M without payload).", "",
        _table(["model", "eigenvalues [10⁻³ kg·m²]", "relative error"], eig_rows), "",
        "First row M_1j [10⁻³ kg·m²]:", "",
        _table(["model", *(f"j = {j}" for j in range(1, _SIX + 1))], entry_rows), ""])


def _region_errors_section(report: ModelErrorReport) -> str:
    s = report.result.samples
    payloads = report.result.bounds[0].region.payload_mass_range_kg
    ends = sorted(set(payloads))
    rows = []
    for v, b in enumerate(report.result.bounds):
        for e, m in enumerate(ends):
            rel = s.mass_relative_error[v, e]
            eig = s.mass_generalised_eig[v, e]
            entry = s.mass_entry_error_max[v, e]
            rows.append([b.variant, f"{m:g}", f"{100 * np.median(rel):.1f} / {100 * rel.max():.1f} %",
                         f"{eig[:, 0].min():.3f} … {eig[:, 1].max():.3f}",
                         f"{1e3 * np.diag(entry).max():.4f}", f"{1e3 * (entry - np.diag(np.diag(entry))).max():.4f}",
                         ", ".join(f"{x:.4f}" for x in s.gravity_error_max[v, e]),
                         ", ".join(f"{x:.4f}" for x in s.bias_error_max[v, e])])
    return "\n".join([
        "## Over the region", "",
        f"At the {len(s.coordinates)} sampled poses (each with a random twist in the box): ‖M̂ − M‖_F/‖M‖_F "
        "(median / max), the range of the eigenvalues of M⁻¹M̂ (1 where M̂ = M; above 1 M̂ overestimates the "
        "inertia), the largest |M̂ − M|_ij on and off the diagonal [10⁻³ kg·m²], and the largest |Ĝ_i − g_i| "
        "(at rest) and |N̂_i − h_i| (at the sampled twist) per joint [N·m].", "",
        _table(["variant", "payload [kg]", "‖M̂−M‖/‖M‖", "eig(M⁻¹M̂)", "max |ΔM_ii|", "max |ΔM_ij|",
                "max |Ĝ_i − g_i| [N·m]", "max |N̂_i − h_i| [N·m]"], rows), "",
        "Error maps at rest, lowest payload of the range, the other coordinates at the box centre (white: out of "
        "the region). Mass matrix:", "",
        "![mass-matrix error maps](maps_mass.png)", "",
        "Gravity (max_i |Ĝ_i − g_i|):", "",
        "![gravity error maps](maps_gravity.png)", "",
        "Distribution of Δf_i at the sampled poses with random (ξ, ξ̇, payload) drawn uniformly in the region "
        "(log counts; dashed: ±F_i):", "",
        "![histograms](histograms.png)", ""])


def verdict(report: ModelErrorReport) -> str:
    """One paragraph: what the paper's approximations get right and wrong, with this run's numbers."""
    home, s = report.home, report.result.samples
    names = list(home.variants)
    exact0 = home.holding_exact_Nm[0, 0]
    payload_home = home.holding_exact_Nm[-1, 0] - exact0
    parts = []
    if "paper" in names:
        k = names.index("paper")
        b = report.result.bounds[k]
        w = b.worst_cases[b.worst_joint - 1]
        g_paper = home.holding_model_Nm[k, 0]
        rel_home = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        eig = s.mass_generalised_eig[k, 0]
        inertia = w.contributions_Nm["inertia_twist_dot"] + w.contributions_Nm["inertia_twist"]
        parts.append(
            "The paper's decoupled model gets the structure right — M̂ = I_J I + J⁻ᵀKJ⁻¹ is symmetric positive "
            "definite and follows the pose through J, and the lumped-mass gravity is close: Eq. (20) holds the "
            f"platform at home with {g_paper:.3f} N·m per joint where the exact model needs {exact0:.4f} N·m "
            f"({100 * (g_paper / exact0 - 1):+.1f} %, the ¼ l1 m_l2 g of Eq. 16 for ½), and |Ĝ − g| stays below "
            f"{s.gravity_error_max[k, 0].max():.3f} N·m over the region. It gets the inertia wrong: Eq. (15)'s "
            "½ m_l2 l2² (for ½ m_l2 l1²), the rotor counted again in Eq. (25) and K's rotational entries m r_p/4, "
            f"m r_p/2 (not inertias) make ‖M̂ − M‖_F/‖M‖_F = {100 * rel_home:.0f} % at home, the eigenvalues of "
            f"M⁻¹M̂ ranging from {eig[:, 0].min():.2f} to {eig[:, 1].max():.2f} over the region. At the "
            "experiments' accelerations that costs little in the middle of the workspace (sup |Δf_i| = "
            f"{report.centre.value_Nm[k].max():.3f} N·m at the box centre), but θ̈ = J ξ̇ + J̇ ξ grows without "
            "bound toward the type I boundary and there the inertia error dominates: F = "
            f"{b.F_per_joint_Nm.max():.3f} N·m (joint {b.worst_joint}, at Γ_{w.joint} = "
            f"{1e6 * w.leg_gamma_m2[w.joint - 1]:.0f} mm², θ̈ = {w.theta_ddot_rad_s2[w.joint - 1]:.0f} rad/s², "
            f"{inertia:+.3f} of its {w.delta_f_Nm:+.3f} N·m from (M̂ − M) θ̈){_margin_clause(report, k)}.")
    if "consistent" in names:
        k = names.index("consistent")
        b = report.result.bounds[k]
        rel_home = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        w = b.worst_cases[b.worst_joint - 1]
        gravity = s.gravity_error_max[k, 0].max()
        parts.append(
            "SPEC's consistent variant (real inertias, half of each coupler at A_i and B_i, rotor once) brings the "
            f"mass-matrix error to {100 * rel_home:.0f} % at home and its gravity "
            + ("is exact (|Ĝ − g| ≤ " f"{gravity:.0e} N·m: a uniform coupler's weight is statically half its mass at "
               "each end)" if gravity < 1e-9 else f"error to {gravity:.1e} N·m")
            + f"; its F = {b.F_per_joint_Nm.max():.3f} N·m (joint {b.worst_joint}) is then mostly the payload, "
            f"which neither variant knows (Ĝ − g = {w.contributions_Nm['gravity']:+.3f} of Δf = "
            f"{w.delta_f_Nm:+.3f} N·m at its worst case; {payload_home:.3f} N·m of holding torque at home for "
            f"{home.payloads_kg[-1]:g} kg).")
    largest = max(float(b.F_per_joint_Nm.max()) for b in report.result.bounds)
    parts.append(
        f"All these F are below the paper's F = {PAPER_F_NM:g} N·m (×{PAPER_F_NM / largest:.1f} over the largest), "
        "which is therefore safe for this region but pays for its robustness in chattering; a per-joint F from "
        "this table, with a margin, would do.")
    return " ".join(parts)


def _margin_clause(report: ModelErrorReport, variant: int) -> str:
    """'; it is X, Y N·m if every leg keeps Γ_i ≥ A, B mm²' from the sensitivity runs, if any."""
    if not report.sensitivity:
        return ""
    runs = sorted((r.bounds[variant] for r in report.sensitivity), key=lambda b: b.region.gamma_margin_m2)
    values = ", ".join(f"{b.F_per_joint_Nm.max():.3f}" for b in runs)
    margins = ", ".join(f"{1e6 * b.region.gamma_margin_m2:.0f}" for b in runs)
    return f"; it is {values} N·m if every leg keeps Γ_i ≥ {margins} mm²"


def render_report(report: ModelErrorReport) -> tuple[str, dict[str, bytes]]:
    """The markdown of report.md and its figures (file name -> PNG bytes), computed in memory."""
    figures = {
        "bounds.png": _figure_bounds(report),
        "maps_mass.png": _figure_maps(report, "mass_relative_error", "‖M̂ − M‖_F / ‖M‖_F"),
        "maps_gravity.png": _figure_maps(report, "gravity_error_Nm", "max_i |Ĝ_i − g_i| [N·m]"),
        "histograms.png": _figure_histograms(report),
    }
    result = report.result
    header = [
        "# Model error of the decoupled model (Eqs. 26, 34-37)", "",
        f"Variants: {', '.join(b.variant for b in result.bounds)}; run: {'--quick' if report.quick else 'full'} "
        f"({result.bounds[0].details['method']['sample_poses']} sampled poses, "
        f"{len(result.evaluated)} exact per-pose suprema, {result.exact_states} exact-model states); "
        f"seed {result.bounds[0].seed}; main search {result.runtime_s:.0f} s, all computations "
        f"{report.runtime_s:.0f} s. Units: N·m, mm, degrees (SI in bounds.json).", "",
        "## Verdict", "", verdict(report), "",
    ]
    text = "\n".join([*header, _bounds_section(report), _sensitivity_section(report), _region_section(report),
                      _home_section(report), _region_errors_section(report)])
    return text, figures


# ============================================================================ top level
def check_output_dir(path: str | os.PathLike) -> Path:
    """Create the output folder if needed and prove it writable, or raise InvalidInputError naming it."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise InvalidInputError("out", str(out), f"is not a writable folder ({exc.strerror or exc})") from exc
    return out


def run_model_error(
    out_dir: str | os.PathLike,
    design: Design | None = None,
    region: ErrorRegion | None = None,
    variants: Sequence[str] = VARIANTS,
    quick: bool = False,
    seed: int = 0,
    progress: bool = True,
    settings: SearchSettings | None = None,
    region_origin: dict | None = None,
    margins: Sequence[float] | None = None,
    margin_settings: SearchSettings | None = None,
) -> tuple[Bounds, ...]:
    """Compute the bounds and write ``bounds.json``, ``report.md`` and its PNGs into ``out_dir``.

    Every input is checked before any model is built; every file is rendered in memory
    first and then written atomically, so a failed run leaves no (partial) output file.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    design : Design, optional
        Default: the paper's (its ``payload_mass`` is ignored: the payload is the region's range).
    region : ErrorRegion, optional
        Default: :func:`default_region` (the experiments' envelope with :class:`SafetyFactors`).
    variants : sequence of {"paper", "consistent"}
    quick : bool
        :data:`QUICK` instead of :data:`FULL` settings (unless ``settings`` is given).
    seed : int
    progress : bool
        tqdm progress bars on stderr.
    settings : SearchSettings, optional
        Overrides ``quick``.
    region_origin : dict, optional
        How a given ``region`` was made (recorded in bounds.json and described in the report);
        for the default region it is filled in here.
    margins : sequence of float, optional
        Larger reachability margins [m²] for the sensitivity table (smaller regions, each
        searched with ``margin_settings``, default :data:`SENSITIVITY`); the main search is
        warm-started from them.  Default: :data:`SENSITIVITY_MARGINS_M2`, none with ``quick``.

    Returns
    -------
    tuple of Bounds, one per variant, in the order of ``variants``.
    """
    started = time.perf_counter()
    design = Design.paper() if design is None else design
    if not isinstance(design, Design):
        raise InvalidInputError("design", type(design).__name__, "must be a rss6_pin.Design")
    variants = _checked_variants(variants)
    _check_seed(seed)
    origin = region_origin
    if region is None:
        envelope, safety = experiment_envelope(), SafetyFactors()
        region = default_region(safety, envelope)
        origin = {"envelope": envelope.to_dict(), "safety": safety.to_dict()}
    margins = tuple(() if quick else SENSITIVITY_MARGINS_M2) if margins is None else tuple(margins)
    for k, margin in enumerate(margins):
        if not (math.isfinite(margin) and margin > region.gamma_margin_m2):
            raise InvalidInputError(f"margins[{k}]", margin, f"must exceed the region's {region.gamma_margin_m2:g} m²")
    out = check_output_dir(out_dir)
    check_region(design, region)
    settings = settings or (QUICK if quick else FULL)
    sensitivity = _margin_sensitivity(design, region, variants, sorted(margins, reverse=True),
                                      margin_settings or SENSITIVITY, seed, progress)
    result = compute_bounds(design, region, variants, settings, seed, progress,
                            warm_start=[b for r in sensitivity for b in r.bounds])
    evaluator = ErrorEvaluator(design, region.payload_mass_range_kg, variants)
    maps = tuple(error_map(evaluator, region, axes, settings.map_points) for axes in ((0, 1), (3, 4)))
    centre = pose_supremum(evaluator, region.box.bounds.mean(axis=1), region)
    home = home_comparison(evaluator)
    total_s = time.perf_counter() - started
    bounds = tuple(
        dataclasses.replace(b, details={**b.details, "region_origin": origin, "total_runtime_s": total_s,
                                        "margin_sensitivity": _sensitivity_table(sensitivity, v)})
        for v, b in enumerate(result.bounds))
    report = ModelErrorReport(design, dataclasses.replace(result, bounds=bounds), home, maps, origin, settings,
                              quick, centre, tuple(sensitivity), total_s)
    text, figures = render_report(report)
    payload = [b.to_dict() for b in bounds]
    encoded = json.dumps(payload[0] if len(payload) == 1 else payload, indent=2, allow_nan=False) + "\n"
    for name, data in figures.items():
        write_bytes_atomic(out / name, data)
    write_text_atomic(out / "report.md", text)
    write_text_atomic(out / "bounds.json", encoded)
    return bounds


#: Reachability margins [m²] of the sensitivity table of a full run (the default region's is 1e-3).
SENSITIVITY_MARGINS_M2 = (2e-3, 5e-3, 1e-2)
#: Search effort per margin of the sensitivity table.
SENSITIVITY = SearchSettings(samples=1000, refine_starts=2, refine_rounds=2, refine_iterations=25,
                             workers=min(2, os.cpu_count() or 1))


def _sensitivity_table(sensitivity: Sequence[SearchResult], variant: int) -> list[dict]:
    return [{"gamma_margin_m2": r.bounds[variant].region.gamma_margin_m2,
             "F_per_joint_Nm": r.bounds[variant].F_per_joint_Nm.tolist()} for r in sensitivity]


def _margin_sensitivity(design, region, variants, margins, settings, seed, progress) -> list[SearchResult]:
    """F for the region with larger reachability margins (smaller regions), largest margin first.

    Each run is warm-started from the previous one, so F can only grow as the margin
    shrinks; margins whose region holds no reachable pose are skipped.
    """
    results: list[SearchResult] = []
    for margin in margins:
        smaller = dataclasses.replace(region, gamma_margin_m2=margin)
        try:
            check_region(design, smaller)
        except InvalidInputError:
            logger.warning("margin %g m²: no reachable pose, skipped", margin)
            continue
        warm = results[-1].bounds if results else ()
        results.append(compute_bounds(design, smaller, variants, settings, seed, progress, warm_start=warm))
    return results
