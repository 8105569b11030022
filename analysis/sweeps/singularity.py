"""Singularities of a 6-RSS design: maps over slices, the nearest type II, the singularity-free ball.

- **Type I** (a leg's input link and coupler aligned, J_q singular): det J_q = Π_i J_q,ii = 0, which is
  the Γ_i = 0 boundary of the reachable set (|J_q,ii| = l1 √Γ_i, Eq. 4).
- **Type II** (the platform gains a freedom, J_x of Eq. 10 singular): det J_x = 0, measured by
  σ_min / σ_max of the homogeneous J_x,h = [J_x,v, J_x,ω / r_p] (rotational columns scaled by the
  platform radius, as the condition number of :func:`rss6_pin.kinematics.jacobian.singularity_measures`).

The nearest type II singularity to home is found by constrained optimisation (SciPy SLSQP) in the pose
coordinates c = [Δp, r] (offset of the platform origin from home [m], rotation vector of R [rad])
with the distance d² = |Δp|² + (r_p |r|)² (one radian weighs as much as r_p metres): minimise d² subject
to s(c) = 0 and every Γ_i ≥ 0, where s = sign(det J_x,h) σ_min / σ_max is smooth where σ_min is simple.
Each start is the first sign change of s along a seeded random ray from home (a bracketed root, so it
lies on the singularity), and each optimum is polished by Newton steps on s along its gradient.  The
largest singularity-free ball around home (in positions at R = I) has the radius of the nearest of the
type I boundary and the type II set found the same way.  Every start is one chunk of the executor.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize

from rss6_pin.analysis.executor import Executor
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import claim_output_folder, output_set, write_json_atomic
from rss6_pin.kinematics.jacobian import jacobian_x, singularity_measures
from rss6_pin.kinematics.position import home_pose, inverse_kinematics_masked
from rss6_pin.kinematics.rotations import exp_so3, rpy, rpy_from_matrix
from rss6_pin.records import NOT_IN_JSON

from .chunks import POSES_PER_CHUNK, chunk_bounds, chunks_folder, design_fields, run_sweep
from .grid import Grid

#: The job named in the manifest of its output folder (:mod:`rss6_pin.files`).
JOB = "singularity"
#: A found type II pose is accepted when |s| = σ_min / σ_max of J_x,h is at most this (rounding of a
#: 6 × 6 SVD is ~1e-16 relative, so 1e-12 leaves room for the Newton polish to stop short).
TYPE_II_TOLERANCE = 1e-12
#: Step of the ray march that brackets the first sign change [m of weighted distance].
RAY_STEP_M = 0.002
#: The x-z map spans offsets from home MAP_LOWEST_M .. MAP_LOWEST_M + MAP_HEIGHT_M in z [m]; the
#: workspace at R = I spans about −33 .. +155 mm (SPEC).
MAP_LOWEST_M = -0.04
MAP_HEIGHT_M = 0.2
#: Farthest a ray is followed from home [m of weighted distance]; the workspace is smaller (l1 + l2).
RAY_LENGTH_M = 0.45


@dataclass(frozen=True)
class SingularitySettings:
    """What :func:`run_singularity` computes.

    Parameters
    ----------
    map_resolution_m, map_step_rad : float
        Steps of the position slices (x-y at home height, x-z at y = 0, R = I) and of the roll-pitch
        slice at home.
    map_half_width_m, map_half_angle_rad : float
        Extent of the slices around home.
    starts : int
        Random rays (starts of the optimisation) per search.
    seed : int
        Seed of ``np.random.default_rng`` for the rays.
    """

    map_resolution_m: float = 0.001
    map_step_rad: float = math.radians(0.5)
    map_half_width_m: float = 0.17
    map_half_angle_rad: float = math.radians(30.0)
    starts: int = 48
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("map_resolution_m", "map_step_rad", "map_half_width_m", "map_half_angle_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidInputError(name, value, "must be a finite number > 0")
        if int(self.starts) != self.starts or self.starts < 1:
            raise InvalidInputError("starts", self.starts, "must be an integer >= 1")


FULL = SingularitySettings()
QUICK = SingularitySettings(map_resolution_m=0.004, map_step_rad=math.radians(2.0), starts=12)


# ----------------------------------------------------------------------------- measures
def poses_of(design: Design, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of (m, 3) coordinates [Δp] (R = I) or (m, 6) [Δp, rotation vector] around home."""
    position = home_pose(design)[0] + c[:, :3]
    rotation = exp_so3(c[:, 3:]) if c.shape[1] == 6 else np.broadcast_to(np.eye(3), (len(c), 3, 3))
    return position, rotation


