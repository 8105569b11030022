"""Singularity sweeps: the type II pose found is singular, the free ball is free, the maps match closed forms.

References: σ of the core's ``jacobian_x`` recomputed at the reported pose; |J_q,ii| = l1 √Γ_i (the closed
form of Eq. 10's diagonal, from the core's ``gamma``); random poses inside the reported ball.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rss6_pin import Design
from rss6_pin.analysis.executor import SERIAL
from rss6_pin.analysis.sweeps import singularity as ss
from rss6_pin.analysis.sweeps import workspace as ws
from rss6_pin.analysis.sweeps.grid import Grid
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.jacobian import jacobian_x
from rss6_pin.kinematics.position import gamma, home_pose
from rss6_pin.kinematics.rotations import log_so3, rpy

DESIGN = Design.paper()
HOME = home_pose(DESIGN)[0]
TINY = ss.SingularitySettings(map_resolution_m=0.01, map_step_rad=math.radians(4.0), starts=3, seed=0)
HOMOGENEOUS = np.r_[np.ones(3), np.full(3, 1.0 / DESIGN.r_p)]


def _relative_sigma(position, rotation) -> float:
    sigma = np.linalg.svd(jacobian_x(DESIGN, position, rotation) * HOMOGENEOUS, compute_uv=False)
    return float(sigma[-1] / sigma[0])


def test_the_type_ii_pose_found_is_singular_in_reach_and_nearest_along_its_path(tmp_path) -> None:
    found = ss.nearest_singularity(DESIGN, "II", 6, TINY, tmp_path, SERIAL)
    assert found["found"] >= 1
    position, rotation = np.asarray(found["position_m"]), np.asarray(found["rotation"])
    assert _relative_sigma(position, rotation) <= 1e-6  # the threshold (we polish to ~1e-15)
    assert gamma(DESIGN, position, rotation).min() >= 0.0
    assert _relative_sigma(HOME, np.eye(3)) > 0.3  # home is far from it
    assert found["distance_m"] == np.linalg.norm(position - HOME)
    np.testing.assert_allclose(found["distance_rad"], np.linalg.norm(log_so3(rotation)), atol=1e-12)
    # No type II crossing nearer along the straight path from home: det J_x keeps home's sign there.
    c = found["c"]
    for t in np.linspace(0.02, 0.98, 25):
        p, r = ss.poses_of(DESIGN, (t * c)[None])
        if gamma(DESIGN, p[0], r[0]).min() >= 0:
            assert np.linalg.det(jacobian_x(DESIGN, p[0], r[0])) > 0


def test_the_singularity_free_ball_is_free(tmp_path) -> None:
    found = ss.nearest_singularity(DESIGN, "I", 3, TINY, tmp_path, SERIAL)
    radius = found["distance_m"]
    assert 0.01 < radius < 0.05
    assert abs(gamma(DESIGN, found["position_m"], np.eye(3)).min()) <= 1e-15  # on the Γ = 0 boundary
    rng = np.random.default_rng(4)
    direction = rng.normal(size=(2000, 3))
    inside = HOME + 0.999 * radius * direction / np.linalg.norm(direction, axis=1, keepdims=True) * (
        rng.uniform(size=(2000, 1)) ** (1 / 3))
    assert np.all(gamma(DESIGN, inside, np.eye(3)) > 0)  # no type I inside the ball
    sign = np.sign(np.linalg.det(jacobian_x(DESIGN, inside, np.eye(3))))
    assert np.all(sign == 1)  # and no type II (det J_x keeps home's sign)
    # The workspace sweep's ball (distance to the nearest unreachable grid point) agrees: it cannot be
    # smaller than the true radius, and a smooth boundary has an unreachable grid point within ~h√3/2 + h.
    h = 0.002
    grid = Grid.over("ball box", [[-0.04, 0.04]] * 3, h)
    data = ws.position_chunk(DESIGN, np.eye(3)[None], grid, (0, grid.size), with_condition=False)
    grid_ball = ws.workspace_measures(grid, data["reachable"], data, data["reachable"], "m3")["largest_ball_radius_m"]
    assert radius - 1e-12 <= grid_ball <= radius + 2 * h


def test_maps_match_the_closed_form_of_det_jq() -> None:
    kind, grid = ss.map_grids(TINY)["xz"]
    data = ss.map_chunk(DESIGN, kind, grid, (0, grid.size))
    g = gamma(DESIGN, HOME + grid.points(), np.eye(3))
    ok = np.all(g >= 0, axis=1)
    assert np.array_equal(np.isfinite(data["det_jq"]), ok) and 0 < ok.sum() < len(ok)
    closed = (DESIGN.l1 ** 6) * np.prod(np.sqrt(g[ok]), axis=1)  # |J_q,ii| = l1 √Γ_i
    np.testing.assert_allclose(np.abs(data["det_jq"][ok]), closed, rtol=1e-9, atol=1e-30)
    assert np.all((data["sigma_min_relative"][ok] > 0) & (data["sigma_min_relative"][ok] <= 1))


def test_run_singularity_writes_the_summary_and_maps(tmp_path) -> None:
    record = ss.run_singularity(tmp_path, DESIGN, ss.SingularitySettings(**{**TINY.__dict__, "starts": 2}), SERIAL)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert all((tmp_path / name).is_file() for name in record.files)
    assert record.free_ball_radius_m == summary["singularity_free_ball"]["radius_m"]
    assert record.nearest_type_ii_distance_m == summary["nearest_type_ii"]["distance_m"]
    nearest = summary["nearest_type_ii"]
    assert set(nearest) >= {"position_m", "rotation", "sigma_min_relative", "distance_m", "distance_rad"}
    assert nearest["sigma_min_relative"] <= 1e-6
    ball = summary["singularity_free_ball"]
    assert ball["limited_by"] == "type I" and ball["radius_m"] == ball["type_i_distance_m"]
    for name in summary["figures"]:
        assert (tmp_path / name).stat().st_size > 10_000
    report = (tmp_path / "report.md").read_text()  # the headline first, in mm and degrees
    headline = report.split("## What was found")[1].split("##")[0]
    assert f"{nearest['distance_m'] * 1e3:.3g} mm" in headline and f"{ball['radius_m'] * 1e3:.3g} mm" in headline


def test_the_python_api_returns_what_the_job_writes(tmp_path) -> None:
    """singularity() in memory: the summary.json figures (but the run time and figure names) and, per slice, a
    table whose poses reproduce the map's det J_q by the closed form l1⁶ Π √Γ_i of the core's gamma."""
    settings = ss.SingularitySettings(**{**TINY.__dict__, "starts": 2})
    ss.run_singularity(tmp_path, DESIGN, settings, SERIAL)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    found = ss.singularity(DESIGN, settings, SERIAL)
    assert json.loads(json.dumps(found.summary)) == {k: v for k, v in on_disk.items()
                                                     if k not in ("runtime_s", "figures")}
    for name in ("xy", "xz", "rp"):
        table = found.map_points(name)
        assert len(table) == found.maps[name][0].size
        reach = table[np.isfinite(table["det_jq"])].iloc[::25]
        rotation = rpy(reach["roll_rad"].to_numpy(), reach["pitch_rad"].to_numpy(), reach["yaw_rad"].to_numpy())
        closed = [DESIGN.l1**6 * np.prod(np.sqrt(gamma(DESIGN, p, r))) for p, r in
                  zip(reach[["x_m", "y_m", "z_m"]].to_numpy(), rotation, strict=True)]
        np.testing.assert_allclose(np.abs(reach["det_jq"]), closed, rtol=1e-9)
    with pytest.raises(InvalidInputError, match="is not a slice"):
        found.map_points("yz")
