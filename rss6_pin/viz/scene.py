"""The parts of a meshcat scene of the manipulator, where the Pinocchio model puts them.

A scene is drawn from the model that is simulated: every part hangs from a Pinocchio joint at a fixed
placement (the URDF's visual geometry, the payload, and for closure checks the two ends B_i of each loop,
the motor axes and frames).  :class:`MachineParts` turns one tree configuration ``q`` into the world
placement of every part, so a static scene, an animation and the live viewer all place the same parts the
same way.  No meshcat here: :mod:`rss6_pin.viz.page` turns parts into a page.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rss6_pin.dynamics.exact import ExactModel, State
from rss6_pin.dynamics.urdf import urdf_string
from rss6_pin.kinematics.limits import JointLimits, PoseLimits, limits_at_pose
from rss6_pin.kinematics.position import gamma, home_pose

#: Radius of the B_i marker as the platform places it, in coupler radii (drawn around the coupler's marker).
PLATFORM_MARKER_RADII = 2.4
#: Radius of the B_i marker as the coupler end places it, in coupler radii (hidden inside the platform's
#: marker when the two coincide, so that any gap above (2.4 - 1.4) coupler radii = 4 mm shows it).
COUPLER_MARKER_RADII = 1.4
#: Length of a drawn motor axis and of a frame's axes, in input-link lengths.
AXIS_LENGTHS = 0.7

LEG_RGB = (0.2, 0.5, 0.85)         #: couplers (the URDF's "coupler" material)
INPUT_RGB = (0.85, 0.45, 0.1)      #: input links (the URDF's "input" material)
PLATFORM_MARKER_RGB = (1.0, 0.85, 0.0)   #: B_i as the platform places it (yellow)
COUPLER_MARKER_RGB = (0.9, 0.0, 0.9)     #: B_i as the coupler end places it (magenta)
PAYLOAD_RGB = (0.15, 0.15, 0.15)
AXIS_RGB = ((0.85, 0.1, 0.1), (0.1, 0.7, 0.1), (0.1, 0.1, 0.85))  #: x, y, z of a frame


@dataclass(frozen=True)
class Part:
    """One drawn solid: a cylinder along its local z or a sphere, fixed to a Pinocchio joint.

    Attributes
    ----------
    name : str
        Scene path below the machine's root, e.g. ``"legs/coupler_1"``.
    shape : str
        ``"cylinder"`` or ``"sphere"``.
    radius_m, length_m : float
        Size (length 0 for a sphere).
    rgba : tuple of four floats
        Colour and opacity.
    joint : int
        Pinocchio joint the part moves with.
    placement : ndarray, shape (4, 4)
        Placement of the part in that joint's frame (a cylinder's axis is its local z).
    leg : int or None
        One-based leg the part belongs to (input link or coupler), for colouring by leg.
    """

    name: str
    shape: str
    radius_m: float
    length_m: float
    rgba: tuple[float, float, float, float]
    joint: int
    placement: np.ndarray
    leg: int | None = None


def _translation(offset: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def _z_to(axis: int) -> np.ndarray:
    """A rotation taking the local z axis onto coordinate axis ``axis`` (0 x, 1 y, 2 z)."""
    matrix = np.eye(4)
    if axis == 0:
        matrix[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    elif axis == 1:
        matrix[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    return matrix


class MachineParts:
    """The drawn parts of an :class:`~rss6_pin.dynamics.exact.ExactModel` and their world placements.

    Parameters
    ----------
    exact : ExactModel
        The model to draw.  Its Pinocchio model is read as it is (a test breaks a joint placement on
        purpose to see the gap in the scene).
    check : bool
        Also draw each closure point B_i twice (yellow: as the platform places it; magenta, smaller: as the
        coupler end places it), the motor axes, and the frames of the motors and of the platform.
    """

    def __init__(self, exact: ExactModel, check: bool = False) -> None:
        self.exact = exact
        self.model = exact.model
        self.data = self.model.createData()
        geometry = pin.buildGeomFromUrdfString(self.model, urdf_string(exact.design), pin.GeometryType.VISUAL)
        self.parts: list[Part] = [_visual_part(obj) for obj in geometry.geometryObjects]
        if exact.design.payload_mass > 0:
            self.parts.append(self._payload())
        if check:
            self.parts += self._check_parts()

    def _payload(self) -> Part:
        design = self.exact.design
        frame = self.model.frames[self.model.getFrameId("payload")]
        radius = 1.5 * design.platform_thickness + 0.02 * design.r_p
        placement = frame.placement.homogeneous @ _translation(np.array([0.0, 0.0, radius]))
        return Part("payload", "sphere", radius, 0.0, (*PAYLOAD_RGB, 1.0), frame.parentJoint, placement)

    def _frame_part(self, name: str, frame_id: int, shape: tuple[str, float, float], rgba, local=None) -> Part:
        frame = self.model.frames[int(frame_id)]
        placement = frame.placement.homogeneous @ (np.eye(4) if local is None else local)
        return Part(name, shape[0], shape[1], shape[2], rgba, frame.parentJoint, placement)

    def _check_parts(self) -> list[Part]:
        design, chain = self.exact.design, self.exact.chain
        r_c = design.coupler_radius
        axis_len = AXIS_LENGTHS * design.l1
        parts = []
        for i, (fc, fp) in enumerate(zip(chain.coupler_frames, chain.platform_frames, strict=True), start=1):
            parts.append(self._frame_part(f"check/b_{i}_platform", fp, ("sphere", PLATFORM_MARKER_RADII * r_c, 0),
                                          (*PLATFORM_MARKER_RGB, 1.0)))
            parts.append(self._frame_part(f"check/b_{i}_coupler", fc, ("sphere", COUPLER_MARKER_RADII * r_c, 0),
                                          (*COUPLER_MARKER_RGB, 1.0)))
            motor = self.model.getFrameId(f"input_link_{i}")
            parts.append(self._frame_part(f"check/motor_axis_{i}", motor, ("cylinder", 0.5 * r_c, 2 * axis_len),
                                          (0.1, 0.1, 0.1, 1.0)))
        frames = [(f"motor_{i}", self.model.getFrameId(f"input_link_{i}")) for i in range(1, 7)]
        frames.append(("platform", self.model.getFrameId("platform")))
        for label, frame_id in frames:
            for axis in range(3):
                local = _z_to(axis) @ _translation(np.array([0.0, 0.0, axis_len / 2]))
                parts.append(self._frame_part(f"check/frame_{label}_{'xyz'[axis]}", frame_id,
                                              ("cylinder", 0.3 * r_c, axis_len), (*AXIS_RGB[axis], 1.0), local))
        return parts

    def placements(self, q: np.ndarray) -> np.ndarray:
        """World placement of every part (shape (P, 4, 4)) at tree configuration ``q``."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        joints = np.array([self.data.oMi[p.joint].homogeneous for p in self.parts])
        return joints @ np.array([p.placement for p in self.parts])

    def leg_indices(self) -> list[tuple[int, int]]:
        """(part index, one-based leg) of every input link and coupler."""
        return [(k, p.leg) for k, p in enumerate(self.parts) if p.leg is not None]