def type_ii_measures(design: Design, c: np.ndarray) -> np.ndarray:
    """s = sign(det J_x,h) σ_min / σ_max of J_x,h = [J_x,v, J_x,ω / r_p] of (m, dims) coordinates.

    NaN where the pose is out of reach.
    """
    position, rotation = poses_of(design, c)
    ok = np.all(inverse_kinematics_masked(design, position, rotation)[1], axis=1)
    result = np.full(len(c), np.nan)
    if np.any(ok):
        jx = jacobian_x(design, position[ok], rotation[ok]) * np.r_[np.ones(3), np.full(3, 1.0 / design.r_p)]
        sigma = np.linalg.svd(jx, compute_uv=False)
        result[ok] = np.sign(np.linalg.det(jx)) * sigma[:, -1] / sigma[:, 0]
    return result


def type_i_measures(design: Design, c: np.ndarray) -> np.ndarray:
    """min_i Γ_i [m²] (Eq. 4) of (m, dims) coordinates: zero on the type I boundary, < 0 out of reach."""
    position, rotation = poses_of(design, c)
    return inverse_kinematics_masked(design, position, rotation)[2].min(axis=1)


@dataclass(frozen=True)
class Measure:
    """One scalar measure of pose coordinates, its value at a point and its central-difference gradient."""

    design: Design
    kind: str  # "I" or "II"
    step: float = 1e-7  # central-difference step [m, rad]: truncation ~1e-14, rounding ~1e-16 / 1e-7

    def batch(self, c: np.ndarray) -> np.ndarray:
        return (type_ii_measures if self.kind == "II" else type_i_measures)(self.design, np.atleast_2d(c))

    def __call__(self, c: np.ndarray) -> float:
        return float(self.batch(c)[0])

    def gradient(self, c: np.ndarray) -> np.ndarray:
        e = self.step * np.eye(len(c))
        values = self.batch(np.concatenate([c + e, c - e]))
        return (values[: len(c)] - values[len(c):]) / (2 * self.step)


def _weights(design: Design, dims: int) -> np.ndarray:
    return np.r_[np.ones(3), np.full(dims - 3, design.r_p)]


# ----------------------------------------------------------------------------- one start
#: Box of pose coordinates [Δx, Δy, Δz, r_x, r_y, r_z] (m, rad) in which the type II starts are drawn;
#: it holds the whole reachable set of the paper's design (Γ_i < 0 outside; see the module docstring).
START_BOX = np.array([[-0.2, 0.2], [-0.2, 0.2], [-0.15, 0.25], [-1.2, 1.2], [-1.2, 1.2], [-1.6, 1.6]])


def _first_crossing(measure: Measure, start: np.ndarray, end: np.ndarray, weights: np.ndarray) -> np.ndarray | None:
    """The first sign change of ``measure`` on the segment from ``start`` to ``end``, refined by brentq.

    The segment is marched in steps of :data:`RAY_STEP_M` (weighted); points out of reach (NaN) are
    stepped over, and a bracket is two consecutive finite values of opposite sign.
    """
    steps = max(2, int(np.ceil(np.linalg.norm(weights * (end - start)) / RAY_STEP_M)))
    ts = np.linspace(0.0, 1.0, steps + 1)
    previous_t, previous = None, math.nan
    for t, value in zip(ts, measure.batch(start + ts[:, None] * (end - start)), strict=True):
        if math.isfinite(value) and math.isfinite(previous) and np.sign(value) != np.sign(previous):
            try:
                root = brentq(lambda u: measure(start + u * (end - start)), previous_t, t, xtol=1e-16, rtol=1e-15)
            except ValueError:  # a NaN inside the bracket: step on
                root = None
            if root is not None:
                return start + root * (end - start)
        if math.isfinite(value):
            previous_t, previous = t, value
    return None


def _opposite_pair(design: Design, dims: int, rng: np.random.Generator, batches: int = 6,
                   batch: int = 4096) -> tuple[np.ndarray, np.ndarray] | None:
    """Two reachable poses of :data:`START_BOX`, close to each other, with det J_x of opposite signs.

    The first has the sign of home, the second the other; None if no pose of the other sign is drawn.
    """
    box = START_BOX[:dims]
    home_sign = np.sign(type_ii_measures(design, np.zeros((1, dims)))[0])
    weights = _weights(design, dims)
    for _ in range(batches):
        c = rng.uniform(box[:, 0], box[:, 1], size=(batch, dims))
        c = c[np.isfinite(s := type_ii_measures(design, c))]
        sign = np.sign(s[np.isfinite(s)])
        same, other = c[sign == home_sign], c[sign == -home_sign]
        if len(other) and len(same):
            b = other[0]
            return same[np.argmin(np.linalg.norm(weights * (same - b), axis=1))], b
    return None


