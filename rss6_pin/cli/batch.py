"""Batch geometry: ``rss6 ik | fk | jacobian --input FILE --output FILE`` over a CSV or Parquet table.

The table speaks the command line's units, with the unit in every column's name: poses are
``x_mm, y_mm, z_mm`` (the platform origin in the world frame) and ``roll_deg, pitch_deg, yaw_deg``
(R = Rz(yaw) Ry(pitch) Rx(roll)); motor angles are ``theta1_deg .. theta6_deg``.  The output holds the
input's columns (one named as a result is kept as ``input_<name>``), the results, and per row a ``status``
(``ok``, ``unreachable`` or ``failed``) and its ``reason``: a pose that a leg cannot reach, or angles whose
iteration does not close, marks its row and the batch goes on.
"""

from __future__ import annotations

import argparse
import io
from collections.abc import Callable
from pathlib import Path

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, Rss6Error, UnreachablePoseError
from rss6_pin.files import write_bytes_atomic

from .arguments import EXIT_OK, LEGS, MM, guess_from_args, output_file, print_json, reference

#: The columns of a pose and of the six motor angles.
POSE_COLUMNS = ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg")
THETA_COLUMNS = tuple(f"theta{i}_deg" for i in LEGS)
#: The columns of row i of J (θ̇_i per component of the twist [v; ω]).
TWIST_UNITS = ("vx_rad_per_m", "vy_rad_per_m", "vz_rad_per_m", "wx_rad_per_rad", "wy_rad_per_rad", "wz_rad_per_rad")
#: The table formats, by file suffix.
FORMATS = (".csv", ".parquet")


def add_batch_arguments(parser: argparse.ArgumentParser, what: str, inputs=None) -> None:
    """``--input FILE`` and ``--output FILE``: run the command over every row of a table of ``what``.

    ``inputs`` is the group ``--input`` joins (a required mutually exclusive group of the single form's option).
    """
    batch = parser.add_argument_group("batch (a table in place of one pose)")
    (batch if inputs is None else inputs).add_argument("--input", type=_table_file, default=None, metavar="FILE",
                       help=f"CSV or Parquet table of {what}, units in the column names (see rss6_pin.cli.batch)")
    batch.add_argument("--output", type=_output_table, default=None, metavar="FILE",
                       help="CSV or Parquet table to write: the input's columns, the results, status and reason")


def _table_file(text: str) -> Path:
    path = Path(text)
    if path.suffix.lower() not in FORMATS:
        raise argparse.ArgumentTypeError(f"{text!r} must end in .csv or .parquet")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not an existing file")
    return path


def _output_table(text: str) -> Path:
    if Path(text).suffix.lower() not in FORMATS:
        raise argparse.ArgumentTypeError(f"{text!r} must end in .csv or .parquet")
    return output_file(text)


def run_batch(args: argparse.Namespace, design: Design, command: str) -> int:
    """Run ``command`` (ik, fk or jacobian) over every row of ``args.input`` into ``args.output``."""
    single = [f"--{k}" for k in ("position", "offset", "rpy", "zyz", "theta") if getattr(args, k, None) is not None]
    if single:
        raise InvalidInputError(single[0], "with --input", "a batch reads its poses or angles from the file")
    if args.output is None:
        raise InvalidInputError("--output", None, "a batch (--input FILE) needs --output FILE.csv or FILE.parquet")
    columns = THETA_COLUMNS if command == "fk" else POSE_COLUMNS
    table = _read(args.input, columns)
    solve = {"ik": _ik_row, "fk": _fk_row, "jacobian": _jacobian_row}[command]
    results = [_row(solve, design, args, values) for values in table[list(columns)].to_numpy(dtype=float)]
    frame = _frame(table, results)
    write_bytes_atomic(args.output, _encoded(frame, args.output))
    counts = {status: int((frame["status"] == status).sum()) for status in ("ok", "unreachable", "failed")}
    summary = {"input": str(args.input), "output": str(args.output), "rows": len(frame), **counts,
               "columns": list(frame.columns)}
    if args.json:
        print_json(args, summary)
    else:
        print(f"wrote {args.output}: {len(frame)} rows, {counts['ok']} ok, {counts['unreachable']} unreachable, "
              f"{counts['failed']} failed (see its status and reason columns)")
    return EXIT_OK


