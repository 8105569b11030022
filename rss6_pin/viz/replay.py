"""Replays as self-contained animated pages: the paper's experiments, simulated runs, and the workspace.

- :func:`trajectory_motion`: one period of a paper experiment (:func:`rss6_pin.kinematics.trajectory.paper_trajectory`),
  the legs coloured by the exact feed-forward motor torque (:meth:`ExactModel.inverse_dynamics`);
- :func:`load_run`: a run written by ``rss6 reproduce`` as ``DIR/runs/<case>_<trajectory>_<controller>_<plant>.npz``
  (arrays ``time_s (K,)``, ``theta_rad``, ``theta_ref_rad``, ``torque_nm`` (K, 6), ``position_m (K, 3)``,
  ``rotation (K, 3, 3)``), the legs coloured by the motor torque it applied;
- :func:`workspace_scene`: the sweep's ``DIR/points.parquet`` as a point cloud coloured by condition number.

Each frame draws the chain assembled by the exact model at the frame's platform pose.  A page opened with
``#t=SECONDS`` pauses there (used for screenshots of one instant).
"""

from __future__ import annotations

import dataclasses
import html
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import CASE_PAYLOAD_KG

from . import page
from .scene import MachineParts
from .viewer import Scene, build_scene, part_commands

#: Frames per second of a replay page (the motion is resampled to it).
REPLAY_FPS = 20.0
#: Arrays of a run file and the trailing shape of each (K samples).
RUN_ARRAYS = {"time_s": (), "theta_rad": (6,), "theta_ref_rad": (6,), "torque_nm": (6,), "position_m": (3,),
              "rotation": (3, 3)}


@dataclass(frozen=True)
class Motion:
    """A platform motion to replay, sampled at K instants (world frame).

    Attributes
    ----------
    label : str
        What it is (named in the page title).
    time_s : ndarray, shape (K,)
    position_m : ndarray, shape (K, 3)
    rotation : ndarray, shape (K, 3, 3)
    torque_nm : ndarray, shape (K, 6)
        Motor torques [N·m] the legs are coloured by.
    torque_label : str
        Where the torques come from.
    """

    label: str
    time_s: np.ndarray
    position_m: np.ndarray
    rotation: np.ndarray
    torque_nm: np.ndarray
    torque_label: str

    def resampled(self, fps: float) -> Motion:
        """The samples nearest to a uniform grid of ``fps`` frames per second (the first and last kept)."""
        grid = np.arange(self.time_s[0], self.time_s[-1] + 0.5 / fps, 1.0 / fps)
        index = np.unique(np.clip(np.searchsorted(self.time_s, grid), 0, len(self.time_s) - 1))
        return dataclasses.replace(self, time_s=self.time_s[index], position_m=self.position_m[index],
                                   rotation=self.rotation[index], torque_nm=self.torque_nm[index])


def case_design(design: Design, case: str) -> Design:
    """The design with the payload of the paper's case (I: none, II: 0.2 kg), unless it already has one."""
    if case not in CASE_PAYLOAD_KG:
        raise InvalidInputError("case", case, "must be 'I' or 'II'")
    return design if design.payload_mass > 0 else dataclasses.replace(design, payload_mass=CASE_PAYLOAD_KG[case])


def trajectory_motion(design: Design, case: str, kind: str, fps: float = REPLAY_FPS) -> Motion:
    """One period of the paper's experiment ``case`` (I, II) ``kind`` (translation, orientation).

    The torques are the exact model's feed-forward τ = (Jᵀ)⁻¹ (M_x ξ̇ + h_x) of the reference motion.
    """
    path = paper_trajectory(case, kind)
    samples = path.sample(design, np.arange(0.0, path.period_s + 0.5 / fps, 1.0 / fps))
    exact = ExactModel(design)
    torque = np.array([exact.inverse_dynamics(p, r, xi, xi_dot) for p, r, xi, xi_dot in zip(
        samples.position, samples.rotation, samples.twist, samples.twist_dot, strict=True)])
    return Motion(label=f"case {case} {kind} (§5)", time_s=samples.time_s, position_m=samples.position,
                  rotation=samples.rotation, torque_nm=torque, torque_label="exact feed-forward torque")