def _polish(measure, c: np.ndarray, steps: int = 8) -> np.ndarray:
    """Newton steps c ← c − s ∇s / |∇s|² (central differences, 1e-7) towards s = 0."""
    for _ in range(steps):
        value = measure(c)
        if not math.isfinite(value) or abs(value) <= 1e-15:
            break
        grad = measure.gradient(c)
        if not np.all(np.isfinite(grad)) or not np.any(grad):
            break
        c = c - value * grad / (grad @ grad)
    return c


def nearest_start(design: Design, kind: str, dims: int, seed: int, start: int) -> dict[str, np.ndarray]:
    """Search from one start: the nearest point with s = 0 (``kind`` "II") or min Γ = 0 ("I") found.

    Start ``start`` draws from ``np.random.default_rng([seed, start])``: for type I a ray from home, for
    type II a pair of nearby reachable poses whose det J_x differ in sign (the segment between them
    crosses the type II set).  Returns arrays ``c`` (dims,), ``distance`` (weighted [m]), ``residual`` (|s| or
    |min Γ|) and ``found``; NaN and False when the segment meets no singularity inside the reach.
    """
    measure = Measure(design, kind)
    weights = _weights(design, dims)
    rng = np.random.default_rng([seed, start])
    if kind == "I":
        direction = rng.normal(size=dims)
        segment = np.zeros(dims), RAY_LENGTH_M * direction / np.linalg.norm(direction) / weights
    else:
        segment = _opposite_pair(design, dims, rng)
    start_point = None if segment is None else _first_crossing(measure, *segment, weights)
    if start_point is None:
        return _not_found(dims)
    reach = Measure(design, "I")
    gamma_scale = reach(np.zeros(dims))
    constraints = [{"type": "eq", "fun": measure, "jac": measure.gradient}]
    if kind == "II":
        constraints.append({"type": "ineq", "fun": lambda c: reach(c) / gamma_scale,
                            "jac": lambda c: reach.gradient(c) / gamma_scale})

    def objective(c):
        return float(np.sum((weights * c) ** 2))

    with np.errstate(invalid="ignore"):
        result = minimize(objective, start_point, jac=lambda c: 2 * weights**2 * c, method="SLSQP",
                          constraints=constraints, options={"ftol": 1e-14, "maxiter": 100})
    candidates = [c for c in (_polish(measure, start_point), _polish(measure, result.x))
                  if _on_surface(kind, measure, reach, c)]
    if not candidates:
        return _not_found(dims)
    best = min(candidates, key=objective)
    return {"c": best, "distance": np.array(math.sqrt(objective(best))), "residual": np.array(abs(measure(best))),
            "found": np.array(True)}


def _not_found(dims: int) -> dict[str, np.ndarray]:
    return {"c": np.full(dims, np.nan), "distance": np.array(np.nan), "residual": np.array(np.nan),
            "found": np.array(False)}


def _on_surface(kind: str, measure: Measure, reach: Measure, c: np.ndarray) -> bool:
    """On the singularity (|s| ≤ TYPE_II_TOLERANCE, or |min Γ| ≤ 1e-15 m²) and, for type II, in reach."""
    value = measure(c)
    tolerance = TYPE_II_TOLERANCE if kind == "II" else 1e-15
    return math.isfinite(value) and abs(value) <= tolerance and (kind == "I" or reach(c) >= 0)


def nearest_singularity(design: Design, kind: str, dims: int, settings: SingularitySettings, directory: Path,
                        executor: Executor) -> dict:
    """The nearest singularity of ``kind`` over ``settings.starts`` rays in ``dims`` (3 or 6) coordinates."""
    run = run_sweep(functools.partial(nearest_start, design, kind, dims, settings.seed), list(range(settings.starts)),
                    directory,
                    {"design": design_fields(design), "kind": kind, "dims": dims, "seed": settings.seed},
                    executor, f"nearest type {kind} ({dims}-D)")
    found = [c for c in run.chunks if bool(c["found"])]
    if not found:
        return {"found": 0, "starts": settings.starts}
    best = min(found, key=lambda c: float(c["distance"]))
    position, rotation = (v[0] for v in poses_of(design, best["c"][None]))
    return {"found": len(found), "starts": settings.starts, "c": best["c"], "position_m": position.tolist(),
            "rotation": rotation.tolist(), "rotation_rpy_rad": rpy_from_matrix(rotation).tolist(),
            "distance_m": float(np.linalg.norm(best["c"][:3])),
            "distance_rad": float(np.linalg.norm(best["c"][3:])) if dims == 6 else 0.0,
            "weighted_distance_m": float(best["distance"]), "residual": float(best["residual"])}


