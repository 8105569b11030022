"""A controller of your own on the exact plant: a joint PD with the exact holding torques as feed-forward.

    python examples/custom_controller.py

Any object with ``name``, ``sample_time_s``, ``reset()`` and ``__call__(measurement, reference) -> torques [N·m]``
is a controller (:mod:`rss6_pin.sim.control`). The simulator runs it at 1 ms on the exact constrained dynamics
through the declared drive, encoders and latency, over 2 s of the paper's case I translation.
"""

import numpy as np

from rss6_pin import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.sim.simulation import simulate


class GravityPD:
    """τ = G(θ_home) − K_p (θ − θ_d) − K_d θ̇, the gravity term the exact model's holding torques at home."""

    name, sample_time_s = "PD + gravity", 1e-3

    def __init__(self, design: Design) -> None:
        self.hold_nm = ExactModel(design).gravity_torque(np.zeros(6))

    def reset(self) -> None:
        pass

    def __call__(self, measurement, reference) -> np.ndarray:
        return self.hold_nm - 60.0 * (measurement.theta_rad - reference.theta_rad) - 0.05 * measurement.theta_dot


design = Design.paper()
path = paper_trajectory("I", "translation")
references = joint_reference(design, path.sample(design, np.arange(0.0, 2.0, 1e-3)))
result = simulate(design, GravityPD(design), references)
print(f"largest joint error {np.degrees(np.abs(result.joint_error_rad).max()):.4f}°, "
      f"largest closure residual {result.closure_residual_max_m:.2e} m")
