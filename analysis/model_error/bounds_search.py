"""F_i = sup |Δf_i| over an :class:`~rss6_pin.analysis.model_error.error_region.ErrorRegion` (Eqs. 36-37): the search
over the pose.

The supremum over (ξ, ξ̇, payload) at a pose is exact (:mod:`rss6_pin.analysis.model_error.error_terms`),
so only the pose (six coordinates) is searched: dense sampling (the box's vertices, face
centres and centre plus seeded uniform draws), then SLSQP refinement with every leg's
reachability Γ_k ≥ margin (Eq. 4) as a constraint, started from spread-out worst samples
and from the samples whose leg is nearest its type I boundary (where J̇ ξ, and with it
the worst case, grows), alternating with the exact twist supremum
(:mod:`rss6_pin.analysis.model_error.pose_refinement`).  Refinements run on the job's
:class:`~rss6_pin.analysis.executor.Executor`.  The reported F_i is the largest exact F_i(pose) found: an estimate of
the true supremum from below that can only increase with more search, and that a larger
region can only increase when the smaller region's worst poses are passed as
``warm_start`` (:func:`compute_bounds`).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rss6_pin.analysis.executor import SERIAL, Executor
from rss6_pin.design import Design
from rss6_pin.dynamics.decoupled import VARIANTS
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.jacobian import pose_kinematics
from rss6_pin.kinematics.poses import PoseBox, gamma_margin, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.position import gamma

from .error_bounds import Bounds, WorstCase
from .error_region import DOF, ErrorRegion, check_region
from .error_terms import ESTIMATES, ErrorEvaluator, PoseSupremum, rate_supremum
from .pose_refinement import BoxMap, run_refinements, try_pose_supremum
from .search_settings import FULL, SearchSettings

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class SampleSummary:
    """What the dense stage saw, for the report: per-sample error measures (V variants, E payload ends).

    ``leg_gamma_m2`` (N, 6) holds Γ_i (Eq. 4) of each sample pose;
    ``delta_f_nm`` (V, N, 6) is Δf at a random (ξ, ξ̇, payload) per sample pose;
    ``mass_relative_error`` (V, E, N) is ‖M̂ − M‖_F/‖M‖_F; ``mass_generalised_eig`` (V, E, N, 2)
    the extreme eigenvalues of M⁻¹M̂; ``mass_entry_error_max`` (V, E, 6, 6) the largest |M̂ − M|_ij;
    ``bias_error_max``, ``gravity_error_max`` (V, E, 6) the largest |N̂ − h|, |Ĝ − g|.
    """

    coordinates: np.ndarray
    leg_gamma_m2: np.ndarray
    delta_f_nm: np.ndarray
    sample_sup_nm: np.ndarray
    mass_relative_error: np.ndarray
    mass_generalised_eig: np.ndarray
    mass_entry_error_max: np.ndarray
    bias_error_max: np.ndarray
    gravity_error_max: np.ndarray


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
    executor: Executor | None = None,
    warm_start: Sequence[Bounds] = (),
) -> SearchResult:
    """F_i = sup |Δf_i| over ``region`` for each estimate (Eqs. 36-37); see the module docstring.

    Parameters
    ----------
    design : Design
        The manipulator (its payload_mass is replaced by ``region.payload_mass_range_kg``).
    region : ErrorRegion
    variants : sequence of {"paper", "consistent", "exact"}
        The estimates (:data:`~rss6_pin.analysis.model_error.error_terms.ESTIMATES`).
    settings : SearchSettings
        :data:`~rss6_pin.analysis.model_error.search_settings.FULL` or
        :data:`~rss6_pin.analysis.model_error.search_settings.QUICK`
        or your own.
    seed : int
        Seed of ``np.random.default_rng`` for the samples (recorded in the bounds).
    executor : Executor, optional
        Where the refinements run, and whether progress bars show (default:
        :data:`~rss6_pin.analysis.executor.SERIAL`, this process and no bars).
    warm_start : sequence of Bounds
        Earlier results whose worst-case poses (those inside ``region``) join the
        candidates: if ``region`` contains their region, F can then only be larger.

    Raises
    ------
    InvalidInputError
        For an unknown variant or a region without a reachable pose, before any model is built.
    """
    started = time.perf_counter()
    executor = executor or SERIAL
    variants = checked_variants(variants)
    check_seed(seed)
    check_region(design, region)
    rng = np.random.default_rng(seed)
    evaluator = ErrorEvaluator(design, region.payload_mass_range_kg, variants)
    coords = _reachable_rows(design, region, structural_points(region.box))
    if settings.samples:
        drawn = sample_poses(evaluator.design, region.box, settings.samples, rng, region.gamma_margin_m2)
        coords = np.vstack([coords, drawn])
    logger.info("dense stage: %d poses", len(coords))
    samples = _dense_stage(evaluator, region, coords, rng, executor.progress)
    previous = np.array([w.coordinates for b in warm_start for w in b.worst_cases]).reshape(-1, DOF)
    evaluated = _supremum_stage(evaluator, region, samples, _reachable_rows(design, region, previous), settings,
                                executor)
    runtime = time.perf_counter() - started
    bounds = tuple(
        _bounds_for_variant(evaluator, region, v, samples, evaluated, seed, settings, runtime)
        for v in range(len(variants))
    )
    return SearchResult(bounds, samples, tuple(evaluated), evaluator.exact_states, runtime)


def check_seed(seed: int) -> None:
    """Refuse a seed that ``np.random.default_rng`` would not take as an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InvalidInputError("seed", seed, "must be an integer >= 0 (a seed of np.random.default_rng)")


