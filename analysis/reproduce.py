"""Reproduce the paper's experiments (section 5, Tables II-III) on the exact plant.

Each run simulates one of the four reference trajectories with one controller on
the exact constrained dynamics (:mod:`rss6_pin.simulation`), from home, over one
full period.  The metrics of Tables II-III (max, min and MSE of the x, y position
error, or of the φ, θ orientation error) are computed twice:

- *estimated*, the paper's way: Eq. (40), x_error = J⁻¹ q_error, from the encoder
  joint errors, with J at the desired pose (a position error and a small rotation
  vector, SPEC);
- *true*, from the simulated platform pose (which the paper could not measure):
  p − p_d, and the rotation vector of R R_dᵀ.

Orientation errors are in degrees and their MSE in deg², positions in m and m²,
as in the paper.  Runs go to a local process pool (one model per worker).
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..controllers.lqr import LQR
from ..controllers.smc import SMC
from ..design import Design
from ..errors import InvalidInputError, SimulationDivergedError
from ..exact import ExactModel
from ..jacobian import jacobian
from ..motor import DEFAULT_TORQUE_LIMIT_NM, Drive
from ..rotations import log_so3
from ..simulation import SimulationResult, SimulationSettings, UnmodelledEffects, simulate
from ..trajectory import SineTrajectory, joint_reference, paper_trajectory

log = logging.getLogger(__name__)

CASES = ("I", "II")
TRAJECTORIES = ("translation", "orientation")
CONTROLLERS = ("LQR", "SMC", "SMC-retuned")
CASE_PAYLOAD_KG = {"I": 0.0, "II": 0.2}

#: Tables II and III of the paper, as printed.
PAPER_TABLES: dict[tuple[str, str, str], dict[str, float]] = {
    ("I", "translation", "SMC"): dict(max_x_m=0.0016, max_y_m=0.0016, min_x_m=-0.0016, min_y_m=-0.0018,
                                      mse_x=1.29670e-06, mse_y=1.30870e-06),
    ("I", "translation", "LQR"): dict(max_x_m=0.002, max_y_m=0.002, min_x_m=-0.0021, min_y_m=-0.0022,
                                      mse_x=1.96060e-06, mse_y=1.99350e-06),
    ("I", "orientation", "SMC"): dict(max_phi_deg=0.2814, max_theta_deg=0.2939, min_phi_deg=-0.2747,
                                      min_theta_deg=-0.2601, mse_phi=6.5327e-04, mse_theta=6.4479e-04),
    ("I", "orientation", "LQR"): dict(max_phi_deg=0.3856, max_theta_deg=0.3914, min_phi_deg=-0.373,
                                      min_theta_deg=-0.3628, mse_phi=0.0013, mse_theta=0.0012),
    ("II", "translation", "SMC"): dict(max_x_m=6.7364e-04, max_y_m=6.6493e-04, min_x_m=-6.3295e-04,
                                       min_y_m=-6.5496e-04, mse_x=2.2321e-07, mse_y=2.1853e-07),
    ("II", "translation", "LQR"): dict(max_x_m=0.0017, max_y_m=0.0017, min_x_m=-0.0016, min_y_m=-0.0016,
                                       mse_x=1.2924e-06, mse_y=1.2789e-06),
    ("II", "orientation", "SMC"): dict(max_phi_deg=0.0513, max_theta_deg=0.0570, min_phi_deg=-0.0482,
                                       min_theta_deg=-0.0503, mse_phi=2.0966e-05, mse_theta=2.6284e-05),
    ("II", "orientation", "LQR"): dict(max_phi_deg=0.1889, max_theta_deg=0.2035, min_phi_deg=-0.1822,
                                       min_theta_deg=-0.1815, mse_phi=2.9709e-04, mse_theta=3.3151e-04),
}

#: The one published figure the unmodelled effects are fitted to: Fig. 10(a), the LQR's estimated
#: x error in case I, as summarised by its Table II entry "X Position MSE Value".
FIT_TARGET = ("I", "translation", "LQR", "mse_x")


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop experiment.

    Parameters
    ----------
    case, trajectory, controller : str
        Case "I" or "II"; "translation" or "orientation"; "LQR", "SMC" or "SMC-retuned".
    duration_s : float
        Simulated time [s] (one full period by default in :func:`experiment_specs`).
    effects : UnmodelledEffects
        Effects of the real machine (none for the ideal plant).
    settings : SimulationSettings
    retuned_F_nm : tuple of six floats, optional
        The model-error bound F_i the retuned SMC uses (F_i + η).
    plant : str
        Label, "ideal" or "fitted".
    design : Design
        The nominal manipulator (the payload of case II is added to the plant only).
    torque_limit_nm : float
        The drives' torque limit [N·m] (an assumption: the paper gives none).
    """

    case: str
    trajectory: str
    controller: str
    duration_s: float
    effects: UnmodelledEffects = dataclasses.field(default_factory=UnmodelledEffects)
    settings: SimulationSettings = dataclasses.field(default_factory=SimulationSettings)
    retuned_F_nm: tuple[float, ...] | None = None
    plant: str = "ideal"
    design: Design = dataclasses.field(default_factory=Design.paper)
    torque_limit_nm: float = DEFAULT_TORQUE_LIMIT_NM


