"""The Pinocchio model of a 6-RSS manipulator: open tree plus six loop closures.

:func:`build_model` parses :func:`rss6_pin.dynamics.urdf.urdf_string`, adds the rotor
inertia J_m as armature on the motor joints, and closes each leg with a
``RigidConstraintModel`` of type CONTACT_3D between the coupler end and the
platform point B_i.  The result, a :class:`ClosedChainModel`, also carries the
index bookkeeping that the dynamics need: where the motors, the platform and the
passive joints sit in q and v.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from rss6_pin.design import Design

from .urdf import AJoint, urdf_string


@dataclass(frozen=True)
class ClosedChainModel:
    """A Pinocchio model of the open tree and its six closure constraints.

    Attributes
    ----------
    design : Design
    model : pinocchio.Model
        The open tree (nq = 7 + 18, nv = 6 + 18 with universal joints at A_i).
    constraints : pinocchio.StdVec_RigidConstraintModel
        Six CONTACT_3D constraints, leg order, in the LOCAL frame of the coupler end.
    motor_q, motor_v : ndarray of int, shape (6,)
        Indices of θ_i in q and of θ̇_i in v.
    platform_q : slice
        The free-flyer coordinates [x, y, z, qx, qy, qz, qw] of the platform in q,
        relative to the home position (the floating joint is placed at home).
    platform_v : ndarray of int, shape (6,)
        The platform's [v; ω] (platform frame, Pinocchio's LOCAL) in v.
    passive_v : ndarray of int
        The joints at A_i (two or three per leg), leg by leg, in v.
    gimbal_q : ndarray of int, shape (6, k)
        Per leg, the q indices of the k revolutes at A_i.
    coupler_frames, platform_frames : ndarray of int, shape (6,)
        Frame ids of the coupler end and of B_i on the platform.
    platform_joint : int
        Joint id of the platform.
    a_joint : str
        ``"universal"`` or ``"gimbal"``.
    """

    design: Design
    model: pin.Model
    constraints: pin.StdVec_RigidConstraintModel
    motor_q: np.ndarray
    motor_v: np.ndarray
    platform_q: slice
    platform_v: np.ndarray
    passive_v: np.ndarray
    gimbal_q: np.ndarray
    coupler_frames: np.ndarray
    platform_frames: np.ndarray
    platform_joint: int
    a_joint: str

    def create_constraint_data(self) -> pin.StdVec_RigidConstraintData:
        """Fresh ``RigidConstraintData`` for :attr:`constraints`."""
        datas = pin.StdVec_RigidConstraintData()
        for c in self.constraints:
            datas.append(c.createData())
        return datas


def build_model(design: Design, a_joint: AJoint = "universal") -> ClosedChainModel:
    """Build the closed-chain Pinocchio model of ``design``.

    The tree is parsed from the generated URDF, so what is simulated is what the
    URDF file says; the rotor inertia J_m is set as ``model.armature`` on the
    motor joints (Pinocchio's CRBA, RNEA, ABA and constraint dynamics include it).
    """
    model = pin.buildModelFromXML(urdf_string(design, a_joint))
    model.gravity = pin.Motion(np.array([0.0, 0.0, -design.gravity_mps2, 0.0, 0.0, 0.0]))
    joint = {model.names[j]: j for j in range(model.njoints)}
    motors = [joint[f"motor_{n}"] for n in range(1, 7)]
    per_leg = 3 if a_joint == "gimbal" else 2
    gimbals = [[joint[f"a_{n}_{k}"] for k in range(1, per_leg + 1)] for n in range(1, 7)]
    platform = joint["platform_joint"]
    motor_v = np.array([model.joints[j].idx_v for j in motors])
    armature = np.array(model.armature)
    armature[motor_v] = design.rotor_inertia
    model.armature = armature
    coupler_frames = np.array([model.getFrameId(f"b_{n}_coupler") for n in range(1, 7)])
    platform_frames = np.array([model.getFrameId(f"b_{n}_platform") for n in range(1, 7)])
    constraints = pin.StdVec_RigidConstraintModel()
    for n in range(6):
        fc, fp = model.frames[int(coupler_frames[n])], model.frames[int(platform_frames[n])]
        c = pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, model,
            fc.parentJoint, fc.placement, fp.parentJoint, fp.placement, pin.ReferenceFrame.LOCAL,
        )
        c.name = f"closure_{n + 1}"
        constraints.append(c)
    idx_v = model.joints[platform].idx_v
    idx_q = model.joints[platform].idx_q
    return ClosedChainModel(
        design=design,
        model=model,
        constraints=constraints,
        motor_q=np.array([model.joints[j].idx_q for j in motors]),
        motor_v=motor_v,
        platform_q=slice(idx_q, idx_q + 7),
        platform_v=np.arange(idx_v, idx_v + 6),
        passive_v=np.array([model.joints[j].idx_v for leg in gimbals for j in leg]),
        gimbal_q=np.array([[model.joints[j].idx_q for j in leg] for leg in gimbals]),
        coupler_frames=coupler_frames,
        platform_frames=platform_frames,
        platform_joint=platform,
        a_joint=a_joint,
    )
