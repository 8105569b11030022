"""The closed loop of :func:`rss6_pin.sim.simulation.simulate`, compiled, for a static linear joint law.

A controller whose law is τ = τ₀ − K_θ (θ_m − θ_d) − K_ω (θ̇_m − θ̇_d) with constant gains and no state (the PD
and the LQR of :mod:`controllers`, their ``linear_law``) needs no Python between two samples: here every sample
(the encoders, the law, the limits, the drive with the latency's switch, the plant's constrained solve, the
``"ab2"`` update and the integration) is the same sequence of kernels that ``simulate``'s Python loop calls one
by one (:func:`samples_kernel`).  The tests hold the two loops to rounding.
"""

from __future__ import annotations

import math

from numba import njit

from rss6_pin.dynamics.plant_kernels import integrate_kernel, solve_kernel

from .step_kernels import encoder_kernel, plant_load_kernel, second_order_step_kernel, within_limits_kernel

#: :func:`samples_kernel`'s outcome: it ran every sample asked; a sample broke the limits (the caller stops the
#: run there, with its message); the compiled solve refused a plant step (a leg at its serial singularity: the
#: caller runs that sample and the rest with Pinocchio's).
RAN, STOPPED, SINGULAR = 0, 1, 2
#: The entries of :func:`samples_kernel`'s ``numbers``.
SAMPLE_TIME, STEP, SWITCH, RESOLUTION, MAX_ERROR, CLOSURE_LIMIT, VISCOUS, DETENT, TEETH, WEIGHT = range(10)
#: The entries of its ``counts``.
SUBSTEPS, DELAY, RESIDUAL_EVERY, COUNT = range(4)


@njit(cache=True, error_model="numpy")
def _copy(q, v, drive, previous_a, previous_mean, flags, q_to, v_to, drive_to, previous_a_to, previous_mean_to,
          flags_to):
    """The loop's state copied into the second six arrays (saved before a period, restored after a refused one)."""
    q_to[:] = q
    v_to[:] = v
    drive_to[:] = drive
    previous_a_to[:] = previous_a
    previous_mean_to[:] = previous_mean
    flags_to[:] = flags


@njit(cache=True, error_model="numpy")
def _period(plan, drive_constants, numbers, counts, motor_q, motor_v, held, command, q, v, drive, history, flags,
            buffers, torque):
    """One control period of the plant (``Plant.run``): ``substeps`` drive steps and ``"ab2"`` plant steps from
    (q, v), in place on q, v, the drive's currents ``drive`` (2, 6) [i_q, i_d], ``history`` (nv,) and (6,) [the
    last step's acceleration, its mean torque], flags[0] (1 once a step was made) and ``torque`` (the period's
    mean).  Returns the last solve's closure residual, or −1 if the compiled solve refused a step (the state is
    then partly stepped: the caller restores it)."""
    legs, platform, inertia, indices, gravity, gains = plan
    tau, rhs, responses, acceleration, update, drive_out, extra, q_next, work, motor_rows = buffers
    previous_a, previous_mean = history
    h = numbers[STEP]
    torque[:] = 0.0
    residual = 0.0
    for step in range(counts[SUBSTEPS]):
        first = flags[0] == 0  # no step yet: the second-order update starts as Taylor's
        for j in range(6):  # the stepper's detent torque −T_d sin(4 N θ) (Plant._detent)
            extra[j] = 0.0 if numbers[DETENT] == 0.0 else -numbers[DETENT] * math.sin(
                4 * numbers[TEETH] * q[motor_q[j]])
        plant_load_kernel(drive[0], drive[1], held, command, numbers[SWITCH] - step * h, h, drive_constants, v, motor_v,
                          numbers[VISCOUS], extra, previous_mean, first, tau, rhs, motor_rows, numbers[WEIGHT],
                          torque, drive_out)
        drive[0] = drive_out[0]
        drive[1] = drive_out[4]
        residual = solve_kernel(legs, platform, inertia, indices, gravity, gains, q, v, tau, rhs, acceleration,
                                responses, work)
        if residual < 0.0:
            return residual
        second_order_step_kernel(acceleration, responses, acceleration if first else previous_a, v, h, first, update)
        previous_a[:] = acceleration
        previous_mean[:] = drive_out[2]
        flags[0] = 1
        integrate_kernel(indices, q, update[1], q_next)
        q[:] = q_next
        v[:] = update[2]
    return residual


