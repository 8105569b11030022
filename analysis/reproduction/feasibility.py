"""How fast can a reference path run before the motors saturate (the paper's section 5 question)."""

from __future__ import annotations

import numpy as np

from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.kinematics.trajectory import SineTrajectory


def highest_feasible_frequency(
    design: Design, trajectory: SineTrajectory, torque_limit_nm: float, phases: int = 120
) -> float:
    """The highest ω [rad/s] at which the exact feed-forward torque of the path stays within the limit.

    Along a path x(φ) = a sin φ run at φ = ω t, θ̇ = ω θ'(φ) and θ̈ = ω² θ''(φ), so the exact
    torque is τ = ω² α(φ) + ω β(φ) + g(φ) (inertia and velocity products; viscous friction;
    gravity).  Evaluating the exact inverse dynamics at ω = 0, 1, 2 gives α, β, g exactly;
    the limit is reached at the smallest positive root of |τ_i(φ; ω)| = τ_max over φ and i.
    """
    model = ExactModel(design)
    phi = np.linspace(0.0, 2 * np.pi, phases, endpoint=False)
    torques = []
    for omega in (0.0, 1.0, 2.0):
        samples = trajectory.with_frequency(1.0).sample(design, phi)
        tau = [model.inverse_dynamics(p, r, omega * xi, omega**2 * xid) for p, r, xi, xid in
               zip(samples.position, samples.rotation, samples.twist, samples.twist_dot, strict=True)]
        torques.append(np.array(tau))
    g = torques[0]
    alpha = (torques[2] - 2 * torques[1] + g) / 2
    beta = torques[1] - g - alpha
    if np.abs(g).max() >= torque_limit_nm:
        return 0.0
    best = np.inf
    for sign in (1.0, -1.0):  # α ω² + β ω + g = ±τ_max
        c = g - sign * torque_limit_nm
        disc = beta**2 - 4 * alpha * c
        with np.errstate(invalid="ignore", divide="ignore"):
            roots = np.stack([(-beta + np.sqrt(disc)) / (2 * alpha), (-beta - np.sqrt(disc)) / (2 * alpha)])
        roots = roots[np.isfinite(roots) & (roots > 0)]
        if roots.size:
            best = min(best, float(roots.min()))
    return best
