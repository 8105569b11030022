"""Compiled form of the sliding-mode law of :mod:`rss6_pin.controllers.smc` (Numba): τ = M̂ q̈_r + N̂ − A s − F sat(s/Φ)
(Eqs. 32, 34-35), every SMC period, and the closed loop with that law (:func:`smc_samples_kernel`).

:func:`rss6_pin.controllers.smc.smc_torque` is the NumPy reference of the law and :class:`~rss6_pin.controllers.smc.SMC`
called by ``simulate``'s Python loop the reference of the loop; the tests compare each pair to rounding.
Compiled on first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import overload

from rss6_pin.dynamics.decoupled_kernels import measured_model_kernel, measured_pose_kernel
from rss6_pin.dynamics.plant_kernels import PlantLayout, motor_terms_kernel
from rss6_pin.sim.loop_kernels import (
    RAN,
    LoopBuffers,
    LoopLogs,
    LoopSettings,
    LoopState,
    actuate_kernel,
    saved_state,
    sense_kernel,
)

#: :func:`smc_samples_kernel`'s outcome where the measured state has no compiled model: the caller runs the sample
#: in Python (the loop kernels' own outcomes are 0, 1 and 2).
LAW = 3


class LawGains(NamedTuple):
    """The per-joint gains of an :class:`rss6_pin.controllers.smc.SMCGains` as :func:`smc_torque_kernel` reads them
    (:func:`law_gains`).  The kernel takes them as ``tuple(gains)``, a plain tuple, and names them again on entry:
    Numba types a plain tuple in its C dispatcher, a NamedTuple in Python (a µs per call)."""

    lambda_per_s: np.ndarray  #: (6,) λ
    damping_nms_per_rad: np.ndarray  #: (6,) A
    switching_gain_nm: np.ndarray  #: (6,) F
    boundary_layer_rad_s: np.ndarray  #: (6,) Φ


def law_gains(gains) -> LawGains:
    """The :class:`LawGains` of an :class:`rss6_pin.controllers.smc.SMCGains`, as contiguous float arrays."""
    return LawGains(*(np.ascontiguousarray(value, dtype=float) for value in (
        gains.lambda_per_s, gains.damping_nms_per_rad, gains.switching_gain_nm, gains.boundary_layer_rad_s)))


@njit(cache=True, error_model="numpy")
def smc_torque_kernel(mass, bias, theta, theta_ref, theta_dot, theta_dot_ref, theta_ddot_ref, fields, out):
    """:func:`rss6_pin.controllers.smc.smc_torque` compiled: out[0] = τ, out[1] = s, with the :class:`LawGains`
    ``fields``."""
    gains = LawGains(*fields)
    lam, damping, switching, boundary = (gains.lambda_per_s, gains.damping_nms_per_rad, gains.switching_gain_nm,
                                         gains.boundary_layer_rad_s)
    n = theta.shape[0]
    for i in range(n):
        error_rate = theta_dot[i] - theta_dot_ref[i]
        out[1, i] = error_rate + lam[i] * (theta[i] - theta_ref[i])
    for i in range(n):
        torque = bias[i]
        for j in range(n):
            torque += mass[i, j] * (theta_ddot_ref[j] - lam[j] * (theta_dot[j] - theta_dot_ref[j]))
        ratio = min(max(out[1, i] / boundary[i], -1.0), 1.0)
        out[0, i] = torque - damping[i] * out[1, i] - switching[i] * ratio


class ExactEstimate(NamedTuple):
    """The exact model as the compiled SMC loop reads it (``estimate="exact"``: :meth:`SMC.compiled_law`).

    The loop takes its fields as a plain tuple; :func:`measured_estimate` tells it from a
    :class:`~rss6_pin.dynamics.decoupled_kernels.DecoupledInputs`' by their number, when the loop is compiled."""

    tree: tuple  #: :class:`~rss6_pin.dynamics.exact_kernels.TreeLayout` fields (the first: the kinematics record)
    plant: tuple  #: :class:`~rss6_pin.dynamics.plant_kernels.PlantLayout` fields, without stabilisation
    buffers: tuple  #: :class:`~rss6_pin.dynamics.plant_kernels.MotorBuffers` fields
    viscous_friction: float  #: K_v [N·m·s/rad]
    fk_max_iterations: int  #: forward kinematics of the measured θ: Newton steps at most ...
    fk_branch: float  #: ... and its branch


