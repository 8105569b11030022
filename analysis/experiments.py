"""The paper's experiments (section 5, Tables II-III) as closed-loop runs on the exact plant.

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
as in the paper.  :func:`run_experiment` is a plain function of a picklable
:class:`RunSpec`, so runs go to a process pool as they are.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from ..controllers.lqr import LQR
from ..controllers.smc import SMC
from ..design import Design
from ..errors import InvalidInputError, SimulationDivergedError
from ..jacobian import jacobian
from ..motor import DEFAULT_TORQUE_LIMIT_NM, Drive
from ..paper import CASE_PAYLOAD_KG
from ..rotations import log_so3
from ..simulation import SimulationResult, SimulationSettings, UnmodelledEffects, simulate
from ..trajectory import joint_reference, paper_trajectory

log = logging.getLogger(__name__)

CASES = ("I", "II")
TRAJECTORIES = ("translation", "orientation")
CONTROLLERS = ("LQR", "SMC", "SMC-retuned")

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


def find_run(runs: list[dict], case: str, kind: str, controller: str, plant: str) -> dict | None:
    """The finished (not diverged) run of that case, trajectory, controller and plant, if any."""
    return next((r for r in runs if (r["case"], r["trajectory"], r["controller"], r["plant"])
                 == (case, kind, controller, plant) and "diverged" not in r), None)


