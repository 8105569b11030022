"""Meshcat scenes of the manipulator at one assembled state, as standalone pages (and PNGs).

What is drawn is what is simulated: the parts of :mod:`rss6_pin.viz.scene` placed by the Pinocchio model of an
:class:`~rss6_pin.dynamics.exact.ExactModel` at an assembled state, framed by :func:`rss6_pin.viz.page.camera_view`:

>>> from rss6_pin import Design
>>> from rss6_pin.viz.viewer import write_scene_html
>>> write_scene_html(Design.paper(), "home.html", check=True)          # doctest: +SKIP

A ``check`` scene draws each closure point B_i twice (yellow: where the platform puts it; magenta, smaller,
inside it: where the coupler end puts it), the motor axes and the frames, colours the legs by Γ_i (Eq. 4,
red at the type I boundary) and prints the gap of every loop.  No server is started: the page is written
directly (:mod:`rss6_pin.viz.page`); :mod:`rss6_pin.viz.live` serves the interactive viewer.
"""

from __future__ import annotations

import html
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel, State
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import write_text_atomic
from rss6_pin.kinematics.limits import MARGIN_LABELS, PoseLimits
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy_from_matrix

from . import page
from .scene import ClosureCheck, MachineParts, closure_check

_MM = 1e-3


def assembled_state(design: Design, theta_rad: ArrayLike | None = None,
                    pose: tuple[ArrayLike, ArrayLike] | None = None,
                    exact: ExactModel | None = None) -> tuple[ExactModel, State]:
    """The model and its state at motor angles θ [rad] (FK), or at a platform pose (IK), or at home.

    Raises
    ------
    InvalidInputError
        If both ``theta_rad`` and ``pose`` are given (one of them would be silently dropped).
    """
    if theta_rad is not None and pose is not None:
        raise InvalidInputError("theta_rad", "given with a pose", "give motor angles or a pose, not both")
    model = ExactModel(design) if exact is None else exact
    if theta_rad is not None:
        return model, model.assemble_motors(theta_rad)
    return model, model.assemble(*(pose if pose is not None else home_pose(design)))


def pose_label(design: Design, position_m: np.ndarray, rotation: np.ndarray) -> str:
    """``home pose`` or the offset from home [mm] and roll/pitch/yaw [deg] of a pose."""
    offset_mm = (np.asarray(position_m) - home_pose(design)[0]) / _MM
    angles_deg = np.degrees(rpy_from_matrix(np.asarray(rotation)))
    offset_mm, angles_deg = np.round(offset_mm, 3) + 0.0, np.round(angles_deg, 3) + 0.0
    if not (np.any(offset_mm) or np.any(angles_deg)):
        return "home pose"
    return ("offset ({:g}, {:g}, {:g}) mm from home, ".format(*offset_mm)
            + "roll/pitch/yaw ({:g}, {:g}, {:g})°".format(*angles_deg))


@dataclass(frozen=True)
class Scene:
    """A finished scene: its page title, caption (HTML), meshcat commands and closure check."""

    title: str
    caption_html: str
    commands: list
    check: ClosureCheck

    def html(self, script: str = "") -> str:
        """The standalone page (see :func:`rss6_pin.viz.page.page_html`)."""
        return page.page_html(self.title, self.caption_html, self.commands, script)


def gamma_rgb(gamma_m2: np.ndarray, gamma_home_m2: np.ndarray) -> np.ndarray:
    """Colours (6, 3) of Γ_i / Γ_i(home) on red (0, the type I boundary) → yellow → green (≥ 1)."""
    from matplotlib import colormaps

    fraction = np.clip(np.asarray(gamma_m2) / np.asarray(gamma_home_m2), 0.0, 1.0)
    return colormaps["RdYlGn"](0.05 + 0.9 * fraction)[:, :3]


def part_commands(parts: MachineParts, placements: np.ndarray, leg_rgb: np.ndarray | None = None) -> list[dict]:
    """Create every part and put it at its world placement; legs coloured by ``leg_rgb`` (6, 3) if given."""
    commands = []
    for part, world in zip(parts.parts, placements, strict=True):
        rgba = part.rgba if leg_rgb is None or part.leg is None else (*leg_rgb[part.leg - 1], 1.0)
        path = f"{page.ROOT}/{part.name}"
        commands.append(page.object_command(path, part.shape, part.radius_m, part.length_m, rgba))
        commands.append(page.transform_command(path, page.mesh_transform(part.shape, world)))
    return commands


