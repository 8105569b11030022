"""Command-line interface ``rss6`` (console script ``rss6 = "rss6_pin.cli:main"``).

Subcommands::

    rss6 ik        [pose] [--json]      motor angles θ_i and reachability Γ_i of a pose
    rss6 fk        --theta T1 .. T6     platform pose from motor angles (Newton, closure residual)
    rss6 jacobian  [pose] [--json]      J of Eq. (11), det J_q, det J_x, condition number
    rss6 urdf      [--out PATH]         open-tree URDF of the design
    rss6 view      --out FILE.html      meshcat scene of the assembled machine (a standalone page)
    rss6 model-error --out DIR [--quick]  bounds F_i of the decoupled model's torque error, and a report
    rss6 reproduce --out DIR [--quick]  the paper's experiments on the exact plant (the main job)

where ``[pose]`` is ``--position X Y Z`` (world frame, mm) or ``--offset DX DY DZ`` (from home, mm),
and ``--rpy ROLL PITCH YAW`` or ``--zyz PHI THETA PSI`` (degrees).  Every subcommand takes
``--design FILE.toml`` (a file written by :meth:`rss6_pin.Design.to_toml`) and ``--payload KG``.

The command line speaks mm and degrees; ``--json`` output is SI (m, rad, m²) with degrees beside
the radians, each key naming its unit.

Exit codes: 0 success; 1 a file could not be written; 2 a usage error, or any
:class:`~rss6_pin.errors.Rss6Error` (unreachable or singular pose, bad design file...),
printed as one line ``rss6: error: <message>`` on stderr, never a traceback.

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
import sys
import time
import unicodedata
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .design import Design
from .errors import Rss6Error
from .jacobian import jacobian, singularity_measures
from .kinematics import closure_residual, forward_kinematics, gamma, home_pose, inverse_kinematics
from .rotations import rpy, rpy_from_matrix, zyz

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
    common = argparse.ArgumentParser(add_help=False)
    group = common.add_argument_group("design")
    group.add_argument(
        "--design", dest="design_file", metavar="FILE.toml", type=toml_file, default=None,
        help="design file written by Design.to_toml (default: the paper's Table I design)",
    )
    group.add_argument(
        "--payload", dest="payload_kg", metavar="KG", type=nonnegative_float, default=None,
        help="point-mass payload at the platform origin [kg], overrides the design's payload_mass",
    )
    return common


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


def _add_json_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--json", action="store_true",
        help="print machine-readable JSON (SI units, plus degrees) instead of a table",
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
    _add_json_argument(parser)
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
    _add_json_argument(parser)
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
    _add_json_argument(parser)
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
        "and its PNG figures, atomically.  --payload KG sets the payload range to 0..KG (default 0..0.2 kg).",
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
        help="payload mass range unknown to the controller [kg] (overrides --payload)",
    )
    parser.set_defaults(func=_run_model_error)


def _add_reproduce_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "reproduce", "reproduce the paper's Tables II-III on the exact plant (the main job)",
        "Simulate the paper's four tracking experiments (§5) with its LQR and SMC on the exact\n"
        "constrained dynamics under declared assumptions (sample time, the SMC's A and Φ, torque limit,\n"
        "latency, friction...: rss6_pin.assumptions, printed at the top of the report), show how the\n"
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
                        help="TOML file overriding declared assumptions (keys of rss6_pin.assumptions.Assumptions)")
    parser.set_defaults(func=_run_reproduce)


def _add_view_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = _new_command(
        subparsers, common, "view", "write a meshcat scene of the assembled machine as one HTML page",
        "Assemble the mechanism at a pose (or at motor angles) and write its meshcat scene, the URDF's\n"
        "visual geometry, as a standalone HTML page that any browser opens without a server.",
    )
    parser.add_argument("--out", required=True, type=output_file, metavar="FILE.html", help="page to write")
    parser.add_argument(
        "--theta", nargs=6, type=finite_float, default=None, metavar=("T1", "T2", "T3", "T4", "T5", "T6"),
        help="motor angles [deg] (instead of a pose)",
    )
    _add_pose_arguments(parser)
    parser.set_defaults(func=_run_view)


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
)


def get_argument_parser() -> argparse.ArgumentParser:
    """The ``rss6`` argument parser, with one subparser per entry of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Kinematics, Jacobians and models of the 6-RSS parallel manipulator.\n"
        "Command-line lengths are mm and angles degrees; --json output is SI plus degrees.",
        epilog="Run 'rss6 COMMAND --help' for the options of a command.\n"
        "Exit codes: 0 success, 1 file error, 2 usage error or rss6 error (unreachable pose...).\n"
        "Write negative numbers in decimal form (-0.001, not -1e-3: argparse reads that as an option).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    subparsers.required = True
    common = _common_options()
    for add_command in COMMANDS:
        add_command(subparsers, common)
    return parser


