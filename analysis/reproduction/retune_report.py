"""What the bound buys: the retuned SMCs' records, their table, figure and sentences in the reproduction's report.

:func:`retune_rows` turns the SMC runs of a plant into typed records (``tables.json`` → ``retune``): the tuning, F
and Φ per joint, where the bound was computed, the Eq. (40) peak and MSEs, the torque and chatter figures and the
certificate (:func:`~rss6_pin.analysis.reproduction.retune.certificate`).  :func:`retune_section` writes the
report's section; :func:`retune_figure` draws F against chatter against tracking, one panel per experiment.
"""

from __future__ import annotations

import math

from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.analysis.report import Report

from .experiments import CASES, METRICS, PEAK_ERROR_UNITS, TRAJECTORIES, RunResult, peak_error
from .retune import BREAK_PAYLOAD_KG

#: The tunings in the order the tables show them.
ORDER = ("paper", "bound-held", "bound-scaled", "envelope-held", "consistent-held", "exact-held")


def _tracking(run: RunResult) -> tuple[float, float]:
    """(peak error, the larger MSE) of the Eq. (40) estimate, in the designer's units: mm and mm² for a
    translation, degrees and deg·rad for an orientation."""
    names = METRICS[run.trajectory]
    mse = max(run.metric(names[4]), run.metric(names[5]))
    factor = PEAK_ERROR_UNITS[run.trajectory][1]
    return peak_error(run) * factor, mse * factor ** 2


def retune_rows(runs: list[RunResult], plant: str) -> list[dict]:
    """One record per finished SMC run of ``plant`` (the paper's and the retuned), experiments in order."""
    rows = []
    for case in CASES:
        for kind in TRAJECTORIES:
            chosen = [r for r in runs if r.plant == plant and r.case == case and r.trajectory == kind
                      and r.smc is not None and r.finished]
            for run in sorted(chosen, key=lambda r: ORDER.index(r.smc["tuning"])):
                peak, mse = _tracking(run)
                smc, cert = run.smc, run.smc["certificate"]
                rows.append({
                    "case": case, "trajectory": kind, "plant": plant, "tuning": smc["tuning"],
                    "estimate": smc["estimate"], "boundary_layer": smc["boundary_layer"],
                    "bound_region": smc["bound_region"], "unknown_payload_kg": smc["unknown_payload_kg"],
                    "switching_gain_nm": smc["switching_gain_nm"], "F_max_nm": max(smc["switching_gain_nm"]),
                    "boundary_layer_rad_s": smc["boundary_layer_rad_s"],
                    "peak_error": peak, "mse": mse,
                    "peak_error_unit": PEAK_ERROR_UNITS[kind][0],
                    "mse_unit": "mm^2" if kind == "translation" else "deg*rad",
                    "torque_rms_nm": run.torque_rms_nm, "peak_torque_nm": run.peak_torque_nm,
                    "time_at_limit_share": run.time_at_limit_share, "chatter_rms_nm": run.chatter_rms_nm,
                    "chatter_share_above_50hz": run.chatter_share_above_50hz,
                    "certificate_ratio": cert["ratio"], "certificate_ratio_max": cert["ratio_max"],
                    "max_delta_f_nm": cert["max_delta_f_nm"], "within_guarantee": cert["within_guarantee"],
                })
    return rows


def retune_figure(rows: list[dict]) -> bytes:
    """F against chatter against tracking: per experiment, each SMC at (chatter rms Δτ, peak error), its marker
    size growing with max F_i, a cross where its certificate fails."""
    fig = new_figure((10.0, 7.5))
    axes = fig.subplots(2, 2)
    for ax, (case, kind) in zip(axes.ravel(), [(c, k) for c in CASES for k in TRAJECTORIES], strict=True):
        chosen = [r for r in rows if r["case"] == case and r["trajectory"] == kind and r["unknown_payload_kg"]
                  <= 0.2 + 1e-12]
        labels: dict[tuple[float, float], list[str]] = {}  # SMCs within 6 % of each other share one label
        for r in chosen:
            marker = "o" if r["within_guarantee"] else "x"
            point = (r["chatter_rms_nm"], r["peak_error"])
            ax.scatter(*point, s=30 + 60 * r["F_max_nm"], marker=marker)
            same = next((p for p in labels if math.isclose(p[0], point[0], rel_tol=0.06)
                         and math.isclose(p[1], point[1], rel_tol=0.06)), point)
            labels.setdefault(same, []).append(f"{r['tuning']} (F {r['F_max_nm']:.2f})")
        for point, names in labels.items():
            ax.annotate(" ≈ ".join(names), point, fontsize=7, xytext=(4, 2), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):  # plain numbers at 1, 2, 5 × 10^k: these ranges span about a decade
            axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(FormatStrFormatter("%g"))
            axis.set_minor_formatter(NullFormatter())
        ax.set_title(f"case {case}, {kind}", fontsize=9)
        ax.set_xlabel("chatter: rms of the per-sample Δτ [N·m]")
        ax.set_ylabel(f"peak error (Eq. 40) [{PEAK_ERROR_UNITS[kind][0]}]")
        ax.grid(True, which="both", alpha=0.3)
    return png_bytes(fig)