def experiment_specs(duration_fraction: float = 1.0, **kwargs) -> list[RunSpec]:
    """The paper's eight runs (2 cases × 2 trajectories × LQR, SMC), plus the retuned SMC when F is given."""
    controllers = CONTROLLERS if kwargs.get("retuned_F_nm") is not None else CONTROLLERS[:2]
    return [
        RunSpec(case, kind, controller, duration_fraction * paper_trajectory(case, kind).period_s, **kwargs)
        for case in CASES for kind in TRAJECTORIES for controller in controllers
    ]


def make_controller(spec: RunSpec, design: Design):
    """The controller of a run; the controllers know the nominal design (no payload)."""
    t = spec.settings.sample_time_s
    if spec.controller == "LQR":
        return LQR.paper(design, t)
    if spec.controller == "SMC":
        return SMC.paper(design, t)
    if spec.controller == "SMC-retuned":
        if spec.retuned_F_nm is None:
            raise InvalidInputError("retuned_F_nm", None, "the retuned SMC needs the six model-error bounds")
        return SMC.retuned(design, spec.retuned_F_nm, sample_time_s=t)
    raise InvalidInputError("controller", spec.controller, f"must be one of {CONTROLLERS}")


def platform_errors(design: Design, result: SimulationResult, references) -> tuple[np.ndarray, np.ndarray]:
    """Estimated (Eq. 40) and true platform errors, each (K, 6): [δp (m); δφ (rad)], world frame."""
    poses = references.poses
    jac = jacobian(design, poses.position, poses.rotation)
    estimated = np.linalg.solve(jac, result.measured_error_rad[..., None])[..., 0]
    rotation_error = log_so3(result.rotation @ np.swapaxes(poses.rotation, 1, 2))
    true = np.concatenate([result.position - poses.position, rotation_error], axis=1)
    return estimated, true


def table_metrics(errors: np.ndarray, trajectory: str) -> dict[str, float]:
    """Max, min and MSE of the x, y errors (m, m²) or of the φ, θ errors (deg, deg²), as in Tables II-III."""
    if trajectory == "translation":
        columns, names, unit = errors[:, :2], ("x", "y"), "m"
    else:
        columns, names, unit = np.degrees(errors[:, 3:5]), ("phi", "theta"), "deg"
    out = {}
    for k, name in enumerate(names):
        out[f"max_{name}_{unit}"] = float(columns[:, k].max())
        out[f"min_{name}_{unit}"] = float(columns[:, k].min())
        out[f"mse_{name}"] = float(np.mean(columns[:, k] ** 2))
    return out


