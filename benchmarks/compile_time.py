"""Cold-start compile time of the Numba kernels, measured in a fresh process with an empty on-disk cache.

``@njit(cache=True)`` compiles each kernel on its first call and writes the machine code to the cache; later
processes load it.  This runs the first call of each public kernel function in two fresh processes that share one
empty cache directory (``NUMBA_CACHE_DIR``): the first process compiles, the second loads.  A kernel that an
earlier one calls is compiled with it, so each figure is what that first call adds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

_PROBE = r"""
import json, time
t0 = time.perf_counter()
import numpy as np
from rss6_pin.dynamics import decoupled_kernels
from rss6_pin import Design
from rss6_pin.kinematics import kernels
from rss6_pin.kinematics import position as kinematics
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
design = Design.paper()
model = DecoupledModel(design)
exact = ExactModel(design)
p, r = kinematics.home_pose(design)
p, r = p[None], r[None]  # not as_poses: it would compile valid_poses before its first call is timed
imported = time.perf_counter()
seconds = {"import": imported - t0}


def plant_step():
    from rss6_pin.dynamics.motor import Drive
    from rss6_pin.sim.simulation import Plant, SimulationSettings

    state = exact.assemble(p[0].copy(), r[0].copy())
    Plant(design, Drive.from_design(design), SimulationSettings()).run(state.q, state.v, np.zeros(6), np.zeros(6))


calls = {
    "inverse_kinematics": lambda: kernels.inverse_kinematics(design, p, r),
    "jacobians": lambda: kernels.jacobians(design, p, r),
    "jacobian_rate": lambda: kernels.jacobian_rate(design, p, r, np.zeros((1, 6))),
    "forward_kinematics": lambda: kernels.forward_kinematics(design, np.zeros((1, 6)), p, r),
    "decoupled_terms": lambda: decoupled_kernels.decoupled_terms(model, np.zeros((1, 6)), np.zeros((1, 6)), p, r),
    "measured_model": lambda: decoupled_kernels.measured_model(model, np.zeros(6), np.zeros(6), p[0], r[0], 1e-12),
    "valid_poses": lambda: kernels.valid_poses(p, r, 1e6, 1e-9),
    "inverse_kinematics_pose": lambda: kernels.inverse_kinematics_pose(design, p[0], r[0], -1, 1e6, 1e-9),
    "jacobian_matrices": lambda: kernels.jacobian_matrices(design, p, r),
    "jacobian_pose": lambda: kernels.jacobian_pose(design, p[0], r[0], -1, 1e6, 1e-9, 1e-5),
    "forward_kinematics_pose": lambda: kernels.forward_kinematics_pose(design, np.zeros(6), p[0].copy(),
                                                                       r[0].copy(), 1e-12, 30, -1, 1e6, 1e-9),
    # rss6_pin.dynamics.exact_kernels, through the ExactModel calls that run it
    "assembly (assemble)": lambda: exact.assemble(p[0].copy(), r[0].copy()),
    "motor_terms (KKT)": lambda: exact.motor_terms(exact.assemble(p[0].copy(), r[0].copy())),
    "inverse_dynamics": lambda: exact.inverse_dynamics(p[0].copy(), r[0].copy(), np.zeros(6), np.zeros(6)),
    "forward_dynamics": lambda: exact.forward_dynamics(p[0].copy(), r[0].copy(), np.zeros(6), np.zeros(6)),
    "motor_dynamics": lambda: exact.motor_dynamics(np.zeros(6), np.zeros(6)),
    # rss6_pin.dynamics.plant_kernels and rss6_pin.sim.step_kernels, through one plant step
    "plant step": plant_step,
}
for name, call in calls.items():
    start = time.perf_counter()
    call()
    seconds[name] = time.perf_counter() - start
print(json.dumps(seconds))
"""


def measure(cache_dir: str) -> dict:
    """Seconds per first call: {"cold": {...}, "cached": {...}} (compile, then load from the disk cache).

    ``cache_dir`` must be empty: the first process compiles into it, the second loads from it (and so can
    the calling process, if it sets ``NUMBA_CACHE_DIR`` to it before it imports numba).
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = {}
    for label in ("cold", "cached"):
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True)
        out[label] = json.loads(done.stdout.strip().splitlines()[-1])
    return out
