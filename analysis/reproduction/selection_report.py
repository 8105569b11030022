"""The model selection's part of the reproduction report (:mod:`.candidates`): two tables of the fits and their
scores (the figures, then the waveform), the waveform figure (the paper's velocity lags against each fit's) and the
sentences that say which candidate explains which part of the tables, and which part none does."""

from __future__ import annotations

import io
import math

import numpy as np

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.analysis.report import Report
from rss6_pin.paper import TABLES as PAPER_TABLES

from .candidates import FIT_TARGETS, WITHIN_FACTOR, by_field, figure_factors, paper_lag_s, ranked, score
from .experiments import CASES, METRICS, PAPER_KEY, TRAJECTORIES, RunResult, find_run, replica_plant
from .sensitivity import paper_ratio

#: The parts of the tables the sentences speak of: each case's figures of one controller (12 figures each).
PARTS = tuple((case, controller) for case in CASES for controller in ("LQR", "SMC"))
#: A part counts as explained by a fit with more than this share of its figures within 2×.
EXPLAINED_SHARE = 0.5
#: The file names of the waveform figure, of the figures' factors and of the errors under the winning fit.
FIGURE = "candidates_lag.png"
FACTORS_FIGURE = "candidates_factors.png"
ERRORS_FIGURE = "candidates_errors.png"


def part_within(runs: list[RunResult], plant: str, published: dict = PAPER_TABLES) -> dict[str, int]:
    """Per part of the tables (:data:`PARTS`), how many of its 12 figures the plant's runs give within 2×."""
    factors = figure_factors(runs, plant, published)
    return {f"{case} {controller}": sum(f <= math.log10(WITHIN_FACTOR) for (c, _, ctl, _), f in factors.items()
                                        if (c, ctl) == (case, controller))
            for case, controller in PARTS}


def _fit_row(fit) -> dict:
    """The row of one :class:`~.fitting.Fit` before its scores."""
    value, _, reached = fit.best()
    known, candidate = math.isfinite(value), fit.candidate
    end = known and fit.short_of_target
    return {"candidate": candidate.label, "field": candidate.field, "target": fit.target, "plant": fit.plant,
            "value": value if known else None, "short_of_target": end, "why": candidate.why,
            "value_text": "—" if not known else candidate.shown(value) + (" (below the target over the range)"
                                                                          if end else ""),
            "reached": reached}


def selection_rows(runs: list[RunResult], fits: list, published: dict = PAPER_TABLES, pair: dict | None = None,
                   phases: tuple[float, ...] = ()) -> list[dict]:
    """One row per fit (each a :class:`~.fitting.Fit`), one for the declared plant (no fit) first and one for the
    pair fit (``pair``: :meth:`~.fitting.PairFit.describe`) last, with their scores against the ``published``
    tables (the paper's, or a synthetic set of the same shape).  A fit whose runs were repeated at the encoder
    ``phases`` (:func:`~.experiments.replica_plant`) also has the range of its count within 2× over them."""
    def scored(row: dict) -> dict:
        row.update(score=score(runs, row["plant"], published), parts=part_within(runs, row["plant"], published))
        again = [score(runs, replica_plant(p, row["plant"]), published) for p in phases]
        if again and all(s["runs"] for s in again):
            counts = [row["score"]["within_2x"]] + [s["within_2x"] for s in again]
            row["within_2x_over_phases"] = [min(counts), max(counts)]
        return row

    rows = [scored({"candidate": "none (declared)", "field": None, "target": None, "plant": "declared",
                    "value": None, "value_text": "—", "reached": None})]
    rows += [scored(_fit_row(fit)) for fit in fits]
    if pair is not None:
        shown = [by_field(f).shown(v) for f, v in zip(pair["fields"], pair["values"], strict=True)]
        rows.append(scored({"candidate": " + ".join(pair["labels"]), "field": "+".join(pair["fields"]),
                            "target": "both", "plant": pair["plant"], "value": pair["values"],
                            "value_text": " and ".join(shown), "reached": None}))
    return rows


