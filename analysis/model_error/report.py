"""The model-error report: one :class:`~rss6_pin.analysis.report.Report` (report.md, report.html and index.html
from the same blocks) that opens on the verdict and the bounds, then the figures and tables (sensitivity, home,
errors over the region), then the inputs (the region and the search), and its figures."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rss6_pin.analysis.report import Report
from rss6_pin.design import Design
from rss6_pin.dynamics.motor import MotorParameters
from rss6_pin.paper import SMC_SWITCHING_GAIN_NM as PAPER_F_NM
from rss6_pin.viz.viewer import scene_html

from .bounds_search import SearchResult
from .error_bounds import Bounds
from .error_region import DOF
from .error_terms import PoseSupremum
from .figures import AXIS_LABELS, AXIS_SCALE, figure_bounds, figure_histograms, figure_maps
from .model_comparison import ErrorMap, HomeComparison


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ModelErrorReport:
    """Everything :func:`~rss6_pin.analysis.model_error.job.run_model_error` computed, before anything is written."""

    design: Design
    result: SearchResult
    home: HomeComparison
    maps: tuple[ErrorMap, ...]
    region_origin: dict | None
    quick: bool
    centre: PoseSupremum
    sensitivity: tuple[SearchResult, ...]
    runtime_s: float


def _region_section(page: Report, report: ModelErrorReport) -> None:
    region = report.result.bounds[0].region
    bounds = region.box.bounds
    rows = [[AXIS_LABELS[j], f"{bounds[j, 0] * AXIS_SCALE[j]:.2f}", f"{bounds[j, 1] * AXIS_SCALE[j]:.2f}"]
            for j in range(DOF)]
    rates = [["v_x, v_y, v_z [mm/s]", ", ".join(f"{1e3 * v:.2f}" for v in region.twist_max[:3]),
              ", ".join(f"{1e3 * v:.2f}" for v in region.twist_dot_max[:3]) + " [mm/s²]"],
             ["ω_x, ω_y, ω_z [deg/s]", ", ".join(f"{math.degrees(v):.3f}" for v in region.twist_max[3:]),
              ", ".join(f"{math.degrees(v):.3f}" for v in region.twist_dot_max[3:]) + " [deg/s²]"]]
    page.heading("Region")
    page.paragraph(
        "Poses in the box below whose every leg has Γ_i (Eq. 4) ≥ "
        f"{region.gamma_margin_m2 * 1e6:.0f} mm² (the reachability margin); world-frame twist ξ = [v; ω] and "
        "ξ̇ = [p̈; ω̇] bounded per component; payload (point mass at the platform origin, unknown to the "
        f"controller) {region.payload_mass_range_kg[0]:g}–{region.payload_mass_range_kg[1]:g} kg.")
    page.table(["pose coordinate (from home)", "lo", "hi"], rows)
    page.table(["rates", "|ξ_j| ≤", "|ξ̇_j| ≤"], rates)
    if report.region_origin is not None:
        safety = report.region_origin["safety"]
        env = report.region_origin["envelope"]
        page.paragraph(
            "Default region: the envelope of the paper's four experiment trajectories (§5: x_d = y_d = 0.03 sin(ωt) m "
            "and roll = pitch = 5° sin(ωt), ω = π/10 and π/15 rad/s), whose maxima are "
            f"|x|, |y| ≤ {1e3 * env['offset_m'][0]:.0f} mm, |roll|, |pitch| ≤ {math.degrees(env['rpy_rad'][0]):.0f}°, "
            f"|v| ≤ {1e3 * max(env['twist'][:3]):.2f} mm/s, |ω| ≤ {math.degrees(max(env['twist'][3:])):.2f} deg/s, "
            f"|p̈| ≤ {1e3 * max(env['twist_dot'][:3]):.2f} mm/s², |ω̇| ≤ {math.degrees(max(env['twist_dot'][3:])):.3f} "
            f"deg/s², widened by the safety factors: pose box × {safety['pose_factor']:g} with at least "
            f"± {1e3 * safety['position_allowance_m']:g} mm and ± {math.degrees(safety['angle_allowance_rad']):g}° on "
            "every axis (covering z and yaw, which the trajectories do not move, with more than twice the tracking "
            f"errors of Tables II-III), and rate bounds × {safety['rate_factor']:g} of the largest component of their "
            "group, applied to every component. The box bounds the union of the four trajectories, so it also holds "
            "combinations (full offset *and* full tilt) that no experiment visits; about a fifth of it is beyond the "
            "reachability margin.")


def _bounds_section(page: Report, report: ModelErrorReport) -> None:
    bounds = report.result.bounds
    headers = ["joint", *(f"F_i {b.variant} [N·m]" for b in bounds),
               *(f"largest sample, {b.variant} [N·m]" for b in bounds),
               *(f"sup at box centre, {b.variant} [N·m]" for b in bounds)]
    rows = [[str(i + 1), *(f"{b.F_per_joint_nm[i]:.4f}" for b in bounds),
             *(f"{b.sample_max_per_joint_nm[i]:.4f}" for b in bounds),
             *(f"{report.centre.value_nm[v, i]:.4f}" for v in range(len(bounds)))] for i in range(DOF)]
    page.heading("Bounds F_i = sup |Δf_i| (Eq. 37)")
    page.table(headers, rows, f"The paper's experiments used F = {PAPER_F_NM:g} N·m on every joint")
    page.figure("bounds.png", "F_i per joint and every exact per-pose supremum of the search against Γ_i")
    page.paragraph(
        "Δf = τ̂ − τ = (M̂ − M) θ̈ + (N̂ − h) (Eq. 36 with SPEC's (M̂ − M)), θ̈ = J ξ̇ + J̇ ξ. The sup over ξ̇ is in "
        "closed form, over the payload at an end of its range, over ξ exact (box QP of the quadratic c(ξ)), and "
        "over the pose by dense sampling and SLSQP refinement: F_i is the largest exact per-pose supremum "
        "found, an estimate of the true supremum from below. The 'largest sample' column is the largest "
        "value at the sampled (pose, random ξ) pairs before the refinement; the 'box centre' column the exact "
        "sup over (ξ, ξ̇, payload) at the centre of the pose box (home for the default region).")


def _worst_cases_section(page: Report, report: ModelErrorReport) -> None:
    for b in report.result.bounds:
        page.heading(f"Worst cases, {b.variant} estimate", 3)
        page.table(*_worst_table(b))


def _worst_table(bounds: Bounds) -> tuple[list[str], list[list[str]]]:
    rows = []
    for w in bounds.worst_cases:
        c = w.contributions_nm
        rows.append([
            str(w.joint), f"{w.delta_f_nm:+.4f}",
            ", ".join(f"{1e3 * v:.1f}" for v in w.coordinates[:3]),
            ", ".join(f"{math.degrees(v):.2f}" for v in w.coordinates[3:]),
            f"{1e6 * w.leg_gamma_m2[w.joint - 1]:.0f}", f"{w.payload_mass_kg:g}",
            ", ".join(f"{1e3 * v:.1f}" for v in w.twist[:3]) + " / "
            + ", ".join(f"{math.degrees(v):.2f}" for v in w.twist[3:]),
            ", ".join(f"{1e3 * v:.2f}" for v in w.twist_dot[:3]) + " / "
            + ", ".join(f"{math.degrees(v):.2f}" for v in w.twist_dot[3:]),
            f"{w.theta_ddot_rad_s2[w.joint - 1]:.1f}",
            " / ".join(f"{c[k]:+.4f}" for k in ("inertia_twist_dot", "inertia_twist", "gravity", "velocity")),
        ])
    headers = ["joint", "Δf_i [N·m]", "offset [mm]", "roll, pitch, yaw [deg]", "Γ_i [mm²]", "payload [kg]",
               "v [mm/s] / ω [deg/s]", "p̈ [mm/s²] / ω̇ [deg/s²]", "θ̈_i [rad/s²]",
               "(M̂−M)Jξ̇ / (M̂−M)J̇ξ / Ĝ−g / velocity [N·m]"]
    return headers, rows


def _sensitivity_section(page: Report, report: ModelErrorReport) -> None:
    page.heading("Sensitivity to the reachability margin")
    if not report.sensitivity:
        page.paragraph("Not computed in this run (it is part of the full run, not of --quick).")
        return
    bounds = report.result.bounds
    rows = []
    runs = [(bounds[0].region.gamma_margin_m2, bounds, " (this run's region)")]
    runs += [(r.bounds[0].region.gamma_margin_m2, r.bounds, "") for r in report.sensitivity]
    for margin, entries, note in sorted(runs, key=lambda run: run[0]):
        rows.append([f"{1e6 * margin:.0f}{note}", *(", ".join(f"{x:.3f}" for x in b.F_per_joint_nm) for b in entries)])
    settings = report.sensitivity[0].bounds[0].details["method"]["settings"]
    page.paragraph(
        "The worst cases of the paper variant lie on the margin surface Γ_i = margin of their own leg, where J and "
        "J̇ grow like Γ_i^(-1/2) and Γ_i^(-3/2): F depends on how close to its type I boundary the region lets a "
        "leg come. F per joint for smaller regions (larger margins; a lighter search, "
        f"{settings['samples']} samples and {settings['refine_starts']} starts per joint, warm-started in turn so "
        "that F can only grow as the margin shrinks); the right panel of bounds.png shows every exact per-pose "
        "supremum of the search against Γ_i.")
    page.table(["margin Γ [mm²]", *(f"F_1..F_6 {b.variant} [N·m]" for b in bounds)], rows)


def _estimate_label(variant: str) -> str:
    """A row label: the decoupled model's variant, or the exact model as the estimate."""
    return "exact model (no payload)" if variant == "exact" else f"decoupled, {variant}"


