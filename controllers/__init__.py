"""Controllers for the 6-RSS manipulator: the sampled-controller protocol, SISO LQR and sliding-mode control.

- :mod:`.base`: a minimal :class:`PD` and :func:`sampled_loop_poles` (the protocol,
  :class:`Measurement`, :class:`JointReference`, :class:`Controller`, is :mod:`rss6_pin.sim.control`).
- :mod:`.lqr`: the single-link LQR of §4.1 (Eqs. 27-30).
- :mod:`.smc`: the sliding-mode controller of §4.2 (Eqs. 31-39) on the decoupled model.
- :mod:`.smc_kernels`: its law compiled (every period), with the gains as the kernel reads them.
"""

from rss6_pin.sim.control import Controller, JointReference, Measurement

from .base import PD, rigid_joint, sampled_loop_poles
from .lqr import LQR, LQRDesign, lqr_design, paper_lqr_design
from .smc import SMC, SMCGains, sat, sliding_variable, smc_torque

__all__ = [
    "LQR",
    "PD",
    "SMC",
    "Controller",
    "JointReference",
    "LQRDesign",
    "Measurement",
    "SMCGains",
    "lqr_design",
    "paper_lqr_design",
    "rigid_joint",
    "sampled_loop_poles",
    "sat",
    "sliding_variable",
    "smc_torque",
]