def _names(rows: list[dict]) -> str:
    """"a, b and c" of the rows' candidates and targets."""
    names = [f"{r['candidate']} fitted to the {r['target']}" for r in rows]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _over_phases(row: dict) -> str:
    low, high = row.get("within_2x_over_phases", (None, None))
    if low is None:
        return ""
    return f" (over the encoder phases: {low} of 48)" if low == high else f" ({low}-{high} over the encoder phases)"


def selection_sentences(rows: list[dict]) -> list[str]:
    """What the evidence favours, in plain sentences from the rows' numbers."""
    declared, fits = rows[0], [r for r in rows[1:] if r["value"] is not None and r["target"] != "both"]
    out = [f"Under the declared assumptions {declared['score']['within_2x']} of the 48 published figures come "
           f"within a factor {WITHIN_FACTOR:g}."]
    best = {target: ranked([r for r in fits if r["target"] == target])[0] for target in FIT_TARGETS
            if any(r["target"] == target for r in fits)}
    for target, row in best.items():
        s, cycles = row["score"], row["score"]["limit_cycles"]
        ratio = s["smc_lqr_mse_ratio"]
        out.append(
            f"Fitted to the {target}'s x MSE of Table II, the {row['candidate']} ({row['value_text']}) explains the "
            f"most: {s['within_2x']} of 48 within {WITHIN_FACTOR:g}×{_over_phases(row)}, median factor "
            f"{10 ** s['median_log10_factor']:.3g}, {s['orderings_kept']} of {s['orderings']} of the paper's "
            f"orderings"
            + ("" if ratio is None else f", an SMC/LQR x MSE ratio of {ratio:.3g} (the paper's {paper_ratio():.2f})")
            + (f"; {cycles} of its runs are limit cycles, so its figures measure a cycle, not tracking" if cycles
               else "") + ".")
    winners = list(best.values())
    if len(winners) == 2 and winners[0]["field"] == winners[1]["field"]:
        out.append(f"The same effect wins for both figures, but at two values ({winners[0]['value_text']} and "
                   f"{winners[1]['value_text']}): one value does not give both.")
    if any(r["field"] == "log_time_offset_s" for r in winners):
        out.append("A log time offset delays the logged measurement against the reference for any controller alike: "
                   "under it the two controllers' errors are nearly the reference's own change over the offset, so "
                   "the tables would then measure how the errors were logged, not how the loops track; an offset "
                   "of 0.1-0.2 s is 100-200 samples at 1 kHz, far more than a stable loop's latency.")
    pair = next((r for r in rows if r["target"] == "both"), None)
    if pair is not None:
        hit = pair["score"]["targets_within_10_percent"]
        out.append(f"The pair {pair['candidate']} ({pair['value_text']}), fitted together to both figures, gives "
                   f"{pair['score']['within_2x']} of 48 within {WITHIN_FACTOR:g}× (median factor "
                   f"{10 ** pair['score']['median_log10_factor']:.3g}), keeps {pair['score']['orderings_kept']} of "
                   f"{pair['score']['orderings']} orderings, and reaches "
                   + (" and ".join(f"the {t}'s figure" for t, ok in hit.items() if ok) or "neither figure")
                   + " within 10 %.")
    for part in (f"{c} {ctl}" for c, ctl in PARTS):
        most = max(r["parts"][part] for r in fits or rows)
        top = [r for r in fits or rows if r["parts"][part] == most]
        if most > EXPLAINED_SHARE * 12 and most > declared["parts"][part]:
            out.append(f"Case {part}: best explained by {_names(top)} ({most} of its 12 figures within "
                       f"{WITHIN_FACTOR:g}×).")
        else:
            out.append(f"Case {part}: no candidate explains it (at most {most} of its 12 figures within "
                       f"{WITHIN_FACTOR:g}×, where the declared plant gives {declared['parts'][part]}).")
    return out