def run_names(folder: str | os.PathLike) -> list[str]:
    """Names of the runs in ``folder/runs`` (file stems of ``*.npz``), sorted."""
    return sorted(p.stem for p in (Path(folder) / "runs").glob("*.npz"))


def load_run(folder: str | os.PathLike, name: str | None = None) -> Motion:
    """The run ``name`` of a ``rss6 reproduce`` output folder (the only one if ``name`` is None).

    Raises
    ------
    InvalidInputError
        Naming the folder, the run or the array that is missing or malformed, and the runs there are.
    """
    folder = Path(folder)
    names = run_names(folder)
    if not names:
        raise InvalidInputError("run", str(folder), "holds no runs/*.npz (written by rss6 reproduce)")
    if name is None:
        if len(names) > 1:
            raise InvalidInputError("name", None, "the folder holds several runs; choose one: " + ", ".join(names))
        name = names[0]
    if name not in names:
        raise InvalidInputError("name", name, "is not a run of the folder; it holds: " + ", ".join(names))
    with np.load(folder / "runs" / f"{name}.npz") as data:
        arrays = {key: _run_array(data, key, shape) for key, shape in RUN_ARRAYS.items()}
    count = len(arrays["time_s"])
    for key, value in arrays.items():
        if len(value) != count:
            raise InvalidInputError(key, value.shape, f"must hold {count} samples, as time_s does")
    if count < 2 or np.any(np.diff(arrays["time_s"]) <= 0):
        raise InvalidInputError("time_s", f"{count} samples", "must hold at least 2 increasing times")
    return Motion(label=f"run {name}", time_s=arrays["time_s"], position_m=arrays["position_m"],
                  rotation=arrays["rotation"], torque_nm=arrays["torque_nm"], torque_label="motor torque of the run")


def _run_array(data, key: str, shape: tuple[int, ...]) -> np.ndarray:
    if key not in data:
        raise InvalidInputError(key, "missing", f"a run file must hold {', '.join(RUN_ARRAYS)}")
    value = np.asarray(data[key], dtype=float)
    if value.ndim != 1 + len(shape) or value.shape[1:] != shape:
        raise InvalidInputError(key, value.shape, f"must have shape (K, {', '.join(map(str, shape))})".replace(
            "(K, )", "(K,)"))
    if not np.all(np.isfinite(value)):
        raise InvalidInputError(key, "non-finite values", "must be finite")
    return value


def torque_rgb(torque_nm: np.ndarray, low_nm: float, high_nm: float) -> np.ndarray:
    """Colours (..., 3) of torques on the sequential map "plasma" from ``low_nm`` (dark) to ``high_nm`` (yellow)."""
    from matplotlib import colormaps

    return colormaps["plasma"](np.clip((torque_nm - low_nm) / max(high_nm - low_nm, 1e-12), 0.0, 1.0))[..., :3]


def color_bar(low: float, high: float, label: str, colormap: str) -> str:
    """A caption line: ``label``, then a CSS gradient of ``colormap`` between the printed limits."""
    from matplotlib import colormaps

    stops = ", ".join(f"#{page.hex_color(colormaps[colormap](x)[:3]):06x}" for x in np.linspace(0, 1, 9))
    return (f"<p>{html.escape(label)}<br>{low:.3g} "
            f'<span class="bar" style="background:linear-gradient(to right, {stops})"></span> {high:.3g}</p>')


_REPLAY_SCRIPT = """
const rss6Clock = document.getElementById("rss6-time");
setInterval(() => { rss6Clock.textContent = viewer.animator.time.toFixed(2); }, 100);
const rss6At = location.hash.match(/t=([0-9.]+)/);
if (rss6At) {
  const t = parseFloat(rss6At[1]);
  viewer.animator.pause();
  viewer.animator.seek(t);
  viewer.animator.display_progress(t);
  rss6Clock.textContent = t.toFixed(2);
}
"""


