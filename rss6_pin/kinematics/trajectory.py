"""Platform reference trajectories and the joint references they imply.

The paper's experiments (section 5) move the platform sinusoidally about home:
``x_d = y_d = 0.03 sin(ωt)`` m at R = I, or roll φ_d = pitch θ_d = 5° sin(ωt) at
the home position.  :class:`SineTrajectory` holds such a motion (any amplitude
per axis), and :func:`joint_reference` turns its samples into motor references
θ_d = IK(pose) (Eqs. 3-6), θ̇_d = J ξ (Eq. 11) and θ̈_d = J ξ̇ + J̇ ξ, exactly and for
all sample times at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array, finite_number, finite_result
from rss6_pin.design import Design, as_design
from rss6_pin.engines import Engine, dispatch, kernels
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import CASE_FREQUENCY_RAD_S, ORIENTATION_AMPLITUDE_RAD, TRANSLATION_AMPLITUDE_M

from .jacobian import as_twists, check_type_one, pose_kinematics
from .position import as_poses, home_pose
from .rotations import cross, rot_y, rot_z, rpy

#: The fastest sine accepted [rad/s]: far beyond any motor, and ω² stays far inside the float range.
MAX_FREQUENCY_RAD_S = 1e6


@dataclass(frozen=True)
class SineTrajectory:
    """Pose offsets from home that are all a sin(ω t) (roll/pitch/yaw of SPEC's rpy).

    Parameters
    ----------
    amplitude_position_m : three floats
        Amplitudes of the x, y, z offsets from the home position [m].
    amplitude_rpy_rad : three floats
        Amplitudes of roll, pitch and yaw [rad].
    frequency_rad_s : float
        ω [rad/s] (the paper's π/10 and π/15).
    """

    amplitude_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    amplitude_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    frequency_rad_s: float = CASE_FREQUENCY_RAD_S["I"]

    def __post_init__(self) -> None:
        for name in ("amplitude_position_m", "amplitude_rpy_rad"):
            value = finite_array(name, getattr(self, name))
            if value.shape != (3,):
                raise InvalidInputError(name, getattr(self, name), "must be three finite numbers")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        frequency = finite_number("frequency_rad_s", self.frequency_rad_s, positive=True)
        if frequency > MAX_FREQUENCY_RAD_S:
            raise InvalidInputError("frequency_rad_s", frequency, f"must be <= {MAX_FREQUENCY_RAD_S:g} rad/s "
                                    "(ω² of the accelerations would leave the float range)")
        object.__setattr__(self, "frequency_rad_s", frequency)

    @property
    def period_s(self) -> float:
        """One full period 2π/ω [s]."""
        return 2 * np.pi / self.frequency_rad_s

    def with_frequency(self, frequency_rad_s: float) -> SineTrajectory:
        """The same path at another frequency."""
        return SineTrajectory(self.amplitude_position_m, self.amplitude_rpy_rad, frequency_rad_s)

    def sample(self, design: Design, time_s: ArrayLike) -> PoseSamples:
        """Pose, world twist ξ = [v; ω] and ξ̇ = [p̈; ω̇] at the given times (exact derivatives)."""
        t = np.atleast_1d(finite_array("time_s", time_s))
        if t.ndim != 1:
            raise InvalidInputError("time_s", t.shape, "must be a time or a 1-D array of times [s]")
        home = home_pose(as_design(design))[0]
        w = self.frequency_rad_s
        s, c = np.sin(w * t)[:, None], np.cos(w * t)[:, None]
        a_pos, a_ang = np.asarray(self.amplitude_position_m), np.asarray(self.amplitude_rpy_rad)
        position = home + s * a_pos
        angles, rates, accels = s * a_ang, w * c * a_ang, -(w**2) * s * a_ang
        roll, pitch, yaw = angles.T
        # ω = ẏ ẑ + ṗ a_y + ṙ a_x with a_y = Rz(yaw) ŷ, a_x = Rz(yaw) Ry(pitch) x̂ (R = Rz Ry Rx).
        a_z = np.broadcast_to([0.0, 0.0, 1.0], (len(t), 3))
        a_y = rot_z(yaw)[:, :, 1]
        a_x = (rot_z(yaw) @ rot_y(pitch))[:, :, 0]
        omega = rates[:, 2:3] * a_z + rates[:, 1:2] * a_y + rates[:, 0:1] * a_x
        da_y = cross(rates[:, 2:3] * a_z, a_y)
        da_x = cross(rates[:, 2:3] * a_z + rates[:, 1:2] * a_y, a_x)
        omega_dot = (accels[:, 2:3] * a_z + accels[:, 1:2] * a_y + accels[:, 0:1] * a_x
                     + rates[:, 1:2] * da_y + rates[:, 0:1] * da_x)
        return PoseSamples(
            time_s=t,
            position=position,
            rotation=rpy(roll, pitch, yaw),
            twist=np.concatenate([w * c * a_pos, omega], axis=1),
            twist_dot=np.concatenate([-(w**2) * s * a_pos, omega_dot], axis=1),
        )


@dataclass(frozen=True)
class PoseSamples:
    """Platform motion at K instants: (K,), (K, 3), (K, 3, 3), (K, 6), (K, 6), world frame."""

    time_s: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray


@dataclass(frozen=True)
class JointReferences:
    """Motor references at K instants, each (K, 6), with the pose samples they come from."""

    poses: PoseSamples
    theta_rad: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray


def joint_reference(design: Design, poses: PoseSamples, engine: Engine = "numba") -> JointReferences:
    """θ_d = IK(pose), θ̇_d = J ξ, θ̈_d = J ξ̇ + J̇ ξ for every sample (vectorised).

    ``engine``: the compiled kernels (default; :func:`rss6_pin.kinematics.kernels.jacobian_rate`) or the NumPy reference
    (:func:`rss6_pin.kinematics.jacobian.pose_kinematics`) they are tested against.

    Raises
    ------
    UnreachablePoseError, SingularPoseError
        If a sample is out of reach or at a type I singularity.
    """
    if not isinstance(poses, PoseSamples):
        raise InvalidInputError("poses", type(poses).__name__, "must be PoseSamples (SineTrajectory.sample)")
    theta, jac, jac_dot = dispatch(_RATES, engine)(design, poses)
    theta_dot = (jac @ poses.twist[:, :, None])[:, :, 0]
    theta_ddot = (jac @ poses.twist_dot[:, :, None] + jac_dot @ poses.twist[:, :, None])[:, :, 0]
    finite_result("joint_reference θ̈_d", theta_ddot)
    return JointReferences(poses=poses, theta_rad=theta, theta_dot=theta_dot, theta_ddot=theta_ddot)


def _rates_numpy(design: Design, poses: PoseSamples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, J and J̇ of the samples by the NumPy reference (:func:`rss6_pin.kinematics.jacobian.pose_kinematics`)."""
    kin = pose_kinematics(design, poses.position, poses.rotation, poses.twist)
    return kin.theta_rad, kin.jacobian, kin.jacobian_dot


def _rates_compiled(design: Design, poses: PoseSamples) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ, J and J̇ of the samples by the compiled kernels (:func:`rss6_pin.kinematics.kernels.jacobian_rate`)."""
    p, r, single = as_poses(poses.position, poses.rotation)
    twist, _ = as_twists(poses.twist, len(p), single)
    theta, jac, jac_dot, jq = kernels("rss6_pin.kinematics.kernels").jacobian_rate(design, p, r, twist)
    check_type_one(design, jq)
    return theta, jac, jac_dot


#: θ, J and J̇ of pose samples, by engine: (design, poses) -> (θ, J, J̇).
_RATES = {"numba": _rates_compiled, "numpy": _rates_numpy}


def paper_trajectory(case: str, kind: str) -> SineTrajectory:
    """The paper's experiment trajectories (section 5).

    Parameters
    ----------
    case : {"I", "II"}
        I: no load, ω = π/10 rad/s; II: 0.2 kg payload, ω = π/15 rad/s.
    kind : {"translation", "orientation"}
        x_d = y_d = 0.03 sin(ωt) m, or roll φ_d = pitch θ_d = 5° sin(ωt).
    """
    if case not in CASE_FREQUENCY_RAD_S:
        raise InvalidInputError("case", case, "must be 'I' or 'II'")
    if kind == "translation":
        a = TRANSLATION_AMPLITUDE_M
        return SineTrajectory((a, a, 0.0), (0.0, 0.0, 0.0), CASE_FREQUENCY_RAD_S[case])
    if kind == "orientation":
        a = ORIENTATION_AMPLITUDE_RAD
        return SineTrajectory((0.0, 0.0, 0.0), (a, a, 0.0), CASE_FREQUENCY_RAD_S[case])
    raise InvalidInputError("kind", kind, "must be 'translation' or 'orientation'")
