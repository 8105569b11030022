"""Tables, figures and the report of the paper reproduction (``rss6 reproduce``).

:func:`write_outputs` turns the summaries of :func:`rss6_pin.analysis.reproduce.run_experiment`
into ``tables.json``, ``report.md``, ``report.html`` and PNG figures like the paper's Figs. 9-16.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..files import write_file_set
from ..paper import TABLES as PAPER_TABLES
from .experiments import CASES, FIT_TARGET, TRAJECTORIES, find_run
from .figures import new_figure, png_bytes
from .report import Report

METRICS = {
    "translation": ["max_x_m", "max_y_m", "min_x_m", "min_y_m", "mse_x", "mse_y"],
    "orientation": ["max_phi_deg", "max_theta_deg", "min_phi_deg", "min_theta_deg", "mse_phi", "mse_theta"],
}


def _fmt(value: float | None) -> str:
    return "—" if value is None else f"{value:.4g}"


def _metric(run: dict | None, which: str, name: str) -> float | None:
    return None if run is None else run[which][name]


def tables_json(runs: list[dict], context: dict) -> dict:
    """The machine-readable result: every run with its estimated, true and paper metrics."""
    entries = []
    for run in runs:
        entry = {k: v for k, v in run.items() if k != "series"}
        paper = PAPER_TABLES.get((run["case"], run["trajectory"], run["controller"]))
        if paper is not None:
            entry["paper"] = paper
        entries.append(entry)
    residuals = [r["closure_residual_max_m"] for r in runs if "closure_residual_max_m" in r]
    return {"runs": entries, "closure_residual_max_m": max(residuals) if residuals else None, **context}


def _error_figure(runs: list[dict], case: str, kind: str, plant: str) -> bytes | None:
    """Joint errors and estimated platform errors over time, LQR beside SMC (the paper's Figs. 9-16)."""
    pair = [find_run(runs, case, kind, c, plant) for c in ("LQR", "SMC")]
    if any(run is None for run in pair):
        return None
    fig = new_figure((11, 6.5))
    axes = fig.subplots(2, 2, sharex=True)
    for col, (run, label) in enumerate(zip(pair, ("LQR", "SMC"), strict=True)):
        series = run["series"]
        t = np.asarray(series["time_s"])
        axes[0, col].plot(t, np.asarray(series["joint_error_deg"]), lw=0.8)
        axes[0, col].set_title(f"({'ab'[col]}) {label}: input-link angle errors")
        axes[0, col].set_ylabel("θ − θ_d [deg]")
        est = np.asarray(series["estimated_error"])
        if kind == "translation":
            axes[1, col].plot(t, 1e3 * est[:, 0], label="x")
            axes[1, col].plot(t, 1e3 * est[:, 1], label="y")
            axes[1, col].set_ylabel("estimated error [mm]")
        else:
            axes[1, col].plot(t, np.degrees(est[:, 3]), label="φ (about x)")
            axes[1, col].plot(t, np.degrees(est[:, 4]), label="θ (about y)")
            axes[1, col].set_ylabel("estimated error [deg]")
        axes[1, col].set_xlabel("t [s]")
        axes[1, col].legend(loc="upper right")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.suptitle(f"Case {case}, {kind}, {plant} plant (Eq. 40 from encoder errors)")
    return png_bytes(fig)


def _retune_figure(runs: list[dict], plant: str) -> bytes | None:
    rows = [(case, kind) for case in CASES for kind in TRAJECTORIES]
    pairs = [(find_run(runs, c, k, "SMC", plant), find_run(runs, c, k, "SMC-retuned", plant)) for c, k in rows]
    if any(a is None or b is None for a, b in pairs):
        return None
    fig = new_figure((13, 4))
    axes = fig.subplots(1, 3)
    labels = [f"{c}\n{k[:5]}." for c, k in rows]
    x = np.arange(len(rows))
    for ax, key, title in zip(
        axes,
        ("mse", "torque_variation_nm_per_s", "peak_torque_nm"),
        ("tracking: MSE of the true error (x or φ)", "chattering: torque variation [N·m/s]", "peak torque [N·m]"),
        strict=True,
    ):
        values = []
        for a, b in pairs:
            if key == "mse":
                name = "mse_x" if "mse_x" in a["true"] else "mse_phi"
                values.append((a["true"][name], b["true"][name]))
            else:
                values.append((a[key], b[key]))
        values = np.array(values)
        ax.bar(x - 0.2, values[:, 0], 0.4, label="SMC, F = 1.6 (paper)")
        ax.bar(x + 0.2, values[:, 1], 0.4, label="SMC, F from the bound")
        ax.set_xticks(x, labels)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    return png_bytes(fig)


def _side_by_side(report: Report, runs: list[dict], case: str, plants: list[str]) -> None:
    table_name = {"I": "Table II", "II": "Table III"}[case]
    for kind in TRAJECTORIES:
        header = ["metric", "paper SMC", "paper LQR"]
        for plant in plants:
            header += [f"{plant} SMC", f"{plant} LQR"]
        header += ["true SMC", "true LQR"]
        rows = []
        for name in METRICS[kind]:
            row = [name, _fmt(PAPER_TABLES[(case, kind, "SMC")][name]), _fmt(PAPER_TABLES[(case, kind, "LQR")][name])]
            for plant in plants:
                row += [_fmt(_metric(find_run(runs, case, kind, c, plant), "estimated", name)) for c in ("SMC", "LQR")]
            row += [_fmt(_metric(find_run(runs, case, kind, c, plants[-1]), "true", name)) for c in ("SMC", "LQR")]
            rows.append(row)
        report.table(header, rows, f"{table_name}, {kind}: paper beside simulation (estimated by Eq. 40; "
                                   f"'true' = simulated pose, {plants[-1]} plant)")


def write_outputs(out: Path, runs: list[dict], context: dict) -> dict:
    """Write tables.json, report.md/.html and the figures into ``out`` as one set; returns the tables dict."""
    tables = tables_json(runs, context)
    figures: dict[str, bytes] = {}
    plants = sorted({r["plant"] for r in runs}, key=["ideal", "fitted"].index)
    report = Report("rss6-pin: the paper's experiments on the exact plant")
    report.paragraph(context["summary"])
    for note in context.get("notes", []):
        report.paragraph(note)
    for case in CASES:
        report.heading(f"Case {case} ({'no load' if case == 'I' else '0.2 kg payload'})")
        _side_by_side(report, runs, case, plants)
        for kind in TRAJECTORIES:
            for plant in plants:
                name = f"errors_case{case}_{kind}_{plant}.png"
                if (png := _error_figure(runs, case, kind, plant)) is not None:
                    figures[name] = png
                    report.figure(name, f"Case {case}, {kind}, {plant} plant: joint errors (top) and "
                                        "estimated platform errors (bottom), LQR left, SMC right")
    fit = context.get("fit")
    if fit:
        report.heading("Fitting one figure, predicting fifteen")
        report.paragraph(fit["text"])
        rows = [[f"{c} {k} {ctl}", m, _fmt(p), _fmt(s), _fmt(s / p if s is not None and p else None)]
                for (c, k, ctl, m, p, s) in fit["predictions"]]
        report.table(["run", "metric", "paper", "simulated (fitted plant)", "ratio"], rows,
                     f"The fitted figure is {' '.join(FIT_TARGET)}; the other fifteen MSE figures are predictions")
    if context.get("retune"):
        report.heading("The retuned SMC: F from the computed bound")
        report.paragraph(context["retune"]["text"])
        for plant in plants:
            name = f"retuned_smc_{plant}.png"
            if (png := _retune_figure(runs, plant)) is not None:
                figures[name] = png
                report.figure(name, f"Paper SMC (F = 1.6) against the retuned SMC, {plant} plant")
    if context.get("feasible_frequency"):
        report.heading("How fast can the trajectories run?")
        report.paragraph(context["feasible_frequency_text"])
        rows = [[f["trajectory"], f"{f['payload_kg']:g}", f"{f['omega_max_rad_s']:.3g}",
                 f"{f['omega_max_rad_s'] / np.pi:.3g} π", f"{f['paper_omega_rad_s'] / np.pi:.3g} π"]
                for f in context["feasible_frequency"]]
        report.table(["trajectory", "payload [kg]", "ω_max [rad/s]", "ω_max", "paper's ω"], rows,
                     "Highest frequency whose exact feed-forward torque stays within the torque limit")
    write_file_set(out, {"tables.json": json.dumps(tables, indent=2) + "\n", **figures, **report.files()})
    return tables
