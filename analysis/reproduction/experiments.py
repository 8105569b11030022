"""The paper's experiments (section 5, Tables II-III) as closed-loop runs on the exact plant.

Each run simulates one of the four reference trajectories with one controller on the exact constrained
dynamics (:mod:`rss6_pin.sim.simulation`) under a set of declared :class:`~rss6_pin.sim.assumptions.Assumptions`, from
home.  The metrics of Tables II-III (max, min and MSE of the x, y position error, or of the φ, θ orientation
error) are computed twice:

- *estimated*, the paper's way: Eq. (40), x_error = J⁻¹ q_error, from the encoder joint errors, with J at the
  desired pose (a position error and a small rotation vector, SPEC);
- *true*, from the simulated platform pose (which the paper could not measure): p − p_d, and the rotation
  vector of R R_dᵀ.

Units (SPEC): positions in m, their MSE in m²; orientations in degrees and their MSE in **deg·rad**
(deg² × π/180), the unit of the paper's orientation MSEs, so that every figure compares with the paper's as
printed.  :data:`METRICS` is the one place that names the metrics, and :data:`PAPER_KEY` maps each to the
key of :data:`rss6_pin.paper.TABLES`.  :func:`run_experiment` is a plain function of a picklable
:class:`RunSpec`, so runs go to a process pool as they are.
"""

from __future__ import annotations

import dataclasses
import io
import math
from dataclasses import dataclass

import numpy as np

from rss6_pin.controllers.lqr import LQR
from rss6_pin.controllers.smc import SMC
from rss6_pin.design import Design
from rss6_pin.dynamics.motor import Drive
from rss6_pin.errors import InvalidInputError, SimulationDivergedError
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.rotations import log_so3
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.paper import CASE_PAYLOAD_KG
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.sim.assumptions import Assumptions
from rss6_pin.sim.simulation import SimulationResult, SimulationSettings, UnmodelledEffects, simulate

from .retune import PAPER_SMC, SMCTuning, certificate
from .signature import limit_cycle, run_signature

CASES = ("I", "II")
TRAJECTORIES = ("translation", "orientation")
CONTROLLERS = ("LQR", "SMC")
#: The frequency above which torque power counts as chatter [Hz]: ten times the highest reference frequency's
#: harmonics of interest and above the drive's mechanical response, below the 500 Hz Nyquist limit at 1 ms.
CHATTER_FREQUENCY_HZ = 50.0

#: The metrics of Tables II-III, each key naming its unit (MSE of an orientation in deg·rad, SPEC).
METRICS = {
    "translation": ("max_x_m", "max_y_m", "min_x_m", "min_y_m", "mse_x_m2", "mse_y_m2"),
    "orientation": ("max_phi_deg", "max_theta_deg", "min_phi_deg", "min_theta_deg", "mse_phi_deg_rad",
                    "mse_theta_deg_rad"),
}
#: Our metric key → the key of the same figure in :data:`rss6_pin.paper.TABLES` (as printed).
PAPER_KEY = {name: "_".join(name.split("_")[:2]) if name.startswith("mse") else name
             for names in METRICS.values() for name in names}

