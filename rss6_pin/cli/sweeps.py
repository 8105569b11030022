"""The sweeps: ``rss6 workspace``, ``rss6 singularity`` and ``rss6 design-sweep``, resumable from their chunks."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

from rss6_pin.analysis.sweeps.grid import RESOLUTION_RANGE_M, RESOLUTION_REASON
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.tables import console_table

from .arguments import (
    EXIT_OK,
    MM,
    add_executor_arguments,
    add_output_folder,
    executor_from_args,
    existing_file,
    finite_float,
    float_in,
    new_command,
    nonnegative_float,
    nonnegative_int,
    positive_float,
    positive_int,
    print_json,
)


def add_workspace_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "workspace", "position, orientation and dexterous workspaces, GCI, holding torque",
        "Sweep the constant-orientation position workspace (a 3-D grid at --rpy), the orientation\n"
        "workspace at the home position (a roll-pitch-yaw grid) and the dexterous workspace (positions\n"
        "reachable at every orientation of a tilt cone of half-angle --tilt), with the condition number\n"
        "of J, Gosselin's global conditioning index and the static holding torque (exact model, on a\n"
        "coarser sub-grid).  Writes DIR/summary.json, DIR/points.parquet and PNG slices; finished chunks\n"
        "are kept in DIR/chunks, so rerunning the same command resumes.",
        compiles=True,
    )
    add_output_folder(parser)
    parser.add_argument("--quick", action="store_true", help="coarse grids (5 mm, 3°): a smoke run under 30 s")
    parser.add_argument("--rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"), default=None,
                        help="orientation of the position workspace [deg] (default 0 0 0)")
    parser.add_argument("--tilt", type=nonnegative_float, metavar="DEG", default=None,
                        help="half-angle of the dexterous workspace's tilt cone [deg] (default 10)")
    low, high = (1e3 * v for v in RESOLUTION_RANGE_M)
    parser.add_argument("--resolution", type=float_in(low, high, "mm", RESOLUTION_REASON), metavar="MM", default=None,
                        help="step of the position grid [mm] (default 1, --quick 5)")
    parser.add_argument("--condition-limit", type=positive_float, metavar="K", default=None,
                        help="filter: usable only where the condition number of J is <= K")
    parser.add_argument("--torque-limit", type=positive_float, metavar="NM", default=None,
                        help="filter: usable only where the peak holding torque is <= NM [N·m]")
    parser.add_argument("--no-limits", action="store_true",
                        help="leave out the joint cones, the input links' travel and interference (Γ_i >= 0 only)")
    parser.add_argument("--keep-chunks", action="store_true",
                        help="keep DIR/chunks after a finished run (they serve to resume an interrupted one)")
    parser.add_argument("--all-points", action="store_true",
                        help="write every grid pose to points.parquet (default: the admissible poses and the shell "
                             "of poses next to them)")
    add_executor_arguments(parser)
    parser.set_defaults(func=_run_workspace)


def add_singularity_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "singularity", "type I / II singularity maps, nearest type II, singularity-free ball",
        "Map det J_q (type I) and det J_x, σ_min/σ_max of J_x (type II) over x-y, x-z and roll-pitch\n"
        "slices; find the nearest type II singularity to home by constrained optimisation from many\n"
        "starts and the largest singularity-free ball of positions around home.  Writes\n"
        "DIR/summary.json and PNG maps; rerunning the same command resumes from DIR/chunks.",
        payload_refused="the singularities are kinematic and do not depend on the payload; drop --payload",
        compiles=True,
    )
    add_output_folder(parser)
    parser.add_argument("--quick", action="store_true", help="coarse maps and 12 starts: under 30 s")
    parser.add_argument("--starts", type=positive_int, default=None, metavar="N",
                        help="starts per search (default 48)")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the starts (default 0)")
    add_executor_arguments(parser)
    parser.set_defaults(func=_run_singularity)


def add_design_sweep_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "design-sweep", "vary Design fields over ranges: workspace, GCI, conditioning, torque",
        "Vary Design fields over the ranges of a TOML config (a grid, a seeded Latin hypercube or an\n"
        "NSGA-II search over the config's objectives and constraints) and\n"
        "compute per design the workspace volume, GCI, worst condition number in a task box and the\n"
        "peak holding torque.  Writes DIR/designs.parquet (designs that cannot be built or assembled\n"
        "are recorded with a status and a reason) and a Pareto plot with the paper's design marked.\n"
        "The config's [base] table (or --design) gives the fields that are not varied.",
        compiles=True,
    )
    parser.add_argument("--config", required=True, type=existing_file, metavar="FILE.toml", help="the sweep config")
    add_output_folder(parser, "output folder (created if missing); with --export, the Design TOML file to write")
    parser.add_argument("--quick", action="store_true", help="coarse per-design grids: a smoke run under 30 s")
    parser.add_argument("--export", type=int, metavar="K", default=None,
                        help="write design K of the config (its 'design' column; -1: the base) as a Design TOML "
                             "file at --out, for any command's --design, instead of sweeping")
    parser.add_argument("--designs", type=existing_file, metavar="FILE.parquet", default=None,
                        help="with --export of an optimised sweep (method = \"optimise\"): the designs.parquet of "
                             "its run, which holds the designs the search chose")
    add_executor_arguments(parser)
    parser.set_defaults(func=_run_design_sweep)


def _run_workspace(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import workspace as ws  # lazy: heavy (pyarrow, matplotlib, Pinocchio)

    settings = ws.QUICK if args.quick else ws.FULL
    changes = {"rotation_rpy_rad": None if args.rpy is None else tuple(math.radians(a) for a in args.rpy),
               "tilt_rad": None if args.tilt is None else math.radians(args.tilt),
               "resolution_m": None if args.resolution is None else args.resolution * MM,
               "condition_limit": args.condition_limit, "torque_limit_nm": args.torque_limit,
               "keep_chunks": args.keep_chunks or None, "all_points": args.all_points or None}
    settings = dataclasses.replace(settings, **{k: v for k, v in changes.items() if v is not None})
    if args.no_limits:
        settings = dataclasses.replace(settings, limits=None)
    summary = ws.run_workspace(args.out, design, settings, executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    rows = []
    for name, volume, shown, gci in (
            ("position_workspace", summary.position_volume_m3 * 1e3, "L", summary.position_gci),
            ("orientation_workspace", summary.orientation_volume_rad3 * math.degrees(1.0) ** 3, "deg³",
             summary.orientation_gci),
            ("dexterous_workspace", summary.dexterous_volume_m3 * 1e3, "L", None)):
        rows.append([name, f"{volume:.4g} {shown}", "—" if gci is None else f"{gci:.3f}"])
    print(console_table(["workspace", "volume", "GCI"], rows))
    position = summary.record["position_workspace"]
    ranges = position["ranges_through_home"]
    print("\nposition workspace {:.3f} L (every Γ_i >= 0: {:.3f} L); ranges through home: ".format(
        position["volume_m3"] * 1e3, position["reachable_volume_m3"] * 1e3) + ", ".join(
        f"{axis[0]} {ranges[axis][0] * 1e3:+.1f}…{ranges[axis][1] * 1e3:+.1f} mm" for axis in ("x_m", "y_m", "z_m"))
        + ", " + ", ".join(f"{axis.split('_')[0]} {math.degrees(ranges[axis][0]):+.1f}…"
                           f"{math.degrees(ranges[axis][1]):+.1f}°" for axis in ("roll_rad", "pitch_rad", "yaw_rad")))
    print(f"ball around home {position['ball_around_home']['radius_m'] * 1e3:.2f} mm, cube around home "
          f"±{position['cube_around_home']['half_width_m'] * 1e3:.2f} mm")
    print(f"\nwrote {args.out / 'summary.json'}, {args.out / 'points.parquet'}, {args.out / 'capability.parquet'}, "
          f"the boundary mesh ({', '.join(ws.MESH_FILES)}, mm), the PNG slices and the report "
          f"{args.out / 'index.html'}")
    return EXIT_OK


def _run_singularity(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import singularity as ss  # lazy: heavy (SciPy, matplotlib)

    settings = ss.QUICK if args.quick else ss.FULL
    settings = dataclasses.replace(settings, seed=args.seed, **({} if args.starts is None else {"starts": args.starts}))
    summary = ss.run_singularity(args.out, design, settings, executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    if summary.nearest_type_ii_distance_m is None:
        print(f"no type II singularity found from {summary.starts} starts")
    else:
        print(f"nearest type II singularity: {summary.nearest_type_ii_distance_m / MM:.4g} mm and "
              f"{math.degrees(summary.nearest_type_ii_distance_rad):.4g}° from home, "
              f"σ_min/σ_max = {summary.nearest_type_ii_sigma_min_relative:.3g}")
    if summary.free_ball_radius_m is not None:
        print(f"singularity-free ball of positions around home: radius {summary.free_ball_radius_m / MM:.4g} mm "
              f"(limited by {summary.free_ball_limited_by})")
    print(f"\nwrote {args.out / 'summary.json'} and PNG maps")
    return EXIT_OK


def _run_design_sweep(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import design as ds  # lazy: heavy (pyarrow, matplotlib, Pinocchio)

    settings = ds.load_config(args.config, ds.QUICK_METRICS if args.quick else None)
    if args.export is not None:
        import pandas as pd

        try:
            table = None if args.designs is None else pd.read_parquet(args.designs)
        except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
            raise InvalidInputError("--designs", str(args.designs),
                                    f"cannot be read as a Parquet table: {exc}") from exc
        chosen = ds.exported_design(settings, args.export, design, table)
        chosen.to_toml(args.out)
        print(f"wrote design {args.export} of {args.config} to {args.out} (use it with --design {args.out})")
        return EXIT_OK
    summary = ds.run_design_sweep(args.out, design, settings, executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    print(f"{summary.designs} designs, {summary.ok} ok, {summary.designs - summary.ok} failed (see status and reason)")
    record = json.loads((args.out / "summary.json").read_text())
    if record["constraints"]:
        print(f"{record['feasible']} feasible under {'; '.join(record['constraints'])}")
    closest = record["closest_design"]
    if closest is not None:
        print(f"no design meets every constraint; the closest is design {closest['design']} ("
              + ", ".join(f"{k} = {v:.4g}" for k, v in closest.items() if k not in ("design", "relative_miss"))
              + ")")
    print(f"Pareto set over {', '.join(f'{k} ({v})' for k, v in settings.objectives.items())}: designs "
          + (", ".join(map(str, summary.pareto)) or "none"))
    print(f"\nwrote {args.out / 'designs.parquet'} and {args.out / 'pareto.png'}")
    return EXIT_OK
