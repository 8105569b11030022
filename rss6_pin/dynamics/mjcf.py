"""The same mechanism for MuJoCo: an MJCF model of a 6-RSS design (SPEC mass model).

MuJoCo's equality constraints close loops directly, so the MJCF keeps the mechanism as it is:

- leg i: body ``input_link_i`` on a hinge ``motor_i`` about z⁽ⁱ⁾ at O_i (armature J_m, damping K_v),
  its child ``coupler_i`` on a ball joint ``a_i`` at A_i;
- the platform: a free body (joint ``platform``), its points B_i as sites ``b_i_platform``;
- six ``connect`` equalities hold the coupler end (site ``b_i_coupler``) on B_i;
- a motor actuator per hinge (``ctrl`` = τ_i in N·m, unlimited);
- masses and inertias of SPEC: the cylinders and the disc of :mod:`rss6_pin.dynamics.urdf`, with the coupler's full
  inertia (its spin about its own axis is a free degree of freedom of the ball joint that no force drives), the
  payload merged into the platform body;
- contacts off, gravity −g z, and stiff constraints: ``solref`` time constant 2 × timestep (the stiffest that
  MuJoCo's ``refsafe`` allows), ``solimp`` impedance 0.9999.

Every joint is at its reference at home (θ = 0, R = I), as in the URDF.  Frames and units are SPEC's: world
frame at the base centre, z up, SI.  Nothing here imports ``mujoco`` (an optional extra): this module writes
text and maps an :class:`rss6_pin.dynamics.exact.State` to MuJoCo's ``qpos``/``qvel``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pinocchio as pin

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import write_text_atomic
from rss6_pin.kinematics.position import base_points, home_pose, platform_points, track_rotations

from .urdf import coupler_frames

#: Integrators MuJoCo offers (option/@integrator).
INTEGRATORS = ("Euler", "implicit", "implicitfast", "RK4")
#: Impedance of the closure constraints (solimp d0 = d_width): the share of the constraint MuJoCo enforces;
#: the remaining 1e-4 is its regularisation (soft, invertible constraint dynamics).
IMPEDANCE = 0.9999
#: Legs in MJCF order; leg i's joints are "motor_{i}" and "a_{i}", its sites "b_{i}_coupler", "b_{i}_platform".
LEGS = range(1, 7)


def _vec(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _quat(rotation: np.ndarray) -> str:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    return _vec((w, x, y, z))


def _rod_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Principal inertias of a solid cylinder along x about its centre [kg·m²] (SPEC)."""
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.array([0.5 * mass * radius**2, transverse, transverse])


def platform_inertial(design: Design) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], centre of mass [m] and full inertia about it [kg·m²] of the platform and payload together.

    The disc (SPEC) has its centre of mass at the platform origin; the point payload sits at
    ``payload_offset`` (platform frame).  Parallel-axis theorem for both.
    """
    m, r, t = design.m_p, design.r_p, design.platform_thickness
    transverse = m * (3.0 * r**2 + t**2) / 12.0
    disc = np.diag([transverse, transverse, 0.5 * m * r**2])
    mass = m + design.payload_mass
    offset = np.asarray(design.payload_offset, dtype=float)
    com = design.payload_mass * offset / mass

    def shifted(body_mass: float, position: np.ndarray) -> np.ndarray:
        d = position - com
        return body_mass * (d @ d * np.eye(3) - np.outer(d, d))

    return mass, com, disc + shifted(m, np.zeros(3)) + shifted(design.payload_mass, offset)


def _leg(design: Design, i: int) -> str:
    n = i + 1
    l1, l2 = design.l1, design.l2
    link = _rod_inertia(design.m_l1, design.input_link_radius, l1)
    coupler = _rod_inertia(design.m_l2, design.coupler_radius, l2)
    return f"""
    <body name="input_link_{n}" pos="{_vec(base_points(design)[i])}" quat="{_quat(track_rotations(design)[i])}">
      <joint name="motor_{n}" type="hinge" axis="0 0 1" armature="{design.rotor_inertia:.17g}"
             damping="{design.viscous_friction:.17g}"/>
      <inertial pos="{l1 / 2:.17g} 0 0" mass="{design.m_l1:.17g}" diaginertia="{_vec(link)}"/>
      <geom type="capsule" fromto="0 0 0 {l1:.17g} 0 0" size="{design.input_link_radius:.6g}" rgba="0.85 0.45 0.1 1"/>
      <body name="coupler_{n}" pos="{l1:.17g} 0 0" quat="{_quat(coupler_frames(design)[i])}">
        <joint name="a_{n}" type="ball"/>
        <inertial pos="{l2 / 2:.17g} 0 0" mass="{design.m_l2:.17g}" diaginertia="{_vec(coupler)}"/>
        <geom type="capsule" fromto="0 0 0 {l2:.17g} 0 0" size="{design.coupler_radius:.6g}" rgba="0.2 0.5 0.85 1"/>
        <site name="b_{n}_coupler" pos="{l2:.17g} 0 0"/>
      </body>
    </body>"""


def mjcf_string(design: Design, timestep_s: float = 1e-3, integrator: str = "RK4") -> str:
    """The MJCF XML of ``design`` (see the module docstring).

    Parameters
    ----------
    design : Design
    timestep_s : float
        MuJoCo's time step [s]; the closures' ``solref`` time constant is twice it.
    integrator : {"Euler", "implicit", "implicitfast", "RK4"}

    Raises
    ------
    InvalidInputError
        For a time step that is not finite and > 0, or an unknown integrator.
    """
    if not (np.isfinite(timestep_s) and timestep_s > 0):
        raise InvalidInputError("timestep_s", timestep_s, "must be finite and > 0")
    if integrator not in INTEGRATORS:
        raise InvalidInputError("integrator", integrator, f"must be one of {INTEGRATORS}")
    p_home, _ = home_pose(design)
    mass, com, inertia = platform_inertial(design)
    full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
    solref = f'solref="{2 * timestep_s:.17g} 1" solimp="{IMPEDANCE} {IMPEDANCE} 0.001 0.5 2"'
    sites = "".join(f'\n      <site name="b_{n}_platform" pos="{_vec(platform_points(design)[n - 1])}"/>'
                    for n in LEGS)
    connects = "".join(f'\n    <connect name="closure_{n}" site1="b_{n}_coupler" site2="b_{n}_platform" {solref}/>'
                       for n in LEGS)
    motors = "".join(f'\n    <motor name="tau_{n}" joint="motor_{n}" gear="1" ctrllimited="false"/>' for n in LEGS)
    return f"""<?xml version="1.0"?>
