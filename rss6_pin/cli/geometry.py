"""The geometry commands: ``rss6 ik``, ``rss6 fk`` and ``rss6 jacobian`` (Eqs. 3-6, 10-11), at one pose or over a file.

``ik`` and ``fk`` run one pose on the NumPy reference (``engine="numpy"``, the arrays passed as lists so that
the NumPy checks run): for a single pose they answer before Numba would have been imported.
``--input FILE --output FILE`` runs a command over every row of a CSV or Parquet table (:mod:`rss6_pin.cli.batch`).
"""

from __future__ import annotations

import argparse

import numpy as np

from rss6_pin.design import Design
from rss6_pin.kinematics.jacobian import jacobian, singularity_measures
from rss6_pin.kinematics.limits import MARGIN_LABELS, JointLimits, limits_at_pose
from rss6_pin.kinematics.position import closure_residual, forward_kinematics, gamma, inverse_kinematics
from rss6_pin.tables import console_table

from .arguments import (
    EXIT_OK,
    LEGS,
    MM,
    add_branch_argument,
    add_pose_arguments,
    design_json,
    design_line,
    finite_float,
    guess_from_args,
    new_command,
    num,
    pose_from_args,
    pose_json,
    pose_text,
    positive_float,
    print_json,
    reference,
)
from .batch import add_batch_arguments, run_batch

#: Why the geometry commands refuse ``--payload``.
KINEMATIC = "the kinematics do not depend on the payload; drop --payload"


def add_ik_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "ik", "inverse kinematics: motor angles θ_i and reachability Γ_i of a pose",
        "Inverse kinematics (Eqs. 3-6): the motor angles θ_i of the six legs for one platform pose,\n"
        "and the reachability Γ_i of Eq. (4) (the pose is reachable iff every Γ_i >= 0).",
        payload_refused=KINEMATIC,
    )
    add_pose_arguments(parser)
    add_branch_argument(parser)
    add_batch_arguments(parser, "poses")
    parser.set_defaults(func=_run_ik)


def add_fk_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "fk", "forward kinematics: platform pose from the six motor angles",
        "Forward kinematics by Newton iteration on the leg closures, from the home pose or a guess;\n"
        "prints the pose and the closure residual |B_i - A_i| - l2 of every leg.",
        payload_refused=KINEMATIC,
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument(
        "--theta", nargs=6, type=finite_float, default=None, metavar=("T1", "T2", "T3", "T4", "T5", "T6"),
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
    add_branch_argument(parser)
    add_batch_arguments(parser, "motor angles", source)
    parser.set_defaults(func=_run_fk)


def add_jacobian_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "jacobian", "velocity Jacobian J (θ̇ = J [v; ω]) and singularity measures",
        "The Jacobian J = J_q⁻¹ J_x of Eq. (11) at one pose: θ̇ = J ξ, where ξ = [v; ω] is the\n"
        "linear velocity of the platform origin [m/s] and the angular velocity [rad/s], both in the\n"
        "world frame, and θ̇ the motor rates [rad/s].  Also det J_q (type I), det J_x (type II) and\n"
        "the condition number of the homogeneous J = [J_v, J_ω / L] for a characteristic length L.",
        payload_refused=KINEMATIC,
    )
    add_pose_arguments(parser)
    add_batch_arguments(parser, "poses")
    parser.add_argument(
        "--length", dest="length_mm", type=positive_float, metavar="MM", default=None,
        help="characteristic length L of the condition number [mm] (default: platform radius r_p)",
    )
    parser.set_defaults(func=_run_jacobian)


def _run_ik(args: argparse.Namespace, design: Design) -> int:
    if args.input is not None:
        return run_batch(args, design, "ik")
    position, rotation = pose_from_args(args, design)
    gammas = gamma(design, *reference(position, rotation))
    theta = inverse_kinematics(design, *reference(position, rotation), branch=args.branch, engine="numpy")
    limits = limits_at_pose(design, JointLimits(), position, rotation, theta)
    if args.json:
        print_json(args, {
            "design": design_json(args, design),
            **pose_json(design, position, rotation),
            "branch": args.branch,
            "theta_rad": theta.tolist(),
            "theta_deg": np.degrees(theta).tolist(),
            "gamma_m2": gammas.tolist(),
            "joint_tilt_a_rad": limits.tilt_a_rad.tolist(),
            "joint_tilt_b_rad": limits.tilt_b_rad.tolist(),
            "limit_margins": limits.margins._asdict(),
            "admissible": limits.admissible,
        })
        return EXIT_OK
    rows = [[str(i), num(np.degrees(t), 6), num(g / MM**2, 3), num(np.degrees(a), 2), num(np.degrees(b), 2)]
            for i, t, g, a, b in zip(LEGS, theta, gammas, limits.tilt_a_rad, limits.tilt_b_rad, strict=True)]
    _print_header(args, design, position, rotation)
    print(console_table(["leg", "θ_i [deg]", "Γ_i [mm²]", "tilt at A_i [deg]", "tilt at B_i [deg]"], rows))
    print(f"\nelbow branch δ = {args.branch:+d}; reachable: every Γ_i >= 0")
    print()
    print(console_table(["limit (the declared defaults)", "margin", "unit", "holds"],
                        [[label, num(getattr(limits.margins, name) * factor, 2), unit,
                          "yes" if getattr(limits.margins, name) > 0 else "NO"]
                         for name, label, unit, factor in MARGIN_LABELS]))
    print(f"\nadmissible: {'yes, every margin > 0' if limits.admissible else 'no, a limit is violated'} "
          "(rss6_pin.kinematics.limits.JointLimits; the paper gives none of these values)")
    return EXIT_OK


