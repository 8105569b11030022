"""The model-error bound F of another design: how large a switching gain its SMC needs.

    python examples/model_error_of_another_design.py

Bounds the torque error Δf of the paper's decoupled model (Eqs. 36-37) against the exact dynamics over the
experiments' region, with the quick search, for a design with 10 % longer couplers, and prints F_i per joint
beside the paper's design.
"""

import dataclasses
import tempfile

import numpy as np

from rss6_pin import Design
from rss6_pin.analysis.model_error.job import QUICK, run_model_error

for design in (Design.paper(), dataclasses.replace(Design.paper(), l2=0.3135)):
    with tempfile.TemporaryDirectory() as folder:
        summary = run_model_error(folder, design, QUICK)
    bounds = np.asarray(summary.F_per_joint_nm[0] if np.ndim(summary.F_per_joint_nm) == 2 else summary.F_per_joint_nm)
    print(f"l2 = {design.l2 * 1e3:.1f} mm: F_i = " + ", ".join(f"{f:.3f}" for f in bounds) + " N·m")
