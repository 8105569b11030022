"""Simulation at equal accuracy: the project's simulator against MuJoCo on the exported MJCF.

The paper's case I translation (x_d = y_d = 30 mm sin(πt/10)) is tracked for ``duration_s`` by the same joint PD
(:class:`rss6_pin.controllers.base.PD`, τ_ff = the exact holding torques at home) sampled every 1 ms with a
zero-order hold, in both engines:

- the project: :func:`rss6_pin.sim.simulation.simulate` with ``substeps`` plant steps per sample, per integrator
  (its second-order default ``"ab2"`` and semi-implicit Euler); the PD's law is static and linear, so with
  ``"ab2"`` the whole loop runs compiled (:mod:`rss6_pin.sim.loop_kernels`), and the winner is timed again with
  ``compiled_loop=False``, the PD called from Python in simulate's Python loop;
- MuJoCo: the MJCF of :mod:`rss6_pin.dynamics.mjcf` stepped ``substeps`` times per sample, per integrator.

Both loops see the same measurement: encoders fine enough (2⁴⁰ counts/rev) that quantisation is far below the
accuracy asked, rates by backward difference, and an ideal drive (current loop at 1 GHz, no torque limit), so
that the engines, not the drive or encoder models, are compared.  The reference is the project's own run at
``reference_substeps`` of the default integrator (its own error is estimated as its distance to the run at half
that many substeps divided by 3: the scheme is second order).  For each engine the largest step (fewest
substeps) whose platform stays within ``tolerance_m`` of the reference at every sample is kept, and its wall
time per simulated second (the least of :data:`RUNS_PER_CANDIDATE` runs) is reported; each engine's best
integrator is the one fastest at equal accuracy.  Each winner's engine is then timed alone, one 1 ms sample at
its step without the loop around it (:func:`engines_alone`), to tell the engines' share of the wall time from
the loops'.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

import rss6_pin
from rss6_pin.controllers.base import PD
from rss6_pin.dynamics import mjcf
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.sim.control import JointReference, Measurement, prechecked
from rss6_pin.sim.simulation import SimulationSettings, simulate

SAMPLE_TIME_S = 1e-3
COUNTS_PER_REV = 2**40
KP_NM_PER_RAD, KD_NMS_PER_RAD = 20.0, 0.5  # ω_n ≈ 90 rad/s on ~2.4e-3 kg·m², damping ratio ≈ 1.1
OURS_SUBSTEPS = (1, 2, 4, 8, 16, 32)
OURS_INTEGRATORS = ("ab2", "euler")
MUJOCO_SUBSTEPS = (1, 2, 4, 8, 16)
MUJOCO_INTEGRATORS = ("implicitfast", "RK4")
#: Each candidate's wall time is the least of this many runs (a single run catches the machine's hiccups).
RUNS_PER_CANDIDATE = 3


@dataclass(frozen=True)
class Candidate:
    engine: str
    substeps: int
    max_error_m: float
    wall_s_per_sim_s: float


@dataclass(frozen=True)
class Setup:
    design: rss6_pin.Design
    exact: ExactModel
    references: object
    controller: PD
    drive: Drive
    duration_s: float


def make_setup(duration_s: float) -> Setup:
    design = rss6_pin.Design.paper()
    exact = ExactModel(design)
    times = np.arange(round(duration_s / SAMPLE_TIME_S)) * SAMPLE_TIME_S
    references = joint_reference(design, paper_trajectory("I", "translation").sample(design, times))
    controller = PD(KP_NM_PER_RAD, KD_NMS_PER_RAD, exact.gravity_torque(np.zeros(6)), SAMPLE_TIME_S)
    drive = Drive.from_design(design, bandwidth_hz=1e9, torque_limit_nm=1e3)
    return Setup(design, exact, references, controller, drive, duration_s)


def run_ours(setup: Setup, substeps: int, integrator: str = "ab2", python_loop: bool = False
             ) -> tuple[np.ndarray, float]:
    """Platform positions (K, 3) at the samples and the wall time [s] of the project's simulator (its Python loop
    when ``python_loop``)."""
    settings = SimulationSettings(sample_time_s=SAMPLE_TIME_S, substeps=substeps, counts_per_rev=COUNTS_PER_REV,
                                  integrator=integrator, compiled_loop=not python_loop)
    start = time.perf_counter()
    result = simulate(setup.design, setup.controller, setup.references, settings, drive=setup.drive)
    return result.position, time.perf_counter() - start


def run_mujoco(setup: Setup, substeps: int, integrator: str) -> tuple[np.ndarray, float]:
    """The same closed loop in MuJoCo: positions (K, 3) at the samples and the wall time [s]."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf.mjcf_string(setup.design, SAMPLE_TIME_S / substeps, integrator))
    data = mujoco.MjData(model)
    poses, refs = setup.references.poses, setup.references
    data.qpos[:], data.qvel[:] = mjcf.mujoco_state(setup.exact, setup.exact.assemble(poses.position[0],
                                                                                       poses.rotation[0]))
    motor = np.array([model.jnt_qposadr[model.joint(f"motor_{n}").id] for n in mjcf.LEGS])
    resolution = 2 * np.pi / COUNTS_PER_REV
    positions = np.zeros((len(poses.time_s), 3))
    previous = None
    samples = {name: np.array(value) for name, value in (
        ("theta_rad", refs.theta_rad), ("theta_dot", refs.theta_dot), ("theta_ddot", refs.theta_ddot),
        ("position", poses.position), ("rotation", poses.rotation))}
    for value in samples.values():
        value.setflags(write=False)
    setup.controller.reset()
    start = time.perf_counter()
    for k, t in enumerate(poses.time_s):
        measured = np.round(data.qpos[motor] / resolution) * resolution
        rate = np.zeros(6) if previous is None else (measured - previous) / SAMPLE_TIME_S
        previous = measured
        measured.setflags(write=False)
        rate.setflags(write=False)
        # the records built as simulate() builds them (its references checked once per run), so that the two
        # loops around the engines cost the same
        reference = prechecked(JointReference, theta_rad=samples["theta_rad"][k], theta_dot=samples["theta_dot"][k],
                               theta_ddot=samples["theta_ddot"][k], position=samples["position"][k],
                               rotation=samples["rotation"][k])
        data.ctrl[:] = setup.controller(prechecked(Measurement, time_s=float(t), theta_rad=measured, theta_dot=rate),
                                        reference)
        positions[k] = data.qpos[30:33]
        mujoco.mj_step(model, data, nstep=substeps)
    return positions, time.perf_counter() - start


