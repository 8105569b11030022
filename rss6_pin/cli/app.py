"""Command-line interface ``rss6`` (console script ``rss6 = "rss6_pin.cli.app:main"``).

Subcommands::

    rss6 ik        [pose] [--json]      motor angles θ_i and reachability Γ_i of a pose
    rss6 fk        --theta T1 .. T6     platform pose from motor angles (Newton, closure residual)
    rss6 jacobian  [pose] [--json]      J of Eq. (11), det J_q, det J_x, condition number
    rss6 urdf      [--out PATH]         open-tree URDF of the design
    rss6 view      --html FILE | --png FILE [--check | --trajectory | --run | --workspace | --live]
                                        framed meshcat scenes, closure checks, replays, sliders
    rss6 model-error --out DIR [--quick]  bounds F_i of the decoupled model's torque error, and a report
    rss6 reproduce --out DIR [--quick]  the paper's experiments on the exact plant (the main job)
    rss6 loads     --out DIR [--quick]  joint loads along the paper's experiments, peaks, static worst case
    rss6 export-mjcf --out FILE.xml     the mechanism for MuJoCo

where ``[pose]`` is ``--position X Y Z`` (world frame, mm) or ``--offset DX DY DZ`` (from home, mm),
and ``--rpy ROLL PITCH YAW`` or ``--zyz PHI THETA PSI`` (degrees).  Every subcommand takes
``--design FILE.toml`` (a file written by :meth:`rss6_pin.Design.to_toml`), ``--payload KG`` and
``--json`` (JSON results where a command has them, and errors as one JSON object on stderr).

The command line speaks mm and degrees; ``--json`` output is SI (m, rad, m²) with degrees beside
the radians, each key naming its unit.

Exit codes: 0 success; 1 a file could not be read or written; 2 a usage error, or any
:class:`~rss6_pin.errors.Rss6Error` (unreachable or singular pose, bad design file...),
printed as one line ``rss6: error: <message>`` on stderr (or a JSON object with ``--json``), never a
traceback.

Adding a subcommand
-------------------
Write ``_add_<name>_command(subparsers, common)``: it calls :func:`_new_command` (which gives the
subcommand the shared ``--design``/``--payload`` options) and sets ``func`` to a function
``(args, design) -> int`` returning the exit code.  Append it to :data:`COMMANDS`.  Import heavy
modules inside ``func``, not at the top of this file, so that ``rss6 --help`` stays fast.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, OutputError, Rss6Error
from rss6_pin.kinematics.jacobian import jacobian, singularity_measures
from rss6_pin.kinematics.position import closure_residual, forward_kinematics, gamma, home_pose, inverse_kinematics
from rss6_pin.kinematics.rotations import rpy, rpy_from_matrix, zyz
from rss6_pin.tables import console_table

PROG = "rss6"

#: Exit codes of :func:`main`.
EXIT_OK = 0
EXIT_IO_ERROR = 1
EXIT_ERROR = 2

_MM = 1e-3  # [m] per mm
_LEGS = range(1, 7)


# ----------------------------------------------------------------------------- argument types
def finite_float(text: str) -> float:
    """A finite real number (refuses NaN and ±inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number ≥ 0."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; it must be >= 0")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def toml_file(text: str) -> Path:
    """An existing file (the design TOML; its content is checked when it is loaded)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not an existing file")
    return path


def output_file(text: str) -> Path:
    """A file path whose directory exists (the file itself is created or replaced)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file name")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"the directory of {text!r} does not exist")
    return path


# ----------------------------------------------------------------------------- parser
def _common_options() -> argparse.ArgumentParser:
    """Options every subcommand takes (a parent parser, see :func:`_new_command`)."""
    common = _Parser(add_help=False)
    group = common.add_argument_group("design")
    group.add_argument(
        "--design", dest="design_file", metavar="FILE.toml", type=toml_file, default=None,
        help="design file written by Design.to_toml (default: the paper's Table I design)",
    )
    group.add_argument(
        "--payload", dest="payload_kg", metavar="KG", type=nonnegative_float, default=None,
        help="point-mass payload at the platform origin [kg], overrides the design's payload_mass",
    )
    common.add_argument(
        "--json", action="store_true",
        help="machine-readable output: JSON results on stdout (SI units, plus degrees) and errors as one JSON "
             'object on stderr ({"error", "field", "value", "rule", "message"})',
    )
    return common


