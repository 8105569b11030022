"""Compiled per-step arithmetic of the simulator (Numba): the drive, the encoders, the plant's generalised forces
and torque columns, the limits' check and the second-order step's update.

Each kernel does, on the simulator's own buffers, what a NumPy expression in :mod:`rss6_pin.motor` and
:mod:`rss6_pin.simulation` would do in several calls on 6-vectors; the tests compare them with those references
(:meth:`rss6_pin.motor.Drive.step`, quadrature of it) to rounding.  Compiled on first call and cached on disk
(``@njit(cache=True)``), as :mod:`rss6_pin.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _expm1_complex(a, b):
    """e^{a + ib} − 1 without cancellation near 0: (expm1(a) cos b − 2 sin²(b/2)) + i e^a sin b."""
    return complex(math.expm1(a) * math.cos(b) - 2.0 * math.sin(0.5 * b) ** 2, math.exp(a) * math.sin(b))


@njit(cache=True, error_model="numpy")
def _decay_factors(x):
    """e^{−x}, (1 − e^{−x})/x and 2(x − 1 + e^{−x})/x² of a complex x (the series below |x| = 1e-3), as
    :func:`rss6_pin.motor._decay_moments`."""
    m1 = _expm1_complex(-x.real, -x.imag)  # e^{−x} − 1
    if abs(x) < 1e-3:
        return m1 + 1.0, 1 - x / 2 + x * x / 6 - x**3 / 24, 1 - x / 3 + x * x / 12 - x**3 / 60
    return m1 + 1.0, -m1 / x, 2 * (x + m1) / (x * x)


@njit(cache=True, error_model="numpy")
def drive_kernel(i_q, i_d, held, command, switch_s, h, constants, omega, out):
    """The drive over one step of length h (:meth:`rss6_pin.motor.Drive.advance`), per motor.

    ``constants`` = [limit, K_m, ω_c, N, L, d-q?] (:attr:`rss6_pin.motor.Drive.kernel_constants`).  The command
    is ``held`` until ``switch_s`` into the step, then ``command`` (a piece of zero length is skipped); each
    piece is :meth:`rss6_pin.motor.Drive.step` in closed form, with z = i_d + j i_q, the reference
    j clip(τ, ±limit)/K_m, the pole ω_c (+ j N ω for the d-q model) and the back-EMF forcing.  out[0] = i_q at
    the end, out[1] = its torque K_m i_q, out[2] = the step's mean torque, out[3] = its position-weighted mean
    torque (the pieces' moments combined), out[4] = i_d at the end.
    """
    limit, k_m, pole_rad_s, teeth, inductance = constants[0], constants[1], constants[2], constants[3], constants[4]
    dq = constants[5] != 0.0
    first_length = min(h, max(switch_s, 0.0))
    for j in range(i_q.shape[0]):
        z = complex(i_d[j], i_q[j])
        pole = complex(pole_rad_s, teeth * omega[j] if dq else 0.0)
        emf = complex(0.0, k_m * omega[j] / inductance if dq else 0.0)
        mean, position, offset = 0.0, 0.0, 0.0
        for piece in range(2):
            length = first_length if piece == 0 else h - first_length
            if piece == 1 or length > 0.0:  # the second piece always runs (for h = 0 it is the identity)
                reference = complex(0.0, min(max(held[j] if piece == 0 else command[j], -limit), limit) / k_m)
                final = (pole_rad_s * reference - emf) / pole
                decay, mean_factor, position_factor = _decay_factors(pole * length)
                piece_mean = k_m * (final + (z - final) * mean_factor).imag
                piece_position = k_m * (final + (z - final) * position_factor).imag
                z = final + (z - final) * decay
                if h > 0.0:  # ∫ over the piece of τ(t)/h and of 2 (h − t)/h² τ(t), the piece starting at `offset`
                    mean += piece_mean * (length / h)
                    position += (2 * (h - offset - length) * length * piece_mean
                                 + length * length * piece_position) / (h * h)
                else:
                    mean, position = piece_mean, piece_position
                offset += length
        out[0, j] = z.imag
        out[1, j] = k_m * z.imag
        out[2, j] = mean
        out[3, j] = position
        out[4, j] = z.real


@njit(cache=True, error_model="numpy")
def encoder_kernel(q, motor_q, noise_rad, resolution_rad, previous, sample_time_s, first, theta, measured, rate):
    """The encoders of one sample (:func:`rss6_pin.simulation.simulate`): θ = q[motor_q], the quantised reading
    rint((θ + noise)/resolution)·resolution and its backward-difference rate (0 at the first sample)."""
    for j in range(motor_q.shape[0]):
        theta[j] = q[motor_q[j]]
        measured[j] = np.rint((theta[j] + noise_rad[j]) / resolution_rad) * resolution_rad
        rate[j] = 0.0 if first else (measured[j] - previous[j]) / sample_time_s


@njit(cache=True, error_model="numpy")
def motor_load_kernel(tau_tree, motor_v, torque, viscous, v):
    """tau_tree[motor_v] = torque − viscous · v[motor_v]: the generalised forces of a plant step
    (:meth:`rss6_pin.exact.ExactModel.constrained_acceleration`; the other entries are left as they are)."""
    for j in range(motor_v.shape[0]):
        tau_tree[motor_v[j]] = torque[j] - viscous * v[motor_v[j]]


@njit(cache=True, error_model="numpy")
def plant_load_kernel(i_q, i_d, held, command, switch_s, h, drive_constants, v, motor_v, viscous, extra_nm,
                      previous_mean, first, tau_tree, rhs, motor_rows, weight, period_mean, out):
    """Everything a plant step needs before its solve (:class:`rss6_pin.simulation.Plant`), in one call.

    The drive's step (:func:`drive_kernel` into ``out``, with the rotor speeds v[motor_v]); the generalised
    forces tau_tree[motor_v] = τ̄ + extra − K_v θ̇ (:meth:`rss6_pin.exact.ExactModel.constrained_acceleration`);
    the ``"ab2"`` step's two torque columns in the solver's right-hand side, rows ``motor_rows``: τ̄ − τ̄_prev
    (the jump since the previous step; 0 on the ``first``) and τ̃ − τ̄ (the position weighting's excess); and
    period_mean += weight · τ̄ (the control period's mean torque, weight = 1 / substeps).
    """
    omega = np.empty(motor_v.shape[0])
    for j in range(motor_v.shape[0]):
        omega[j] = v[motor_v[j]]
    drive_kernel(i_q, i_d, held, command, switch_s, h, drive_constants, omega, out)
    for j in range(motor_v.shape[0]):
        mean = out[2, j]
        tau_tree[motor_v[j]] = mean + extra_nm[j] - viscous * omega[j]
        rhs[motor_rows[j], 0] = 0.0 if first else mean - previous_mean[j]
        rhs[motor_rows[j], 1] = out[3, j] - mean
        period_mean[j] += weight * mean


@njit(cache=True, error_model="numpy")
def within_limits_kernel(theta, theta_ref, command, max_error):
    """True if every |θ − θ_d| <= max_error and every command is finite (NaN fails): a sample may go on."""
    for j in range(theta.shape[0]):
        if not (abs(theta[j] - theta_ref[j]) <= max_error and np.isfinite(command[j])):
            return False
    return True


@njit(cache=True, error_model="numpy")
def second_order_step_kernel(a, response, previous_a, v, h, first, out):
    """The update of :mod:`rss6_pin.simulation`'s ``"ab2"`` step, per tree velocity.

    ``response`` (nv, 2) holds W Δτ (the torque's jump since the previous step) and W (τ̃ − τ̄).  out[0] = the
    smooth part's rate ḟ = (a − W Δτ − a_prev)/h (0 on the first step), out[1] = the configuration increment
    h v + ½ h² (a + W (τ̃ − τ̄)) + ⅙ h³ ḟ, out[2] = the new velocity v + h a + ½ h² ḟ.
    """
    for j in range(a.shape[0]):
        rate = 0.0 if first else (a[j] - response[j, 0] - previous_a[j]) / h
        out[0, j] = rate
        out[1, j] = h * v[j] + 0.5 * h * h * (a[j] + response[j, 1]) + h * h * h / 6.0 * rate
        out[2, j] = v[j] + h * a[j] + 0.5 * h * h * rate


