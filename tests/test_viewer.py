"""Meshcat pages without a browser: offline, framed, placed by the model, closure gaps, replays, live answers.

The browser half (screenshots in headless Chromium) is tests/test_browser.py.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import urllib.request

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design
from rss6_pin.cli.app import main
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.limits import MARGIN_LABELS
from rss6_pin.kinematics.position import home_pose, input_link_tips, platform_points
from rss6_pin.viz.export import export_page, external_resources
from rss6_pin.viz.live import LiveModel, LiveServer
from rss6_pin.viz.page import camera_view
from rss6_pin.viz.replay import (
    load_run,
    load_workspace,
    load_workspace_mesh,
    trajectory_motion,
    workspace_mesh_scene,
    workspace_scene,
)
from rss6_pin.viz.scene import MachineParts, closure_check
from rss6_pin.viz.viewer import assembled_state, build_scene, write_scene_html

#: Closure and placement tolerance [m]: the model is assembled to 1e-12 m (FK's Newton tolerance), and
#: placements compose a few 4x4 products of O(1) numbers (rounding ~1e-15 each).
TOL_M = 1e-11
#: The deliberate break of the broken-model fixture: leg 6's coupler attached this far [m] above A_6.
BREAK_M = 0.020


def broken_model(design: Design, leg: int = 6, offset_m: float = BREAK_M) -> ExactModel:
    """The exact model with coupler ``leg`` attached ``offset_m`` off A_i along the input link's y (world up at θ=0)."""
    exact = ExactModel(design)
    joint = exact.model.getJointId(f"a_{leg}_1")
    placement = pin.SE3(exact.model.jointPlacements[joint])
    placement.translation = placement.translation + np.array([0.0, offset_m, 0.0])
    exact.model.jointPlacements[joint] = placement
    return exact


def write_run(folder, name="I_translation_LQR_ideal", samples=41, design=None, drop=None):
    """A small run file in the format of rss6 reproduce: a 2 s sway in x, IK angles, a sinusoidal torque."""
    design = Design.paper() if design is None else design
    time_s = np.linspace(0.0, 2.0, samples)
    home, rotation = home_pose(design)
    position = home + np.outer(np.sin(np.pi * time_s), [0.01, 0.0, 0.0])
    rotations = np.repeat(rotation[None], samples, axis=0)
    from rss6_pin.kinematics.position import inverse_kinematics

    theta = inverse_kinematics(design, position, rotations)
    arrays = dict(time_s=time_s, theta_rad=theta, theta_ref_rad=theta, position_m=position, rotation=rotations,
                  torque_nm=0.2 + 0.05 * np.sin(np.outer(time_s, np.arange(1, 7))))
    if drop is not None:
        arrays.pop(drop)
    (folder / "runs").mkdir(parents=True, exist_ok=True)
    np.savez(folder / "runs" / f"{name}.npz", **arrays)
    return arrays


# ----------------------------------------------------------------------------- static scenes
def test_parts_are_where_the_kinematics_puts_them():
    design = Design.paper()
    theta = np.radians([5.0, -3.0, 8.0, 0.0, 2.0, -6.0])
    exact, state = assembled_state(design, theta)
    parts = MachineParts(exact, check=True)
    world = dict(zip((p.name for p in parts.parts), parts.placements(state.q), strict=True))
    tips = input_link_tips(design, theta[None])[0]  # Eq. (3)'s A_i, computed without Pinocchio
    b_points = state.position + platform_points(design) @ state.rotation.T
    for i in range(6):
        coupler = world[f"legs/coupler_{i + 1}"]  # a cylinder centred on the middle of A_i B_i, axis along it
        assert np.allclose(coupler[:3, 3], 0.5 * (tips[i] + b_points[i]), atol=TOL_M)
        assert np.allclose(coupler[:3, 2] * design.l2, b_points[i] - tips[i], atol=TOL_M) or np.allclose(
            -coupler[:3, 2] * design.l2, b_points[i] - tips[i], atol=TOL_M)
        assert np.allclose(world[f"check/b_{i + 1}_platform"][:3, 3], b_points[i], atol=TOL_M)
        assert np.allclose(world[f"check/b_{i + 1}_coupler"][:3, 3], b_points[i], atol=TOL_M)
    assert "collision" not in " ".join(p.name for p in parts.parts)  # visual geometry only


