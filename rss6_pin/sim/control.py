"""The controller protocol: what a joint-space controller sees and returns (paper §4, Fig. 7).

A controller is sampled: at every sample instant t_k = k T the simulator (or the
real-time loop) hands it a :class:`Measurement` (the encoder angles and their
backward-difference rates, paper §5) and a :class:`JointReference` (the desired
motor motion from inverse kinematics, and the desired platform pose), and it
returns the six motor torque commands [N·m], held constant until the next sample
(zero-order hold).  Nothing else is part of the contract:

>>> class Zero:                                   # doctest: +SKIP
...     name = "zero"
...     sample_time_s = 1e-3
...     def reset(self) -> None: ...
...     def __call__(self, measurement, reference): return np.zeros(6)

The protocol lives in the core because the simulator calls it; the controllers of
:mod:`rss6_pin.controllers` implement it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import vector
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import LEGS


# ------------------------------------------------------------------------------ the protocol
@dataclass(frozen=True)
class Measurement:
    """What the controller sees at a sample instant.

    Attributes
    ----------
    time_s : float
        Sample instant t_k [s].
    theta_rad : numpy.ndarray, shape (6,)
        Encoder angles θ [rad] (SPEC convention, quantised by the simulator).
    theta_dot : numpy.ndarray, shape (6,)
        Rates θ̇ [rad/s], by backward difference of the encoder angles (paper §5).
    """

    time_s: float
    theta_rad: np.ndarray
    theta_dot: np.ndarray

    def __post_init__(self) -> None:
        t = float(self.time_s)
        if not np.isfinite(t):
            raise InvalidInputError("time_s", self.time_s, "must be finite")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "theta_rad", vector("theta_rad", self.theta_rad, LEGS))
        object.__setattr__(self, "theta_dot", vector("theta_dot", self.theta_dot, LEGS))


@dataclass(frozen=True)
class JointReference:
    """The desired motion at a sample instant: motor angles from inverse kinematics and the platform pose.

    Attributes
    ----------
    theta_rad, theta_dot, theta_ddot : numpy.ndarray, shape (6,) each
        Desired motor angles q_d [rad], rates q̇_d [rad/s] and accelerations q̈_d [rad/s²].
    position : numpy.ndarray, shape (3,)
        Desired platform origin p_d in the world frame [m].
    rotation : numpy.ndarray, shape (3, 3)
        Desired platform orientation R_d (platform frame to world frame).  The pose is
        what q_d closes on; model-based controllers use it to warm-start forward
        kinematics.
    """

    theta_rad: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    position: np.ndarray
    rotation: np.ndarray

    def __post_init__(self) -> None:
        for name in ("theta_rad", "theta_dot", "theta_ddot"):
            object.__setattr__(self, name, vector(name, getattr(self, name), LEGS))
        object.__setattr__(self, "position", vector("position", self.position, 3))
        rotation = np.array(self.rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
            raise InvalidInputError("rotation", rotation.shape, "must be a finite (3, 3) matrix")
        rotation.setflags(write=False)
        object.__setattr__(self, "rotation", rotation)

    @classmethod
    def at_rest(cls, theta_rad: ArrayLike, position: ArrayLike, rotation: ArrayLike) -> JointReference:
        """A set-point: q_d = ``theta_rad``, q̇_d = q̈_d = 0, at the platform pose (``position``, ``rotation``)."""
        zeros = np.zeros(LEGS)
        return cls(theta_rad, zeros, zeros, position, rotation)


def prechecked(record_type: type, **values):
    """A :class:`Measurement` or :class:`JointReference` from values that already pass its checks, unchecked.

    For a loop that checked a whole run's inputs at once (the simulator checks every reference sample before its
    first period): the values must be read-only float arrays of the documented shapes (and a float time), as
    the checks would have made them.  Building the record this way costs about a microsecond (the checks cost tens).
    """
    record = object.__new__(record_type)
    record.__dict__.update(values)
    return record


@runtime_checkable
class Controller(Protocol):
    """A sampled joint-space controller: (Measurement, JointReference) → six torques [N·m].

    Attributes
    ----------
    name : str
        Label for logs and reports.
    sample_time_s : float
        Sample period T [s] the controller was designed for; the caller holds each
        command constant (zero-order hold) for T.

    A controller whose law is static and linear, τ = τ₀ − K_θ (θ − θ_d) − K_ω (θ̇ − θ̇_d) with constant
    gains, may also say so with a ``linear_law`` attribute, the array [τ₀, K_θ, K_ω] (3, 6): the simulator
    then runs its whole loop compiled (:mod:`rss6_pin.sim.loop_kernels`), its ``__call__`` unused.
    """

    name: str
    sample_time_s: float

    def reset(self) -> None:
        """Forget every internal state (warm starts, filters) before a new run."""
        ...

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        """The torque command τ [N·m], shape (6,), for this sample."""
        ...
