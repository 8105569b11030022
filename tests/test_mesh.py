"""The workspace mesh (rss6_pin.analysis.sweeps.mesh) against closed forms and the grid it comes from.

The mesh's volume is held to the grid volume within 1 % (the issue's rule) and, for a ball, to 4/3 π R³; the
files are read back by trimesh's own loaders, in millimetres.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from rss6_pin import gamma, home_pose
from rss6_pin.analysis.sweeps.mesh import boundary_mesh, grid_volume_m3, write_mesh
from rss6_pin.errors import InvalidInputError

#: The mesh's volume against the grid's: the boundary's discretisation, about a cell's thickness over its area.
VOLUME_RTOL = 0.01


def _ball_grid(radius_m: float, spacing_m: float):
    axis = np.arange(-radius_m - 2 * spacing_m, radius_m + 2 * spacing_m, spacing_m)
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    return x**2 + y**2 + z**2 <= radius_m**2, np.full(3, axis[0]), np.full(3, spacing_m)


def test_a_ball_meshes_to_its_volume():
    mask, origin, spacing = _ball_grid(0.04, 0.001)
    mesh = boundary_mesh(mask, origin, spacing)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(grid_volume_m3(mask, spacing), rel=VOLUME_RTOL)
    assert mesh.volume == pytest.approx(4 / 3 * math.pi * 0.04**3, rel=VOLUME_RTOL)
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert np.abs(radii - 0.04).max() < 0.001  # every vertex within a cell of the sphere


def test_the_paper_workspace_meshes_to_its_grid_volume(design):
    _, r = home_pose(design)
    spacing = 0.0025  # the region's box (README: x −167…+145, y −157…+140, z 144…332 mm) with a margin
    axes = [np.arange(lo, hi, spacing) for lo, hi in ((-0.175, 0.155), (-0.165, 0.15), (0.135, 0.34))]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    mask = (gamma(design, grid, np.broadcast_to(r, (len(grid), 3, 3))).min(axis=1) >= 0).reshape(
        *(len(a) for a in axes))
    assert not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())  # inside the grid
    mesh = boundary_mesh(mask, np.array([a[0] for a in axes]), np.full(3, spacing))
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(grid_volume_m3(mask, np.full(3, spacing)), rel=VOLUME_RTOL)


def test_a_region_on_the_grid_faces_is_closed():
    mask = np.ones((5, 6, 7), dtype=bool)
    mesh = boundary_mesh(mask, np.zeros(3), np.full(3, 0.01))
    assert mesh.is_watertight
    # The iso-surface runs half a cell outside the outer nodes: a box of (n - 1 + 1) cells per axis, less the
    # corners marching cubes bevels.
    assert 0.9 * grid_volume_m3(mask, np.full(3, 0.01)) < mesh.volume <= grid_volume_m3(mask, np.full(3, 0.01))


@pytest.mark.parametrize("suffix", [".stl", ".ply"])
def test_files_are_in_millimetres_and_read_back(tmp_path, suffix):
    mask, origin, spacing = _ball_grid(0.02, 0.002)
    mesh = boundary_mesh(mask, origin, spacing)
    path = write_mesh(mesh, tmp_path / f"workspace{suffix}")
    back = trimesh.load(path, force="mesh")
    assert back.volume == pytest.approx(mesh.volume * 1e9, rel=1e-6)
    assert np.abs(back.bounds - mesh.bounds * 1000).max() < 1e-3  # mm, to float32 rounding of STL


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(InvalidInputError, match="admissible"):
        boundary_mesh(np.zeros((3, 3, 3), dtype=bool), np.zeros(3), np.ones(3))
    with pytest.raises(InvalidInputError, match="admissible"):
        boundary_mesh(np.ones((3, 3)), np.zeros(3), np.ones(3))
    with pytest.raises(InvalidInputError, match="spacing_m"):
        boundary_mesh(np.ones((3, 3, 3), dtype=bool), np.zeros(3), np.array([1.0, 0.0, 1.0]))
    mesh = boundary_mesh(np.ones((3, 3, 3), dtype=bool), np.zeros(3), np.ones(3))
    with pytest.raises(InvalidInputError, match="path"):
        write_mesh(mesh, tmp_path / "workspace.obj")
