"""The paper's jobs: ``rss6 model-error``, ``rss6 reproduce``, ``rss6 retune`` and ``rss6 loads``, each writing a
folder."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from rss6_pin.design import Design
from rss6_pin.tables import console_table

from .arguments import (
    EXIT_OK,
    LEGS,
    add_executor_arguments,
    add_output_folder,
    executor_from_args,
    finite_float,
    new_command,
    nonnegative_int,
    num,
    print_json,
)


def add_model_error_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "model-error", "bound the decoupled model's torque error F_i (Eq. 37) over a region",
        "Compare the decoupled model (Eqs. 20, 25-26; variants 'paper' and 'consistent') with the exact\n"
        "model over the paper's experiment region (envelope of the four trajectories of §5 with safety\n"
        "factors) and bound the torque error Δf = τ̂ − τ (Eq. 36) per joint, F_i = sup |Δf_i| (Eq. 37).\n"
        "Writes DIR/bounds.json (SI; one object per variant, a list when several are run), report.md,\n"
        "report.html, index.html and PNG figures, as one set.  --payload-range LO HI sets the payload\n"
        "range unknown to the controller (default 0..0.2 kg); --payload is refused here (it would be a\n"
        "payload the model knows).",
        payload_refused="is a payload the model knows; the model error is bounded over a payload range unknown to "
                        "the controller: use --payload-range LO HI",
        compiles=True,
    )
    add_output_folder(parser)
    parser.add_argument("--quick", action="store_true",
                        help="coarse sampling and refinement (under 30 s); the default is the full search")
    parser.add_argument("--variant", choices=("paper", "consistent", "exact", "both", "all"), default="both",
                        help="estimate(s) to bound: a decoupled variant, 'exact' (the exact model without the "
                             "payload), 'both' decoupled variants (default) or 'all' three")
    parser.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the random samples (default 0)")
    parser.add_argument(
        "--payload-range", nargs=2, type=finite_float, metavar=("LO", "HI"), default=None,
        help="payload mass range unknown to the controller [kg] (default 0 0.2)",
    )
    add_executor_arguments(parser)
    parser.set_defaults(func=_run_model_error)


def add_reproduce_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "reproduce", "reproduce the paper's Tables II-III on the exact plant (the main job)",
        "Simulate the paper's four tracking experiments (§5) with its LQR and SMC on the exact\n"
        "constrained dynamics under declared assumptions (sample time, the SMC's A and Φ, torque limit,\n"
        "latency, friction...: rss6_pin.sim.assumptions, printed at the top of the report), show how the\n"
        "SMC/LQR ranking moves with each, fit the loop latency to one published figure and predict the\n"
        "other 47, and put the stepper's d-q model in the loop.  Writes DIR/tables.json, report.md,\n"
        "report.html, PNG figures and runs/<case>_<trajectory>_<controller>_<plant>.npz.\n"
        "--design FILE.toml is the nominal machine the controllers know; --payload KG is a payload on it\n"
        "that the controllers do not know, and the cases' payloads (0, 0.2 kg) are added on top of it.",
        compiles=True,
    )
    _add_closed_loop_arguments(parser, "a smoke run: 3 %% of each period, a short sensitivity window and fit "
                               "(about a minute)")
    parser.set_defaults(func=_run_reproduce)


def _add_closed_loop_arguments(parser: argparse.ArgumentParser, quick_help: str) -> None:
    """``--out``, ``--quick``, ``--assumptions`` and the executor's: what the closed-loop jobs share."""
    add_output_folder(parser)
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--assumptions", type=Path, default=None, metavar="FILE.toml",
                        help="TOML file overriding declared assumptions (keys of rss6_pin.sim.assumptions.Assumptions)")
    add_executor_arguments(parser)


def add_retune_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "retune", "run the SMC retuned from a bounds file beside the paper's SMC",
        "The paper's four experiments on the exact plant under the declared assumptions with the paper's\n"
        "SMC (F = 1.6 N·m) and the SMCs whose F_i = bound_i + η come from BOUNDS (rss6 model-error's\n"
        "bounds.json, for this design; --variant all bounds every estimate): Φ held and scaled, the\n"
        "consistent and the exact estimate, and F over each experiment's own envelope (computed here).\n"
        "Every run carries its certificate max_t |Δf_i| / (F_i − η).  Writes DIR/tables.json, report.md,\n"
        "report.html, retune.png and runs/*.npz.",
        compiles=True,
    )
    parser.add_argument("--bounds", required=True, type=Path, metavar="BOUNDS.json",
                        help="the bounds file of rss6 model-error (for this design)")
    _add_closed_loop_arguments(parser, "a smoke run: 3 %% of each period, a coarse search")
    parser.set_defaults(func=_run_retune)


