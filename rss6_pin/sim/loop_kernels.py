"""The closed loop of :func:`rss6_pin.sim.simulation.simulate`, compiled, for a static linear joint law.

A controller whose law is τ = τ₀ − K_θ (θ_m − θ_d) − K_ω (θ̇_m − θ̇_d) with constant gains and no state (the PD
and the LQR of :mod:`controllers`, their ``linear_law``) needs no Python between two samples: here every sample
(the encoders, the law, the limits, the drive with the latency's switch, the plant's constrained solve, the
``"ab2"`` update and the integration) is the same sequence of kernels that ``simulate``'s Python loop calls one
by one (:func:`samples_kernel`).  The tests hold the two loops to rounding.

The loop's inputs are named tuples: :class:`LoopSettings` (the run's numbers), :class:`LoopState` (what a sample
changes), :class:`LoopLogs` (what it records) and :class:`LoopBuffers` (its work space); the plant comes as the
fields of its :class:`~rss6_pin.dynamics.plant_kernels.PlantLayout` and :class:`~rss6_pin.sim.step_kernels.PlantStep`,
the types the Python loop's kernels take.  Each comes as a plain tuple of its fields and is named again on entry
(Numba types a plain tuple in its C dispatcher, a NamedTuple in Python).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin.dynamics.motor_kernels import DriveConstants, limited_torque_kernel
from rss6_pin.dynamics.plant_kernels import PlantLayout, integrate_kernel, response_kernel, solve_kernel

from .step_kernels import (
    PlantStep,
    box_qp_kernel,
    encoder_kernel,
    plant_load_kernel,
    second_order_step_kernel,
    within_limits_kernel,
)

#: :func:`samples_kernel`'s outcome: it ran every sample asked; a sample broke the limits (the caller stops the
#: run there, with its message); the compiled solve refused a plant step (a leg at its serial singularity: the
#: caller runs that sample and the rest with Pinocchio's).
RAN, STOPPED, SINGULAR = 0, 1, 2


class LoopSettings(NamedTuple):
    """The numbers of one run (:meth:`rss6_pin.sim.simulation._Loop.run_compiled`)."""

    sample_time_s: float
    step_s: float  #: the plant step h
    switch_s: float  #: when, into a period, the new command reaches the drive (the latency's fraction)
    resolution_rad: float  #: the encoders' count
    max_error_rad: float  #: a joint error above this stops the run
    closure_limit_m: float  #: a closure residual above this stops the run
    detent_nm: float  #: the stepper's detent torque amplitude T_d (0: off)
    teeth: float  #: the rotor's teeth N
    substeps: int  #: plant steps per period
    delay: int  #: whole samples of the latency
    residual_every: int  #: the closure residual is read every this many samples
    count: int  #: the run's samples
    coulomb_nm: float  #: the Coulomb friction at each motor τ_c (0: off)


class LoopState(NamedTuple):
    """What a sample changes, stepped in place: the plant's q, v, the drive's currents, the ``"ab2"`` history,
    two flags and the worst closure residual read so far."""

    q: np.ndarray  #: (nq,)
    v: np.ndarray  #: (nv,)
    drive: np.ndarray  #: (2, 6) [i_q; i_d]
    previous_a: np.ndarray  #: (nv,) the last step's acceleration
    previous_mean: np.ndarray  #: (6,) the last step's mean torque
    stepped: np.ndarray  #: (1,) int: 1 once a plant step was made (the ``"ab2"`` update then has a history)
    driven: np.ndarray  #: (1,) int: 1 once i_q was set from the first command
    worst: np.ndarray  #: (1,) the worst closure residual read [m]


class LoopLogs(NamedTuple):
    """What each sample k writes (row k)."""

    theta: np.ndarray  #: (K, 6) θ
    measured: np.ndarray  #: (K, 6) θ_m
    rate: np.ndarray  #: (K, 6) θ̇_m
    command: np.ndarray  #: (K, 6) the torque command
    delivered: np.ndarray  #: (K, 6) the period's mean delivered torque
    platform_q: np.ndarray  #: (K, 7) the free flyer's q


class LoopBuffers(NamedTuple):
    """The loop's work space."""

    responses: np.ndarray  #: (nv, 2) the responses to the solver's two torque columns
    acceleration: np.ndarray  #: (nv,)
    update: np.ndarray  #: (3, nv) :func:`second_order_step_kernel`'s output
    drive_out: np.ndarray  #: (5, 6) :func:`rss6_pin.dynamics.motor_kernels.drive_kernel`'s output
    extra: np.ndarray  #: (6,) the detent torque
    q_next: np.ndarray  #: (nq,)
    work: np.ndarray  #: the solver's work buffer (:func:`rss6_pin.dynamics.plant_kernels.work_buffer`)
    unit_torques: np.ndarray  #: (6, 6) the identity: the six unit motor torques
    unit_responses: np.ndarray  #: (nv, 6) the tree accelerations they add at the step's solve
    friction_hessian: np.ndarray  #: (6, 6) the friction QP's h W
    friction: np.ndarray  #: (2, 6) the motors' free rates, then the friction torques
    friction_work: np.ndarray  #: (8, 6) :func:`~rss6_pin.sim.step_kernels.box_qp_kernel`'s work space