def run_experiment(spec: RunSpec) -> dict:
    """Simulate one run and summarise it (picklable, for a process pool).

    Returns a dict with the metrics, torque statistics, the closure residual and a
    decimated time series for the figures; a diverged run returns its error message.
    """
    plant_design = dataclasses.replace(spec.design, payload_mass=CASE_PAYLOAD_KG[spec.case])
    trajectory = paper_trajectory(spec.case, spec.trajectory)
    times = np.arange(0.0, spec.duration_s, spec.settings.sample_time_s)
    references = joint_reference(spec.design, trajectory.sample(spec.design, times))
    controller = make_controller(spec, spec.design)
    drive = Drive.from_design(plant_design, torque_limit_nm=spec.torque_limit_nm)
    summary = {"case": spec.case, "trajectory": spec.trajectory, "controller": spec.controller,
               "plant": spec.plant, "duration_s": spec.duration_s}
    try:
        result = simulate(plant_design, controller, references, spec.settings, spec.effects, drive)
    except SimulationDivergedError as exc:
        return {**summary, "diverged": str(exc)}
    estimated, true = platform_errors(spec.design, result, references)
    torque = result.torque_command_nm
    every = max(1, len(times) // 800)
    summary.update(
        estimated=table_metrics(estimated, spec.trajectory),
        true=table_metrics(true, spec.trajectory),
        closure_residual_max_m=result.closure_residual_max_m,
        peak_torque_nm=float(np.abs(torque).max()),
        torque_variation_nm_per_s=float(np.abs(np.diff(torque, axis=0)).sum() / spec.duration_s),
        series={
            "time_s": times[::every].tolist(),
            "joint_error_deg": np.degrees(result.measured_error_rad[::every]).tolist(),
            "estimated_error": estimated[::every].tolist(),
            "true_error": true[::every].tolist(),
            "torque_nm": torque[::every].tolist(),
        },
    )
    return summary


def run_all(specs: Sequence[RunSpec], workers: int | None = None,
            progress: Callable[[dict], None] | None = None) -> list[dict]:
    """Run ``specs`` on a local process pool (``workers`` = 1 runs them in this process)."""
    workers = workers or min(len(specs), os.cpu_count() or 1)
    if workers <= 1:
        results = []
        for spec in specs:
            results.append(run_experiment(spec))
            if progress:
                progress(results[-1])
        return results
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_experiment, spec) for spec in specs]
        results = []
        for future in futures:
            results.append(future.result())
            if progress:
                progress(results[-1])
    return results


# --------------------------------------------------------------------------- fitting the effects
def fit_coulomb_friction(
    settings: SimulationSettings,
    duration_fraction: float = 1.0,
    torque_limit_nm: float = DEFAULT_TORQUE_LIMIT_NM,
    iterations: int = 10,
) -> tuple[float, float, bool]:
    """Coulomb friction τ_c that makes the fitted run reproduce the paper's figure ``FIT_TARGET``.

    Bisection on log τ_c over [1e-3, 0.8 τ_max] N·m: the error grows with friction, and a run
    whose motors can no longer break the friction away (it diverges) counts as "too much".

    Returns
    -------
    (τ_c [N·m], the fitted run's value of the target metric, whether the target was reached)
    """
    case, kind, controller, metric = FIT_TARGET
    target = PAPER_TABLES[(case, kind, controller)][metric]
    duration = duration_fraction * paper_trajectory(case, kind).period_s

    def value(friction_nm: float) -> float:
        spec = RunSpec(case, kind, controller, duration, UnmodelledEffects(coulomb_friction_nm=friction_nm),
                       settings, plant="fitted", torque_limit_nm=torque_limit_nm)
        outcome = run_experiment(spec)
        return np.inf if "diverged" in outcome else outcome["estimated"][metric]

    lo, hi = 1e-3, 0.8 * torque_limit_nm
    best = (lo, value(lo))
    for _ in range(iterations):
        mid = float(np.sqrt(lo * hi))
        v = value(mid)
        if v < target:
            lo, best = mid, (mid, v)
        else:
            hi = mid
            if np.isfinite(v):
                best = (mid, v)
    reached = abs(np.log(best[1] / target)) < 0.05
    return best[0], best[1], bool(reached)


