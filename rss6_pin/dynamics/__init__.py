"""Models of the machine's dynamics: the URDF and Pinocchio model, the exact constrained dynamics, the paper's
decoupled and single-link approximations, the stepper drive, joint loads and the MJCF export, with their compiled
forms in the ``*_kernels`` modules."""
