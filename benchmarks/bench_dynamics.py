"""Cost of the dynamic models and of inverse kinematics, against peers timed in the same run.

    python benchmarks/bench_dynamics.py [--repeats 15]

Rows (subject / peer, both per state or per pose):

1. ``ExactModel.motor_terms(state)``, the exact (M, h) in motor coordinates of an assembled state, against
   ``pinocchio.crba`` + ``pinocchio.rnea`` on the same open tree: the ratio is the price of the closed chain
   (closure Jacobians, the null-space projection, the 18×18 solve) on top of the tree algorithms.
2. ``DecoupledModel(design).evaluate(θ, θ̇, pose=(p, R))`` for one state, against the exact ``motor_terms``:
   what the paper's model saves (or not) at one state per control period.
3. The same ``evaluate`` on a batch of 1000 states, per state, against the exact ``motor_terms``.
4. ``rss6_pin.inverse_kinematics`` on 10000 poses in one batched call, per pose, against a Python loop of
   single-pose calls over the same poses.

States are drawn with a seeded ``np.random.default_rng`` in a box around home (|v| ≲ 0.1 m/s, |ω| ≲ 0.5 rad/s)
and cycled through.  Times are medians over interleaved repeats; the ratio is the median of the per-repeat
ratios, so the machine's speed cancels.  Nothing here is asserted: see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import itertools
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from timing import Row, Subject, measure, report

import rss6_pin
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses

N_STATES = 32  # distinct single states cycled through
BATCH = 1000
IK_POSES = 10_000
#: Well inside the reachable workspace (as tests/test_exact.py).
BOX = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (-0.01, 0.015)), ((-0.08, 0.08), (-0.08, 0.08), (-0.05, 0.05)))
TWIST_SCALE = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])  # [m/s, rad/s]




# ============================================================================= the subjects
def random_states(design: rss6_pin.Design, n: int, rng: np.random.Generator):
    """Poses (n, 3), (n, 3, 3) in BOX and world twists (n, 6) uniform in ±TWIST_SCALE."""
    position, rotation = poses_from_coordinates(design, sample_poses(design, BOX, n, rng))
    return position, rotation, rng.uniform(-1.0, 1.0, (n, 6)) * TWIST_SCALE


def run(repeats: int, min_repeat_s: float, seed: int = 0) -> list[Row]:
    rng = np.random.default_rng(seed)
    design = rss6_pin.Design.paper()
    exact = ExactModel(design)
    model, data = exact.model, exact.data
    states = [exact.assemble(p, r, xi) for p, r, xi in zip(*random_states(design, N_STATES, rng), strict=True)]
    zero = np.zeros(model.nv)
    next_state = itertools.cycle(states).__next__

    def exact_terms():
        return exact.motor_terms(next_state())

    def tree_terms():
        state = next_state()
        return pin.crba(model, data, state.q), pin.rnea(model, data, state.q, state.v, zero)

    decoupled = DecoupledModel(design)

    def decoupled_one():
        state = next_state()
        return decoupled.evaluate(state.theta, state.theta_dot, pose=(state.position, state.rotation))

    position, rotation, twist = random_states(design, BATCH, rng)
    theta = rss6_pin.inverse_kinematics(design, position, rotation)
    theta_dot = np.einsum("nij,nj->ni", rss6_pin.kinematics.jacobian.jacobian(design, position, rotation), twist)

    def decoupled_batch():
        return decoupled.evaluate(theta, theta_dot, pose=(position, rotation))

    ik_position, ik_rotation, _ = random_states(design, IK_POSES, rng)

    def ik_batched():
        return rss6_pin.inverse_kinematics(design, ik_position, ik_rotation)

    def ik_loop():
        return [rss6_pin.inverse_kinematics(design, p, r) for p, r in zip(ik_position, ik_rotation, strict=True)]

    exact_subject = Subject("ExactModel.motor_terms", exact_terms)
    return [
        measure(exact_subject, Subject("pin.crba + pin.rnea (same tree)", tree_terms), repeats, min_repeat_s),
        measure(Subject("DecoupledModel.evaluate, 1 state", decoupled_one), exact_subject, repeats, min_repeat_s),
        measure(Subject(f"DecoupledModel.evaluate, per state of {BATCH}", decoupled_batch, BATCH), exact_subject,
                repeats, min_repeat_s),
        measure(Subject(f"inverse_kinematics, per pose of {IK_POSES} batched", ik_batched, IK_POSES),
                Subject("inverse_kinematics, Python loop of 1-pose calls", ik_loop, IK_POSES),
                max(3, repeats // 3), min_repeat_s),
    ]


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="interleaved repeats per row (default 15)")
    parser.add_argument("--min-repeat", type=float, default=0.05, help="least duration of one repeat [s]")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random states")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    if args.repeats < 1 or not args.min_repeat > 0:
        raise SystemExit("--repeats must be >= 1 and --min-repeat > 0")
    return report("Dynamics and kinematics: time per state (pose) and ratio to a peer timed in the same run",
                  lambda: run(args.repeats, args.min_repeat, args.seed))


if __name__ == "__main__":
    raise SystemExit(main())
