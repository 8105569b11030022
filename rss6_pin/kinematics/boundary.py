"""The boundary of the admissible poses, found exactly along rays: ranges through home, inscribed balls and cubes.

A pose is admissible when every leg reaches it (Γ_i ≥ 0, Eq. 4) and, given :class:`~.limits.JointLimits`, every
margin of :func:`~.limits.limit_margins` is positive.  Along a ray from an admissible pose c in direction d the
first boundary crossing ρ(d) is found by marching in steps of ``step`` until the first inadmissible pose, then by
bisection between the last admissible and the first inadmissible one to ``tol``: the whole segment [c, c + ρ d]
is admissible (up to features thinner than the step), and c + ρ d is on the boundary.  From ρ:

- the ranges through home along x, y, z and about roll, pitch, yaw (the figures a designer quotes, and the paper's);
- the largest ball centred at c: radius min_d ρ(d), the nearest boundary point's direction;
- the largest axis-aligned cube centred at c: half-width min_d ρ(d) ‖d‖_∞ (a point of the cube on the ray d lies
  at most h / ‖d‖_∞ from c, so the cube is admissible iff ρ(d) ≥ h / ‖d‖_∞ for every d);

each minimum over a dense set of directions polished by a pattern search on shrinking cones, and
the centre that maximises either, anywhere in the workspace, by a search over c.  Positions are in the world
frame [m], rotations turn about the world axes [rad].
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize

from rss6_pin.checks import finite_array, finite_number
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError

from .geometry import home_pose
from .limits import JointLimits, admissible, limit_margins
from .position import inverse_kinematics_masked
from .rotations import exp_so3

#: March step [m] or [rad] and bisection tolerance [m] or [rad] of :func:`ray_reach`.
STEP, TOL = 1e-3, 1e-9
#: Farthest a ray is followed [m] or [rad]: beyond any 6-RSS of sane proportions (and below π for rotations).
MAX_REACH = 3.0
#: Directions sampled on the sphere before the local search, for balls and cubes.
DIRECTIONS = 2000
#: The local search stops when its cone is this narrow [rad]: the size then holds to about this fraction where
#: the boundary touches at a kink (a cube's corner), and to its square where it touches smoothly.
POLISH_RAD = 1e-5


def _ball_scale(d: np.ndarray) -> np.ndarray:
    return np.ones(np.shape(d)[:-1])


def _cube_scale(d: np.ndarray) -> np.ndarray:
    return np.abs(d).max(axis=-1)


_BALL, _CUBE = _ball_scale, _cube_scale
#: A capped ray stops just beyond the size it must exceed, so that rounding never makes it look smaller.
_BEYOND = 1.0 + 1e-6


class Ranges(NamedTuple):
    """Reach from a pose along each world axis, (below, above) its coordinate: [m] for x, y, z, [rad] for roll,
    pitch, yaw (rotations exp(t ê) R₀ about the world axes). ``below`` is negative."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    z_m: tuple[float, float]
    roll_rad: tuple[float, float]
    pitch_rad: tuple[float, float]
    yaw_rad: tuple[float, float]


class Inscribed(NamedTuple):
    """The largest ball (or cube) of admissible positions around ``centre_m`` at a fixed orientation."""

    centre_m: np.ndarray  #: (3,), world frame
    size_m: float  #: the ball's radius, or the cube's half-width
    nearest_direction: np.ndarray  #: (3,) unit vector from the centre to where the boundary touches it


def admissible_mask(design: Design, position: np.ndarray, rotation: np.ndarray,
                    limits: JointLimits | None = None) -> np.ndarray:
    """True (N,) for the admissible poses among (N, 3), (N, 3, 3): every Γ_i ≥ 0, and every limit's margin > 0."""
    theta, reachable, _ = inverse_kinematics_masked(design, position, rotation)
    ok = reachable.all(axis=1)
    if limits is not None and ok.any():
        margins = limit_margins(design, limits, position[ok], rotation[ok], theta[ok])
        ok[ok] = admissible(margins)
    return ok