class _UsageError(Exception):
    """argparse refused the command line (raised by :class:`_Parser` instead of exiting)."""

    def __init__(self, parser: argparse.ArgumentParser, message: str) -> None:
        self.parser, self.message = parser, message
        super().__init__(message)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors reach :func:`main` (which prints them as text or JSON)."""

    def error(self, message: str):
        raise _UsageError(self, message)


def _new_command(
    subparsers: argparse._SubParsersAction,
    common: argparse.ArgumentParser,
    name: str,
    summary: str,
    description: str | None = None,
) -> argparse.ArgumentParser:
    """Register subcommand ``name`` with a one-line ``summary`` for ``rss6 --help``."""
    return subparsers.add_parser(
        name, parents=[common], help=summary, description=description or summary,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def _add_pose_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_argument_group("pose (world frame; default: the home pose)")
    position = where.add_mutually_exclusive_group()
    position.add_argument(
        "--position", nargs=3, type=finite_float, metavar=("X", "Y", "Z"),
        help="absolute position of the platform origin in the world frame [mm] (default: home)",
    )
    position.add_argument(
        "--offset", nargs=3, type=finite_float, metavar=("DX", "DY", "DZ"),
        help="position relative to the home position, world axes [mm]",
    )
    orientation = where.add_mutually_exclusive_group()
    orientation.add_argument(
        "--rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"),
        help="orientation R = Rz(yaw) Ry(pitch) Rx(roll) [deg] (default: 0 0 0)",
    )
    orientation.add_argument(
        "--zyz", nargs=3, type=finite_float, metavar=("PHI", "THETA", "PSI"),
        help="orientation as Z-Y-Z Euler angles of Table I, R = Rz(φ) Ry(θ) Rz(ψ) [deg]",
    )


def _add_branch_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--branch", type=int, choices=(-1, 1), default=-1,
        help="elbow branch δ of Eq. (5) for every leg; -1 (default) has θ = 0 at home",
    )


def _add_ik_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "ik", "inverse kinematics: motor angles θ_i and reachability Γ_i of a pose",
        "Inverse kinematics (Eqs. 3-6): the motor angles θ_i of the six legs for one platform pose,\n"
        "and the reachability Γ_i of Eq. (4) (the pose is reachable iff every Γ_i >= 0).",
    )
    _add_pose_arguments(parser)
    _add_branch_argument(parser)
    parser.set_defaults(func=_run_ik)


def _add_fk_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "fk", "forward kinematics: platform pose from the six motor angles",
        "Forward kinematics by Newton iteration on the leg closures, from the home pose or a guess;\n"
        "prints the pose and the closure residual |B_i - A_i| - l2 of every leg.",
    )
    parser.add_argument(
        "--theta", nargs=6, type=finite_float, required=True, metavar=("T1", "T2", "T3", "T4", "T5", "T6"),
        help="motor angles θ_1..θ_6 [deg] (0 = input link horizontal, radially outward)",
    )
    guess = parser.add_argument_group("start of the iteration (default: the home pose)")
    guess.add_argument(
        "--guess-offset", nargs=3, type=finite_float, metavar=("DX", "DY", "DZ"), default=None,
        help="start position relative to home, world axes [mm]",
    )
    guess.add_argument(
        "--guess-rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"), default=None,
        help="start orientation R = Rz(yaw) Ry(pitch) Rx(roll) [deg]",
    )
    _add_branch_argument(parser)
    parser.set_defaults(func=_run_fk)


def _add_jacobian_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "jacobian", "velocity Jacobian J (θ̇ = J [v; ω]) and singularity measures",
        "The Jacobian J = J_q⁻¹ J_x of Eq. (11) at one pose: θ̇ = J ξ, where ξ = [v; ω] is the\n"
        "linear velocity of the platform origin [m/s] and the angular velocity [rad/s], both in the\n"
        "world frame, and θ̇ the motor rates [rad/s].  Also det J_q (type I), det J_x (type II) and\n"
        "the condition number of the homogeneous J = [J_v, J_ω / L] for a characteristic length L.",
    )
    _add_pose_arguments(parser)
    parser.add_argument(
        "--length", dest="length_mm", type=positive_float, metavar="MM", default=None,
        help="characteristic length L of the condition number [mm] (default: platform radius r_p)",
    )
    parser.set_defaults(func=_run_jacobian)


def _add_urdf_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "urdf", "write the open-tree URDF of the design",
        "Write the open-tree URDF of the design (the legs cut at the platform joints; the loop\n"
        "closures are added by the Pinocchio model, not the URDF).",
    )
    parser.add_argument(
        "--out", type=output_file, metavar="PATH", default=None,
        help="file to write (replaced atomically); default: print to stdout",
    )
    parser.set_defaults(func=_run_urdf)


def _add_model_error_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "model-error", "bound the decoupled model's torque error F_i (Eq. 37) over a region",
        "Compare the decoupled model (Eqs. 20, 25-26; variants 'paper' and 'consistent') with the exact\n"
        "model over the paper's experiment region (envelope of the four trajectories of §5 with safety\n"
        "factors) and bound the torque error Δf = τ̂ − τ (Eq. 36) per joint, F_i = sup |Δf_i| (Eq. 37).\n"
        "Writes DIR/bounds.json (SI; one object per variant, a list when both are run), DIR/report.md\n"
        "and its PNG figures, as one set.  --payload-range LO HI sets the payload range unknown to the\n"
        "controller (default 0..0.2 kg); --payload is refused here (it would be a payload the model knows).",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true",
                        help="coarse sampling and refinement (under 30 s); the default is the full search")
    parser.add_argument("--variant", choices=("paper", "consistent", "both"), default="both",
                        help="decoupled-model variant(s) to bound (default: both)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random samples (default 0)")
    parser.add_argument(
        "--payload-range", nargs=2, type=finite_float, metavar=("LO", "HI"), default=None,
        help="payload mass range unknown to the controller [kg] (default 0 0.2)",
    )
    parser.set_defaults(func=_run_model_error)


def _add_reproduce_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "reproduce", "reproduce the paper's Tables II-III on the exact plant (the main job)",
        "Simulate the paper's four tracking experiments (§5) with its LQR and SMC on the exact\n"
        "constrained dynamics under declared assumptions (sample time, the SMC's A and Φ, torque limit,\n"
        "latency, friction...: rss6_pin.sim.assumptions, printed at the top of the report), show how the\n"
        "SMC/LQR ranking moves with each, fit the loop latency to one published figure and predict the\n"
        "other 47, and put the stepper's d-q model in the loop.  Writes DIR/tables.json, report.md,\n"
        "report.html, PNG figures and runs/<case>_<trajectory>_<controller>_<plant>.npz.\n"
        "--design FILE.toml is the nominal machine the controllers know; --payload KG is a payload on it\n"
        "that the controllers do not know, and the cases' payloads (0, 0.2 kg) are added on top of it.",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke run: 3 %% of each period, a short sensitivity window and fit (about a minute)")
    parser.add_argument("--workers", type=int, default=None, metavar="N",
                        help="processes of the local pool (default: the number of cores)")
    parser.add_argument("--assumptions", type=Path, default=None, metavar="FILE.toml",
                        help="TOML file overriding declared assumptions (keys of rss6_pin.sim.assumptions.Assumptions)")
    parser.set_defaults(func=_run_reproduce)


def _add_view_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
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
    _add_pose_arguments(parser)
    parser.add_argument("--check", action="store_true",
                        help="draw each B_i twice, the motor axes and frames, colour legs by Γ_i, print the gaps")
    source = parser.add_argument_group("replays and live view").add_mutually_exclusive_group()
    source.add_argument("--trajectory", nargs=2, metavar=("CASE", "KIND"), default=None,
                        help="replay a paper experiment: CASE I or II, KIND translation or orientation")
    source.add_argument("--run", type=Path, metavar="DIR", default=None,
                        help="replay a run of 'rss6 reproduce --out DIR' (DIR/runs/*.npz)")
    source.add_argument("--workspace", type=Path, metavar="DIR", default=None,
                        help="draw a sweep's DIR/points.parquet as a cloud coloured by condition number")
    source.add_argument("--live", action="store_true", help="serve a live page with sliders (Ctrl-C stops it)")
    parser.add_argument("--name", default=None, metavar="RUN", help="with --run: which run (a file stem)")
    parser.add_argument("--fps", type=positive_float, default=None, metavar="N",
                        help="frames per second of a replay page (default 20)")
    live = parser.add_argument_group("live view")
    live.add_argument("--sliders", choices=("motors", "pose"), default="motors",
                      help="sliders for the six motor angles (FK) or the six pose coordinates (IK)")
    live.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    live.add_argument("--port", type=int, default=None, help="port (default 7010; 0 picks a free one)")
    live.add_argument("--duration", dest="duration_s", type=positive_float, default=None, metavar="SECONDS",
                      help="stop serving after this time (default: until Ctrl-C)")
    parser.set_defaults(func=_run_view)


def _add_loads_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "loads", "joint loads along the paper's experiments, their peaks, the static worst case",
        "The loads at every joint (B_i, A_i, the motor bearing, the coupler's tension or compression) that\n"
        "realise the paper's four reference motions exactly (feed-forward, exact model), for cases I and II,\n"
        "and the static loads at home and their worst case over the experiments' pose box, for sizing.\n"
        "Writes DIR/histories.parquet, DIR/peaks.json, DIR/report.md, DIR/report.html and PNG figures.\n"
        "--design sets the manipulator; each case sets its own payload (--payload does not apply).",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true", help="41 samples per experiment, a short static search")
    parser.add_argument("--seed", type=int, default=0, help="seed of the static search's random poses (default 0)")
    parser.set_defaults(func=_run_loads)


def _add_export_mjcf_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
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


def _add_workspace_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "workspace", "position, orientation and dexterous workspaces, GCI, holding torque",
        "Sweep the constant-orientation position workspace (a 3-D grid at --rpy), the orientation\n"
        "workspace at the home position (a roll-pitch-yaw grid) and the dexterous workspace (positions\n"
        "reachable at every orientation of a tilt cone of half-angle --tilt), with the condition number\n"
        "of J, Gosselin's global conditioning index and the static holding torque (exact model, on a\n"
        "coarser sub-grid).  Writes DIR/summary.json, DIR/points.parquet and PNG slices; finished chunks\n"
        "are kept in DIR/chunks, so rerunning the same command resumes.",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true", help="coarse grids (5 mm, 3°): a smoke run under 30 s")
    parser.add_argument("--rpy", nargs=3, type=finite_float, metavar=("ROLL", "PITCH", "YAW"), default=None,
                        help="orientation of the position workspace [deg] (default 0 0 0)")
    parser.add_argument("--tilt", type=nonnegative_float, metavar="DEG", default=None,
                        help="half-angle of the dexterous workspace's tilt cone [deg] (default 10)")
    parser.add_argument("--resolution", type=positive_float, metavar="MM", default=None,
                        help="step of the position grid [mm] (default 1, --quick 5)")
    parser.add_argument("--condition-limit", type=positive_float, metavar="K", default=None,
                        help="filter: usable only where the condition number of J is <= K")
    parser.add_argument("--torque-limit", type=positive_float, metavar="NM", default=None,
                        help="filter: usable only where the peak holding torque is <= NM [N·m]")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="local processes (default: all cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the chunks on a Dask distributed scheduler (tcp://host:8786) instead")
    parser.set_defaults(func=_run_workspace)


def _add_singularity_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "singularity", "type I / II singularity maps, nearest type II, singularity-free ball",
        "Map det J_q (type I) and det J_x, σ_min/σ_max of J_x (type II) over x-y, x-z and roll-pitch\n"
        "slices; find the nearest type II singularity to home by constrained optimisation from many\n"
        "starts and the largest singularity-free ball of positions around home.  Writes\n"
        "DIR/summary.json and PNG maps; rerunning the same command resumes from DIR/chunks.",
    )
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true", help="coarse maps and 12 starts: under 30 s")
    parser.add_argument("--starts", type=int, default=None, metavar="N", help="starts per search (default 48)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the starts (default 0)")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="local processes (default: all cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the chunks on a Dask distributed scheduler (tcp://host:8786) instead")
    parser.set_defaults(func=_run_singularity)


def _add_design_sweep_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "design-sweep", "vary Design fields over ranges: workspace, GCI, conditioning, torque",
        "Vary Design fields over the ranges of a TOML config (a grid or a seeded Latin hypercube) and\n"
        "compute per design the workspace volume, GCI, worst condition number in a task box and the\n"
        "peak holding torque.  Writes DIR/designs.parquet (designs that cannot be built or assembled\n"
        "are recorded with a status and a reason) and a Pareto plot with the paper's design marked.\n"
        "The config's [base] table (or --design) gives the fields that are not varied.",
    )
    parser.add_argument("--config", required=True, type=toml_file, metavar="FILE.toml", help="the sweep config")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--quick", action="store_true", help="coarse per-design grids: a smoke run under 30 s")
    parser.add_argument("--workers", type=int, default=None, metavar="N", help="local processes (default: all cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the chunks on a Dask distributed scheduler (tcp://host:8786) instead")
    parser.set_defaults(func=_run_design_sweep)


#: The subcommands, in the order ``rss6 --help`` lists them.  To add one, write
#: ``_add_<name>_command(subparsers, common)`` and append it here.
COMMANDS: tuple[Callable[[argparse._SubParsersAction, argparse.ArgumentParser], None], ...] = (
    _add_ik_command,
    _add_fk_command,
    _add_jacobian_command,
    _add_urdf_command,
    _add_view_command,
    _add_model_error_command,
    _add_reproduce_command,
    _add_loads_command,
    _add_export_mjcf_command,
    _add_workspace_command,
    _add_singularity_command,
    _add_design_sweep_command,
)


def get_argument_parser() -> argparse.ArgumentParser:
    """The ``rss6`` argument parser, with one subparser per entry of :data:`COMMANDS`."""
    parser = _Parser(
        prog=PROG,
        description="Kinematics, Jacobians and models of the 6-RSS parallel manipulator.\n"
        "Command-line lengths are mm and angles degrees; --json output is SI plus degrees.",
        epilog="Run 'rss6 COMMAND --help' for the options of a command.\n"
        "Exit codes: 0 success, 1 file error, 2 usage error or rss6 error (unreachable pose...).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    subparsers.required = True
    common = _common_options()
    for add_command in COMMANDS:
        add_command(subparsers, common)
    for each in (parser, *subparsers.choices.values()):
        each._negative_number_matcher = _NEGATIVE_NUMBER  # "-1e-3" is a number, not an option
    return parser


#: What argparse must read as a negative number rather than an option: decimal and scientific forms.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


# ----------------------------------------------------------------------------- main
def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rss6`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = "--json" in argv
    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help or --version printed what was asked
        return _exit_code(exc.code)
    except _UsageError as exc:
        if not as_json:
            exc.parser.print_usage(sys.stderr)
        record = {"error": "UsageError", "field": "arguments", "value": argv, "rule": exc.message}
        return _fail(f"{exc.parser.prog}: {exc.message}" if as_json else exc.message, EXIT_ERROR, record, as_json)
    try:
        design = _load_design(args)
        return int(args.func(args, design) or EXIT_OK)
    except OutputError as exc:
        return _fail(str(exc), EXIT_IO_ERROR, exc.to_dict(), as_json)
    except Rss6Error as exc:
        return _fail(str(exc), EXIT_ERROR, exc.to_dict(), as_json)
    except OSError as exc:
        message = f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc)
        record = {"error": type(exc).__name__, "field": "file", "value": str(exc.filename), "rule": "must be "
                  "readable and writable"}
        return _fail(message, EXIT_IO_ERROR, record, as_json)
    except KeyboardInterrupt:
        return _fail("interrupted", 130, {"error": "KeyboardInterrupt", "field": "", "value": None, "rule": ""},
                     as_json)


def _exit_code(code: object) -> int:
    if code is None:
        return EXIT_OK
    return code if isinstance(code, int) else EXIT_ERROR


def _fail(message: str, code: int, record: dict, as_json: bool) -> int:
    """Print the error as one line ``rss6: error: ...`` (or as one JSON object) on stderr; return ``code``."""
    if as_json:
        print(json.dumps({**record, "message": message, "exit_code": code}, allow_nan=False, ensure_ascii=False),
              file=sys.stderr)
    else:
        print(f"{PROG}: error: {message}", file=sys.stderr)
    return code


def _load_design(args: argparse.Namespace) -> Design:
    design = Design.paper() if args.design_file is None else Design.from_toml(args.design_file)
    if args.payload_kg is not None:
        design = dataclasses.replace(design, payload_mass=args.payload_kg)
    return design


# ----------------------------------------------------------------------------- poses
def _rotation_from_args(args: argparse.Namespace) -> np.ndarray:
    if getattr(args, "zyz", None) is not None:
        return zyz(*np.radians(args.zyz))
    return rpy(*np.radians(args.rpy if args.rpy is not None else (0.0, 0.0, 0.0)))


def _pose_from_args(args: argparse.Namespace, design: Design) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and rotation (platform to world) from ``--position/--offset``, ``--rpy/--zyz``."""
    home, _ = home_pose(design)
    if args.position is not None:
        position = np.asarray(args.position) * _MM
    elif args.offset is not None:
        position = home + np.asarray(args.offset) * _MM
    else:
        position = home
    return position, _rotation_from_args(args)