def _run_fk(args: argparse.Namespace, design: Design) -> int:
    if args.input is not None:
        return run_batch(args, design, "fk")
    theta = np.radians(args.theta)
    position, rotation = forward_kinematics(design, *reference(theta), guess=guess_from_args(args, design),
                                            branch=args.branch, engine="numpy")
    residual = closure_residual(design, *reference(theta, position, rotation))
    worst = float(np.max(np.abs(residual)))
    if args.json:
        print_json(args, {
            "design": design_json(args, design),
            "branch": args.branch,
            "theta_rad": theta.tolist(),
            "theta_deg": list(args.theta),
            **pose_json(design, position, rotation),
            "closure_residual_m": residual.tolist(),
            "max_closure_residual_m": worst,
        })
        return EXIT_OK
    rows = [[str(i), num(t, 6), f"{r:.3e}"] for i, t, r in zip(LEGS, args.theta, residual, strict=True)]
    _print_header(args, design, position, rotation)
    print(console_table(["leg", "θ_i [deg]", "|B_i - A_i| - l2 [m]"], rows))
    print(f"\nmax closure residual: {worst:.3e} m (elbow branch δ = {args.branch:+d})")
    return EXIT_OK


def _print_header(args: argparse.Namespace, design: Design, position: np.ndarray, rotation: np.ndarray) -> None:
    """The console output's opening: the design, then the pose (mm, degrees), each followed by a blank line."""
    print(design_line(args, design))
    print()
    print(pose_text(design, position, rotation))
    print()


_TWIST_COLUMNS = ("v_x [m/s]", "v_y [m/s]", "v_z [m/s]", "ω_x [rad/s]", "ω_y [rad/s]", "ω_z [rad/s]")


def _run_jacobian(args: argparse.Namespace, design: Design) -> int:
    if args.input is not None:
        return run_batch(args, design, "jacobian")
    position, rotation = pose_from_args(args, design)
    jac = jacobian(design, position, rotation)
    length_m = None if args.length_mm is None else args.length_mm * MM
    measures = singularity_measures(design, position, rotation, length_m=length_m)
    if args.json:
        print_json(args, {
            "design": design_json(args, design),
            **pose_json(design, position, rotation),
            "jacobian": jac.tolist(),
            "jacobian_rows": [f"theta_dot_{i} [rad/s]" for i in LEGS],
            "jacobian_columns": [c.replace("ω", "omega") for c in _TWIST_COLUMNS],
            "jacobian_frame": "world",
            "det_jq_m12": measures.det_jq,
            "det_jx_m9": measures.det_jx,
            "condition_number": measures.condition,
            "characteristic_length_m": measures.length_m,
        })
        return EXIT_OK
    _print_header(args, design, position, rotation)
    print("J = J_q⁻¹ J_x (Eq. 11): θ̇ = J [v; ω], v and ω of the platform in the world frame;")
    print("row i is the rate θ̇_i [rad/s] of leg i; entries in rad/m (v columns) and rad/rad (ω columns)")
    print()
    rows = [[f"θ̇_{i}", *(num(v, 5) for v in row)] for i, row in zip(LEGS, jac, strict=True)]
    print(console_table(["", *_TWIST_COLUMNS], rows))
    print()
    print(f"det J_q = {measures.det_jq:.6e} m¹²  (type I: zero when an input link and its coupler align)")
    print(f"det J_x = {measures.det_jx:.6e} m⁹   (type II: zero when the platform gains a freedom)")
    print(f"cond [J_v, J_ω / L] = {measures.condition:.6g}  with L = {measures.length_m / MM:g} mm")
    return EXIT_OK
