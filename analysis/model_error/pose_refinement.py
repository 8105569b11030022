"""Local refinement of worst-case poses: SLSQP over the pose, alternating with the exact twist supremum.

Each refinement maximises sup_{ξ̇, m} |Δf_i| over the pose at a fixed twist, with every
leg's reachability Γ_k ≥ margin (Eq. 4) as a constraint, so that it can slide along the
margin surface where the worst cases lie, then recomputes the exact supremum over ξ
there (:func:`~rss6_pin.analysis.model_error.error_terms.pose_supremum`), while the value grows.
:func:`run_refinements` runs them on the job's :class:`~rss6_pin.analysis.executor.Executor`.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import minimize

from rss6_pin.analysis.executor import Executor
from rss6_pin.errors import Rss6Error
from rss6_pin.kinematics.poses import PoseBox, gamma_margin, poses_from_coordinates
from rss6_pin.kinematics.position import gamma

from .error_region import DOF, ErrorRegion
from .error_terms import ErrorEvaluator, PoseSupremum, pose_supremum, rate_supremum
from .search_settings import SearchSettings

logger = logging.getLogger(__name__)


class BoxMap:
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
    box_map = BoxMap(region.box)
    if box_map.free.size == 0:
        return start.coordinates
    twist = start.twist[variant, joint]
    best = {"value": float(start.value_nm[variant, joint]), "pose": start.coordinates}

    def poses(points: np.ndarray) -> np.ndarray:
        return np.array([box_map.to_pose(s, start.coordinates) for s in points])

    def values(points: np.ndarray) -> np.ndarray:
        coords = poses(points)
        out = np.full(len(points), np.nan)
        reach = gamma_margin(evaluator.design, coords) > 0.0  # IK and J exist; the margin is a constraint
        if np.any(reach):
            try:
                terms = evaluator.terms(coords[reach], np.broadcast_to(twist, (int(reach.sum()), DOF)))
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


def _refine_from(
    evaluator: ErrorEvaluator, region: ErrorRegion, v: int, i: int, start: PoseSupremum, settings: SearchSettings
) -> list[PoseSupremum]:
    """Alternate pose refinement at fixed ξ and the exact sup over ξ, while the value grows."""
    found, current = [], start
    for _ in range(settings.refine_rounds):
        x = _refine_pose(evaluator, region, v, i, current, settings.refine_iterations)
        if np.allclose(x, current.coordinates, rtol=0.0, atol=1e-12):
            break
        better = try_pose_supremum(evaluator, x, region)
        if better is None:
            break
        found.append(better)
        if better.value_nm[v, i] <= current.value_nm[v, i]:
            break
        current = better
    return found


#: The evaluators of this process by (design, payload range, variants): the caller's own, which forked workers
#: inherit, or one built on first use (on a Dask worker).
_EVALUATORS: dict[tuple, ErrorEvaluator] = {}


def _evaluator_key(evaluator: ErrorEvaluator) -> tuple:
    return evaluator.design, evaluator.payloads_kg, evaluator.variants


def _refine_task(key: tuple, task: tuple[ErrorRegion, int, int, PoseSupremum, SearchSettings]):
    """One refinement and the exact states it used, which the caller counts (the evaluator's counter is restored)."""
    region, v, i, start, settings = task
    evaluator = _EVALUATORS.get(key)
    if evaluator is None:
        evaluator = _EVALUATORS[key] = ErrorEvaluator(*key)
    before = evaluator.exact_states
    found = _refine_from(evaluator, region, v, i, start, settings)
    used, evaluator.exact_states = evaluator.exact_states - before, before
    return found, used


def run_refinements(
    evaluator: ErrorEvaluator, region: ErrorRegion, tasks: Sequence[tuple[int, int, PoseSupremum]],
    settings: SearchSettings, executor: Executor,
    on_result: Callable[[int, tuple[list[PoseSupremum], int]], None],
) -> None:
    """``on_result(k, (suprema found, exact states used))`` per (variant, joint, start) task, as each finishes.

    The tasks run on ``executor``: forked workers use the evaluator they inherit from this process (an
    ExactModel owning its Pinocchio data, copied with the process), a Dask worker builds its own once.
    """
    key = _evaluator_key(evaluator)
    _EVALUATORS.clear()
    _EVALUATORS[key] = evaluator
    try:
        executor.map(functools.partial(_refine_task, key), [(region, v, i, start, settings) for v, i, start in tasks],
                     on_result, "refining worst cases", unit="start")
    finally:
        _EVALUATORS.clear()


def try_pose_supremum(evaluator: ErrorEvaluator, x: np.ndarray, region: ErrorRegion) -> PoseSupremum | None:
    """:func:`pose_supremum`, or None (logged) at a pose where a model is singular."""
    try:
        return pose_supremum(evaluator, x, region)
    except Rss6Error as exc:
        logger.warning("pose %s skipped: %s", np.round(x, 6).tolist(), exc)
        return None
