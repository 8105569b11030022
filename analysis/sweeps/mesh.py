"""The workspace's boundary as a triangle mesh, for CAD: marching cubes on the admissible grid, STL and PLY in mm.

The admissible grid poses are a boolean field on a regular grid; the mesh is its 0.5 iso-surface (scikit-image's
``marching_cubes``), the surface half-way between admissible and inadmissible neighbours, on a field padded with
one inadmissible layer so that the mesh is closed wherever the region touches the grid's faces.  Its volume is
the grid volume (admissible nodes × cell volume) up to the boundary's discretisation, about one cell's thickness
times its area (under 1 % at 1 mm for the paper's design).  trimesh writes the files: STL (binary) and PLY, in
millimetres, the unit CAD tools assume for both.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import trimesh
from numpy.typing import ArrayLike
from skimage.measure import marching_cubes

from rss6_pin.checks import finite_array
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import write_bytes_atomic

#: The formats :func:`write_mesh` writes, by file suffix.
FORMATS = {".stl": "stl", ".ply": "ply"}


def boundary_mesh(admissible: ArrayLike, origin_m: ArrayLike, spacing_m: ArrayLike) -> trimesh.Trimesh:
    """The closed surface around the admissible nodes of a grid, vertices in the world frame [m].

    Parameters
    ----------
    admissible : ndarray of bool, shape (nx, ny, nz)
        The admissible grid poses, indexed [i, j, k] at origin + (i, j, k) * spacing.
    origin_m, spacing_m : array_like, shape (3,)
        The grid's first node and its spacing per axis [m].
    """
    mask = np.asarray(admissible)
    if mask.ndim != 3 or mask.dtype != bool:
        raise InvalidInputError("admissible", f"{mask.dtype} {mask.shape}", "must be a 3-D boolean grid")
    if not mask.any():
        raise InvalidInputError("admissible", "no admissible pose", "a mesh needs at least one admissible node")
    origin, spacing = finite_array("origin_m", origin_m), finite_array("spacing_m", spacing_m)
    if origin.shape != (3,) or spacing.shape != (3,) or not np.all(spacing > 0):
        raise InvalidInputError("spacing_m", spacing.tolist(), "origin and spacing are 3-vectors, spacing > 0")
    field = np.pad(mask.astype(np.float32), 1)  # one inadmissible layer all round: a closed surface
    vertices, faces, _, _ = marching_cubes(field, level=0.5, spacing=tuple(spacing))
    mesh = trimesh.Trimesh(vertices + origin - spacing, faces, process=True)
    mesh.fix_normals()
    return mesh


def grid_volume_m3(admissible: np.ndarray, spacing_m: ArrayLike) -> float:
    """The volume the grid assigns to its admissible nodes [m³]: their count times the cell's volume."""
    return float(np.count_nonzero(admissible) * np.prod(np.asarray(spacing_m, dtype=float)))


def write_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike) -> Path:
    """Write ``mesh`` (in m) to ``path`` in millimetres, as STL or PLY by its suffix, atomically."""
    path = Path(path)
    kind = FORMATS.get(path.suffix.lower())
    if kind is None:
        raise InvalidInputError("path", str(path), f"a mesh file ends in {' or '.join(FORMATS)}")
    in_mm = mesh.copy()
    in_mm.apply_scale(1000.0)
    return write_bytes_atomic(path, in_mm.export(file_type=kind))