def _read(path: Path, columns: tuple[str, ...]):
    import pandas as pd  # lazy: only a batch reads tables

    try:
        table = pd.read_csv(path) if path.suffix.lower() == ".csv" else pd.read_parquet(path)
    except (ValueError, OSError, ImportError) as exc:
        raise InvalidInputError("--input", str(path), f"cannot be read as a table: {exc}") from exc
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise InvalidInputError("--input", str(path), f"needs the columns {', '.join(columns)}; "
                                f"missing {', '.join(missing)}")
    try:
        table[list(columns)].to_numpy(dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError("--input", str(path), f"columns {', '.join(columns)} must hold numbers") from exc
    return table


def _row(solve: Callable, design: Design, args: argparse.Namespace, values: np.ndarray) -> dict:
    """The results of one row, with its status and reason."""
    if not np.all(np.isfinite(values)):
        return {"status": "failed", "reason": "a value of the row is missing or not a finite number"}
    try:
        return {**solve(design, args, values), "status": "ok", "reason": ""}
    except UnreachablePoseError as exc:
        return {"status": "unreachable", "reason": str(exc)}
    except Rss6Error as exc:
        return {"status": "failed", "reason": str(exc)}


def _pose(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from rss6_pin.kinematics.rotations import rpy

    return values[:3] * MM, rpy(*np.radians(values[3:]))


def _ik_row(design: Design, args: argparse.Namespace, values: np.ndarray) -> dict:
    from rss6_pin.kinematics.limits import MARGIN_LABELS, JointLimits, limits_at_pose
    from rss6_pin.kinematics.position import gamma, inverse_kinematics

    position, rotation = _pose(values)
    pose = reference(position, rotation)
    gammas = gamma(design, *pose)
    theta = inverse_kinematics(design, *pose, branch=args.branch, engine="numpy")
    limits = limits_at_pose(design, JointLimits(), position, rotation, theta)
    return {**{f"theta{i}_deg": float(np.degrees(t)) for i, t in zip(LEGS, theta, strict=True)},
            **{f"gamma{i}_mm2": float(g / MM**2) for i, g in zip(LEGS, gammas, strict=True)},
            **{f"margin_{name.rsplit('_', 1)[0]}_{unit}": float(getattr(limits.margins, name) * factor)
               for name, _, unit, factor in MARGIN_LABELS},
            "admissible": limits.admissible}


def _fk_row(design: Design, args: argparse.Namespace, values: np.ndarray) -> dict:
    from rss6_pin.kinematics.position import closure_residual, forward_kinematics
    from rss6_pin.kinematics.rotations import rpy_from_matrix

    theta = np.radians(values)
    position, rotation = forward_kinematics(design, *reference(theta), guess=guess_from_args(args, design),
                                            branch=args.branch, engine="numpy")
    residual = closure_residual(design, *reference(theta, position, rotation))
    pose = np.concatenate([position / MM, np.degrees(rpy_from_matrix(rotation))])
    return {**{name: float(v) for name, v in zip(POSE_COLUMNS, pose, strict=True)},
            "max_closure_residual_mm": float(np.max(np.abs(residual)) / MM)}


def _jacobian_row(design: Design, args: argparse.Namespace, values: np.ndarray) -> dict:
    from rss6_pin.kinematics.jacobian import jacobian, singularity_measures

    position, rotation = _pose(values)
    jac = jacobian(design, position, rotation)
    measures = singularity_measures(design, position, rotation,
                                    length_m=None if args.length_mm is None else args.length_mm * MM)
    return {**{f"j{i}_{unit}": float(jac[i - 1, k]) for i in LEGS for k, unit in enumerate(TWIST_UNITS)},
            "det_jq_m12": measures.det_jq, "det_jx_m9": measures.det_jx, "condition_number": measures.condition}


def _frame(table, results: list[dict]):
    import pandas as pd

    names = list(dict.fromkeys(k for r in results for k in r if k not in ("status", "reason")))
    out = table.rename(columns={c: f"input_{c}" for c in table.columns if c in {*names, "status", "reason"}})
    for name in names:
        out[name] = [r.get(name, np.nan) for r in results]
    out["status"] = [r["status"] for r in results]
    out["reason"] = [r["reason"] for r in results]
    return pd.DataFrame(out)


def _encoded(frame, path: Path) -> bytes:
    if path.suffix.lower() == ".csv":
        return frame.to_csv(index=False).encode("utf-8")
    buffer = io.BytesIO()
    frame.to_parquet(buffer, index=False, engine="pyarrow")
    return buffer.getvalue()
