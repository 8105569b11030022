"""``rss6 reproduce``: the paper's experiments on the exact plant under declared assumptions, their sensitivity,
the model selection among candidate unmodelled effects, the stepper's electrical model in the loop, the retuned
SMC.

The job, on the one executor (:mod:`rss6_pin.analysis.executor`; one model per worker, the critical path first):

1. the paper's eight runs (2 cases × 2 trajectories × LQR, SMC) under the declared
   :class:`~rss6_pin.sim.assumptions.Assumptions` (the defaults, or a TOML file's);
2. the sensitivity of the SMC/LQR ranking to Φ, A, the sample time, the torque limit, the latency, the
   Coulomb friction and the current loop, one at a time over a physical range (:mod:`.sensitivity`);
3. the model selection (:mod:`.candidates`, :mod:`.fitting`): each candidate effect fitted to ONE published
   figure, the LQR's x MSE of Table II and separately the SMC's, by a search of two probes per round
   (:class:`~.fitting.ScalarSearch`), the eight runs at each fitted value predicting the 48 figures; the latency
   fitted to the LQR's figure is the primary fit, whose plant is the "fitted" one; then the winning fit of each
   figure again at other encoder phases, and the best pair of candidates fitted to both figures
   (:class:`~.fitting.PairFit`);
4. the stepper's d-q electrical model in the loop against the current source (case I translation);
5. the highest feasible frequency of each path (:mod:`.feasibility`);
6. the SMC retuned from computed bounds on its estimation error (:mod:`.retune`): the bounds over the declared
   region and each experiment's envelope, one task each; then, on the declared and on the fitted plant, the
   retuned SMCs beside the paper's, each run with its certificate, and one run built to break it;
7. the figures, each as soon as its runs are in.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rss6_pin.analysis.executor import LOCAL, Executor, Pool
from rss6_pin.analysis.model_error import search_settings
from rss6_pin.analysis.model_error.error_bounds import Bounds
from rss6_pin.analysis.model_error.search_settings import SearchSettings
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, JobFailedError
from rss6_pin.files import check_output_folder
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import CASE_PAYLOAD_KG
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.records import NOT_IN_JSON
from rss6_pin.sim.assumptions import Assumptions

from .candidates import CANDIDATES, FIT_TARGETS, PRIMARY_FIT, ranked, score
from .experiments import CASES, SUBSTEPS, TRAJECTORIES, RunResult, RunSpec, replica_plant, run_experiment
from .feasibility import highest_feasible_frequency
from .fitting import PAIR_CYCLES, PAIR_PLANT, Fit, PairFit, single_fits
from .retune import (
    BREAK_EXPERIMENT,
    BREAK_PAYLOAD_KG,
    DECLARED_ESTIMATES,
    PAPER_SMC,
    RETUNE_SEARCH,
    bound_regions,
    checked_bounds,
    region_bounds,
    tunings,
)
from .sensitivity import (
    motor_model_specs,
    sensitivity_figure,
    sensitivity_rows,
    sensitivity_specs,
    viscous_friction_specs,
)

#: The jobs named in the manifest of their output folders (:mod:`rss6_pin.files`).
JOB = "reproduce"
RETUNE_JOB = "retune"
#: What the feasible frequencies cost, in the scheduler's unit (seconds of LQR closed loop): about 30, measured.
FREQUENCIES_COST = 30.0
#: The encoders' sub-count phases (Assumptions.encoder_phase_counts) at which the fitted tables run again: with the
#: declared 0, three phases evenly around the count.  Under the fitted latency the LQR runs in a torque-limited
#: limit cycle whose figures depend on where the count boundaries fall, so each prediction comes with its range
#: over the three.
REPLICA_PHASES_COUNTS = (-1 / 3, 1 / 3)


@dataclass(frozen=True)
class ReproduceSettings:
    """What :func:`run_reproduce` runs.

    Parameters
    ----------
    assumptions : Assumptions
        The declared values the paper does not give (default: the record's defaults).
    duration_fraction, sensitivity_fraction : float
        Fraction of each period simulated by the table runs (full 1, quick 0.03) and by the sensitivity
        runs (full 0.25, quick 0.01).
    fit_rounds : int
        Rounds of each candidate's search (full 4, quick 2): thirds, then interpolation
        (:class:`~.fitting.ScalarSearch`).
    candidates : tuple of str
        The Assumptions fields fitted as candidate explanations (default: every one of
        :data:`~.candidates.CANDIDATES`; the primary fit, the latency, always runs).
    feasibility_phases : int
        Phases per period at which the highest feasible frequency checks the torque (full 120, quick 48).
    bound_search : SearchSettings
        Effort of the searches of the retuned SMCs' bounds (full :data:`~.retune.RETUNE_SEARCH`, quick the
        model-error job's quick search).
    smoke : bool
        A smoke run (the :data:`QUICK` preset): its tables are not the reproduction, and the report says so.
    """

    assumptions: Assumptions = field(default_factory=Assumptions)
    duration_fraction: float = 1.0
    sensitivity_fraction: float = 0.25
    fit_rounds: int = 4
    candidates: tuple[str, ...] = tuple(c.field for c in CANDIDATES)
    feasibility_phases: int = 120
    bound_search: SearchSettings = RETUNE_SEARCH
    smoke: bool = False

    def __post_init__(self) -> None:
        for name in ("duration_fraction", "sensitivity_fraction"):
            value = getattr(self, name)
            if not 0 < value <= 10:
                raise InvalidInputError(name, value, "must be in (0, 10]")
        for name in ("fit_rounds", "feasibility_phases"):
            if getattr(self, name) < 1:
                raise InvalidInputError(name, getattr(self, name), "must be >= 1")
        known = tuple(c.field for c in CANDIDATES)
        unknown = sorted(set(self.candidates) - set(known))
        if unknown:
            raise InvalidInputError("candidates", unknown, f"unknown; known: {known}")

    @property
    def substeps(self) -> int:
        return SUBSTEPS

    def fits(self, published: dict = PAPER_TABLES) -> list[Fit]:
        """The fits this job runs (:func:`~.fitting.single_fits`): every candidate to each target figure of
        ``published`` (the paper's tables, or a synthetic set of the same shape), the primary one first."""
        return single_fits(self.candidates, self.fit_rounds, published)

    def table_specs(self, design: Design, assumptions: Assumptions, plant: str,
                    certify: bool = True) -> list[RunSpec]:
        """The paper's eight runs of ``design`` under ``assumptions``, labelled ``plant``; the SMC's with their
        certificate if ``certify``."""
        return [RunSpec(c, k, ctl, self.duration_fraction * paper_trajectory(c, k).period_s, assumptions, plant,
                        design, certify=certify and ctl == "SMC", substeps=self.substeps)
                for c in CASES for k in TRAJECTORIES for ctl in ("LQR", "SMC")]


#: The reproduction, and the smoke run of ``rss6 reproduce --quick`` (3 % of each period, a short sensitivity
#: window, two fit rounds: about a minute).
FULL = ReproduceSettings()
QUICK = ReproduceSettings(duration_fraction=0.03, sensitivity_fraction=0.01, fit_rounds=2, feasibility_phases=48,
                          bound_search=search_settings.QUICK, smoke=True)


@dataclass(frozen=True)
class ReproduceSummary:
    """What :func:`run_reproduce` wrote into ``folder`` and its headline numbers.

    ``ranking`` holds one row per experiment and plant (the SMC's and the LQR's peak errors, the paper's, whether
    the SMC's is lower); ``tables`` is the content of ``tables.json``.
    """

    folder: Path
    files: tuple[str, ...]
    fitted_latency_s: float
    fit_target_reached: bool
    ranking: tuple[dict, ...]
    candidates: tuple[dict, ...]
    tables: dict = field(metadata=NOT_IN_JSON)


class _Scheduler:
    """A priority list that feeds the executor's pool, so that a new fit round never queues behind the long runs.

    A task is a picklable function and its arguments (a run, a figure, the feasible frequencies); among equal
    priorities the costliest starts first.  Only as many tasks as the pool has workers are handed over at a time.
    """

    def __init__(self) -> None:
        self.ready: list[tuple[tuple[int, float], str, Callable, tuple]] = []

    def queue(self, priority: int, tag: str, cost: float, function: Callable, *args) -> None:
        self.ready.append(((priority, -cost), tag, function, args))
        self.ready.sort(key=lambda task: task[0])

    def queue_run(self, priority: int, tag: str, spec: RunSpec) -> None:
        # Measured: an SMC sample costs about two LQR samples, and a sample with the Coulomb friction QP three.
        cost = spec.duration_s * (2.0 if "SMC" in spec.controller else 1.0) * (
            3.0 if spec.assumptions.coulomb_friction_nm > 0 else 1.0)
        self.queue(priority, tag, cost, run_experiment, spec)

    def run(self, pool: Pool, on_result: Callable[[str, tuple, object], None]) -> None:
        """Run every task, and those ``on_result`` queues, on ``pool``."""
        tasks: dict = {}
        while self.ready or tasks:
            while self.ready and len(tasks) < pool.slots:
                _, tag, function, args = self.ready.pop(0)
                tasks[pool.submit(function, *args)] = (tag, args)
            for future in pool.finished():
                tag, args = tasks.pop(future)
                on_result(tag, args, future.result())


class RetunePlan:
    """The retuned SMCs of a job (:mod:`.retune`): their bounds, one task per region, then, for each plant once
    both its assumptions and every bound are known, the retuned runs of the four experiments (the paper's SMC is a
    table run) and, on the declared plant, the run built to break its guarantee."""

    def __init__(self, design: Design, settings: ReproduceSettings,
                 declared: dict[str, Bounds] | None = None) -> None:
        self.design, self.settings = design, settings
        self.regions = bound_regions()
        self.bounds: dict[str, dict[str, Bounds]] = {} if declared is None else {"declared": dict(declared)}
        self.waiting: dict[str, Assumptions] = {}

    def expected(self, plants: tuple[str, ...]) -> int:
        """The tasks it queues for ``plants``: the bound searches and the runs."""
        per_plant = len(CASES) * len(TRAJECTORIES) * (len(DECLARED_ESTIMATES) + 2)
        return len(self.regions) - len(self.bounds) + per_plant * len(plants) + 1

    def start(self, scheduler: _Scheduler) -> None:
        """Queue the bound searches not given, first (the retuned runs wait for them)."""
        for key, region in self.regions.items():
            if key not in self.bounds:
                estimates = DECLARED_ESTIMATES if key == "declared" else ("paper",)
                scheduler.queue(0, f"bounds {key}", 12.0 * len(estimates), region_bounds, self.design, region,
                                estimates, self.settings.bound_search)

    def on_bounds(self, job: _Job, key: str, bounds: tuple[Bounds, ...]) -> str:
        """A region's bounds are in: queue the runs of the plants that waited for the last of them."""
        self.bounds[key] = {b.variant: b for b in bounds}
        if len(self.bounds) == len(self.regions):
            for plant, assumptions in self.waiting.items():
                self._queue(job, plant, assumptions)
        return f"bounds      {key:45s} F max {max(b.F_per_joint_nm.max() for b in bounds):.3f} N·m"

    def plant_ready(self, job: _Job, plant: str, assumptions: Assumptions) -> None:
        """A plant's assumptions are known: queue its runs now, or once the bounds are in."""
        self.waiting[plant] = assumptions
        if len(self.bounds) == len(self.regions):
            self._queue(job, plant, assumptions)

    def _queue(self, job: _Job, plant: str, assumptions: Assumptions) -> None:
        for case in CASES:
            for kind in TRAJECTORIES:
                duration = self.settings.duration_fraction * paper_trajectory(case, kind).period_s
                for tuning in tunings(self.bounds["declared"], self.bounds[f"{case}_{kind}"].get("paper")):
                    if tuning != PAPER_SMC:
                        job.queue_run(1, "retune", RunSpec(case, kind, "SMC", duration, assumptions, plant,
                                                           self.design, smc=tuning, certify=True,
                                                           substeps=self.settings.substeps))
                    if plant == "declared" and (case, kind, tuning.label) == BREAK_EXPERIMENT:
                        job.queue_run(1, "retune", RunSpec(
                            case, kind, "SMC", duration, assumptions, f"declared-{BREAK_PAYLOAD_KG:g}kg",
                            self.design, smc=tuning, payload_kg=BREAK_PAYLOAD_KG, certify=True,
                            substeps=self.settings.substeps))


class _Job:
    """One reproduction while its tasks run: what is done, and what each finished task queues next."""

    def __init__(self, design: Design, settings: ReproduceSettings, say: Callable[[str], None],
                 retune: RetunePlan | None = None, published: dict = PAPER_TABLES) -> None:
        self.design, self.settings, self.say = design, settings, say
        self.fits, self.published = settings.fits(published), published
        self.selection_only = False  # set by start_selection: the primary fit is then one candidate among others
        self.searching = len(self.fits)  # fits whose search goes on
        self.fit_tables: dict[str, int] = {}  # a fit's plant → its table runs in
        self.pair: PairFit | None = None
        self.probing: dict[RunSpec, tuple[Fit, float]] = {}  # a probe's run → its fit and unit
        self.runs: dict[str, list[RunResult]] = {"table": [], "sensitivity": [], "fit": [], "candidate": [],
                                                 "motor": [], "replica": [], "retune": [], "viscous": []}
        self.series: dict[str, bytes] = {}
        self.candidate_series: dict[str, dict[str, bytes]] = {}  # plant → file name → npz
        self.figures: dict[str, bytes] = {}
        self.frequencies: list[dict] = []
        self.scheduler = _Scheduler()
        self.done: dict[RunSpec, tuple[RunResult, bytes | None]] = {}  # every finished simulation, label blanked
        self.sensitivity = sensitivity_specs(settings.assumptions, design, settings.sensitivity_fraction,
                                             settings.substeps)
        self.motor = motor_model_specs(settings.assumptions, design, settings.sensitivity_fraction, settings.substeps)
        self.viscous = viscous_friction_specs(settings.assumptions, design, settings.sensitivity_fraction,
                                              settings.substeps)
        self.retune = retune or RetunePlan(design, settings)
        self.completed = 0
        tables = len(settings.table_specs(design, settings.assumptions, "declared"))
        # Each fit's rounds of two probes and its tables, less the run that is its best probe; the declared and
        # replica tables; the frequencies; the sensitivity and motor runs; a figure per experiment and one more.
        # The pair's stages and its tables; the replicas of the winning fit of each target.
        self.expected = (len(self.fits) * (2 * settings.fit_rounds + tables - 1)
                         + 2 * PAIR_CYCLES * 2 * settings.fit_rounds + tables - 1
                         + tables * (1 + len(REPLICA_PHASES_COUNTS) * (1 + len(FIT_TARGETS))) + 1
                         + len(self.sensitivity) + len(self.motor) + len(self.viscous)
                         + len(CASES) * len(TRAJECTORIES) + 1
                         + self.retune.expected(("declared", "fitted")))

    def progress(self, elapsed_s: float, message: str) -> str:
        """``message`` after the tasks done / expected, the time since the start and an estimate of the rest."""
        total = max(self.expected, self.completed)
        eta = f"ETA {elapsed_s / self.completed * (total - self.completed):4.0f} s" if self.completed else "ETA    ?"
        return f"[{self.completed:3d}/{total} tasks, {elapsed_s:6.1f} s, {eta}] {message}"

    def start_retune(self) -> None:
        """Queue only the retuned SMCs and the paper's SMC beside them, on the declared plant (``rss6 retune``)."""
        self.expected = self.retune.expected(("declared",)) + len(CASES) * len(TRAJECTORIES)
        self.retune.start(self.scheduler)
        self.retune.plant_ready(self, "declared", self.settings.assumptions)
        for spec in self.settings.table_specs(self.design, self.settings.assumptions, "declared"):
            if spec.controller == "SMC":
                self.queue_run(1, "table", spec)

    def start_selection(self) -> None:
        """Queue only the model selection (:func:`run_selection`): the declared tables and every fit."""
        self.selection_only = True
        tables = self.settings.table_specs(self.design, self.settings.assumptions, "declared", certify=False)
        self.expected = len(self.fits) * (2 * self.settings.fit_rounds + len(tables) - 1) + len(tables)
        for fit in self.fits:
            self._queue_probes(fit)
        for spec in tables:
            self.queue_run(1, "table", spec)

    def start(self) -> None:
        """Queue the critical path first: the fit's first round, the declared tables, then the rest."""
        design, settings = self.design, self.settings
        for fit in self.fits:
            self._queue_probes(fit)
        self.retune.start(self.scheduler)
        self.retune.plant_ready(self, "declared", settings.assumptions)
        for spec in settings.table_specs(design, settings.assumptions, "declared"):
            self.queue_run(1, "table", spec)
        self.scheduler.queue(2, "frequencies", FREQUENCIES_COST, feasible_frequencies, design, settings)
        for spec in self.sensitivity:
            self.queue_run(2, "sensitivity", spec)
        for spec in self.motor:
            self.queue_run(2, "motor", spec)
        for spec in self.viscous:
            self.queue_run(2, "viscous", spec)

    def queue_run(self, priority: int, tag: str, spec: RunSpec) -> None:
        """Queue a run, or hand over at once the result of the same simulation under another label (the fitted
        plant's run of the fitted figure is the fit's best probe)."""
        same = self.done.get(dataclasses.replace(spec, plant=""))
        if same is None:
            self.scheduler.queue_run(priority, tag, spec)
        else:
            self._on_run(tag, spec, dataclasses.replace(same[0], plant=spec.plant), same[1])

    def on_result(self, tag: str, args: tuple, result) -> None:
        """A finished task: a figure, the feasible frequencies or a run."""
        self.completed += 1
        if tag.startswith("figure "):
            self.figures[tag.removeprefix("figure ")] = result
            self.say(tag)
        elif tag == "frequencies":
            self.frequencies.extend(result)
            self.say("highest feasible frequencies")
        elif tag.startswith("bounds "):
            self.say(self.retune.on_bounds(self, tag.removeprefix("bounds "), result))
        else:
            self._on_run(tag, args[0], *result)

    def _on_run(self, tag: str, spec: RunSpec, result: RunResult, npz: bytes | None) -> None:
        from .report import run_figure

        self.done[dataclasses.replace(spec, plant="")] = result, npz
        self.runs[tag].append(result)
        if npz is not None and tag in ("table", "motor", "retune"):
            self.series[f"runs/{spec.name}.npz"] = npz
        if npz is not None and tag == "candidate":  # kept in memory: only the winning fits' are written
            self.candidate_series.setdefault(spec.plant, {})[f"runs/{spec.name}.npz"] = npz
        self.say(f"{tag:11s} {spec.name:45s} {'ok' if result.finished else 'diverged'}")
        if tag == "table" and spec.plant == "declared" and not self.selection_only:
            names = [f"runs/{spec.case}_{spec.trajectory}_{c}_declared.npz" for c in ("LQR", "SMC")]
            if all(name in self.series for name in names):
                self.scheduler.queue(0, f"figure errors_case{spec.case}_{spec.trajectory}.png", 0.0, run_figure,
                                     *(self.series[name] for name in names), spec.case, spec.trajectory, "declared")
        if tag == "sensitivity" and len(self.runs[tag]) == len(self.sensitivity):
            self.scheduler.queue(0, "figure sensitivity.png", 0.0, sensitivity_figure,
                                 sensitivity_rows(self.runs[tag], self.settings.assumptions))
        if tag == "fit":
            self._on_fit_run(spec, result)
        if tag in ("table", "candidate") and spec.plant in self.fit_tables:
            self.fit_tables[spec.plant] += 1
            self._after_single_fits()

    def _queue_probes(self, fit: Fit) -> None:
        """The next round of a fit's search (the primary fit's first: the retune's fitted plant waits for it)."""
        for unit in fit.search.probes():
            spec = fit.spec(unit, self.design, self.settings)
            self.probing[dataclasses.replace(spec, plant="")] = fit, unit
            self.queue_run(0 if fit.key == PRIMARY_FIT else 1, "fit", spec)

    def _on_fit_run(self, spec: RunSpec, result: RunResult) -> None:
        """Two probes make a round; then the next round, or the fit's tables at its fitted value."""
        fit, unit = self.probing[dataclasses.replace(spec, plant="")]
        fit.round_results[unit] = result.metric(fit.figure[3]) if result.finished else np.inf
        if len(fit.round_results) < 2:
            return
        fit.search.update(fit.round_results)
        fit.round_results = {}
        if not fit.search.finished:
            self._queue_probes(fit)
            return
        if fit.label == PAIR_PLANT:
            self._on_pair_stage(fit)
            return
        self.searching -= 1
        unit = fit.search.best()[0]
        if not np.isfinite(unit):
            self._after_single_fits()
            return
        fitted = fit.assumptions(self.settings.assumptions, unit)
        self.fit_tables[fit.plant] = 0
        if fit.key != PRIMARY_FIT or self.selection_only:
            for run_spec in self.settings.table_specs(self.design, fitted, fit.plant, certify=False):
                self.queue_run(2, "candidate", run_spec)
            return
        for run_spec in self.settings.table_specs(self.design, fitted, "fitted"):
            self.queue_run(1, "table", run_spec)
        self.retune.plant_ready(self, "fitted", fitted)
        for phase in REPLICA_PHASES_COUNTS:
            replica = dataclasses.replace(fitted, encoder_phase_counts=phase)
            for run_spec in self.settings.table_specs(self.design, replica, replica_plant(phase), certify=False):
                self.queue_run(1, "replica", run_spec)

    def winners(self) -> dict[str, Fit]:
        """The best single fit of each target figure (:func:`~.candidates.ranked`) among those with tables."""
        runs = self.runs["table"] + self.runs["candidate"]
        out = {}
        for target in FIT_TARGETS:
            rows = [{"fit": f, "score": score(runs, f.plant, self.published)} for f in self.fits
                    if f.target == target and f.plant in self.fit_tables]
            if rows:
                out[target] = ranked(rows)[0]["fit"]
        return out

    def _after_single_fits(self) -> None:
        """Once every single fit's search and tables are in (not in the selection alone): the winners' replicas at
        the other encoder phases, and the pair fit (:class:`~.fitting.PairFit`)."""
        if (self.selection_only or self.searching or self.pair is not None
                or any(n < len(CASES) * len(TRAJECTORIES) * 2 for n in self.fit_tables.values())):
            return
        winners = self.winners()
        for fit in {f.plant: f for f in winners.values()}.values():
            if fit.plant == "fitted":
                continue  # the primary fit has its replicas
            fitted = fit.assumptions(self.settings.assumptions, fit.search.best()[0])
            for phase in REPLICA_PHASES_COUNTS:
                replica = dataclasses.replace(fitted, encoder_phase_counts=phase)
                for run_spec in self.settings.table_specs(self.design, replica, replica_plant(phase, fit.plant),
                                                          certify=False):
                    self.queue_run(1, "replica", run_spec)
        self.start_pair(winners)

    def start_pair(self, winners: dict[str, Fit]) -> None:
        """The pair fit: the better of the two targets' winners, and the best fit of another candidate to the other
        target; none if no such fit has tables."""
        runs = self.runs["table"] + self.runs["candidate"]
        if not winners:
            return
        first = ranked([{"fit": f, "score": score(runs, f.plant, self.published)} for f in winners.values()])[0]["fit"]
        others = [{"fit": f, "score": score(runs, f.plant, self.published)} for f in self.fits
                  if f.target != first.target and f.candidate != first.candidate and f.plant in self.fit_tables]
        if not others:
            return
        second = ranked(others)[0]["fit"]
        self.pair = PairFit(((first.candidate, first.target), (second.candidate, second.target)),
                            {f.candidate.field: f.best()[0] for f in (first, second)})
        self._queue_probes(self.pair.next_fit(self.settings, self.published))

    def _on_pair_stage(self, fit: Fit) -> None:
        """A stage of the pair fit is done: its value is kept (if it found one), then the next stage or the
        pair's tables."""
        value = fit.best()[0]
        if np.isfinite(value):
            self.pair.values[fit.candidate.field] = value
        self.pair.stage += 1
        following = self.pair.next_fit(self.settings, self.published)
        if following is not None:
            self._queue_probes(following)
            return
        for run_spec in self.settings.table_specs(self.design, self.pair.assumptions(self.settings.assumptions),
                                                  PAIR_PLANT, certify=False):
            self.queue_run(2, "candidate", run_spec)


def run_reproduce(out: str | os.PathLike, design: Design | None = None, settings: ReproduceSettings = FULL,
                  executor: Executor | None = None) -> ReproduceSummary:
    """The main job (module docstring): writes tables.json, report.md/.html, PNG figures and runs/*.npz.

    ``design`` is the nominal machine (default: the paper's); the cases' payloads are added on top of its
    payload.  The runs and figures go to ``executor`` (default: :data:`~rss6_pin.analysis.executor.LOCAL`): the
    figures are drawn as soon as their runs are in (a run figure when both controllers of an experiment are;
    the sensitivity figure after the last sensitivity run), beside the remaining runs.  Each finished task is
    noted on stderr with the tasks done out of those expected, the time since the start and an ETA.
    """
    from .report import write_outputs

    started = time.perf_counter()
    executor = executor or LOCAL
    design = Design.paper() if design is None else design
    folder = check_output_folder(out, JOB)
    job = _Job(design, settings, lambda message: executor.note(job.progress(time.perf_counter() - started, message)))
    job.start()
    with executor.pool("reproduction", unit="task", total=job.expected) as pool:
        job.scheduler.run(pool, job.on_result)
    context = dict(settings=settings, design=design, fits=job.fits, frequencies=job.frequencies,
                   pair=None if job.pair is None else job.pair.describe(),
                   retune_bounds=job.retune.bounds, replica_phases=REPLICA_PHASES_COUNTS, job=JOB)
    series = dict(job.series)
    for fit in job.winners().values():  # the winning fits' time series, beside the tables'
        series.update(job.candidate_series.get(fit.plant, {}))
    tables, files = write_outputs(folder, job.runs, series, job.figures, context)
    declared = [r for r in job.runs["table"] if r.plant == "declared"]
    if not any(r.finished for r in declared):
        first = next((r.diverged_message for r in declared if r.diverged_message), "no run finished")
        raise JobFailedError(JOB, str(folder), f"every one of the paper's {len(declared)} runs under the declared "
                             f"assumptions stopped (the first: {first})")
    fit = tables["fit"]
    return ReproduceSummary(folder, files, fit["latency_s"], fit["target_reached"], tuple(tables["ranking"]),
                            tuple(tables["candidates"]["rows"]), tables)


def run_selection(design: Design | None = None, settings: ReproduceSettings = FULL, executor: Executor | None = None,
                  published: dict = PAPER_TABLES) -> list[dict]:
    """The model selection alone (:mod:`.candidates`): every candidate of ``settings`` fitted to each target figure
    of ``published`` (default the paper's Tables II-III; a dict of the same shape, e.g. tables a simulation made
    under a known candidate value, tests the protocol), its eight runs, and the rows of
    :func:`~.selection_report.selection_rows`, the declared plant's first, then the fits best first
    (:func:`~.candidates.ranked`).  Writes nothing."""
    from .selection_report import selection_rows

    started = time.perf_counter()
    executor = executor or LOCAL
    design = Design.paper() if design is None else design
    job = _Job(design, settings, lambda message: executor.note(job.progress(time.perf_counter() - started, message)),
               published=published)
    job.start_selection()
    with executor.pool("model selection", unit="task", total=job.expected) as pool:
        job.scheduler.run(pool, job.on_result)
    rows = selection_rows(job.runs["table"] + job.runs["candidate"], job.fits, published)
    return rows[:1] + ranked(rows[1:])


def run_retune(out: str | os.PathLike, bounds: dict[str, Bounds], design: Design | None = None,
               settings: ReproduceSettings = FULL, executor: Executor | None = None) -> RetuneSummary:
    """``rss6 retune``: the paper's SMC and the SMCs retuned from ``bounds`` (per estimate, over the declared region:
    :func:`~.retune.load_declared_bounds` reads a ``bounds.json``) on the four experiments, declared plant.

    The envelope bounds are computed here (``settings.bound_search``).  Writes tables.json, report.md/.html,
    retune.png and runs/*.npz into ``out``.
    """
    from .report import write_retune_outputs

    started = time.perf_counter()
    executor = executor or LOCAL
    design = Design.paper() if design is None else design
    declared = checked_bounds(bounds, design)
    folder = check_output_folder(out, RETUNE_JOB)
    job = _Job(design, settings, lambda message: executor.note(job.progress(time.perf_counter() - started, message)),
               RetunePlan(design, settings, declared))
    job.start_retune()
    with executor.pool("retune", unit="task", total=job.expected) as pool:
        job.scheduler.run(pool, job.on_result)
    tables, files = write_retune_outputs(folder, job.runs, job.series, dict(
        settings=settings, design=design, retune_bounds=job.retune.bounds, job=RETUNE_JOB))
    return RetuneSummary(folder, files, tuple(tables["retune"]["rows"].get("declared", [])), tables)


@dataclass(frozen=True)
class RetuneSummary:
    """What :func:`run_retune` wrote into ``folder``: its files, one record per SMC run and ``tables.json``."""

    folder: Path
    files: tuple[str, ...]
    rows: tuple[dict, ...]
    tables: dict = field(metadata=NOT_IN_JSON)


def feasible_frequencies(design: Design, settings: ReproduceSettings) -> list[dict]:
    """The highest frequency of each of the paper's paths whose feed-forward torque stays within the limit."""
    out = []
    for c in CASES:
        plant = dataclasses.replace(design, payload_mass=design.payload_mass + CASE_PAYLOAD_KG[c])
        for k in TRAJECTORIES:
            trajectory = paper_trajectory(c, k)
            out.append({
                "trajectory": k, "payload_kg": plant.payload_mass,
                "omega_max_rad_s": highest_feasible_frequency(
                    plant, trajectory, settings.assumptions.torque_limit_nm, phases=settings.feasibility_phases),
                "paper_omega_rad_s": trajectory.frequency_rad_s,
            })
    return out