@njit(cache=True, error_model="numpy")
def _copy(state, to):
    """The loop's state copied into ``to`` (saved before a period, restored after a refused one)."""
    _assign(state.q, to.q)
    _assign(state.v, to.v)
    for j in range(6):
        to.drive[0, j], to.drive[1, j] = state.drive[0, j], state.drive[1, j]
    _assign(state.previous_a, to.previous_a)
    _assign(state.previous_mean, to.previous_mean)
    to.stepped[0], to.driven[0] = state.stepped[0], state.driven[0]


@njit(cache=True, error_model="numpy")
def _assign(values, out):
    """out[:] = values, element by element (an array assigned to a slice compiles a shape check with its
    message, seconds of compile time)."""
    for i in range(values.shape[0]):
        out[i] = values[i]


@njit(cache=True, error_model="numpy")
def _period(settings, plant, step, motor_q, held, command, state, buffers, torque):
    """One control period of the plant (``Plant.run``): ``substeps`` drive steps and ``"ab2"`` plant steps from
    the ``state``'s (q, v), in place on it (q, v, the drive's currents, the history, ``stepped``) and on
    ``torque`` (the period's mean).  Returns the last solve's closure residual, or −1 if the compiled solve
    refused a step (the state is then partly stepped: the caller restores it)."""
    q, v, drive, previous_a, previous_mean = state.q, state.v, state.drive, state.previous_a, state.previous_mean
    extra, drive_out, update = buffers.extra, buffers.drive_out, buffers.update
    h = settings.step_s
    shared = PlantStep(*step)
    torque[:] = 0.0
    residual = 0.0
    for k in range(settings.substeps):
        first = state.stepped[0] == 0  # no step yet: the second-order update starts as Taylor's
        for j in range(6):  # the stepper's detent torque −T_d sin(4 N θ) (Plant._detent)
            extra[j] = 0.0 if settings.detent_nm == 0.0 else -settings.detent_nm * math.sin(
                4 * settings.teeth * q[motor_q[j]])
        plant_load_kernel(drive[0], drive[1], held, command, settings.switch_s - k * h, v, extra, previous_mean,
                          first, step, torque, drive_out)
        for j in range(6):
            drive[0, j], drive[1, j] = drive_out[0, j], drive_out[4, j]
        residual = solve_kernel(plant, q, v, shared.tau_tree, shared.rhs, buffers.acceleration, buffers.responses,
                                buffers.work)
        if residual < 0.0:
            return residual
        acceleration = buffers.acceleration
        second_order_step_kernel(acceleration, buffers.responses, acceleration if first else previous_a, v, h, first,
                                 update)
        if settings.coulomb_nm > 0.0:
            _friction(settings, plant, shared, buffers, update)
        _assign(acceleration, previous_a)
        for j in range(6):
            previous_mean[j] = drive_out[2, j]
        state.stepped[0] = 1
        integrate_kernel(PlantLayout(*plant).indices, q, update[1], buffers.q_next)
        _assign(buffers.q_next, q)
        _assign(update[2], v)
    return residual


@njit(cache=True, error_model="numpy")
def _friction(settings, plant, shared, buffers, update):
    """The implicit Coulomb friction of a step (``Plant._step``): the box QP of maximal dissipation on the step's
    motor-space inverse inertia W and the rates it would reach without friction (:func:`box_qp_kernel`, the
    compiled form of :func:`rss6_pin.sim.simulation.coulomb_friction_torque`), its accelerations added exactly to
    the step's increments (update[1] += ½ h² W_tree τ_f, update[2] += h W_tree τ_f)."""
    h, motor_v, responses = settings.step_s, shared.motor_v, buffers.unit_responses
    response_kernel(PlantLayout(*plant).indices, buffers.work, buffers.unit_torques, responses)
    free, torque = buffers.friction[0], buffers.friction[1]
    for i in range(6):
        free[i] = update[2, motor_v[i]]
        for j in range(6):
            buffers.friction_hessian[i, j] = 0.5 * h * (responses[motor_v[i], j] + responses[motor_v[j], i])
    box_qp_kernel(buffers.friction_hessian, free, settings.coulomb_nm, torque, buffers.friction_work)
    for r in range(responses.shape[0]):
        extra = 0.0
        for j in range(6):
            extra += responses[r, j] * torque[j]
        update[1, r] += 0.5 * h * h * extra
        update[2, r] += h * extra


@njit(cache=True, error_model="numpy")
def sense_kernel(k, offsets, settings, motor_q, state, logs):
    """The encoders of sample k (``simulate``'s Python loop): θ, θ_m and θ̇_m into row k of the logs."""
    encoder_kernel(state.q, motor_q, offsets[k], settings.resolution_rad, logs.measured[k - 1], settings.sample_time_s,
                   k == 0, logs.theta[k], logs.measured[k], logs.rate[k])


