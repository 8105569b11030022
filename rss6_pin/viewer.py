"""Meshcat scenes of the manipulator: a live viewer, or a standalone HTML file for visual checks.

The scene is the URDF's visual geometry (base disc, input links, couplers, platform) at an
assembled state of :class:`~rss6_pin.exact.ExactModel`, so what is drawn is what is simulated:

>>> from rss6_pin import Design
>>> from rss6_pin.viewer import write_scene_html
>>> write_scene_html(Design.paper(), "home.html")          # doctest: +SKIP

meshcat is imported lazily (it starts a local server process for each scene).
"""

from __future__ import annotations

import os
from pathlib import Path

import pinocchio as pin
from numpy.typing import ArrayLike

from .design import Design
from .exact import ExactModel, State
from .files import write_text_atomic
from .kinematics import home_pose
from .urdf import urdf_string


def _meshcat():
    try:
        import meshcat
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as exc:  # pragma: no cover - meshcat is a declared dependency
        raise ImportError("the viewer needs meshcat: pip install meshcat") from exc
    return meshcat, MeshcatVisualizer


def assembled_state(design: Design, theta_rad: ArrayLike | None = None,
                    pose: tuple[ArrayLike, ArrayLike] | None = None) -> tuple[ExactModel, State]:
    """The model and its state at motor angles θ, or at a platform pose, or at home."""
    model = ExactModel(design)
    if theta_rad is not None:
        return model, model.assemble_motors(theta_rad)
    return model, model.assemble(*(pose if pose is not None else home_pose(design)))


def show(design: Design, theta_rad: ArrayLike | None = None, pose: tuple[ArrayLike, ArrayLike] | None = None):
    """Open a live meshcat viewer on the assembled state; returns the pinocchio ``MeshcatVisualizer``.

    Its ``viewer.url()`` is the page to open; ``display(q)`` moves the machine.
    """
    meshcat, visualizer_class = _meshcat()
    model, state = assembled_state(design, theta_rad, pose)
    geometry = pin.buildGeomFromUrdfString(model.model, urdf_string(design), pin.GeometryType.VISUAL)
    visualizer = visualizer_class(model.model, geometry, geometry)
    visualizer.initViewer(viewer=meshcat.Visualizer(), loadModel=True)
    visualizer.display(state.q)
    return visualizer


def write_scene_html(design: Design, path: str | os.PathLike, theta_rad: ArrayLike | None = None,
                     pose: tuple[ArrayLike, ArrayLike] | None = None) -> Path:
    """Write the scene as one standalone HTML page (meshcat's static export), atomically.

    The page needs no server: open it in any browser.
    """
    visualizer = show(design, theta_rad, pose)
    try:
        return write_text_atomic(path, visualizer.viewer.static_html())
    finally:
        visualizer.viewer.window.server_proc.kill()
