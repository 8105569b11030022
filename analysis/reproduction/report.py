"""Tables, figures and the report of the paper reproduction (``rss6 reproduce``).

:func:`write_outputs` turns the :class:`~rss6_pin.analysis.reproduction.experiments.RunResult` of every run into
``tables.json``, ``report.md``, ``report.html``, PNG figures and the runs' time series (``runs/*.npz``), written
as one set (:func:`rss6_pin.files.write_file_set`).  The declared assumptions are printed at the top.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.analysis.report import Report, column_format
from rss6_pin.files import write_file_set
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import ENCODER_COUNTS_PER_REV, LQR_GAIN, SMC_ETA_NM, SMC_LAMBDA_PER_S, SMC_SWITCHING_GAIN_NM
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.records import to_json
from rss6_pin.sim.assumptions import Assumptions
from rss6_pin.viz.viewer import scene_html

from .experiments import (
    CASES,
    METRICS,
    PAPER_KEY,
    PEAK_ERROR_UNITS,
    TRAJECTORIES,
    RunResult,
    find_run,
    paper_peak_error,
    peak_error,
    replica_plant,
)
from .retune_report import retune_figure, retune_rows, retune_section, summary_sentences
from .selection_report import selection_outputs, selection_sentences
from .sensitivity import BASELINE, FACTORS, paper_ratio, sensitivity_rows
from .signature import paper_signature

TABLE_NAME = {"I": "Table II", "II": "Table III"}


def _fmt(value: float | None, spec: str) -> str:
    """One cell in its column's format ``spec``; "—" for a figure that does not exist (a run that stopped)."""
    return "—" if value is None else format(value, spec)


def _mm2(value_m2: float | None) -> str:
    """An x MSE [m²] in mm², three significant digits in scientific notation (these span decades)."""
    return _fmt(None if value_m2 is None else value_m2 * 1e6, ".2e")


def ranking_cells(row: dict) -> list[str]:
    """A ranking row's four peak errors (the paper's SMC and LQR, the run's) in its trajectory's designer unit
    (:data:`~.experiments.PEAK_ERROR_UNITS`), four decimals."""
    factor = PEAK_ERROR_UNITS[row["trajectory"]][1]
    return ["—" if row[key] is None else f"{row[key] * factor:.4f}"
            for key in ("paper_smc_peak", "paper_lqr_peak", "smc_peak", "lqr_peak")]


def ranking(runs: list[RunResult], plant: str) -> list[dict]:
    """Per experiment: the SMC's and the LQR's peak errors (Eq. 40), the paper's, and whether SMC's is lower."""
    out = []
    for case in CASES:
        for kind in TRAJECTORIES:
            smc, lqr = (find_run(runs, case, kind, c, plant) for c in ("SMC", "LQR"))
            row = {"case": case, "trajectory": kind, "plant": plant,
                   "paper_smc_peak": paper_peak_error(case, kind, "SMC"),
                   "paper_lqr_peak": paper_peak_error(case, kind, "LQR"),
                   "smc_peak": None if smc is None else peak_error(smc),
                   "lqr_peak": None if lqr is None else peak_error(lqr)}
            row["smc_below_lqr"] = (None if smc is None or lqr is None else bool(row["smc_peak"] < row["lqr_peak"]))
            row["limit_cycles"] = [c for c, run in (("SMC", smc), ("LQR", lqr)) if _cycle_mark(run)]
            out.append(row)
    return out


def predictions(runs: list[RunResult], target: tuple[str, str, str, str], replicas: list[RunResult] = (),
                phases: tuple[float, ...] = ()) -> list[dict]:
    """Each of the 48 published figures beside the fitted plant's, with its factor off the paper; with the
    ``replicas`` (the fitted runs again at the encoder ``phases``), each figure's range of factors over the phases
    (the declared phase 0 included)."""
    out = []
    for (case, kind, controller), paper in PAPER_TABLES.items():
        run = find_run(runs, case, kind, controller, "fitted")
        again = [find_run(replicas, case, kind, controller, replica_plant(phase)) for phase in phases]
        for name in METRICS[kind]:
            printed = paper[PAPER_KEY[name]]
            predicted = None if run is None else run.metric(name)
            row = {"case": case, "trajectory": kind, "controller": controller, "metric": name,
                   "paper": printed, "predicted": predicted, "fitted": (case, kind, controller, name) == target,
                   "factor": None if predicted is None else predicted / printed}
            factors = [row["factor"]] + [None if r is None or r.metric(name) is None else r.metric(name) / printed
                                         for r in again]
            if phases:
                row["phase_factors"] = dict(zip([f"{p:+.4g}" for p in phases], factors[1:], strict=True))
                known = [f for f in factors if f is not None]
                row["factor_range"] = [min(known), max(known)] if len(known) == len(factors) else None
            out.append(row)
    return out


