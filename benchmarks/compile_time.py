"""Cold-start compile time of the Numba kernels, measured in a fresh process with an empty on-disk cache.

``@njit(cache=True)`` compiles each kernel on its first call and writes the machine code to the cache; later
processes load it.  This runs, in two fresh processes that share one empty cache directory
(``NUMBA_CACHE_DIR``), the first calls that ``rss6 reproduce`` makes, stage by stage in the order it meets them
(the joint references and Jacobians, the exact inverse dynamics of the feasibility check, one plant step, one
SMC period, the compiled closed loops of the LQR and of the SMC, the certificate's batch of exact-model states),
then the other compiled calls of the exact and the decoupled models; the
first process compiles, the second loads.  A kernel that an earlier
stage called is compiled with that stage, so each figure is what its stage adds.  The figures of the stages
marked in :data:`REPRODUCE` add up to the cold compile of everything the reproduction needs.  Each stage is timed
twice: wall-clock seconds, and the process's CPU seconds (``"cpu"``: compiling is single-threaded, so on a
shared machine the CPU time is the steadier figure).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

#: The stages ``rss6 reproduce`` runs (the import and the first seven stages of the probe).
REPRODUCE = ("import", "joint references", "inverse dynamics", "plant step", "SMC period", "closed loop (LQR)",
             "closed loop (SMC)", "closed loop (exact-estimate SMC)", "certificate states")

_PROBE = r"""
import json, time
t0, c0 = time.perf_counter(), time.process_time()
import numpy as np
from rss6_pin.design import Design
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.sim.control import JointReference, Measurement
from rss6_pin.sim.simulation import Plant, SimulationSettings, simulate
from rss6_pin.controllers.lqr import LQR
from rss6_pin.controllers.smc import SMC, SMCGains
design = Design.paper()
p, r = home_pose(design)
settings = SimulationSettings()
poses = paper_trajectory("I", "translation").sample(design, np.arange(0.0, 0.02, settings.sample_time_s))
seconds, cpu = {"import": time.perf_counter() - t0}, {"import": time.process_time() - c0}


def joint_references():
    joint_reference(design, poses)
    jacobian(design, poses.position, poses.rotation)


def exact_model():
    exact = ExactModel(design)
    exact.motor_terms(exact.assemble(p.copy(), r.copy()))
    exact.forward_dynamics(p.copy(), r.copy(), np.zeros(6), np.zeros(6))
    exact.motor_dynamics(np.zeros(6), np.zeros(6))


def plant_step():
    exact = ExactModel(design)
    state = exact.assemble(p.copy(), r.copy())
    Plant(design, Drive.from_design(design), settings).run(state.q, state.v, np.zeros(6), np.zeros(6))


def smc_period():
    smc = SMC.paper(design)
    smc(Measurement(0.0, np.zeros(6), np.zeros(6)),
        JointReference(np.zeros(6), np.zeros(6), np.zeros(6), p.copy(), r.copy()))


def decoupled():
    model = DecoupledModel(design)
    model.evaluate(np.zeros((2, 6)), np.zeros((2, 6)))
    model.evaluate(np.zeros(6), np.zeros(6), (p.copy(), r.copy()))


calls = {
    "joint references": joint_references,
    "inverse dynamics": lambda: ExactModel(design).inverse_dynamics(p.copy(), r.copy(), np.zeros(6), np.zeros(6)),
    "plant step": plant_step,
    "SMC period": smc_period,
    "closed loop (LQR)": lambda: simulate(design, LQR.paper(design), joint_reference(design, poses), settings),
    "closed loop (SMC)": lambda: simulate(design, SMC(design, SMCGains.paper(), record=True),
                                          joint_reference(design, poses), settings),
    "closed loop (exact-estimate SMC)": lambda: simulate(
        design, SMC(design, SMCGains.paper(), estimate="exact", record=True), joint_reference(design, poses), settings),
    "certificate states": lambda: ExactModel(design).motor_dynamics_along(
        np.zeros((2, 6)), np.zeros((2, 6)), np.stack([p, p]), np.stack([r, r])),
    "exact model (its other calls)": exact_model,
    "decoupled model (batch and one state)": decoupled,
}
for name, call in calls.items():
    start, start_cpu = time.perf_counter(), time.process_time()
    call()
    seconds[name], cpu[name] = time.perf_counter() - start, time.process_time() - start_cpu
print(json.dumps({"wall": seconds, "cpu": cpu}))
"""


def measure(cache_dir: str) -> dict:
    """Seconds per stage: {"cold": {"wall": {...}, "cpu": {...}}, "cached": {...}} (compile, then load from the disk
    cache), each with the sum of the :data:`REPRODUCE` stages under ``"reproduce"``.

    ``cache_dir`` must be empty: the first process compiles into it, the second loads from it (and so can
    the calling process, if it sets ``NUMBA_CACHE_DIR`` to it before it imports numba).
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = {}
    for label in ("cold", "cached"):
        done = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True)
        figures = json.loads(done.stdout.strip().splitlines()[-1])
        for seconds in figures.values():
            seconds["reproduce"] = sum(seconds[stage] for stage in REPRODUCE)
        out[label] = figures
    return out


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        print(json.dumps(measure(folder), indent=1))