# ----------------------------------------------------------------------------- main
def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rss6`` with ``argv`` (default ``sys.argv[1:]``) and return the exit code."""
    parser = get_argument_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or argparse refused an argument (it printed why)
        return _exit_code(exc.code)
    try:
        design = _load_design(args)
        return int(args.func(args, design) or EXIT_OK)
    except Rss6Error as exc:
        return _fail(str(exc), EXIT_ERROR)
    except OSError as exc:
        return _fail(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc), EXIT_IO_ERROR)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


def _exit_code(code: object) -> int:
    if code is None:
        return EXIT_OK
    return code if isinstance(code, int) else EXIT_ERROR


def _fail(message: str, code: int) -> int:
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


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]], indent: str = "  ") -> str:
    """Plain text table: first column left-aligned, the others right-aligned."""
    widths = [max(_width(cell) for cell in column) for column in zip(headers, *rows, strict=True)]

    def line(cells: Sequence[str]) -> str:
        first, *rest = cells
        padded = [first + " " * (widths[0] - _width(first))]
        padded += [" " * (w - _width(c)) + c for c, w in zip(rest, widths[1:], strict=True)]
        return (indent + "  ".join(padded)).rstrip()

    rule = indent + "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), rule, *(line(row) for row in rows)])


def _width(text: str) -> int:
    """Printed width of ``text``: combining marks (the dot of θ̇) take no column."""
    return sum(not unicodedata.combining(c) for c in text)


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
    text = _table(["pose (world frame)", "x", "y", "z"], rows)
    text += "\n\n" + _table(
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
    print(_table(["leg", "θ_i [deg]", "Γ_i [mm²]"], rows))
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
    print(_table(["leg", "θ_i [deg]", "|B_i - A_i| - l2 [m]"], rows))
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
    print(_table(["", *_TWIST_COLUMNS], rows))
    print()
    print(f"det J_q = {measures.det_jq:.6e} m¹²  (type I: zero when an input link and its coupler align)")
    print(f"det J_x = {measures.det_jx:.6e} m⁹   (type II: zero when the platform gains a freedom)")
    print(f"cond [J_v, J_ω / L] = {measures.condition:.6g}  with L = {measures.length_m / _MM:g} mm")
    return EXIT_OK


def _run_urdf(args: argparse.Namespace, design: Design) -> int:
    from . import urdf  # lazy: only this command needs the URDF generator

    if args.out is None:
        text = urdf.urdf_string(design)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return EXIT_OK
    path = urdf.write_urdf(design, args.out)
    print(f"wrote {path}")
    return EXIT_OK


def _run_model_error(args: argparse.Namespace, design: Design) -> int:
    from .analysis import model_error  # lazy: heavy (Pinocchio models, SciPy, matplotlib)

    variants = model_error.VARIANTS if args.variant == "both" else (args.variant,)
    payload = args.payload_range
    if payload is None and args.payload_kg is not None:
        payload = (0.0, args.payload_kg)
    elif payload is None:
        payload = model_error.SafetyFactors().payload_mass_range_kg
    envelope = model_error.experiment_envelope()
    safety = model_error.SafetyFactors(payload_mass_range_kg=tuple(payload))
    region = model_error.default_region(safety, envelope)
    bounds = model_error.run_model_error(
        args.out, design=design, region=region, variants=variants, quick=args.quick, seed=args.seed,
        progress=True, region_origin={"envelope": envelope.to_dict(), "safety": safety.to_dict()},
    )
    rows = [[str(i), *(_num(b.F_per_joint_nm[i - 1], 4) for b in bounds)] for i in _LEGS]
    print(_table(["joint", *(f"F_i {b.variant} [N·m]" for b in bounds)], rows))
    print(f"\nwrote {args.out / 'bounds.json'} and {args.out / 'report.md'}")
    return EXIT_OK


def _run_reproduce(args: argparse.Namespace, design: Design) -> int:
    from .analysis.reproduce import ReproduceOptions, reproduce  # lazy: heavy
    from .assumptions import Assumptions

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
    print(_table(["case", "trajectory", "plant", "SMC peak", "LQR peak", "paper SMC", "paper LQR", "SMC < LQR"], rows))
    fit = tables["fit"]
    print(f"\nfitted latency {fit['latency_s'] * 1e3:.4g} ms (target reached: {fit['target_reached']})")
    print(f"wrote {args.out / 'tables.json'}, {args.out / 'report.md'} and {args.out / 'report.html'}")
    return EXIT_OK


def _run_view(args: argparse.Namespace, design: Design) -> int:
    from .viewer import write_scene_html  # lazy: starts a meshcat server

    theta = None if args.theta is None else np.radians(args.theta)
    pose = None if theta is not None else _pose_from_args(args, design)
    path = write_scene_html(design, args.out, theta_rad=theta, pose=pose)
    print(f"wrote {path}")
    return EXIT_OK