def test_payload_is_drawn_when_the_design_has_one():
    names = [p.name for p in MachineParts(ExactModel(Design(payload_mass=0.2))).parts]
    assert "payload" in names
    assert "payload" not in [p.name for p in MachineParts(ExactModel(Design.paper())).parts]


def test_camera_frames_the_machine_from_above_at_an_angle():
    design = Design.paper()
    view = camera_view(design)
    line_of_sight = view.target_m - view.position_m
    elevation = np.degrees(np.arcsin(-line_of_sight[2] / np.linalg.norm(line_of_sight)))
    assert 30.0 < elevation < 80.0  # from above, at an angle
    # The whole machine (every point within r_b + l1 of the axis, up to z_home + l1) lies inside the view cone.
    half_fov = np.radians(view.fov_deg) / 2
    corners = [np.array([r * np.cos(a), r * np.sin(a), z]) for r in (design.r_b + design.l1,)
               for a in np.linspace(0, 2 * np.pi, 24) for z in (0.0, design.z_home + design.l1)]
    for corner in corners:
        to_corner = corner - view.position_m
        angle = np.arccos(to_corner @ line_of_sight / np.linalg.norm(to_corner) / np.linalg.norm(line_of_sight))
        assert angle < half_fov * 1.42  # within the horizontal half-angle of a 1280 x 900 window
    # It is framed to its size: twice as large a machine is seen from twice as far.
    big = camera_view(Design(l1=2 * design.l1, l2=2 * design.l2, r_b=2 * design.r_b, r_p=2 * design.r_p))
    assert np.linalg.norm(big.position_m - big.target_m) == pytest.approx(2 * np.linalg.norm(line_of_sight))


def test_scene_page_is_offline_titled_and_starts_no_server(tmp_path):
    path = write_scene_html(Design.paper(), tmp_path / "scene.html", pose=home_pose(Design.paper()))
    page = path.read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert "<title>rss6 — paper (Table I) — home pose</title>" in page
    assert external_resources(page) == []
    assert "static/" not in page and "MeshCat</title>" not in page
    leftover = subprocess.run(["pgrep", "-f", "meshcat-server"], capture_output=True, text=True).stdout
    assert leftover.strip() == ""


def test_external_resource_detector_finds_what_a_page_would_load():
    assert external_resources('<img src="https://example.org/x.png">')
    assert external_resources("<style>a{background:url(//cdn.example.org/a.png)}</style>")
    assert external_resources('fetch("http://127.0.0.1:7000/x")')
    assert external_resources('<a href="#top">x</a> xmlns="http://www.w3.org/1999/xhtml"') == []
    with pytest.raises(InvalidInputError, match="external resource"):
        export_page('<script src="https://cdn.example.org/three.js"></script>', html_path="/nonexistent/x.html")


def test_conflicting_pose_options_are_refused():
    design = Design.paper()
    with pytest.raises(InvalidInputError, match="not both"):
        assembled_state(design, np.zeros(6), home_pose(design))
    assert main(["view", "--html", "/tmp/never.html", "--theta", "0", "0", "0", "0", "0", "0",
                 "--offset", "0", "0", "5"]) == 2
    assert main(["view", "--html", "/tmp/never.html", "--trajectory", "I", "translation", "--check"]) == 2


def test_view_command_refuses_an_unreachable_pose(tmp_path, capsys):
    assert main(["view", "--out", str(tmp_path / "x.html"), "--offset", "0", "0", "300"]) == 2
    assert "Γ" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()


def test_check_prints_the_gap_of_a_broken_model_exactly():
    design = Design.paper()
    exact = broken_model(design)
    state = exact.assemble(*home_pose(design))
    check = closure_check(exact, state)
    # Reference: the coupler subtree is translated rigidly by the joint offset, so its end moves by exactly BREAK_M.
    assert check.gap_m[5] == pytest.approx(BREAK_M, abs=TOL_M)
    assert np.all(check.gap_m[:5] < TOL_M)
    scene = build_scene(exact, state, check=True)
    assert "20 mm" in scene.caption_html and 'class="bad">20.000' in scene.caption_html


