"""Meshcat scenes: the assembled machine written as a standalone page, servers cleaned up."""

from __future__ import annotations

import subprocess

import numpy as np

from rss6_pin import Design
from rss6_pin.cli import main
from rss6_pin.viewer import assembled_state, write_scene_html


def test_scene_of_an_assembled_state_is_a_standalone_page(tmp_path):
    theta = np.radians([5.0, 0.0, -5.0, 3.0, 0.0, 2.0])
    path = write_scene_html(Design.paper(), tmp_path / "scene.html", theta_rad=theta)
    page = path.read_text()
    assert page.lstrip().startswith("<!DOCTYPE html>") and "MeshCat" in page
    assert len(page) > 100_000  # the viewer's code and the scene travel inside the page
    _, state = assembled_state(Design.paper(), theta)
    assert state.closure_position_m < 1e-12  # what is drawn is on the constraint manifold
    leftover = subprocess.run(["pgrep", "-f", "meshcat-server"], capture_output=True, text=True).stdout
    assert leftover.strip() == ""


def test_view_command_refuses_an_unreachable_pose(tmp_path, capsys):
    assert main(["view", "--out", str(tmp_path / "x.html"), "--offset", "0", "0", "300"]) == 2
    assert "Γ" in capsys.readouterr().err
    assert not (tmp_path / "x.html").exists()
