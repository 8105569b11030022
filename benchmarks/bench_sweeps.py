"""Cost of the workspace-sweep kernels per grid pose, against peers timed in the same run.

    python benchmarks/bench_sweeps.py [--repeats 9]

Rows (subject / peer, both per pose):

1. ``analysis.sweeps.workspace.position_chunk`` on one 1e5-pose chunk of the 1 mm position grid at R = I (the batched
   IK that never raises, Γ of Eq. 4, and κ of J_h for the reachable poses), against the core's ``gamma`` on
   the same poses (Eq. 4 alone): the ratio is the price of θ and the condition number on top of reachability.
2. The same chunk without κ, against ``gamma``: the batched masked IK alone.
3. ``condition_numbers`` of J_h (the SVD ratio of :mod:`rss6_pin.kinematics.jacobian`, batched) per reachable
   pose, against the core's ``singularity_measures`` (det J_q, det J_x and the same condition number) per pose.

Issue 9's target, a full position workspace at 1 mm (about 2e7 grid poses, 4.7e6 of them reachable, for the
paper's design) in under a minute on 2 cores, needs row 1 at ≲ 6 µs per pose on one core.  Nothing here is
asserted: see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
from timing import Row, Subject, measure, report

from rss6_pin import Design
from rss6_pin.analysis.sweeps import workspace as ws
from rss6_pin.analysis.sweeps.chunks import POSES_PER_CHUNK
from rss6_pin.kinematics.jacobian import singularity_measures
from rss6_pin.kinematics.position import gamma, home_pose, inverse_kinematics_masked


def run(repeats: int, min_repeat_s: float) -> list[Row]:
    design = Design.paper()
    grid = ws.position_grid(design, np.eye(3), ws.WorkspaceSettings(resolution_m=0.001))
    middle = grid.size // 2 - POSES_PER_CHUNK // 2  # a chunk through the middle of the workspace
    bounds = (middle, middle + POSES_PER_CHUNK)
    position = home_pose(design)[0] + grid.points(*bounds)
    rotations = np.eye(3)[None]
    theta, ok, _ = inverse_kinematics_masked(design, position, np.eye(3))
    good = np.all(ok, axis=1)
    jac = ws.homogeneous_jacobian(design, position[good], np.eye(3), theta[good])
    n, m = len(position), int(good.sum())
    target = "≤ ~6 µs (a 1 mm workspace in < 1 min on 2 cores)"
    return [
        measure(Subject(f"position_chunk with κ ({n} poses, {m} reachable)",
                        lambda: ws.position_chunk(design, rotations, grid, bounds), n),
                Subject("gamma (Eq. 4) of the same poses", lambda: gamma(design, position, np.eye(3)), n),
                repeats, min_repeat_s, target),
        measure(Subject("position_chunk without κ", lambda: ws.position_chunk(design, rotations, grid, bounds,
                                                                            with_condition=False), n),
                Subject("gamma (Eq. 4) of the same poses", lambda: gamma(design, position, np.eye(3)), n),
                repeats, min_repeat_s),
        measure(Subject(f"condition_numbers of J_h ({m} reachable poses)", lambda: ws.condition_numbers(jac), m),
                Subject("singularity_measures of the same poses",
                        lambda: singularity_measures(design, position[good], np.eye(3)), m),
                repeats, min_repeat_s),
    ]


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="interleaved repeats per row (default 9)")
    parser.add_argument("--min-repeat", type=float, default=0.05, help="least duration of one repeat [s]")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    if args.repeats < 1 or not args.min_repeat > 0:
        raise SystemExit("--repeats must be >= 1 and --min-repeat > 0")
    return report("Workspace-sweep kernels: time per pose and ratio to a peer timed in the same run",
                  lambda: run(args.repeats, args.min_repeat))


if __name__ == "__main__":
    raise SystemExit(main())