# --------------------------------------------------------------------------- feasible frequency
def highest_feasible_frequency(
    design: Design, trajectory: SineTrajectory, torque_limit_nm: float, phases: int = 120
) -> float:
    """The highest ω [rad/s] at which the exact feed-forward torque of the path stays within the limit.

    Along a path x(φ) = a sin φ run at φ = ω t, θ̇ = ω θ'(φ) and θ̈ = ω² θ''(φ), so the exact
    torque is τ = ω² α(φ) + ω β(φ) + g(φ) (inertia and velocity products; viscous friction;
    gravity).  Evaluating the exact inverse dynamics at ω = 0, 1, 2 gives α, β, g exactly;
    the limit is reached at the smallest positive root of |τ_i(φ; ω)| = τ_max over φ and i.
    """
    model = ExactModel(design)
    phi = np.linspace(0.0, 2 * np.pi, phases, endpoint=False)
    torques = []
    for omega in (0.0, 1.0, 2.0):
        samples = trajectory.with_frequency(1.0).sample(design, phi)
        tau = [model.inverse_dynamics(p, r, omega * xi, omega**2 * xid) for p, r, xi, xid in
               zip(samples.position, samples.rotation, samples.twist, samples.twist_dot, strict=True)]
        torques.append(np.array(tau))
    g = torques[0]
    alpha = (torques[2] - 2 * torques[1] + g) / 2
    beta = torques[1] - g - alpha
    if np.abs(g).max() >= torque_limit_nm:
        return 0.0
    best = np.inf
    for sign in (1.0, -1.0):  # α ω² + β ω + g = ±τ_max
        c = g - sign * torque_limit_nm
        disc = beta**2 - 4 * alpha * c
        with np.errstate(invalid="ignore", divide="ignore"):
            roots = np.stack([(-beta + np.sqrt(disc)) / (2 * alpha), (-beta - np.sqrt(disc)) / (2 * alpha)])
        roots = roots[np.isfinite(roots) & (roots > 0)]
        if roots.size:
            best = min(best, float(roots.min()))
    return best


# --------------------------------------------------------------------------- the whole job
@dataclass(frozen=True)
class ReproduceOptions:
    """What ``rss6 reproduce`` runs.

    Parameters
    ----------
    quick : bool
        A quarter of each period, one plant step per control period, a coarser fit: for a smoke run.
    workers : int or None
        Size of the local process pool (default: the number of cores).
    bounds_F_nm : six floats or None
        Model-error bounds for the retuned SMC; computed (quick sampling) when None.
    settings : SimulationSettings or None
        Overrides the defaults (1 ms sample time, 2 plant steps per sample; quick: 1).
    """

    quick: bool = False
    workers: int | None = None
    bounds_F_nm: tuple[float, ...] | None = None
    settings: SimulationSettings | None = None

    @property
    def simulation_settings(self) -> SimulationSettings:
        return self.settings or SimulationSettings(substeps=1 if self.quick else 2)

    @property
    def duration_fraction(self) -> float:
        return 0.25 if self.quick else 1.0


def reproduce(out: str | os.PathLike, options: ReproduceOptions | None = None,
              progress: Callable[[str], None] | None = None) -> dict:
    """The main job: the paper's Tables II-III on the exact plant, the fit, the retuned SMC, the speed limits.

    Writes ``tables.json``, ``report.md``, ``report.html`` and PNG figures into ``out``.
    Steps: (1) the model-error bound F (quick sampling) for the retuned SMC; (2) LQR and SMC
    on the ideal plant; (3) the Coulomb friction fitted to one published figure; (4) LQR, SMC
    and the retuned SMC on the fitted plant; (5) the highest feasible frequency of each path.
    """
    from .report import check_output_folder
    from .reproduction_report import write_outputs

    options = options or ReproduceOptions()
    folder = check_output_folder(out)
    say = progress or (lambda message: None)
    settings, fraction = options.simulation_settings, options.duration_fraction
    design = Design.paper()
    drive = Drive.from_design(design)
    bounds = options.bounds_F_nm
    if bounds is None:
        say("model-error bound for the retuned SMC (quick sampling)")
        bounds = tuple(_computed_bounds(design))
    runs: list[dict] = []

    def record(run: dict) -> None:
        runs.append(run)
        status = run.get("diverged", "ok")
        say(f"{run['plant']:6s} case {run['case']:2s} {run['trajectory']:11s} {run['controller']:11s} {status}")

    run_all(experiment_specs(fraction, settings=settings), options.workers, record)
    say("fitting Coulomb friction to " + " ".join(FIT_TARGET))
    friction, fitted_value, reached = fit_coulomb_friction(settings, fraction, drive.torque_limit_nm,
                                                          iterations=4 if options.quick else 10)
    effects = UnmodelledEffects(coulomb_friction_nm=friction)
    run_all(experiment_specs(fraction, settings=settings, retuned_F_nm=bounds, effects=effects, plant="fitted"),
            options.workers, record)
    say("highest feasible frequencies")
    frequencies = []
    for case in CASES:
        plant = dataclasses.replace(design, payload_mass=CASE_PAYLOAD_KG[case])
        for kind in TRAJECTORIES:
            trajectory = paper_trajectory(case, kind)
            frequencies.append({
                "trajectory": kind, "payload_kg": plant.payload_mass,
                "omega_max_rad_s": highest_feasible_frequency(plant, trajectory, drive.torque_limit_nm,
                                                              phases=48 if options.quick else 120),
                "paper_omega_rad_s": trajectory.frequency_rad_s,
            })
    context = _context(options, settings, drive, bounds, (friction, fitted_value, reached), runs, frequencies)
    return write_outputs(folder, runs, context)


