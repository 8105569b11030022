"""Files of the sweeps: Parquet tables written atomically, and PNG slices of gridded values.

Tables go through pyarrow in row groups of :data:`ROWS_PER_GROUP` points, one group at a time, read from the
sweep's chunks where its parent does not hold them (a grid of millions of points is never held as one table), to
a temporary sibling that is renamed when complete.  Figures are rendered by the reports' back-end
(:mod:`rss6_pin.analysis.figures`, 150 dpi) and written atomically, lengths in mm
and angles in degrees.  A sweep claims its folder before its first chunk (:func:`rss6_pin.files.claim_output_folder`)
and writes these files into the staging folder of :func:`rss6_pin.files.output_set`, which replaces its previous set
as one (its chunks stay where they are).
"""

from __future__ import annotations

import itertools
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from scipy import ndimage

from rss6_pin.analysis.figures import DPI, png_bytes
from rss6_pin.design import Design
from rss6_pin.errors import OutputError
from rss6_pin.files import write_bytes_atomic
from rss6_pin.kinematics.position import home_pose

from .capability import LABELS
from .chunks import Columns
from .grid import Grid

#: Rows per row group of points.parquet.
ROWS_PER_GROUP = 1_000_000


def write_parquet_atomic(path: Path, tables: Iterable[pa.Table]) -> Path:
    """Write the row groups ``tables`` (one schema) to ``path`` through a temporary sibling and a rename.

    Raises
    ------
    OutputError
        If ``tables`` yields no row group (nothing is written).
    """
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    writer = None
    try:
        for table in tables:
            writer = writer or pq.ParquetWriter(tmp, table.schema)
            writer.write_table(table)
        if writer is None:
            raise OutputError(str(path), "no rows", "a Parquet file needs at least one row group")
        writer.close()
        writer = None
        os.replace(tmp, path)
    finally:
        if writer is not None:
            writer.close()
        tmp.unlink(missing_ok=True)
    return path


POINT_COLUMNS = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "reachable", "min_gamma_m2",
                 "condition", "workspace", "grid_index")


#: Columns a sweep with limits adds: each limit's margin (SI, null out of reach), admissibility (reachable and
#: within every limit) and membership of the workspace (the admissible component that holds home).
LIMIT_COLUMNS = ("margin_cone_a_rad", "margin_cone_b_rad", "margin_travel_rad", "margin_coupler_clearance_m",
                 "margin_link_clearance_m", "admissible", "in_workspace")


def shell_rows(grid: Grid, data: Columns) -> np.ndarray:
    """The grid points points.parquet keeps by default, flat (N,): the admissible ones (reachable where the sweep has
    no limits) and every point 6-adjacent to one of them, the boundary's outer layer."""
    admissible = (data["admissible"] if "admissible" in data else data["reachable"]).reshape(grid.counts)
    return ndimage.binary_dilation(admissible, ndimage.generate_binary_structure(admissible.ndim, 1)).ravel()


def _point_tables(kind: str, grid: Grid, coordinates, data: Columns, all_points: bool):
    """Row groups of points.parquet; ``coordinates(points)`` maps grid points to (n, 6) [x y z roll pitch yaw].

    Each group's arrays come from ``data.rows``: read from the chunk files where the parent does not hold them.
    Without ``all_points`` only the rows of :func:`shell_rows` are written; ``grid_index`` places every row on its
    grid (the flat C-order index).
    """
    extra = [name for name in LIMIT_COLUMNS if name in data or (name == "in_workspace" and "workspace" in data)]
    kept = None if all_points else shell_rows(grid, data)
    for start in range(0, grid.size, ROWS_PER_GROUP):
        stop = min(start + ROWS_PER_GROUP, grid.size)
        rows = np.arange(start, stop) if kept is None else start + np.flatnonzero(kept[start:stop])
        if not len(rows):
            continue
        block = {name: values[rows - start] for name, values in data.rows(start, stop).items()}
        pose = coordinates(grid.points(start, stop)[rows - start])
        condition = block["condition"]
        arrays = [pa.array(pose[:, k]) for k in range(6)] + [
            pa.array(block["reachable"]), pa.array(block["min_gamma_m2"]),
            pa.array(condition, mask=np.isnan(condition)), pa.array(np.full(len(condition), kind)), pa.array(rows)]
        for name in extra:
            values = block["workspace" if name == "in_workspace" else name]
            arrays.append(pa.array(values, mask=np.isnan(values)) if values.dtype.kind == "f" else pa.array(values))
        yield pa.Table.from_arrays(arrays, names=[*POINT_COLUMNS, *extra])