def metric_label(name: str) -> tuple[str, float]:
    """A Table II-III metric key as a row label in a designer's units ("max x [mm]", "MSE φ [deg·rad]") and the
    factor from the key's unit (m → mm, m² → mm²; degrees and deg·rad, the paper's, as they are)."""
    kind, axis = name.split("_")[:2]
    symbol = {"phi": "φ", "theta": "θ"}.get(axis, axis)
    if kind == "mse":
        unit, factor = ("mm²", 1e6) if name.endswith("_m2") else ("deg·rad", 1.0)
        return f"MSE {symbol} [{unit}]", factor
    unit, factor = ("mm", 1e3) if name.endswith("_m") else ("deg", 1.0)
    return f"{kind} {symbol} [{unit}]", factor


def _row_format(values: list[float | None]) -> list[str]:
    """One row's numbers in one format: the fixed decimals that give its largest magnitude four significant digits
    (:func:`~rss6_pin.analysis.report.column_format`) where its nonzero magnitudes lie within three decades of each
    other, else three significant digits in scientific notation (the paper's figures beside errors a thousand
    times smaller)."""
    sizes = [abs(v) for v in values if v is not None and v != 0 and math.isfinite(v)]
    if sizes and max(sizes) > 1e3 * min(sizes):
        return ["—" if v is None else f"{v:.2e}" for v in values]
    return column_format([math.nan if v is None else v for v in values])


def _cycle_mark(run: RunResult | None) -> str:
    """" (limit cycle)" for a run labelled so by its signature (:func:`~.signature.limit_cycle`), else ""."""
    return " (limit cycle)" if run is not None and run.signature and run.signature.get("limit_cycle") else ""


def _side_by_side(report: Report, runs: list[RunResult], case: str) -> None:
    for kind in TRAJECTORIES:
        header = ["metric", "paper SMC", "paper LQR", "declared SMC", "declared LQR", "fitted SMC", "fitted LQR",
                  "true SMC", "true LQR"]
        for column in range(3, 7):  # a limit cycle's figures measure the cycle: its column says so
            plant, controller = header[column].split()
            header[column] += _cycle_mark(find_run(runs, case, kind, controller, plant))
        rows = []
        for name in METRICS[kind]:
            label, factor = metric_label(name)
            values = [PAPER_TABLES[(case, kind, c)][PAPER_KEY[name]] for c in ("SMC", "LQR")]
            for plant in ("declared", "fitted"):
                values += [_metric(find_run(runs, case, kind, c, plant), name) for c in ("SMC", "LQR")]
            values += [_metric(find_run(runs, case, kind, c, "declared"), name, "true") for c in ("SMC", "LQR")]
            rows.append([label, *_row_format([None if v is None else v * factor for v in values])])
        report.table(header, rows, f"{TABLE_NAME[case]}, {kind}: the paper as printed beside the simulation "
                                   "(Eq. 40 estimates; 'true' = simulated pose, declared plant); orientation MSEs in "
                                   "deg·rad, the paper's unit")


def _metric(run: RunResult | None, name: str, which: str = "estimated") -> float | None:
    return None if run is None else run.metric(name, which)


