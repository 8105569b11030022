"""Controllers for the 6-RSS manipulator: SISO LQR and sliding-mode control."""