def engines_alone(setup: Setup, ours: Candidate, mujoco_best: Candidate, repeats: int = 7) -> dict:
    """Seconds of one 1 ms sample of each engine alone, at its winning step and integrator, without the loop around
    it: the project's ``Plant.run`` (drive, solve, update) and MuJoCo's ``mj_step`` (the controls held at the
    exact holding torques, from the same assembled start)."""
    import timeit

    import mujoco

    from rss6_pin.sim.simulation import Plant

    hold = setup.exact.gravity_torque(np.zeros(6))
    poses = setup.references.poses
    start = setup.exact.assemble(poses.position[0], poses.rotation[0])
    settings = SimulationSettings(sample_time_s=SAMPLE_TIME_S, substeps=ours.substeps, counts_per_rev=COUNTS_PER_REV,
                                  integrator=ours.engine.split()[-1])
    plant = Plant(setup.design, setup.drive, settings)
    current = setup.drive.current_reference(hold)
    plant.run(start.q, start.v, hold, current)  # the second-order step's history
    integrator = mujoco_best.engine.split()[-1]
    model = mujoco.MjModel.from_xml_string(mjcf.mjcf_string(setup.design, SAMPLE_TIME_S / mujoco_best.substeps,
                                                            integrator))
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = mjcf.mujoco_state(setup.exact, start)
    data.ctrl[:] = hold
    calls = {"ours": lambda: plant.run(start.q, start.v, hold, current),
             "mujoco": lambda: mujoco.mj_step(model, data, nstep=mujoco_best.substeps)}
    return {name: min(timeit.repeat(call, number=2000, repeat=repeats)) / 2000 for name, call in calls.items()}