def run_figure(lqr_npz: bytes, smc_npz: bytes, case: str, kind: str, plant: str) -> bytes:
    """Joint errors θ − θ_d and delivered torques over time, LQR beside SMC, from the two runs' ``.npz`` series."""
    fig = new_figure((11, 6.5), layout=None)  # fixed margins: the layout never changes
    fig.subplots_adjust(left=0.085, right=0.985, top=0.9, bottom=0.15, wspace=0.25, hspace=0.12)
    axes = fig.subplots(2, 2, sharex=True)
    for col, (npz, label) in enumerate(zip((lqr_npz, smc_npz), ("LQR", "SMC"), strict=True)):
        data = np.load(io.BytesIO(npz))
        t = data["time_s"]
        lines = axes[0, col].plot(t, np.degrees(data["theta_rad"] - data["theta_ref_rad"]), lw=0.8)
        axes[0, col].set_title(f"({'ab'[col]}) {label}: input-link angle errors")
        axes[0, col].set_ylabel("θ − θ_d [deg]")
        axes[1, col].plot(t, data["torque_nm"], lw=0.8)
        axes[1, col].set_ylabel("delivered torque [N·m]")
        axes[1, col].set_xlabel("t [s]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
    fig.suptitle(f"Case {case}, {kind}, {plant} assumptions")
    fig.legend(lines, [f"joint {i}" for i in range(1, len(lines) + 1)], loc="lower center", ncol=len(lines))
    return png_bytes(fig)


def _headline(rank: list[dict], fit: dict, retune: dict, residual_m: float | None, smoke: bool,
              selection: list[dict]) -> Report:
    """The report's first section: what the reproduction found, in a few sentences from its numbers."""
    lead = Report("")
    lead.heading("What was found" + (" (--quick: a smoke run, not the reproduction)" if smoke else ""))
    below = {plant: [r["smc_below_lqr"] for r in rank if r["plant"] == plant] for plant in ("declared", "fitted")}
    text = (f"The SMC's peak error is below the LQR's in {sum(v is True for v in below['declared'])} of "
            f"{len(below['declared'])} experiments under the declared assumptions (the paper: in all four)")
    if below["fitted"] and fit.get("latency_s") is not None:
        reached = "reached within 10 %" if fit["target_reached"] else "not reached"
        text += (f", and in {sum(v is True for v in below['fitted'])} of {len(below['fitted'])} under the loop "
                 f"latency fitted to one published figure ({fit['latency_s'] * 1e3:.3g} ms, that figure {reached})")
    text += "."
    if residual_m is not None:
        text += f" The loop closures held to {residual_m * 1e6:.2g} µm on every finished run."
    lead.paragraph(text)
    lead.paragraph("Which unmodelled effect explains the tables: " + " ".join(selection_sentences(selection)[1:3]))
    declared = retune.get("rows", {}).get("declared")
    if declared:
        lead.paragraph("The SMC retuned from the computed bound, declared plant: " + summary_sentences(declared))
    return lead


def _assumptions_section(report: Report, assumptions: Assumptions) -> None:
    report.heading("Assumptions (the values the paper does not give)")
    report.paragraph(
        "Every default below was chosen from the paper's text, the hardware it names or physics BEFORE any "
        "simulated figure was compared with Tables II-III, and no SMC parameter is tuned on those tables. A TOML "
        "file (rss6 reproduce --assumptions FILE.toml) overrides them; a changed value is marked.")
    rows = [[name, value, reason, "changed" if changed else ""] for name, value, reason, changed in assumptions.rows()]
    report.table(["assumption", "value", "reason for the default", ""], rows, "Declared assumptions of this run")


def _ranking_section(report: Report, rows: list[dict]) -> None:
    report.heading("The paper's ranking: is the SMC's peak error below the LQR's?")
    report.paragraph(
        "What the verdicts rest on: the 'declared' rows on the declared latency, boundary layer Φ and damping A "
        "and on the absence of friction (the sensitivity below shows how far each moves the ratio); the 'fitted' "
        "rows on the fitted latency being the only unmodelled effect.")
    table = [[f"{r['case']} {r['trajectory']}", r["plant"], PEAK_ERROR_UNITS[r["trajectory"]][0],
              *ranking_cells(r), {True: "yes", False: "no", None: "—"}[r["smc_below_lqr"]]
              + (" (limit cycle: " + ", ".join(r["limit_cycles"]) + ")" if r["limit_cycles"] else "")] for r in rows]
    report.table(["experiment", "plant", "unit", "paper SMC", "paper LQR", "SMC", "LQR", "SMC below LQR"], table,
                 "Peak |max| or |min| of the two error components, Eq. 40; the paper: SMC below LQR in all four")


def _sensitivity_section(report: Report, rows: list[dict], figures: dict[str, bytes]) -> None:
    report.heading("Sensitivity of the ranking to each assumption")
    reversing = sorted({r["factor"] for r in rows if r["peak_ratio"] is not None and r["peak_ratio"] < 1})
    report.paragraph(
        f"Case I translation over a window of the period, one assumption moved at a time (the others declared). "
        f"The paper's SMC/LQR ratio of the x MSE is {paper_ratio():.3g}. The assumptions that put the SMC's peak "
        f"error below the LQR's somewhere in their range: {', '.join(reversing) or 'none'}.")
    table = [[r["factor"], f"{r['value'] * FACTORS[r['factor']][2]:.4g}" + (" (declared)" if r["declared"] else ""),
              _mm2(r["lqr_mse_x_m2"]), _mm2(r["smc_mse_x_m2"]), _fmt(r["mse_ratio"], ".3f"),
              _fmt(r["peak_ratio"], ".3f")]
             for r in rows]
    report.table(["assumption", "value (figure's unit)", "LQR x MSE [mm²]", "SMC x MSE [mm²]", "SMC/LQR MSE",
                  "SMC/LQR peak"], table, "Sensitivity (— : the run diverged or hit the torque limit's stop)")
    if "sensitivity.png" in figures:
        report.figure("sensitivity.png", "The SMC/LQR ratios against each assumption; dotted: the paper's ratios")


def _fit_section(report: Report, context: dict, rows: list[dict]) -> dict:
    fit, settings = context["fits"][0], context["settings"]  # the primary fit: the latency, to the LQR's figure
    lo, hi = fit.candidate.low, fit.candidate.high
    latency, value, reached = fit.best()
    target = next(r for r in rows if r["fitted"])
    factors = [r["factor"] for r in rows if r["factor"] is not None and not r["fitted"]]
    spread = np.exp(np.abs(np.log(np.abs(factors)))) if factors else np.array([np.nan])
    text = (
        f"The primary fit, whose plant is the 'fitted' one of the tables above and of the retuned SMCs below: the "
        f"loop latency (I/O, PWM, driver), which makes the paper's stiff LQR (K_p = 80 N·m/rad) err by millimetres "
        f"through a torque-limited limit cycle; the model selection further down fits six other candidates the "
        f"same way. Searched over "
        f"[{lo * 1e3:g}, {hi * 1e3:g}] ms with two probes a round, to the paper's {target['paper']:.4g} m² "
        f"({' '.join(fit.figure)}). Result: latency = {latency * 1e3:.4g} ms, which gives {value:.4g} "
        f"({abs(value / target['paper'] - 1) * 100:.2g} % off the target"
        f"{'' if reached else ', beyond the 10 % the fit accepts: the report says why below'}). "
        "The other 47 figures are "
        f"predictions: median factor off the paper {np.median(spread):.3g} (max(x/paper, paper/x)), "
        f"worst {np.max(spread):.3g}×.")
    stopped = sorted((r for r in context.get("fit_runs", []) if not r.finished), key=lambda r: r.plant)
    if not reached:
        text += (" The target is not reached: below the best latency the LQR's error stays below the paper's, and "
                 "above it the LQR's torque-limited limit cycle grows until the simulator stops the run"
                 + (f" (first stop: {stopped[0].plant}, {stopped[0].diverged_message})" if stopped else "")
                 + ". The search is therefore bounded by where the runs stop, not by the 10 ms range.")
    text += _phase_spread_text(rows, context.get("replica_phases", ()))
    report.heading("One physical fit (latency), 47 predictions")
    report.paragraph(text + (" (--quick: a smoke run.)" if settings.smoke else ""))
    report.table(["run", "metric", "paper", "predicted", "factor", "factor over the encoder phase"],
                 [[f"{r['case']} {r['trajectory']} {r['controller']}",
                   metric_label(r["metric"])[0] + (" (fitted)" if r["fitted"] else ""),
                   *(_fmt(None if v is None else v * metric_label(r["metric"])[1], ".3e")
                     for v in (r["paper"], r["predicted"])), _fmt(r["factor"], ".3f"),
                   "—" if r.get("factor_range") is None else
                   f"{_fmt(r['factor_range'][0], '.3f')} to {_fmt(r['factor_range'][1], '.3f')}"] for r in rows],
                 "Every published figure beside the fitted plant's (orientation MSEs in deg·rad, the paper's unit)")
    return {"latency_s": latency, "fitted_value": value, "target_reached": reached,
            "range_s": [lo, hi], "tried": {f"{k:.6g}": v for k, v in fit.tried().items()}, "text": text}


def _phase_spread_text(rows: list[dict], phases: tuple[float, ...]) -> str:
    """What the replicas at other encoder phases say about the predictions (empty without replicas)."""
    ranges = [r["factor_range"] for r in rows if r.get("factor_range") is not None and not r["fitted"]]
    if not phases or not ranges:
        return ""
    widths = np.array([hi / lo - 1.0 for lo, hi in ranges])
    fitted = next(r for r in rows if r["fitted"])
    shown = ", ".join(f"{p:+.2g}" for p in phases)
    return (f" Every fitted run was repeated with the encoders' count boundaries shifted by {shown} of a count "
            f"(Assumptions.encoder_phase_counts): under the fitted latency the loop is chaotic, so where the counts "
            f"fall moves a figure. Over the three phases a prediction's factor spans a median {np.median(widths):.0%} "
            f"and at most {np.max(widths):.0%} of its smallest value; the fitted figure itself spans "
            + (f"{fitted['factor_range'][1] / fitted['factor_range'][0] - 1.0:.1%}."
               if fitted.get("factor_range") else "—."))


def _motor_section(report: Report, runs: dict[str, list[RunResult]]) -> dict:
    report.heading("The stepper's electrical model in the loop")
    rows, out = [], {}
    for controller in ("LQR", "SMC"):
        base = find_run(runs["sensitivity"], "I", "translation", controller, BASELINE)
        other = next((r for r in runs["motor"] if r.controller == controller and r.finished), None)
        if base is None or other is None:
            continue
        change = other.metric("mse_x_m2") / base.metric("mse_x_m2") - 1
        out[controller] = {"plant": other.plant, "mse_x_m2": other.metric("mse_x_m2"),
                           "declared_mse_x_m2": base.metric("mse_x_m2"), "relative_change": change}
        rows.append([controller, other.plant, _mm2(base.metric("mse_x_m2")), _mm2(other.metric("mse_x_m2")),
                     f"{100 * change:.1f} %"])
    report.paragraph(
        "The d-q equations of the hybrid stepper (Eq. 23 with the derived sign of L N ω i_d; a-b and d-q agree under "
        "rss6_pin.dynamics.motor.park) behind the same current loop, against the ideal current source, case I "
        "translation "
        "over the sensitivity window. With the printed K_m = 0.000455 the back-EMF is micro-volts: the "
        "torque-source simplification holds at the paper's speeds if the difference below is small.")
    report.table(["controller", "model", "declared x MSE [mm²]", "x MSE with the other model [mm²]", "change"], rows)
    return out


def signature_rows(runs: list[RunResult]) -> list[dict]:
    """Per experiment and controller: the paper's signature and the declared and fitted runs' (:mod:`.signature`)."""
    rows = []
    for case in CASES:
        for kind in TRAJECTORIES:
            path = paper_trajectory(case, kind)
            amplitude = (path.amplitude_position_m[0] if kind == "translation"
                         else math.degrees(path.amplitude_rpy_rad[0]))  # the figures' units: m or degrees
            for controller in ("LQR", "SMC"):
                paper = paper_signature(PAPER_TABLES[(case, kind, controller)],
                                        tuple(PAPER_KEY[n] for n in METRICS[kind]), kind, amplitude,
                                        path.frequency_rad_s)
                row = {"case": case, "trajectory": kind, "controller": controller, "paper": paper}
                for plant in ("declared", "fitted"):
                    run = find_run(runs, case, kind, controller, plant)
                    row[plant] = None if run is None else {**run.signature,
                                                           "time_at_limit_share": run.time_at_limit_share}
                rows.append(row)
    return rows


def _signature_section(report: Report, runs: list[RunResult]) -> list[dict]:
    rows = signature_rows(runs)
    report.heading("The waveform signature: what the errors look like")
    cycles = [f"case {r['case']} {r['trajectory']} {r['controller']}" for r in rows
              if r["fitted"] is not None and r["fitted"]["limit_cycle"]]
    report.paragraph(
        "Beyond their size, the paper's errors have a signature: a crest factor max|e|/rms of 1.38-1.49 (a sine: "
        "1.41), a mean near zero and an amplitude that follows the reference speed, i.e. a sustained sinusoid at "
        "the reference frequency, read here as a velocity lag (amplitude / (A ω)). Each run is held to the same "
        "numbers, with the share of its error power at the reference frequency; a run with little of it and its "
        "commands at the torque limit is a limit cycle, whose figures measure the cycle rather than the tracking. "
        + (f"Under the fitted latency {len(cycles)} of the 8 runs are limit cycles ({', '.join(cycles)})."
           if cycles else "No fitted run is a limit cycle."))

    def cells(entry: dict | None) -> list[str]:
        if entry is None:
            return ["—"] * 5
        share = entry["share_at_reference"]
        return [_fmt(entry["crest"], ".2f"), _fmt(entry["lag_s"], ".3f"),
                "—" if share is None else f"{100 * share:.0f}", f"{100 * entry['time_at_limit_share']:.0f}",
                "yes" if entry["limit_cycle"] else "no"]

    table = []
    for r in rows:
        for plant in ("declared", "fitted"):
            table.append([f"case {r['case']} {r['trajectory']}", r["controller"], plant, *cells(r[plant])])
        table.append([f"case {r['case']} {r['trajectory']}", r["controller"], "paper", _fmt(r["paper"]["crest"], ".2f"),
                      _fmt(r["paper"]["lag_s"], ".3f"), "—", "—", "—"])
    report.table(["experiment", "controller", "run", "crest max|e|/rms", "velocity lag [s]",
                  "power at the reference frequency [%]", "at the torque limit [%]", "limit cycle"], table,
                 "The signature of the Eq. (40) error, mean of its two components")
    return rows


def _viscous_section(report: Report, runs: dict[str, list[RunResult]]) -> list[dict]:
    """What the loop's damping owes to SPEC's K_v = 0.178 N·m·s/rad: the sensitivity's declared runs beside the
    same runs with the printed 0.000455."""
    report.heading("What the loops owe to the motors' viscous friction")
    rows, out = [], []
    for controller in ("LQR", "SMC"):
        base = find_run(runs["sensitivity"], "I", "translation", controller, BASELINE)
        low = next((r for r in runs.get("viscous", []) if r.controller == controller), None)
        if base is None or low is None:
            continue
        outcome = (f"x MSE {_mm2(low.metric('mse_x_m2'))} mm²" if low.finished
                   else f"stopped: {low.diverged_message.split(':')[0]}")
        out.append({"controller": controller, "declared_mse_x_m2": base.metric("mse_x_m2"),
                    "low_kv_mse_x_m2": low.metric("mse_x_m2") if low.finished else None,
                    "low_kv_diverged_message": low.diverged_message})
        rows.append([controller, _mm2(base.metric("mse_x_m2")), outcome])
    report.paragraph(
        "SPEC fixes the motors' viscous friction at K_v = 0.178 N·m·s/rad; the paper prints 0.000455 with the unit "
        "N·m·s/rad beside K_m, and a reader could take it for K_v. The LQR's gain K_ω = 0.0275 N·m·s/rad is six times "
        "smaller than SPEC's K_v: the loop's damping is mostly the motors' own, so with the printed value the "
        "sampled LQR loop loses it, while the SMC, whose A and F/Φ damp the loop themselves, keeps tracking (case I "
        "translation over the sensitivity window, the runs below).")
    report.table(["controller", "x MSE, K_v = 0.178 [mm²]", "K_v = 0.000455 N·m·s/rad"], rows)
    return out


def _introduction(report: Report, settings) -> None:
    """What the report simulates, and the plant labels its tables use."""
    report.paragraph(
        f"Closed-loop simulation of the paper's four trajectories with its LQR (K = [{LQR_GAIN[0]:g} N·m/rad, "
        f"{LQR_GAIN[1]:g} N·m·s/rad]) and SMC (λ = {SMC_LAMBDA_PER_S:g} 1/s, η = {SMC_ETA_NM:g} N·m, "
        f"F = {SMC_SWITCHING_GAIN_NM:g} N·m) on the exact constrained dynamics, encoders of {ENCODER_COUNTS_PER_REV} "
        f"counts/rev, backward-difference rates. 'declared': the assumptions below; 'fitted': the same with the "
        f"latency fitted to one figure (the primary fit); '<candidate>@<controller>' (in tables.json): a candidate "
        f"effect fitted to that controller's figure, 'pair': two fitted together (the model selection). "
        + ("Each table run covers one full period" if settings.duration_fraction == 1 else
           f"Each table run covers {settings.duration_fraction:g} of a period")
        + (" (--quick: a smoke run, not the reproduction)." if settings.smoke else "."))


def write_outputs(out: Path, runs: dict[str, list[RunResult]], series: dict[str, bytes],
                  figures: dict[str, bytes], context: dict) -> tuple[dict, tuple[str, ...]]:
    """Write tables.json, report.md/.html, figures and runs/*.npz into ``out`` as one set.

    Returns the content of tables.json and the names of the files written.

    ``figures`` holds the PNGs drawn beside the runs (:func:`run_figure` of each experiment's declared runs,
    ``sensitivity.png``); the report shows those present (an experiment with a diverged run has none).
    """
    settings, design = context["settings"], context["design"]
    report = Report("rss6-pin: the paper's experiments on the exact plant, under declared assumptions")
    _introduction(report, settings)
    _assumptions_section(report, settings.assumptions)
    rank = ranking(runs["table"], "declared") + ranking(runs["table"], "fitted")
    _ranking_section(report, rank)
    for case in CASES:
        report.heading(f"Case {case} ({TABLE_NAME[case]})")
        _side_by_side(report, runs["table"], case)
        for kind in TRAJECTORIES:
            if f"errors_case{case}_{kind}.png" in figures:
                report.figure(f"errors_case{case}_{kind}.png", f"Case {case}, {kind}, declared assumptions")
    sens = sensitivity_rows(runs["sensitivity"], settings.assumptions)
    _sensitivity_section(report, sens, figures)
    preds = predictions(runs["table"], context["fits"][0].figure, runs.get("replica", []),
                        context.get("replica_phases", ()))
    primary = f"fit-{context['fits'][0].candidate.short}@{context['fits'][0].target}-"
    fit = _fit_section(report, {**context, "fit_runs": [r for r in runs["fit"] if r.plant.startswith(primary)]},
                       preds)
    shapes = _signature_section(report, runs["table"])
    selection, figures = selection_outputs(report, runs, series, context, figures)
    motor = _motor_section(report, runs)
    viscous = _viscous_section(report, runs)
    retune = _retune_outputs(report, runs, context.get("retune_bounds", {}), figures)
    _friction_and_speed(report, context["frequencies"], settings.assumptions)
    report.scene("scene.html", "The simulated machine at home (a meshcat scene: drag to turn, scroll to zoom)")
    report.inputs(design, {k: v for k, v in dataclasses.asdict(settings).items() if k != "assumptions"},
                  "The design the controllers know (each case's payload on top)")
    finished = [r.closure_residual_max_m for group in runs.values() for r in group if r.finished]
    report.blocks[0:0] = _headline(rank, fit, retune, max(finished) if finished else None, settings.smoke,
                                   selection).blocks
    tables = {
        "assumptions": settings.assumptions.to_dict(),
        "assumption_reasons": {name: reason for name, _, reason, _ in settings.assumptions.rows()},
        "defaults_chosen_before_comparison": True, "quick": settings.smoke,
        "duration_fraction": settings.duration_fraction, "design": dataclasses.asdict(design),
        "runs": [r.to_dict() for r in _in_order(runs["table"])], "ranking": rank,
        "sensitivity": {"rows": sens, "paper_mse_ratio": paper_ratio(),
                        "runs": [r.to_dict() for r in _in_order(runs["sensitivity"])]},
        "fit": fit, "predictions": preds, "signature": shapes,
        "candidates": {"rows": selection, "sentences": selection_sentences(selection),
                       "runs": [r.to_dict() for r in _in_order(runs["candidate"])]},
        "motor_model": motor, "viscous_friction": viscous,
        "retune": retune,
        "replicas": {"encoder_phases_counts": list(context.get("replica_phases", ())),
                     "runs": [r.to_dict() for r in _in_order(runs.get("replica", []))]},
        "feasible_frequency": context["frequencies"],
        "closure_residual_max_m": max(finished) if finished else None,
    }
    files = {"tables.json": to_json(tables) + "\n", **figures, **series,
             **report.files(other_files=("tables.json",)),
             "scene.html": scene_html(design, design_label="the reproduction's design")}
    write_file_set(out, files, context["job"])
    return tables, tuple(files)


def write_retune_outputs(out: Path, runs: dict[str, list[RunResult]], series: dict[str, bytes],
                         context: dict) -> tuple[dict, tuple[str, ...]]:
    """``rss6 retune``'s files: tables.json, report.md/.html, retune.png and runs/*.npz, as one set."""
    settings, design = context["settings"], context["design"]
    report = Report("rss6-pin: the SMC retuned from computed bounds on its estimation error")
    report.paragraph(
        f"The paper's four experiments on the exact plant under the declared assumptions, each table run covering "
        f"{settings.duration_fraction:g} of a period" + (" (--quick: a smoke run)." if settings.smoke else "."))
    figures: dict[str, bytes] = {}
    retune = _retune_outputs(report, runs, context["retune_bounds"], figures)
    _assumptions_section(report, settings.assumptions)
    tables = {"assumptions": settings.assumptions.to_dict(), "quick": settings.smoke,
              "duration_fraction": settings.duration_fraction, "design": dataclasses.asdict(design),
              "retune": retune}
    files = {"tables.json": to_json(tables) + "\n", **figures, **series, **report.files(other_files=("tables.json",))}
    write_file_set(out, files, context["job"])
    return tables, tuple(files)


def _retune_outputs(report: Report, runs: dict[str, list[RunResult]], bounds: dict, figures: dict[str, bytes]) -> dict:
    """The retuned SMCs' section, figure (into ``figures``) and the ``retune`` entry of tables.json: the bounds per
    region and estimate, and one record per SMC run and plant (:func:`~.retune_report.retune_rows`)."""
    smc_runs = runs["table"] + runs.get("retune", [])
    plants = sorted({r.plant for r in runs.get("retune", [])}, key=lambda p: (p != "declared", p))
    rows = {plant: retune_rows(smc_runs, plant) for plant in plants}
    figure = None
    if rows.get("declared"):
        figure = "retune.png"
        figures[figure] = retune_figure(rows["declared"])
    retune_section(report, rows, figure)
    return {
        "bounds": {key: {estimate: {"F_per_joint_nm": b.F_per_joint_nm.tolist(), "region": b.region.to_dict(),
                                    "seed": b.seed} for estimate, b in found.items()}
                   for key, found in bounds.items()},
        "rows": rows,
    }


def _in_order(runs: list[RunResult]) -> list[RunResult]:
    """Runs in a fixed order (plant, case, trajectory, controller), not the pool's order of completion."""
    return sorted(runs, key=lambda r: (r.plant, r.case, r.trajectory, r.controller))


def _friction_and_speed(report: Report, frequencies: list[dict], assumptions: Assumptions) -> None:
    report.heading("Coulomb friction, solved exactly")
    report.paragraph(
        "Where a run has Coulomb friction (the sensitivity's friction points), the friction torques of every plant "
        "step solve the box-constrained QP of maximal dissipation min ½ h τᵀWτ + uᵀτ, |τ_i| ≤ τ_c, with proxsuite and "
        "the step's exact motor-space inverse inertia W (read from the KKT factorisation of the constrained "
        "dynamics), and their accelerations W τ_f are added exactly from that factorisation (the constrained "
        "acceleration is affine in the torques): stick and slip as Coulomb's law says, checked "
        "against a closed-form one-joint case in the tests.")
    report.heading("How fast can the trajectories run?")
    report.paragraph(
        f"With the declared torque limit of {assumptions.torque_limit_nm:g} N·m, the exact feed-forward torque of "
        "each path stays within the limit up to the frequency ω_max below (exact inverse dynamics along the path).")
    rows = [[f["trajectory"], f"{f['payload_kg']:g}", f"{f['omega_max_rad_s']:.3g}",
             f"{f['omega_max_rad_s'] / np.pi:.3g} π", f"{f['paper_omega_rad_s'] / np.pi:.3g} π"] for f in frequencies]
    report.table(["trajectory", "payload [kg]", "ω_max [rad/s]", "ω_max", "paper's ω"], rows,
                 "Highest frequency whose exact feed-forward torque stays within the torque limit")