# ----------------------------------------------------------------------------- maps
def map_chunk(design: Design, kind: str, grid: Grid, bounds: tuple[int, int]) -> dict[str, np.ndarray]:
    """det J_q [m¹²], det J_x [m⁹] and σ_min/σ_max of J_x,h of grid points (NaN where out of reach).

    ``kind`` "position": the points are offsets from home at R = I; "orientation": rpy angles at home.
    """
    points = grid.points(*bounds)
    home = home_pose(design)[0]
    if kind == "position":
        position, rotation = home + points, np.broadcast_to(np.eye(3), (len(points), 3, 3))
    else:
        position, rotation = np.broadcast_to(home, points.shape), rpy(points[:, 0], points[:, 1], points[:, 2])
    ok = np.all(inverse_kinematics_masked(design, position, rotation)[1], axis=1)
    result = {name: np.full(len(points), np.nan) for name in ("det_jq", "det_jx", "sigma_min_relative")}
    if np.any(ok):
        measures = singularity_measures(design, position[ok], rotation[ok])
        jx = jacobian_x(design, position[ok], rotation[ok]) * np.r_[np.ones(3), np.full(3, 1.0 / design.r_p)]
        sigma = np.linalg.svd(jx, compute_uv=False)
        result["det_jq"][ok] = measures.det_jq
        result["det_jx"][ok] = measures.det_jx
        result["sigma_min_relative"][ok] = sigma[:, -1] / sigma[:, 0]
    return result


def map_grids(settings: SingularitySettings) -> dict[str, tuple[str, Grid]]:
    """The three slices: x-y at home height and x-z at y = 0 (R = I), roll-pitch at home (yaw 0)."""
    w, h = settings.map_half_width_m, settings.map_resolution_m
    a, s = settings.map_half_angle_rad, settings.map_step_rad
    n, m, nz = round(2 * w / h) + 1, round(2 * a / s) + 1, round(MAP_HEIGHT_M / h) + 1
    return {
        "xy": ("position", Grid((-w, -w, 0.0), (h, h, 1.0), (n, n, 1))),
        "xz": ("position", Grid((-w, 0.0, MAP_LOWEST_M), (h, 1.0, h), (n, 1, nz))),
        "rp": ("orientation", Grid((-a, -a, 0.0), (s, s, 1.0), (m, m, 1))),
    }



@dataclass(frozen=True)
class SingularitySummary:
    """What :func:`run_singularity` wrote into ``folder`` and its headline numbers (None where nothing was found).

    ``record`` is the content of ``summary.json``.
    """

    folder: Path
    files: tuple[str, ...]
    starts: int
    nearest_type_ii_distance_m: float | None
    nearest_type_ii_distance_rad: float | None
    nearest_type_ii_sigma_min_relative: float | None
    free_ball_radius_m: float | None
    free_ball_limited_by: str | None
    record: dict = field(metadata=NOT_IN_JSON)


@dataclass(frozen=True, eq=False)  # holds arrays
class Singularity:
    """The singularity maps and searches of a design, in memory (SI): what :func:`run_singularity` writes out.

    Attributes
    ----------
    summary : dict
        The figures of ``summary.json`` but the run time: ``nearest_type_ii``, ``singularity_free_ball``, ``maps``
        and ``settings``.
    maps : dict
        Per slice (``"xy"``, ``"xz"``, ``"rp"``), its grid and its arrays ``det_jq`` [m¹²], ``det_jx`` [m⁹] and
        ``sigma_min_relative`` (NaN out of reach), in the grid's C order.
    nearest : dict
        The nearest type II singularity found (6-D search), with its pose coordinates ``c`` = [Δp, r].
    """

    design: Design
    settings: SingularitySettings
    summary: dict
    maps: dict[str, tuple[Grid, dict[str, np.ndarray]]]
    nearest: dict

    def map_points(self, name: str) -> pd.DataFrame:
        """The slice ``name`` as a table: one row per grid point, its world pose (SI) and its three measures."""
        if name not in self.maps:
            raise InvalidInputError("name", name, f"is not a slice: choose one of {sorted(self.maps)}")
        grid, data = self.maps[name]
        points, home = grid.points(), home_pose(self.design)[0]
        if name == "rp":
            pose = np.concatenate([np.broadcast_to(home, points.shape), points], axis=1)
        else:
            pose = np.concatenate([home + points, np.zeros_like(points)], axis=1)
        columns = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad")
        return pd.DataFrame({**dict(zip(columns, pose.T, strict=True)), **data})