def _home_section(page: Report, report: ModelErrorReport) -> None:
    home = report.home
    rows = [[f"exact, payload {m:g} kg", f"{home.holding_exact_nm[e, 0]:.7f}", "—"]
            for e, m in enumerate(home.payloads_kg)]
    rows += [[_estimate_label(v) + (" (Eq. 20)" if v != "exact" else ""), f"{home.holding_model_nm[k, 0]:.7f}",
              f"{home.holding_model_nm[k, 0] - home.holding_exact_nm[0, 0]:+.7f}"]
             for k, v in enumerate(home.variants)]
    eig_rows = [[f"exact, payload {m:g} kg", ", ".join(f"{1e3 * x:.3f}" for x in np.linalg.eigvalsh(mass)), "—"]
                for m, mass in zip(home.payloads_kg, home.mass_exact, strict=True)]
    for k, v in enumerate(home.variants):
        rel = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        eigenvalues = np.linalg.eigvalsh(home.mass_model[k])
        eig_rows.append([_estimate_label(v), ", ".join(f"{1e3 * x:.3f}" for x in eigenvalues), f"{100 * rel:.1f} %"])
    entry_rows = [[f"exact, payload {m:g} kg", *(f"{1e3 * x:+.4f}" for x in home.mass_exact[e, 0])]
                  for e, m in enumerate(home.payloads_kg)]
    entry_rows += [[_estimate_label(v), *(f"{1e3 * x:+.4f}" for x in home.mass_model[k, 0])]
                   for k, v in enumerate(home.variants)]
    page.heading("At home (θ = 0, R = I)")
    page.paragraph(
        "Holding torque of every joint (all six are equal at home by the 3-fold symmetry) [N·m]; the error is "
        "against the exact value without payload (the known check: Eq. 20 gives 0.190 N·m where the exact model "
        "gives 0.2071381 N·m).")
    page.table(["model", "holding torque [N·m]", "model − exact [N·m]"], rows)
    page.table(["model", "eigenvalues of M [10⁻³ kg·m²]", "‖M̂ − M‖_F / ‖M‖_F"], eig_rows,
               "Mass matrix M (motor coordinates, rotor inertia included), against the exact M without payload")
    page.table(["model", *(f"M_1{j} [10⁻³ kg·m²]" for j in range(1, DOF + 1))], entry_rows, "First row of M")


