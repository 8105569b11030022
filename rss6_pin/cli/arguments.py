"""What the ``rss6`` commands share: argument types, the common and pose options, the executor's options, and
the text and JSON forms of poses and designs.

The command line speaks mm and degrees (:data:`MM` converts); ``--json`` output is SI (m, rad, m²) with degrees
beside the radians, each key naming its unit.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import OutputError
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy, rpy_from_matrix, zyz
from rss6_pin.tables import console_table

PROG = "rss6"

#: Exit codes of :func:`rss6_pin.cli.app.main`.
EXIT_OK = 0
EXIT_IO_ERROR = 1
EXIT_ERROR = 2

MM = 1e-3  # [m] per mm
LEGS = range(1, 7)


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


def float_in(low: float, high: float, unit: str, reason: str):
    """The argument type of a finite number in [low, high] (in ``unit``, the user's), refused with the range and
    ``reason``."""
    def parse(text: str) -> float:
        value = finite_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text} {unit} is outside [{low:g}, {high:g}] {unit}: {reason}")
        return value
    parse.__name__ = f"number in [{low:g}, {high:g}] {unit}"
    return parse


def nonnegative_int(text: str) -> int:
    """An integer >= 0 (a seed)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; it must be an integer >= 0")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (a count)."""
    value = nonnegative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= 1")
    return value


def port_number(text: str) -> int:
    """A TCP port, 0 (any free port) to 65535."""
    value = nonnegative_int(text)
    if value > 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port; it must be an integer from 0 to 65535")
    return value


def existing_file(text: str) -> Path:
    """An existing file (a design TOML, a sweep config, a run's table: its content is checked where it is read)."""
    path = Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not an existing file")
    return path


def _utf8_path(text: str) -> Path:
    """``text`` as a path, refused where it is not valid UTF-8 (the reports, the manifest and ``--json`` name it)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not valid UTF-8: the reports and JSON files name it; choose a UTF-8 name") from exc
    return Path(text)


def output_folder(text: str) -> Path:
    """An output folder's path (the job checks the folder itself before any work): valid UTF-8."""
    return _utf8_path(text)


def add_output_folder(parser: argparse.ArgumentParser, help: str = "output folder (created if missing)") -> None:
    """A job's ``--out DIR`` (:func:`output_folder`)."""
    parser.add_argument("--out", required=True, type=output_folder, metavar="DIR", help=help)


def output_file(text: str) -> Path:
    """A file path whose directory exists and that is not a file of a job's output set (created or replaced)."""
    from rss6_pin.files import check_output_file

    path = _utf8_path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file name")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(f"the directory of {text!r} does not exist")
    if not os.access(path.resolve().parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text!r} cannot be written (permission denied)")
    try:
        return check_output_file(path)
    except OutputError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} {exc.rule}") from None


# ----------------------------------------------------------------------------- parser
def common_options() -> argparse.ArgumentParser:
    """Options every subcommand takes (a parent parser, see :func:`new_command`)."""
    common = Parser(add_help=False)
    group = common.add_argument_group("design")
    group.add_argument(
        "--design", dest="design_file", metavar="FILE.toml", type=existing_file, default=None,
        help="design file written by Design.to_toml (default: the paper's Table I design)",
    )
    group.add_argument(
        "--payload", dest="payload_kg", metavar="KG", type=nonnegative_float, default=None,
        help="point-mass payload at the platform origin [kg], overrides the design's payload_mass",
    )
    common.add_argument(
        "--json", action="store_true",
        help="machine-readable output: one JSON object on stdout, the command's summary record (SI units named "
             "in the keys, plus degrees; the files written) and nothing else; errors as one JSON "
             'object on stderr ({"error", "field", "value", "rule", "message"})',
    )
    return common


class UsageError(Exception):
    """argparse refused the command line (raised by :class:`Parser` instead of exiting)."""

    def __init__(self, parser: argparse.ArgumentParser, message: str) -> None:
        self.parser, self.message = parser, message
        super().__init__(message)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors reach :func:`main` (which prints them as text or JSON)."""

    def error(self, message: str):
        raise UsageError(self, message)


def new_command(
    subparsers: argparse._SubParsersAction,
    common: argparse.ArgumentParser,
    name: str,
    summary: str,
    description: str | None = None,
    payload_refused: str | None = None,
    compiles: bool = False,
) -> argparse.ArgumentParser:
    """Register subcommand ``name`` with a one-line ``summary`` for ``rss6 --help``.

    ``payload_refused`` is the reason the command cannot use ``--payload`` (refused before any work), or None;
    ``compiles`` marks a job that runs the compiled kernels (its first run says that they compile).
    """
    parser = subparsers.add_parser(
        name, parents=[common], help=summary, description=description or summary,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.set_defaults(command_name=name, payload_refused=payload_refused, compiles=compiles)
    return parser


def add_pose_arguments(parser: argparse.ArgumentParser) -> None:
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


def add_branch_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--branch", type=int, choices=(-1, 1), default=-1,
        help="elbow branch δ of Eq. (5) for every leg; -1 (default) has θ = 0 at home",
    )


def add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS``: where a job's tasks run (:func:`executor_from_args`)."""
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="local processes (default: all cores)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run the tasks on a Dask distributed scheduler (tcp://host:8786) instead")
    parser.add_argument("--worker-timeout", type=positive_float, default=None, metavar="SECONDS",
                        help="with --scheduler: how long to wait for a first worker and then for each finished "
                             "task before stopping (default 300)")