def singularity(design: Design | None = None, settings: SingularitySettings = FULL, executor: Executor | None = None,
                chunks: str | os.PathLike | None = None) -> Singularity:
    """Map the singularity measures over three slices and search the nearest singularities of ``design``, in memory.

    ``chunks`` is the folder that keeps finished chunks so that a rerun resumes (default: a temporary one, removed
    on return); ``executor`` runs them (default: :data:`~rss6_pin.analysis.executor.LOCAL`).

    Examples
    --------
    >>> import dataclasses
    >>> from rss6_pin import Design
    >>> from rss6_pin.analysis.sweeps.singularity import QUICK, singularity
    >>> found = singularity(dataclasses.replace(Design.paper(), r_p=0.16), QUICK)     # doctest: +SKIP
    >>> found.summary["singularity_free_ball"]["radius_m"] * 1e3                    # mm  # doctest: +SKIP
    >>> found.map_points("xy").query("sigma_min_relative < 0.05")                   # doctest: +SKIP
    """
    design = design or Design.paper()
    with chunks_folder(chunks) as folder:
        maps = {}
        for name, (kind, grid) in map_grids(settings).items():
            run = run_sweep(functools.partial(map_chunk, design, kind, grid), chunk_bounds(grid.size, POSES_PER_CHUNK),
                            folder / "chunks" / f"map_{name}",
                            {"design": design_fields(design), "grid": grid.to_dict()}, executor,
                            f"singularity map {name}")
            maps[name] = (grid, run.concatenated())
        searches = {f"{kind}_{dims}": nearest_singularity(design, kind, dims, settings,
                                                          folder / "chunks" / f"nearest_{kind}_{dims}", executor)
                    for kind, dims in (("II", 6), ("II", 3), ("I", 3))}
    nearest = searches["II_6"]
    summary = {
        "nearest_type_ii": {k: v for k, v in nearest.items() if k not in ("c", "residual")} | {
            "sigma_min_relative": nearest.get("residual"),
            "metric": "d² = |Δp|² + (r_p |log R|)², r_p = platform radius"},
        "singularity_free_ball": _ball(searches),
        "maps": {name: {"grid": grid.to_dict(), "reachable_points": int(np.isfinite(d["det_jx"]).sum()),
                        "sigma_min_relative_min": float(np.nanmin(d["sigma_min_relative"]))
                        if np.isfinite(d["det_jx"]).any() else None}
                 for name, (grid, d) in maps.items()},
        "settings": dataclasses.asdict(settings),
    }
    return Singularity(design, settings, summary, maps, nearest)


def run_singularity(out: str | os.PathLike, design: Design | None = None, settings: SingularitySettings = FULL,
                    executor: Executor | None = None) -> SingularitySummary:
    """Compute :func:`singularity` and write DIR/summary.json, PNGs and the report (report.md, report.html,
    index.html: :mod:`.pages`); DIR/chunks keeps the finished chunks, so that a rerun resumes.

    ``executor`` runs the chunks (default: :data:`~rss6_pin.analysis.executor.LOCAL`).
    """
    from .outputs import write_singularity_figures  # lazy: matplotlib
    from .pages import singularity_report, write_report

    design = design or Design.paper()
    out = claim_output_folder(out, JOB)
    started = time.perf_counter()
    found = singularity(design, settings, executor, out)
    summary, nearest = dict(found.summary), found.nearest
    with output_set(out, JOB, kept=("chunks",)) as staging:
        summary["figures"] = [p.name for p in write_singularity_figures(staging, design, found.maps, nearest)]
        summary["runtime_s"] = time.perf_counter() - started
        write_json_atomic(staging / "summary.json", summary)
        pages = write_report(staging, singularity_report(summary, design), design, ("summary.json",))
    ball = summary["singularity_free_ball"]
    files = ("summary.json", *summary["figures"], *pages)
    return SingularitySummary(
        out, files, settings.starts,
        nearest.get("distance_m"), nearest.get("distance_rad"), nearest.get("residual"), ball["radius_m"],
        ball["limited_by"], summary)


def _ball(searches: dict) -> dict:
    """The largest ball of positions around home (R = I) free of type I and type II singularities."""
    radii = {kind: searches[f"{kind}_3"].get("distance_m") for kind in ("I", "II")}
    known = {k: v for k, v in radii.items() if v is not None}
    limit = min(known, key=known.get) if known else None
    return {"radius_m": known.get(limit), "limited_by": None if limit is None else f"type {limit}",
            "type_i_distance_m": radii["I"], "type_ii_distance_m": radii["II"],
            "rotation": "R = I (positions only)"}
