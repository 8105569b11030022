"""``rss6 reproduce``: the paper's experiments on the exact plant, the fitted effects, the retuned SMC.

The job, on a local process pool (one model per worker, the critical path first):

1. the model-error bound F of the paper's decoupled model (quick sampling, see
   :mod:`rss6_pin.analysis.model_error`), which the retuned SMC uses;
2. LQR and SMC on the ideal rigid plant, the four trajectories (:mod:`.experiments`);
3. one Coulomb friction torque fitted to ONE published figure (:data:`FIT_TARGET`) by
   a parallel search of two probes per round;
4. LQR, SMC on the fitted plant (predictions of the other figures), and the retuned SMC on both plants;
5. the highest feasible frequency of each path (:mod:`.feasibility`).
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field

import numpy as np

from ..design import Design
from ..errors import InvalidInputError
from ..files import check_output_folder
from ..motor import Drive
from ..paper import CASE_PAYLOAD_KG
from ..paper import TABLES as PAPER_TABLES
from ..simulation import SimulationSettings, UnmodelledEffects
from ..trajectory import paper_trajectory
from .experiments import (
    CASES,
    FIT_TARGET,
    TRAJECTORIES,
    RunSpec,
    experiment_specs,
    find_run,
    run_experiment,
)
from .feasibility import highest_feasible_frequency


@dataclass(frozen=True)
class ReproduceOptions:
    """What ``rss6 reproduce`` runs.

    Parameters
    ----------
    quick : bool
        A smoke run: a tenth of each period, one plant step per control period, two fit
        rounds; its tables are not the reproduction.
    workers : int or None
        Size of the local process pool (default: the number of cores).
    bounds_F_nm : six floats or None
        Model-error bounds for the retuned SMC; computed (quick sampling) when None.
    settings : SimulationSettings or None
        Overrides the defaults (1 ms sample time, 2 plant steps per sample; quick: 1).
    duration_fraction : float or None
        Fraction of each trajectory's period to simulate (default 1, quick 0.1).
    fit_rounds : int or None
        Rounds of the friction search (default 4, quick 2).
    """

    quick: bool = False
    workers: int | None = None
    bounds_F_nm: tuple[float, ...] | None = None
    settings: SimulationSettings | None = None
    duration_fraction: float | None = None
    fit_rounds: int | None = None

    def __post_init__(self) -> None:
        if self.duration_fraction is not None and not 0 < self.duration_fraction <= 10:
            raise InvalidInputError("duration_fraction", self.duration_fraction, "must be in (0, 10]")
        if self.fit_rounds is not None and self.fit_rounds < 1:
            raise InvalidInputError("fit_rounds", self.fit_rounds, "must be >= 1")
        if self.workers is not None and self.workers < 1:
            raise InvalidInputError("workers", self.workers, "must be >= 1")

    @property
    def simulation_settings(self) -> SimulationSettings:
        return self.settings or SimulationSettings(substeps=1 if self.quick else 2)

    @property
    def fraction(self) -> float:
        if self.duration_fraction is not None:
            return self.duration_fraction
        return 0.1 if self.quick else 1.0

    @property
    def rounds(self) -> int:
        if self.fit_rounds is not None:
            return self.fit_rounds
        return 2 if self.quick else 4


@dataclass
class FrictionSearch:
    """Search of the Coulomb friction τ_c that reproduces :data:`FIT_TARGET`, two probes a round.

    The target metric grows with τ_c; a run whose motors stick against their torque limit
    (it diverges) counts as "too much".  Each round splits the log-interval in three with two
    probes run in parallel, so r rounds shrink it 3^r times.  The bracket is [1e-3, 0.8 τ_max] N·m.
    """

    target: float
    upper_nm: float
    rounds: int
    lower_nm: float = 1e-3
    tried: dict[float, float] = field(default_factory=dict)
    done_rounds: int = 0

    def probes(self) -> list[float]:
        lo, hi = np.log(self.lower_nm), np.log(self.upper_nm)
        return [float(np.exp(lo + (hi - lo) * k / 3)) for k in (1, 2)]

    def update(self, results: dict[float, float]) -> None:
        """Narrow the bracket with the two probes' metric values (inf for a diverged run)."""
        self.tried.update(results)
        low, high = sorted(results)
        if results[high] < self.target:
            self.lower_nm = high
        elif results[low] < self.target:
            self.lower_nm, self.upper_nm = low, high
        else:
            self.upper_nm = low
        self.done_rounds += 1

    @property
    def finished(self) -> bool:
        return self.done_rounds >= self.rounds

    def best(self) -> tuple[float, float, bool]:
        """(τ_c, its metric value, whether the target is within 10 %) among the finite probes."""
        finite = {t: v for t, v in self.tried.items() if np.isfinite(v)}
        friction = min(finite, key=lambda t: abs(np.log(finite[t] / self.target)))
        value = finite[friction]
        return friction, value, bool(abs(np.log(value / self.target)) < np.log(1.1))


