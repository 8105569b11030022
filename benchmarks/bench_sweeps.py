"""Cost of the workspace-sweep kernels per grid pose, against peers timed in the same run.

    python benchmarks/bench_sweeps.py [--repeats 9]

Rows (subject / peer, both per pose):

1. ``analysis.sweeps.workspace.position_chunk`` on one 1e5-pose chunk of the 1 mm position grid at R = I (the batched
   IK that never raises, Γ of Eq. 4, and κ of J_h for the reachable poses), against the core's ``gamma`` on
   the same poses (Eq. 4 alone): the ratio is the price of θ and the condition number on top of reachability.
2. The same chunk without κ, against ``gamma``: the batched masked IK alone.
3. ``condition_numbers`` of J_h (the SVD ratio of :mod:`rss6_pin.kinematics.jacobian`, batched) per reachable
   pose, against the core's ``singularity_measures`` (det J_q, det J_x and the same condition number) per pose.
4. The joint limits' margins (:func:`rss6_pin.kinematics.limits.limit_margins`, compiled) per reachable pose,
   against their NumPy reference on the same poses.

Issue 9's target, a full position workspace at 1 mm (about 2e7 grid poses, 4.7e6 of them reachable, for the
paper's design) in under a minute on 2 cores, needs row 1 at ≲ 6 µs per pose on one core.

With ``--job`` it also runs the whole job, ``rss6 workspace`` at 1 mm on 2 workers (about a minute), and prints its
wall time per grid pose beside row 1's kernel time per pose over the 2 cores (the job's cost beyond the chunks:
the exact boundary, the torque and capability sub-grids, the files), its peak memory (``bench_memory.py``), and
issue 21's targets: ≤ 20 s and ≤ 1.5 GB.  Nothing here is asserted: see benchmarks/README.md.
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
from rss6_pin.kinematics.limits import JointLimits, limit_margins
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
    limits, rotation = JointLimits(), np.broadcast_to(np.eye(3), (m, 3, 3))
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
        measure(Subject(f"limit_margins, compiled ({m} reachable poses)",
                        lambda: limit_margins(design, limits, position[good], rotation, theta[good]), m),
                Subject("limit_margins, NumPy reference",
                        lambda: limit_margins(design, limits, position[good], rotation, theta[good], "numpy"), m),
                repeats, min_repeat_s),
    ]


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=9, help="interleaved repeats per row (default 9)")
    parser.add_argument("--min-repeat", type=float, default=0.05, help="least duration of one repeat [s]")
    parser.add_argument("--job", action="store_true",
                        help="also time the whole rss6 workspace job at 1 mm on 2 workers (about a minute)")
    return parser


#: Issue 21's targets for the whole 1 mm job on 2 cores.
JOB_TARGET_S, JOB_TARGET_GB = 20.0, 1.5


def print_job(chunk: Row) -> None:
    """Time the whole 1 mm job and print it against row 1's kernel time (``chunk``) spread over 2 cores."""
    from bench_memory import run_workspace_job

    job = run_workspace_job(1.0, 2)
    per_pose = job.wall_s / job.points
    print(f"\nrss6 workspace --resolution 1 --workers 2: {job.points:.3g} grid poses in {job.wall_s:.1f} s "
          f"(target ≤ {JOB_TARGET_S:g} s), peak PSS {job.peak_pss_bytes / 1e9:.2f} GB (target ≤ {JOB_TARGET_GB:g} GB)")
    print(f"per grid pose: {per_pose * 1e9:.0f} ns of wall time, against position_chunk's "
          f"{chunk.subject_s / 2 * 1e9:.0f} ns on each of 2 cores: {per_pose / (chunk.subject_s / 2):.2f}×")


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    if args.repeats < 1 or not args.min_repeat > 0:
        raise SystemExit("--repeats must be >= 1 and --min-repeat > 0")
    rows = []

    def kernels() -> list[Row]:
        rows.extend(run(args.repeats, args.min_repeat))
        return rows

    code = report("Workspace-sweep kernels: time per pose and ratio to a peer timed in the same run", kernels)
    if args.job:
        print_job(rows[0])
    return code


if __name__ == "__main__":
    raise SystemExit(main())
