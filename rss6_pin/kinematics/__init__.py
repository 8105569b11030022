"""Geometry and kinematics of the 6-RSS: the design's fixed points and frames (geometry), rotations, IK, FK and Γ
(position, Eqs. 1-6), the Jacobians and singularity measures (jacobian, Eqs. 7-11, 18), pose sets (poses) and
trajectories (trajectory), with their compiled forms in :mod:`~rss6_pin.kinematics.kernels`."""