def _pose_json(design: Design, position: np.ndarray, rotation: np.ndarray) -> dict:
    angles = rpy_from_matrix(rotation)
    return {
        "position_m": position.tolist(),
        "offset_from_home_m": (position - home_pose(design)[0]).tolist(),
        "rotation": rotation.tolist(),
        "rpy_rad": angles.tolist(),
        "rpy_deg": np.degrees(angles).tolist(),
    }


def _design_json(args: argparse.Namespace, design: Design) -> dict:
    return {
        "file": None if args.design_file is None else str(args.design_file),
        "payload_mass_kg": design.payload_mass,
        "z_home_m": design.z_home,
    }


def _print_json(obj: dict) -> None:
    print(json.dumps(obj, indent=2, allow_nan=False))


def _json_number(value: float) -> float | None:
    """JSON has no inf/NaN: such a value is written as null."""
    return float(value) if math.isfinite(value) else None


# ----------------------------------------------------------------------------- text output
def _num(value: float, decimals: int) -> str:
    """Fixed-point text without a '-0.000'."""
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"


def _design_line(args: argparse.Namespace, design: Design) -> str:
    source = "paper (Table I)" if args.design_file is None else str(args.design_file)
    return f"design: {source}, payload {design.payload_mass:g} kg"


def _pose_text(design: Design, position: np.ndarray, rotation: np.ndarray) -> str:
    offset = position - home_pose(design)[0]
    angles = np.degrees(rpy_from_matrix(rotation))
    rows = [
        ["position [mm]", *(_num(v / _MM, 3) for v in position)],
        ["offset from home [mm]", *(_num(v / _MM, 3) for v in offset)],
    ]
    text = console_table(["pose (world frame)", "x", "y", "z"], rows)
    text += "\n\n" + console_table(
        ["orientation", "roll", "pitch", "yaw"], [["R = Rz(yaw) Ry(pitch) Rx(roll) [deg]",
                                                 *(_num(a, 6) for a in angles)]]
    )
    return text