def _region_errors_section(page: Report, report: ModelErrorReport) -> None:
    s = report.result.samples
    payloads = report.result.bounds[0].region.payload_mass_range_kg
    ends = sorted(set(payloads))
    rows = []
    for v, b in enumerate(report.result.bounds):
        for e, m in enumerate(ends):
            rel = s.mass_relative_error[v, e]
            eig = s.mass_generalised_eig[v, e]
            entry = s.mass_entry_error_max[v, e]
            rows.append([b.variant, f"{m:g}", f"{100 * np.median(rel):.1f} / {100 * rel.max():.1f} %",
                         f"{eig[:, 0].min():.3f} … {eig[:, 1].max():.3f}",
                         f"{1e3 * np.diag(entry).max():.4f}", f"{1e3 * (entry - np.diag(np.diag(entry))).max():.4f}",
                         ", ".join(f"{x:.4f}" for x in s.gravity_error_max[v, e]),
                         ", ".join(f"{x:.4f}" for x in s.bias_error_max[v, e])])
    page.heading("Over the region")
    page.paragraph(
        f"At the {len(s.coordinates)} sampled poses (each with a random twist in the box): ‖M̂ − M‖_F/‖M‖_F "
        "(median / max), the range of the eigenvalues of M⁻¹M̂ (1 where M̂ = M; above 1 M̂ overestimates the "
        "inertia), the largest |M̂ − M|_ij on and off the diagonal, and the largest |Ĝ_i − g_i| (at rest) and "
        "|N̂_i − h_i| (at the sampled twist) per joint.")
    page.table(["estimate", "payload [kg]", "‖M̂−M‖/‖M‖", "eig(M⁻¹M̂)", "max |ΔM_ii| [10⁻³ kg·m²]",
                "max |ΔM_ij| [10⁻³ kg·m²]", "max |Ĝ_i − g_i| [N·m]", "max |N̂_i − h_i| [N·m]"], rows)
    page.figure("maps_mass.png", "Mass-matrix error at rest, lowest payload of the range, the other coordinates at "
                "the box centre (white: out of the region)")
    page.figure("maps_gravity.png", "Gravity error max_i |Ĝ_i − g_i| at rest, on the same slices")
    page.figure("histograms.png", "Distribution of Δf_i at the sampled poses with random (ξ, ξ̇, payload) drawn "
                "uniformly in the region (log counts; dashed: ±F_i)")


