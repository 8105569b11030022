"""Meshcat commands and the standalone page that runs them, written without a meshcat server.

meshcat's own static export needs a running server (a ZeroMQ subprocess and a web port) that records the
scene and hands it back.  Here the commands are lowered and msgpack-encoded by meshcat's own classes and
written straight into one HTML page with meshcat's viewer code inline, so a page needs no port, no process
and no network: it references no http(s) resource at all.

The camera, grid and axes are framed for the machine (:func:`camera_view`); a caption names the design and
the pose.  meshcat is imported lazily; without it, :class:`MeshcatMissingError` says how to install it.
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from rss6_pin.design import Design
from rss6_pin.errors import MeshcatMissingError

from .browser import ERROR_HOOK

#: Root of the machine in the meshcat scene tree.
ROOT = "/meshcat/rss6"
#: Vertical field of view of the framed camera [deg].
FOV_DEG = 35.0
#: Elevation of the camera above the horizontal plane [deg] and its azimuth from the world x axis [deg].
ELEVATION_DEG, AZIMUTH_DEG = 55.0, -62.0
#: Fraction of the window's height the machine's bounding sphere is framed to fill.
FILL = 1.0
#: meshcat's built-in grid is 20 m wide in 40 cells and its axes are 0.5 m long (viewer/src/index.js).
_MESHCAT_GRID_M, _MESHCAT_AXES_M = 20.0, 0.5
#: Meshcat's cylinder lies along its local y; a part's axis is its local z: this rotation maps y onto z.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def _meshcat():
    try:
        with warnings.catch_warnings():  # meshcat's package import pulls in its ZeroMQ server (not used here)
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat.commands
            import meshcat.geometry
            import meshcat.path
            import umsgpack
    except ImportError as exc:
        raise MeshcatMissingError() from exc
    return meshcat, umsgpack


@dataclass(frozen=True)
class CameraView:
    """Where the camera looks from, in the world frame (z up).

    Attributes
    ----------
    target_m : ndarray, shape (3,)
        The point the camera orbits about and looks at [m].
    position_m : ndarray, shape (3,)
        The camera's position [m].
    fov_deg : float
        Vertical field of view [deg].
    size_m : float
        Radius of the sphere that bounds the machine [m]; the grid and axes are scaled to it.
    """

    target_m: np.ndarray
    position_m: np.ndarray
    fov_deg: float
    size_m: float


def camera_view(design: Design) -> CameraView:
    """Frame the whole machine from above at an angle, from the design's size.

    The machine lies in a cylinder of radius r_b + l1 (an input link's tip at most) from the base plane to
    the platform at z_home + l1; its bounding sphere about mid-height is framed to fill :data:`FILL` of the
    window's height from a distance d = ρ / (FILL · sin(fov/2)).
    """
    reach_m = design.r_b + design.l1
    height_m = design.z_home + design.l1
    target = np.array([0.0, 0.0, 0.35 * height_m])
    radius = float(np.hypot(reach_m, 0.5 * height_m))
    distance = radius / (FILL * np.sin(np.radians(FOV_DEG) / 2))
    elevation, azimuth = np.radians(ELEVATION_DEG), np.radians(AZIMUTH_DEG)
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                          np.sin(elevation)])
    return CameraView(target_m=target, position_m=target + distance * direction, fov_deg=FOV_DEG, size_m=radius)


def transform_command(path: str, matrix: np.ndarray) -> dict:
    return {"type": "set_transform", "path": path, "matrix": [float(v) for v in np.asarray(matrix).T.ravel()]}


def property_command(path: str, name: str, value) -> dict:
    return {"type": "set_property", "path": path, "property": name, "value": value}


def _scaled(scale: float, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    matrix = np.diag([scale, scale, scale, 1.0])
    matrix[:3, 3] = offset
    return matrix


def stage_commands(view: CameraView) -> list[dict]:
    """Camera, light background, and meshcat's grid and axes scaled to the machine."""
    camera_local = view.position_m - view.target_m  # meshcat's camera sits in a frame rotated by +90° about x
    return [
        transform_command("/Cameras/default", _scaled(1.0, view.target_m)),
        property_command("/Cameras/default/rotated/<object>", "position",
                      [float(camera_local[0]), float(camera_local[2]), float(-camera_local[1])]),
        property_command("/Cameras/default/rotated/<object>", "fov", view.fov_deg),
        property_command("/Background", "top_color", [1.0, 1.0, 1.0]),
        property_command("/Background", "bottom_color", [0.82, 0.85, 0.9]),
        transform_command("/Grid", _scaled(4.0 * view.size_m / _MESHCAT_GRID_M)),
        transform_command("/Axes", _scaled(0.3 * view.size_m / _MESHCAT_AXES_M)),
    ]


def object_command(path: str, shape: str, radius_m: float, length_m: float, rgba) -> dict:
    """Create one solid (a cylinder along meshcat's y, or a sphere) at ``path``."""
    meshcat, _ = _meshcat()
    geometry = (meshcat.geometry.Cylinder(length_m, radius_m) if shape == "cylinder"
                else meshcat.geometry.Sphere(radius_m))
    material = meshcat.geometry.MeshLambertMaterial(color=hex_color(rgba[:3]), opacity=float(rgba[3]))
    return meshcat.commands.SetObject(geometry, material, meshcat.path.Path(tuple(path.strip("/").split("/")))).lower()


def points_command(path: str, points_m: np.ndarray, rgb: np.ndarray, size_m: float) -> dict:
    """A point cloud: ``points_m`` (N, 3) world positions, ``rgb`` (N, 3) colours in 0..1."""
    meshcat, _ = _meshcat()
    geometry = meshcat.geometry.PointsGeometry(np.asarray(points_m, np.float32).T, np.asarray(rgb, np.float32).T)
    material = meshcat.geometry.PointsMaterial(size=size_m)
    return meshcat.commands.SetObject(geometry, material, meshcat.path.Path(tuple(path.strip("/").split("/")))).lower()


def triangles_command(path: str, vertices_m: np.ndarray, faces: np.ndarray, rgba) -> dict:
    """A triangle mesh: ``vertices_m`` (V, 3) world positions, ``faces`` (F, 3) vertex indices, one colour (rgba in
    0..1; an opacity below 1 draws it see-through, both sides lit)."""
    meshcat, _ = _meshcat()
    geometry = meshcat.geometry.TriangularMeshGeometry(np.asarray(vertices_m, np.float32), np.asarray(faces, np.int32))
    material = meshcat.geometry.MeshLambertMaterial(color=hex_color(rgba[:3]), opacity=float(rgba[3]),
                                                    transparent=bool(rgba[3] < 1.0))
    return meshcat.commands.SetObject(geometry, material, meshcat.path.Path(tuple(path.strip("/").split("/")))).lower()


def mesh_transform(shape: str, world: np.ndarray) -> np.ndarray:
    """The meshcat transform of a part whose axis is its local z (a meshcat cylinder's is its y)."""
    return world @ _Y_TO_Z if shape == "cylinder" else world


def hex_color(rgb) -> int:
    """0xRRGGBB of three floats in 0..1."""
    r, g, b = (round(255 * min(max(float(c), 0.0), 1.0)) for c in rgb)
    return (r << 16) | (g << 8) | b


def animation_command(tracks: dict[str, list[dict]], fps: float, repetitions: int = 1) -> dict:
    """A meshcat animation: ``tracks`` maps a scene path to its keyframed tracks (see :func:`pose_tracks`)."""
    return {
        "type": "set_animation", "path": "",
        "animations": [{"path": path, "clip": {"fps": float(fps), "name": "default", "tracks": clip}}
                       for path, clip in tracks.items()],
        "options": {"play": True, "repetitions": int(repetitions)},
    }


def pose_tracks(matrices: np.ndarray) -> list[dict]:
    """Position and quaternion keyframes (one per frame index) of a (K, 4, 4) stack of transforms."""
    positions = matrices[:, :3, 3]
    quaternions = [pin.Quaternion(m[:3, :3]).coeffs() for m in matrices]  # (x, y, z, w), three.js order
    return [
        {"name": ".position", "type": "vector3",
         "keys": [{"time": k, "value": [float(v) for v in p]} for k, p in enumerate(positions)]},
        {"name": ".quaternion", "type": "quaternion",
         "keys": [{"time": k, "value": [float(v) for v in q]} for k, q in enumerate(quaternions)]},
    ]


def color_track(rgb: np.ndarray) -> dict:
    """Colour keyframes of a mesh's material, ``rgb`` (K, 3) in 0..1."""
    return {"name": ".material.color", "type": "color",
            "keys": [{"time": k, "value": [float(v) for v in c]} for k, c in enumerate(rgb)]}


def encode(commands: list[dict]) -> list[str]:
    """Each command as base64 of its msgpack bytes, the form meshcat's viewer decodes."""
    _, umsgpack = _meshcat()
    return [base64.b64encode(umsgpack.packb(command)).decode("ascii") for command in commands]


def _viewer_code() -> str:
    meshcat, _ = _meshcat()
    return (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")


_STYLE = """
body{margin:0;font-family:sans-serif}
#meshcat-pane{width:100vw;height:100vh;overflow:hidden}
#rss6-caption{position:absolute;left:8px;top:6px;max-width:31vw;background:rgba(255,255,255,0.82);
 padding:5px 8px;border-radius:4px;font-size:12px;line-height:1.35;color:#111;pointer-events:none}
#rss6-caption h1{font-size:14px;margin:0 0 3px 0}
#rss6-caption table{border-collapse:collapse;font-variant-numeric:tabular-nums}
#rss6-caption td,#rss6-caption th{padding:0 6px;text-align:right;white-space:nowrap}
#rss6-caption .bad{color:#c00;font-weight:bold}
.swatch{display:inline-block;width:10px;height:10px;border:1px solid #444;vertical-align:middle}
.bar{display:inline-block;width:160px;height:10px;border:1px solid #444;vertical-align:middle}
"""


def page_html(title: str, caption_html: str, commands: list[dict], script: str = "") -> str:
    """One standalone page: meshcat's viewer code, the encoded scene, a caption over the scene.

    Parameters
    ----------
    title : str
        The page title (plain text).
    caption_html : str
        HTML shown at the top left (already escaped where needed).
    commands : list of dict
        Lowered meshcat commands, run in order when the page loads.
    script : str
        More JavaScript run after the scene is built (``viewer`` is the meshcat viewer).
    """
    return "\n".join([
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        f"<style>{_STYLE}</style>", ERROR_HOOK, "</head><body>",
        '<div id="meshcat-pane"></div>',
        f'<div id="rss6-caption">{caption_html}</div>',
        f"<script>{_viewer_code()}</script>",
        "<script>",
        'var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));',
        f"const RSS6_SCENE = {json.dumps(encode(commands))};",
        "for (const c of RSS6_SCENE) {",
        "  viewer.handle_command_bytearray(Uint8Array.from(atob(c), (ch) => ch.charCodeAt(0)));",
        "}",
        script,
        "</script>",
        "</body></html>",
        "",
    ])
