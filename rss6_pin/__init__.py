"""rss6-pin: exact rigid-body dynamics of the 6-RSS parallel manipulator on Pinocchio."""

from rss6_pin.kinematics.jacobian import jacobian_q, jacobian_x, singularity_measures
from rss6_pin.kinematics.position import forward_kinematics, gamma, home_pose, inverse_kinematics
from rss6_pin.kinematics.rotations import rpy, zyz

from .design import Design
from .errors import (
    AssemblyModeError,
    BrowserError,
    BrowserNotFoundError,
    ClusterError,
    ConvergenceError,
    DesignError,
    InvalidInputError,
    JobFailedError,
    MeshcatMissingError,
    OutputError,
    ResultRangeError,
    Rss6Error,
    SimulationDivergedError,
    SingularPoseError,
    UnreachablePoseError,
)

__all__ = [
    "AssemblyModeError",
    "BrowserError",
    "BrowserNotFoundError",
    "ClusterError",
    "ConvergenceError",
    "Design",
    "DesignError",
    "InvalidInputError",
    "JobFailedError",
    "MeshcatMissingError",
    "OutputError",
    "ResultRangeError",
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