# ----------------------------------------------------------------------------- commands
def _run_ik(args: argparse.Namespace, design: Design) -> int:
    position, rotation = _pose_from_args(args, design)
    gammas = gamma(design, position, rotation)
    theta = inverse_kinematics(design, position, rotation, branch=args.branch)
    if args.json:
        _print_json({
            "command": "ik",
            "design": _design_json(args, design),
            **_pose_json(design, position, rotation),
            "branch": args.branch,
            "theta_rad": theta.tolist(),
            "theta_deg": np.degrees(theta).tolist(),
            "gamma_m2": gammas.tolist(),
        })
        return EXIT_OK
    rows = [[str(i), _num(np.degrees(t), 6), _num(g / _MM**2, 3)] for i, t, g in zip(_LEGS, theta, gammas,
                                                                                     strict=True)]
    print(_design_line(args, design))
    print()
    print(_pose_text(design, position, rotation))
    print()
    print(console_table(["leg", "θ_i [deg]", "Γ_i [mm²]"], rows))
    print(f"\nelbow branch δ = {args.branch:+d}; reachable: every Γ_i >= 0")
    return EXIT_OK


def _run_fk(args: argparse.Namespace, design: Design) -> int:
    theta = np.radians(args.theta)
    guess = None
    if args.guess_offset is not None or args.guess_rpy is not None:
        home, _ = home_pose(design)
        offset = np.asarray(args.guess_offset if args.guess_offset is not None else (0.0, 0.0, 0.0))
        angles = np.radians(args.guess_rpy if args.guess_rpy is not None else (0.0, 0.0, 0.0))
        guess = (home + offset * _MM, rpy(*angles))
    position, rotation = forward_kinematics(design, theta, guess=guess, branch=args.branch)
    residual = closure_residual(design, theta, position, rotation)
    worst = float(np.max(np.abs(residual)))
    if args.json:
        _print_json({
            "command": "fk",
            "design": _design_json(args, design),
            "branch": args.branch,
            "theta_rad": theta.tolist(),
            "theta_deg": list(args.theta),
            **_pose_json(design, position, rotation),
            "closure_residual_m": residual.tolist(),
            "max_closure_residual_m": worst,
        })
        return EXIT_OK
    rows = [[str(i), _num(t, 6), f"{r:.3e}"] for i, t, r in zip(_LEGS, args.theta, residual, strict=True)]
    print(_design_line(args, design))
    print()
    print(_pose_text(design, position, rotation))
    print()
    print(console_table(["leg", "θ_i [deg]", "|B_i - A_i| - l2 [m]"], rows))
    print(f"\nmax closure residual: {worst:.3e} m (elbow branch δ = {args.branch:+d})")
    return EXIT_OK


