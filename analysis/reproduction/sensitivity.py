"""How the SMC/LQR ranking and magnitudes move with each assumption the paper does not give.

One assumption at a time is moved over a physical range around the declared value (the others stay declared),
on case I translation over a window of the period, LQR and SMC each; the measure is the SMC/LQR ratio of the
x MSE of Eq. (40), to be set beside the paper's ratio (Table II: 1.2967e-6 / 1.9606e-6 = 0.66), and the ratio
of the peak errors (the paper's ranking: SMC's below LQR's).  Φ and A are the SMC's alone: there the LQR run is
the declared one.  Moving the sample time moves A and Φ with it, by their declared rules
(:meth:`~rss6_pin.sim.assumptions.Assumptions.at_sample_time`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.design import Design
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.sim.assumptions import Assumptions

from .experiments import RunResult, RunSpec, find_run, paper_peak_error, peak_error

#: The experiment the sensitivity is computed on, and its metric.
CASE, TRAJECTORY, METRIC = "I", "translation", "mse_x_m2"
#: Assumption → (values over its physical range, SI; axis label with the display unit; display scale).
FACTORS: dict[str, tuple[tuple[float, ...], str, float]] = {
    "smc_boundary_layer_rad_s": ((0.5, 2.0, 15.0), "Φ [rad/s]", 1.0),
    "smc_damping_nms_per_rad": ((0.0, 0.6), "A [N·m·s/rad]", 1.0),
    "sample_time_s": ((0.5e-3, 2e-3), "sample time [ms]", 1e3),
    "torque_limit_nm": ((1.2, 5.0), "torque limit [N·m]", 1.0),
    "latency_s": ((0.0, 3e-3, 5e-3), "latency [ms]", 1e3),
    "coulomb_friction_nm": ((0.05, 0.2), "Coulomb friction [N·m]", 1.0),
    "current_loop_bandwidth_hz": ((100.0, 2000.0), "current-loop bandwidth [Hz]", 1.0),
}
SMC_ONLY = ("smc_boundary_layer_rad_s", "smc_damping_nms_per_rad")
BASELINE = "sens-declared"


def _label(factor: str, value: float) -> str:
    return f"sens-{factor}={value:.6g}"


def sensitivity_specs(assumptions: Assumptions, design: Design, window: float, substeps: int) -> list[RunSpec]:
    """The runs of the sensitivity: the declared point, then each factor's values (LQR and SMC)."""
    duration = window * paper_trajectory(CASE, TRAJECTORY).period_s
    specs = [RunSpec(CASE, TRAJECTORY, c, duration, assumptions, BASELINE, design, substeps=substeps)
             for c in ("LQR", "SMC")]
    for factor, (values, _, _) in FACTORS.items():
        for value in values:
            if value == getattr(assumptions, factor):
                continue
            moved = (assumptions.at_sample_time(value) if factor == "sample_time_s"
                     else dataclasses.replace(assumptions, **{factor: value}))
            for controller in ("SMC",) if factor in SMC_ONLY else ("LQR", "SMC"):
                specs.append(RunSpec(CASE, TRAJECTORY, controller, duration, moved, _label(factor, value), design,
                                     substeps=substeps))
    return specs


def motor_model_specs(assumptions: Assumptions, design: Design, window: float, substeps: int) -> list[RunSpec]:
    """LQR and SMC with the stepper's d-q model in the loop, to set beside the declared (current-source) runs."""
    duration = window * paper_trajectory(CASE, TRAJECTORY).period_s
    other = "current-source" if assumptions.motor_model == "dq" else "dq"
    moved = dataclasses.replace(assumptions, motor_model=other)
    return [RunSpec(CASE, TRAJECTORY, c, duration, moved, f"motor-{other}", design, substeps=substeps)
            for c in ("LQR", "SMC")]


#: The K_v a reader could take from the paper [N·m·s/rad]: the 0.000455 printed as "K_m ... N·m·s/rad" (SPEC fixes
#: K_v = 0.178 and reads 0.000455 as a misprinted torque constant).
PRINTED_VISCOUS_NMS_PER_RAD = 0.000455