def write_workspace_points(path: Path, design: Design, settings, position: dict, orientation: dict) -> Path:
    """DIR/points.parquet: a row per pose of the position and orientation grids that ``settings.all_points`` keeps
    (default: the admissible poses and their shell, :func:`shell_rows`), world frame, SI.

    ``condition`` is null where the pose is not admissible; ``workspace`` says which grid the row is of and
    ``grid_index`` where on it.
    """
    return write_parquet_atomic(path, workspace_point_tables(design, settings, position, orientation))


def workspace_point_tables(design: Design, settings, position: dict, orientation: dict):
    """The row groups of points.parquet (:func:`write_workspace_points`), as pyarrow tables; the schema's metadata
    ``rss6.grids`` (JSON) holds each grid's origin, spacing and counts (SI), the rows being in C order over it."""
    home = home_pose(design)[0]
    at = np.asarray(orientation["summary"]["position_m"])

    def position_rows(offsets):
        return np.concatenate([home + offsets, np.broadcast_to(settings.rotation_rpy_rad, offsets.shape)], axis=1)

    def orientation_rows(angles):
        return np.concatenate([np.broadcast_to(at, angles.shape), angles], axis=1)

    rows = "every grid point" if settings.all_points else "the admissible points and the points 6-adjacent to them"
    grids = {"position": {"origin_m": (home + np.asarray(position["grid"].lo)).tolist(),
                          "spacing_m": list(position["grid"].step), "counts": list(position["grid"].counts),
                          "rotation_rpy_rad": list(settings.rotation_rpy_rad), "rows": rows},
             "orientation": {"origin_rad": list(orientation["grid"].lo), "spacing_rad": list(orientation["grid"].step),
                             "counts": list(orientation["grid"].counts), "position_m": at.tolist(), "rows": rows}}
    metadata = {b"rss6.grids": json.dumps(grids).encode()}  # rows are in C order over each grid
    for table in itertools.chain(  # one row group at a time
            _point_tables("position", position["grid"], position_rows, position["data"], settings.all_points),
            _point_tables("orientation", orientation["grid"], orientation_rows, orientation["data"],
                          settings.all_points)):
        yield table.replace_schema_metadata(metadata)


# ----------------------------------------------------------------------------- slices
@dataclass(frozen=True)
class Panel:
    """One slice of a gridded value: plane axes (i, j) of the grid, the index along the third axis."""

    grid: Grid
    values: np.ndarray
    plane: tuple[int, int]
    fixed_index: int
    scale: tuple[float, float, float]
    labels: tuple[str, str, str]
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def image(self) -> np.ndarray:
        cube = self.values.reshape(self.grid.counts)
        other = 3 - sum(self.plane)
        taken = np.take(cube, self.fixed_index, axis=other)
        return taken if self.plane[0] < self.plane[1] else taken.T

    def title(self) -> str:
        other = 3 - sum(self.plane)
        value = (self.grid.lo[other] + self.fixed_index * self.grid.step[other] + self.offset[other])
        name, unit = self.labels[other].rstrip("]").split(" [")
        return f"{name} = {round(value * self.scale[other], 6):.4g} {unit}"