def test_check_command_prints_gaps_and_residual(tmp_path, capsys):
    assert main(["view", "--check", "--html", str(tmp_path / "c.html"), "--rpy", "2", "0", "0"]) == 0
    out = capsys.readouterr().out
    assert "closure residual" in out and "Γ_i" in out
    assert "visualizer" not in out and "http" not in out  # no word of a server: none was started


def test_check_and_live_views_show_the_limit_margins_rss6_ik_gives(tmp_path, capsys):
    """At a reachable pose that violates two declared limits: view --check (margins from the state Pinocchio
    assembled), the live view and rss6 ik (closed-form IK) give the same margins; both views name the violation."""
    assert main(["ik", "--offset", "0", "0", "150", "--json"]) == 0
    ik = json.loads(capsys.readouterr().out)
    assert main(["view", "--check", "--html", str(tmp_path / "c.html"), "--offset", "0", "0", "150"]) == 0
    out = capsys.readouterr().out
    line = next(text for text in out.splitlines() if text.startswith("limit margins"))
    for name, label, unit, factor in MARGIN_LABELS:
        assert f"{label} {ik['limit_margins'][name] * factor:.2f} {unit}" in line
    assert "admissible: no" in out and "not admissible" in (tmp_path / "c.html").read_text()
    answer = LiveModel(Design.paper(), "pose").solve([0.0, 0.0, 150.0, 0.0, 0.0, 0.0]).to_json()
    assert answer["ok"] and answer["admissible"] is False
    assert [v.split(" (")[0] for v in answer["violated"]] == ["cone of the joints at A_i", "travel of the input links"]
    assert LiveModel(Design.paper(), "pose").solve([5.0, 0.0, 0.0, 0.0, 0.0, 0.0]).to_json()["admissible"] is True


# ----------------------------------------------------------------------------- replays
def test_trajectory_motion_is_the_papers_path_with_exact_torques():
    design = Design.paper()
    motion = trajectory_motion(design, "I", "translation", fps=2.0)
    assert motion.time_s[-1] == pytest.approx(20.0)  # one period 2π/ω of ω = π/10
    offsets = motion.position_m - home_pose(design)[0]
    assert np.max(offsets[:, 0]) == pytest.approx(0.03, rel=1e-3) and np.allclose(offsets[:, 0], offsets[:, 1])
    # At t = 0 the platform passes home at speed v = 0.03 ω with zero acceleration: the feed-forward torque is the
    # holding torque (ExactModel.gravity_torque, another code path) plus the viscous K_v θ̇ (θ̇ = J ξ, Eq. 11),
    # up to the velocity-product terms ~ m v² / l1 ≈ 1 kg (0.0094 m/s)² / 0.082 m ≈ 1e-3 N·m at most.
    exact = ExactModel(design)
    rate = jacobian(design, *home_pose(design)) @ np.array([0.03, 0.03, 0.0, 0.0, 0.0, 0.0]) * (np.pi / 10)
    expected = exact.gravity_torque(np.zeros(6)) + design.viscous_friction * rate
    assert np.allclose(motion.torque_nm[0], expected, atol=1e-3)
    assert not np.allclose(motion.torque_nm[0], exact.gravity_torque(np.zeros(6)), atol=1e-3)  # K_v θ̇ matters


def test_run_file_is_read_and_checked(tmp_path):
    arrays = write_run(tmp_path)
    motion = load_run(tmp_path)
    assert np.array_equal(motion.torque_nm, arrays["torque_nm"])
    assert motion.resampled(5.0).time_s.tolist() == pytest.approx(np.arange(0, 2.01, 0.2).tolist())
    write_run(tmp_path, name="I_translation_SMC_ideal")
    with pytest.raises(InvalidInputError, match="several runs"):
        load_run(tmp_path)
    with pytest.raises(InvalidInputError, match="I_translation_LQR_ideal, I_translation_SMC_ideal"):
        load_run(tmp_path, "nope")
    write_run(tmp_path, name="broken", drop="rotation")
    with pytest.raises(InvalidInputError, match="rotation"):
        load_run(tmp_path, "broken")


