"""Compiled form of :func:`rss6_pin.kinematics.limits.limit_margins` (Numba), for the workspace sweeps' millions
of poses: the same arithmetic pose by pose, without NumPy's temporaries of shape (N, 45, 3).

The NumPy reference is :func:`~rss6_pin.kinematics.limits.limit_margins`; the tests compare the two to 1e-12.
Compiled on first call and cached on disk (``@njit(cache=True)``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin._jit import cross


class LimitGeometry(NamedTuple):
    """A design and its :class:`~rss6_pin.kinematics.limits.JointLimits` as the kernel reads them (SI)."""

    base_points_m: np.ndarray  #: (6, 3) O_i
    platform_points_m: np.ndarray  #: (6, 3) b_i, platform frame
    track_rotations: np.ndarray  #: (6, 3, 3) R_i
    axis_a_link: np.ndarray  #: (6, 3) the A_i housings' axes, input-link frames
    axis_b_platform: np.ndarray  #: (6, 3) the B_i housings' axes, platform frame
    l1_m: float
    cone_a_rad: float
    cone_b_rad: float
    theta_min_rad: float
    theta_max_rad: float
    coupler_gap_m: float  #: 2 r_c + clearance
    link_gap_m: float  #: r_c + r_l + clearance


@njit(cache=True, inline="always", error_model="numpy")
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always", error_model="numpy")
def _sub(a, b):
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@njit(cache=True, error_model="numpy")
def _segment_distance(p0, p1, q0, q1):
    """Least distance of the segments p0p1 and q0q1 (3-tuples), as limits.segment_distances."""
    d1, d2, w = _sub(p1, p0), _sub(q1, q0), _sub(p0, q0)
    a, e, b = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    c, f = _dot(d1, w), _dot(d2, w)
    denominator = a * e - b * b
    s = 0.0 if denominator <= 1e-12 * a * e else min(max((b * f - c * e) / denominator, 0.0), 1.0)
    t = min(max((b * s + f) / e, 0.0), 1.0)
    s = min(max((b * t - c) / a, 0.0), 1.0)
    g0, g1, g2 = w[0] + s * d1[0] - t * d2[0], w[1] + s * d1[1] - t * d2[1], w[2] + s * d1[2] - t * d2[2]
    return math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)


@njit(cache=True, error_model="numpy")
def _tilt(u, v):
    """Angle between the unit 3-tuples u and v [rad] (atan2 of |u × v| and u · v)."""
    c0, c1, c2 = cross(u, v)
    return math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), _dot(u, v))


@njit(cache=True, error_model="numpy")
def _rotate(r, x):
    return (r[0, 0] * x[0] + r[0, 1] * x[1] + r[0, 2] * x[2], r[1, 0] * x[0] + r[1, 1] * x[1] + r[1, 2] * x[2],
            r[2, 0] * x[0] + r[2, 1] * x[1] + r[2, 2] * x[2])


@njit(cache=True, error_model="numpy")
def _leg(geometry, position, r, theta_i, i):
    """O_i, A_i, B_i and the tilts at A_i and B_i of leg i, as 3-tuples and floats."""
    tr, o = geometry.track_rotations[i], geometry.base_points_m[i]
    c, s = math.cos(theta_i), math.sin(theta_i)
    x = (c * tr[0, 0] + s * tr[0, 1], c * tr[1, 0] + s * tr[1, 1], c * tr[2, 0] + s * tr[2, 1])
    y = (-s * tr[0, 0] + c * tr[0, 1], -s * tr[1, 0] + c * tr[1, 1], -s * tr[2, 0] + c * tr[2, 1])
    a = (o[0] + geometry.l1_m * x[0], o[1] + geometry.l1_m * x[1], o[2] + geometry.l1_m * x[2])
    rb = _rotate(r, geometry.platform_points_m[i])
    b = (position[0] + rb[0], position[1] + rb[1], position[2] + rb[2])
    d = _sub(b, a)
    norm = math.sqrt(_dot(d, d))
    u = (d[0] / norm, d[1] / norm, d[2] / norm)
    k = geometry.axis_a_link[i]
    axis_a = (k[0] * x[0] + k[1] * y[0] + k[2] * tr[0, 2], k[0] * x[1] + k[1] * y[1] + k[2] * tr[1, 2],
              k[0] * x[2] + k[1] * y[2] + k[2] * tr[2, 2])
    return (o[0], o[1], o[2]), a, b, _tilt(u, axis_a), _tilt(u, _rotate(r, geometry.axis_b_platform[i]))


@njit(cache=True, error_model="numpy")
def margins_kernel(geometry, position, rotation, theta, out):
    """Fill ``out`` (N, 5) with the margins [cone A, cone B, travel, coupler clearance, link clearance] of N poses
    (N, 3), (N, 3, 3) with their motor angles (N, 6)."""
    for n in range(position.shape[0]):
        legs = [_leg(geometry, position[n], rotation[n], theta[n, i], i) for i in range(6)]
        worst_a, worst_b, travel = 0.0, 0.0, np.inf
        for i in range(6):
            worst_a, worst_b = max(worst_a, legs[i][3]), max(worst_b, legs[i][4])
            travel = min(travel, theta[n, i] - geometry.theta_min_rad, geometry.theta_max_rad - theta[n, i])
        coupler, link = np.inf, np.inf
        for i in range(6):
            for j in range(6):
                if j > i:
                    coupler = min(coupler, _segment_distance(legs[i][1], legs[i][2], legs[j][1], legs[j][2]))
                if j != i:
                    link = min(link, _segment_distance(legs[i][1], legs[i][2], legs[j][0], legs[j][1]))
        out[n, 0] = geometry.cone_a_rad - worst_a
        out[n, 1] = geometry.cone_b_rad - worst_b
        out[n, 2] = travel
        out[n, 3] = coupler - geometry.coupler_gap_m
        out[n, 4] = link - geometry.link_gap_m