#: Every how many control samples a run's time series is kept in ``runs/*.npz`` (100 Hz at 1 ms).
SERIES_EVERY = 10
#: Plant steps per control period (numerical: the second-order plant step holds 2e-7 m at one step per sample).
SUBSTEPS = 1
#: A closure residual above this stops a run [m]: a tenth of the 31 µm that one encoder count moves an input-link
#: tip (2π/16384 × l1), so no table figure is affected below it; violent limit cycles (long latency) reach 1e-6.
CLOSURE_LIMIT_M = 1e-5


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop experiment.

    Parameters
    ----------
    case, trajectory, controller : str
        Case "I" or "II"; "translation" or "orientation"; "LQR" or "SMC".
    duration_s : float
        Simulated time [s] (one full period in the reproduction).
    assumptions : Assumptions
        The loop's undeclared-by-the-paper values (sample time, A, Φ, torque limit, latency, friction...).
    plant : str
        Label of the plant variant ("defaults", "fitted", "dq", a sensitivity point...).
    design : Design
        The nominal manipulator; the case's payload is added to the plant on top of its payload.
    smc : SMCTuning
        The SMC's estimate, F and Φ (:mod:`.retune`; default the paper's).
    payload_kg : float or None
        The payload the controllers do not know [kg], in place of the case's (None: the case's).
    certify : bool
        Whether an SMC run carries its certificate (:func:`~.retune.certificate`: an exact-model evaluation per
        sample, so only the runs of the retune comparison do).
    substeps : int
        Plant steps per control period.
    """

    case: str
    trajectory: str
    controller: str
    duration_s: float
    assumptions: Assumptions = dataclasses.field(default_factory=Assumptions)
    plant: str = "defaults"
    design: Design = dataclasses.field(default_factory=Design.paper)
    smc: SMCTuning = PAPER_SMC
    payload_kg: float | None = None
    certify: bool = False
    substeps: int = SUBSTEPS

    @property
    def label(self) -> str:
        """The controller as the tables name it: ``LQR``, ``SMC`` (the paper's) or ``SMC-<tuning>``."""
        if self.controller == "SMC" and self.smc != PAPER_SMC:
            return f"SMC-{self.smc.label}"
        return self.controller

    @property
    def name(self) -> str:
        """``<case>_<trajectory>_<label>_<plant>``, the stem of the run's files."""
        return f"{self.case}_{self.trajectory}_{self.label}_{self.plant}"


@dataclass(frozen=True)
class RunResult:
    """The summary of one run; :meth:`to_dict` / :meth:`from_dict` are a JSON round trip.

    Attributes
    ----------
    case, trajectory, controller, plant : str
    duration_s : float
    diverged_message : str or None
        Why the run was stopped (None for a finished run, whose metrics are then set).
    estimated, true : dict or None
        The :data:`METRICS` of the Eq. (40) estimate and of the simulated pose.
    paper : dict or None
        The paper's figures of this case, trajectory and controller, exactly as printed (``paper.TABLES``).
    closure_residual_max_m, peak_torque_nm, torque_variation_nm_per_s : float or None
    torque_rms_nm, time_at_limit_share : float or None
        The rms of the torque command over joints and samples, and the share of samples with a joint's command at
        the torque limit.
    chatter_rms_nm, chatter_share_above_50hz : float or None
        The rms of the per-sample change of the command, and the share of its power (mean removed) above
        :data:`CHATTER_FREQUENCY_HZ`.
    smc : dict or None
        An SMC's tuning (estimate, F_i, Φ_i, the bound's region) and its :func:`~.retune.certificate`.
    signature : dict or None
        The waveform signature of the Eq. (40) error (:func:`~.signature.run_signature`) and whether the run is a
        limit cycle (:func:`~.signature.limit_cycle`).
    """

    case: str
    trajectory: str
    controller: str
    plant: str
    duration_s: float
    diverged_message: str | None = None
    estimated: dict[str, float] | None = None
    true: dict[str, float] | None = None
    paper: dict[str, float] | None = None
    closure_residual_max_m: float | None = None
    peak_torque_nm: float | None = None
    torque_variation_nm_per_s: float | None = None
    torque_rms_nm: float | None = None
    time_at_limit_share: float | None = None
    chatter_rms_nm: float | None = None
    chatter_share_above_50hz: float | None = None
    smc: dict | None = None
    signature: dict | None = None

    @property
    def finished(self) -> bool:
        return self.diverged_message is None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> RunResult:
        return cls(**data)

    def metric(self, name: str, which: str = "estimated") -> float | None:
        """One metric of the estimated (Eq. 40) or true errors; None for a diverged run."""
        values = getattr(self, which)
        return None if values is None else values[name]


def make_controller(spec: RunSpec):
    """The controller of a run; the controllers know the nominal design (no case payload).  An SMC records what it
    estimates where the run carries its certificate."""
    t = spec.assumptions.sample_time_s
    if spec.controller == "LQR":
        return LQR.paper(spec.design, t)
    if spec.controller == "SMC":
        return SMC(spec.design, spec.smc.gains(spec.assumptions), estimate=spec.smc.estimate,
                   name=f"SMC ({spec.smc.label})", record=spec.certify)
    raise InvalidInputError("controller", spec.controller, f"must be one of {CONTROLLERS}")


def simulation_inputs(assumptions: Assumptions, substeps: int) -> tuple[SimulationSettings, UnmodelledEffects]:
    """The simulator's settings and unmodelled effects under a set of assumptions."""
    settings = SimulationSettings(sample_time_s=assumptions.sample_time_s, substeps=substeps,
                                  latency_s=assumptions.latency_s, closure_limit_m=CLOSURE_LIMIT_M,
                                  start=assumptions.start)
    effects = UnmodelledEffects(coulomb_friction_nm=assumptions.coulomb_friction_nm,
                                detent_torque_nm=assumptions.detent_torque_nm,
                                encoder_noise_counts=assumptions.encoder_noise_counts,
                                encoder_phase_counts=assumptions.encoder_phase_counts)
    return settings, effects


def platform_errors(design: Design, result: SimulationResult, references,
                    logged=None) -> tuple[np.ndarray, np.ndarray]:
    """Estimated (Eq. 40) and true platform errors, each (K, 6): [δp (m); δφ (rad)], world frame.

    ``logged`` (default ``references``) is the reference the log pairs with each measurement: with a time offset δ
    (:func:`logged_references`) the measurement taken at t_k meets the reference of t_k + δ, and J is taken at that
    reference's pose.  The true error is always against the reference of t_k.
    """
    logged = references if logged is None else logged
    jac = jacobian(design, logged.poses.position, logged.poses.rotation)
    estimated = np.linalg.solve(jac, (result.theta_measured_rad - logged.theta_rad)[..., None])[..., 0]
    poses = references.poses
    rotation_error = log_so3(result.rotation @ np.swapaxes(poses.rotation, 1, 2))
    true = np.concatenate([result.position - poses.position, rotation_error], axis=1)
    return estimated, true


def logged_references(design: Design, trajectory, times_s: np.ndarray, offset_s: float):
    """The references the log pairs with the measurements of ``times_s`` when the measurement's stamp is ``offset_s``
    late (Assumptions.log_time_offset_s): those of t + δ.  A perfect tracker of x_d = A sin ωt then logs the error
    A sin ωt − A sin ω(t + δ), of amplitude 2 A sin(ωδ/2): a pure lag of δ."""
    return joint_reference(design, trajectory.sample(design, times_s + offset_s))


def table_metrics(errors: np.ndarray, trajectory: str) -> dict[str, float]:
    """:data:`METRICS` of (K, 6) errors: max, min, MSE of x, y (m, m²) or of φ, θ (deg, deg·rad)."""
    if trajectory == "translation":
        columns, scale = errors[:, :2], 1.0
    else:
        columns, scale = np.degrees(errors[:, 3:5]), math.pi / 180.0  # deg² × π/180 = deg·rad
    names = METRICS[trajectory]
    out = {}
    for k in range(2):
        out[names[k]] = float(columns[:, k].max())
        out[names[2 + k]] = float(columns[:, k].min())
        out[names[4 + k]] = float(np.mean(columns[:, k] ** 2) * scale)
    return out


def series_npz(result: SimulationResult, logged_error: np.ndarray) -> bytes:
    """The run's time series every :data:`SERIES_EVERY` samples, as ``.npz`` bytes (``rss6 view --run``), with
    ``eq40_error``, the platform error of Eq. (40) as the log gives it ((K, 6): [δp (m); δφ (rad)])."""
    every = slice(None, None, SERIES_EVERY)
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer, time_s=result.time_s[every], theta_rad=result.theta_rad[every],
        theta_ref_rad=result.theta_ref_rad[every], torque_nm=result.torque_nm[every],
        position_m=result.position[every], rotation=result.rotation[every], eq40_error=logged_error[every])
    return buffer.getvalue()


