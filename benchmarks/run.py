"""Issue 8's benchmark: every row of its table as a ratio to a bare ``constraintDynamics`` timed in the same run,
the compiled kernels beside today's API, simulation at equal accuracy against MuJoCo, and the kernels' cold-start
compile time.

    python benchmarks/run.py [--json FILE] [--repeats 5] [--duration 5] [--jobs]

Needs ``pip install -e '.[bench]'`` (MuJoCo).  Finishes in under 3 minutes on the 2-core machine (without
``--jobs``, which also times the full ``rss6 reproduce`` and ``rss6 model-error`` runs: minutes each).
Nothing here is asserted: see benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import compile_time
from timing import format_time, machine_line
from tqdm import tqdm

JOB_TARGETS_S = {"reproduce": 60.0, "model-error": 30.0}


def _ratio(row) -> str:
    return "—" if row is None else f"{row.ratio:.3g}×"


def print_table(table: list) -> None:
    width = max(len(r.call) for r in table)
    peer = table[0].now.peer_s
    print(f"\nPer call, as a multiple of one bare constraintDynamics ({format_time(peer).strip()} in this run)")
    print(f"{'call':<{width}}  {'now':>8}  {'kernel + checks':>15}  {'+ compiled checks':>17}  {'kernel':>8}  "
          "target   now per call")
    for r in table:
        print(f"{r.call:<{width}}  {_ratio(r.now):>8}  {_ratio(r.kernel_checked):>15}  "
              f"{_ratio(r.kernel_compiled_checks):>17}  {_ratio(r.kernel_alone):>8}  ≤ {r.target:<5g}  "
              f"{format_time(r.now.subject_s)}")


def print_simulation(result: dict) -> None:
    print(f"\nSimulation at equal accuracy: case I translation, PD, {result['duration_s']:g} s, "
          f"platform within {result['tolerance_m'] * 1e6:g} µm of the project's run at "
          f"{result['reference_substeps']} substeps (its own error ≈ {result['reference_error_estimate_m']:.2g} m)")
    print(f"{'engine':<42} {'steps/sample':>12} {'max error':>11} {'wall / sim s':>13}")
    for c in result["candidates"]:
        mark = "" if c["max_error_m"] <= result["tolerance_m"] else "  (misses)"
        print(f"{c['engine']:<42} {c['substeps']:>12} {c['max_error_m']:>9.3g} m {c['wall_s_per_sim_s']:>11.3g} s"
              f"{mark}")
    ratio = result["ratio_ours_to_mujoco"]
    shown = "n/a (an engine held the tolerance at no step tried)" if ratio is None else f"{ratio:.3g}×"
    print(f"project / MuJoCo, wall time per simulated second at equal accuracy: {shown} (target ≤ "
          f"{result['target_ratio']}×)")
    alone = result.get("engine_s_per_sample")
    if alone is not None:
        print(f"the project with the same PD called from Python (its Python loop): "
              f"{result['python_loop_wall_s_per_sim_s']:.3g} s per simulated second, "
              f"{result['python_loop_ratio_ours_to_mujoco']:.3g}× MuJoCo")
        print(f"the engines alone, one 1 ms sample at those steps: project {alone['ours'] * 1e6:.1f} µs (Plant.run), "
              f"MuJoCo {alone['mujoco'] * 1e6:.1f} µs (mj_step): {result['engine_ratio_ours_to_mujoco']:.3g}×")


def time_jobs() -> dict:
    """Wall time of the full `rss6 reproduce` and `rss6 model-error` (subprocesses, fresh output folders)."""
    out = {}
    for job, target in JOB_TARGETS_S.items():
        with tempfile.TemporaryDirectory(prefix=f"rss6-{job}-") as folder:
            start = time.perf_counter()
            subprocess.run([str(Path(sys.executable).with_name("rss6")), job, "--out", folder], check=True,
                           capture_output=True)
            out[job] = {"wall_s": time.perf_counter() - start, "target_s": target}
    return out


def run(args: argparse.Namespace) -> dict:
    """Every part of the benchmark; the kernels compile once (measured) into a temporary cache, then load."""
    started = time.perf_counter()
    print(machine_line())
    report = {"machine": machine_line()}
    with tempfile.TemporaryDirectory(prefix="rss6-numba-") as cache:
        os.environ["NUMBA_CACHE_DIR"] = cache  # before numba is imported (by rss6_pin.kinematics.kernels, in rows)
        if not args.skip_compile:
            report["compile_s"] = compile_time.measure(cache)
            print_compile(report["compile_s"])
        report.update(_measure(args))
    report["wall_s"] = time.perf_counter() - started
    print(f"({report['wall_s']:.0f} s)")
    return report


def print_compile(seconds: dict) -> None:
    cold, cached = seconds["cold"]["wall"], seconds["cached"]["wall"]
    names = [k for k in cold if k not in ("import", "reproduce")]
    print(f"Numba kernels, first call in a fresh process: {cold['reproduce']:.1f} s to compile what rss6 reproduce "
          f"needs ({', '.join(f'{k} {cold[k]:.1f} s' for k in names)}); {cached['reproduce']:.2f} s from the disk "
          "cache")


def _measure(args: argparse.Namespace) -> dict:
    import equal_accuracy
    import rows

    ctx = rows.make_context()
    groups = (rows.dynamics_rows, rows.geometry_rows, rows.controller_rows, rows.batch_rows)
    table = []
    for group in tqdm(groups, desc="per-call rows", unit="group", leave=False):
        table += group(ctx, args.repeats, args.min_repeat)
    print_table(table)
    report = {"rows": [dataclasses.asdict(r) for r in table]}
    if args.duration > 0:
        report["simulation"] = equal_accuracy.compare(args.duration, args.reference_substeps)
        print_simulation(report["simulation"])
    if args.jobs:
        report["jobs"] = time_jobs()
        for job, figures in report["jobs"].items():
            print(f"rss6 {job} (full), wall: {figures['wall_s']:.0f} s (target ≤ {figures['target_s']:g} s)")
    else:
        print("\nrss6 reproduce / model-error (full): not timed in this run (--jobs; minutes each)")
    return report


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats per figure (default 5)")
    parser.add_argument("--min-repeat", type=float, default=0.05, help="least duration of one repeat [s]")
    parser.add_argument("--duration", type=float, default=5.0,
                        help="simulated time of the equal-accuracy comparison [s] (default 5; 0 skips it)")
    parser.add_argument("--reference-substeps", type=int, default=16,
                        help="plant steps per 1 ms sample of the reference run (default 16)")
    parser.add_argument("--skip-compile", action="store_true", help="do not measure the cold-start compile time")
    parser.add_argument("--jobs", action="store_true", help="also time the full reproduce and model-error runs")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = get_argument_parser().parse_args(argv)
    if args.repeats < 1 or not args.min_repeat > 0 or args.duration < 0 or args.reference_substeps < 2:
        raise SystemExit("--repeats >= 1, --min-repeat > 0, --duration >= 0 and --reference-substeps >= 2")
    report = run(args)
    if args.json is not None:
        from rss6_pin.files import write_json_atomic

        print(f"wrote {write_json_atomic(args.json, report)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