def test_run_replay_page_is_animated_and_coloured_by_torque(tmp_path, capsys):
    write_run(tmp_path)
    out = tmp_path / "replay.html"
    assert main(["view", "--run", str(tmp_path), "--fps", "5", "--html", str(out)]) == 0
    page = out.read_text()
    assert "rss6 replay — run I_translation_LQR_ideal" in page and external_resources(page) == []
    from rss6_pin.viz.replay import motion_scene

    scene, _ = motion_scene(Design.paper(), load_run(tmp_path), fps=5.0)
    animation = scene.commands[-1]
    assert animation["type"] == "set_animation"
    colours = [a for a in animation["animations"] if a["path"].endswith("coupler_1/<object>")]
    keys = colours[0]["clip"]["tracks"][0]["keys"]
    assert len(keys) == 11 and len({tuple(k["value"]) for k in keys}) > 5  # the colour follows the torque


def test_workspace_cloud_from_a_parquet_fixture(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("pyarrow")
    rng = np.random.default_rng(7)
    home = home_pose(Design.paper())[0]
    xyz = home + rng.uniform(-0.05, 0.05, size=(60, 3))
    reachable = rng.uniform(size=60) > 0.3
    table = pd.DataFrame({"x_m": xyz[:, 0], "y_m": xyz[:, 1], "z_m": xyz[:, 2], "roll_rad": 0.0, "pitch_rad": 0.0,
                          "yaw_rad": 0.0, "reachable": reachable, "min_gamma_m2": 0.01,
                          "condition": np.where(reachable, rng.uniform(2, 20, 60), None)})
    table.to_parquet(tmp_path / "points.parquet")
    scene = workspace_scene(Design.paper(), load_workspace(tmp_path))
    cloud = scene.commands[-1]
    assert cloud["object"]["object"]["type"] == "Points"
    assert f"{int(reachable.sum())} of the 60 poses of the table reachable" in scene.caption_html
    assert len(cloud["object"]["geometries"][0]["data"]["attributes"]["position"]["array"].data) == (
        4 * 3 * reachable.sum())  # float32 x, y, z per point
    # A sweep's table: only the position grid's poses in the workspace are drawn.
    inside = reachable & (rng.uniform(size=60) > 0.5)
    table.assign(in_workspace=inside, workspace=np.where(np.arange(60) < 50, "position", "orientation")
                 ).to_parquet(tmp_path / "points.parquet")
    scene = workspace_scene(Design.paper(), load_workspace(tmp_path))
    assert f"{int(inside[:50].sum())} of the 60 poses of the table in the position workspace" in scene.caption_html
    table.drop(columns="condition").to_parquet(tmp_path / "points.parquet")
    with pytest.raises(InvalidInputError, match="condition"):
        load_workspace(tmp_path)


def test_workspace_mesh_view_draws_the_boundary_in_metres(tmp_path, capsys):
    """A 100 × 60 × 40 mm box written in mm as workspace.stl: the view draws its 12 triangles in metres around the
    machine; --mesh needs --workspace, and a folder without the mesh is named."""
    import trimesh

    box = trimesh.creation.box(extents=(100.0, 60.0, 40.0))
    box.apply_translation(home_pose(Design.paper())[0] * 1e3)
    box.export(tmp_path / "workspace.stl")
    vertices, faces = load_workspace_mesh(tmp_path)
    np.testing.assert_allclose(vertices.max(axis=0) - vertices.min(axis=0), [0.1, 0.06, 0.04], atol=1e-9)
    scene = workspace_mesh_scene(Design.paper(), vertices, faces)
    surface = scene.commands[-1]
    assert surface["object"]["geometries"][0]["type"] == "BufferGeometry" and "12 triangles" in scene.caption_html
    assert "100 × 60 × 40 mm" in scene.caption_html
    assert main(["view", "--workspace", str(tmp_path), "--mesh", "--html", str(tmp_path / "m.html")]) == 0
    assert "12 triangles" in (tmp_path / "m.html").read_text()
    assert main(["view", "--mesh", "--html", str(tmp_path / "n.html")]) == 2
    assert "--mesh" in capsys.readouterr().err
    with pytest.raises(InvalidInputError, match=r"workspace\.stl"):
        load_workspace_mesh(tmp_path / "nowhere")


# ----------------------------------------------------------------------------- live
def test_live_model_answers_reachable_and_unreachable_positions():
    design = Design.paper()
    live = LiveModel(design, "motors")
    theta_deg = [10.0, 0.0, -5.0, 0.0, 3.0, 0.0]
    answer = live.solve(theta_deg)
    assert answer.ok and answer.closure_residual_m < TOL_M and answer.condition > 1
    assert answer.theta_deg == pytest.approx(theta_deg)
    pose_live = LiveModel(design, "pose")
    far = pose_live.solve([0.0, 0.0, 300.0, 0.0, 0.0, 0.0])
    assert not far.ok and "Γ" in far.message and far.commands == []
    assert pose_live.solve([5.0, 0.0, 0.0, 0.0, 0.0, 0.0]).ok  # still answers after an unreachable position
    assert not live.solve([float("nan")] * 6).ok


def test_live_server_binds_localhost_and_answers_in_bounded_time():
    server = LiveServer(LiveModel(Design.paper(), "pose"), port=0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        assert server.server_address[0] == "127.0.0.1"
        with urllib.request.urlopen(server.url, timeout=30) as reply:
            page = reply.read().decode()
        assert 'class="rss6-slider"' in page and external_resources(page) == []
        with urllib.request.urlopen(server.url + "state?values=0,0,300,0,0,0", timeout=30) as reply:
            answer = json.load(reply)
        assert answer["ok"] is False and "not reachable" in answer["message"]
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)
    assert not thread.is_alive()


def test_live_command_stops_after_its_duration(capsys):
    assert main(["view", "--live", "--port", "0", "--duration", "0.5"]) == 0
    assert "http://127.0.0.1:" in capsys.readouterr().out


# ----------------------------------------------------------------------------- optional dependencies
def test_package_imports_without_meshcat_and_says_how_to_install_it(tmp_path):
    script = (
        "import sys; sys.modules['meshcat'] = None; sys.modules['umsgpack'] = None\n"
        "import rss6_pin, rss6_pin.viz.viewer, rss6_pin.viz.replay, rss6_pin.viz.live, rss6_pin.cli.app\n"
        "from rss6_pin.errors import MeshcatMissingError\n"
        "try:\n"
        f"    rss6_pin.viz.viewer.write_scene_html(rss6_pin.Design.paper(), {str(tmp_path / 'x.html')!r})\n"
        "except MeshcatMissingError as exc:\n"
        "    print('refused:', exc)\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "refused: the viewer needs meshcat: pip install meshcat" in result.stdout


def test_missing_chromium_is_a_clear_error(monkeypatch, tmp_path):
    from rss6_pin.errors import BrowserNotFoundError
    from rss6_pin.viz.browser import find_chromium

    monkeypatch.delenv("RSS6_CHROMIUM", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BrowserNotFoundError, match="apt-get install chromium"):
        find_chromium()
    monkeypatch.setenv("RSS6_CHROMIUM", str(tmp_path / "nothing"))
    with pytest.raises(InvalidInputError, match="RSS6_CHROMIUM"):
        find_chromium()
    monkeypatch.delenv("RSS6_CHROMIUM")
    assert main(["view", "--png", str(tmp_path / "x.png")]) == 2
    assert not (tmp_path / "x.png").exists()


# ----------------------------------------------------------------------------- reports
def test_report_prints_rounding_noise_as_zero_and_keeps_small_real_values():
    from rss6_pin.analysis.report import Report, denoise

    rows = [["mse_x", "1.37e-09", "1.5e-05"], ["mse_phi", "3.287", "-0.000"], ["residual", "2.2e-17", "0.021"]]
    # 2.2e-17 is ≤ 1e-12 of both its row's (0.021) and its column's (3.287) largest value: noise.  1.37e-09 shares
    # its column with 3.287 but is the largest of its own row (a different quantity): a real value, kept.
    assert denoise(rows) == [["mse_x", "1.37e-09", "1.5e-05"], ["mse_phi", "3.287", "0"], ["residual", "0", "0.021"]]
    report = Report("r")
    report.heading("Section one")
    report.table(["a", "b", "c"], rows)
    report.scene("scene.html", "the machine at home")
    files = report.files()
    assert set(files) == {"report.md", "report.html", "index.html"}
    assert '<a href="#section-one">Section one</a>' in files["index.html"]
    assert '<iframe class="scene" src="scene.html"' in files["index.html"]
    assert "| residual | 0 | 0.021 |" in files["report.md"]
    assert "[the machine at home](scene.html)" in files["report.md"]
    assert external_resources(files["index.html"]) == []
