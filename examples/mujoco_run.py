"""The exported model in MuJoCo: the platform held at home by the exact model's holding torques for 0.5 s.

    python examples/mujoco_run.py

Writes the design as MJCF (``rss6 export-mjcf`` does the same), loads it in MuJoCo, starts it from the exact
model's assembled home state and applies the exact holding torques: the platform stays put (its soft closures let
it sag by nanometres); without them it falls.
"""

import tempfile
from pathlib import Path

import mujoco
import numpy as np

from rss6_pin import Design, home_pose
from rss6_pin.dynamics import mjcf
from rss6_pin.dynamics.exact import ExactModel

design = Design.paper()
exact = ExactModel(design)
with tempfile.TemporaryDirectory() as folder:
    path = mjcf.write_mjcf(design, Path(folder) / "rss6.xml", timestep_s=1e-3, integrator="implicitfast")
    model = mujoco.MjModel.from_xml_path(str(path))
data = mujoco.MjData(model)
start = exact.assemble(*home_pose(design))
for torques, label in ((exact.gravity_torque(np.zeros(6)), "held"), (np.zeros(6), "released")):
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = mjcf.mujoco_state(exact, start)
    data.ctrl[:] = torques
    for _ in range(500):
        mujoco.mj_step(model, data)
    print(f"{label}: the platform moved {np.abs(data.qpos[30:33] - start.position).max() * 1e3:.6f} mm in 0.5 s")
