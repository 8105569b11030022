"""The searches of the model selection (:mod:`.candidates`): one scalar bracketed to one published figure
(:class:`ScalarSearch`), one candidate fitted to one target figure (:class:`Fit`) and two fitted together to both
(:class:`PairFit`).  The job (:mod:`rss6_pin.analysis.reproduction.job`) runs their probes on its executor and
feeds the results back."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from rss6_pin.design import Design
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.sim.assumptions import Assumptions

from .candidates import FIT_TARGETS, PRIMARY_FIT, Candidate, by_field, fit_plant
from .experiments import PAPER_KEY, RunSpec


class RunSettings(Protocol):
    """What a fit reads of the job's settings (:class:`~.job.ReproduceSettings`)."""

    assumptions: Assumptions
    duration_fraction: float
    fit_rounds: int

    @property
    def substeps(self) -> int: ...


@dataclass
class ScalarSearch:
    """Search of one scalar x in [lower, upper] whose (increasing) metric reaches ``target``, two probes a round.

    A run that diverges counts as "too much".  While the metric is not known at both ends of the bracket, a
    round splits it in three with two probes run in parallel.  Once it is, the next probes sit on either side of
    the point where log(metric) interpolated linearly between the ends meets log(target), a tenth of the bracket
    apart (regula falsi with a safety margin), so that a smooth metric's bracket shrinks about tenfold a round.
    """

    target: float
    lower: float
    upper: float
    rounds: int
    tried: dict[float, float] = field(default_factory=dict)
    done_rounds: int = 0

    def probes(self) -> list[float]:
        low, high = self.tried.get(self.lower), self.tried.get(self.upper)
        width = self.upper - self.lower
        if not (low is not None and high is not None and 0 < low < self.target < high < np.inf):
            return [self.lower + width * k / 3 for k in (1, 2)]
        share = np.log(self.target / low) / np.log(high / low)
        centre = self.lower + width * float(np.clip(share, 0.1, 0.9))
        return [centre - width / 20, centre + width / 20]

    def update(self, results: dict[float, float]) -> None:
        """Narrow the interval with the two probes' metric values (inf for a diverged run)."""
        self.tried.update(sorted(results.items()))  # in x's order, whichever probe finished first
        low, high = sorted(results)
        if results[high] < self.target:
            self.lower = high
        elif results[low] < self.target:
            self.lower, self.upper = low, high
        else:
            self.upper = low
        self.done_rounds += 1

    @property
    def finished(self) -> bool:
        return self.done_rounds >= self.rounds

    def best(self) -> tuple[float, float, bool]:
        """(x, its metric value, whether the target is within 10 %) among the finite probes."""
        finite = {x: v for x, v in self.tried.items() if np.isfinite(v) and v > 0}
        if not finite:
            return float("nan"), float("nan"), False
        x = min(finite, key=lambda t: abs(np.log(finite[t] / self.target)))
        return x, finite[x], bool(abs(np.log(finite[x] / self.target)) < np.log(1.1))


def _target_value(target: str, published: dict) -> float:
    """The published value of a fit's target figure (:data:`~.candidates.FIT_TARGETS`)."""
    case, kind, controller, metric = FIT_TARGETS[target]
    return published[(case, kind, controller)][PAPER_KEY[metric]]