def motion_scene(design: Design, motion: Motion, design_label: str = "paper (Table I)",
                 fps: float = REPLAY_FPS) -> tuple[Scene, str]:
    """The animated scene of ``motion`` and the page script that shows the time (and honours ``#t=``)."""
    motion = motion.resampled(fps)
    exact = ExactModel(design)
    parts = MachineParts(exact)
    states = [exact.assemble(p, r) for p, r in zip(motion.position_m, motion.rotation, strict=True)]
    placements = np.array([parts.placements(state.q) for state in states])  # (K, P, 4, 4)
    low, high = float(np.min(motion.torque_nm)), float(np.max(motion.torque_nm))
    colours = torque_rgb(motion.torque_nm, low, high)  # (K, 6, 3)
    first = build_scene(exact, states[0], design_label)
    tracks: dict[str, list[dict]] = {}
    for k, part in enumerate(parts.parts):
        path = f"{page.ROOT}/{part.name}"
        tracks[path] = page.pose_tracks(np.array([page.mesh_transform(part.shape, m) for m in placements[:, k]]))
        if part.leg is not None:
            tracks[f"{path}/<object>"] = [page.color_track(colours[:, part.leg - 1])]
    commands = (page.stage_commands(page.camera_view(design)) + part_commands(parts, placements[0], colours[0])
                + [page.animation_command(tracks, fps, repetitions=1000)])
    closure = max(state.closure_position_m for state in states)
    payload = f", payload {design.payload_mass:g} kg" if design.payload_mass > 0 else ""
    title = f"rss6 replay — {motion.label} — {design_label}{payload}"
    caption = (f"<h1>{html.escape(title)}</h1>t = <span id=\"rss6-time\">0.00</span> s of "
               f"{motion.time_s[-1] - motion.time_s[0]:.2f} s ({len(states)} frames at {fps:g} fps); "
               f"closure residual ≤ {closure / 1e-3:.2g} mm"
               + color_bar(low, high, f"legs: {motion.torque_label} [N·m]", "plasma"))
    return Scene(title=title, caption_html=caption, commands=commands, check=first.check), _REPLAY_SCRIPT


def write_replay_html(design: Design, motion: Motion, path: str | os.PathLike,
                      design_label: str = "paper (Table I)", fps: float = REPLAY_FPS) -> Path:
    """Write the animated replay of ``motion`` as one standalone page, atomically."""
    from rss6_pin.files import write_text_atomic

    scene, script = motion_scene(design, motion, design_label, fps)
    return write_text_atomic(path, scene.html(script))


# ----------------------------------------------------------------------------- workspace
WORKSPACE_COLUMNS = ("x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", "reachable", "min_gamma_m2",
                     "condition")


def load_workspace(folder: str | os.PathLike):
    """The sweep's ``folder/points.parquet`` as a pandas DataFrame (columns :data:`WORKSPACE_COLUMNS`).

    Raises
    ------
    ImportError
        Without pandas (and a Parquet engine): the message says what to install.
    InvalidInputError
        If the file or a column is missing.
    """
    path = Path(folder) / "points.parquet"
    try:
        import pandas as pd
    except ImportError as exc:
        raise InvalidInputError("workspace", str(path), "reading it needs pandas and pyarrow: "
                                "pip install pandas pyarrow") from exc
    if not path.is_file():
        raise InvalidInputError("workspace", str(folder), "holds no points.parquet (written by the sweeps)")
    try:
        table = pd.read_parquet(path)
    except ImportError as exc:
        raise InvalidInputError("workspace", str(path), f"reading Parquet needs pyarrow: pip install pyarrow ({exc})"
                                ) from exc
    missing = [c for c in WORKSPACE_COLUMNS if c not in table.columns]
    if missing:
        raise InvalidInputError("workspace", str(path), "lacks the columns " + ", ".join(missing))
    return table


#: The boundary mesh ``rss6 workspace`` writes (millimetres), which ``rss6 view --workspace DIR --mesh`` draws.
MESH_FILE = "workspace.stl"
#: Colour of the drawn workspace boundary (rgba): a light blue, see-through so that the machine shows inside.
MESH_RGBA = (0.25, 0.55, 0.95, 0.45)


