"""Cost of the closed-loop simulator, against peers timed in the same run.

    python benchmarks/bench_simulator.py [--repeats 15] [--duration 1.0]

Rows (subject / peer, both per unit of work):

1. One plant step of :class:`rss6_pin.sim.simulation.Plant` (``Plant.run`` advances ``substeps`` steps; its time is
   divided by them) against one bare ``pinocchio.constraintDynamics`` call on the same model and state.  The
   step adds the drive and the forces (one compiled call), the back-substitution that splits off the torque's
   jump, the second-order update and ``pinocchio.integrate``; the issue's target is a ratio of at most ~1.2.
2. One control period of :func:`rss6_pin.sim.simulation.simulate` (encoders, rates, reference, a constant-torque
   controller, the checks, ``Plant.run``; Plant construction amortised over the run) against one bare
   ``Plant.run``: the ratio is the loop's bookkeeping on top of the plant.
3. The setup that ``simulate`` pays once (Plant construction and assembly at the first pose), against one
   bare ``Plant.run``: how many control periods of plant it is worth (it is amortised in row 2).

Times are medians over interleaved repeats; the ratio is the median of the per-repeat ratios, so the machine's
speed (and most of a background load) cancels.  Nothing here is asserted: see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from timing import Row, Subject, measure, report

import rss6_pin
from rss6_pin.dynamics.motor import Drive
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.sim.simulation import Plant, SimulationSettings, UnmodelledEffects, simulate

PLANT_STEP_TARGET = 1.2




# ============================================================================= the subjects
class ConstantTorque:
    """A trivial controller: the same torque every sample (the gravity hold at home)."""

    name = "constant torque"

    def __init__(self, torque_nm: np.ndarray, sample_time_s: float) -> None:
        self.torque_nm = np.asarray(torque_nm, dtype=float)
        self.sample_time_s = sample_time_s

    def reset(self) -> None:
        """Nothing to forget."""

    def __call__(self, measurement, reference) -> np.ndarray:
        return self.torque_nm


def run(repeats: int, duration_s: float, min_repeat_s: float) -> list[Row]:
    design = rss6_pin.Design.paper()
    settings, effects = SimulationSettings(), UnmodelledEffects()
    drive = Drive.from_design(design)
    plant = Plant(design, drive, settings, effects)
    ex = plant.exact
    state = ex.assemble(*rss6_pin.home_pose(design))
    command = ex.gravity_torque(np.zeros(6))  # hold at home: the state stays put, every repeat does the same work
    current = drive.current_reference(command)
    tau_tree = ex.tree_torque(state, command)

    def plant_run():
        return plant.run(state.q, state.v, command, current)

    def bare_call():
        return pin.constraintDynamics(ex.model, ex.data, state.q, state.v, tau_tree, ex.chain.constraints,
                                      ex.constraint_data, ex.prox_settings)

    poses = paper_trajectory("I", "translation").sample(design, np.arange(0.0, duration_s, settings.sample_time_s))
    references = joint_reference(design, poses)
    periods = len(poses.time_s)
    controller = ConstantTorque(command, settings.sample_time_s)

    def closed_loop():
        return simulate(design, controller, references, settings, effects, drive)

    def setup():
        Plant(design, drive, settings, effects).exact.assemble(poses.position[0], poses.rotation[0])

    step = Subject("plant step (Plant.run / substeps)", plant_run, settings.substeps)
    bare = Subject("bare constraintDynamics", bare_call)
    period = Subject(f"simulate() per control period ({periods} periods)", closed_loop, periods)
    return [
        measure(step, bare, repeats, min_repeat_s, f"≤ ~{PLANT_STEP_TARGET}× (issue)"),
        measure(period, Subject(f"Plant.run ({settings.substeps} plant steps)", plant_run), max(3, repeats // 3),
                min_repeat_s, "loop bookkeeping"),
        measure(Subject("simulate() setup (Plant + assemble)", setup), Subject("Plant.run", plant_run), repeats,
                min_repeat_s, "ratio = control periods of plant"),
    ]


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="interleaved repeats per row (default 15)")
    parser.add_argument("--duration", type=float, default=1.0, help="closed-loop run length [s] (default 1)")
    parser.add_argument("--min-repeat", type=float, default=0.05, help="least duration of one repeat [s]")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    if args.repeats < 1 or not args.duration > 0 or not args.min_repeat > 0:
        raise SystemExit("--repeats must be >= 1, --duration and --min-repeat > 0")
    return report("Simulator: time per unit and ratio to a peer timed in the same run",
                  lambda: run(args.repeats, args.duration, args.min_repeat))


if __name__ == "__main__":
    raise SystemExit(main())