def _computed_bounds(design: Design) -> np.ndarray:
    from .model_error import QUICK, compute_bounds, default_region

    return np.asarray(compute_bounds(design, default_region(), "paper", QUICK).F_per_joint_Nm)


def find_run(runs: list[dict], case: str, kind: str, controller: str, plant: str) -> dict | None:
    """The finished (not diverged) run of that case, trajectory, controller and plant, if any."""
    return next((r for r in runs if (r["case"], r["trajectory"], r["controller"], r["plant"])
                 == (case, kind, controller, plant) and "diverged" not in r), None)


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
        f"One unmodelled effect is fitted: a Coulomb friction torque τ_c at every motor (smooth sign, "
        f"tanh(θ̇ / 0.01 rad/s)), chosen by bisection so that the simulated {' '.join(FIT_TARGET)} equals the "
        f"paper's {target:.4g} (Fig. 10(a), summarised by Table II). Result: τ_c = {friction:.4g} N·m, which "
        f"gives {fitted_value:.4g}; {spread}. The table lists every MSE figure."
    )
    if not reached:
        fit_text += (
            f" The target is NOT reached: friction above about {friction:.3g} N·m sticks the motors against "
            f"their {drive.torque_limit_nm:g} N·m torque limit before the LQR's error (stiffness 80 N·m/rad) "
            "grows to the paper's; a rigid plant with Coulomb friction cannot explain errors that large, so "
            "the predictions below say how far the best admissible friction gets."
        )
    retune_rows = []
    for c in CASES:
        for k in TRAJECTORIES:
            a, b = find_run(runs, c, k, "SMC", "fitted"), find_run(runs, c, k, "SMC-retuned", "fitted")
            if a and b:
                retune_rows.append((a["torque_variation_nm_per_s"], b["torque_variation_nm_per_s"],
                                    a["peak_torque_nm"], b["peak_torque_nm"]))
    retune_text = (
        f"The retuned SMC takes F_i = bound_i + η with the bound of the paper's decoupled model computed over "
        f"the experiments' envelope (payload 0-0.2 kg unknown to the controller): F - η = "
        f"{', '.join(f'{f:.3g}' for f in bounds)} N·m instead of the paper's F = 1.6 N·m."
    )
    if retune_rows:
        rows = np.array(retune_rows)
        retune_text += (f" On the fitted plant the torque variation (chattering) changes by a factor "
                        f"{np.median(rows[:, 1] / rows[:, 0]):.3g} and the peak torque by "
                        f"{np.median(rows[:, 3] / rows[:, 2]):.3g} (medians over the four experiments).")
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
        f"Each run covers {options.duration_fraction:g} of a period from home"
        + (" (--quick: a smoke run, not the reproduction)." if options.quick else ".")
        + " 'ideal' is the rigid plant alone; 'fitted' adds the fitted Coulomb friction."
    )
    notes = [
        "The paper's orientation MSE values are not consistent with its own max/min values in either deg² or "
        "rad² (e.g. Table II SMC: max 0.28°, MSE 6.5e-4); ours are in deg².",
        "Estimated errors use Eq. (40) with J at the desired pose and the encoder (quantised) joint errors; "
        "'true' errors use the simulated platform pose.",
    ]
    return {
        "summary": summary, "notes": notes,
        "settings": dataclasses.asdict(settings), "quick": options.quick,
        "duration_fraction": options.duration_fraction,
        "torque_constant_Nm_per_A": drive.params.K_m, "drive": drive.describe(),
        "retuned_F_minus_eta_nm": list(bounds),
        "fit": {"target": list(FIT_TARGET), "paper_value": target, "coulomb_friction_nm": friction,
                "fitted_value": fitted_value, "target_reached": reached, "text": fit_text,
                "predictions": predictions},
        "retune": {"text": retune_text},
        "feasible_frequency": frequencies, "feasible_frequency_text": ff_text,
    }