def _row_cells(r: dict) -> list[str]:
    return [f"case {r['case']}", r["tuning"], r["estimate"], r["bound_region"],
            f"{r['F_max_nm']:.3f}", f"{min(r['boundary_layer_rad_s']):.2f}", f"{r['peak_error']:.4f}",
            f"{r['mse']:.3e}", f"{r['torque_rms_nm']:.3f}", f"{r['peak_torque_nm']:.3f}",
            f"{100 * r['time_at_limit_share']:.1f}", f"{r['chatter_rms_nm']:.4f}",
            f"{100 * r['chatter_share_above_50hz']:.1f}", f"{r['certificate_ratio_max']:.3f}",
            "yes" if r["within_guarantee"] else "**no**"]


#: The columns of the retune tables, one per trajectory kind so that every column holds one unit.
UNITS = {"translation": ("mm", "mm²"), "orientation": ("deg", "deg·rad")}


def header(kind: str) -> list[str]:
    """The columns of a table of ``kind`` runs (peak error and MSE in that kind's units)."""
    peak, mse = UNITS[kind]
    return ["experiment", "SMC", "estimate", "bound over", "max F [N·m]", "Φ [rad/s]", f"peak error [{peak}]",
            f"MSE [{mse}]", "τ rms [N·m]", "τ peak [N·m]", "at limit [%]", "chatter Δτ rms [N·m]",
            "power > 50 Hz [%]", "max |Δf|/(F−η)", "within guarantee"]


def _ratio(rows: list[dict], tuning: str, key: str) -> list[float]:
    """Per experiment, the ``key`` of ``tuning`` over that of the paper's SMC."""
    out = []
    for case in CASES:
        for kind in TRAJECTORIES:
            pair = {r["tuning"]: r[key] for r in rows if r["case"] == case and r["trajectory"] == kind
                    and r["unknown_payload_kg"] <= 0.2 + 1e-12}
            if tuning in pair and pair.get("paper"):
                out.append(pair[tuning] / pair["paper"])
    return out


def _span(values: list[float]) -> str:
    """The range of ratios, "0.54-0.6×", or one figure where both ends print alike ("1×")."""
    if not values:
        return "—"
    low, high = f"{min(values):.2g}", f"{max(values):.2g}"
    return f"{low}×" if low == high else f"{low}-{high}×"


def summary_sentences(rows: list[dict]) -> str:
    """A few sentences from the numbers: what the bound buys in chatter and what it costs in tracking."""
    parts = []
    for tuning, what in (("bound-held", "F from the paper model's bound with Φ held"),
                         ("bound-scaled", "the same F with Φ scaled"),
                         ("consistent-held", "the consistent model with its own bound"),
                         ("exact-held", "the exact model as the estimate")):
        chatter, peak = _ratio(rows, tuning, "chatter_rms_nm"), _ratio(rows, tuning, "peak_error")
        if chatter:
            parts.append(f"{what} changes the chatter by {_span(chatter)} and the peak error by {_span(peak)} "
                         "of the paper SMC's")
    broken = [r for r in rows if not r["within_guarantee"]]
    text = "Against the paper's SMC (F = 1.6 N·m), per experiment: " + "; ".join(parts) + "." if parts else ""
    if broken:
        names = ", ".join(f"case {r['case']} {r['trajectory']} {r['tuning']}"
                          + (f" with {r['unknown_payload_kg']:g} kg" if r["unknown_payload_kg"] > 0.2 else "")
                          for r in broken)
        text += f" Outside its guarantee (max |Δf_i| above F_i − η on some joint): {names}."
    else:
        text += " Every run stays within its guarantee."
    return text


def retune_section(report: Report, rows_by_plant: dict[str, list[dict]], figure: str | None) -> None:
    """The report's section on the retuned SMCs: the method, a sentence summary per plant, the tables and the
    figure."""
    report.heading("The SMC retuned from the computed bound on its estimation error")
    report.paragraph(
        "The sliding-mode argument (Eqs. 38-39) holds while the estimation error Δf = τ̂ − τ (Eq. 36) stays within "
        "F − η on every joint. The paper takes F = 1.6 N·m; the bounds of rss6 model-error give F_i = bound_i + η. "
        "Beside the paper's SMC: that F with Φ held at its declared value (bound-held, the literal retune) and with "
        "Φ scaled with F (bound-scaled: inside the boundary layer the same loop as the paper's), F from the bound "
        "over the experiment's own envelope (envelope-held), SPEC's consistent model with its own bound and the "
        "exact model as the estimate (F = the payload's torque alone). The certificate is max_t |Δf_i| / (F_i − η) "
        "along the run, Δf from the estimate the SMC used and the exact model with the plant's true payload at the "
        f"states it measured; the run with {BREAK_PAYLOAD_KG:g} kg, beyond the bounds' 0-0.2 kg, is built to break "
        "it.")
    for plant, rows in rows_by_plant.items():
        if not rows:
            continue
        report.paragraph(f"Plant '{plant}': {summary_sentences(rows)}")
        for kind in TRAJECTORIES:
            chosen = [r for r in rows if r["trajectory"] == kind]
            if chosen:
                report.table(header(kind), [_row_cells(r) for r in chosen],
                             f"The SMCs side by side, plant '{plant}', {kind}")
    if figure is not None:
        report.figure(figure, "F against chatter against tracking (declared plant): a cross is a run outside its "
                      "guarantee; the marker grows with max F_i")

