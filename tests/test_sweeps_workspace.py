"""Workspace sweeps: the non-raising IK, volumes against Monte Carlo, reachability against the single-pose IK.

References: the raising single-pose ``inverse_kinematics`` and ``gamma`` (another code path of Eqs. 3-4);
an independent Monte-Carlo volume estimate drawn with the core's ``gamma``; the condition number of the
core's ``singularity_measures`` (J assembled another way, condition by ``np.linalg.cond``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest

from rss6_pin import Design
from rss6_pin.analysis.executor import SERIAL, Executor
from rss6_pin.analysis.sweeps import workspace as ws
from rss6_pin.analysis.sweeps.grid import Grid
from rss6_pin.errors import InvalidInputError, UnreachablePoseError
from rss6_pin.kinematics.jacobian import singularity_measures
from rss6_pin.kinematics.position import gamma, home_pose, inverse_kinematics, inverse_kinematics_masked
from rss6_pin.kinematics.rotations import rpy

DESIGN = Design.paper()
HOME = home_pose(DESIGN)[0]
TWO_WORKERS = Executor(workers=2, progress=False)
#: Coarse settings for tests: every grid a few thousand points; no search of the largest ball and cube anywhere
#: (seconds each: tests/test_boundary.py checks it, test_the_searches_anywhere_reach_the_summary its wiring).
TINY = ws.WorkspaceSettings(resolution_m=0.01, search_resolution_m=0.02, orientation_step_rad=math.radians(4.0),
                            orientation_search_step_rad=math.radians(8.0), dexterous_resolution_m=0.02,
                            cone_rings=1, cone_azimuths=4, torque_resolution_m=0.06,
                            torque_step_rad=math.radians(16.0), inscribed_anywhere=False)


def _box_poses(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Poses around home, about half of them out of reach."""
    position = HOME + rng.uniform(-0.12, 0.12, size=(n, 3))
    rotation = rpy(*rng.uniform(-0.3, 0.3, size=(3, n)))
    return position, rotation


