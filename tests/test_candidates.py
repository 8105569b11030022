"""The reproduction as model selection (analysis/reproduction/candidates.py): the candidates' searches, the scores
on runs with known figures, and the fit-then-predict protocol on a synthetic "paper" the simulator makes under a
known candidate value."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rss6_pin import Design
from rss6_pin.analysis.executor import Executor
from rss6_pin.analysis.reproduction.candidates import (
    CANDIDATES,
    FIT_TARGETS,
    by_field,
    orderings,
    paper_orderings,
    score,
)
from rss6_pin.analysis.reproduction.experiments import METRICS, PAPER_KEY, RunResult, run_experiment
from rss6_pin.analysis.reproduction.job import ReproduceSettings, run_selection
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.sim.assumptions import Assumptions

DESIGN = Design.paper()


@pytest.mark.parametrize("candidate", CANDIDATES, ids=[c.field for c in CANDIDATES])
def test_each_search_runs_over_the_candidates_range_from_its_smaller_errors(candidate):
    """Unit 0 is the end of the range with the smaller errors (the declared side), unit 1 the other; the mapping is
    monotone, and every value is one the Assumptions record accepts."""
    ends = (candidate.value(0.0), candidate.value(1.0))
    assert sorted(ends) == pytest.approx([candidate.low, candidate.high], rel=1e-12)
    assert (ends[0] < ends[1]) is candidate.grows
    units = [k / 10 for k in range(11)]
    values = [candidate.value(u) for u in units]
    assert values == sorted(values, reverse=not candidate.grows)
    for value in values:
        dataclasses.replace(Assumptions(), **{candidate.field: value})


def _runs_with(figures: dict, plant: str) -> list[RunResult]:
    """Finished runs whose Eq. (40) metrics are ``figures`` (keyed as the paper's tables are)."""
    return [RunResult(case, kind, controller, plant, 1.0,
                      estimated={name: figures[(case, kind, controller)][PAPER_KEY[name]] for name in METRICS[kind]},
                      signature={"lag_s": None, "share_at_reference": None, "limit_cycle": False})
            for (case, kind, controller) in PAPER_TABLES]


def _scaled(factor: float, swap: bool = False) -> dict:
    """The paper's figures times ``factor``; with ``swap`` each experiment's SMC and LQR figures exchanged."""
    out = {}
    for case, kind, controller in PAPER_TABLES:
        other = {"LQR": "SMC", "SMC": "LQR"}[controller] if swap else controller
        out[(case, kind, controller)] = {k: factor * v for k, v in PAPER_TABLES[(case, kind, other)].items()}
    return out


def test_the_papers_own_figures_score_every_figure_and_every_ordering():
    scores = score(_runs_with(PAPER_TABLES, "p"), "p")
    assert (scores["within_2x"], scores["figures"], scores["median_log10_factor"]) == (48, 48, 0.0)
    assert scores["orderings_kept"] == scores["orderings"] == 8 and all(paper_orderings().values())


def test_scores_of_figures_three_times_too_large_and_of_swapped_controllers():
    """×3 is beyond the factor 2 everywhere and keeps every ordering; swapping the controllers keeps the factors of
    and reverses the four SMC-below-LQR orderings."""
    scores = score(_runs_with(_scaled(3.0), "x3"), "x3")
    assert scores["within_2x"] == 0 and scores["median_log10_factor"] == pytest.approx(math.log10(3.0), rel=1e-12)
    assert scores["orderings_kept"] == 8
    swapped = orderings(_runs_with(_scaled(1.0, swap=True), "s"), "s")
    assert [v for k, v in swapped.items() if k.startswith("SMC below")] == [False] * 4
    assert [v for k, v in swapped.items() if k.startswith("II below")] == [True] * 4


def test_a_stopped_run_counts_its_figures_as_not_explained():
    runs = _runs_with(PAPER_TABLES, "p")
    runs[0] = RunResult(runs[0].case, runs[0].trajectory, runs[0].controller, "p", 1.0, diverged_message="stopped")
    scores = score(runs, "p")
    assert scores["within_2x"] == 42 and math.isinf(scores["worst_log10_factor"]) and scores["runs"] == 7


def test_unknown_candidates_are_refused():
    with pytest.raises(InvalidInputError, match="candidates"):
        ReproduceSettings(candidates=("friction",))


def test_the_protocol_recovers_the_candidate_and_value_of_a_synthetic_paper():
    """A synthetic "paper": the eight runs' figures under a torque gain of 0.3 (the rest declared), 2 % of each
    period.  Fitted to either target figure, the torque gain wins among four candidates, at 0.3 within 2 % (the
    bracket's last round puts its two probes a twentieth of the unit either side of the interpolated crossing;
    interpolation on a smooth metric lands within a few tenths of that, about 2 % of the value on the log scale),
    with its median figure within 1 % (figures smooth in the gain move about as much as the value does), and as
    many figures within 2× and orderings kept as any other fit.  A few figures are near zero (the minimum of a
    component that barely changes sign in 0.4 s) and a few peaks nearly equal, so that the counts can miss one or
    two at a value 0.3 % off: they are compared, not fixed."""
    settings = ReproduceSettings(duration_fraction=0.02, fit_rounds=4, smoke=True,
                                 candidates=("latency_s", "torque_gain", "log_time_offset_s", "coulomb_friction_nm"))
    truth = dataclasses.replace(Assumptions(), torque_gain=0.3)
    published = {}
    for spec in settings.table_specs(DESIGN, truth, "truth", certify=False):
        run = run_experiment(spec)[0]
        published[(spec.case, spec.trajectory, spec.controller)] = {PAPER_KEY[k]: v for k, v in run.estimated.items()}
    rows = run_selection(DESIGN, settings, Executor(workers=2), published)
    for target in FIT_TARGETS:
        best = next(r for r in rows[1:] if r["target"] == target)
        assert best["field"] == "torque_gain", [(r["field"], r["target"], r["score"]["within_2x"]) for r in rows]
        assert best["value"] == pytest.approx(0.3, rel=0.02)
        assert 10 ** best["score"]["median_log10_factor"] < 1.01
        for key in ("within_2x", "orderings_kept"):
            assert best["score"][key] == max(r["score"][key] for r in rows if r["target"] == target), key
    assert by_field("torque_gain").log


def test_the_pair_fit_alternates_its_two_candidates_each_holding_the_others_latest_value():
    """Stage k fits member k mod 2 to its own figure with the other member's latest value held in its base; after
    2 × PAIR_CYCLES stages there is none, and the pair's assumptions carry both values."""
    from rss6_pin.analysis.reproduction.fitting import PAIR_CYCLES, PAIR_PLANT, PairFit

    settings = ReproduceSettings()
    offset, gain = by_field("log_time_offset_s"), by_field("torque_gain")
    pair = PairFit(((offset, "LQR"), (gain, "SMC")), {"log_time_offset_s": 0.2, "torque_gain": 0.5})
    for stage in range(2 * PAIR_CYCLES):
        fit = pair.next_fit(settings, PAPER_TABLES)
        member, other = (offset, gain) if stage % 2 == 0 else (gain, offset)
        assert (fit.candidate, fit.target, fit.plant) == (member, "LQR" if stage % 2 == 0 else "SMC", PAIR_PLANT)
        assert getattr(fit.assumptions(Assumptions(), 0.5), other.field) == pair.values[other.field]
        assert getattr(fit.assumptions(Assumptions(), 0.5), member.field) == member.value(0.5)
        pair.values[member.field] = member.value(0.25 + 0.1 * stage)  # what the stage found
        pair.stage += 1
    assert pair.next_fit(settings, PAPER_TABLES) is None
    both = pair.assumptions(Assumptions())
    assert (both.log_time_offset_s, both.torque_gain) == (pair.values["log_time_offset_s"], pair.values["torque_gain"])