def viscous_friction_specs(assumptions: Assumptions, design: Design, window: float, substeps: int) -> list[RunSpec]:
    """LQR and SMC on a machine whose motor viscous friction is :data:`PRINTED_VISCOUS_NMS_PER_RAD`: what the loop's
    damping owes to SPEC's K_v."""
    duration = window * paper_trajectory(CASE, TRAJECTORY).period_s
    low = dataclasses.replace(design, viscous_friction=PRINTED_VISCOUS_NMS_PER_RAD)
    return [RunSpec(CASE, TRAJECTORY, c, duration, assumptions, f"kv-{PRINTED_VISCOUS_NMS_PER_RAD:g}", low,
                    substeps=substeps) for c in ("LQR", "SMC")]


def paper_ratio() -> float:
    """The paper's SMC/LQR ratio of the sensitivity's metric (Table II)."""
    return PAPER_TABLES[(CASE, TRAJECTORY, "SMC")]["mse_x"] / PAPER_TABLES[(CASE, TRAJECTORY, "LQR")]["mse_x"]


def _pair(runs: list[RunResult], plant: str, factor: str) -> tuple[RunResult | None, RunResult | None]:
    lqr = find_run(runs, CASE, TRAJECTORY, "LQR", BASELINE if factor in SMC_ONLY else plant)
    return lqr, find_run(runs, CASE, TRAJECTORY, "SMC", plant)


def sensitivity_rows(runs: list[RunResult], assumptions: Assumptions) -> list[dict]:
    """One row per (factor, value): both MSEs, their ratio, both peaks and their ratio (None where diverged)."""
    rows = []
    for factor, (values, _, _) in FACTORS.items():
        declared = getattr(assumptions, factor)
        for value in sorted({*values, declared}):
            plant = BASELINE if value == declared else _label(factor, value)
            lqr, smc = _pair(runs, plant, factor)
            row = {"factor": factor, "value": value, "declared": value == declared,
                   "lqr_mse_x_m2": None, "smc_mse_x_m2": None, "mse_ratio": None,
                   "lqr_peak_m": None, "smc_peak_m": None, "peak_ratio": None}
            if lqr is not None:
                row.update(lqr_mse_x_m2=lqr.metric(METRIC), lqr_peak_m=peak_error(lqr))
            if smc is not None:
                row.update(smc_mse_x_m2=smc.metric(METRIC), smc_peak_m=peak_error(smc))
            if lqr is not None and smc is not None:
                row.update(mse_ratio=row["smc_mse_x_m2"] / row["lqr_mse_x_m2"],
                           peak_ratio=row["smc_peak_m"] / row["lqr_peak_m"])
            rows.append(row)
    return rows


def sensitivity_figure(rows: list[dict]) -> bytes:
    """SMC/LQR ratio of the x MSE and of the peak error against each assumption, the paper's ratios marked."""
    fig = new_figure((16, 7), layout=None)  # fixed margins: the layout never changes
    fig.subplots_adjust(left=0.06, right=0.99, top=0.92, bottom=0.16, wspace=0.34, hspace=0.32)
    axes = fig.subplots(2, 4).ravel()
    for ax in axes[len(FACTORS):]:
        ax.set_visible(False)
    peak_paper = paper_peak_error(CASE, TRAJECTORY, "SMC") / paper_peak_error(CASE, TRAJECTORY, "LQR")
    for ax, (factor, (_, label, scale)) in zip(axes[:len(FACTORS)], FACTORS.items(), strict=True):
        mine = [r for r in rows if r["factor"] == factor and r["mse_ratio"] is not None]
        x = np.array([r["value"] for r in mine]) * scale
        ax.plot(x, [r["mse_ratio"] for r in mine], "o-", label="SMC/LQR, x MSE")
        ax.plot(x, [r["peak_ratio"] for r in mine], "s--", label="SMC/LQR, peak error")
        ax.axhline(paper_ratio(), color="C0", lw=0.8, ls=":", label=f"paper, MSE ({paper_ratio():.2f})")
        ax.axhline(peak_paper, color="C1", lw=0.8, ls=":", label=f"paper, peak ({peak_paper:.2f})")
        declared = [r["value"] * scale for r in rows if r["factor"] == factor and r["declared"]]
        for value in declared:
            ax.axvline(value, color="grey", lw=0.8, alpha=0.6)
        ax.set_yscale("log")
        ax.set_xlabel(label + " (grey: declared)")
        ax.set_ylabel("SMC / LQR [-]")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncols=4, fontsize=8)
    fig.suptitle("Case I translation: the SMC/LQR ratio against each assumption (below 1: the paper's ranking)")
    return png_bytes(fig)