@dataclass
class Fit:
    """One candidate fitted to one target figure: its search on the unit variable of :meth:`Candidate.value`, and
    the probes of the round in flight.  A stage of a :class:`PairFit` carries the other candidate's value in
    ``base`` and the pair's plant label in ``label``."""

    candidate: Candidate
    target: str
    search: ScalarSearch
    round_results: dict[float, float] = field(default_factory=dict)
    base: Assumptions | None = None
    label: str | None = None

    @property
    def key(self) -> tuple[str, str]:
        return self.candidate.field, self.target

    @property
    def figure(self) -> tuple[str, str, str, str]:
        """The target figure: (case, trajectory, controller, metric)."""
        return FIT_TARGETS[self.target]

    @property
    def plant(self) -> str:
        """The label of the fit's eight runs (:func:`~.candidates.fit_plant`, or its pair's)."""
        return self.label or fit_plant(*self.key)

    def assumptions(self, base: Assumptions, unit: float) -> Assumptions:
        """``base`` (or the fit's own) with the candidate at ``unit`` of its search."""
        return dataclasses.replace(self.base or base, **{self.candidate.field: self.candidate.value(unit)})

    def spec(self, unit: float, design: Design, settings: RunSettings) -> RunSpec:
        """The run of the target figure at ``unit`` of the search."""
        case, kind, controller, _ = self.figure
        value = self.candidate.value(unit) * self.candidate.display
        prefix = "" if self.label is None else f"{self.label}-"
        return RunSpec(case, kind, controller, settings.duration_fraction * paper_trajectory(case, kind).period_s,
                       self.assumptions(settings.assumptions, unit), f"fit-{prefix}{self.candidate.short}"
                       f"@{self.target}-{value:.4g}", design, substeps=settings.substeps)

    def best(self) -> tuple[float, float, bool]:
        """(the fitted value, SI; the target figure there; whether it is within 10 %): :meth:`ScalarSearch.best`."""
        unit, value, reached = self.search.best()
        return (self.candidate.value(unit) if np.isfinite(unit) else float("nan")), value, reached

    @property
    def short_of_target(self) -> bool:
        """Whether every probe stayed below the target figure: nowhere in its range does the candidate make the
        errors as large as the paper's (the fitted value is then the probe that came closest)."""
        tried = self.search.tried.values()
        return bool(tried) and all(v < self.search.target for v in tried)

    def tried(self) -> dict[float, float]:
        """Each probed value (SI) → the target figure there (inf: the run stopped)."""
        return {self.candidate.value(u): v for u, v in self.search.tried.items()}


#: Cycles of a :class:`PairFit`: each fits its two candidates once, one after the other.  Two, so that the first
#: candidate is fitted again with the second at its pair value (one cycle fits the first with the second still at
#: its single fit's value).
PAIR_CYCLES = 2
#: The plant label of the pair fit's eight runs.
PAIR_PLANT = "pair"


@dataclass
class PairFit:
    """Two candidates fitted together to the two target figures (:data:`~.candidates.FIT_TARGETS`): alternating
    one-scalar searches (block coordinate descent), each stage fitting one of the two to its figure while the other
    holds its latest value, from the values of their single fits, :data:`PAIR_CYCLES` cycles.

    ``members`` are (candidate, target) twice: the better of the two targets' winners, and the best fit of another
    candidate to the other figure (chosen by the job once the single fits are in)."""

    members: tuple[tuple[Candidate, str], tuple[Candidate, str]]
    values: dict[str, float]
    stage: int = 0

    def next_fit(self, settings: RunSettings, published: dict) -> Fit | None:
        """The next stage's fit, or None after the last."""
        if self.stage >= 2 * PAIR_CYCLES:
            return None
        candidate, target = self.members[self.stage % 2]
        held = {f: v for f, v in self.values.items() if f != candidate.field}
        return Fit(candidate, target, ScalarSearch(_target_value(target, published), 0.0, 1.0, settings.fit_rounds),
                   base=dataclasses.replace(settings.assumptions, **held), label=PAIR_PLANT)

    def assumptions(self, base: Assumptions) -> Assumptions:
        return dataclasses.replace(base, **self.values)

    def describe(self) -> dict:
        """The pair for the report: its candidates, their targets and fitted values (SI)."""
        return {"fields": [c.field for c, _ in self.members], "labels": [c.label for c, _ in self.members],
                "targets": [t for _, t in self.members], "displays": [c.display for c, _ in self.members],
                "values": [self.values[c.field] for c, _ in self.members], "plant": PAIR_PLANT}


def single_fits(candidates: tuple[str, ...], rounds: int, published: dict = PAPER_TABLES) -> list[Fit]:
    """Every candidate (Assumptions fields) fitted to each target figure of ``published``, ``rounds`` rounds each,
    the primary fit (:data:`~.candidates.PRIMARY_FIT`, always run) first."""
    fields = (PRIMARY_FIT[0], *(f for f in candidates if f != PRIMARY_FIT[0]))
    out = [Fit(by_field(f), t, ScalarSearch(_target_value(t, published), 0.0, 1.0, rounds))
           for f in fields for t in FIT_TARGETS]
    return sorted(out, key=lambda fit: (fit.key != PRIMARY_FIT))