@njit(cache=True, error_model="numpy")
def samples_kernel(begin, end, law, theta_ref, theta_dot_ref, phase, numbers, counts, motor_q, motor_v, plan,
                   drive_constants, q, v, drive, history, flags, worst, logs, platform_q, buffers):
    """Samples begin..end−1 of the closed loop, as ``simulate``'s Python loop runs them; returns (the sample
    reached, :data:`RAN` / :data:`STOPPED` / :data:`SINGULAR`).

    ``law`` (3, 6) = [τ₀, K_θ, K_ω]; ``theta_ref``, ``theta_dot_ref`` (K, 6) the references; ``phase`` (6,) the
    encoders' offset [rad]; ``numbers`` and ``counts`` as :data:`SAMPLE_TIME` and :data:`SUBSTEPS` list them;
    ``plan`` the plant's kernel inputs (:class:`rss6_pin.dynamics.plant_kernels.PlantLayout` and its gains).  The state
    is stepped in place: q, v, the drive's [i_q, i_d] (i_q set from the first command while flags[1] is 0),
    ``history`` and flags[0] (:func:`_period`) and ``worst`` (1,), the worst closure residual read so far;
    ``logs`` (5, K, 6) [θ, θ_m, θ̇_m, τ command, τ delivered] and ``platform_q`` (K, 7) are written per sample.  At
    :data:`STOPPED` the sample's logs are written and the state is that sample's; at :data:`SINGULAR` the state is
    restored to the sample's start, for the caller to run it.
    """
    theta, measured, rate, command, delivered = logs[0], logs[1], logs[2], logs[3], logs[4]
    saved_q, saved_v, saved_drive = q.copy(), v.copy(), drive.copy()
    saved_a, saved_mean, saved_flags = history[0].copy(), history[1].copy(), flags.copy()
    q0, delay, count = plan[3][6, 0], counts[DELAY], counts[COUNT]
    for k in range(begin, end):
        encoder_kernel(q, motor_q, phase, numbers[RESOLUTION], measured[k - 1], numbers[SAMPLE_TIME], k == 0,
                       theta[k], measured[k], rate[k])
        for j in range(6):  # the law, in the order of its NumPy form
            command[k, j] = (law[0, j] - law[1, j] * (measured[k, j] - theta_ref[k, j])
                             - law[2, j] * (rate[k, j] - theta_dot_ref[k, j]))
        if flags[1] == 0:  # the drive was already delivering the first command: i_q = clip(τ) / K_m
            limit = drive_constants[0]
            for j in range(6):
                drive[0, j] = min(max(command[k, j], -limit), limit) / drive_constants[1]
            flags[1] = 1
        platform_q[k] = q[q0:q0 + 7]
        if not (within_limits_kernel(theta[k], theta_ref[k], command[k], numbers[MAX_ERROR])
                and worst[0] <= numbers[CLOSURE_LIMIT]):
            return k, STOPPED
        _copy(q, v, drive, history[0], history[1], flags, saved_q, saved_v, saved_drive, saved_a, saved_mean,
              saved_flags)
        residual = _period(plan, drive_constants, numbers, counts, motor_q, motor_v, command[max(0, k - delay - 1)],
                           command[max(0, k - delay)], q, v, drive, history, flags, buffers, delivered[k])
        if residual < 0.0:
            _copy(saved_q, saved_v, saved_drive, saved_a, saved_mean, saved_flags, q, v, drive, history[0], history[1],
                  flags)
            return k, SINGULAR
        if k % counts[RESIDUAL_EVERY] == 0 or k == count - 1:
            worst[0] = max(worst[0], residual)
    return end, RAN