def checked_variants(variants: Sequence[str]) -> tuple[str, ...]:
    """``variants`` as a tuple, refused if empty or naming an estimate outside ``ESTIMATES``."""
    chosen = tuple(variants)
    if not chosen:
        raise InvalidInputError("variants", list(chosen), f"must name at least one of {ESTIMATES}")
    for v in chosen:
        if v not in ESTIMATES:
            raise InvalidInputError("variant", v, f"must be one of {ESTIMATES}")
    return chosen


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


def _dense_stage(evaluator, region, coordinates, rng, progress) -> SampleSummary:
    """Evaluate every sample pose at a random twist; summarise the errors."""
    count = len(coordinates)
    twists = rng.uniform(-1.0, 1.0, (count, DOF)) * np.asarray(region.twist_max)
    terms = evaluator.terms(coordinates, twists, with_gravity=True, progress=progress)
    gain, offset = terms.rate_gain, terms.offset                          # (V, E, N, 6, 6), (V, E, N, 6)
    sample_sup = rate_supremum(gain, offset, region.twist_dot_max).max(axis=1)  # (V, N, 6)
    # Δf at random ξ̇ and payload, by the payload-affinity of M and h
    # (:mod:`rss6_pin.analysis.model_error.error_terms`).
    rates = rng.uniform(-1.0, 1.0, (count, DOF)) * np.asarray(region.twist_dot_max)
    delta = np.einsum("veNij,Nj->veNi", gain, rates) + offset
    lo, hi = region.payload_mass_range_kg
    share = (rng.uniform(lo, hi, count) - lo) / (hi - lo) if hi > lo else np.zeros(count)
    delta_f = delta[:, 0] + share[None, :, None] * (delta[:, -1] - delta[:, 0])
    error = terms.mass_error
    return SampleSummary(
        coordinates=coordinates, leg_gamma_m2=gamma(evaluator.design, *poses_from_coordinates(evaluator.design,
                                                                                                coordinates)),
        delta_f_nm=delta_f, sample_sup_nm=sample_sup,
        mass_relative_error=np.linalg.norm(error, axis=(-2, -1)) / np.linalg.norm(terms.mass_exact, axis=(-2, -1)),
        mass_generalised_eig=_generalised_extreme_eigenvalues(terms.mass_model[:, None], terms.mass_exact[None]),
        mass_entry_error_max=np.abs(error).max(axis=2),
        bias_error_max=np.abs(terms.bias_model[:, None] - terms.bias_exact[None]).max(axis=2),
        gravity_error_max=np.abs(terms.gravity_model[:, None] - terms.gravity_exact[None]).max(axis=2),
    )