def ray_reach(is_admissible: Callable[[np.ndarray], np.ndarray], count: int, step: float = STEP,
              tol: float = TOL, max_reach: float | np.ndarray = MAX_REACH, start: float = 0.0) -> np.ndarray:
    """ρ (K,): the first t > 0 where ``is_admissible(t)`` turns False along K rays, to ``tol``.

    ``is_admissible`` maps parameters t (K,) to a mask (K,) (pose k at distance t_k along ray k; NaN for a ray
    not asked); t = 0 must be admissible. A ray still admissible at its ``max_reach`` (one for all, or (K,))
    returns it. ``start`` > 0 begins the march there on the rays where it is admissible (the caller knows the
    segment before it to be: a neighbouring ray's), and at 0 on the others.
    """
    step, tol = finite_number("step", step, positive=True), finite_number("tol", tol, positive=True)
    cap = np.broadcast_to(np.asarray(max_reach, dtype=float), (count,))
    inside, outside = np.zeros(count), np.full(count, np.nan)
    if start > 0.0:
        ok = np.asarray(is_admissible(np.minimum(np.full(count, float(start)), cap)))
        inside[ok] = np.minimum(float(start), cap[ok])
    open_rays = np.arange(count)
    while open_rays.size:
        t = np.minimum(inside[open_rays] + step, cap[open_rays])
        ok = _ask(is_admissible, count, open_rays, t)
        inside[open_rays[ok]] = t[ok]
        outside[open_rays[~ok]] = t[~ok]
        open_rays = open_rays[ok & (t < cap[open_rays])]
    bracketed = np.flatnonzero(np.isfinite(outside))
    while bracketed.size:
        mid = 0.5 * (inside[bracketed] + outside[bracketed])
        ok = _ask(is_admissible, count, bracketed, mid)
        inside[bracketed[ok]], outside[bracketed[~ok]] = mid[ok], mid[~ok]
        bracketed = bracketed[outside[bracketed] - inside[bracketed] > tol]
    return inside


def _ask(is_admissible: Callable[[np.ndarray], np.ndarray], count: int, rays: np.ndarray,
                         t: np.ndarray) -> np.ndarray:
    """``is_admissible`` asked for the rays ``rays`` only: the others' parameters are NaN and their answer dropped."""
    full = np.full(count, np.nan)
    full[rays] = t
    return np.asarray(is_admissible(full))[rays]


def position_reach(design: Design, centre_m: ArrayLike, rotation: ArrayLike, directions: ArrayLike,
                   limits: JointLimits | None = None, step_m: float = STEP,
                   max_reach_m: float | np.ndarray = MAX_REACH, start_m: float = 0.0) -> np.ndarray:
    """ρ (K,) [m] along unit directions (K, 3) from the admissible position ``centre_m`` at a fixed rotation,
    each ray followed to at most ``max_reach_m`` (and its march begun at ``start_m``, see :func:`ray_reach`)."""
    c, r, d = _centre(design, centre_m, rotation, limits), np.asarray(rotation, dtype=float), _unit(directions)

    def is_admissible(t: np.ndarray) -> np.ndarray:
        rows = np.isfinite(t)
        ok = np.zeros(len(t), dtype=bool)
        ok[rows] = admissible_mask(design, c + t[rows, None] * d[rows], np.broadcast_to(r, (rows.sum(), 3, 3)),
                                   limits)
        return ok

    return ray_reach(is_admissible, len(d), step=step_m, max_reach=max_reach_m, start=start_m)


def ranges(design: Design, position_m: ArrayLike | None = None, rotation: ArrayLike | None = None,
           limits: JointLimits | None = None) -> Ranges:
    """The :class:`Ranges` through a pose (default: home), along ±x, ±y, ±z and about ±roll, ±pitch, ±yaw."""
    p0, r0 = home_pose(design)
    p = p0 if position_m is None else finite_array("position_m", position_m)
    r = r0 if rotation is None else finite_array("rotation", rotation)
    axes = np.vstack([np.eye(3), -np.eye(3)])
    reach = position_reach(design, p, r, axes, limits)
    turns = _rotation_reach(design, p, r, axes, limits)
    pairs = [(-float(a[k + 3]), float(a[k])) for a in (reach, turns) for k in range(3)]
    return Ranges(*pairs)


def inscribed_ball(design: Design, centre_m: ArrayLike | None = None, rotation: ArrayLike | None = None,
                   limits: JointLimits | None = None, directions: int = DIRECTIONS) -> Inscribed:
    """The largest ball of admissible positions centred at ``centre_m`` (default: home) at ``rotation``."""
    return _inscribed(design, centre_m, rotation, limits, directions, _BALL)


def inscribed_cube(design: Design, centre_m: ArrayLike | None = None, rotation: ArrayLike | None = None,
                   limits: JointLimits | None = None, directions: int = DIRECTIONS) -> Inscribed:
    """The largest axis-aligned cube of admissible positions centred at ``centre_m`` (default: home)."""
    return _inscribed(design, centre_m, rotation, limits, directions, _CUBE)


def largest_inscribed(design: Design, kind: str = "ball", rotation: ArrayLike | None = None,
                      limits: JointLimits | None = None, directions: int = 400) -> Inscribed:
    """The largest ball (``kind="ball"``) or axis-aligned cube (``"cube"``) anywhere: its centre maximises the
    inscribed size, by Nelder-Mead over the centre from home (coarse directions during the search, then the
    default count at the optimum)."""
    if kind not in ("ball", "cube"):
        raise InvalidInputError("kind", kind, "must be 'ball' or 'cube'")
    scale = _BALL if kind == "ball" else _CUBE
    p0, r0 = home_pose(design)
    r = r0 if rotation is None else finite_array("rotation", rotation)

    def negative_size(c: np.ndarray) -> float:
        if not admissible_mask(design, c[None], r[None], limits)[0]:
            return 0.0
        return -_inscribed(design, c, r, limits, directions, scale, polish=False).size_m

    start = _inscribed(design, p0, r, limits, directions, scale, polish=False)
    simplex = p0 + np.vstack([np.zeros(3), 0.5 * start.size_m * np.eye(3)])
    best = minimize(negative_size, p0, method="Nelder-Mead",
                    options={"initial_simplex": simplex, "xatol": 1e-4, "fatol": 1e-6, "maxiter": 120})
    return _inscribed(design, best.x, r, limits, DIRECTIONS, scale)


