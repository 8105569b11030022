"""The pages ``rss6 view`` makes, chosen from its options: a state, a replay, a workspace cloud.

:func:`page_for_view` picks the source (a pose or motor angles, a paper experiment, a simulated run, a
sweep's workspace), builds the page and says what to print (the closure check of a ``--check`` scene).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.limits import MARGIN_LABELS

_MM = 1e-3


@dataclass(frozen=True)
class View:
    """A page to export, the lines to print about it, and the instant a screenshot of it shows [s]."""

    html: str
    report_lines: tuple[str, ...]
    at_s: float | None


def page_for_view(design: Design, design_label: str, theta_deg=None, pose=None, check: bool = False,
                  trajectory: tuple[str, str] | None = None, run: str | os.PathLike | None = None,
                  run_name: str | None = None, workspace: str | os.PathLike | None = None,
                  fps: float | None = None, at_s: float | None = None, max_points: int | None = None,
                  mesh: bool = False) -> View:
    """Build the page of one ``rss6 view`` invocation (at most one of trajectory, run, workspace).

    ``max_points`` bounds the points of a workspace cloud (:func:`rss6_pin.viz.replay.workspace_scene`); with
    ``mesh`` the workspace is drawn as its boundary mesh instead (:func:`rss6_pin.viz.replay.workspace_mesh_scene`).
    """
    from . import replay

    fps = replay.REPLAY_FPS if fps is None else float(fps)
    if trajectory is not None:
        case, kind = trajectory
        case_design = replay.case_design(design, case)
        motion = replay.trajectory_motion(case_design, case, kind, fps)
        return _replay_view(case_design, motion, design_label, fps, at_s, default_fraction=0.25)
    if run is not None:
        return _replay_view(design, replay.load_run(run, run_name), design_label, fps, at_s, default_fraction=0.5)
    if mesh and workspace is None:
        raise InvalidInputError("--mesh", True, "applies to --workspace DIR only")
    if workspace is not None:
        scene = (replay.workspace_mesh_scene(design, *replay.load_workspace_mesh(workspace), design_label) if mesh
                 else replay.workspace_scene(design, replay.load_workspace(workspace), design_label, max_points))
        return View(scene.html(), (), None)
    if at_s is not None:
        raise InvalidInputError("--at", at_s, "applies to a replay (--trajectory or --run) only")
    from .viewer import assembled_state, build_scene

    theta = None if theta_deg is None else np.radians(theta_deg)
    exact, state = assembled_state(design, theta, None if theta is not None else pose)
    scene = build_scene(exact, state, design_label, check)
    lines = ()
    if check:
        gaps = ", ".join(f"{g / _MM:.3g}" for g in scene.check.gap_m)
        gammas = ", ".join(f"{g / _MM**2:.0f}" for g in scene.check.gamma_m2)
        limits = scene.check.limits
        tilts = "; ".join(f"{np.degrees(a):.1f}/{np.degrees(b):.1f}"
                          for a, b in zip(limits.tilt_a_rad, limits.tilt_b_rad, strict=True))
        margins = ", ".join(f"{label} {getattr(limits.margins, name) * factor:.2f} {unit}"
                            for name, label, unit, factor in MARGIN_LABELS)
        lines = (f"closure gaps |B_i(coupler) - B_i(platform)| [mm]: {gaps}",
                 f"Γ_i [mm²]: {gammas}",
                 f"closure residual: {scene.check.residual_m / _MM:.3g} mm",
                 f"joint tilts at A_i/B_i [deg]: {tilts}",
                 f"limit margins (declared defaults): {margins}",
                 f"admissible: {'yes' if limits.admissible else 'no, a limit is violated'}")
    return View(scene.html(), lines, None)


def _replay_view(design: Design, motion, design_label: str, fps: float, at_s: float | None,
                 default_fraction: float) -> View:
    from .replay import motion_scene

    scene, script = motion_scene(design, motion, design_label, fps)
    duration = float(motion.time_s[-1] - motion.time_s[0])
    if at_s is not None and at_s > duration:
        raise InvalidInputError("--at", at_s, f"must be within the replay's {duration:g} s")
    at = default_fraction * duration if at_s is None else float(at_s)
    return View(scene.html(script), (f"replay: {motion.label}, {duration:g} s",), at)
