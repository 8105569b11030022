"""What each position of the workspace offers: the tilt and torsion it reaches, its velocity and force transmission.

At a platform position p and the sweep's orientation R₀:

- **the largest tilt**: the largest α such that every pose R₀ exp(β [cos φ, sin φ, 0]^) with β ≤ α is admissible at
  each of :data:`AZIMUTHS` tilt axes φ (a cone of half-angle α the platform can sweep around its normal there);
- **the largest torsion**: the largest ψ such that every pose R₀ Rz(±ψ') with ψ' ≤ ψ is admissible (turning about
  the platform's normal both ways);
- **the velocity and force transmission** of pure translation at R₀: with J_v the translational columns of
  J = J_q⁻¹ J_x (Eq. 11, θ̇ = J_v v), a unit motor rate ‖θ̇‖ = 1 rad/s moves the platform at between
  1/σ_max(J_v) and 1/σ_min(J_v) m/s, and a unit torque ‖τ‖ = 1 N·m holds a force F = J_vᵀ τ of between
  σ_min(J_v) and σ_max(J_v) N (power balance τ·θ̇ = F·v).

Admissible means reachable (every Γ_i ≥ 0, Eq. 4) and, given limits, within every joint limit
(:mod:`rss6_pin.kinematics.limits`).  The angles are scanned on a grid of :data:`ANGLE_STEP_RAD` up to
:data:`MAX_ANGLE_RAD`, so a map is exact to one step; NaN where p is not admissible at R₀.
"""

from __future__ import annotations

import math

import numpy as np

from rss6_pin.design import Design
from rss6_pin.engines import kernels
from rss6_pin.kinematics.boundary import admissible_mask
from rss6_pin.kinematics.limits import JointLimits
from rss6_pin.kinematics.position import inverse_kinematics_masked
from rss6_pin.kinematics.rotations import exp_so3, rpy

#: Step of the tilt and torsion scans [rad]: 1°, the resolution a designer reads off a map (91 steps to 90°).
ANGLE_STEP_RAD = math.radians(1.0)
#: The scans stop at 90°: beyond, the platform would face sideways, which no 6-RSS design reaches.
MAX_ANGLE_RAD = math.radians(90.0)
#: Tilt axes scanned, every 45° about the normal: the tilt of a 6-RSS platform is limited in about six directions
#: (its legs), so eight axes find the least of them to within a few degrees.
AZIMUTHS = 8
#: The map columns of :func:`capability_chunk`, each as a designer reads it: what it is, unit, factor from SI.
LABELS = {
    "max_tilt_rad": ("largest tilt at every azimuth", "deg", 180.0 / math.pi),
    "max_torsion_rad": ("largest torsion about the normal, both ways", "deg", 180.0 / math.pi),
    "speed_gain_min_m_per_rad": ("least platform speed per motor rate", "mm/s per rad/s", 1e3),
    "speed_gain_max_m_per_rad": ("most platform speed per motor rate", "mm/s per rad/s", 1e3),
    "force_gain_min_n_per_nm": ("least platform force per motor torque", "N per N·m", 1.0),
    "force_gain_max_n_per_nm": ("most platform force per motor torque", "N per N·m", 1.0),
}
COLUMNS = tuple(LABELS)


def scan_rotations(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tilts (AZIMUTHS, steps, 3, 3) and torsions (2, steps, 3, 3) scanned from ``rotation``, by angle."""
    angles = np.arange(0.0, MAX_ANGLE_RAD + ANGLE_STEP_RAD / 2, ANGLE_STEP_RAD)
    phi = 2 * np.pi * np.arange(AZIMUTHS) / AZIMUTHS
    axes = np.stack([np.cos(phi), np.sin(phi), np.zeros(AZIMUTHS)], axis=1)
    tilts = rotation @ exp_so3((axes[:, None, :] * angles[None, :, None]).reshape(-1, 3))
    torsions = rotation @ rpy(0.0, 0.0, np.concatenate([angles, -angles]))
    return tilts.reshape(AZIMUTHS, len(angles), 3, 3), torsions.reshape(2, len(angles), 3, 3)


def largest_angle(admissible_by_angle: np.ndarray) -> np.ndarray:
    """(N, K, steps) admissibility along K scans from angle 0 → the largest angle [rad] up to which all K hold,
    (N,); NaN where angle 0 does not."""
    leading = np.argmin(np.concatenate([admissible_by_angle, np.zeros((*admissible_by_angle.shape[:2], 1), bool)],
                                       axis=2), axis=2)  # the first False of each scan
    steps = leading.min(axis=1)
    return np.where(steps > 0, (steps - 1) * ANGLE_STEP_RAD, np.nan)


def transmission(design: Design, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Singular values σ_max, σ_min of J_v [rad/m] at N positions and one rotation, shape (N, 2) (NaN out of reach)."""
    result = np.full((len(position), 2), np.nan)
    theta, ok, _ = inverse_kinematics_masked(design, position, rotation)
    reach = np.all(ok, axis=1)
    if np.any(reach):
        rotations = np.broadcast_to(rotation, (int(reach.sum()), 3, 3))
        _, jac = kernels("rss6_pin.kinematics.kernels").jacobian_at(design, position[reach], rotations, theta[reach])
        sigma = np.linalg.svd(jac[..., :3], compute_uv=False)
        result[reach] = sigma[:, [0, -1]]
    return result


def capability_chunk(design: Design, limits: JointLimits | None, rotation: np.ndarray,
                     position: np.ndarray) -> dict[str, np.ndarray]:
    """The :data:`COLUMNS` of N positions at the orientation ``rotation`` (SI)."""
    n = len(position)
    result = {name: np.full(n, np.nan) for name in COLUMNS}
    here = admissible_mask(design, position, np.broadcast_to(rotation, (n, 3, 3)), limits)
    if not np.any(here):
        return result
    p = position[here]
    for name, scans in zip(("max_tilt_rad", "max_torsion_rad"), scan_rotations(rotation), strict=True):
        k, steps = scans.shape[:2]
        poses = np.repeat(p, k * steps, axis=0)
        flags = admissible_mask(design, poses, np.tile(scans.reshape(-1, 3, 3), (len(p), 1, 1)), limits)
        result[name][here] = largest_angle(flags.reshape(len(p), k, steps))
    sigma = transmission(design, p, rotation)
    result["speed_gain_min_m_per_rad"][here], result["speed_gain_max_m_per_rad"][here] = 1.0 / sigma.T
    result["force_gain_min_n_per_nm"][here], result["force_gain_max_n_per_nm"][here] = sigma[:, 1], sigma[:, 0]
    return result
