"""The reports of the three sweeps (workspace, singularity, design sweep), in the one report form of every job
(:class:`rss6_pin.analysis.report.Report`): what was found first, in designer units, then the figures and the
scene, then the tables, then the inputs; ``report.md``, ``report.html`` and ``index.html`` from the same blocks,
with the JSON and Parquet files linked.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rss6_pin.analysis.report import DESIGN_UNITS, Report, column_format, si_rows
from rss6_pin.design import Design
from rss6_pin.files import write_text_atomic

from .capability import LABELS
from .outputs import METRIC_AXES

#: The files every sweep report writes.
REPORT_FILES = ("report.md", "report.html", "index.html", "scene.html")
#: The per-design metrics of the designs table (the design sweep's axes, the task box's reachability aside).
DESIGN_METRICS = {key: axis for key, axis in METRIC_AXES.items() if key != "task_box_reachable"}
#: Record entries that describe how a grid was laid out, not what it found (they stay in summary.json).
GRID_KEYS = ("grid", "torque_grid", "nearest_direction", "torque_note", "note", "rotation")
_MM, _DEG = 1e3, math.degrees(1.0)


def write_report(out: Path, page: Report, design: Design, data_files: tuple[str, ...]) -> tuple[str, ...]:
    """DIR/report.md, report.html, index.html (linking ``data_files``) and the scene of ``design``; their names."""
    from rss6_pin.viz.viewer import scene_html  # lazy: meshcat's page assets

    files = {**page.files("report", data_files), "scene.html": scene_html(design, design_label="the swept design")}
    for name, text in files.items():
        write_text_atomic(out / name, text)
    return REPORT_FILES


def _quantity_table(page: Report, record: dict, caption: str) -> None:
    page.table(["quantity", "value", "unit"], si_rows(record, GRID_KEYS), caption)


def _opening(page: Report, headline: str, figures: list[str], captions: dict[str, str]) -> None:
    """What was found, then the figures (captioned from ``captions``) and the scene of the design at home."""
    page.heading("What was found")
    page.paragraph(headline)
    page.heading("Figures")
    for name in figures:
        page.figure(name, captions.get(name, name.removesuffix(".png").replace("_", " ")))
    page.scene("scene.html", "The design at home (a meshcat scene: drag to turn, scroll to zoom)")


# ----------------------------------------------------------------------------- workspace
WORKSPACE_FIGURES = {
    "workspace_condition.png": "Position workspace at R = I: slices through home, colour = condition number of J",
    "workspace_torque.png": "Peak static holding torque over the position workspace [N·m]",
    "workspace_tilt.png": "Largest tilt of the platform reachable at every azimuth, per position [deg]",
    "workspace_torsion.png": "Largest torsion about the platform's normal, both ways, per position [deg]",
    "workspace_speed.png": "Least platform speed per unit motor rate, per position [mm/s per rad/s]",
    "workspace_force.png": "Least platform force per unit motor torque, per position [N per N·m]",
}


def workspace_headline(summary: dict) -> str:
    """What the workspace sweep found, in a few sentences (litres, mm, degrees, N·m)."""
    position, orientation, dexterous = (summary["position_workspace"], summary["orientation_workspace"],
                                        summary["dexterous_workspace"])
    ball, largest = position["ball_around_home"], position.get("largest_ball")
    text = (f"Position workspace at R = I within the joint limits: {position['usable_volume_m3'] * 1e3:.3g} L "
            f"({position['reachable_volume_m3'] * 1e3:.3g} L reachable without them); a ball of "
            f"{ball['radius_m'] * _MM:.3g} mm radius fits around home"
            + (f", the largest ball anywhere has {largest['radius_m'] * _MM:.3g} mm" if largest else "")
            + f". GCI {position['gci']:.3f}, condition number of J "
            f"{position['condition_min']:.3g}-{position['condition_max']:.4g}. ")
    text += (f"Orientations at the home position: the largest roll-pitch-yaw ball has "
             f"{orientation['largest_ball_radius_rad'] * _DEG:.3g}° radius. ")
    if dexterous.get("volume_m3") is not None:
        text += (f"Dexterous workspace (every tilt up to {dexterous['tilt_rad'] * _DEG:.3g}°, within the limits): "
                 f"{dexterous['volume_m3'] * 1e3:.3g} L. ")
    capability = position["capability"]
    tilt, torsion = capability["max_tilt_rad"]["at_home"], capability["max_torsion_rad"]["at_home"]
    if tilt is not None:
        speed, force = capability["speed_gain_min_m_per_rad"]["range"], capability["force_gain_min_n_per_nm"]["range"]
        text += (f"At home the platform tilts {tilt * _DEG:.0f}° every way and turns ±{torsion * _DEG:.0f}° about its "
                 f"normal; over the workspace, the least platform speed a motor rate of 1 rad/s gives ranges over "
                 f"{speed[0] * _MM:.3g}-{speed[1] * _MM:.3g} mm/s, and the least force 1 N·m of motor torque holds "
                 f"over {force[0]:.3g}-{force[1]:.3g} N. ")
    if position.get("peak_holding_torque_nm") is not None:
        text += (f"Peak static holding torque {position['peak_holding_torque_nm']:.3g} N·m over the positions and "
                 f"{orientation['peak_holding_torque_nm']:.3g} N·m over the orientations "
                 f"(the motor's {position['motor_limit_nm']:g} N·m: "
                 f"{100 * position['fraction_under_motor_limit']:.0f} % of the positions below it).")
    return text


def _capability_cells(entry: dict, factor: float) -> list[str]:
    at_home, span = entry["at_home"], entry["range"]
    return ["—" if at_home is None else f"{at_home * factor:.3g}",
            "—" if span is None else f"{span[0] * factor:.3g} - {span[1] * factor:.3g}"]


def workspace_report(summary: dict, design: Design) -> Report:
    """The workspace sweep's report (:func:`rss6_pin.analysis.sweeps.workspace.run_workspace`'s summary)."""
    page = Report("Workspace of the 6-RSS design")
    _opening(page, workspace_headline(summary), summary["figures"], WORKSPACE_FIGURES)
    page.heading("Position workspace (R = I)")
    position = summary["position_workspace"]
    _quantity_table(page, {k: v for k, v in position.items() if k not in ("volume_without_limit_m3", "capability")},
                    "Position workspace (SI in summary.json)")
    capability = position["capability"]
    page.table(["what a position offers", "at home", "over the workspace", "unit"],
               [[label, *_capability_cells(capability[key], factor), unit]
                for key, (label, unit, factor) in LABELS.items()],
               f"On the {capability['grid']['step'][0] * 1e3:g} mm sub-grid ({capability['points']} positions of the "
               f"workspace; angles scanned in {capability['angle_step_rad'] * _DEG:g}° steps, "
               f"{capability['azimuths']} tilt axes); capability.parquet holds every point")
    limits = position.get("volume_without_limit_m3") or {}
    usable = position["usable_volume_m3"]
    if limits:
        page.table(["joint limit lifted", "volume without it [L]", "gain [%]"],
                   [[name.replace("_", " "), volume, gain] for name, volume, gain in zip(
                       limits, column_format([v * 1e3 for v in limits.values()]),
                       column_format([100 * (v / usable - 1) if usable else math.nan for v in limits.values()],
                                     3), strict=True)],
                   "What each joint limit costs: the volume with every other limit kept")
    page.heading("Orientation workspace")
    _quantity_table(page, summary["orientation_workspace"], "Orientations at one position (roll-pitch-yaw)")
    page.heading("Dexterous workspace")
    _quantity_table(page, summary["dexterous_workspace"], "Positions reachable at every tilt up to the cone's")
    page.inputs(design, summary["settings"])
    return page


# ----------------------------------------------------------------------------- singularity
SINGULARITY_FIGURES = {
    "singularity_det_jq.png": "det J_q over the slices (type I where it vanishes: a leg folded or stretched)",
    "singularity_det_jx.png": "det J_x over the slices (type II where it vanishes)",
    "singularity_sigma_min.png": "σ_min / σ_max of J_x over the slices, the nearest type II singularity marked",
}


def singularity_headline(summary: dict) -> str:
    """What the singularity sweep found, in a few sentences (mm, degrees)."""
    nearest, ball = summary["nearest_type_ii"], summary["singularity_free_ball"]
    if nearest.get("distance_m") is None:
        text = f"No type II singularity was found from {nearest['starts']} starts. "
    else:
        rpy = ", ".join(f"{v * _DEG:.3g}" for v in nearest["rotation_rpy_rad"])
        text = (f"The nearest type II singularity found ({nearest['found']} of {nearest['starts']} starts "
                f"converged) is {nearest['distance_m'] * _MM:.3g} mm and {nearest['distance_rad'] * _DEG:.3g}° from "
                f"home (at roll, pitch, yaw = {rpy}°; σ_min/σ_max = {nearest['sigma_min_relative']:.1e} there). ")
    if ball.get("radius_m") is not None:
        text += (f"Around home, positions (R = I) are free of both types within a ball of "
                 f"{ball['radius_m'] * _MM:.3g} mm radius, limited by the {ball['limited_by']} singularity.")
    return text


def singularity_report(summary: dict, design: Design) -> Report:
    """The singularity sweep's report (:func:`rss6_pin.analysis.sweeps.singularity.run_singularity`'s summary)."""
    page = Report("Singularities of the 6-RSS design")
    _opening(page, singularity_headline(summary), summary["figures"], SINGULARITY_FIGURES)
    page.heading("Tables")
    _quantity_table(page, summary["nearest_type_ii"], "The nearest type II singularity (distance d: " +
                    summary["nearest_type_ii"]["metric"] + ")")
    _quantity_table(page, summary["singularity_free_ball"], "The singularity-free ball of positions around home")
    names = list(summary["maps"])
    page.table(["slice", "reachable points", "smallest σ_min / σ_max"],
               [[name, str(summary["maps"][name]["reachable_points"]), value] for name, value in zip(
                   names, column_format([_nan(summary["maps"][n]["sigma_min_relative_min"]) for n in names]),
                   strict=True)], "The maps")
    page.inputs(design, summary["settings"])
    return page


# ----------------------------------------------------------------------------- design sweep
def _field_unit(name: str) -> tuple[str, float]:
    """A swept field's unit and factor from SI: the Design field's (``name[i]`` as its sequence's), else degrees
    for a ``_rad`` name, else none."""
    base = name.split("[")[0]
    if base in DESIGN_UNITS:
        return DESIGN_UNITS[base][1], DESIGN_UNITS[base][2]
    return ("deg", _DEG) if name.endswith("_rad") else ("", 1.0)


def designs_table(table: dict[str, np.ndarray], fields: list[str]) -> tuple[list[str], list[list[str]]]:
    """The designs, one row each: the swept fields and the metrics in designer units, one format per column,
    whether it is feasible and in the Pareto set, its status."""
    header, columns = ["design"], [[str(int(d)) if d >= 0 else "base (−1)" for d in table["design"]]]
    if "generation" in table:  # a search's designs
        header.append("generation")
        columns.append([str(int(g)) if g >= 0 else "" for g in table["generation"]])
    for name in fields:
        unit, factor = _field_unit(name)
        header.append(f"{name} [{unit}]" if unit else name)
        columns.append(column_format([float(v) * factor for v in table[name]]))
    for key, (title, factor) in DESIGN_METRICS.items():
        header.append(title)
        columns.append(column_format([float(v) * factor for v in table[key]]))
    header += ["feasible", "Pareto", "status"]
    columns += [["yes" if v else "no" for v in table["feasible"]], ["yes" if v else "" for v in table["pareto"]],
                [f"{s} ({r})" if r else str(s) for s, r in zip(table["status"], table["reason"], strict=True)]]
    return header, [list(row) for row in zip(*columns, strict=True)]


def design_sweep_headline(summary: dict, table: dict[str, np.ndarray]) -> str:
    """What the design sweep found, in a few sentences."""
    objectives = ", ".join(f"{METRIC_AXES.get(key, (key, 1))[0]} ({sense})"
                           for key, sense in summary["objectives"].items())
    text = (f"{summary['designs']} designs varying {', '.join(summary['fields'])}: {summary['ok']} built and "
            f"assembled, {summary['feasible']} feasible. The Pareto set over {objectives} holds "
            f"{len(summary['pareto'])}: design{'s' if len(summary['pareto']) != 1 else ''} "
            f"{', '.join(str(d) for d in summary['pareto'])}.")
    search = summary.get("search")
    if search is not None:
        plural = "s" if search["generations"] != 1 else ""
        text += (f" The designs are those NSGA-II asked for over {search['generations']} generation{plural} of "
                 f"{search['population']} (seed {search['seed']}), then the base.")
    closest = summary.get("closest_design")
    if closest is not None:
        text += (f" No design meets the constraints ({', '.join(summary['constraints'])}); the closest is design "
                 f"{closest['design']}, {100 * closest['relative_miss']:.3g} % short in all.")
    paper = np.flatnonzero(table["is_paper"])
    if paper.size:
        design = int(table["design"][paper[0]])
        text += " The base design (−1) is the paper's." if design < 0 else f" Design {design} is the paper's."
    return text


def design_sweep_report(summary: dict, table: dict[str, np.ndarray], base: Design) -> Report:
    """The design sweep's report (:func:`rss6_pin.analysis.sweeps.design.run_design_sweep`'s summary and table)."""
    page = Report("Design sweep")
    _opening(page, design_sweep_headline(summary, table), ["pareto.png"],
             {"pareto.png": "The first two objectives, the Pareto set and the paper's design marked"})
    page.heading("The designs")
    header, rows = designs_table(table, summary["fields"])
    page.table(header, rows, "Every design of the sweep (SI in designs.parquet)")
    settings = {**summary["metrics"], "constraints": ", ".join(summary["constraints"]) or "none"}
    page.inputs(base, settings, "The base design (the fields not swept)")
    return page


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)