def limits_html(limits: PoseLimits) -> str:
    """The margin of every declared limit as a table (a violated one in red) and whether the pose is admissible."""
    rows = "".join(
        f"<tr><td>{html.escape(label)}</td><td{' class=bad' if getattr(limits.margins, name) <= 0 else ''}>"
        f"{getattr(limits.margins, name) * factor:.2f} {unit}</td></tr>"
        for name, label, unit, factor in MARGIN_LABELS)
    verdict = "admissible" if limits.admissible else "<b class=bad>not admissible</b>"
    return (f"<table><tr><th>limit (declared defaults)</th><th>margin</th></tr>{rows}</table>"
            f"<p>{verdict}: every margin &gt; 0 is needed (the paper gives none of these limits)</p>")


def _check_caption(check: ClosureCheck, leg_rgb: np.ndarray) -> str:
    rows = []
    tilt_a, tilt_b = np.degrees(check.limits.tilt_a_rad), np.degrees(check.limits.tilt_b_rad)
    for i in range(6):
        gap_mm = check.gap_m[i] / _MM
        flag = ' class="bad"' if gap_mm >= 0.001 else ""
        rows.append(f'<tr><td><span class="swatch" style="background:#{page.hex_color(leg_rgb[i]):06x}"></span> '
                    f"{i + 1}</td><td>{check.gamma_m2[i] / _MM**2:.0f}</td><td{flag}>{gap_mm:.3f}</td>"
                    f"<td>{tilt_a[i]:.1f}</td><td>{tilt_b[i]:.1f}</td></tr>")
    return ("<p>B<sub>i</sub>: yellow where the platform puts it, magenta where the coupler end does (hidden "
            "inside the yellow when the loop closes); legs coloured by Γ<sub>i</sub>/Γ<sub>i</sub>(home): red 0 "
            "(type I boundary) → green ≥ 1</p>"
            "<table><tr><th>leg</th><th>Γ<sub>i</sub> [mm²]</th><th>gap [mm]</th><th>tilt A<sub>i</sub> [°]</th>"
            "<th>tilt B<sub>i</sub> [°]</th></tr>" + "".join(rows)
            + f'</table><p>closure residual: <b{" class=bad" if check.residual_m >= 1e-6 else ""}>'
            f"{check.residual_m / _MM:.3g} mm</b></p>" + limits_html(check.limits))


def build_scene(exact: ExactModel, state: State, design_label: str = "paper (Table I)", check: bool = False,
                extra_caption: str = "") -> Scene:
    """The framed scene of ``exact`` at ``state`` (every part placed by the Pinocchio model)."""
    design = exact.design
    parts = MachineParts(exact, check=check)
    closure = closure_check(exact, state)
    leg_rgb = gamma_rgb(closure.gamma_m2, closure.gamma_home_m2) if check else None
    where = pose_label(design, state.position, state.rotation)
    payload = f", payload {design.payload_mass:g} kg" if design.payload_mass > 0 else ""
    title = f"rss6 — {design_label}{payload} — {where}"
    caption = f"<h1>{html.escape(title)}</h1>"
    caption += "θ = (" + ", ".join(f"{v:.2f}" for v in np.round(np.degrees(state.theta), 2) + 0.0) + ")°"
    if check:
        caption += _check_caption(closure, leg_rgb)
    caption += extra_caption
    commands = page.stage_commands(page.camera_view(design)) + part_commands(parts, parts.placements(state.q),
                                                                             leg_rgb)
    return Scene(title=title, caption_html=caption, commands=commands, check=closure)


def scene_html(design: Design, theta_rad: ArrayLike | None = None, pose: tuple[ArrayLike, ArrayLike] | None = None,
               check: bool = False, design_label: str = "paper (Table I)") -> str:
    """The framed scene at motor angles θ [rad], or a pose, or home, as the text of one standalone page.

    For a report's file set: ``files["scene.html"] = scene_html(design)`` and ``report.scene("scene.html", ...)``.
    """
    exact, state = assembled_state(design, theta_rad, pose)
    return build_scene(exact, state, design_label, check).html()


def write_scene_html(design: Design, path: str | os.PathLike, theta_rad: ArrayLike | None = None,
                     pose: tuple[ArrayLike, ArrayLike] | None = None, check: bool = False,
                     design_label: str = "paper (Table I)") -> Path:
    """Write :func:`scene_html` to ``path`` atomically.

    The page needs no server and references no external resource: open it in any browser.
    """
    return write_text_atomic(path, scene_html(design, theta_rad, pose, check, design_label))
