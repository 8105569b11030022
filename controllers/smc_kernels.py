"""Compiled form of the sliding-mode law of :mod:`rss6_pin.controllers.smc` (Numba): τ = M̂ q̈_r + N̂ − A s − F sat(s/Φ)
(Eqs. 32, 34-35), every SMC period.

:func:`rss6_pin.controllers.smc.smc_torque` is the NumPy reference; the tests compare the two to rounding.
Compiled on first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit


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