def plant_design(spec: RunSpec) -> Design:
    """The simulated machine: the nominal design with the case's payload (or the run's ``payload_kg``) added to the
    design's own payload."""
    extra = CASE_PAYLOAD_KG[spec.case] if spec.payload_kg is None else spec.payload_kg
    return dataclasses.replace(spec.design, payload_mass=spec.design.payload_mass + extra)


def torque_metrics(torque_nm: np.ndarray, sample_time_s: float, limit_nm: float) -> dict[str, float]:
    """The torque figures of a run's command (K, 6): rms, the share of samples at the limit and the chatter
    (rms of the per-sample change; share of the power, mean removed, above :data:`CHATTER_FREQUENCY_HZ`)."""
    change = np.diff(torque_nm, axis=0)
    spectrum = np.abs(np.fft.rfft(torque_nm - torque_nm.mean(axis=0), axis=0)) ** 2
    frequency = np.fft.rfftfreq(len(torque_nm), sample_time_s)
    total = float(spectrum.sum())
    return {
        "torque_rms_nm": float(np.sqrt(np.mean(torque_nm**2))),
        "time_at_limit_share": float(np.mean(np.any(np.abs(torque_nm) >= limit_nm * (1 - 1e-12), axis=1))),
        "chatter_rms_nm": float(np.sqrt(np.mean(change**2))) if len(change) else 0.0,
        "chatter_share_above_50hz": float(spectrum[frequency > CHATTER_FREQUENCY_HZ].sum() / total) if total else 0.0,
    }