@njit(cache=True, error_model="numpy")
def exact_estimate_kernel(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs):
    """:func:`measured_estimate` for an :class:`ExactEstimate`'s fields ``model``: the pose of θ
    (:func:`~rss6_pin.dynamics.decoupled_kernels.measured_pose_kernel`), then M and h there
    (:func:`~rss6_pin.dynamics.plant_kernels.motor_terms_kernel`)."""
    fields = ExactEstimate(*model)
    bad = measured_pose_kernel(fields.tree[0], fields.fk_max_iterations, fields.fk_branch, theta, start, tol,
                               position, rotation, fk_out, elbow)
    if bad >= 0:
        return bad
    if not motor_terms_kernel(fields.tree, fields.plant, theta, position[0], rotation[0], theta_dot,
                              fields.viscous_friction, fields.buffers, outs[1][0, 4], outs[0][0, 2]):
        return -2
    return -1


def _estimate_kernel(count: int):
    """The kernel of :func:`measured_estimate` for estimate fields of ``count`` entries."""
    return exact_estimate_kernel if count == len(ExactEstimate._fields) else measured_model_kernel


def measured_estimate(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs):
    """M̂ (6, 6) into ``outs[1][0, 4]`` and N̂ (6,) into ``outs[0][0, 2]`` (the slots of
    :func:`~rss6_pin.dynamics.decoupled_kernels.measured_model_kernel`) at ONE measured state, for the estimate
    whose fields ``model`` are: a :class:`~rss6_pin.dynamics.decoupled_kernels.DecoupledInputs`'
    (``measured_model_kernel``) or an :class:`ExactEstimate`'s (:func:`exact_estimate_kernel`).  Returns −1 where
    the estimate is set, else FK's outcome (>= 0) or −2 (a test undecided: the caller decides).  In compiled code
    Numba picks the kernel from the type of ``model`` as it compiles the caller (the overload below)."""
    return _estimate_kernel(len(model))(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow,
                                        outs)


@overload(measured_estimate)
def _measured_estimate(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs):
    kernel = _estimate_kernel(len(model))

    def estimate(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs):
        return kernel(model, theta, theta_dot, start, tol, position, rotation, fk_out, elbow, outs)

    return estimate


class LawState(NamedTuple):
    """What the compiled SMC loop (:func:`smc_samples_kernel`) keeps between samples and records per sample."""

    position: np.ndarray  #: (1, 3) the last measured pose, FK's next start
    rotation: np.ndarray  #: (1, 3, 3)
    has_pose: np.ndarray  #: (1,) int: 0 until a sample has a measured pose (then FK starts from the reference)
    estimate: np.ndarray  #: (K, 6) τ̂ = M̂ q̈_r + N̂ per sample (when recording)
    reference_acceleration: np.ndarray  #: (K, 6) q̈_r
    poses: np.ndarray  #: (K, 12) the pose used: p (3) and R row by row (9)
    measured: np.ndarray  #: (K, 12) the measured θ (6) and θ̇ (6) the law was given
    recording: bool  #: whether to fill the three records
    tolerance_m: float  #: FK's closure tolerance