def _reachable_rows(design: Design, region: ErrorRegion, coordinates: np.ndarray) -> np.ndarray:
    if len(coordinates) == 0:
        return coordinates.reshape(0, DOF)
    inside = np.all((coordinates >= region.box.bounds[:, 0]) & (coordinates <= region.box.bounds[:, 1]), axis=1)
    keep = inside & (gamma_margin(design, coordinates) >= region.gamma_margin_m2)  # the region is closed
    return coordinates[keep]


def _supremum_stage(evaluator, region, samples, extra, settings, executor) -> list[PoseSupremum]:
    """Exact per-pose suprema at the worst samples, then alternating pose refinement from spread-out starts."""
    n_var = len(evaluator.variants)
    starts = settings.refine_starts
    box_map = BoxMap(region.box)
    units = np.array([box_map.to_unit(x) for x in samples.coordinates])
    # Per (variant, joint): the worst samples, and the samples whose leg i is nearest its type I
    # boundary (J and J̇ grow like Γ_i^(-1/2) and Γ_i^(-3/2) there, so θ̈ = J ξ̇ + J̇ ξ does).
    picked = [_spread_top(samples.sample_sup_nm[v, :, i], units, starts) for v in range(n_var) for i in range(DOF)]
    picked += [_spread_top(-samples.leg_gamma_m2[:, i], units, starts) for i in range(DOF)]
    candidates = np.vstack([samples.coordinates[np.unique(np.concatenate(picked))], extra])
    evaluated = [found for x in candidates if (found := try_pose_supremum(evaluator, x, region)) is not None]
    found_units = np.array([box_map.to_unit(e.coordinates) for e in evaluated])
    tasks = [(v, i, evaluated[k]) for v in range(n_var) for i in range(DOF)
             for k in _spread_top(np.array([e.value_nm[v, i] for e in evaluated]), found_units, starts)]

    def collect(_: int, result: tuple[list[PoseSupremum], int]) -> None:
        found, states = result
        evaluated.extend(found)
        evaluator.exact_states += states

    run_refinements(evaluator, region, tasks, settings, executor, collect)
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


def _bounds_for_variant(evaluator, region, v, samples, evaluated, seed, settings, runtime) -> Bounds:
    values = np.array([s.value_nm[v] for s in evaluated])                    # (K, 6)
    best = np.argmax(values, axis=0)
    cases = tuple(_worst_case(evaluator, v, i, evaluated[best[i]]) for i in range(DOF))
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
        variant=evaluator.variants[v], region=region, F_per_joint_nm=values[best, np.arange(DOF)],
        worst_cases=cases, sample_max_per_joint_nm=samples.sample_sup_nm[v].max(axis=0), seed=seed,
        details=details,
    )


def _worst_case(evaluator: ErrorEvaluator, v: int, joint: int, found: PoseSupremum) -> WorstCase:
    """The worst case of ``joint``, recomputed directly from ExactModel and DecoupledModel.torque."""
    x, xi, rate = found.coordinates, found.twist[v, joint], found.twist_dot[v, joint]
    payload = float(found.payload_kg[v, joint])
    exact = evaluator.exact[evaluator.payloads_kg.index(payload)]
    model = evaluator.models[v]
    position, rotation = poses_from_coordinates(evaluator.design, x[None])
    kin = pose_kinematics(evaluator.design, position[0], rotation[0], xi)
    theta, jac, jac_dot = kin.theta_rad[0], kin.jacobian[0], kin.jacobian_dot[0]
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
        "gravity": (terms.gravity_torque - gravity)[joint],
    }
    delta = tau_model - tau_exact
    parts["velocity"] = delta[joint] - sum(parts.values())
    return WorstCase(
        joint=joint + 1, delta_f_nm=float(found.delta_f_nm[v, joint]), coordinates=x, position_m=position[0],
        twist=xi, twist_dot=rate, payload_mass_kg=payload, theta_rad=theta, theta_dot_rad_s=theta_dot,
        theta_ddot_rad_s2=theta_ddot, contributions_nm={k: float(val) for k, val in parts.items()},
        check_delta_f_nm=float(delta[joint]), leg_gamma_m2=gamma(evaluator.design, position[0], rotation[0]),
    )
