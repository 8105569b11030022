"""The model selection's part of the reproduction report (:mod:`.candidates`): a table of the fits and their scores,
the waveform figure (the paper's velocity lags against each fit's) and the sentences that say which candidate
explains which part of the tables, and which part none does."""

from __future__ import annotations

import math

import numpy as np

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.analysis.report import Report
from rss6_pin.paper import TABLES as PAPER_TABLES

from .candidates import FIT_TARGETS, WITHIN_FACTOR, paper_lag_s, ranked, score
from .experiments import CASES, METRICS, PAPER_KEY, TRAJECTORIES, RunResult, find_run, replica_plant

#: The parts of the tables the sentences speak of: each case's figures of one controller (12 figures each).
PARTS = tuple((case, controller) for case in CASES for controller in ("LQR", "SMC"))
#: A part counts as explained by a fit with more than this share of its figures within 2×.
EXPLAINED_SHARE = 0.5
#: The file name of the waveform figure.
FIGURE = "candidates_lag.png"


def part_within(runs: list[RunResult], plant: str, published: dict = PAPER_TABLES) -> dict[str, int]:
    """Per part of the tables (:data:`PARTS`), how many of its 12 figures the plant's runs give within 2×."""
    out = {}
    for case, controller in PARTS:
        count = 0
        for kind in TRAJECTORIES:
            run, paper = find_run(runs, case, kind, controller, plant), published[(case, kind, controller)]
            for name in METRICS[kind]:
                value = None if run is None else run.metric(name)
                if value and value * paper[PAPER_KEY[name]] > 0:
                    count += abs(math.log10(value / paper[PAPER_KEY[name]])) <= math.log10(WITHIN_FACTOR)
        out[f"{case} {controller}"] = int(count)
    return out


def selection_rows(runs: list[RunResult], fits: list, published: dict = PAPER_TABLES, pair: dict | None = None,
                   phases: tuple[float, ...] = ()) -> list[dict]:
    """One row per fit (each a :class:`~.job.Fit`), one for the declared plant (no fit) first and one for the pair
    fit (``pair``: :meth:`~.job.PairFit.describe`) last, with their scores against the ``published`` tables (the
    paper's, or a synthetic set of the same shape).  A fit whose runs were repeated at the encoder ``phases``
    (:func:`~.experiments.replica_plant`) also has the range of its count within 2× over them."""
    def scored(row: dict) -> dict:
        row.update(score=score(runs, row["plant"], published), parts=part_within(runs, row["plant"], published))
        again = [score(runs, replica_plant(p, row["plant"]), published) for p in phases]
        if again and all(s["runs"] for s in again):
            counts = [row["score"]["within_2x"]] + [s["within_2x"] for s in again]
            row["within_2x_over_phases"] = [min(counts), max(counts)]
        return row

    rows = [scored({"candidate": "none (declared)", "field": None, "target": None, "plant": "declared",
                    "value": None, "value_text": "—", "reached": None})]
    for fit in fits:
        value, _, reached = fit.best()
        known = math.isfinite(value)
        rows.append(scored({"candidate": fit.candidate.label, "field": fit.candidate.field, "target": fit.target,
                            "plant": fit.plant, "value": value if known else None,
                            "value_text": f"{value * fit.candidate.display:.4g}" if known else "—",
                            "display": fit.candidate.display, "why": fit.candidate.why, "reached": reached}))
    if pair is not None:
        rows.append(scored({"candidate": " + ".join(pair["labels"]), "field": "+".join(pair["fields"]),
                            "target": "both", "plant": pair["plant"], "value": pair["values"],
                            "value_text": " / ".join(f"{v * d:.4g}" for v, d in
                                                     zip(pair["values"], pair["displays"], strict=True)),
                            "reached": None}))
    return rows


