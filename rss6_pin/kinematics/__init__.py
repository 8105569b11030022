"""Geometry and kinematics of the 6-RSS: rotations, IK/FK and Γ (Eqs. 1-6), the Jacobians (Eqs. 7-11, 18), pose
sets and trajectories, with their compiled forms in :mod:`~rss6_pin.kinematics.kernels`."""
