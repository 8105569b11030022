"""Compiled form of the stepper drive of :mod:`rss6_pin.dynamics.motor` (Numba): one step of the current loop
per motor in closed form, with the step's mean and position-weighted torque.

:meth:`rss6_pin.dynamics.motor.Drive.step` is the NumPy reference; the tests compare the two to rounding.
Compiled on first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from numba import njit


class DriveConstants(NamedTuple):
    """A :class:`rss6_pin.dynamics.motor.Drive` as :func:`drive_kernel` reads it (:func:`drive_constants`)."""

    limit_nm: float  #: the torque limit
    torque_constant_nm_per_a: float  #: K_m
    pole_rad_s: float  #: the current loop's pole ω_c
    teeth: float  #: the rotor's teeth N
    inductance_h: float  #: L
    dq: bool  #: the d-q electrical model (else the current source)
    torque_gain: float  #: g, delivered per demanded torque
    rate_gain_rad_s_per_nm: float  #: G (0: a torque source)
    rate_loop_nms_per_rad: float  #: B, a rate source's speed loop


def drive_constants(drive) -> DriveConstants:
    """The :class:`DriveConstants` of a :class:`rss6_pin.dynamics.motor.Drive`."""
    params = drive.params
    return DriveConstants(float(drive.torque_limit_nm), float(params.K_m), float(drive.pole_rad_s), float(params.N),
                          float(params.L), drive.electrical == "dq", float(drive.torque_gain),
                          float(drive.rate_gain_rad_s_per_nm), float(drive.rate_loop_nms_per_rad))


@njit(cache=True, error_model="numpy")
def limited_torque_kernel(constants, command, omega):
    """The demanded torque of one motor clipped to the limit (:meth:`rss6_pin.dynamics.motor.Drive.limited_torque`):
    g u for a torque source, g B (G u − ω) for a rate source."""
    demand = command if constants.rate_gain_rad_s_per_nm == 0.0 else constants.rate_loop_nms_per_rad * (
        constants.rate_gain_rad_s_per_nm * command - omega)
    limit = constants.limit_nm
    return min(max(constants.torque_gain * demand, -limit), limit)


@njit(cache=True, error_model="numpy")
def _expm1_complex(a, b):
    """e^{a + ib} − 1 without cancellation near 0: (expm1(a) cos b − 2 sin²(b/2)) + i e^a sin b."""
    return complex(math.expm1(a) * math.cos(b) - 2.0 * math.sin(0.5 * b) ** 2, math.exp(a) * math.sin(b))


@njit(cache=True, error_model="numpy")
def _decay_factors(x):
    """e^{−x}, (1 − e^{−x})/x and 2(x − 1 + e^{−x})/x² of a complex x (the series below |x| = 1e-3), as
    :func:`rss6_pin.dynamics.motor._decay_moments`."""
    m1 = _expm1_complex(-x.real, -x.imag)  # e^{−x} − 1
    if abs(x) < 1e-3:
        return m1 + 1.0, 1 - x / 2 + x * x / 6 - x**3 / 24, 1 - x / 3 + x * x / 12 - x**3 / 60
    return m1 + 1.0, -m1 / x, 2 * (x + m1) / (x * x)


@njit(cache=True, error_model="numpy")
def drive_kernel(i_q, i_d, held, command, switch_s, h, constants, omega, out):
    """The drive over one step of length h (:meth:`rss6_pin.dynamics.motor.Drive.advance`), per motor.

    ``constants`` is a :class:`DriveConstants` (:attr:`rss6_pin.dynamics.motor.Drive.kernel_constants`).  The command
    is ``held`` until ``switch_s`` into the step, then ``command`` (a piece of zero length is skipped); each
    piece is :meth:`rss6_pin.dynamics.motor.Drive.step` in closed form, with z = i_d + j i_q, the reference
    j clip(τ*, ±limit)/K_m (:func:`limited_torque_kernel`, at the step's rotor speed ω), the pole ω_c (+ j N ω
    for the d-q model) and the back-EMF forcing.  out[0] = i_q at the end, out[1] = its torque K_m i_q, out[2] =
    the step's mean torque, out[3] = its position-weighted mean torque (the pieces' moments combined), out[4] =
    i_d at the end.
    """
    k_m, pole_rad_s = constants.torque_constant_nm_per_a, constants.pole_rad_s
    teeth, inductance, dq = constants.teeth, constants.inductance_h, constants.dq
    first_length = min(h, max(switch_s, 0.0))
    for j in range(i_q.shape[0]):
        z = complex(i_d[j], i_q[j])
        pole = complex(pole_rad_s, teeth * omega[j] if dq else 0.0)
        emf = complex(0.0, k_m * omega[j] / inductance if dq else 0.0)
        mean, position, offset = 0.0, 0.0, 0.0
        for piece in range(2):
            length = first_length if piece == 0 else h - first_length
            if piece == 1 or length > 0.0:  # the second piece always runs (for h = 0 it is the identity)
                demand = limited_torque_kernel(constants, held[j] if piece == 0 else command[j], omega[j])
                reference = complex(0.0, demand / k_m)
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