def selection_sentences(rows: list[dict]) -> list[str]:
    """What the evidence favours, in plain sentences from the rows' numbers."""
    declared, fits = rows[0], [r for r in rows[1:] if r["value"] is not None and r["target"] != "both"]
    out = [f"Under the declared assumptions {declared['score']['within_2x']} of the 48 published figures come "
           f"within a factor {WITHIN_FACTOR:g}."]
    for target in FIT_TARGETS:
        mine = [r for r in fits if r["target"] == target]
        if not mine:
            continue
        best = ranked(mine)[0]
        cycles = best["score"]["limit_cycles"]
        out.append(
            f"Fitted to the {target}'s x MSE of Table II, {best['candidate']} = {best['value_text']} explains the "
            f"most: {best['score']['within_2x']} of 48 within "
            f"{WITHIN_FACTOR:g}× (median factor {10 ** best['score']['median_log10_factor']:.3g}), "
            f"{best['score']['orderings_kept']} of {best['score']['orderings']} of the paper's orderings"
            + (f"; {cycles} of its runs are limit cycles, so its figures measure a cycle, not tracking" if cycles
               else "")
            + ("" if "within_2x_over_phases" not in best else
               " (over the encoder phases: {} to {} of 48)".format(*best["within_2x_over_phases"])) + ".")
    pair = next((r for r in rows if r["target"] == "both"), None)
    if pair is not None:
        out.append(f"The pair {pair['candidate']} = {pair['value_text']}, fitted together to both figures, gives "
                   f"{pair['score']['within_2x']} of 48 within {WITHIN_FACTOR:g}× (median factor "
                   f"{10 ** pair['score']['median_log10_factor']:.3g}) and keeps {pair['score']['orderings_kept']} of "
                   f"{pair['score']['orderings']} orderings.")
    for part in (f"{c} {ctl}" for c, ctl in PARTS):
        most = max(r["parts"][part] for r in fits or rows)
        names = " and ".join(f"{r['candidate']} fitted to the {r['target']}" for r in fits or rows
                             if r["parts"][part] == most)
        if most > EXPLAINED_SHARE * 12:
            out.append(f"Case {part}: best explained by {names} ({most} of its 12 figures within "
                       f"{WITHIN_FACTOR:g}×).")
        else:
            out.append(f"Case {part}: no candidate explains it (at most {most} of its 12 figures within "
                       f"{WITHIN_FACTOR:g}×, by {names}).")
    return out