_TWIST_COLUMNS = ("v_x [m/s]", "v_y [m/s]", "v_z [m/s]", "ω_x [rad/s]", "ω_y [rad/s]", "ω_z [rad/s]")


def _run_jacobian(args: argparse.Namespace, design: Design) -> int:
    position, rotation = _pose_from_args(args, design)
    jac = jacobian(design, position, rotation)
    length_m = None if args.length_mm is None else args.length_mm * _MM
    measures = singularity_measures(design, position, rotation, length_m=length_m)
    if args.json:
        _print_json({
            "command": "jacobian",
            "design": _design_json(args, design),
            **_pose_json(design, position, rotation),
            "jacobian": jac.tolist(),
            "jacobian_rows": [f"theta_dot_{i} [rad/s]" for i in _LEGS],
            "jacobian_columns": [c.replace("ω", "omega") for c in _TWIST_COLUMNS],
            "jacobian_frame": "world",
            "det_jq_m12": measures.det_jq,
            "det_jx_m9": measures.det_jx,
            "condition_number": _json_number(measures.condition),
            "characteristic_length_m": measures.length_m,
        })
        return EXIT_OK
    print(_design_line(args, design))
    print()
    print(_pose_text(design, position, rotation))
    print()
    print("J = J_q⁻¹ J_x (Eq. 11): θ̇ = J [v; ω], v and ω of the platform in the world frame;")
    print("row i is the rate θ̇_i [rad/s] of leg i; entries in rad/m (v columns) and rad/rad (ω columns)")
    print()
    rows = [[f"θ̇_{i}", *(_num(v, 5) for v in row)] for i, row in zip(_LEGS, jac, strict=True)]
    print(console_table(["", *_TWIST_COLUMNS], rows))
    print()
    print(f"det J_q = {measures.det_jq:.6e} m¹²  (type I: zero when an input link and its coupler align)")
    print(f"det J_x = {measures.det_jx:.6e} m⁹   (type II: zero when the platform gains a freedom)")
    print(f"cond [J_v, J_ω / L] = {measures.condition:.6g}  with L = {measures.length_m / _MM:g} mm")
    return EXIT_OK