def test_masked_ik_matches_the_raising_ik_and_gamma() -> None:
    position, rotation = _box_poses(np.random.default_rng(1), 400)
    theta, ok, g = inverse_kinematics_masked(DESIGN, position, rotation)
    # Eq. (4) evaluated another way by the core (einsum in the track frames): terms up to ~0.15 m², each
    # rounded to ~3e-17 m², so 1e-15 m² leaves a margin of ~30.
    np.testing.assert_allclose(g, gamma(DESIGN, position, rotation), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(ok, g >= 0.0)
    one_rotation = inverse_kinematics_masked(DESIGN, position, rotation[0])[2]
    np.testing.assert_allclose(one_rotation, gamma(DESIGN, position, rotation[0]), rtol=0, atol=1e-15)
    assert np.array_equal(np.isnan(theta), ~ok)
    good = np.all(ok, axis=1)
    assert 0 < good.sum() < len(good)
    # 1e-12 rad: both evaluate the same closed form; only the order of operations may differ.
    np.testing.assert_allclose(theta[good], inverse_kinematics(DESIGN, position[good], rotation[good]), atol=1e-12)
    one = inverse_kinematics_masked(DESIGN, HOME, np.eye(3))
    assert one[0].shape == (6,) and np.all(one[1]) and np.allclose(one[0], 0.0, atol=1e-12)
    with pytest.raises(InvalidInputError, match="branch"):
        inverse_kinematics_masked(DESIGN, HOME, np.eye(3), branch=0)


def test_reported_reachable_passes_the_single_pose_ik_and_unreachable_fails_it() -> None:
    grid = ws.position_grid(DESIGN, np.eye(3), TINY)
    data = ws.position_chunk(DESIGN, np.eye(3)[None], grid, (0, grid.size))
    offsets = grid.points()
    rng = np.random.default_rng(2)
    reachable = rng.choice(np.flatnonzero(data["reachable"]), 20, replace=False)
    unreachable = rng.choice(np.flatnonzero(~data["reachable"]), 20, replace=False)
    for k in reachable:
        inverse_kinematics(DESIGN, HOME + offsets[k], np.eye(3))
    for k in unreachable:
        with pytest.raises(UnreachablePoseError):
            inverse_kinematics(DESIGN, HOME + offsets[k], np.eye(3))
    # κ against singularity_measures (J built by the core, κ by np.linalg.cond): both are SVD ratios of
    # the same matrix, so they agree to rounding, ~κ ε ≤ 1e-12 relative for κ < 1e3 here.
    inside = reachable[data["condition"][reachable] < 1e3]
    reference = singularity_measures(DESIGN, HOME + offsets[inside], np.eye(3)).condition
    np.testing.assert_allclose(data["condition"][inside], reference, rtol=1e-9)
    assert np.all(np.isnan(data["condition"][~data["reachable"]]))
    # A leg exactly on the type I boundary (J_q,ii = 0) gives κ = inf, not an exception or a NaN.
    singular = np.ones((2, 6, 6))
    singular[1] = np.eye(6)
    singular[0, 0, 0] = np.inf
    np.testing.assert_array_equal(ws.condition_numbers(singular), [np.inf, 1.0])


#: The box of offsets from home in which the volumes are compared: it cuts through the workspace's
#: boundary on every side (SPEC: at R = I it spans about −59…+45 mm in x and −33…+155 mm in z).
VOLUME_BOX = np.array([[-0.07, 0.05], [-0.06, 0.06], [-0.04, 0.08]])


def _volume(step: float) -> tuple[float, float]:
    """Reachable volume in VOLUME_BOX on a cell-centred grid of ``step``, and the grid's error bound."""
    grid = Grid.over("volume box", VOLUME_BOX + np.array([step / 2, -step / 2]), step)  # cells tile the box
    reachable = ws.position_chunk(DESIGN, np.eye(3)[None], grid, (0, grid.size), with_condition=False)["reachable"]
    cube = reachable.reshape(grid.counts)
    # Cells whose status differs from a neighbour's: only these can be misclassified by the grid.
    boundary = np.zeros_like(cube)
    for axis in range(3):
        change = np.diff(cube, axis=axis) != 0
        boundary |= np.pad(change, [(0, 1) if a == axis else (0, 0) for a in range(3)])
        boundary |= np.pad(change, [(1, 0) if a == axis else (0, 0) for a in range(3)])
    return float(reachable.sum() * step**3), float(boundary.sum() * step**3)


def test_volume_converges_and_matches_monte_carlo() -> None:
    results = {h: _volume(h) for h in (0.008, 0.004, 0.002)}
    n = 400_000
    samples = np.random.default_rng(3).uniform(VOLUME_BOX[:, 0], VOLUME_BOX[:, 1], size=(n, 3))
    inside = np.all(gamma(DESIGN, HOME + samples, np.eye(3)) >= 0.0, axis=1)
    box = float(np.prod(np.diff(VOLUME_BOX, axis=1)))
    p = inside.mean()
    assert 0.2 < p < 0.9  # the box really cuts the boundary
    v_mc, sigma_mc = box * p, box * math.sqrt(p * (1 - p) / n)
    for h, (volume, grid_error) in results.items():
        # Grid error: at most the volume of the boundary cells; Monte Carlo: 4 standard errors.
        assert abs(volume - v_mc) <= grid_error + 4 * sigma_mc, (h, volume, v_mc)
    bounds = [results[h][1] for h in (0.008, 0.004, 0.002)]
    assert bounds[0] > 1.6 * bounds[1] > 2.56 * bounds[2]  # the bound shrinks like h (ratio ≈ 2 per halving)
    assert abs(results[0.002][0] - v_mc) < 0.01 * v_mc  # and the finest grid is within 1 % of Monte Carlo


def test_dexterous_workspace_at_zero_tilt_is_the_position_workspace() -> None:
    flat = ws.tilt_cone(0.0, 3, 8)
    assert flat.shape == (1, 3, 3)
    cone = ws.tilt_cone(math.radians(10.0), 2, 6)
    assert cone.shape == (13, 3, 3)
    tilt = np.degrees(np.arccos(np.clip(cone[:, 2, 2], -1, 1)))
    np.testing.assert_allclose(np.sort(tilt)[[0, 1, -1]], [0.0, 5.0, 10.0], atol=1e-9)
    grid = ws.position_grid(DESIGN, np.eye(3), TINY)
    one = ws.position_chunk(DESIGN, np.eye(3)[None], grid, (0, grid.size), with_condition=False)
    two = ws.position_chunk(DESIGN, np.stack([np.eye(3), np.eye(3)]), grid, (0, grid.size))
    np.testing.assert_array_equal(one["reachable"], two["reachable"])
    tilted = ws.position_chunk(DESIGN, cone, grid, (0, grid.size))
    assert np.all(one["reachable"][tilted["reachable"]])  # the cone holds R = I: a subset
    assert tilted["reachable"].sum() < one["reachable"].sum()


def test_the_dexterous_workspace_with_limits_is_admissible_at_every_orientation_of_the_cone() -> None:
    """With the joint limits, a position is in the dexterous workspace iff it is within every limit at every rotation
    of the cone: checked pose by pose with the single-pose NumPy margins on the positions the Γ-only check keeps."""
    from rss6_pin.kinematics.limits import limits_at_pose

    cone = ws.tilt_cone(math.radians(10.0), 1, 4)
    grid = ws.position_grid(DESIGN, np.eye(3), TINY)
    limited = ws.position_chunk(DESIGN, cone, grid, (0, grid.size), limits=ws.DEFAULT_LIMITS)
    plain = ws.position_chunk(DESIGN, cone, grid, (0, grid.size))
    np.testing.assert_array_equal(limited["reachable"], plain["reachable"])
    assert 0 < limited["admissible"].sum() < plain["reachable"].sum()
    for k in np.flatnonzero(plain["reachable"])[::3]:
        p = HOME + grid.points(k, k + 1)[0]
        every = all(limits_at_pose(DESIGN, ws.DEFAULT_LIMITS, p, r,
                                   inverse_kinematics(DESIGN, p.tolist(), r.tolist(), engine="numpy")).admissible
                    for r in cone)
        assert limited["admissible"][k] == every, k


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """(the summary, the folder) of one run_workspace of TINY, on two local workers (the bytes do not depend on the
    executor: tests/test_executor.py)."""
    folder = tmp_path_factory.mktemp("workspace")
    return ws.run_workspace(folder, DESIGN, TINY, TWO_WORKERS), folder


def test_run_workspace_writes_summary_points_and_figures(written) -> None:
    summary, tmp_path = written
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["position_workspace"]["volume_m3"] == summary.position_volume_m3
    assert on_disk == json.loads(json.dumps(summary.record))
    assert all((tmp_path / name).is_file() for name in summary.files) and summary.folder == tmp_path
    position = on_disk["position_workspace"]
    assert position["rotation_rpy_rad"] == [0.0, 0.0, 0.0] and position["resolution_m"] == TINY.resolution_m
    assert np.asarray(position["bounding_box_m"]).shape == (3, 2)
    assert 0.0 < position["gci"] <= 1.0
    # The ball and cube around home come from the exact boundary: the paper's 24.87 mm ball (Γ's type I
    # boundary, which the limits do not reach there), the cube inside it and outside its inscribed cube.
    ball, cube = position["ball_around_home"]["radius_m"], position["cube_around_home"]["half_width_m"]
    assert ball == pytest.approx(0.02487, abs=1e-5)
    assert ball / math.sqrt(3) <= cube <= ball
    ranges = position["ranges_through_home"]
    assert ranges["x_m"][0] == pytest.approx(-0.05996, abs=1e-4) and ranges["z_m"][0] == pytest.approx(-0.033,
                                                                                                       abs=1e-4)
    assert position["grid_faces_clear"] and position["islands"] >= 0
    for name, volume in position["volume_without_limit_m3"].items():
        assert position["volume_m3"] <= volume <= position["reachable_volume_m3"], name
    assert 0.0 < on_disk["dexterous_workspace"]["volume_m3"] < position["reachable_volume_m3"]
    assert on_disk["orientation_workspace"]["volume_rad3"] > 0
    assert position["peak_holding_torque_nm"] > 0.2  # ≥ the 0.207 N·m of home (exact model, Table I)
    loads = position["peak_static_joint_loads"]  # from the exact static loads, as rss6 loads computes them
    assert loads["motor_torque_nm"] == pytest.approx(position["peak_holding_torque_nm"], rel=1e-12)
    assert loads["platform_force_n"] > 0 and loads["bearing_force_n"] > loads["platform_force_n"]
    index = (tmp_path / "index.html").read_text()  # a page gathering the numbers, the slices and the scene
    litres = f"{position['usable_volume_m3'] * 1e3:.3g} L"  # the headline, in a designer's units
    assert litres in index and 'src="scene.html"' in index and 'href="points.parquet"' in index
    assert all(f'src="{name}"' in index for name in on_disk["figures"])
    assert index.index('id="what-was-found"') < index.index("<img") < index.index('id="inputs"')
    assert (tmp_path / "report.md").read_text().count(litres) == 1
    table = pq.read_table(tmp_path / "points.parquet").to_pandas()
    assert list(table.columns)[:9] == ["x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "reachable",
                                       "min_gamma_m2", "condition"]
    assert table["condition"].isna().equals(~table["admissible"])  # κ where a workspace could hold the pose
    rows = table[table["workspace"] == "position"]
    cell = TINY.resolution_m**3
    assert rows["in_workspace"].sum() * cell == pytest.approx(position["volume_m3"], rel=1e-12)
    assert rows["admissible"].sum() * cell == pytest.approx(position["volume_m3"] + position["island_volume_m3"],
                                                            rel=1e-12)
    assert not np.any(rows["in_workspace"] & ~rows["admissible"])
    assert not np.any(rows["admissible"] & ~rows["reachable"])
    grids = json.loads(pq.read_schema(tmp_path / "points.parquet").metadata[b"rss6.grids"])
    spacing, origin, counts = (np.asarray(grids["position"][k]) for k in ("spacing_m", "origin_m", "counts"))
    index = np.stack(np.unravel_index(rows["grid_index"].to_numpy(), tuple(counts)), axis=1)
    np.testing.assert_allclose(rows[["x_m", "y_m", "z_m"]], origin + spacing * index, atol=1e-12)  # placed on the grid
    # The default rows: every admissible pose and its 6-neighbours (the shell), each non-admissible one next to one.
    admissible = {tuple(i) for i in index[rows["admissible"].to_numpy()]}
    steps = np.vstack([np.eye(3, dtype=int), -np.eye(3, dtype=int)])
    shell = index[~rows["admissible"].to_numpy()]
    assert len(shell) and all(any(tuple(i + d) in admissible for d in steps) for i in shell)
    assert all(tuple(i + d) in {tuple(j) for j in index} for i in list(admissible)[::7] for d in steps
               if np.all((i + d >= 0) & (i + d < counts)))
    assert len(rows) < position["points"] and grids["position"]["rows"].startswith("the admissible points")
    margins = [c for c in rows.columns if c.startswith("margin_")]
    assert len(margins) == 5 and rows.loc[~rows["reachable"], margins].isna().all().all()
    np.testing.assert_array_equal(rows["admissible"], rows["reachable"] & (rows[margins] > 0).all(axis=1))
    for name in ("workspace_condition.png", "workspace_torque.png", "workspace_tilt.png", "workspace_torsion.png",
                 "workspace_speed.png", "workspace_force.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # The capability maps (tests/test_capability.py checks their values): one row per sub-grid point, a value where
    # the position is admissible, the summary's ranges over the workspace within the table's.
    capability = position["capability"]
    maps = pq.read_table(tmp_path / "capability.parquet").to_pandas()
    assert len(maps) == math.prod(capability["grid"]["counts"]) and "capability.parquet" in summary.files
    assert capability["points"] <= maps["max_tilt_rad"].notna().sum() < len(maps)
    for name in ("max_tilt_rad", "max_torsion_rad", "speed_gain_min_m_per_rad", "force_gain_min_n_per_nm"):
        low, high = capability[name]["range"]
        assert maps[name].min() <= low <= high <= maps[name].max()
    assert capability["max_tilt_rad"]["at_home"] >= math.radians(10.0)  # home is in the 10° dexterous workspace
    # The boundary mesh, in mm: its volume is the workspace's grid volume to the boundary's discretisation.
    assert {"workspace.stl", "workspace.ply"} <= set(summary.files)
    assert position["mesh_volume_m3"] == pytest.approx(position["volume_m3"], rel=0.1)  # 10 mm cells: coarse
    assert not (tmp_path / "chunks").exists()  # a finished run keeps no chunks


def test_the_workspace_is_the_component_that_holds_home() -> None:
    """Two islands on a grid whose origin (home) lies in the first: only that one counts."""
    grid = Grid((-0.02, -0.02, -0.02), (0.01, 0.01, 0.01), (9, 5, 5))  # x from -20 to +60 mm
    mask = np.zeros(grid.counts, dtype=bool)
    mask[1:4, 1:4, 1:4] = True  # around home (index 2)
    mask[6:8, 2, 2] = True  # two points, not 6-connected to the first island
    mask[4, 0, 0] = True  # diagonal to the first island: not 6-connected either
    component, islands, island_points = ws.home_component(grid, mask.ravel())
    assert component.sum() == 27 and islands == 2 and island_points == 3
    mask[2, 2, 2] = False  # home itself out
    with pytest.raises(InvalidInputError, match="home"):
        ws.home_component(grid, mask.ravel())


def test_the_grid_grows_off_every_face_it_touches() -> None:
    grid = Grid((-0.02, 0.0, 0.0), (0.01, 0.01, 0.01), (5, 4, 3))
    mask = np.zeros(grid.counts, dtype=bool)
    mask[0, 1, 1] = mask[2, 3, 1] = True  # on the low-x and the high-y faces
    assert ws.faces_touched(grid, mask.ravel()) == [(0, -1), (1, 1)]
    bigger = ws.grown(grid, ws.faces_touched(grid, mask.ravel()), 0.025)
    assert bigger.lo == pytest.approx((-0.05, 0.0, 0.0)) and bigger.counts == (8, 7, 3)
    on_lattice = {tuple(np.round(x / 0.01).astype(int)) for x in bigger.points()}
    assert all(tuple(np.round(x / 0.01).astype(int)) in on_lattice for x in grid.points())  # the same lattice


def test_the_position_grid_has_no_reachable_pose_on_its_faces(in_memory) -> None:
    """The grid grows until no reachable pose (every Γ_i ≥ 0: the limits do not change it) lies on a face."""
    position = in_memory.position
    assert position["summary"]["grid_faces_clear"]
    assert ws.faces_touched(position["grid"], position["data"]["reachable"]) == []


def test_filters_shrink_the_usable_workspace(in_memory) -> None:
    """κ ≤ 5 and a holding torque ≤ 0.25 N·m (nearest torque sample) keep a part of the workspace, and only poses
    that meet both."""
    position = in_memory.position
    data, (sub, stride, peak) = position["data"], position["torque"]
    settings = dataclasses.replace(TINY, condition_limit=5.0, torque_limit_nm=0.25)
    usable = ws.usable_mask(position["grid"], data["workspace"], data, settings, position["torque"])
    assert 0 < usable.sum() < data["workspace"].sum()
    assert not np.any(usable & ~(data["condition"] <= 5.0))
    assert np.all(ws.nearest_sample(position["grid"], sub, stride, peak)[usable] <= 0.25)
    assert np.array_equal(position["usable"], data["workspace"])  # TINY filters nothing


def test_bad_settings_and_absurd_grids_are_refused() -> None:
    with pytest.raises(InvalidInputError, match="resolution_m"):
        ws.WorkspaceSettings(resolution_m=-1.0)
    with pytest.raises(InvalidInputError, match="tilt_rad"):
        ws.WorkspaceSettings(tilt_rad=2.0)
    with pytest.raises(InvalidInputError, match=r"position grid \(resolution_m\).*GB"):
        ws.position_grid(DESIGN, np.eye(3), ws.WorkspaceSettings(resolution_m=6e-5, search_resolution_m=0.02))


@pytest.fixture(scope="module")
def in_memory() -> ws.Workspace:
    """workspace() of TINY in this process, every per-pose array held (a temporary chunks folder)."""
    return ws.workspace(DESIGN, TINY, SERIAL)


def test_the_python_api_returns_what_the_job_writes(written, in_memory) -> None:
    """workspace() in memory: the same figures as summary.json and the same rows as points.parquet (which the job
    wrote from arrays read back from its chunks)."""
    found = in_memory
    tmp_path = written[1]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    for name in ("position_workspace", "orientation_workspace", "dexterous_workspace"):
        in_memory = json.loads(json.dumps(found.summary[name]))
        in_memory.pop("mesh_volume_m3", None)
        written = {k: v for k, v in on_disk[name].items() if k != "mesh_volume_m3"}
        assert in_memory == written, name
    table = pq.read_table(tmp_path / "points.parquet").to_pandas()
    frame = found.points()
    assert list(frame.columns) == list(table.columns) and frame.equals(table)
    every = dataclasses.replace(found, settings=dataclasses.replace(TINY, all_points=True)).points()  # --all-points
    position = every[every["workspace"] == "position"]
    assert len(every) == on_disk["position_workspace"]["points"] + on_disk["orientation_workspace"]["points"]
    np.testing.assert_array_equal(position["grid_index"], np.arange(len(position)))
    assert position["reachable"].sum() * TINY.resolution_m**3 == pytest.approx(
        on_disk["position_workspace"]["reachable_volume_m3"], rel=1e-12)
    assert frame.equals(every[every.set_index(["workspace", "grid_index"]).index.isin(
        frame.set_index(["workspace", "grid_index"]).index)].reset_index(drop=True))


def test_a_rerun_that_fails_while_writing_its_files_leaves_the_earlier_set_whole(written, in_memory, tmp_path,
                                                                                monkeypatch) -> None:
    """The files go through a staging folder (files.output_set): a rerun with other settings (its rows carry another
    yaw) whose figures fail after its points.parquet and meshes were written leaves the earlier files byte for byte
    and no staging folder; the next rerun replaces the set as one, keeping the user's notes."""
    from rss6_pin.analysis.sweeps import outputs

    folder = tmp_path / "ws"
    shutil.copytree(written[1], folder)
    (folder / "notes.txt").write_text("mine")
    earlier = {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}
    monkeypatch.setattr(ws, "workspace", lambda *args, **kwargs: in_memory)
    other = dataclasses.replace(TINY, rotation_rpy_rad=(0.0, 0.0, 0.01))

    def killed(*args, **kwargs):
        raise KeyboardInterrupt("killed while drawing the figures")

    with monkeypatch.context() as patch:
        patch.setattr(outputs, "write_workspace_figures", killed)
        with pytest.raises(KeyboardInterrupt):
            ws.run_workspace(folder, DESIGN, other, SERIAL)
    assert {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()} == earlier
    assert [p.name for p in tmp_path.iterdir()] == ["ws"]
    rerun = ws.run_workspace(folder, DESIGN, other, SERIAL)
    assert sorted(p.name for p in folder.iterdir()) == sorted([*rerun.files, ".rss6-output.json", "notes.txt"])
    assert pq.read_table(folder / "points.parquet").column("yaw_rad")[0].as_py() == 0.01
    assert json.loads((folder / "summary.json").read_text())["settings"]["rotation_rpy_rad"] == [0.0, 0.0, 0.01]


def test_the_searches_anywhere_reach_the_summary(monkeypatch) -> None:
    """With inscribed_anywhere, the largest ball and cube anywhere (boundary.largest_inscribed, a stand-in here, as the
    ball around home: the searches themselves are tests/test_boundary.py's) are tasks of the executor whose results
    land in the summary."""
    from rss6_pin.kinematics import boundary

    asked, centre = [], HOME + np.array([0.0, 0.0, 0.02])

    def stand_in(design, kind, rotation, limits):
        asked.append(kind)
        return boundary.Inscribed(centre, 0.01 if kind == "ball" else 0.007, np.array([1.0, 0.0, 0.0]))

    monkeypatch.setattr(boundary, "largest_inscribed", stand_in)
    monkeypatch.setattr(boundary, "inscribed_ball", lambda design, centre, rotation, limits: boundary.Inscribed(
        centre, 0.02, np.array([0.0, 1.0, 0.0])))  # the ball around home, seconds too
    figures = ws._exact_figures(DESIGN, np.eye(3), dataclasses.replace(TINY, inscribed_anywhere=True), SERIAL)
    assert sorted(asked) == ["ball", "cube"]
    assert figures["largest_ball"] == {"radius_m": 0.01, "centre_m": centre.tolist(),
                                       "nearest_direction": [1.0, 0.0, 0.0]}
    assert figures["largest_cube"]["half_width_m"] == 0.007
    assert "largest_ball" not in ws._exact_figures(DESIGN, np.eye(3), TINY, SERIAL)