def fibonacci_directions(count: int) -> np.ndarray:
    """``count`` unit vectors spread evenly over the sphere (the Fibonacci lattice), (count, 3)."""
    if not (isinstance(count, int | np.integer) and count >= 6):
        raise InvalidInputError("directions", count, "must be a whole number >= 6")
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    azimuth = np.pi * (1.0 + 5.0**0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(azimuth), rho * np.sin(azimuth), z])


def _inscribed(design: Design, centre_m: ArrayLike | None, rotation: ArrayLike | None,
               limits: JointLimits | None, directions: int, scale: Callable[[np.ndarray], np.ndarray],
               polish: bool = True) -> Inscribed:
    """min over directions d of ρ(d) · scale(d): sampled on the sphere, then (``polish``) refined by a pattern
    search on shrinking cones around the best direction (each step one batch of rays)."""
    p0, r0 = home_pose(design)
    c = p0 if centre_m is None else finite_array("centre_m", centre_m)
    r = r0 if rotation is None else finite_array("rotation", rotation)
    d = fibonacci_directions(directions)
    # A ray beyond the size of the first few cannot hold the minimum: follow each only that far.
    bound = float((position_reach(design, c, r, d[:: max(1, directions // 16)], limits) * scale(
        d[:: max(1, directions // 16)])).min())
    sizes = position_reach(design, c, r, d, limits, max_reach_m=_BEYOND * bound / scale(d)) * scale(d)
    best, size = d[int(np.argmin(sizes))], float(sizes.min())
    cone = 2.0 * np.sqrt(4.0 * np.pi / directions) if polish else 0.0  # twice the samples' spacing [rad]
    while cone > POLISH_RAD:
        ring = _cone(best, cone)
        # The rays of the ring lie within a few degrees of sampled ones: their first halves are admissible.
        ring_sizes = position_reach(design, c, r, ring, limits, max_reach_m=_BEYOND * size / scale(ring),
                                    start_m=0.5 * size) * scale(ring)
        if ring_sizes.min() < size:
            best, size = ring[int(np.argmin(ring_sizes))], float(ring_sizes.min())
        else:
            cone *= 0.4
    return Inscribed(c, size, best)


def _cone(axis: np.ndarray, half_angle: float, count: int = 12) -> np.ndarray:
    """``count`` unit vectors at ``half_angle`` [rad] around the unit vector ``axis``, and half as many at half
    that angle: the pattern of one step of :func:`_inscribed`'s search."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    rings = [(half_angle, count), (0.5 * half_angle, count // 2)]
    out = []
    for angle, n in rings:
        phi = 2.0 * np.pi * np.arange(n) / n
        out.append(np.cos(angle) * axis + np.sin(angle) * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2))
    return np.vstack(out)


def _rotation_reach(design: Design, p: np.ndarray, r: np.ndarray, axes: np.ndarray,
                    limits: JointLimits | None) -> np.ndarray:
    """ρ (K,) [rad] turning about world axes (K, 3), R(t) = exp(t ê) R, at the position p."""
    _centre(design, p, r, limits)

    def is_admissible(t: np.ndarray) -> np.ndarray:
        rows = np.isfinite(t)
        ok = np.zeros(len(t), dtype=bool)
        turned = exp_so3(t[rows, None] * axes[rows]) @ r
        ok[rows] = admissible_mask(design, np.broadcast_to(p, (rows.sum(), 3)), turned, limits)
        return ok

    return ray_reach(is_admissible, len(axes), step=np.radians(0.1), max_reach=np.pi)


def _centre(design: Design, centre_m: ArrayLike, rotation: ArrayLike, limits: JointLimits | None) -> np.ndarray:
    c, r = finite_array("centre_m", centre_m), finite_array("rotation", rotation)
    if c.shape != (3,) or r.shape != (3, 3):
        raise InvalidInputError("centre_m", c.shape, "a ray starts at one pose: position (3,), rotation (3, 3)")
    if not admissible_mask(design, c[None], r[None], limits)[0]:
        raise InvalidInputError("centre_m", c.tolist(), "the rays' start must be an admissible pose")
    return c


def _unit(directions: ArrayLike) -> np.ndarray:
    d = finite_array("directions", directions)
    if d.ndim != 2 or d.shape[1] != 3:
        raise InvalidInputError("directions", d.shape, "must be (K, 3)")
    norms = np.linalg.norm(d, axis=1)
    if not np.all(norms > 0.0):
        raise InvalidInputError("directions", d.tolist()[:3], "each direction must be non-zero")
    return d / norms[:, None]
