"""The open-tree URDF of a 6-RSS manipulator.

URDF describes trees and has no spherical joint, so the mechanism is cut open:

- the platform is a free body (``floating`` joint from ``world``);
- leg i is a chain ``world → motor_i`` (revolute about z⁽ⁱ⁾, angle θ_i)
  ``→ input_link_i → a_i_1`` (revolute, parallel to the motor axis)
  ``→ gimbal_i → a_i_2`` (revolute, perpendicular to the first and to the coupler)
  ``→ coupler_i``;
- each loop is closed later by a 3-D point constraint between the frame
  ``b_i_coupler`` (coupler end) and ``b_i_platform`` (platform point B_i), see
  :mod:`rss6_pin.dynamics.model`.

The two revolutes at A_i are a universal joint, not a spherical one.  This is
exact because the coupler is axisymmetric: no force drives its spin, which stays
zero (SPEC), so its axial inertia never enters the dynamics and is left out of
the URDF.  ``a_joint="gimbal"`` writes a third revolute about the coupler axis
and keeps the axial inertia; the tests show that both give the same dynamics.

Every joint is zero at the home pose (R = I, θ = 0): a viewer shows the
assembled machine at the zero configuration.  The motor rotor inertia J_m is not
a URDF quantity; :mod:`rss6_pin.dynamics.model` adds it as joint armature.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import write_text_atomic
from rss6_pin.kinematics.position import base_points, home_pose, input_link_tips, platform_points, track_rotations
from rss6_pin.kinematics.rotations import rpy_from_matrix

AJoint = Literal["universal", "gimbal"]


def _vec(values: np.ndarray) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _origin(xyz: np.ndarray, rotation: np.ndarray | None = None) -> str:
    rpy = np.zeros(3) if rotation is None else rpy_from_matrix(rotation)
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _inertial(mass: float, com: np.ndarray, diagonal: tuple[float, float, float]) -> str:
    ixx, iyy, izz = (f"{v:.17g}" for v in diagonal)
    return (
        f'<inertial>{_origin(com)}<mass value="{mass:.17g}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>'
    )


def _visual(material: str, cylinder: tuple[float, float], along_x: bool, offset: np.ndarray) -> str:
    """A cylinder (radius, length); URDF cylinders lie along z, so rotate to x if asked."""
    radius, length = cylinder
    rotation = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]) if along_x else None
    return (
        f'<visual>{_origin(offset, rotation)}<geometry><cylinder radius="{radius:.6g}" '
        f'length="{length:.17g}"/></geometry><material name="{material}"/></visual>'
    )


def _rod(mass: float, radius: float, length: float, axial: bool) -> tuple[float, float, float]:
    """Principal inertias of a solid cylinder along x about its centre (axial term optional)."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return (0.5 * mass * radius**2 if axial else 0.0, transverse, transverse)


def _joint(name: str, kind: str, parent: str, child: str, origin: str, axis: str | None = None) -> str:
    body = f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>{origin}'
    if axis is not None:
        body += f'<axis xyz="{axis}"/><limit lower="-3.14159265" upper="3.14159265" effort="100" velocity="100"/>'
    return body + "</joint>"


def coupler_frames(design: Design) -> np.ndarray:
    """Orientation of each coupler frame at home in its input-link frame, shape (6, 3, 3).

    Columns: x along the coupler (A_i to B_i), z the second universal-joint axis
    (perpendicular to the motor axis and to the coupler), y = z × x.
    """
    p, r = home_pose(design)
    b_world = p + platform_points(design) @ r.T
    a_world = input_link_tips(design, np.zeros((1, 6)))[0]
    d_local = np.einsum("kji,kj->ki", track_rotations(design), b_world - a_world) / design.l2
    z = np.cross(np.array([0.0, 0.0, 1.0]), d_local)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    y = np.cross(z, d_local)
    return np.stack([d_local, y, z], axis=-1)