def smc_record(spec: RunSpec, plant: Design, controller: SMC) -> dict:
    """The SMC's tuning and the certificate of its run (:func:`~.retune.certificate`)."""
    gains = controller.gains
    return {"tuning": spec.smc.label, "estimate": spec.smc.estimate, "boundary_layer": spec.smc.boundary_layer,
            "bound_region": spec.smc.region, "switching_gain_nm": gains.switching_gain_nm.tolist(),
            "boundary_layer_rad_s": gains.boundary_layer_rad_s.tolist(), "eta_nm": gains.eta_nm.tolist(),
            "unknown_payload_kg": plant.payload_mass - spec.design.payload_mass,
            "certificate": certificate(plant, gains, controller.history())}


def run_experiment(spec: RunSpec) -> tuple[RunResult, bytes | None]:
    """Simulate one run (picklable, for a process pool): its summary and its time series (None if diverged)."""
    plant = plant_design(spec)
    trajectory = paper_trajectory(spec.case, spec.trajectory)
    settings, effects = simulation_inputs(spec.assumptions, spec.substeps)
    times = np.arange(0.0, spec.duration_s, settings.sample_time_s)
    references = joint_reference(spec.design, trajectory.sample(spec.design, times))
    assumptions = spec.assumptions
    drive = Drive.from_design(plant, assumptions.current_loop_bandwidth_hz, assumptions.torque_limit_nm,
                              assumptions.motor_model, assumptions.torque_gain,
                              assumptions.rate_source_gain_rad_s_per_nm)
    summary = dict(case=spec.case, trajectory=spec.trajectory, controller=spec.label, plant=spec.plant,
                   duration_s=spec.duration_s,
                   paper=PAPER_TABLES.get((spec.case, spec.trajectory, spec.controller)))
    controller = make_controller(spec)
    try:
        result = simulate(plant, controller, references, settings, effects, drive)
    except SimulationDivergedError as exc:
        return RunResult(**summary, diverged_message=str(exc)), None
    logged = references if assumptions.log_time_offset_s == 0 else logged_references(
        spec.design, trajectory, times, assumptions.log_time_offset_s)
    estimated, true = platform_errors(spec.design, result, references, logged)
    torque = result.torque_command_nm
    torques = torque_metrics(torque, settings.sample_time_s, assumptions.torque_limit_nm)
    shape = run_signature(estimated, logged.poses.twist, spec.trajectory, settings.sample_time_s,
                          trajectory.frequency_rad_s)
    shape["limit_cycle"] = limit_cycle(shape["share_at_reference"], torques["time_at_limit_share"])
    run = RunResult(
        **summary, estimated=table_metrics(estimated, spec.trajectory), true=table_metrics(true, spec.trajectory),
        closure_residual_max_m=result.closure_residual_max_m, peak_torque_nm=float(np.abs(torque).max()),
        torque_variation_nm_per_s=float(np.abs(np.diff(torque, axis=0)).sum() / spec.duration_s),
        **torques, smc=smc_record(spec, plant, controller) if spec.controller == "SMC" and spec.certify else None,
        signature=shape,
    )
    return run, series_npz(result, estimated)


def replica_plant(phase_counts: float, plant: str = "fitted") -> str:
    """The plant label of a fit's table run again at another encoder phase (``rss6 reproduce``'s replicas)."""
    return f"{plant}-phase{phase_counts:+.2f}"


def find_run(runs: list[RunResult], case: str, kind: str, controller: str, plant: str) -> RunResult | None:
    """The finished (not diverged) run of that case, trajectory, controller and plant, if any."""
    return next((r for r in runs if (r.case, r.trajectory, r.controller, r.plant)
                 == (case, kind, controller, plant) and r.finished), None)


#: The peak error (Eq. 40) of each trajectory kind in a designer's unit: (unit, factor from the tables' m or deg).
PEAK_ERROR_UNITS = {"translation": ("mm", 1e3), "orientation": ("deg", 1.0)}


def peak_error(run: RunResult, which: str = "estimated") -> float:
    """The largest |max| or |min| of the run's two error components (the paper's "peak error")."""
    names = METRICS[run.trajectory][:4]
    return max(abs(run.metric(name, which)) for name in names)


def paper_peak_error(case: str, kind: str, controller: str) -> float:
    """The same peak of the paper's printed figures."""
    paper = PAPER_TABLES[(case, kind, controller)]
    return max(abs(paper[PAPER_KEY[name]]) for name in METRICS[kind][:4])