def load_workspace_mesh(folder: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """The vertices [m] (V, 3) and triangles (F, 3) of the sweep's ``folder/workspace.stl`` (written in mm).

    Raises
    ------
    InvalidInputError
        If the file is missing or holds no triangle.
    """
    import trimesh  # lazy: only this view reads meshes

    path = Path(folder) / MESH_FILE
    if not path.is_file():
        raise InvalidInputError("workspace", str(folder), f"holds no {MESH_FILE} (written by rss6 workspace)")
    try:
        mesh = trimesh.load_mesh(path, file_type="stl")
    except (ValueError, OSError) as exc:
        raise InvalidInputError("workspace", str(path), f"is not a readable STL mesh ({exc})") from exc
    if len(mesh.faces) == 0:
        raise InvalidInputError("workspace", str(path), "holds no triangle")
    return np.asarray(mesh.vertices) * 1e-3, np.asarray(mesh.faces)


def workspace_mesh_scene(design: Design, vertices_m: np.ndarray, faces: np.ndarray,
                         design_label: str = "paper (Table I)") -> Scene:
    """The workspace's boundary mesh, see-through, with the machine at home inside it."""
    extent = (vertices_m.max(axis=0) - vertices_m.min(axis=0)) * 1e3
    caption = (f"the boundary of the position workspace ({len(faces)} triangles, {extent[0]:.0f} × {extent[1]:.0f} × "
               f"{extent[2]:.0f} mm), the machine at home")
    return _workspace_at_home(design, design_label, caption,
                              page.triangles_command(f"{page.ROOT}/workspace", vertices_m, faces, MESH_RGBA))


def _workspace_at_home(design: Design, design_label: str, caption_html: str, drawn: dict) -> Scene:
    """The machine at home, titled as a workspace page, with the meshcat command ``drawn`` (a cloud or a mesh)."""
    exact = ExactModel(design)
    home = build_scene(exact, exact.assemble(*home_pose(design)), design_label)
    return Scene(title=f"rss6 workspace — {design_label}",
                 caption_html=f"<h1>rss6 workspace — {html.escape(design_label)}</h1>{caption_html}",
                 commands=[*home.commands, drawn], check=home.check)


def workspace_scene(design: Design, table, design_label: str = "paper (Table I)",
                    max_points: int | None = None) -> Scene:
    """The points of a sweep as a cloud coloured by log10(condition number), the machine at home.

    The points drawn are the position grid's poses in the workspace where the table says (``rss6 workspace``'s
    ``in_workspace``), else every reachable one.  With ``max_points``, a larger cloud is thinned to that many points
    drawn at random (seed 0, in the table's order), so that the page stays small enough for a browser; the caption
    says how many are drawn.
    """
    from matplotlib import colormaps

    drawn_rows = table["reachable"].astype(bool) & table["condition"].notna()
    if "in_workspace" in table.columns:
        drawn_rows &= table["in_workspace"].astype(bool) & (table["workspace"] == "position")
    reachable = table[drawn_rows]
    if len(reachable) == 0:
        raise InvalidInputError("workspace", f"{len(table)} points", "holds no reachable point to draw")
    total = len(reachable)
    if max_points is not None and total > max_points:
        reachable = reachable.iloc[np.sort(np.random.default_rng(0).choice(total, max_points, replace=False))]
    points = reachable[["x_m", "y_m", "z_m"]].to_numpy(dtype=float)
    log_condition = np.log10(reachable["condition"].to_numpy(dtype=float))
    low, high = float(log_condition.min()), float(log_condition.max())
    rgb = colormaps["viridis"]((log_condition - low) / max(high - low, 1e-12))[:, :3]
    drawn = "" if len(reachable) == total else f" ({len(reachable)} of them drawn, at random)"
    which = ("in the position workspace" if "in_workspace" in table.columns else
             "reachable (positions only; several orientations may share one)")
    caption = (f"{total} of the {len(table)} poses of the table {which}{drawn}"
               + color_bar(10**low, 10**high, "condition number of [J_v, J_ω / r_p] (log scale)", "viridis"))
    return _workspace_at_home(design, design_label, caption,
                              page.points_command(f"{page.ROOT}/workspace", points, rgb, size_m=0.006))