def urdf_string(design: Design, a_joint: AJoint = "universal") -> str:
    """The URDF XML of ``design``: an open tree, every joint zero at home.

    Parameters
    ----------
    design : Design
    a_joint : {"universal", "gimbal"}
        How the spherical joint at A_i is written: two revolutes with the
        coupler's axial inertia removed (default, exact, see module docstring),
        or three revolutes with the full coupler inertia.
    """
    if a_joint not in ("universal", "gimbal"):
        raise InvalidInputError("a_joint", a_joint, "must be 'universal' or 'gimbal'")
    p_home, _ = home_pose(design)
    tracks, origins, frames = track_rotations(design), base_points(design), coupler_frames(design)
    zero = np.zeros(3)
    parts = [
        '<?xml version="1.0"?>',
        "<!-- Generated by rss6_pin.dynamics.urdf from a rss6_pin.Design; do not edit by hand. -->",
        '<robot name="rss6">',
        '<material name="base"><color rgba="0.4 0.4 0.45 1"/></material>',
        '<material name="input"><color rgba="0.85 0.45 0.1 1"/></material>',
        '<material name="coupler"><color rgba="0.2 0.5 0.85 1"/></material>',
        '<material name="platform"><color rgba="0.3 0.7 0.35 0.9"/></material>',
        f'<link name="world">{_visual("base", (design.r_b, 0.004), False, np.array([0, 0, -0.002]))}</link>',
        f'<link name="platform">{_inertial(design.m_p, zero, _disc(design))}'
        f'{_visual("platform", (design.r_p, design.platform_thickness), False, zero)}</link>',
        _joint("platform_joint", "floating", "world", "platform", _origin(p_home)),
    ]
    if design.payload_mass > 0:
        parts += [
            f'<link name="payload">{_inertial(design.payload_mass, zero, (0.0, 0.0, 0.0))}</link>',
            _joint("payload_joint", "fixed", "platform", "payload",
                   _origin(np.asarray(design.payload_offset))),
        ]
    for i in range(6):
        parts += _leg(design, i, a_joint, tracks[i], origins[i], frames[i])
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def _leg(design: Design, i: int, a_joint: AJoint, track: np.ndarray, origin: np.ndarray,
         frame: np.ndarray) -> list[str]:
    """The links and joints of leg i (zero-based): motor, input link, the joint at A_i, coupler, the B_i frames."""
    n = i + 1
    zero = np.zeros(3)
    link_half = np.array([design.l1 / 2, 0, 0])
    coupler_half = np.array([design.l2 / 2, 0, 0])
    coupler_inertia = _rod(design.m_l2, design.coupler_radius, design.l2, axial=a_joint == "gimbal")
    parts = [
        _joint(f"motor_{n}", "revolute", "world", f"input_link_{n}", _origin(origin, track), "0 0 1"),
        f'<link name="input_link_{n}">'
        f"{_inertial(design.m_l1, link_half, _rod(design.m_l1, design.input_link_radius, design.l1, True))}"
        f'{_visual("input", (design.input_link_radius, design.l1), True, link_half)}</link>',
        _joint(f"a_{n}_1", "revolute", f"input_link_{n}", f"gimbal_{n}", _origin(np.array([design.l1, 0, 0])),
               "0 0 1"),
        f'<link name="gimbal_{n}"/>',
    ]
    last = f"gimbal_{n}"
    if a_joint == "gimbal":
        parts += [
            _joint(f"a_{n}_2", "revolute", last, f"gimbal_{n}_b", _origin(zero, frame), "0 0 1"),
            f'<link name="gimbal_{n}_b"/>',
        ]
        last, spin_origin, spin_axis = f"gimbal_{n}_b", _origin(zero), "1 0 0"
    else:
        spin_origin, spin_axis = _origin(zero, frame), "0 0 1"
    name = f"a_{n}_3" if a_joint == "gimbal" else f"a_{n}_2"
    parts += [
        _joint(name, "revolute", last, f"coupler_{n}", spin_origin, spin_axis),
        f'<link name="coupler_{n}">{_inertial(design.m_l2, coupler_half, coupler_inertia)}'
        f'{_visual("coupler", (design.coupler_radius, design.l2), True, coupler_half)}</link>',
        f'<link name="b_{n}_coupler"/>',
        _joint(f"b_{n}_coupler_joint", "fixed", f"coupler_{n}", f"b_{n}_coupler", _origin(np.array([design.l2, 0, 0]))),
        f'<link name="b_{n}_platform"/>',
        _joint(f"b_{n}_platform_joint", "fixed", "platform", f"b_{n}_platform", _origin(platform_points(design)[i])),
    ]
    return parts


def _disc(design: Design) -> tuple[float, float, float]:
    m, r, t = design.m_p, design.r_p, design.platform_thickness
    transverse = m * (3.0 * r**2 + t**2) / 12.0
    return (transverse, transverse, 0.5 * m * r**2)


def write_urdf(design: Design, path: str | os.PathLike, a_joint: AJoint = "universal") -> Path:
    """Write :func:`urdf_string` to ``path`` atomically and return the path."""
    return write_text_atomic(path, urdf_string(design, a_joint))