def executor_from_args(args: argparse.Namespace):
    """The :class:`~rss6_pin.analysis.executor.Executor` of ``--workers``, ``--scheduler`` and ``--worker-timeout``,
    with progress."""
    from rss6_pin.analysis.executor import WORKER_TIMEOUT_S, Executor  # lazy: tqdm and the pools only for the jobs

    timeout = WORKER_TIMEOUT_S if args.worker_timeout is None else args.worker_timeout
    return Executor(workers=args.workers, scheduler=args.scheduler, progress=True, worker_timeout_s=timeout)


# ----------------------------------------------------------------------------- poses
def reference(*arrays: np.ndarray) -> tuple[list, ...]:
    """``arrays`` as nested lists: plain sequences take the kinematics' NumPy checks, which need no Numba.

    With ``engine="numpy"`` this keeps a single-pose command from importing Numba (about 1.5 s) for
    microseconds of work.
    """
    return tuple(np.asarray(a).tolist() for a in arrays)


def rotation_from_args(args: argparse.Namespace) -> np.ndarray:
    if getattr(args, "zyz", None) is not None:
        return zyz(*np.radians(args.zyz))
    return rpy(*np.radians(args.rpy if args.rpy is not None else (0.0, 0.0, 0.0)))


def pose_from_args(args: argparse.Namespace, design: Design) -> tuple[np.ndarray, np.ndarray]:
    """Position [m] and rotation (platform to world) from ``--position/--offset``, ``--rpy/--zyz``."""
    home, _ = home_pose(design)
    if args.position is not None:
        position = np.asarray(args.position) * MM
    elif args.offset is not None:
        position = home + np.asarray(args.offset) * MM
    else:
        position = home
    return position, rotation_from_args(args)


def guess_from_args(args: argparse.Namespace, design: Design) -> tuple[list, list]:
    """FK's start pose from ``--guess-offset`` and ``--guess-rpy`` (default: home), as lists (:func:`reference`)."""
    home, rotation = home_pose(design)
    if args.guess_offset is not None or args.guess_rpy is not None:
        offset = np.asarray(args.guess_offset if args.guess_offset is not None else (0.0, 0.0, 0.0))
        angles = np.radians(args.guess_rpy if args.guess_rpy is not None else (0.0, 0.0, 0.0))
        home, rotation = home + offset * MM, rpy(*angles)
    return reference(home, rotation)


def pose_json(design: Design, position: np.ndarray, rotation: np.ndarray) -> dict:
    angles = rpy_from_matrix(rotation)
    return {
        "position_m": position.tolist(),
        "offset_from_home_m": (position - home_pose(design)[0]).tolist(),
        "rotation": rotation.tolist(),
        "rpy_rad": angles.tolist(),
        "rpy_deg": np.degrees(angles).tolist(),
    }


def design_json(args: argparse.Namespace, design: Design) -> dict:
    return {
        "file": None if args.design_file is None else str(args.design_file),
        "payload_mass_kg": design.payload_mass,
        "z_home_m": design.z_home,
    }


def print_json(args: argparse.Namespace, obj: object) -> None:
    """Print ``obj`` (a dict or a record) as the command's one strict JSON object, on the real stdout.

    While a command runs with ``--json``, :func:`rss6_pin.cli.app.main` sends everything else printed to
    stdout to stderr; ``args.json_out`` is the stdout the JSON goes to.
    """
    from rss6_pin.records import as_dict, to_json

    print(to_json({"command": args.command_name, **as_dict(obj)}), file=getattr(args, "json_out", sys.stdout))


# ----------------------------------------------------------------------------- text output
def num(value: float, decimals: int) -> str:
    """Fixed-point text without a '-0.000'."""
    return f"{round(float(value), decimals) + 0.0:.{decimals}f}"


def design_line(args: argparse.Namespace, design: Design) -> str:
    source = "paper (Table I)" if args.design_file is None else str(args.design_file)
    return f"design: {source}, payload {design.payload_mass:g} kg"


def pose_text(design: Design, position: np.ndarray, rotation: np.ndarray) -> str:
    offset = position - home_pose(design)[0]
    angles = np.degrees(rpy_from_matrix(rotation))
    rows = [
        ["position [mm]", *(num(v / MM, 3) for v in position)],
        ["offset from home [mm]", *(num(v / MM, 3) for v in offset)],
    ]
    text = console_table(["pose (world frame)", "x", "y", "z"], rows)
    text += "\n\n" + console_table(
        ["orientation", "roll", "pitch", "yaw"], [["R = Rz(yaw) Ry(pitch) Rx(roll) [deg]",
                                                 *(num(a, 6) for a in angles)]]
    )
    return text