def verdict(report: ModelErrorReport) -> str:
    """One paragraph: what the paper's approximations get right and wrong, with this run's numbers."""
    home, s = report.home, report.result.samples
    names = list(home.variants)
    exact0 = home.holding_exact_nm[0, 0]
    payload_home = home.holding_exact_nm[-1, 0] - exact0
    parts = []
    if "paper" in names:
        k = names.index("paper")
        b = report.result.bounds[k]
        w = b.worst_cases[b.worst_joint - 1]
        g_paper = home.holding_model_nm[k, 0]
        rel_home = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        eig = s.mass_generalised_eig[k, 0]
        inertia = w.contributions_nm["inertia_twist_dot"] + w.contributions_nm["inertia_twist"]
        parts.append(
            "The paper's decoupled model gets the structure right — M̂ = I_J I + J⁻ᵀKJ⁻¹ is symmetric positive "
            "definite and follows the pose through J, and the lumped-mass gravity is close: Eq. (20) holds the "
            f"platform at home with {g_paper:.3f} N·m per joint where the exact model needs {exact0:.4f} N·m "
            f"({100 * (g_paper / exact0 - 1):+.1f} %, the ¼ l1 m_l2 g of Eq. 16 for ½), and |Ĝ − g| stays below "
            f"{s.gravity_error_max[k, 0].max():.3f} N·m over the region. It gets the inertia wrong: Eq. (15)'s "
            "½ m_l2 l2² (for ½ m_l2 l1²), the rotor counted again in Eq. (25) and K's rotational entries m r_p/4, "
            f"m r_p/2 (not inertias) make ‖M̂ − M‖_F/‖M‖_F = {100 * rel_home:.0f} % at home, the eigenvalues of "
            f"M⁻¹M̂ ranging from {eig[:, 0].min():.2f} to {eig[:, 1].max():.2f} over the region. At the "
            "experiments' accelerations that costs little in the middle of the workspace (sup |Δf_i| = "
            f"{report.centre.value_nm[k].max():.3f} N·m at the box centre), but θ̈ = J ξ̇ + J̇ ξ grows without "
            "bound toward the type I boundary and there the inertia error dominates: F = "
            f"{b.F_per_joint_nm.max():.3f} N·m (joint {b.worst_joint}, at Γ_{w.joint} = "
            f"{1e6 * w.leg_gamma_m2[w.joint - 1]:.0f} mm², θ̈ = {w.theta_ddot_rad_s2[w.joint - 1]:.0f} rad/s², "
            f"{inertia:+.3f} of its {w.delta_f_nm:+.3f} N·m from (M̂ − M) θ̈){_margin_clause(report, k)}.")
    if "consistent" in names:
        k = names.index("consistent")
        b = report.result.bounds[k]
        rel_home = np.linalg.norm(home.mass_model[k] - home.mass_exact[0]) / np.linalg.norm(home.mass_exact[0])
        w = b.worst_cases[b.worst_joint - 1]
        gravity = s.gravity_error_max[k, 0].max()
        parts.append(
            "SPEC's consistent variant (real inertias, half of each coupler at A_i and B_i, rotor once) brings the "
            f"mass-matrix error to {100 * rel_home:.0f} % at home and its gravity "
            + ("is exact (|Ĝ − g| ≤ " f"{gravity:.0e} N·m: a uniform coupler's weight is statically half its mass at "
               "each end)" if gravity < 1e-9 else f"error to {gravity:.1e} N·m")
            + f"; its F = {b.F_per_joint_nm.max():.3f} N·m (joint {b.worst_joint}) is then mostly the payload, "
            f"which neither variant knows (Ĝ − g = {w.contributions_nm['gravity']:+.3f} of Δf = "
            f"{w.delta_f_nm:+.3f} N·m at its worst case; {payload_home:.3f} N·m of holding torque at home for "
            f"{home.payloads_kg[-1]:g} kg).")
    largest = max(float(b.F_per_joint_nm.max()) for b in report.result.bounds)
    parts.append(
        f"All these F are below the paper's F = {PAPER_F_NM:g} N·m (×{PAPER_F_NM / largest:.1f} over the largest), "
        "which is therefore safe for this region but pays for its robustness in chattering; a per-joint F from "
        "this table, with a margin, would do.")
    return " ".join(parts)