def _largest_step(label, run, substeps_list, reference, tolerance_m, duration_s, bar) -> list[Candidate]:
    """Candidates from the coarsest step down, until one holds the tolerance (that one is last)."""
    found = []
    for substeps in substeps_list:
        positions, wall = run(substeps)
        wall = min([wall] + [run(substeps)[1] for _ in range(RUNS_PER_CANDIDATE - 1)])  # the same positions each run
        bar.update()
        found.append(Candidate(label, substeps, float(np.abs(positions - reference).max()), wall / duration_s))
        if found[-1].max_error_m <= tolerance_m:
            break
    return found


def compare(duration_s: float, reference_substeps: int, tolerance_m: float = 1e-6) -> dict:
    """Run the comparison; returns the candidates tried, the winners and the ratio (see module docstring)."""
    setup = make_setup(duration_s)
    total = 2 + len(OURS_SUBSTEPS) * len(OURS_INTEGRATORS) + len(MUJOCO_SUBSTEPS) * len(MUJOCO_INTEGRATORS)
    with tqdm(total=total, desc="simulation at equal accuracy", unit="run", leave=False) as bar:
        reference, reference_wall = run_ours(setup, reference_substeps)
        bar.update()
        half, _ = run_ours(setup, reference_substeps // 2)
        bar.update()
        ours = []
        for integrator in OURS_INTEGRATORS:
            ours += _largest_step(f"rss6_pin.simulate {integrator}", lambda n, i=integrator: run_ours(setup, n, i),
                                  OURS_SUBSTEPS, reference, tolerance_m, duration_s, bar)
        theirs = []
        for integrator in MUJOCO_INTEGRATORS:
            theirs += _largest_step(f"MuJoCo {integrator}", lambda n, i=integrator: run_mujoco(setup, n, i),
                                    MUJOCO_SUBSTEPS, reference, tolerance_m, duration_s, bar)
    holding = [c for c in ours + theirs if c.max_error_m <= tolerance_m]
    best_ours = min((c for c in holding if c in ours), key=lambda c: c.wall_s_per_sim_s, default=None)
    best_mujoco = min((c for c in holding if c in theirs), key=lambda c: c.wall_s_per_sim_s, default=None)
    ratio = (best_ours.wall_s_per_sim_s / best_mujoco.wall_s_per_sim_s
             if best_ours is not None and best_mujoco is not None else None)
    alone = engines_alone(setup, best_ours, best_mujoco) if ratio is not None else None
    python_loop = None if best_ours is None else min(
        run_ours(setup, best_ours.substeps, best_ours.engine.split()[-1], python_loop=True)[1]
        for _ in range(RUNS_PER_CANDIDATE)) / duration_s
    return {
        "duration_s": duration_s, "sample_time_s": SAMPLE_TIME_S, "tolerance_m": tolerance_m,
        "reference_substeps": reference_substeps, "reference_wall_s": reference_wall,
        "reference_error_estimate_m": float(np.abs(half - reference).max()) / 3,
        "candidates": [c.__dict__ for c in ours + theirs],
        "best_ours": None if best_ours is None else best_ours.__dict__,
        "best_mujoco": None if best_mujoco is None else best_mujoco.__dict__,
        "ratio_ours_to_mujoco": ratio, "target_ratio": 0.33,
        "python_loop_wall_s_per_sim_s": python_loop,
        "python_loop_ratio_ours_to_mujoco": (None if ratio is None
                                             else python_loop / best_mujoco.wall_s_per_sim_s),
        "engine_s_per_sample": alone,
        "engine_ratio_ours_to_mujoco": None if alone is None else alone["ours"] / alone["mujoco"],
    }
