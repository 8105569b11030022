"""Joint loads along a trajectory of your own: a 20 mm circle in x-y at 0.5 Hz, with a 0.2 kg payload.

    python examples/joint_loads_along_a_trajectory.py

The loads come from the exact constrained dynamics (the closure forces and Newton-Euler of every link), with the
torques that realise the motion exactly; prints the peaks a designer sizes the joints and bearings with.
"""

import numpy as np

from rss6_pin import Design, home_pose
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.loads import joint_loads_from_motion

exact = ExactModel(Design(payload_mass=0.2))
home, rotation = home_pose(exact.design)
omega, radius = 2 * np.pi * 0.5, 0.02
t = np.linspace(0.0, 2.0, 101)
position = home + radius * np.column_stack([np.cos(omega * t) - 1.0, np.sin(omega * t), np.zeros_like(t)])
velocity = radius * omega * np.column_stack([-np.sin(omega * t), np.cos(omega * t), np.zeros_like(t)])
acceleration = -radius * omega**2 * np.column_stack([np.cos(omega * t), np.sin(omega * t), np.zeros_like(t)])
twist = np.hstack([velocity, np.zeros_like(velocity)])  # [v; ω] in the world frame
twist_dot = np.hstack([acceleration, np.zeros_like(acceleration)])
loads = joint_loads_from_motion(exact, position, np.broadcast_to(rotation, (len(t), 3, 3)), twist, twist_dot)
print(f"peak force at B_i {np.linalg.norm(loads.platform_force_n, axis=-1).max():.3f} N, "
      f"at A_i {np.linalg.norm(loads.coupler_force_a_n, axis=-1).max():.3f} N, "
      f"bearing {np.linalg.norm(loads.bearing_force_n, axis=-1).max():.3f} N, "
      f"motor torque {np.abs(loads.motor_torque_nm).max():.3f} N·m, "
      f"coupler compression {-loads.coupler_axial_force_n.min():.3f} N")