def add_loads_command(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    parser = new_command(
        subparsers, common, "loads", "joint loads along the paper's experiments, their peaks, the static worst case",
        "The loads at every joint (B_i, A_i, the motor bearing, the coupler's tension or compression) that\n"
        "realise the paper's four reference motions exactly (feed-forward, exact model), for cases I and II,\n"
        "and the static loads at home and their worst case over the experiments' pose box, for sizing.\n"
        "Writes DIR/histories.parquet, DIR/peaks.json, DIR/report.md, DIR/report.html and PNG figures.\n"
        "--design sets the manipulator; each case sets its own payload (--payload does not apply).",
        payload_refused="does not apply: each case sets its own payload (case I 0 kg, case II 0.2 kg); drop --payload",
        compiles=True,
    )
    add_output_folder(parser)
    parser.add_argument("--quick", action="store_true", help="41 samples per experiment, a short static search")
    parser.add_argument("--seed", type=nonnegative_int, default=0,
                        help="seed of the static search's random poses (default 0)")
    parser.set_defaults(func=_run_loads)


def _run_model_error(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.model_error import job as model_error  # lazy: heavy (Pinocchio models, SciPy, matplotlib)

    variants = {"both": model_error.VARIANTS, "all": model_error.ESTIMATES}.get(args.variant, (args.variant,))
    payload = args.payload_range or model_error.SafetyFactors().payload_mass_range_kg
    envelope = model_error.experiment_envelope()
    safety = model_error.SafetyFactors(payload_mass_range_kg=tuple(payload))
    settings = dataclasses.replace(
        model_error.QUICK if args.quick else model_error.FULL, variants=variants, seed=args.seed,
        region=model_error.default_region(safety, envelope),
        region_origin={"envelope": envelope.to_dict(), "safety": safety.to_dict()})
    summary = model_error.run_model_error(args.out, design, settings, executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    bounds = summary.bounds
    rows = [[str(i), *(num(b.F_per_joint_nm[i - 1], 4) for b in bounds)] for i in LEGS]
    print(console_table(["joint", *(f"F_i {b.variant} [N·m]" for b in bounds)], rows))
    print(f"\nwrote {args.out / 'bounds.json'}, {args.out / 'report.md'} and {args.out / 'report.html'}")
    return EXIT_OK


def _run_reproduce(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.reproduction import job as reproduction  # lazy: heavy

    settings = _reproduction_settings(args)
    # The controllers ignore Design.payload_mass, so --payload is a payload they do not know, under the cases'.
    summary = reproduction.run_reproduce(args.out, design, settings, executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK

    from rss6_pin.analysis.reproduction.experiments import PEAK_ERROR_UNITS
    from rss6_pin.analysis.reproduction.report import ranking_cells

    rows = [[r["case"], r["trajectory"], r["plant"], PEAK_ERROR_UNITS[r["trajectory"]][0], *ranking_cells(r),
             {True: "yes", False: "no", None: "—"}[r["smc_below_lqr"]]
             + (" (limit cycle)" if r["limit_cycles"] else "")] for r in summary.ranking]
    headers = ["case", "trajectory", "plant", "peak error unit", "paper SMC", "paper LQR", "SMC", "LQR",
               "SMC below LQR"]
    print(console_table(headers, rows))
    print(f"\nfitted latency {summary.fitted_latency_s * 1e3:.4g} ms (target reached: {summary.fit_target_reached})")
    fits = [r for r in summary.candidates[1:] if r["value"] is not None]
    print(console_table(["candidate", "fitted to", "value", "of 48 within 2x", "orderings kept"],
                        [[r["candidate"], r["target"], r["value_text"], str(r["score"]["within_2x"]),
                          f"{r['score']['orderings_kept']}/{r['score']['orderings']}"]
                         for r in sorted(fits, key=lambda r: -r["score"]["within_2x"])[:5]]))
    print(f"wrote {args.out / 'tables.json'}, {args.out / 'report.md'} and {args.out / 'report.html'}")
    return EXIT_OK


def _reproduction_settings(args: argparse.Namespace):
    """The reproduction's settings of ``--quick`` and ``--assumptions`` (reproduce, retune)."""
    from rss6_pin.analysis.reproduction import job as reproduction  # lazy: heavy
    from rss6_pin.sim.assumptions import Assumptions

    assumptions = Assumptions() if args.assumptions is None else Assumptions.from_toml(args.assumptions)
    return dataclasses.replace(reproduction.QUICK if args.quick else reproduction.FULL, assumptions=assumptions)


def _run_retune(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.reproduction import job as reproduction  # lazy: heavy
    from rss6_pin.analysis.reproduction.retune import load_declared_bounds

    bounds = load_declared_bounds(args.bounds, design)
    summary = reproduction.run_retune(args.out, bounds, design, _reproduction_settings(args),
                                      executor_from_args(args))
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    rows = [[f"{r['case']} {r['trajectory']}", r["tuning"], f"{r['F_max_nm']:.3f}", f"{r['peak_error']:.3g}",
             r["peak_error_unit"], f"{r['chatter_rms_nm']:.4f}", f"{r['certificate_ratio_max']:.3f}"]
            for r in summary.rows]
    print(console_table(["experiment", "SMC", "max F [N·m]", "peak error", "unit", "chatter Δτ rms [N·m]",
                         "max |Δf|/(F−η)"], rows))
    print(f"\nwrote {args.out / 'tables.json'}, {args.out / 'report.md'} and {args.out / 'report.html'}")
    return EXIT_OK


def _run_loads(args: argparse.Namespace, design: Design) -> int:
    from rss6_pin.analysis.executor import LOCAL
    from rss6_pin.analysis.loads import job as loads  # lazy: heavy (Pinocchio, pandas, matplotlib)

    settings = dataclasses.replace(loads.QUICK if args.quick else loads.FULL, seed=args.seed)
    summary = loads.run_loads(args.out, design, settings, LOCAL)
    if args.json:
        print_json(args, summary)
        return EXIT_OK
    header, rows = loads.peaks_rows(summary.record)
    print(console_table(header, rows))
    print(f"\nwrote {args.out / 'histories.parquet'}, {args.out / 'peaks.json'} and {args.out / 'report.md'}")
    return EXIT_OK
