"""Workspaces of a 6-RSS design (Merlet's measures) and Gosselin's global conditioning index.

Three workspaces (J.-P. Merlet, *Parallel Robots*, ch. 6), each a regular grid swept in chunks by
:mod:`~rss6_pin.analysis.sweeps.chunks`:

- **position workspace** (constant orientation): the positions of the platform origin reachable at a
  fixed rotation, every Γ_i ≥ 0 (Eq. 4), on a 3-D grid;
- **orientation workspace**: the roll-pitch-yaw angles reachable at a fixed position (a grid of rpy
  coordinates; its "volume" is in rad³ of those coordinates, not the Haar measure of SO(3));
- **dexterous workspace**: the positions reachable at *every* orientation of a tilt cone (the platform
  normal within ``tilt_rad`` of the world z axis, no torsion), checked on rings of the cone.

Each grid first locates its reachable set on a coarse search grid and is then laid over that bounding
box widened by one search step (a sliver thinner than the search step could be missed; the search step
is recorded).  The condition number κ is that of the homogeneous Jacobian J_h = [J_v, J_ω / r_p]
(Eq. 11, as :func:`rss6_pin.kinematics.jacobian.singularity_measures`), computed only for reachable poses; the
global conditioning index is GCI = ∫_W κ⁻¹ dW / ∫_W dW (Gosselin & Angeles 1991), a grid mean.  The
static holding torque (exact model: gravity and payload, :meth:`rss6_pin.dynamics.exact.ExactModel.gravity_torque`)
costs milliseconds per pose, so it is computed on a coarser sub-grid (``torque_resolution_m``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
from scipy import ndimage

from rss6_pin.analysis.executor import LOCAL, Executor
from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.loads import PEAK_QUANTITIES, load_magnitudes, static_loads
from rss6_pin.dynamics.motor import DEFAULT_TORQUE_LIMIT_NM
from rss6_pin.engines import kernels
from rss6_pin.errors import InvalidInputError, Rss6Error
from rss6_pin.files import claim_output_folder, output_set, write_json_atomic
from rss6_pin.kinematics import boundary
from rss6_pin.kinematics.jacobian import condition_numbers
from rss6_pin.kinematics.limits import JointLimits, LimitMargins, admissible, limit_margins
from rss6_pin.kinematics.position import home_pose, inverse_kinematics_masked
from rss6_pin.kinematics.rotations import exp_so3, rpy
from rss6_pin.records import NOT_IN_JSON

from . import capability
from .chunks import POSES_PER_CHUNK, Columns, check_memory, chunk_bounds, chunks_folder, design_fields, run_sweep
from .grid import RESOLUTION_RANGE_M, RESOLUTION_REASON, Grid
from .mesh import boundary_mesh, write_mesh

#: The job named in the manifest of its output folder (:mod:`rss6_pin.files`).
JOB = "workspace"
#: Memory a grid point may cost while a sweep runs [bytes], about twice what was measured: the parent holds the masks
#: (:data:`MASKS` and the workspace, 3 bytes), the component labels (4), one column read back from the chunks at a
#: time (8) and the mesh's copy of the grid; 0.8 mm (4.05e7 points) peaked at 1.30 GB PSS for the whole process tree
#: on 2 workers, 0.9 GB of it the processes themselves (``benchmarks/bench_memory.py``).
BYTES_PER_POINT = 32
#: The declared limits (:class:`~rss6_pin.kinematics.limits.JointLimits`' defaults, each with its reason).
DEFAULT_LIMITS = JointLimits()
#: Poses per chunk of the holding-torque sweep (≈ 8 ms each on one core: a chunk of some seconds).
TORQUE_POSES_PER_CHUNK = 200


@dataclass(frozen=True)
class WorkspaceSettings:
    """What :func:`run_workspace` computes (SI: m, rad).

    Parameters
    ----------
    rotation_rpy_rad : (roll, pitch, yaw)
        Orientation of the position workspace.
    resolution_m : float
        Step of the position grid.
    search_resolution_m : float
        Step of the coarse grid that locates the position workspace first.
    orientation_position_m : (x, y, z) or None
        World position of the orientation workspace; None for the home position.
    orientation_step_rad, orientation_search_step_rad : float
        Steps of the rpy grid and of its coarse search (over ±π/2 in roll and pitch, ±π in yaw).
    tilt_rad : float
        Half-angle of the tilt cone of the dexterous workspace.
    dexterous_resolution_m : float
        Step of the dexterous grid (each point costs one Γ evaluation per cone orientation).
    cone_rings, cone_azimuths : int
        Orientations of the cone checked: rings at tilt k/``cone_rings`` × ``tilt_rad``, each with
        ``cone_azimuths`` tilt directions, and the untilted one.
    condition_limit : float or None
        Filter: a pose is usable only if κ ≤ this limit.
    torque_limit_nm : float or None
        Filter: a pose is usable only if the peak holding torque of the nearest torque sample is ≤ this
        (a sample out of reach or not assembled counts as over the limit).
    motor_limit_nm : float
        Motor torque limit the torque statistics are reported against (an assumption of
        :mod:`rss6_pin.dynamics.motor`: the paper gives none).
    torque_resolution_m, torque_step_rad : float
        Steps of the sub-grids on which the holding torque is computed (position, orientation).
    capability_resolution_m : float
        Step of the sub-grid of the capability maps (:mod:`.capability`: largest tilt and torsion, speed and force
        transmission): each admissible position scans about 900 orientations, 5 mm keeps that to seconds.
    limits : JointLimits or None
        The physical limits beyond Eq. (4) (joint cones, input-link travel, interference), each default an
        assumption with its reason (:class:`~rss6_pin.kinematics.limits.JointLimits`); None: Γ_i ≥ 0 only.
        A pose is admissible when it is reachable and within every limit; the workspace is the connected set of
        admissible grid poses that holds home.
    inscribed_anywhere : bool
        Also search the largest ball and cube anywhere in the position workspace (a search over their centre:
        seconds to a minute); the ones around home are always computed.
    keep_chunks : bool
        Keep DIR/chunks after a finished run (a finished run removes them: they serve only to resume an
        interrupted one).
    all_points : bool
        Write every grid pose to points.parquet; by default it holds the admissible poses and the shell of grid poses
        6-adjacent to them (the boundary as the grid resolves it): for the paper's design at 0.8 mm, 1.10e6 of
        4.04e7 grid poses (2.7 %; the file shrinks from 783 MB).
    """

    rotation_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    resolution_m: float = 0.001
    search_resolution_m: float = 0.01
    orientation_position_m: tuple[float, float, float] | None = None
    orientation_step_rad: float = math.radians(1.0)
    orientation_search_step_rad: float = math.radians(3.0)
    tilt_rad: float = math.radians(10.0)
    dexterous_resolution_m: float = 0.004
    cone_rings: int = 3
    cone_azimuths: int = 12
    condition_limit: float | None = None
    torque_limit_nm: float | None = None
    motor_limit_nm: float = DEFAULT_TORQUE_LIMIT_NM
    torque_resolution_m: float = 0.02
    capability_resolution_m: float = 0.005
    torque_step_rad: float = math.radians(6.0)
    limits: JointLimits | None = DEFAULT_LIMITS
    inscribed_anywhere: bool = True
    keep_chunks: bool = False
    all_points: bool = False

    def __post_init__(self) -> None:
        for name in ("resolution_m", "search_resolution_m", "orientation_step_rad", "orientation_search_step_rad",
                     "dexterous_resolution_m", "torque_resolution_m", "torque_step_rad", "motor_limit_nm",
                     "capability_resolution_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidInputError(name, value, "must be a finite number > 0")
        for name in ("resolution_m", "search_resolution_m", "dexterous_resolution_m", "torque_resolution_m",
                     "capability_resolution_m"):
            value = getattr(self, name)
            if not RESOLUTION_RANGE_M[0] <= value <= RESOLUTION_RANGE_M[1]:
                raise InvalidInputError(name, value, f"must lie in [{RESOLUTION_RANGE_M[0] * 1e3:g}, "
                                        f"{RESOLUTION_RANGE_M[1] * 1e3:g}] mm: {RESOLUTION_REASON}")
        if not (math.isfinite(self.tilt_rad) and 0.0 <= self.tilt_rad < math.pi / 2):
            raise InvalidInputError("tilt_rad", self.tilt_rad, "must lie in [0, π/2)")
        for name in ("condition_limit", "torque_limit_nm"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InvalidInputError(name, value, "must be a finite number > 0 (or None: no filter)")
        for name in ("cone_rings", "cone_azimuths"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                raise InvalidInputError(name, getattr(self, name), "must be an integer >= 1")
        if len(self.rotation_rpy_rad) != 3 or not all(math.isfinite(a) for a in self.rotation_rpy_rad):
            raise InvalidInputError("rotation_rpy_rad", self.rotation_rpy_rad, "must be three finite angles")


#: Full settings (1 mm, 1°), and the quick ones of ``--quick`` (a smoke run, under 30 s on 2 cores).
FULL = WorkspaceSettings()
QUICK = WorkspaceSettings(resolution_m=0.005, search_resolution_m=0.02, orientation_step_rad=math.radians(3.0),
                          orientation_search_step_rad=math.radians(6.0), dexterous_resolution_m=0.01,
                          cone_rings=2, cone_azimuths=8, torque_resolution_m=0.04, torque_step_rad=math.radians(10),
                          capability_resolution_m=0.01,
                          inscribed_anywhere=False)


# ----------------------------------------------------------------------------- per-pose kernels
def homogeneous_jacobian(design: Design, position: np.ndarray, rotation: np.ndarray,
                         theta: np.ndarray) -> np.ndarray:
    """J_h = [J_v, J_ω / r_p] of Eq. (11) for reachable poses with known θ, shape (N, 6, 6): the core's compiled J
    (:func:`rss6_pin.kinematics.kernels.jacobian_at`) with its rotational columns scaled as
    :func:`rss6_pin.kinematics.jacobian.singularity_measures` scales them.

    ``rotation`` is one (3, 3) rotation for every pose or (N, 3, 3).
    """
    rotation = np.broadcast_to(rotation, (len(position), 3, 3))
    _, jac = kernels("rss6_pin.kinematics.kernels").jacobian_at(design, position, rotation, theta)
    jac[..., 3:] /= design.r_p
    return jac


#: The columns of the limits' margins (:class:`~rss6_pin.kinematics.limits.LimitMargins`, SI), NaN out of reach.
MARGIN_COLUMNS = tuple(f"margin_{name}" for name in LimitMargins._fields)


def pose_measures(design: Design, position: np.ndarray, rotation: np.ndarray,
                  with_condition: bool = True, limits: JointLimits | None = None) -> dict[str, np.ndarray]:
    """min_i Γ_i [m²], reachability, κ and, given limits, their margins and the admissibility of N poses, each of
    shape (N,).

    κ is computed where the pose is admissible (reachable and, given limits, within every one) and NaN elsewhere:
    no workspace holds the other poses, and κ's SVD is most of a chunk's cost (benchmarks/bench_sweeps.py).
    """
    theta, ok, gamma = inverse_kinematics_masked(design, position, rotation)
    reachable = np.all(ok, axis=1)
    result = {"min_gamma_m2": gamma.min(axis=1), "reachable": reachable}
    if limits is not None:
        result.update(_limit_columns(design, limits, position, rotation, theta, reachable))
    if with_condition:
        where = result.get("admissible", reachable)
        condition = np.full(len(position), np.nan)
        if np.any(where):
            rot = rotation if rotation.ndim == 2 else rotation[where]
            jac = homogeneous_jacobian(design, position[where], rot, theta[where])
            condition[where] = condition_numbers(jac)
        result["condition"] = condition
    return result


def _limit_columns(design: Design, limits: JointLimits, position: np.ndarray, rotation: np.ndarray,
                   theta: np.ndarray, reachable: np.ndarray) -> dict[str, np.ndarray]:
    columns = {name: np.full(len(position), np.nan) for name in MARGIN_COLUMNS}
    if np.any(reachable):
        rot = np.broadcast_to(rotation, (len(position), 3, 3))[reachable]
        margins = limit_margins(design, limits, position[reachable], rot, theta[reachable])
        for name, values in zip(MARGIN_COLUMNS, margins, strict=True):
            columns[name][reachable] = values
    with np.errstate(invalid="ignore"):
        columns["admissible"] = reachable & np.logical_and.reduce([columns[n] > 0.0 for n in MARGIN_COLUMNS])
    return columns


# ----------------------------------------------------------------------------- chunk tasks
def position_chunk(design: Design, rotations: np.ndarray, grid: Grid, bounds: tuple[int, int],
                   with_condition: bool = True, limits: JointLimits | None = None) -> dict[str, np.ndarray]:
    """Measures of the positions ``grid`` points[start:stop] (offsets from home) at every rotation.

    With several rotations (a dexterous check) a position counts as reachable only if it is at each of them, and
    (given ``limits``) as admissible only if it is within every limit at each of them; each rotation is checked
    only at the positions that passed the ones before, so min Γ is the minimum over the rotations checked
    (negative, but not the minimum over all, where one failed).  κ is then not computed.
    """
    position = home_pose(design)[0] + grid.points(*bounds)
    if len(rotations) == 1:
        return pose_measures(design, position, rotations[0], with_condition, limits)
    worst = np.full(len(position), np.inf)
    alive, passing = np.arange(len(position)), np.arange(len(position))
    for rotation in rotations:
        theta, _, gamma = inverse_kinematics_masked(design, position[alive], rotation)
        worst[alive] = np.minimum(worst[alive], gamma.min(axis=1))
        reach = worst[alive] >= 0.0
        if limits is not None:
            inside = np.isin(alive, passing) & reach
            admitted = np.zeros(len(alive), dtype=bool)
            if np.any(inside):
                rotation_n = np.broadcast_to(rotation, (int(inside.sum()), 3, 3))
                admitted[inside] = admissible(limit_margins(design, limits, position[alive][inside], rotation_n,
                                                            theta[inside]))
            passing = alive[admitted]
        alive = alive[reach]
    result = {"min_gamma_m2": worst, "reachable": worst >= 0.0}
    if limits is not None:
        result["admissible"] = np.isin(np.arange(len(position)), passing)
    return result


def orientation_chunk(design: Design, position_m: np.ndarray, grid: Grid, bounds: tuple[int, int],
                      with_condition: bool = True, limits: JointLimits | None = None) -> dict[str, np.ndarray]:
    """Measures of the rpy ``grid`` points[start:stop] at the world position ``position_m``."""
    angles = grid.points(*bounds)
    rotation = rpy(angles[:, 0], angles[:, 1], angles[:, 2])
    return pose_measures(design, np.broadcast_to(position_m, (len(angles), 3)), rotation, with_condition, limits)


@functools.lru_cache(maxsize=4)
def _exact_model(design: Design) -> ExactModel:
    return ExactModel(design)


def torque_chunk(design: Design, poses: tuple[np.ndarray, np.ndarray]) -> dict[str, np.ndarray]:
    """Peak static holding torque max_i |τ_i| [N·m] and peak static joint loads of each pose (exact model).

    The loads at rest (:func:`rss6_pin.dynamics.loads.static_loads`: gravity and payload) give the holding torques
    (their motor torques) and, per quantity of :data:`rss6_pin.dynamics.loads.PEAK_QUANTITIES`, the largest over the six
    legs (``peak_<quantity>``).  NaN where the pose is out of reach or the exact model cannot assemble it.
    """
    position, rotation = poses
    _, ok, _ = inverse_kinematics_masked(design, position, rotation)
    out = {f"peak_{name}": np.full(len(position), np.nan) for name in PEAK_QUANTITIES}
    model = _exact_model(design)
    for k in np.flatnonzero(np.all(ok, axis=1)):
        try:
            magnitudes = load_magnitudes(static_loads(model, position[k], rotation[k]))
        except Rss6Error:
            continue
        for name, value in magnitudes.items():
            out[f"peak_{name}"][k] = np.max(value)
    return {"peak_torque_nm": out["peak_motor_torque_nm"], **out}


# ----------------------------------------------------------------------------- grids
def tilt_cone(tilt_rad: float, rings: int, azimuths: int) -> np.ndarray:
    """Rotations of a tilt cone: the identity and ``rings`` × ``azimuths`` tilts, shape (M, 3, 3)."""
    if tilt_rad == 0.0:
        return np.eye(3)[None]
    beta = tilt_rad * np.arange(1, rings + 1) / rings
    phi = 2 * np.pi * np.arange(azimuths) / azimuths
    b, f = np.meshgrid(beta, phi, indexing="ij")
    axes = np.stack([-np.sin(f.ravel()), np.cos(f.ravel()), np.zeros(b.size)], axis=1) * b.ravel()[:, None]
    return np.concatenate([np.eye(3)[None], exp_so3(axes)])


def located_grid(field: str, reachable, search: Grid, step: float) -> Grid:
    """The grid of ``step`` over the bounding box of the reachable points of ``search``, widened by two of its steps.

    The reachable set reaches up to a search step beyond the last reachable search point, and at 1 mm it does
    (up to 3.6 mm beyond, for the paper's design); one step more keeps the fine grid from touching it, where a grid
    that touches it is swept again, grown (:func:`grown`).

    ``reachable(points) -> bool array`` tests points of the search grid.

    Raises
    ------
    InvalidInputError
        If no point of the search grid is reachable.
    """
    points = search.points()
    good = points[reachable(points)]
    if not len(good):
        raise InvalidInputError(field, search.to_dict(), "holds no reachable pose")
    widen = 2.0 * np.asarray(search.step)
    last = np.asarray(search.lo) + np.asarray(search.step) * (np.asarray(search.counts) - 1)
    lo = np.maximum(good.min(axis=0) - widen, np.asarray(search.lo))
    hi = np.minimum(good.max(axis=0) + widen, last)
    # Align the fine grid on the search grid's origin so that refining it nests the grids.
    lo = np.asarray(search.lo) + np.floor((lo - np.asarray(search.lo)) / step + 1e-9) * step
    return Grid.over(field, np.stack([lo, hi], axis=1), step)


def position_search_grid(design: Design, step: float) -> Grid:
    """Offsets from home that hold every reachable position: |B_i − O_i| ≤ l1 + l2 bounds each axis."""
    reach = design.l1 + design.l2
    return Grid.over("position search box", [[-reach, reach], [-reach, reach], [-design.z_home, reach]], step)


def orientation_search_grid(step: float) -> Grid:
    return Grid.over("orientation search box", [[-np.pi / 2, np.pi / 2]] * 2 + [[-np.pi, np.pi]], step)


def position_grid(design: Design, rotation: np.ndarray, settings: WorkspaceSettings) -> Grid:
    """The fine position grid (offsets from home [m]) over the workspace at ``rotation``."""
    search = position_search_grid(design, settings.search_resolution_m)
    check_memory("position search grid", search.size, BYTES_PER_POINT)
    home = home_pose(design)[0]

    def reachable(offsets):
        return np.all(inverse_kinematics_masked(design, home + offsets, rotation)[1], axis=1)

    grid = located_grid("position workspace", reachable, search, settings.resolution_m)
    check_memory("position grid (resolution_m)", grid.size, BYTES_PER_POINT)
    return grid


def orientation_grid(design: Design, position_m: np.ndarray, settings: WorkspaceSettings) -> Grid:
    """The fine rpy grid [rad] over the orientation workspace at ``position_m``."""
    search = orientation_search_grid(settings.orientation_search_step_rad)
    check_memory("orientation search grid", search.size, BYTES_PER_POINT)

    def reachable(angles):
        rotation = rpy(angles[:, 0], angles[:, 1], angles[:, 2])
        return np.all(inverse_kinematics_masked(design, np.broadcast_to(position_m, (len(angles), 3)),
                                                rotation)[1], axis=1)

    grid = located_grid("orientation workspace", reachable, search, settings.orientation_step_rad)
    check_memory("orientation grid (orientation_step_rad)", grid.size, BYTES_PER_POINT)
    return grid


def sub_grid(grid: Grid, step: float) -> tuple[Grid, np.ndarray]:
    """Every s-th point of ``grid`` per axis (s = round(step / grid step) ≥ 1) and the strides s."""
    stride = np.maximum(1, np.round(np.asarray(step) / np.asarray(grid.step))).astype(int)
    counts = (np.asarray(grid.counts) - 1) // stride + 1
    return Grid(grid.lo, tuple((np.asarray(grid.step) * stride).tolist()), tuple(int(c) for c in counts)), stride


# ----------------------------------------------------------------------------- measures
#: Grid points handled at once by the measures and the Parquet writer (bounded memory on large grids).
BLOCK = 1_000_000


def workspace_measures(grid: Grid, reachable: np.ndarray, data: Mapping[str, np.ndarray], usable: np.ndarray,
                       unit: str) -> dict:
    """Volume, bounding box and GCI of a swept grid, and the largest ball and cube around 0 wholly usable.

    The ball radius is the distance from the origin of the grid coordinates (home) to the nearest grid
    point that is not usable (so exact to the grid step); the cube is axis-aligned, centred there, and
    its half-width is the nearest such point in the ∞-norm.
    """
    cell = float(np.prod(grid.step))
    cube = reachable.reshape(grid.counts)
    box = []
    for axis in range(len(grid.counts)):
        present = np.flatnonzero(np.any(cube, axis=tuple(a for a in range(cube.ndim) if a != axis)))
        box.append([float(grid.axis(axis)[present[0]]), float(grid.axis(axis)[present[-1]])] if present.size else None)
    ball, half_width = math.inf, math.inf
    for start, stop in chunk_bounds(grid.size, BLOCK):
        outside = grid.points(start, stop)[~usable[start:stop]]
        if len(outside):
            ball = min(ball, float(np.linalg.norm(outside, axis=1).min()))
            half_width = min(half_width, float(np.abs(outside).max(axis=1).min()))
    result = {
        f"volume_{unit}": float(np.count_nonzero(reachable) * cell),
        f"usable_volume_{unit}": float(np.count_nonzero(usable) * cell),
        "grid": grid.to_dict(),
        "points": int(grid.size),
        "reachable_points": int(np.count_nonzero(reachable)),
        "bounding_box": box if box[0] is not None else None,
        f"largest_ball_radius_{unit[:-1]}": None if math.isinf(ball) else ball,
        f"largest_cube_half_width_{unit[:-1]}": None if math.isinf(half_width) else half_width,
    }
    if "condition" in data and np.any(reachable):
        kappa = data["condition"][reachable]
        result["gci"] = float(np.mean(1.0 / kappa))
        result["condition_min"] = float(kappa.min())
        result["condition_max"] = float(kappa.max())
    return result


def nearest_sample(grid: Grid, sub: Grid, stride: np.ndarray, values: np.ndarray) -> np.ndarray:
    """For each point of ``grid``, the value of the nearest point of its sub-grid ``sub``."""
    result = np.empty(grid.size)
    for start, stop in chunk_bounds(grid.size, BLOCK):
        index = np.stack(np.unravel_index(np.arange(start, stop), grid.counts), axis=1)
        nearest = np.minimum(np.round(index / stride).astype(int), np.asarray(sub.counts) - 1)
        result[start:stop] = values[np.ravel_multi_index(tuple(nearest.T), sub.counts)]
    return result


def usable_mask(grid: Grid, reachable: np.ndarray, data: Mapping[str, np.ndarray], settings: WorkspaceSettings,
                torque: tuple[Grid, np.ndarray, np.ndarray] | None) -> np.ndarray:
    """``reachable``, κ ≤ condition_limit and (nearest torque sample) ≤ torque_limit_nm, as asked."""
    usable = reachable.copy()
    if settings.condition_limit is not None:
        usable &= data["condition"] <= settings.condition_limit
    if settings.torque_limit_nm is not None and torque is not None:
        sub, stride, peak = torque
        with np.errstate(invalid="ignore"):
            usable &= nearest_sample(grid, sub, stride, peak) <= settings.torque_limit_nm
    return usable


# ----------------------------------------------------------------------------- sweeps
#: The per-pose arrays a sweep's parent holds when its chunks stay on disk: the masks its connected components and
#: faces need; κ and the margins are read back from the chunks when a step of the summary asks (bounded memory).
MASKS = ("reachable", "admissible")


def _pose_sweep(task, grid: Grid, directory: Path, fingerprint: dict, executor: Executor, label: str,
                kept: Sequence[str] | None) -> Columns:
    bounds = chunk_bounds(grid.size, POSES_PER_CHUNK)
    return Columns(run_sweep(task, bounds, directory, {**fingerprint, "grid": grid.to_dict()}, executor, label, kept),
                   bounds)


def _torque_sweep(design: Design, position: np.ndarray, rotation: np.ndarray, directory: Path,
                  fingerprint: dict, executor: Executor, label: str) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    chunks = [(position[a:b], rotation[a:b]) for a, b in chunk_bounds(len(position), TORQUE_POSES_PER_CHUNK)]
    run = run_sweep(functools.partial(torque_chunk, design), chunks, directory,
                    {**fingerprint, "poses": len(position)}, executor, label)
    joined = run.concatenated()
    return joined["peak_torque_nm"], {name: joined[f"peak_{name}"] for name in PEAK_QUANTITIES}


#: Positions per chunk of the capability sweep (each scans about 900 orientations).
CAPABILITY_POSITIONS_PER_CHUNK = 250


def _capability_sweep(design: Design, rotation: np.ndarray, settings: WorkspaceSettings, position: np.ndarray,
                      directory: Path, fingerprint: dict, executor: Executor) -> dict[str, np.ndarray]:
    """The :mod:`.capability` maps of the sub-grid ``position`` (N, 3) at ``rotation``."""
    chunks = [position[a:b] for a, b in chunk_bounds(len(position), CAPABILITY_POSITIONS_PER_CHUNK)]
    task = functools.partial(capability.capability_chunk, design, settings.limits, rotation)
    return run_sweep(task, chunks, directory, {**fingerprint, "positions": len(position)}, executor,
                     "position capability").concatenated()


def capability_measures(design: Design, rotation: np.ndarray, settings: WorkspaceSettings, grid: Grid,
                        sub: tuple[Grid, np.ndarray], component: np.ndarray, maps: dict[str, np.ndarray]) -> dict:
    """The capability maps' figures (SI): their values at home (computed there) and their range over the points of
    the sub-grid ``sub`` (its grid and strides) that lie in the workspace."""
    sub_grid_, stride = sub
    inside = component.reshape(grid.counts)[tuple(slice(None, None, int(s)) for s in stride)].ravel()
    home = capability.capability_chunk(design, settings.limits, rotation, home_pose(design)[0][None])
    result = {"grid": sub_grid_.to_dict(), "angle_step_rad": capability.ANGLE_STEP_RAD,
              "azimuths": capability.AZIMUTHS, "points": int(np.count_nonzero(inside))}
    for name in capability.COLUMNS:
        values = maps[name][inside & np.isfinite(maps[name])]
        result[name] = {"at_home": float(home[name][0]) if np.isfinite(home[name][0]) else None,
                        "range": [float(values.min()), float(values.max())] if values.size else None}
    return result


def _torque_measures(peak: np.ndarray, loads: dict[str, np.ndarray], settings: WorkspaceSettings,
                     sub: Grid) -> dict:
    finite = peak[np.isfinite(peak)]
    return {
        "peak_static_joint_loads": {f"{name}": float(np.nanmax(value)) if np.isfinite(value).any() else None
                                    for name, value in loads.items()},
        "torque_grid": sub.to_dict(),
        "torque_points": int(finite.size),
        "peak_holding_torque_nm": float(finite.max()) if finite.size else None,
        "motor_limit_nm": settings.motor_limit_nm,
        "fraction_under_motor_limit": float(np.mean(finite <= settings.motor_limit_nm)) if finite.size else None,
        "torque_note": "exact model, gravity and payload at rest, on a sub-grid of the torque step; "
                       "NaN where out of reach or not assembled",
    }


#: How many times the position grid may grow before the sweep reports that its faces are still not clear.
MAX_GROWTH = 3


def faces_touched(grid: Grid, mask: np.ndarray) -> list[tuple[int, int]]:
    """(axis, side) of each face of ``grid`` that holds a True point of ``mask`` (side −1: low, +1: high)."""
    cube = mask.reshape(grid.counts)
    touched = []
    for axis in range(cube.ndim):
        for side, index in ((-1, 0), (1, cube.shape[axis] - 1)):
            if np.take(cube, index, axis=axis).any():
                touched.append((axis, side))
    return touched


def grown(grid: Grid, faces: list[tuple[int, int]], by: float) -> Grid:
    """``grid`` extended by ``by`` (whole steps) beyond each of ``faces``, on the same lattice."""
    lo, counts, step = np.asarray(grid.lo, dtype=float), np.asarray(grid.counts), np.asarray(grid.step)
    extra = np.ceil(by / step).astype(int)
    for axis, side in faces:
        counts[axis] += extra[axis]
        if side < 0:
            lo[axis] -= extra[axis] * step[axis]
    return Grid(tuple(lo.tolist()), grid.step, tuple(int(c) for c in counts))


def home_component(grid: Grid, admissible: np.ndarray) -> tuple[np.ndarray, int, int]:
    """The admissible grid points 6-connected to the grid coordinates' origin (home), flat (N,), with the count
    of the other connected islands and of their points (``scipy.ndimage.label``).

    Raises
    ------
    InvalidInputError
        If the grid point nearest the origin is not admissible.
    """
    cube = admissible.reshape(grid.counts)
    labels, count = ndimage.label(cube, structure=ndimage.generate_binary_structure(cube.ndim, 1))
    origin = np.round(-np.asarray(grid.lo) / np.asarray(grid.step)).astype(int)
    if np.any(origin < 0) or np.any(origin >= np.asarray(grid.counts)) or labels[tuple(origin)] == 0:
        raise InvalidInputError("home", np.asarray(grid.lo).tolist(),
                                "the grid point at home is not admissible: no workspace holds it")
    component = labels == labels[tuple(origin)]
    return component.ravel(), int(count - 1), int(np.count_nonzero(cube) - np.count_nonzero(component))


def _sweep_growing(design: Design, rotation: np.ndarray, settings: WorkspaceSettings, out: Path,
                   base: dict, executor: Executor, kept: Sequence[str] | None) -> tuple[Grid, Columns, bool]:
    """The position sweep on a grid that grows until no reachable pose lies on its faces."""
    grid = position_grid(design, rotation, settings)
    for attempt in range(MAX_GROWTH + 1):
        task = functools.partial(position_chunk, design, rotation[None], grid, limits=settings.limits)
        name = "position" if attempt == 0 else f"position-grown-{attempt}"
        data = _pose_sweep(task, grid, out / "chunks" / name, base, executor, "position workspace", kept)
        faces = faces_touched(grid, data["reachable"])
        if not faces:
            return grid, data, True
        if attempt < MAX_GROWTH:
            grid = grown(grid, faces, max(settings.search_resolution_m, 10 * settings.resolution_m))
            check_memory("position grid (resolution_m)", grid.size, BYTES_PER_POINT)
    return grid, data, False


def _limits_key(limits: JointLimits | None) -> dict | None:
    return None if limits is None else {k: (None if v is None else np.asarray(v).tolist())
                                        for k, v in dataclasses.asdict(limits).items()}


def sweep_position(design: Design, settings: WorkspaceSettings, out: Path, executor: Executor,
                   kept: Sequence[str] | None = None) -> dict:
    """The constant-orientation position workspace; returns its summary and its arrays (``kept``: as
    :func:`~rss6_pin.analysis.sweeps.chunks.run_sweep`)."""
    rotation = rpy(*settings.rotation_rpy_rad)
    base = {"design": design_fields(design), "rotation_rpy_rad": list(settings.rotation_rpy_rad),
            "limits": _limits_key(settings.limits)}
    grid, data, faces_clear = _sweep_growing(design, rotation, settings, out, base, executor, kept)
    admissible = data.get("admissible", data["reachable"])
    component, islands, island_points = home_component(grid, admissible)
    data["workspace"] = component
    sub, stride = sub_grid(grid, settings.torque_resolution_m)
    position = home_pose(design)[0] + sub.points()
    peak, loads = _torque_sweep(design, position, np.broadcast_to(rotation, (len(position), 3, 3)),
                                out / "chunks" / "position_torque", {**base, "grid": sub.to_dict()}, executor,
                                "position holding torque")
    fine, fine_stride = sub_grid(grid, settings.capability_resolution_m)
    maps = _capability_sweep(design, rotation, settings, home_pose(design)[0] + fine.points(),
                             out / "chunks" / "position_capability", {**base, "grid": fine.to_dict()}, executor)
    usable = usable_mask(grid, component, data, settings, (sub, stride, peak))
    summary = {"rotation_rpy_rad": list(settings.rotation_rpy_rad), "resolution_m": settings.resolution_m,
               **position_measures(design, grid, data, usable, rotation, settings, executor),
               "islands": islands, "island_volume_m3": island_points * float(np.prod(grid.step)),
               "grid_faces_clear": faces_clear, **_torque_measures(peak, loads, settings, sub),
               "capability": capability_measures(design, rotation, settings, grid, (fine, fine_stride), component,
                                                 maps)}
    return {"summary": summary, "grid": grid, "data": data, "torque": (sub, stride, peak), "usable": usable,
            "capability": (fine, maps), "home_m": home_pose(design)[0]}


def position_measures(design: Design, grid: Grid, data: Mapping[str, np.ndarray], usable: np.ndarray,
                      rotation: np.ndarray, settings: WorkspaceSettings, executor: Executor | None = None) -> dict:
    """The position workspace's figures (SI): volumes with and without each limit, boxes relative to home and
    absolute, κ over the workspace, the ranges through home and the inscribed ball and cube (exact boundary)."""
    cell, home = float(np.prod(grid.step)), home_pose(design)[0]
    component = data["workspace"]
    box = _bounding_box(grid, component)
    kappa = data["condition"][component]
    result = {
        "volume_m3": float(np.count_nonzero(component) * cell),
        "reachable_volume_m3": float(np.count_nonzero(data["reachable"]) * cell),
        "usable_volume_m3": float(np.count_nonzero(usable) * cell),
        "bounding_box_m": (box + home[:, None]).tolist(),
        "bounding_box_from_home_m": box.tolist(),
        "grid": grid.to_dict(), "points": int(grid.size),
        "reachable_points": int(np.count_nonzero(data["reachable"])),
        "workspace_points": int(np.count_nonzero(component)),
        "gci": float(np.mean(1.0 / kappa)), "condition_min": float(kappa.min()),
        "condition_max": float(kappa.max()),
    }
    if settings.limits is not None:
        result["volume_without_limit_m3"] = _volumes_without_each_limit(grid, data, cell)
    result.update(_exact_figures(design, rotation, settings, executor))
    return result


def _bounding_box(grid: Grid, mask: np.ndarray) -> np.ndarray:
    """[[lo, hi] per axis] of the True points of ``mask`` in grid coordinates, (3, 2)."""
    cube = mask.reshape(grid.counts)
    box = []
    for axis in range(3):
        present = np.flatnonzero(np.any(cube, axis=tuple(a for a in range(3) if a != axis)))
        box.append([float(grid.axis(axis)[present[0]]), float(grid.axis(axis)[present[-1]])])
    return np.asarray(box)


def _volumes_without_each_limit(grid: Grid, data: Mapping[str, np.ndarray], cell: float) -> dict[str, float]:
    """Per limit, the volume of home's component with every other limit kept and that one dropped [m³]."""
    volumes = {}
    with np.errstate(invalid="ignore"):
        passes = {name: data[name] > 0.0 for name in MARGIN_COLUMNS}
        for name in MARGIN_COLUMNS:
            others = np.logical_and.reduce([passes[n] for n in MARGIN_COLUMNS if n != name])
            component, _, _ = home_component(grid, data["reachable"] & others)
            volumes[name.removeprefix("margin_").removesuffix("_rad").removesuffix("_m")] = float(
                np.count_nonzero(component) * cell)
    return volumes


def exact_figure(design: Design, rotation: np.ndarray, limits: JointLimits | None, name: str):
    """One figure of the exact boundary (rays, bisection: :mod:`rss6_pin.kinematics.boundary`) at home: ``"ranges"``
    through it, the ``"ball"`` or ``"cube"`` around it, or the ``"largest_ball"`` or ``"largest_cube"`` anywhere."""
    home = home_pose(design)[0]
    if name == "ranges":
        return boundary.ranges(design, home, rotation, limits)
    if name in ("ball", "cube"):
        return (boundary.inscribed_ball if name == "ball" else boundary.inscribed_cube)(design, home, rotation, limits)
    return boundary.largest_inscribed(design, name.removeprefix("largest_"), rotation, limits)


def _exact_figures(design: Design, rotation: np.ndarray, settings: WorkspaceSettings, executor: Executor) -> dict:
    """The ranges through home and the inscribed ball and cube, from the exact boundary, each a task of
    ``executor`` (the searches anywhere take seconds each)."""
    names = ["ranges", "ball", "cube"] + (["largest_ball", "largest_cube"] if settings.inscribed_anywhere else [])
    found = {}
    (executor or LOCAL).map(functools.partial(exact_figure, design, rotation, settings.limits), names,
                             lambda k, value: found.__setitem__(names[k], value), "exact boundary")
    ranges, ball, cube = found["ranges"], found["ball"], found["cube"]
    result = {
        "ranges_through_home": {name: list(value) for name, value in zip(ranges._fields, ranges, strict=True)},
        "ball_around_home": {"radius_m": ball.size_m, "nearest_direction": ball.nearest_direction.tolist()},
        "cube_around_home": {"half_width_m": cube.size_m, "nearest_direction": cube.nearest_direction.tolist()},
    }
    for kind, size in (("ball", "radius_m"), ("cube", "half_width_m")):
        if f"largest_{kind}" in found:
            best = found[f"largest_{kind}"]
            result[f"largest_{kind}"] = {size: best.size_m, "centre_m": best.centre_m.tolist(),
                                         "nearest_direction": best.nearest_direction.tolist()}
    return result


def sweep_orientation(design: Design, settings: WorkspaceSettings, out: Path, executor: Executor,
                      kept: Sequence[str] | None = None) -> dict:
    """The orientation workspace at a position; returns its summary and its arrays."""
    position = home_pose(design)[0] if settings.orientation_position_m is None else (
        np.asarray(settings.orientation_position_m, dtype=float))
    grid = orientation_grid(design, position, settings)
    base = {"design": design_fields(design), "position_m": position.tolist(), "limits": _limits_key(settings.limits)}
    task = functools.partial(orientation_chunk, design, position, grid, limits=settings.limits)
    data = _pose_sweep(task, grid, out / "chunks" / "orientation", base, executor, "orientation workspace", kept)
    data["workspace"], islands, _ = home_component(grid, data.get("admissible", data["reachable"]))
    sub, stride = sub_grid(grid, settings.torque_step_rad)
    angles = sub.points()
    peak, loads = _torque_sweep(design, np.broadcast_to(position, (len(angles), 3)),
                                rpy(angles[:, 0], angles[:, 1], angles[:, 2]), out / "chunks" / "orientation_torque",
                                {**base, "grid": sub.to_dict()}, executor, "orientation holding torque")
    usable = usable_mask(grid, data["workspace"], data, settings, (sub, stride, peak))
    measures = workspace_measures(grid, data["workspace"], data, usable, "rad3")
    measures["reachable_volume_rad3"] = float(np.count_nonzero(data["reachable"]) * np.prod(grid.step))
    measures["islands"] = islands
    box = measures.pop("bounding_box")
    summary = {"position_m": position.tolist(), "volume_rad3": measures.pop("volume_rad3"),
               "resolution_rad": settings.orientation_step_rad, "bounding_box_rpy_rad": box,
               "gci": measures.pop("gci", None), **measures, **_torque_measures(peak, loads, settings, sub),
               "note": "volume in rad³ of roll-pitch-yaw coordinates (R = Rz(yaw) Ry(pitch) Rx(roll)); "
                       "ball and cube around zero rotation, on the grid; the workspace is the admissible "
                       "component that holds zero rotation"}
    return {"summary": summary, "grid": grid, "data": data, "torque": (sub, stride, peak), "usable": usable}


def sweep_dexterous(design: Design, settings: WorkspaceSettings, out: Path, executor: Executor,
                     kept: Sequence[str] | None = None) -> dict:
    """The dexterous workspace over the tilt cone; returns its summary and its arrays."""
    rotations = tilt_cone(settings.tilt_rad, settings.cone_rings, settings.cone_azimuths)
    grid = position_grid(design, np.eye(3), dataclasses.replace(settings, resolution_m=settings.dexterous_resolution_m))
    base = {"design": design_fields(design), "tilt_rad": settings.tilt_rad, "rings": settings.cone_rings,
            "azimuths": settings.cone_azimuths, "limits": _limits_key(settings.limits)}
    data = _pose_sweep(functools.partial(position_chunk, design, rotations, grid, limits=settings.limits), grid,
                       out / "chunks" / "dexterous", base, executor, "dexterous workspace", kept)
    admitted = data.get("admissible", data["reachable"])
    measures = workspace_measures(grid, admitted, data, admitted, "m3")
    box = measures.pop("bounding_box")
    home = home_pose(design)[0]
    summary = {"tilt_rad": settings.tilt_rad, "orientations_checked": len(rotations),
               "volume_m3": measures.pop("volume_m3"),
               "reachable_volume_m3": float(np.count_nonzero(data["reachable"]) * np.prod(grid.step)),
               "resolution_m": settings.dexterous_resolution_m,
               "bounding_box_m": None if box is None else (np.asarray(box) + home[:, None]).tolist(), **measures}
    return {"summary": summary, "grid": grid, "data": data}


#: The position workspace's boundary, for CAD (:mod:`~rss6_pin.analysis.sweeps.mesh`, millimetres).
MESH_FILES = ("workspace.stl", "workspace.ply")


def _write_meshes(out: Path, design: Design, position: dict) -> float:
    """Write the position workspace's boundary mesh as STL and PLY; returns its volume [m³]."""
    grid = position["grid"]
    mesh = boundary_mesh(position["data"]["workspace"].reshape(grid.counts),
                         home_pose(design)[0] + np.asarray(grid.lo), grid.step)
    for name in MESH_FILES:
        write_mesh(mesh, out / name)
    return float(mesh.volume)



@dataclass(frozen=True)
class WorkspaceSummary:
    """What :func:`run_workspace` wrote into ``folder`` and its headline numbers (SI; GCI None without a pose).

    ``record`` is the content of ``summary.json``.
    """

    folder: Path
    files: tuple[str, ...]
    position_volume_m3: float
    position_gci: float | None
    orientation_volume_rad3: float
    orientation_gci: float | None
    dexterous_volume_m3: float
    record: dict = field(metadata=NOT_IN_JSON)


@dataclass(frozen=True, eq=False)  # holds arrays
class Workspace:
    """The three workspaces of a design, in memory (SI): what :func:`run_workspace` writes out.

    Attributes
    ----------
    summary : dict
        The figures of ``summary.json``: ``position_workspace``, ``orientation_workspace`` and
        ``dexterous_workspace``.
    position, orientation, dexterous : dict
        Each sweep's grid (``"grid"``) and per-pose arrays (``"data"``, a
        :class:`~rss6_pin.analysis.sweeps.chunks.Columns`: ``reachable``, ``min_gamma_m2``, ``condition``, the
        limits' margins, ``admissible``, ``workspace``); with a ``chunks`` folder, all but the masks are read from
        its chunk files when asked, and stay readable while it exists.
    """

    design: Design
    settings: WorkspaceSettings
    summary: dict
    position: dict
    orientation: dict
    dexterous: dict

    def points(self) -> pd.DataFrame:
        """Every pose of the position and orientation grids, one row each, the columns of ``points.parquet``."""
        from .outputs import workspace_point_tables  # lazy: pyarrow

        return pa.concat_tables(workspace_point_tables(self.design, self.settings, self.position,
                                                       self.orientation)).to_pandas()


def workspace(design: Design | None = None, settings: WorkspaceSettings = FULL, executor: Executor | None = None,
              chunks: str | os.PathLike | None = None) -> Workspace:
    """Sweep the position, orientation and dexterous workspaces of ``design`` and return them in memory.

    ``chunks`` is the folder that keeps finished chunks so that a rerun resumes (default: a temporary one,
    removed on return, and every per-pose array held in memory). With it, the parent holds only the masks
    (:data:`MASKS`, a few bytes a pose) and reads κ and the margins back from the chunks when a step needs them.

    Examples
    --------
    >>> import dataclasses
    >>> from rss6_pin import Design
    >>> from rss6_pin.analysis.sweeps.workspace import QUICK, workspace
    >>> wider = dataclasses.replace(Design.paper(), r_p=0.16)
    >>> found = workspace(wider, QUICK)                              # doctest: +SKIP
    >>> found.summary["position_workspace"]["volume_m3"] * 1e3       # litres  # doctest: +SKIP
    >>> found.points().query("in_workspace").shape                   # doctest: +SKIP
    """
    design = design or Design.paper()
    with chunks_folder(chunks) as folder:
        kept = None if chunks is None else MASKS
        position = sweep_position(design, settings, folder, executor, kept)
        orientation = sweep_orientation(design, settings, folder, executor, kept)
        dexterous = sweep_dexterous(design, settings, folder, executor, kept)
    summary = {"position_workspace": position["summary"], "orientation_workspace": orientation["summary"],
               "dexterous_workspace": dexterous["summary"]}
    return Workspace(design, settings, summary, position, orientation, dexterous)


def run_workspace(out: str | os.PathLike, design: Design | None = None, settings: WorkspaceSettings = FULL,
                  executor: Executor | None = None) -> WorkspaceSummary:
    """Sweep the three workspaces (:func:`workspace`) and write DIR/summary.json, DIR/points.parquet,
    DIR/capability.parquet, the boundary mesh, the PNG slices and the report (report.md, report.html, index.html:
    :mod:`.pages`).

    ``executor`` runs the chunks (default: :data:`~rss6_pin.analysis.executor.LOCAL`); DIR/chunks keeps them
    until the run finishes (``settings.keep_chunks`` keeps them after).
    """
    from .outputs import write_capability_table, write_workspace_figures, write_workspace_points  # lazy: plots
    from .pages import workspace_report, write_report

    design = design or Design.paper()
    out = claim_output_folder(out, JOB)
    started = time.perf_counter()
    found = workspace(design, settings, executor, out)
    position, orientation, dexterous = found.position, found.orientation, found.dexterous
    with output_set(out, JOB, kept=("chunks",)) as staging:
        write_workspace_points(staging / "points.parquet", design, settings, position, orientation)
        write_capability_table(staging / "capability.parquet", position)
        position["summary"]["mesh_volume_m3"] = _write_meshes(staging, design, position)
        figures = write_workspace_figures(staging, position, orientation)
        summary = {"position_workspace": position["summary"], "orientation_workspace": orientation["summary"],
                   "dexterous_workspace": dexterous["summary"],
                   "settings": {k: v for k, v in dataclasses.asdict(settings).items()},
                   "figures": [p.name for p in figures], "runtime_s": time.perf_counter() - started}
        write_json_atomic(staging / "summary.json", summary)
        data = ("summary.json", "points.parquet", "capability.parquet", *MESH_FILES)
        pages = write_report(staging, workspace_report(summary, design), design, data)
    if not settings.keep_chunks:
        shutil.rmtree(out / "chunks", ignore_errors=True)
    files = (*data, *summary["figures"], *pages)
    return WorkspaceSummary(
        out, files,
        position["summary"]["volume_m3"], position["summary"]["gci"], orientation["summary"]["volume_rad3"],
        orientation["summary"]["gci"], dexterous["summary"]["volume_m3"], summary)