def selection_figure(runs: list[RunResult], rows: list[dict]) -> bytes:
    """The velocity lag of each experiment and controller: the paper's beside the declared runs' and each fit's,
    one panel per target figure (the pair dashed in both); a hollow marker is a limit cycle, and a run that stopped
    or whose error leads the reference (lag ≤ 0) has no marker."""
    labels = [(c, k, ctl) for c in CASES for k in TRAJECTORIES for ctl in ("LQR", "SMC")]
    x = np.arange(len(labels))
    figure = new_figure((12.0, 7.0))
    axes = figure.subplots(len(FIT_TARGETS), 1, sharex=True)
    for ax, target in zip(np.atleast_1d(axes), FIT_TARGETS, strict=True):
        ax.plot(x, [paper_lag_s(*label) for label in labels], "ks-", lw=2.5, label="paper (read as a lag)")
        shown = [rows[0]] + [r for r in rows[1:] if r["target"] in (target, "both") and r["value"] is not None]
        for k, row in enumerate(shown):
            lags, cycle = [], []
            for label in labels:
                run = find_run(runs, *label, row["plant"])
                lag = None if run is None or run.signature is None else run.signature.get("lag_s")
                lags.append(lag if lag is not None and lag > 0 else np.nan)
                cycle.append(bool(run is not None and run.signature and run.signature.get("limit_cycle")))
            color, lags, cycle = f"C{k % 10}", np.array(lags), np.array(cycle)
            dashed = row["target"] == "both"
            ax.plot(x, lags, "--" if dashed else "-", color=color, lw=1.6 if dashed else 0.9,
                    label=row["candidate"] + (f" ({row['value_text']})" if row["value"] is not None else ""))
            ax.plot(x[~cycle], lags[~cycle], "o", color=color, ms=5)
            ax.plot(x[cycle], lags[cycle], "o", mfc="none", color=color, ms=7)
        ax.set_yscale("log")
        ax.set_ylabel("velocity lag [s]")
        ax.set_title(f"fitted to the {target}'s x MSE (Table II); hollow: a limit cycle", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_xticks(x, [f"{c} {k[:6]}.\n{ctl}" for c, k, ctl in labels], fontsize=8)
    return png_bytes(figure)


def factors_figure(runs: list[RunResult], rows: list[dict], published: dict = PAPER_TABLES) -> bytes:
    """Each of the 48 figures as the declared plant, the primary fit (the 'fitted' plant), each target's winning
    fit and the pair give it, divided by the published one (log scale; the band is within 2×; a figure of the other
    sign or of a stopped run has no marker), grouped by experiment and controller."""
    shown = [rows[0]] + [ranked([r for r in rows[1:] if r["target"] == t and r["value"] is not None])[0]
                         for t in FIT_TARGETS if any(r["target"] == t and r["value"] is not None for r in rows)]
    shown += [r for r in rows if r["target"] == "both" or (r["plant"] == "fitted" and r not in shown)]
    keys = [(c, k, ctl, name) for (c, k, ctl) in published for name in METRICS[k]]
    figure = new_figure((12.0, 4.5))
    ax = figure.subplots()
    ax.axhspan(1 / WITHIN_FACTOR, WITHIN_FACTOR, color="0.9", label=f"within {WITHIN_FACTOR:g}×")
    ax.axhline(1.0, color="k", lw=0.8)
    x = np.arange(len(keys))
    for k, row in enumerate(shown):
        ratios = []
        for case, kind, controller, name in keys:
            run = find_run(runs, case, kind, controller, row["plant"])
            value, printed = (None if run is None else run.metric(name)), published[(case, kind, controller)][
                PAPER_KEY[name]]
            ratios.append(value / printed if value is not None and value * printed > 0 else np.nan)
        label = row["candidate"] + ("" if row["target"] in (None, "both") else f" fitted to the {row['target']}")
        ax.plot(x + 0.15 * (k - len(shown) / 2), ratios, "o^sD"[k % 4], color=f"C{k}", ms=5, ls="none",
                label=label + (f" ({row['value_text']})" if row["value"] is not None else ""))
    for edge in range(6, len(keys), 6):
        ax.axvline(edge - 0.5, color="0.6", lw=0.5)
    ax.set_yscale("log")
    ax.set_ylabel("simulated / published")
    ax.set_xticks([6 * g + 2.5 for g in range(len(keys) // 6)],
                  [f"{c} {k[:6]}. {ctl}" for (c, k, ctl) in published], fontsize=8)
    ax.set_xlabel("the six figures of each experiment and controller: max x, max y, min x, min y, MSE x, MSE y "
                  "(φ, θ for orientation)", fontsize=8)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return png_bytes(figure)


def _run_name(case: str, kind: str, controller: str, plant: str) -> str:
    """A table run's file stem (:attr:`~.experiments.RunSpec.name` of the paper's SMC or LQR)."""
    return f"{case}_{kind}_{controller}_{plant}"


def errors_figure(series: dict[str, bytes], winner: dict, published: dict = PAPER_TABLES) -> bytes:
    """The first error component of Eq. (40) as logged (x in mm, or φ in degrees) over each experiment, the
    declared runs' beside the winning fit's (``winner``, a row of :func:`selection_rows`), with the paper's max and
    min of the same component dashed."""
    figure = new_figure((12.0, 6.5))
    axes = figure.subplots(2, 2)
    for ax, (case, kind) in zip(axes.flat, [(c, k) for c in CASES for k in TRAJECTORIES], strict=True):
        column, scale, unit = (0, 1e3, "mm") if kind == "translation" else (3, 180 / math.pi, "deg")
        for k, controller in enumerate(("LQR", "SMC")):
            for plant, style in (("declared", ":"), (winner["plant"], "-")):
                data = np.load(io.BytesIO(series[f"runs/{_run_name(case, kind, controller, plant)}.npz"]))
                label = f"{controller}, " + ("declared" if plant == "declared" else winner["candidate"])
                ax.plot(data["time_s"], data["eq40_error"][:, column] * scale, style, color=f"C{k}", lw=1.0,
                        label=label)
            name = METRICS[kind]
            for key in (name[0], name[2]):
                ax.axhline(published[(case, kind, controller)][PAPER_KEY[key]] * (1e3 if unit == "mm" else 1.0),
                           color=f"C{k}", ls="--", lw=0.8)
        ax.set_title(f"case {case}, {kind}: {'x' if column == 0 else 'φ'} error; dashed: the paper's max, min",
                     fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"Eq. (40) error [{unit}]")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    figure.suptitle(f"The logged error under the winning fit ({winner['candidate']}, {winner['value_text']}) and "
                    "under the declared assumptions", fontsize=10)
    return png_bytes(figure)


def _figure_cells(row: dict) -> list[str]:
    s, phases = row["score"], row.get("within_2x_over_phases")
    word = {True: "yes", False: "no", None: "—"}
    reached = (word[row["reached"]] if row["target"] != "both" else
               ", ".join(f"{t} {word[ok]}" for t, ok in s["targets_within_10_percent"].items()))
    worst = ("∞" if not math.isfinite(s["worst_log10_factor"]) else "> 10⁴"
             if s["worst_log10_factor"] > 4 else f"{10 ** s['worst_log10_factor']:.3g}")
    median = f"{10 ** s['median_log10_factor']:.3g}" if math.isfinite(s["median_log10_factor"]) else "∞"
    within = f"{s['within_2x']}" + ("" if phases is None else
                                    f" ({phases[0]}-{phases[1]})" if phases[0] != phases[1] else f" ({phases[0]})")
    ratio = "—" if s["smc_lqr_mse_ratio"] is None else f"{s['smc_lqr_mse_ratio']:.3g}"
    return [row["candidate"], row["target"] or "—", row["value_text"], reached, within, median, worst,
            f"{s['orderings_kept']}/{s['orderings']}", ratio]


def _waveform_cells(row: dict) -> list[str]:
    s = row["score"]

    def factor(key: str) -> str:
        return "—" if s[key] is None else f"{10 ** s[key]:.3g}"

    share = "—" if s["median_share_at_reference"] is None else f"{100 * s['median_share_at_reference']:.0f}"
    return [row["candidate"], row["target"] or "—", factor("median_log10_lag"), factor("median_log10_crest"), share,
            f"{s['runs']}", f"{s['limit_cycles']}"]


def selection_section(report: Report, rows: list[dict], figures: dict[str, bytes]) -> None:
    """The section: what it does, the sentences, the two tables, the figure and the candidates."""
    report.heading("Which unmodelled effect explains the paper's tables")
    report.paragraph(
        "Each candidate is one physical scalar, fitted by bracketing to ONE published figure chosen beforehand "
        "(the LQR's x MSE of Table II, and separately the SMC's); the eight runs at the fitted value then predict "
        "all 48 figures. A fit is scored on those figures (within a factor 2, median and worst factor), on the "
        "paper's eight orderings (SMC below LQR in each experiment, case II below case I for each controller and "
        "trajectory) and on the waveform: the velocity lag and the crest factor max|e|/rms of the error against "
        "the paper's (as factors), and the share of its power at the reference frequency (a run with little of it "
        "and its commands at the torque limit is a limit cycle). The winning fit of each figure runs again at "
        "±⅓ encoder count; the pair fits the overall winner and the best other candidate on the other figure "
        "together, by alternating searches.")
    for sentence in selection_sentences(rows):
        report.paragraph(sentence)
    report.table(["candidate", "fitted to", "value", "target ±10 %", "within 2×", "median ×", "worst ×",
                  "orderings", "SMC/LQR"],
                 [_figure_cells(r) for r in rows],
                 "The fits against the 48 figures. 'within 2×': how many of the 48 (in brackets, over the encoder "
                 "phases); a factor × is max(x/paper, paper/x), ∞ for a figure of a stopped run or of the other "
                 "sign; 'orderings': the paper's eight kept; 'SMC/LQR': the x MSE ratio of case I translation "
                 f"(the paper's {paper_ratio():.2f})")
    report.table(["candidate", "fitted to", "lag ×", "crest ×", "power at ω [%]", "finished", "limit cycles"],
                 [_waveform_cells(r) for r in rows],
                 "The fits' waveforms against the paper's signature, medians over the finished runs: the factors "
                 "of the velocity lag and of the crest factor max|e|/rms, the share of the error's power at the "
                 "reference frequency ω; the runs that finished (of 8) and the limit cycles among them")
    if FACTORS_FIGURE in figures:
        report.figure(FACTORS_FIGURE, "Each published figure as the declared plant, the primary (latency) fit, the "
                                      "winning fits and the pair give it, over the paper's")
    if ERRORS_FIGURE in figures:
        report.figure(ERRORS_FIGURE, "The logged error over each experiment under the winning fit of the LQR's "
                                     "figure and under the declared assumptions, against the paper's extremes")
    if FIGURE in figures:
        report.figure(FIGURE, "The velocity lag of each run's Eq. (40) error against the paper's, per fit")
    report.table(["candidate", "range", "why it might be there"],
                 [[c.label, f"{c.shown(c.low)} to {c.shown(c.high)}" + (", log scale" if c.log else ""), c.why]
                  for c in (by_field(r["field"]) for r in rows[1:] if r["target"] == next(iter(FIT_TARGETS)))],
                 "The candidates: each an Assumptions field, searched over its physical range")


def selection_outputs(report: Report, runs: dict[str, list[RunResult]], series: dict[str, bytes], context: dict,
                      figures: dict[str, bytes]) -> tuple[list[dict], dict[str, bytes]]:
    """The section of a reproduction's report (:func:`selection_section`) from the job's runs (by tag), their time
    series (``runs/<name>.npz`` → bytes) and its context (its fits, pair and replica phases): the rows and the
    figures with the section's added."""
    chosen = runs["table"] + runs["candidate"] + runs.get("replica", [])
    rows = selection_rows(chosen, context["fits"], pair=context.get("pair"), phases=context.get("replica_phases", ()))
    figures = {**figures, FIGURE: selection_figure(chosen, rows), FACTORS_FIGURE: factors_figure(chosen, rows)}
    fitted = ranked([r for r in rows[1:] if r["target"] == "LQR" and r["value"] is not None])
    winner = fitted[0] if fitted else None
    if winner is not None and all(f"runs/{_run_name(c, k, ctl, p)}.npz" in series for (c, k, ctl) in PAPER_TABLES
                                  for p in ("declared", winner["plant"])):
        figures[ERRORS_FIGURE] = errors_figure(series, winner)
    selection_section(report, rows, figures)
    return rows, figures
