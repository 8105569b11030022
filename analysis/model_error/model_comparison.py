"""The decoupled M̂ and G against the exact M and g at rest (ξ = 0): at home and on slices of the pose box."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rss6_pin.kinematics.poses import gamma_margin

from .error_region import DOF, ErrorRegion
from .error_terms import ErrorEvaluator


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class HomeComparison:
    """M̂ and G against the exact M and g at the home pose (payload ends of the region).

    ``holding_exact_nm`` (E, 6) is the exact holding torque for each payload end,
    ``holding_model_nm`` (V, 6) the decoupled G (Eq. 20, SPEC's reading); ``mass_exact``
    (E, 6, 6) and ``mass_model`` (V, 6, 6) the mass matrices [kg·m²].
    """

    payloads_kg: tuple[float, ...]
    variants: tuple[str, ...]
    holding_exact_nm: np.ndarray
    holding_model_nm: np.ndarray
    mass_exact: np.ndarray
    mass_model: np.ndarray


def home_comparison(evaluator: ErrorEvaluator) -> HomeComparison:
    """Holding torques and mass matrices at home (θ = 0, R = I): the known check 0.190 vs 0.207 N·m."""
    terms = evaluator.terms(np.zeros((1, DOF)), np.zeros((1, DOF)), with_gravity=True)
    return HomeComparison(
        payloads_kg=evaluator.payloads_kg, variants=evaluator.variants,
        holding_exact_nm=terms.gravity_exact[:, 0], holding_model_nm=terms.gravity_model[:, 0],
        mass_exact=terms.mass_exact[:, 0], mass_model=terms.mass_model[:, 0],
    )


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ErrorMap:
    """Errors on a 2-D slice of the pose box at rest (ξ = 0), lowest payload of the region.

    ``axes`` names the two swept coordinates (indices into [dx, dy, dz, roll, pitch, yaw]),
    ``grid`` (2, n) their values; ``mass_relative_error`` (V, n, n) is ‖M̂ − M‖_F/‖M‖_F and
    ``gravity_error_nm`` (V, n, n) max_i |Ĝ_i − g_i|; NaN where the pose is out of the region.
    Rows follow the second axis, columns the first.
    """

    axes: tuple[int, int]
    grid: np.ndarray
    mass_relative_error: np.ndarray
    gravity_error_nm: np.ndarray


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
        terms = evaluator.terms(coords[keep], np.zeros((int(keep.sum()), DOF)), with_gravity=True)
        error = terms.mass_model - terms.mass_exact[0][None]
        mass[:, keep] = np.linalg.norm(error, axis=(-2, -1)) / np.linalg.norm(terms.mass_exact[0], axis=(-2, -1))
        grav[:, keep] = np.abs(terms.gravity_model - terms.gravity_exact[0][None]).max(axis=-1)
    shape = (len(evaluator.variants), points, points)
    return ErrorMap(tuple(axes), grid, mass.reshape(shape), grav.reshape(shape))