def _margin_clause(report: ModelErrorReport, variant: int) -> str:
    """'; it is X, Y N·m if every leg keeps Γ_i ≥ A, B mm²' from the sensitivity runs, if any."""
    if not report.sensitivity:
        return ""
    runs = sorted((r.bounds[variant] for r in report.sensitivity), key=lambda b: b.region.gamma_margin_m2)
    values = ", ".join(f"{b.F_per_joint_nm.max():.3f}" for b in runs)
    margins = ", ".join(f"{1e6 * b.region.gamma_margin_m2:.0f}" for b in runs)
    return f"; it is {values} N·m if every leg keeps Γ_i ≥ {margins} mm²"


TITLE = "Model error of the SMC's estimates (Eqs. 26, 34-37)"


def render_report(report: ModelErrorReport) -> tuple[Report, dict[str, bytes]]:
    """The report (its blocks) and its figures (file name -> PNG bytes), computed in memory: the verdict and the
    bounds first, then the worst cases, the sensitivity, home and the region's errors, then the inputs."""
    figures = {
        "bounds.png": figure_bounds(report.result, report.design),
        "maps_mass.png": figure_maps(report.maps, report.result.bounds, "mass_relative_error",
                                     "‖M̂ − M‖ / ‖M‖ (Frobenius)"),
        "maps_gravity.png": figure_maps(report.maps, report.result.bounds, "gravity_error_nm",
                                        "maxᵢ |Ĝᵢ − gᵢ| [N·m]"),
        "histograms.png": figure_histograms(report.result),
    }
    page = Report(TITLE)
    page.heading("Verdict")
    page.paragraph(verdict(report))
    _bounds_section(page, report)
    _worst_cases_section(page, report)
    _sensitivity_section(page, report)
    _home_section(page, report)
    _region_errors_section(page, report)
    page.scene("scene.html", "The machine at home (a meshcat scene: drag to turn, scroll to zoom)")
    _region_section(page, report)
    _run_section(page, report)
    page.inputs(report.design, {})
    return page, figures


def _run_section(page: Report, report: ModelErrorReport) -> None:
    result = report.result
    page.heading("The run")
    page.paragraph(
        f"Estimates: {', '.join(b.variant for b in result.bounds)}; run: {'--quick' if report.quick else 'full'} "
        f"({result.bounds[0].details['method']['sample_poses']} sampled poses, "
        f"{len(result.evaluated)} exact per-pose suprema, {result.exact_states} exact-model states); "
        f"seed {result.bounds[0].seed}; main search {result.runtime_s:.0f} s, all computations "
        f"{report.runtime_s:.0f} s. Units: N·m, mm, degrees (SI in bounds.json). All errors are motor-shaft "
        f"torques: the stepper's torque constant K_m = {report.design.torque_constant:g} N·m/A "
        f"({MotorParameters.from_design(report.design).k_m_note}) converts them to currents and does not enter.")


def report_files(page: Report, design: Design) -> dict[str, str]:
    """report.md, report.html, index.html (linking bounds.json) and the embedded scene, from the report's blocks."""
    return {"report.md": page.markdown(), "report.html": page.html(),
            "index.html": page.index_html("report", other_files=("bounds.json",)),
            "scene.html": scene_html(design, design_label="the bounded design")}