def fit_spec(friction_nm: float, options: ReproduceOptions, torque_limit_nm: float) -> RunSpec:
    """The run of the fitted figure with a given Coulomb friction."""
    case, kind, controller, _ = FIT_TARGET
    duration = options.fraction * paper_trajectory(case, kind).period_s
    return RunSpec(case, kind, controller, duration, UnmodelledEffects(coulomb_friction_nm=friction_nm),
                   options.simulation_settings, plant="fitted", torque_limit_nm=torque_limit_nm)


def reproduce(out: str | os.PathLike, options: ReproduceOptions | None = None,
              progress: Callable[[str], None] | None = None) -> dict:
    """The main job (module docstring): writes tables.json, report.md/.html and PNG figures into ``out``."""
    from .reproduction_report import write_outputs

    options = options or ReproduceOptions()
    folder = check_output_folder(out)
    say = progress or (lambda message: None)
    settings, fraction = options.simulation_settings, options.fraction
    design = Design.paper()
    drive = Drive.from_design(design)
    case, kind, controller, metric = FIT_TARGET
    search = FrictionSearch(PAPER_TABLES[(case, kind, controller)][metric], 0.8 * drive.torque_limit_nm,
                            options.rounds)
    runs: list[dict] = []
    workers = options.workers or os.cpu_count() or 1
    # Tasks wait in `ready` (fit probes first: they are the critical path) and at most `workers`
    # run at once, so a new fit round never queues behind the long runs.
    ready: list[tuple[tuple[int, float], str, object, Callable, tuple]] = []

    def queue(priority: int, tag: str, key: object, function: Callable, *args) -> None:
        # Among equals, the longest first (an SMC step costs about three LQR steps).
        cost = key.duration_s * (3.0 if "SMC" in key.controller else 1.0) if isinstance(key, RunSpec) else 0.0
        ready.append(((priority, -cost), tag, key, function, args))
        ready.sort(key=lambda task: task[0])

    def fit_probes() -> None:
        for probe in search.probes():
            queue(0, "fit", probe, run_experiment, fit_spec(probe, options, drive.torque_limit_nm))

    fit_probes()
    bounds = options.bounds_F_nm
    if bounds is None:
        queue(1, "bounds", None, computed_bounds, design)
    for spec in experiment_specs(fraction, settings=settings):
        queue(2, "run", spec, run_experiment, spec)
    fitted: UnmodelledEffects | None = None
    retuned_queued: set[str] = set()
    round_results: dict[float, float] = {}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        running: dict[Future, tuple[str, object]] = {}
        while ready or running:
            while ready and len(running) < workers:
                _, tag, key, function, args = ready.pop(0)
                running[pool.submit(function, *args)] = (tag, key)
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                tag, key = running.pop(future)
                result = future.result()
                if tag == "bounds":
                    bounds = tuple(float(b) for b in result)
                    say("model-error bound F - η for the retuned SMC: " + ", ".join(f"{b:.3g}" for b in bounds))
                elif tag == "run":
                    runs.append(result)
                    say(f"{result['plant']:6s} case {result['case']:2s} {result['trajectory']:11s} "
                        f"{result['controller']:11s} {result.get('diverged', 'ok')}")
                else:
                    round_results[key] = np.inf if "diverged" in result else result["estimated"][metric]
                    if len(round_results) < 2:
                        continue
                    search.update(round_results)
                    say(f"fit round {search.done_rounds}: " + ", ".join(
                        f"τ_c = {t:.3g} N·m → {v:.3g}" for t, v in sorted(round_results.items())))
                    round_results = {}
                    if not search.finished:
                        fit_probes()
                        continue
                    fitted = UnmodelledEffects(coulomb_friction_nm=search.best()[0])
                    for spec in experiment_specs(fraction, settings=settings, effects=fitted, plant="fitted"):
                        queue(2, "run", spec, run_experiment, spec)
            for plant, effects in (("ideal", UnmodelledEffects()), ("fitted", fitted)):
                if bounds is None or effects is None or plant in retuned_queued:
                    continue
                retuned_queued.add(plant)
                for c in CASES:
                    for k in TRAJECTORIES:
                        spec = RunSpec(c, k, "SMC-retuned", fraction * paper_trajectory(c, k).period_s, effects,
                                       settings, retuned_F_nm=bounds, plant=plant)
                        queue(2, "run", spec, run_experiment, spec)
    say("highest feasible frequencies")
    frequencies = []
    for c in CASES:
        plant = dataclasses.replace(design, payload_mass=CASE_PAYLOAD_KG[c])
        for k in TRAJECTORIES:
            trajectory = paper_trajectory(c, k)
            frequencies.append({
                "trajectory": k, "payload_kg": plant.payload_mass,
                "omega_max_rad_s": highest_feasible_frequency(plant, trajectory, drive.torque_limit_nm,
                                                              phases=48 if options.quick else 120),
                "paper_omega_rad_s": trajectory.frequency_rad_s,
            })
    context = _context(options, settings, drive, bounds, search.best(), runs, frequencies)
    return write_outputs(folder, runs, context)


