"""The commands that draw or export the machine: ``rss6 view``, ``rss6 urdf`` and ``rss6 export-mjcf``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rss6_pin.design import Design

from .arguments import (
    EXIT_OK,
    PROG,
    add_pose_arguments,
    finite_float,
    new_command,
    nonnegative_float,
    output_file,
    port_number,
    pose_from_args,
    positive_float,
    positive_int,
    print_json,
)

#: The default bound of a workspace cloud's points (``--max-points``): a page of about 10 MB.
MAX_POINTS = 200_000


def add_view_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "view", "meshcat scenes: a framed state, closure checks, replays, live sliders",
        "Draw the assembled machine (the URDF's visual geometry placed by the exact model), framed for its\n"
        "size, as a standalone HTML page (--html, offline) and/or a PNG taken in headless Chromium (--png).\n"
        "Sources: a pose or --theta (default home); --trajectory CASE KIND (a paper experiment, animated);\n"
        "--run DIR (a run of rss6 reproduce, legs coloured by motor torque); --workspace DIR (a sweep's\n"
        "points.parquet coloured by condition number); --live (sliders in a browser, served on 127.0.0.1).",
    )
    out = parser.add_argument_group("output")
    out.add_argument("--html", "--out", dest="html", type=output_file, metavar="FILE.html", default=None,
                     help="standalone page to write (no server, no network)")
    out.add_argument("--png", type=output_file, metavar="FILE.png", default=None,
                     help="screenshot to write (headless Chromium, 1280 x 900)")
    out.add_argument("--at", dest="at_s", type=nonnegative_float, metavar="SECONDS", default=None,
                     help="instant of an animated replay the PNG shows (default: a quarter period / mid-run)")
    parser.add_argument(
        "--theta", nargs=6, type=finite_float, default=None, metavar=("T1", "T2", "T3", "T4", "T5", "T6"),
        help="motor angles [deg] (instead of a pose)",
    )
    add_pose_arguments(parser)
    parser.add_argument("--check", action="store_true",
                        help="draw each B_i twice, the motor axes and frames, colour legs by Γ_i, print the gaps")
    source = parser.add_argument_group("replays and live view").add_mutually_exclusive_group()
    source.add_argument("--trajectory", nargs=2, metavar=("CASE", "KIND"), default=None,
                        help="replay a paper experiment: CASE I or II, KIND translation or orientation")
    source.add_argument("--run", type=Path, metavar="DIR", default=None,
                        help="replay a run of 'rss6 reproduce --out DIR' (DIR/runs/*.npz)")
    source.add_argument("--workspace", type=Path, metavar="DIR", default=None,
                        help="draw a sweep's DIR/points.parquet as a cloud coloured by condition number")
    parser.add_argument("--max-points", type=positive_int, default=MAX_POINTS, metavar="N",
                        help=f"with --workspace: draw at most N points, chosen at random (default {MAX_POINTS})")
    parser.add_argument("--mesh", action="store_true",
                        help="with --workspace: draw the boundary mesh DIR/workspace.stl instead of the points")
    source.add_argument("--live", action="store_true", help="serve a live page with sliders (Ctrl-C stops it)")
    parser.add_argument("--name", default=None, metavar="RUN", help="with --run: which run (a file stem)")
    parser.add_argument("--fps", type=positive_float, default=None, metavar="N",
                        help="frames per second of a replay page (default 20)")
    live = parser.add_argument_group("live view")
    live.add_argument("--sliders", choices=("motors", "pose"), default="motors",
                      help="sliders for the six motor angles (FK) or the six pose coordinates (IK)")
    live.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    live.add_argument("--port", type=port_number, default=None, help="port (default 7010; 0 picks a free one)")
    live.add_argument("--duration", dest="duration_s", type=positive_float, default=None, metavar="SECONDS",
                      help="stop serving after this time (default: until Ctrl-C)")
    parser.set_defaults(func=_run_view)


def add_urdf_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "urdf", "write the open-tree URDF of the design",
        "Write the open-tree URDF of the design (the legs cut at the platform joints; the loop\n"
        "closures are added by the Pinocchio model, not the URDF).",
    )
    parser.add_argument(
        "--out", type=output_file, metavar="PATH", default=None,
        help="file to write (replaced atomically); default: print to stdout",
    )
    parser.set_defaults(func=_run_urdf)


def add_export_mjcf_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "export-mjcf", "write the mechanism as a MuJoCo MJCF model",
        "Write the closed mechanism for MuJoCo: motor hinges (armature J_m, damping K_v), ball joints at\n"
        "A_i, the platform as a free body, connect equalities at the B_i, SPEC's masses and inertias,\n"
        "contacts off, stiff closures (solref time constant 2 × timestep).  Units SI.",
    )
    parser.add_argument("--out", required=True, type=output_file, metavar="FILE.xml", help="file to write")
    parser.add_argument("--timestep", type=positive_float, default=1.0, metavar="MS",
                        help="MuJoCo time step [ms] (default 1)")
    parser.add_argument("--integrator", choices=("Euler", "implicit", "implicitfast", "RK4"), default="RK4",
                        help="MuJoCo integrator (default RK4)")
    parser.set_defaults(func=_run_export_mjcf)


def _run_view(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.errors import InvalidInputError  # lazy below: meshcat, matplotlib, Chromium

    posed = any(getattr(args, k) is not None for k in ("position", "offset", "rpy", "zyz"))
    moving = next((f"--{k}" for k in ("trajectory", "run", "workspace") if getattr(args, k) is not None),
                  "--live" if args.live else None)
    if args.theta is not None and posed:
        raise InvalidInputError("--theta", args.theta, "give motor angles or a pose (--position/--offset/"
                                "--rpy/--zyz), not both")
    if moving is not None and (posed or args.theta is not None or args.check):
        raise InvalidInputError(moving, "with a pose, --theta or --check", "a replay or live view sets its own "
                                "poses; drop the pose options")
    label = "paper (Table I)" if args.design_file is None else str(args.design_file)
    if args.live:
        from rss6_pin.viz.live import serve

        def announce(url: str) -> None:
            if args.json:
                print_json(args, {"url": url, "sliders": args.sliders})
                args.json_out.flush()
            else:
                print(f"live view at {url} ({args.sliders} sliders); Ctrl-C stops it", flush=True)

        serve(design, args.sliders, args.host, args.port, label, args.duration_s, announce=announce)
        return EXIT_OK
    if args.html is None and args.png is None:
        raise InvalidInputError("output", None, "give --html FILE.html and/or --png FILE.png (or --live)")
    from rss6_pin.viz.views import page_for_view

    if args.workspace is not None:
        print(f"{PROG}: reading {args.workspace / 'workspace.stl'}" if args.mesh else
              f"{PROG}: reading {args.workspace / 'points.parquet'}; drawing at most {args.max_points} points",
              file=sys.stderr, flush=True)
    view = page_for_view(design, label, theta_deg=args.theta, pose=None if args.theta else pose_from_args(
        args, design), check=args.check, trajectory=args.trajectory, run=args.run, run_name=args.name,
        workspace=args.workspace, fps=args.fps, at_s=args.at_s, max_points=args.max_points, mesh=args.mesh)
    if args.workspace is not None:
        print(f"{PROG}: writing the page{' and taking its screenshot' if args.png else ''}", file=sys.stderr,
              flush=True)
    if not args.json:
        for line in view.report_lines:
            print(line)
    from rss6_pin.viz.export import export_page

    exported = export_page(view.html, args.html, args.png, at_s=view.at_s)
    for error in exported.console_errors:
        print(f"{PROG}: warning: page console: {error}", file=sys.stderr)
    written = [str(p) for p in (exported.html_path, exported.png_path) if p is not None]
    if args.json:
        print_json(args, {"files": written, "report_lines": list(view.report_lines),
                          "console_errors": list(exported.console_errors)})
        return EXIT_OK
    for path in written:
        print(f"wrote {path}")
    return EXIT_OK


def _run_urdf(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.dynamics import urdf  # lazy: only this command needs the URDF generator

    if args.out is None:
        text = urdf.urdf_string(design)
        if args.json:
            print_json(args, {"urdf": text})
        else:
            sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return EXIT_OK
    path = urdf.write_urdf(design, args.out)
    if args.json:
        print_json(args, {"files": [str(path)]})
    else:
        print(f"wrote {path}")
    return EXIT_OK


def _run_export_mjcf(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.dynamics.mjcf import write_mjcf  # lazy: only this command needs the MJCF writer

    path = write_mjcf(design, args.out, timestep_s=args.timestep * 1e-3, integrator=args.integrator)
    if args.json:
        print_json(args, {"files": [str(path)], "timestep_s": args.timestep * 1e-3, "integrator": args.integrator})
    else:
        print(f"wrote {path}")
    return EXIT_OK