<!-- Generated by rss6_pin.dynamics.mjcf from a rss6_pin.Design; do not edit by hand. SI units, SPEC frames. -->
<mujoco model="rss6">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep_s:.17g}" integrator="{integrator}" gravity="0 0 {-design.gravity_mps2:.17g}">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <geom type="cylinder" size="{design.r_b:.6g} 0.002" pos="0 0 -0.002" rgba="0.4 0.4 0.45 1"/>{"".join(
        _leg(design, i) for i in range(6))}
    <body name="platform" pos="{_vec(p_home)}">
      <freejoint name="platform"/>
      <inertial pos="{_vec(com)}" mass="{mass:.17g}" fullinertia="{_vec(full)}"/>
      <geom type="cylinder" size="{design.r_p:.6g} {design.platform_thickness / 2:.6g}" rgba="0.3 0.7 0.35 0.9"/>{
        sites}
    </body>
  </worldbody>
  <equality>{connects}
  </equality>
  <actuator>{motors}
  </actuator>
</mujoco>
"""


def write_mjcf(design: Design, path: str | os.PathLike, timestep_s: float = 1e-3, integrator: str = "RK4") -> Path:
    """Write :func:`mjcf_string` to ``path`` atomically and return the path."""
    return write_text_atomic(path, mjcf_string(design, timestep_s, integrator))


def mujoco_state(exact, state) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``qpos`` (37,) and ``qvel`` (30,) of the MJCF for an assembled :class:`rss6_pin.dynamics.exact.State`.

    Layout (tree order of the MJCF): per leg [θ_i, ball quaternion (w, x, y, z)] then the platform's
    [p (world), quaternion of R]; velocities per leg [θ̇_i, coupler angular velocity relative to the input
    link in the coupler frame] then [v (world), Rᵀω].  The couplers get zero spin about their own axis
    (the rest state SPEC prescribes; the tree model of ``exact`` leaves the spin out).

    Parameters
    ----------
    exact : rss6_pin.dynamics.exact.ExactModel
        The model that assembled ``state`` (its universal A_i joints give each coupler's orientation).
    state : rss6_pin.dynamics.exact.State
    """
    model, chain = exact.model, exact.chain
    data = model.createData()
    pin.forwardKinematics(model, data, state.q, state.v)
    tracks, frames = track_rotations(exact.design), coupler_frames(exact.design)
    qpos, qvel = np.zeros(37), np.zeros(30)
    for i, frame_id in enumerate(chain.coupler_frames):
        joint = model.frames[int(frame_id)].parentJoint
        theta, rate = state.theta[i], state.theta_dot[i]
        c, s = np.cos(theta), np.sin(theta)
        link = tracks[i] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        coupler = data.oMi[joint].rotation
        x, y, z, w = pin.Quaternion(frames[i].T @ link.T @ coupler).coeffs()
        omega = coupler @ data.v[joint].angular
        omega -= (omega @ coupler[:, 0]) * coupler[:, 0]  # no spin about the coupler's own axis
        qpos[5 * i: 5 * i + 5] = theta, w, x, y, z
        qvel[4 * i: 4 * i + 4] = rate, *(coupler.T @ (omega - rate * tracks[i][:, 2]))
    x, y, z, w = pin.Quaternion(state.rotation).coeffs()
    qpos[30:] = *state.position, w, x, y, z
    qvel[24:] = *state.twist[:3], *(state.rotation.T @ state.twist[3:])
    return qpos, qvel