@njit(cache=True, error_model="numpy")
def smc_samples_kernel(begin, end, law, references, settings, plant, step, state, logs, buffers):
    """Samples begin..end−1 of the closed loop with the SMC's law compiled: the loop of
    :func:`rss6_pin.sim.loop_kernels.samples_kernel` with, in place of its linear law, what :class:`SMC` does each
    period (FK of θ_m warm-started from the last pose, the estimate there, :func:`measured_estimate`, then
    :func:`smc_torque_kernel`).

    ``law`` = (the estimate's fields: a :class:`~rss6_pin.dynamics.decoupled_kernels.DecoupledInputs`' or an
    :class:`ExactEstimate`'s, the :class:`LawGains` fields, the :class:`LawState` fields); ``references`` = (θ_d,
    θ̇_d, θ̈_d (K, 6), the encoders' offsets (K, 6), the reference poses (K, 3) and (K, 3, 3)).  Returns (the sample
    reached, a status of the loop kernels, or :data:`LAW` where the measured state has no compiled model, FK
    failing or a quick test undecided: the caller runs that sample in Python, where :class:`SMC` decides).
    """
    model_fields, gains_fields, law_fields = law
    theta_ref, theta_dot_ref, theta_ddot_ref, offsets, ref_position, ref_rotation = references
    settings, state, logs = LoopSettings(*settings), LoopState(*state), LoopLogs(*logs)
    buffers, keep = LoopBuffers(*buffers), LawState(*law_fields)
    saved = saved_state(state)
    motor_q = PlantLayout(*plant).indices[:6, 0].copy()
    measured, rate, command = logs.measured, logs.rate, logs.command
    lam = LawGains(*gains_fields).lambda_per_s
    p, r, fk_out, elbow = np.empty((1, 3)), np.empty((1, 3, 3)), np.empty((1, 3)), np.empty((1, 6))
    out6, out66, out1, torque = np.empty((1, 4, 6)), np.empty((1, 6, 6, 6)), np.empty((1, 2)), np.empty((2, 6))
    for k in range(begin, end):
        sense_kernel(k, offsets, settings, motor_q, state, logs)
        if keep.has_pose[0] == 0:  # the first sample (and the first after a fallback) starts from the reference
            for i in range(3):
                keep.position[0, i] = ref_position[k, i]
                for j in range(3):
                    keep.rotation[0, i, j] = ref_rotation[k, i, j]
        if measured_estimate(model_fields, measured[k], rate[k], (keep.position[0], keep.rotation[0]),
                             keep.tolerance_m, p, r, fk_out, elbow, (out6, out66, out1)) != -1:
            return k, LAW
        mass, bias = out66[0, 4], out6[0, 2]
        smc_torque_kernel(mass, bias, measured[k], theta_ref[k], rate[k], theta_dot_ref[k], theta_ddot_ref[k],
                          gains_fields, torque)
        _keep_pose(p, r, keep, k)
        for j in range(6):
            command[k, j] = torque[0, j]
        if keep.recording:
            for i in range(6):
                qdd_r = theta_ddot_ref[k, i] - lam[i] * (rate[k, i] - theta_dot_ref[k, i])
                keep.reference_acceleration[k, i] = qdd_r
                keep.measured[k, i], keep.measured[k, 6 + i] = measured[k, i], rate[k, i]
            for i in range(6):
                total = bias[i]
                for j in range(6):
                    total += mass[i, j] * keep.reference_acceleration[k, j]
                keep.estimate[k, i] = total
        status = actuate_kernel(k, theta_ref[k], settings, plant, step, state, saved, logs, buffers)
        if status != RAN:
            return k, status
    return end, RAN


@njit(cache=True, error_model="numpy")
def _keep_pose(p, r, keep, k):
    """The sample's measured pose becomes FK's next start, and, when recording, its record row."""
    keep.has_pose[0] = 1
    for i in range(3):
        keep.position[0, i] = p[0, i]
        for j in range(3):
            keep.rotation[0, i, j] = r[0, i, j]
    if keep.recording:
        for i in range(3):
            keep.poses[k, i] = p[0, i]
            for j in range(3):
                keep.poses[k, 3 + 3 * i + j] = r[0, i, j]
