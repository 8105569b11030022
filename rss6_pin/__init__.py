"""rss6-pin: exact rigid-body dynamics of the 6-RSS parallel manipulator on Pinocchio."""

from .design import Design
from .errors import (
    ConvergenceError,
    DesignError,
    InvalidInputError,
    Rss6Error,
    SimulationDivergedError,
    SingularPoseError,
    UnreachablePoseError,
)
from .jacobian import jacobian_q, jacobian_x, singularity_measures
from .kinematics import forward_kinematics, gamma, home_pose, inverse_kinematics
from .rotations import rpy, zyz

__all__ = [
    "ConvergenceError",
    "Design",
    "DesignError",
    "InvalidInputError",
    "Rss6Error",
    "SimulationDivergedError",
    "SingularPoseError",
    "UnreachablePoseError",
    "forward_kinematics",
    "gamma",
    "home_pose",
    "inverse_kinematics",
    "jacobian_q",
    "jacobian_x",
    "rpy",
    "singularity_measures",
    "zyz",
]
