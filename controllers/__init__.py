"""Controllers for the 6-RSS manipulator: the sampled-controller protocol, SISO LQR and sliding-mode control.

- :mod:`.base`: :class:`Measurement`, :class:`JointReference`, the :class:`Controller`
  protocol the simulator calls, a minimal :class:`PD`, and :func:`sampled_loop_poles`.
- :mod:`.lqr`: the single-link LQR of §4.1 (Eqs. 27-30).
- :mod:`.smc`: the sliding-mode controller of §4.2 (Eqs. 31-39) on the decoupled model.
"""

from .base import PD, Controller, JointReference, Measurement, rigid_joint, sampled_loop_poles
from .lqr import LQR, PAPER_LQR_GAIN, LQRDesign, lqr_design, paper_lqr_design
from .smc import SMC, SMCGains, sat, sliding_variable, smc_torque

__all__ = [
    "LQR",
    "PAPER_LQR_GAIN",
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
