"""Peak memory of a full ``rss6 workspace`` run, its whole process tree, against the memory its grid would take whole.

    python benchmarks/bench_memory.py [--resolution 0.8] [--workers 2]

Runs ``rss6 workspace --resolution R --out TMP`` (the paper's design, the embedded defaults otherwise) in a
subprocess and samples every 0.2 s the resident (RSS) and proportional (PSS: a page shared by n processes counts
1/n, so that forked workers are not counted twice) memory of the parent and all its workers.  The peer, computed in
the same run, is what the parent would hold if it kept every per-pose array of the position grid whole (the bytes
of one row of a position chunk, limits' margins included, plus the workspace flag, times the grid's points).

Issue 25's target: peak PSS of the process tree ≤ 1.5 GB at 0.8 mm (about 3.8e7 grid poses) on 2 workers.
Nothing here is asserted: see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
import psutil

from rss6_pin import Design
from rss6_pin.analysis.sweeps import workspace as ws
from rss6_pin.analysis.sweeps.grid import Grid

TARGET_GB = 1.5
SAMPLE_S = 0.2


def tree_memory(process: psutil.Process) -> tuple[int, int]:
    """(RSS, PSS) summed over ``process`` and its descendants [bytes]; processes that end meanwhile are skipped."""
    rss = pss = 0
    for member in (process, *process.children(recursive=True)):
        try:
            info = member.memory_full_info()
        except psutil.Error:
            continue
        rss, pss = rss + info.rss, pss + info.pss
    return rss, pss


def peak_memory(command: Sequence[str]) -> tuple[int, int, int, float]:
    """Run ``command``; (exit code, peak tree RSS, peak tree PSS [bytes], wall time [s])."""
    started = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    process = psutil.Process(child.pid)
    peak_rss = peak_pss = 0
    while child.poll() is None:
        try:
            rss, pss = tree_memory(process)
        except psutil.Error:  # the parent ended between poll and sample
            break
        peak_rss, peak_pss = max(peak_rss, rss), max(peak_pss, pss)
        time.sleep(SAMPLE_S)
    return child.wait(), peak_rss, peak_pss, time.perf_counter() - started


def row_bytes() -> int:
    """Bytes of one pose's arrays in a position chunk with the default limits, plus the workspace flag."""
    grid = Grid.over("two poses", [[0.0, 0.001], [0.0, 0.0005], [0.0, 0.0005]], 0.001)
    arrays = ws.position_chunk(Design.paper(), np.eye(3)[None], grid, (0, 1), limits=ws.DEFAULT_LIMITS)
    return sum(value.itemsize for value in arrays.values()) + 1


class JobRun(NamedTuple):
    """One timed ``rss6 workspace`` run: its position grid's poses, wall time and peak tree memory."""

    points: int
    wall_s: float
    peak_rss_bytes: int
    peak_pss_bytes: int


def run_workspace_job(resolution_mm: float, workers: int) -> JobRun:
    """Run ``rss6 workspace --resolution R --workers N`` into a temporary folder and measure it.

    Raises
    ------
    SystemExit
        If the job fails.
    """
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "workspace"
        command = [sys.executable, "-c", "from rss6_pin.cli import main; raise SystemExit(main())", "workspace",
                   "--resolution", str(resolution_mm), "--workers", str(workers), "--out", str(out)]
        code, rss, pss, wall = peak_memory(command)
        if code != 0:
            raise SystemExit(f"{' '.join(command)} exited with {code}")
        points = json.loads((out / "summary.json").read_text())["position_workspace"]["points"]
    return JobRun(points, wall, rss, pss)


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=float, default=0.8, help="position grid step [mm] (default 0.8)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    job = run_workspace_job(args.resolution, args.workers)
    whole = job.points * row_bytes()
    print(f"rss6 workspace --resolution {args.resolution:g} --workers {args.workers}: {job.points:.3g} grid poses, "
          f"{job.wall_s:.0f} s")
    print(f"{'':34s}{'peak PSS':>10s}{'peak RSS':>10s}{'grid whole':>12s}{'PSS / whole':>13s}  target")
    print(f"{'process tree [GB]':34s}{job.peak_pss_bytes / 1e9:10.2f}{job.peak_rss_bytes / 1e9:10.2f}"
          f"{whole / 1e9:12.2f}{job.peak_pss_bytes / whole:13.2f}  PSS ≤ {TARGET_GB} GB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