def _run_urdf(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.dynamics import urdf  # lazy: only this command needs the URDF generator

    if args.out is None:
        text = urdf.urdf_string(design)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return EXIT_OK
    path = urdf.write_urdf(design, args.out)
    print(f"wrote {path}")
    return EXIT_OK


def _run_model_error(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.model_error import job as model_error  # lazy: heavy (Pinocchio models, SciPy, matplotlib)

    if args.payload_kg is not None:
        raise InvalidInputError("--payload", args.payload_kg, "is a payload the model knows; the model error is "
                                "bounded over a payload range unknown to the controller: use --payload-range LO HI")
    variants = model_error.VARIANTS if args.variant == "both" else (args.variant,)
    payload = args.payload_range or model_error.SafetyFactors().payload_mass_range_kg
    envelope = model_error.experiment_envelope()
    safety = model_error.SafetyFactors(payload_mass_range_kg=tuple(payload))
    region = model_error.default_region(safety, envelope)
    bounds = model_error.run_model_error(
        args.out, design=design, region=region, variants=variants, quick=args.quick, seed=args.seed,
        progress=True, region_origin={"envelope": envelope.to_dict(), "safety": safety.to_dict()},
    )
    rows = [[str(i), *(_num(b.F_per_joint_nm[i - 1], 4) for b in bounds)] for i in _LEGS]
    print(console_table(["joint", *(f"F_i {b.variant} [N·m]" for b in bounds)], rows))
    print(f"\nwrote {args.out / 'bounds.json'} and {args.out / 'report.md'}")
    return EXIT_OK


def _run_reproduce(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.reproduction.job import ReproduceOptions, reproduce  # lazy: heavy
    from rss6_pin.sim.assumptions import Assumptions

    assumptions = Assumptions() if args.assumptions is None else Assumptions.from_toml(args.assumptions)
    started = time.perf_counter()
    # The controllers ignore Design.payload_mass, so --payload is a payload they do not know, under the cases'.
    options = ReproduceOptions(quick=args.quick, workers=args.workers, assumptions=assumptions, design=design)
    tables = reproduce(args.out, options, progress=lambda message: print(
        f"[{time.perf_counter() - started:6.1f} s] {message}", file=sys.stderr, flush=True))

    def text(value: float | None) -> str:
        return "—" if value is None else f"{value:.3g}"

    rows = [[r["case"], r["trajectory"], r["plant"], text(r["smc_peak"]), text(r["lqr_peak"]),
             text(r["paper_smc_peak"]), text(r["paper_lqr_peak"]), str(r["smc_below_lqr"])]
            for r in tables["ranking"]]
    headers = ["case", "trajectory", "plant", "SMC peak", "LQR peak", "paper SMC", "paper LQR", "SMC < LQR"]
    print(console_table(headers, rows))
    fit = tables["fit"]
    print(f"\nfitted latency {fit['latency_s'] * 1e3:.4g} ms (target reached: {fit['target_reached']})")
    print(f"wrote {args.out / 'tables.json'}, {args.out / 'report.md'} and {args.out / 'report.html'}")
    return EXIT_OK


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

        serve(design, args.sliders, args.host, args.port, label, args.duration_s,
              announce=lambda url: print(f"live view at {url} ({args.sliders} sliders); Ctrl-C stops it", flush=True))
        return EXIT_OK
    if args.html is None and args.png is None:
        raise InvalidInputError("output", None, "give --html FILE.html and/or --png FILE.png (or --live)")
    from rss6_pin.viz.views import page_for_view

    view = page_for_view(design, label, theta_deg=args.theta, pose=None if args.theta else _pose_from_args(
        args, design), check=args.check, trajectory=args.trajectory, run=args.run, run_name=args.name,
        workspace=args.workspace, fps=args.fps, at_s=args.at_s)
    for line in view.report_lines:
        print(line)
    from rss6_pin.viz.export import export_page

    exported = export_page(view.html, args.html, args.png, at_s=view.at_s)
    for error in exported.console_errors:
        print(f"{PROG}: warning: page console: {error}", file=sys.stderr)
    for path in (exported.html_path, exported.png_path):
        if path is not None:
            print(f"wrote {path}")
    return EXIT_OK


def _run_loads(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.loads.job import peaks_rows, run_loads  # lazy: heavy (Pinocchio, pandas, matplotlib)

    summary = run_loads(args.out, design=design, quick=args.quick, seed=args.seed, progress=True)
    header, rows = peaks_rows(summary)
    print(console_table(header, rows))
    print(f"\nwrote {args.out / 'histories.parquet'}, {args.out / 'peaks.json'} and {args.out / 'report.md'}")


def _run_workspace(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import workspace as ws  # lazy: heavy (pyarrow, matplotlib, Pinocchio)
    from rss6_pin.analysis.sweeps.executor import executor_from_args

    settings = ws.QUICK if args.quick else ws.FULL
    changes = {"rotation_rpy_rad": None if args.rpy is None else tuple(math.radians(a) for a in args.rpy),
               "tilt_rad": None if args.tilt is None else math.radians(args.tilt),
               "resolution_m": None if args.resolution is None else args.resolution * _MM,
               "condition_limit": args.condition_limit, "torque_limit_nm": args.torque_limit}
    settings = dataclasses.replace(settings, **{k: v for k, v in changes.items() if v is not None})
    summary = ws.run_workspace(args.out, design, settings, executor_from_args(args))
    rows = []
    for name, unit, scale in (("position_workspace", "volume_m3", 1e9), ("orientation_workspace", "volume_rad3", 1.0),
                              ("dexterous_workspace", "volume_m3", 1e9)):
        part = summary[name]
        shown = "mm³" if unit == "volume_m3" else "rad³"
        gci = part.get("gci")
        rows.append([name, f"{part[unit] * scale:.4g} {shown}", "—" if gci is None else f"{gci:.3f}"])
    print(console_table(["workspace", "volume", "GCI"], rows))
    print(f"\nwrote {args.out / 'summary.json'}, {args.out / 'points.parquet'} and PNG slices")
    return EXIT_OK


def _run_singularity(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import singularity as ss  # lazy: heavy (SciPy, matplotlib)
    from rss6_pin.analysis.sweeps.executor import executor_from_args

    settings = ss.QUICK if args.quick else ss.FULL
    settings = dataclasses.replace(settings, seed=args.seed, **({} if args.starts is None else {"starts": args.starts}))
    summary = ss.run_singularity(args.out, design, settings, executor_from_args(args))
    nearest, ball = summary["nearest_type_ii"], summary["singularity_free_ball"]
    if nearest.get("position_m") is None:
        print(f"no type II singularity found from {nearest['starts']} starts")
    else:
        print(f"nearest type II singularity: {nearest['distance_m'] / _MM:.4g} mm and "
              f"{math.degrees(nearest['distance_rad']):.4g}° from home, "
              f"σ_min/σ_max = {nearest['sigma_min_relative']:.3g}")
    if ball["radius_m"] is not None:
        print(f"singularity-free ball of positions around home: radius {ball['radius_m'] / _MM:.4g} mm "
              f"(limited by {ball['limited_by']})")
    print(f"\nwrote {args.out / 'summary.json'} and PNG maps")
    return EXIT_OK


def _run_design_sweep(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.sweeps import design as ds  # lazy: heavy (pyarrow, matplotlib, Pinocchio)
    from rss6_pin.analysis.sweeps.executor import executor_from_args

    config = ds.load_config(args.config, base=design if args.design_file or args.payload_kg is not None else None)
    table = ds.run_design_sweep(args.out, config, quick=args.quick, executor=executor_from_args(args))
    ok = sum(1 for status in table["status"] if status == "ok")
    print(f"{len(table['status'])} designs, {ok} ok, {len(table['status']) - ok} failed (see status and reason)")
    print(f"\nwrote {args.out / 'designs.parquet'} and {args.out / 'pareto.png'}")
    return EXIT_OK


def _run_export_mjcf(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.dynamics.mjcf import write_mjcf  # lazy: only this command needs the MJCF writer

    path = write_mjcf(design, args.out, timestep_s=args.timestep * 1e-3, integrator=args.integrator)
    print(f"wrote {path}")
    return EXIT_OK