def selection_figure(runs: list[RunResult], rows: list[dict]) -> bytes:
    """The velocity lag of each experiment and controller: the paper's beside the declared runs' and each fit's,
    one panel per target figure; a hollow marker is a limit cycle."""
    labels = [(c, k, ctl) for c in CASES for k in TRAJECTORIES for ctl in ("LQR", "SMC")]
    x = np.arange(len(labels))
    figure = new_figure((12.0, 6.5))
    axes = figure.subplots(len(FIT_TARGETS), 1, sharex=True)
    for ax, target in zip(np.atleast_1d(axes), FIT_TARGETS, strict=True):
        ax.plot(x, [paper_lag_s(*label) for label in labels], "ks-", lw=2, label="paper (read as a lag)")
        shown = [rows[0]] + [r for r in rows[1:] if r["target"] in (target, "both") and r["value"] is not None]
        for k, row in enumerate(shown):
            lags, cycle = [], []
            for label in labels:
                run = find_run(runs, *label, row["plant"])
                lag = None if run is None or run.signature is None else run.signature.get("lag_s")
                lags.append(lag if lag is not None and lag > 0 else np.nan)
                cycle.append(bool(run is not None and run.signature and run.signature.get("limit_cycle")))
            color = f"C{k}"
            ax.plot(x, lags, "-", color=color, lw=0.8, label=row["candidate"])
            lags = np.array(lags)
            cycle = np.array(cycle)
            ax.plot(x[~cycle], lags[~cycle], "o", color=color)
            ax.plot(x[cycle], lags[cycle], "o", mfc="none", color=color)
        ax.set_yscale("log")
        ax.set_ylabel("velocity lag [s]")
        ax.set_title(f"fitted to the {target}'s x MSE (Table II); hollow: a limit cycle", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xticks(x, [f"{c} {k[:6]}.\n{ctl}" for c, k, ctl in labels], fontsize=8)
    return png_bytes(figure)


def selection_outputs(report: Report, runs: dict[str, list[RunResult]], context: dict,
                      figures: dict[str, bytes]) -> tuple[list[dict], dict[str, bytes]]:
    """The section of a reproduction's report (:func:`selection_section`) from the job's runs (by tag) and its
    context (its fits, pair and replica phases): the rows and the figures with the lag figure added."""
    chosen = runs["table"] + runs["candidate"] + runs.get("replica", [])
    rows = selection_rows(chosen, context["fits"], pair=context.get("pair"), phases=context.get("replica_phases", ()))
    figures = {**figures, FIGURE: selection_figure(chosen, rows)}
    selection_section(report, rows, figures)
    return rows, figures


def selection_section(report: Report, rows: list[dict], figures: dict[str, bytes]) -> None:
    """The section: sentences, the table of fits, the figure."""
    report.heading("Which unmodelled effect explains the paper's tables")
    report.paragraph(
        "Each candidate is one physical scalar, fitted by bracketing to ONE published figure chosen beforehand "
        "(the LQR's x MSE of Table II, and separately the SMC's); the eight runs at the fitted value then predict "
        "all 48 figures. A fit is scored on those figures (within a factor 2, median and worst factor), on the "
        "paper's eight orderings (SMC below LQR in each experiment, case II below case I for each controller and "
        "trajectory) and on the waveform: the velocity lag and the crest factor max|e|/rms of the error against "
        "the paper's (as factors), and the share of its power at the reference frequency (a run with little of it "
        "and its commands at the torque limit is a limit cycle).")
    for sentence in selection_sentences(rows):
        report.paragraph(sentence)

    def cells(row: dict) -> list[str]:
        s = row["score"]
        phases = row.get("within_2x_over_phases")
        reached = {True: "yes", False: "no", None: "—"}[row["reached"]]
        lag = "—" if s["median_log10_lag"] is None else f"{10 ** s['median_log10_lag']:.3g}"
        crest = "—" if s["median_log10_crest"] is None else f"{10 ** s['median_log10_crest']:.3g}"
        share = "—" if s["median_share_at_reference"] is None else f"{100 * s['median_share_at_reference']:.0f}"
        worst = ("∞" if not math.isfinite(s["worst_log10_factor"]) else "> 10⁴"
                 if s["worst_log10_factor"] > 4 else f"{10 ** s['worst_log10_factor']:.3g}")
        return [row["candidate"], row["target"] or "—", row["value_text"], reached,
                f"{s['within_2x']}" + ("" if phases is None else " ({}-{} over the phases)".format(*phases)),
                f"{10 ** s['median_log10_factor']:.3g}" if math.isfinite(s["median_log10_factor"]) else "∞", worst,
                f"{s['orderings_kept']}/{s['orderings']}", lag, crest, share,
                f"{s['limit_cycles']}/{s['runs']}" + (" (limit cycle)" if s["limit_cycles"] else "")]

    report.table(["candidate (its unit)", "fitted to", "value", "target within 10 %", "of 48 within 2×",
                  "median factor", "worst factor", "orderings kept", "median lag factor", "median crest factor",
                  "power at the reference [%]", "limit cycles / runs"],
                 [cells(r) for r in rows], "Every fit and its scores; factors are max(x/paper, paper/x), ∞ for a "
                 "figure of a stopped run or of the other sign")
    report.table(["candidate", "why it might be there"],
                 [[r["candidate"], r["why"]] for r in rows[1:] if r["target"] == next(iter(FIT_TARGETS))],
                 "The candidates")
    if FIGURE in figures:
        report.figure(FIGURE, "The velocity lag of each run's Eq. (40) error against the paper's, per fit")