@njit(cache=True, error_model="numpy")
def actuate_kernel(k, theta_ref, settings, plant, step, state, saved, logs, buffers):
    """Sample k after its command is logged: the drive's first current, the platform's log, the limits, then the
    period of the plant; returns :data:`RAN`, :data:`STOPPED` (the limits are broken: the state is the sample's)
    or :data:`SINGULAR` (the compiled solve refused a step: the state is restored to the sample's start)."""
    layout, shared = PlantLayout(*plant), PlantStep(*step)
    constants = DriveConstants(*shared.drive)
    motor_q, q0, delay = layout.indices[:6, 0], layout.indices[6, 0], settings.delay
    q, drive, command = state.q, state.drive, logs.command
    if state.driven[0] == 0:  # the drive was already delivering the first command: i_q = clip(τ*) / K_m
        for j in range(6):
            drive[0, j] = limited_torque_kernel(constants, command[k, j], state.v[shared.motor_v[j]]) / \
                constants.torque_constant_nm_per_a
        state.driven[0] = 1
    for i in range(7):
        logs.platform_q[k, i] = q[q0 + i]
    if not (within_limits_kernel(logs.theta[k], theta_ref, command[k], settings.max_error_rad)
            and state.worst[0] <= settings.closure_limit_m):
        return STOPPED
    _copy(state, saved)
    residual = _period(settings, plant, step, motor_q, command[max(0, k - delay - 1)], command[max(0, k - delay)],
                       state, buffers, logs.delivered[k])
    if residual < 0.0:
        _copy(saved, state)
        return SINGULAR
    if k % settings.residual_every == 0 or k == settings.count - 1:
        state.worst[0] = max(state.worst[0], residual)
    return RAN


@njit(cache=True, error_model="numpy")
def saved_state(state):
    """A copy of the loop's state, where :func:`actuate_kernel` saves a sample's start."""
    return LoopState(state.q.copy(), state.v.copy(), state.drive.copy(), state.previous_a.copy(),
                     state.previous_mean.copy(), state.stepped.copy(), state.driven.copy(), state.worst)


@njit(cache=True, error_model="numpy")
def samples_kernel(begin, end, law, references, settings, plant, step, state, logs, buffers):
    """Samples begin..end−1 of the closed loop, as ``simulate``'s Python loop runs them; returns (the sample
    reached, :data:`RAN` / :data:`STOPPED` / :data:`SINGULAR`).

    ``law`` (3, 6) = [τ₀, K_θ, K_ω] (a controller's ``linear_law``); ``references`` = (θ_d, θ̇_d (K, 6), the
    encoders' offsets φ (K, 6) [rad]: the count phase and the noise); the others are the fields of a
    :class:`LoopSettings`, of the plant's :class:`~rss6_pin.dynamics.plant_kernels.PlantLayout` and
    :class:`~rss6_pin.sim.step_kernels.PlantStep`, of a :class:`LoopState`, :class:`LoopLogs` and
    :class:`LoopBuffers`.  The state is stepped in place (i_q set from
    the first command while ``driven`` is 0) and the logs written per sample.  At :data:`STOPPED` the
    sample's logs are written and the state is that sample's; at :data:`SINGULAR` the state is restored to the
    sample's start, for the caller to run it.  A controller with a compiled law of its own (the SMC's) runs the same
    loop with its law in place of the linear one: :func:`sense_kernel`, the law, :func:`actuate_kernel`.
    """
    theta_ref, theta_dot_ref, offsets = references
    settings, state, logs = LoopSettings(*settings), LoopState(*state), LoopLogs(*logs)
    buffers = LoopBuffers(*buffers)
    saved = saved_state(state)
    motor_q = PlantLayout(*plant).indices[:6, 0].copy()
    measured, rate, command = logs.measured, logs.rate, logs.command
    for k in range(begin, end):
        sense_kernel(k, offsets, settings, motor_q, state, logs)
        for j in range(6):  # the law, in the order of its NumPy form
            command[k, j] = (law[0, j] - law[1, j] * (measured[k, j] - theta_ref[k, j])
                             - law[2, j] * (rate[k, j] - theta_dot_ref[k, j]))
        status = actuate_kernel(k, theta_ref[k], settings, plant, step, state, saved, logs, buffers)
        if status != RAN:
            return k, status
    return end, RAN


def empty_state(q: np.ndarray, v: np.ndarray) -> LoopState:
    """The :class:`LoopState` at the run's start: at (q, v), no current set, no step made, no residual read."""
    nv = len(v)
    return LoopState(q.copy(), v.copy(), np.zeros((2, 6)), np.zeros(nv), np.zeros(6), np.zeros(1, np.int64),
                     np.zeros(1, np.int64), np.zeros(1))