def _visual_part(obj: pin.GeometryObject) -> Part:
    """A URDF visual cylinder as a :class:`Part` (hpp-fcl cylinders lie along their local z)."""
    geometry = obj.geometry
    name = obj.name.rsplit("_", 1)[0]  # "coupler_3_0" → "coupler_3"
    leg = int(name.rsplit("_", 1)[1]) if name.startswith(("coupler_", "input_link_")) else None
    group = "legs/" if leg is not None else ""
    rgba = tuple(float(c) for c in obj.meshColor)
    return Part(group + name, "cylinder", float(geometry.radius), 2.0 * float(geometry.halfLength), rgba,
                int(obj.parentJoint), obj.placement.homogeneous, leg)


@dataclass(frozen=True)
class ClosureCheck:
    """The closure of each leg at one state, as a ``--check`` scene reports it.

    Attributes
    ----------
    gap_m : ndarray, shape (6,)
        |B_i(coupler end) − B_i(platform)| [m], from the drawn model's frames.
    gamma_m2 : ndarray, shape (6,)
        Γ_i of Eq. (4) [m²]: the distance of each leg to its type I boundary (0 there).
    gamma_home_m2 : ndarray, shape (6,)
        Γ_i at the home pose [m²], the scale of the colours.
    limits : PoseLimits
        Each joint's tilt and the margin of every declared limit (:class:`~rss6_pin.kinematics.limits.JointLimits`'
        defaults), as ``rss6 ik`` and the workspace sweep give them.
    """

    gap_m: np.ndarray
    gamma_m2: np.ndarray
    gamma_home_m2: np.ndarray
    limits: PoseLimits

    @property
    def residual_m(self) -> float:
        """The largest gap [m]."""
        return float(np.max(self.gap_m))


def closure_check(exact: ExactModel, state: State) -> ClosureCheck:
    """Gaps between the two ends of every loop and Γ_i at ``state`` (the model's frames are read as they are)."""
    model = exact.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, state.q)
    chain = exact.chain
    gaps = np.array([np.linalg.norm(data.oMf[int(fc)].translation - data.oMf[int(fp)].translation)
                     for fc, fp in zip(chain.coupler_frames, chain.platform_frames, strict=True)])
    return ClosureCheck(gap_m=gaps, gamma_m2=gamma(exact.design, state.position, state.rotation),
                        gamma_home_m2=gamma(exact.design, *home_pose(exact.design)),
                        limits=limits_at_pose(exact.design, JointLimits(), state.position, state.rotation,
                                              state.theta))