def plot_panels(path: Path, panels: Sequence[Panel], colour_label: str, log: bool, title: str,
                columns: int = 3) -> Path:
    """A PNG of ``panels`` sharing one colour scale (unreachable or missing values left white).

    With ``log`` the colours are log₁₀ of the values (plain tick labels: no mathtext, which is slow).
    """
    def shown(panel: Panel) -> np.ndarray:
        image = panel.image()
        if not log:
            return np.where(np.isfinite(image), image, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(np.isfinite(image) & (image > 0), np.log10(image), np.nan)

    images = [shown(p) for p in panels]
    finite = np.concatenate([image[np.isfinite(image)].ravel() for image in images])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    norm = Normalize(lo, max(hi, lo + 1e-12))
    colour_label = f"log₁₀ {colour_label}" if log else colour_label
    rows = -(-len(panels) // columns)
    width, height = 4.2 * columns + 1.2, 3.6 * rows + 0.8
    fig = Figure(figsize=(width, height), dpi=DPI)  # margins in inches, no layout engine (it is slow)
    axes = fig.subplots(rows, columns, squeeze=False)
    fig.subplots_adjust(left=0.75 / width, right=1 - 1.9 / width, bottom=0.55 / height, top=1 - 0.75 / height,
                        wspace=0.3, hspace=0.4)
    image = None
    for ax, panel, data in zip(axes.ravel(), panels, images, strict=False):
        i, j = panel.plane
        grid = panel.grid
        extent = [(grid.lo[k] + panel.offset[k] + d * grid.step[k] * (grid.counts[k] - 1)) * panel.scale[k]
                  for k in (i, j) for d in (0, 1)]
        image = ax.imshow(data.T, origin="lower", extent=extent, aspect="auto", norm=norm, cmap="viridis",
                          interpolation="nearest")
        ax.set_xlabel(panel.labels[i])
        ax.set_ylabel(panel.labels[j])
        ax.set_title(panel.title(), fontsize=9)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    fig.colorbar(image, cax=fig.add_axes((1 - 1.45 / width, 0.55 / height, 0.2 / width, 1 - 1.3 / height)),
                 label=colour_label)
    fig.suptitle(title, fontsize=10)
    return write_bytes_atomic(path, png_bytes(fig))


_XYZ_LABELS = ("x [mm]", "y [mm]", "z [mm]")
_RPY_LABELS = ("roll [deg]", "pitch [deg]", "yaw [deg]")


def _nearest_index(grid: Grid, axis: int, value: float) -> int:
    return int(np.clip(np.round((value - grid.lo[axis]) / grid.step[axis]), 0, grid.counts[axis] - 1))


def position_panels(grid: Grid, values: np.ndarray, home_m: np.ndarray, reachable_z: tuple[float, float],
                    heights: int = 4) -> list[Panel]:
    """x-y slices of a position grid at ``heights`` heights over the reachable z range, then x-z at y = home."""
    offset = tuple(float(v) for v in home_m)
    mm = (1e3,) * 3
    z_values = np.linspace(*reachable_z, heights + 2)[1:-1]
    panels = [Panel(grid, values, (0, 1), _nearest_index(grid, 2, z), mm, _XYZ_LABELS, offset) for z in z_values]
    panels.append(Panel(grid, values, (0, 2), _nearest_index(grid, 1, 0.0), mm, _XYZ_LABELS, offset))
    return panels


def workspace_panels(position: tuple[Grid, np.ndarray], orientation: tuple[Grid, np.ndarray],
                     home_m: np.ndarray, reachable_z: tuple[float, float], heights: int = 4) -> list[Panel]:
    """:func:`position_panels`, then the orientation grid's roll-pitch slice at yaw 0."""
    rpy_grid, rpy_values = orientation
    return [*position_panels(*position, home_m, reachable_z, heights),
            Panel(rpy_grid, rpy_values, (0, 1), _nearest_index(rpy_grid, 2, 0.0), (180.0 / np.pi,) * 3, _RPY_LABELS)]


#: The capability maps drawn (:mod:`.capability`, labelled by its :data:`~.capability.LABELS`): file, column.
CAPABILITY_FIGURES = (("workspace_tilt.png", "max_tilt_rad"), ("workspace_torsion.png", "max_torsion_rad"),
                      ("workspace_speed.png", "speed_gain_min_m_per_rad"),
                      ("workspace_force.png", "force_gain_min_n_per_nm"))


def write_workspace_figures(out: Path, position: dict, orientation: dict) -> list[Path]:
    """workspace_condition.png (κ on the fine grids), workspace_torque.png (peak holding torque) and the capability
    maps of :data:`CAPABILITY_FIGURES` (position workspace, on the capability sub-grid)."""
    home = position["home_m"]
    box = np.asarray(position["summary"]["bounding_box_m"])[2] - home[2]
    rot = np.degrees(position["summary"]["rotation_rpy_rad"])
    at = f"rpy = ({rot[0]:.3g}, {rot[1]:.3g}, {rot[2]:.3g})°"
    paths = []
    for name, pick, label, log in (
        ("workspace_condition.png", lambda s: (s["grid"], s["data"]["condition"]),
         "condition number κ of [J_v, J_ω / r_p]", True),
        ("workspace_torque.png", lambda s: (s["torque"][0], s["torque"][2]),
         "peak static holding torque max |τ_i| [N·m]", False),
    ):
        panels = workspace_panels(pick(position), pick(orientation), home, (box[0], box[1]))
        title = (f"Position workspace at {at} (x-y, x-z slices) "
                 "and orientation workspace at its position (roll-pitch at yaw 0); white: out of reach")
        paths.append(plot_panels(out / name, panels, label, log, title))
    sub, maps = position["capability"]
    for name, column in CAPABILITY_FIGURES:
        label, unit, factor = LABELS[column]
        panels = position_panels(sub, maps[column] * factor, home, (box[0], box[1]))
        title = (f"Position workspace at {at}: x-y and x-z slices of the {sub.step[0] * 1e3:g} mm sub-grid; "
                 "white: not admissible")
        paths.append(plot_panels(out / name, panels, f"{label} [{unit}]", False, title))
    return paths


def write_capability_table(path: Path, position: dict) -> Path:
    """DIR/capability.parquet: one row per point of the capability sub-grid, its world position and the maps of
    :mod:`.capability` (SI; null where the position is not admissible at the sweep's orientation)."""
    sub, maps = position["capability"]
    xyz = position["home_m"] + sub.points()
    columns = {"x_m": xyz[:, 0], "y_m": xyz[:, 1], "z_m": xyz[:, 2], **maps}
    table = pa.table({k: pa.array(v, mask=np.isnan(v)) if k in maps else pa.array(v) for k, v in columns.items()})
    return write_parquet_atomic(path, [table])


def write_singularity_figures(out: Path, design: Design, maps: dict, nearest: dict) -> list[Path]:
    """singularity_det_jq.png, singularity_det_jx.png, singularity_sigma_min.png over the three slices."""
    home = tuple(float(v) for v in home_pose(design)[0])
    mm, deg = (1e3,) * 3, (180.0 / np.pi,) * 3
    layout = {"xy": ((0, 1), mm, _XYZ_LABELS, home), "xz": ((0, 2), mm, _XYZ_LABELS, home),
              "rp": ((0, 1), deg, _RPY_LABELS, (0.0, 0.0, 0.0))}
    paths = []
    for key, name, label in (
        ("det_jq", "singularity_det_jq.png", "|det J_q| [m¹²] (type I: zero on the Γ_i = 0 boundary)"),
        ("det_jx", "singularity_det_jx.png", "|det J_x| [m⁹] (type II)"),
        ("sigma_min_relative", "singularity_sigma_min.png", "σ_min / σ_max of J_x,h (type II)"),
    ):
        panels = [Panel(grid, np.abs(data[key]), layout[slice_name][0], 0, *layout[slice_name][1:])
                  for slice_name, (grid, data) in maps.items()]
        distance = nearest.get("weighted_distance_m")
        where = "" if distance is None else f"; nearest type II at {distance * 1e3:.3g} mm (weighted) from home"
        title = f"Singularity measures: x-y at home height and x-z (R = I), roll-pitch at home{where}"
        paths.append(plot_panels(out / name, panels, label, True, title))
    return paths


#: How the design sweep's plot shows a metric: (label, factor from SI).
METRIC_AXES = {
    "volume_m3": ("workspace volume at R = I [L]", 1e3),
    "reachable_volume_m3": ("volume where every Γ_i ≥ 0, R = I [L]", 1e3),
    "gci": ("GCI (global conditioning index)", 1.0),
    "worst_condition": ("worst condition number of J over the task box", 1.0),
    "peak_holding_torque_nm": ("peak static holding torque over the task box [N·m]", 1.0),
    "task_box_reachable": ("task box reachable (1) or not (0)", 1.0),
    "model_error_f_max_nm": ("model-error bound max F_i [N·m]", 1.0),
}


def write_design_outputs(out: Path, table: dict[str, np.ndarray], fields: Sequence[str],
                         objectives: dict[str, str]) -> list[Path]:
    """DIR/designs.parquet (one row per design) and DIR/pareto.png (the first two objectives, in designer
    units, the Pareto set marked; colour: GCI)."""
    columns = {key: pa.array(value) for key, value in table.items()}
    parquet = write_parquet_atomic(out / "designs.parquet", [pa.table(columns)])
    ok = table["status"] == "ok"
    (x_name, x_sense), (y_name, y_sense) = list(objectives.items())[:2]
    (x_label, x_factor), (y_label, y_factor) = METRIC_AXES[x_name], METRIC_AXES[y_name]
    x, y = np.asarray(table[x_name], dtype=float) * x_factor, np.asarray(table[y_name], dtype=float) * y_factor
    fig = Figure(figsize=(7.5, 5.0), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    points = ax.scatter(x[ok], y[ok], c=table["gci"][ok], cmap="viridis", s=28, label="designs")
    fig.colorbar(points, ax=ax, label="GCI (global conditioning index)")
    front = table["pareto"]
    order = np.argsort(x[front])
    ax.plot(x[front][order], y[front][order], "k--", lw=1, marker="o", mfc="none", ms=9, label="Pareto set")
    paper = table["is_paper"]
    if np.any(paper & ok):
        ax.plot(x[paper], y[paper], marker="*", ms=16, color="tab:red", ls="none", label="the paper's design")
    ax.set_xlabel(f"{x_label} ({x_sense})")
    ax.set_ylabel(f"{y_label} ({y_sense})")
    failed = int(np.count_nonzero(~ok))
    ax.set_title(f"{int(np.count_nonzero(ok))} designs varying {', '.join(fields)}"
                 + (f"; {failed} could not be built or assembled" if failed else ""), fontsize=9)
    ax.legend(loc="best", fontsize=8)
    return [parquet, write_bytes_atomic(out / "pareto.png", png_bytes(fig))]