def computed_bounds(design: Design) -> np.ndarray:
    """F_i of the paper's decoupled model over the experiments' envelope (quick sampling) [N·m]."""
    from .model_error import QUICK, compute_bounds, default_region

    result = compute_bounds(design, default_region(), ("paper",), QUICK)
    return np.asarray(result.bounds[0].F_per_joint_nm)


def _context(options, settings, drive, bounds, fit, runs, frequencies) -> dict:
    """Everything the report and tables.json say besides the runs themselves."""
    friction, fitted_value, reached = fit
    case, kind, controller, metric = FIT_TARGET
    target = PAPER_TABLES[(case, kind, controller)][metric]
    predictions = []
    for (c, k, ctl), paper in PAPER_TABLES.items():
        for name in ("mse_x", "mse_y") if k == "translation" else ("mse_phi", "mse_theta"):
            run = find_run(runs, c, k, ctl, "fitted")
            predictions.append((c, k, ctl, name, paper[name], None if run is None else run["estimated"][name]))
    ratios = [s / p for (c, k, ctl, m, p, s) in predictions if s is not None and (c, k, ctl, m) != FIT_TARGET]
    spread = (f"the other fifteen are predicted within a factor {np.exp(np.max(np.abs(np.log(ratios)))):.3g} "
              f"(median ratio simulated/paper {np.median(ratios):.3g})") if ratios else "no prediction ran"
    fit_text = (
        f"One unmodelled effect is fitted: a Coulomb friction torque τ_c at every motor (set-valued, applied "
        f"implicitly: see rss6_pin.simulation.UnmodelledEffects), searched over [1e-3, 0.8 τ_max] N·m with two "
        f"probes a round so that the simulated {' '.join(FIT_TARGET)} equals the paper's {target:.4g} (Fig. 10(a), "
        f"summarised by Table II). Result: τ_c = {friction:.4g} N·m, which gives {fitted_value:.4g}; {spread}. "
        "The table lists every MSE figure."
    )
    if not reached:
        fit_text += (
            f" The target is NOT reached: up to {0.8 * drive.torque_limit_nm:.3g} N·m of friction (beyond it the "
            f"motors, limited to {drive.torque_limit_nm:g} N·m, can no longer break it away) the LQR's error "
            "(stiffness 80 N·m/rad) stays below the paper's. A rigid plant with Coulomb friction does not explain "
            "errors that large; the predictions below say how far the best admissible friction gets."
        )
    retune_text = (
        f"The retuned SMC takes F_i = bound_i + η with the bound of the paper's decoupled model computed over "
        f"the experiments' envelope (payload 0-0.2 kg unknown to the controller; quick sampling, which η = 0.1 "
        f"N·m more than covers): F - η = {', '.join(f'{f:.3g}' for f in bounds)} N·m instead of the paper's "
        "F = 1.6 N·m. Inside the boundary layer both have the same gain (Φ scales with F), so they differ "
        "where |s| > Φ."
    )
    for plant in ("ideal", "fitted"):
        pairs = [(find_run(runs, c, k, "SMC", plant), find_run(runs, c, k, "SMC-retuned", plant))
                 for c in CASES for k in TRAJECTORIES]
        rows = np.array([(a["torque_variation_nm_per_s"], b["torque_variation_nm_per_s"], a["peak_torque_nm"],
                          b["peak_torque_nm"]) for a, b in pairs if a and b])
        if len(rows):
            retune_text += (f" On the {plant} plant the torque variation (chattering) of the retuned SMC is "
                            f"{np.median(rows[:, 1] / rows[:, 0]):.3g} times the paper's and its peak torque "
                            f"{np.median(rows[:, 3] / rows[:, 2]):.3g} times (medians over the four experiments).")
    ff_text = (
        f"With the drives' torque limit of {drive.torque_limit_nm:g} N·m (an assumption: the paper gives none), "
        "the exact feed-forward torque of each path stays within the limit up to the frequency ω_max below "
        "(exact inverse dynamics along the path; the torque is quadratic in ω at a fixed phase). A feedback "
        "controller needs some margin on top, so the practical limit is lower."
    )
    summary = (
        f"Closed-loop simulation of the paper's four trajectories with LQR (K = [80, 27.5e-3]) and SMC "
        f"(λ = 18, η = 0.1, F = 1.6) on the exact constrained dynamics. "
        f"Sample time {settings.sample_time_s * 1e3:g} ms "
        f"(assumed: the paper does not give it), {settings.substeps} plant step(s) per sample, encoders of "
        f"{settings.counts_per_rev} counts/rev, rates by backward difference. {drive.describe()}. "
        f"Each run covers {options.fraction:g} of a period from home"
        + (" (--quick: a smoke run, not the reproduction)." if options.quick else ".")
        + " 'ideal' is the rigid plant alone; 'fitted' adds the fitted Coulomb friction."
    )
    notes = [
        "The paper's orientation MSE values are not consistent with its own max/min values in either deg² or "
        "rad² (e.g. Table II SMC: max 0.28°, MSE 6.5e-4); ours are in deg².",
        "Estimated errors use Eq. (40) with J at the desired pose and the encoder (quantised) joint errors; "
        "'true' errors use the simulated platform pose.",
        "The paper's LQR gain K = [80, 27.5e-3] is not a Riccati solution of its own single-link model: on "
        "Eq. (13) as printed (no damping) it is unstable at a 1 ms sample time (|z| = 1.0037); the motor's "
        "viscous friction K_v makes it stable (|z| = 0.953), and it is stable on the exact plant.",
        "At home the single-link model's gravity torque l1 g (m_l1/2 + m_l2 + m_p/6) equals the exact one "
        "(0.2071 N·m): the LQR's feed-forward u* is exact there, while the paper's decoupled model (Eq. 20) "
        "gives 0.1900 N·m.",
    ]
    return {
        "summary": summary, "notes": notes,
        "settings": dataclasses.asdict(settings), "quick": options.quick,
        "duration_fraction": options.fraction,
        "torque_constant_nm_per_A": drive.params.K_m, "drive": drive.describe(),
        "retuned_F_minus_eta_nm": list(bounds),
        "fit": {"target": list(FIT_TARGET), "paper_value": target, "coulomb_friction_nm": friction,
                "fitted_value": fitted_value, "target_reached": reached, "text": fit_text,
                "predictions": predictions},
        "retune": {"text": retune_text},
        "feasible_frequency": frequencies, "feasible_frequency_text": ff_text,
    }
