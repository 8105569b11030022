"""The ``rss6 loads`` job: joint loads along the paper's four experiments, their peaks, the static worst case.

For cases I and II (payloads of :data:`rss6_pin.paper.CASE_PAYLOAD_KG`) and the translation and orientation
paths of :func:`rss6_pin.kinematics.trajectory.paper_trajectory`, the loads that realise the reference platform motion
exactly (feed-forward torques of the exact inverse dynamics) over one period; then the static loads at
home and their worst case over the experiments' pose box, for sizing.  Files, each written atomically:

- ``histories.parquet``: one row per case, trajectory, time sample and leg (world frame, SI, units in the
  column names);
- ``peaks.json``: peak magnitude per joint and quantity (:data:`rss6_pin.dynamics.loads.PEAK_QUANTITIES`) per
  experiment, with the time of each peak, the static loads at home and the static worst case;
- ``report.md`` / ``report.html`` and PNG figures: a load history per experiment and a peaks bar chart.
"""

from __future__ import annotations

import dataclasses
import io
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rss6_pin.analysis.executor import LOCAL, Executor
from rss6_pin.analysis.figures import new_figure, png_bytes
from rss6_pin.analysis.report import Report
from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.loads import (
    PEAK_QUANTITIES,
    JointLoads,
    joint_loads_from_motion,
    load_magnitudes,
    load_peaks,
    static_loads,
)
from rss6_pin.dynamics.loads import worst_static_loads as find_worst_static_loads
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import check_output_folder, write_file_set
from rss6_pin.kinematics.poses import PoseBox
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import CASE_PAYLOAD_KG, ORIENTATION_AMPLITUDE_RAD, TRANSLATION_AMPLITUDE_M
from rss6_pin.records import NOT_IN_JSON, to_json

#: The paper's four experiments (§5), in the order of its Tables II and III.
EXPERIMENTS = (("I", "translation"), ("I", "orientation"), ("II", "translation"), ("II", "orientation"))
#: The job named in the manifest of its output folder (:mod:`rss6_pin.files`).
JOB = "loads"
#: Assumption (the paper gives no sampling for loads): one period of each reference every 20 ms, i.e. 1000
#: (case I) or 1500 (case II) samples of a single sinusoid; a peak between samples is missed by at most
#: 1 − cos(ω Δt / 2) ≈ 5e-6 of the load's swing.  The quick preset samples each period at 41 instants.
SAMPLE_TIME_S = 0.02
QUICK_SAMPLES = 41
#: Random poses of the static worst-case search after the box's corners and centre (full, quick runs).
STATIC_SAMPLES, QUICK_STATIC_SAMPLES = 400, 24
#: States per progress-bar update.
CHUNK = 50

LABELS = {
    "platform_force_n": ("‖F_B‖ at B_i", "N"),
    "coupler_force_a_n": ("‖F_A‖ at A_i", "N"),
    "bearing_force_n": ("bearing force ‖F_O‖", "N"),
    "bearing_moment_nm": ("bearing moment ‖M_O‖", "N·m"),
    "motor_torque_nm": ("motor torque, abs. τ", "N·m"),
    "coupler_tension_n": ("coupler tension", "N"),
    "coupler_compression_n": ("coupler compression", "N"),
}
_VECTORS = ("platform_force", "coupler_force_a", "bearing_force", "bearing_moment")


def experiment_box() -> PoseBox:
    """The envelope of the four experiments' poses: x, y ± 30 mm and roll, pitch ± 5° (paper §5)."""
    a, b = TRANSLATION_AMPLITUDE_M, ORIENTATION_AMPLITUDE_RAD
    return PoseBox(((-a, a), (-a, a), (0.0, 0.0)), ((-b, b), (-b, b), (0.0, 0.0)))


def case_design(design: Design, case: str) -> Design:
    """``design`` with the payload of the paper's case I or II at the platform origin."""
    return dataclasses.replace(design, payload_mass=CASE_PAYLOAD_KG[case], payload_offset=(0.0, 0.0, 0.0))


@dataclass(frozen=True)
class LoadsSettings:
    """What :func:`run_loads` samples.

    Parameters
    ----------
    sample_time_s : float or None
        Step of the samples over each period (:data:`SAMPLE_TIME_S`); None with ``samples_per_experiment``.
    samples_per_experiment : int or None
        Instants per period, with ``sample_time_s`` None (the quick preset's 41).
    static_samples : int
        Random poses of the static worst-case search after the box's corners and centre.
    seed : int
        Seed of those random poses.
    """

    sample_time_s: float | None = SAMPLE_TIME_S
    samples_per_experiment: int | None = None
    static_samples: int = STATIC_SAMPLES
    seed: int = 0

    def __post_init__(self) -> None:
        if (self.sample_time_s is None) == (self.samples_per_experiment is None):
            raise InvalidInputError("sample_time_s", self.sample_time_s,
                                    "give either a sample time or samples_per_experiment, not both")
        if self.sample_time_s is not None and not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0):
            raise InvalidInputError("sample_time_s", self.sample_time_s, "must be a finite number > 0")
        for name, low in (("samples_per_experiment", 2), ("static_samples", 0), ("seed", 0)):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or int(value) != value or value < low):
                raise InvalidInputError(name, value, f"must be an integer >= {low}")


#: The full run, and the smoke run of ``rss6 loads --quick`` (41 samples per experiment, a short static search).
FULL = LoadsSettings()
QUICK = LoadsSettings(sample_time_s=None, samples_per_experiment=QUICK_SAMPLES, static_samples=QUICK_STATIC_SAMPLES)


@dataclass(frozen=True)
class LoadsSummary:
    """What :func:`run_loads` wrote into ``folder`` and its headline numbers.

    ``peak_motor_torque_nm`` and ``peak_bearing_force_n`` are the largest over the joints and the four
    experiments; ``static_worst_motor_torque_nm`` that of the static worst case of case II.  ``record`` is the
    content of ``peaks.json``.
    """

    folder: Path
    files: tuple[str, ...]
    peak_motor_torque_nm: float
    peak_bearing_force_n: float
    static_worst_motor_torque_nm: float
    record: dict = field(metadata=NOT_IN_JSON)


def experiment_times(case: str, kind: str, settings: LoadsSettings) -> np.ndarray:
    """Sample times [s] over one period of the experiment's reference (see :data:`SAMPLE_TIME_S`)."""
    period = paper_trajectory(case, kind).period_s
    count = settings.samples_per_experiment or round(period / settings.sample_time_s) + 1
    return np.linspace(0.0, period, count)


def experiment_loads(exact: ExactModel, case: str, kind: str, time_s: np.ndarray, at_rest: bool = False,
                     advance: Callable[[int], object] = lambda n: None) -> JointLoads:
    """Feed-forward joint loads of one experiment at ``time_s`` (``advance(n)`` after every n states).

    With ``at_rest`` the platform is held at rest at each pose of the path: the static loads of the same
    poses, from which the motion's own (inertial and friction) part of the loads is read.
    """
    poses = paper_trajectory(case, kind).sample(exact.design, time_s)
    twist, twist_dot = (np.zeros_like(poses.twist),) * 2 if at_rest else (poses.twist, poses.twist_dot)
    parts = []
    for start in range(0, len(time_s), CHUNK):
        part = slice(start, start + CHUNK)
        parts.append(joint_loads_from_motion(exact, poses.position[part], poses.rotation[part],
                                             twist[part], twist_dot[part]))
        advance(len(parts[-1].motor_torque_nm))
    return JointLoads(**{name: np.concatenate([getattr(p, name) for p in parts]) for name in vars(parts[0])})


def history_table(case: str, kind: str, time_s: np.ndarray, loads: JointLoads):
    """One row per time sample and leg, world-frame components in SI (a pandas DataFrame)."""
    import pandas as pd  # lazy: only the job writes tables

    count = len(time_s)
    columns = {
        "case": np.full(count * 6, case), "trajectory": np.full(count * 6, kind),
        "time_s": np.repeat(time_s, 6), "leg": np.tile(np.arange(1, 7), count),
    }
    for name in _VECTORS:
        unit = "nm" if name == "bearing_moment" else "n"
        values = getattr(loads, f"{name}_{unit}").reshape(-1, 3)
        for k, axis in enumerate("xyz"):
            columns[f"{name}_{axis}_{unit}"] = values[:, k]
    columns["motor_torque_nm"] = loads.motor_torque_nm.reshape(-1)
    columns["coupler_axial_force_n"] = loads.coupler_axial_force_n.reshape(-1)
    return pd.DataFrame(columns)


@dataclass(frozen=True)
class ExperimentResult:
    """One experiment's sample times, its loads, and the static loads of the same poses."""

    case: str
    kind: str
    time_s: np.ndarray
    loads: JointLoads
    static: JointLoads

    @property
    def name(self) -> str:
        return f"case{self.case}_{self.kind}"

    def to_dict(self) -> dict:
        peaks = load_peaks(self.loads)
        trajectory = paper_trajectory(self.case, self.kind)
        return {
            "case": self.case, "trajectory": self.kind, "payload_kg": CASE_PAYLOAD_KG[self.case],
            "frequency_rad_s": trajectory.frequency_rad_s, "duration_s": float(self.time_s[-1]),
            "samples": len(self.time_s), "peaks": peaks.to_dict(),
            "time_of_peak_s": {name: self.time_s[index].tolist() for name, index in peaks.sample.items()},
            "motion_part": self.motion_part(),
        }

    def motion_part(self) -> dict[str, float]:
        """Largest difference over samples and legs between the loads and the static loads of the same poses.

        Keyed by :class:`~rss6_pin.dynamics.loads.JointLoads` field: the norm of the difference for vectors, its
        absolute
        value for the motor torque and the axial force.  It is what the motion itself (inertia, friction) adds.
        """
        out = {}
        for name, value in vars(self.loads).items():
            difference = value - getattr(self.static, name)
            size = np.linalg.norm(difference, axis=-1) if difference.ndim == 3 else np.abs(difference)
            out[name] = float(size.max())
        return out


def run_loads(out: str | os.PathLike, design: Design | None = None, settings: LoadsSettings = FULL,
              executor: Executor | None = None) -> LoadsSummary:
    """Run the job into folder ``out``: histories.parquet, peaks.json, report.md/.html, PNG figures, index.html.

    Parameters
    ----------
    out : path
        Output folder (created if missing; proved writable before any work).
    design : Design, optional
        The manipulator (default: the paper's); its payload is replaced by each case's.
    settings : LoadsSettings
        :data:`FULL` (default) or :data:`QUICK` (a smoke run of a few seconds).
    executor : Executor, optional
        Whether progress bars show (the job runs in this process: its states take milliseconds each).
    """
    folder = check_output_folder(out, JOB)  # before any work
    progress = (executor or LOCAL).progress
    base = Design.paper() if design is None else design
    models = {case: ExactModel(case_design(base, case)) for case in CASE_PAYLOAD_KG}
    times = {key: experiment_times(*key, settings) for key in EXPERIMENTS}
    results = []
    with tqdm(total=2 * sum(len(t) for t in times.values()), desc="joint loads", unit="state",
              disable=not progress) as bar:
        for case, kind in EXPERIMENTS:
            loads, rest = (experiment_loads(models[case], case, kind, times[case, kind], at_rest, bar.update)
                           for at_rest in (False, True))
            results.append(ExperimentResult(case, kind, times[case, kind], loads, rest))
    statics = _static_summary(base, models, settings, progress)
    summary = {
        "units": "SI, world frame: forces N, moments and torques N·m, times s",
        "assumptions": {
            "sample_time_s": settings.sample_time_s, "samples_per_experiment_quick": QUICK_SAMPLES,
            "torques": "feed-forward: the exact inverse dynamics of the reference motion (no controller)",
            "bearing": "moments about the motor point O_i, the axial (motor) component removed",
        },
        "experiments": [r.to_dict() for r in results],
        **statics,
    }
    figures = {f"loads_{r.name}.png": history_figure(r) for r in results}
    figures["loads_peaks.png"] = peaks_figure(summary)
    files = {"histories.parquet": _parquet(results), "peaks.json": to_json(summary) + "\n", **figures,
             **_report(summary, results, base, settings).files(other_files=("peaks.json", "histories.parquet"))}
    write_file_set(folder, files, JOB)
    experiments = summary["experiments"]
    return LoadsSummary(
        folder, tuple(files), max(max(e["peaks"]["motor_torque_nm"]) for e in experiments),
        max(max(e["peaks"]["bearing_force_n"]) for e in experiments),
        max(summary["static_worst"]["II"]["peaks"]["motor_torque_nm"]), summary)


def _parquet(results: list[ExperimentResult]) -> bytes:
    import pandas as pd  # lazy: only the job writes tables

    table = pd.concat([history_table(r.case, r.kind, r.time_s, r.loads) for r in results], ignore_index=True)
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False, engine="pyarrow")
    return buffer.getvalue()


def _static_summary(design: Design, models: dict[str, ExactModel], settings: LoadsSettings, progress: bool) -> dict:
    """Static loads at home and their worst case over :func:`experiment_box`, per case."""
    rng = np.random.default_rng(settings.seed)
    box = experiment_box()
    samples = settings.static_samples
    home, worst = {}, {}
    for case in tqdm(CASE_PAYLOAD_KG, desc="static worst case", unit="case", disable=not progress):
        loads = static_loads(models[case], *home_pose(models[case].design))
        home[case] = {name: value.tolist() for name, value in load_magnitudes(loads).items()}
        worst[case] = find_worst_static_loads(case_design(design, case), box, samples, rng).to_dict()
    return {"static_home": home, "static_worst": worst}


# ----------------------------------------------------------------------------- figures
def _png(draw: Callable, size: tuple[float, float], margins: dict[str, float]) -> bytes:
    """Render ``draw(figure)`` on an Agg canvas (no pyplot) to PNG bytes at 150 dpi.

    The layout is fixed by ``margins`` (``Figure.subplots_adjust``): the constrained layout engine would
    double the job's run time for figures whose layout never changes.
    """
    figure = new_figure(size, layout=None)
    draw(figure)
    figure.subplots_adjust(**margins)
    return png_bytes(figure)


def history_figure(result: ExperimentResult) -> bytes:
    """Six panels over time: |F_B|, |F_A|, |F_O|, |M_O|, τ and the coupler axial force, one line per leg."""
    magnitudes = load_magnitudes(result.loads)
    panels = [(magnitudes[name], *LABELS[name]) for name in PEAK_QUANTITIES[:4]]
    panels += [(result.loads.motor_torque_nm, "motor torque τ", "N·m"),
               (result.loads.coupler_axial_force_n, "coupler axial force (tension > 0)", "N")]

    def draw(figure) -> None:
        axes = figure.subplots(3, 2, sharex=True)
        for ax, (values, title, unit) in zip(axes.flat, panels, strict=True):
            for leg in range(6):
                ax.plot(result.time_s, values[:, leg], lw=1.2, label=f"leg {leg + 1}")
            ax.set_title(title, fontsize=10)
            ax.set_ylabel(f"[{unit}]")
            ax.grid(alpha=0.3)
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        figure.suptitle(f"Joint loads, case {result.case} {result.kind} (feed-forward, exact model)")
        figure.legend(*axes.flat[0].get_legend_handles_labels(), loc="lower center", ncols=6)

    return _png(draw, (10, 8), dict(left=0.08, right=0.98, top=0.92, bottom=0.115, hspace=0.3, wspace=0.22))


def peaks_figure(summary: dict) -> bytes:
    """Per quantity, the peak of each joint in each experiment and the static worst case of case II."""
    groups = [(f"{e['case']} {e['trajectory']}", e["peaks"]) for e in summary["experiments"]]
    groups.append(("static worst, II", summary["static_worst"]["II"]["peaks"]))
    width = 0.8 / len(groups)

    def draw(figure) -> None:
        axes = figure.subplots(4, 2)
        legs = np.arange(1, 7)
        for ax, name in zip(axes.flat, PEAK_QUANTITIES, strict=False):
            for k, (label, peaks) in enumerate(groups):
                ax.bar(legs + (k - (len(groups) - 1) / 2) * width, peaks[name], width, label=label)
            title, unit = LABELS[name]
            ax.set_title(title, fontsize=10)
            ax.set_ylabel(f"[{unit}]")
            ax.set_xlabel("leg")
            ax.set_xticks(legs)
        legend_ax = axes.flat[-1]
        legend_ax.axis("off")
        legend_ax.legend(*axes.flat[0].get_legend_handles_labels(), loc="center", title="experiment")
        figure.suptitle("Peak joint loads per leg")

    return _png(draw, (10, 11), dict(left=0.08, right=0.98, top=0.935, bottom=0.05, hspace=0.45, wspace=0.22))


# ----------------------------------------------------------------------------- report
def peaks_rows(summary: dict) -> tuple[list[str], list[list[str]]]:
    """The largest peak over the six joints per quantity: experiments, static home and worst (case II)."""
    header = ["quantity", *(f"{e['case']} {e['trajectory']}" for e in summary["experiments"]),
              "static home, II", "static worst, II"]
    rows = []
    for name in PEAK_QUANTITIES:
        title, unit = LABELS[name]
        values = [max(e["peaks"][name]) for e in summary["experiments"]]
        values += [max(summary["static_home"]["II"][name]), max(summary["static_worst"]["II"]["peaks"][name])]
        rows.append([f"{title} [{unit}]", *(f"{v:.3f}" for v in values)])
    return header, rows


def loads_headline(summary: dict) -> str:
    """What the job found, in a sentence or two (N, N·m)."""
    experiments, worst = summary["experiments"], summary["static_worst"]["II"]["peaks"]

    def largest(name: str) -> tuple[float, str]:
        value, where = max((max(e["peaks"][name]), f"case {e['case']} {e['trajectory']}") for e in experiments)
        return value, where

    (torque, at), (force, force_at) = largest("motor_torque_nm"), largest("bearing_force_n")
    moment, compression = largest("bearing_moment_nm")[0], largest("coupler_compression_n")[0]
    return (f"Along the paper's four experiments the motors deliver at most {torque:.3g} N·m ({at}); the motor "
            f"bearings carry at most {force:.3g} N ({force_at}) and {moment:.3g} N·m, the couplers at most "
            f"{compression:.3g} N of compression. At rest anywhere in the experiments' pose box (case II, its "
            f"payload) the motors need at most {max(worst['motor_torque_nm']):.3g} N·m and the bearings carry "
            f"{max(worst['bearing_force_n']):.3g} N.")


def _report(summary: dict, results: list[ExperimentResult], design: Design, settings: LoadsSettings) -> Report:
    report = Report("Joint loads of the paper's experiments")
    report.heading("What was found")
    report.paragraph(loads_headline(summary))
    header, rows = peaks_rows(summary)
    report.table(header, rows, "Largest peak over the six joints")
    report.figure("loads_peaks.png", "Peak joint loads per leg, per experiment and static worst case")
    report.heading("What the loads are")
    report.paragraph(
        "Loads that realise each reference platform motion exactly (feed-forward torques of the exact inverse "
        "dynamics, no controller), from the closure forces of the constrained dynamics and Newton-Euler of each "
        "coupler and input link (rss6_pin.dynamics.loads). World frame; SI in peaks.json and histories.parquet. "
        "Bearing moments are about the motor point O_i with the axial component (the motor's) removed. Static "
        "loads: at rest under gravity and the payload.")
    names = list(summary["experiments"][0]["motion_part"])
    report.table(
        ["load", *(f"{e['case']} {e['trajectory']}" for e in summary["experiments"])],
        [[name, *(f"{e['motion_part'][name]:.3g}" for e in summary["experiments"])] for name in names],
        "What the motion adds: the largest difference from the static loads of the same poses [N, N·m]")
    box = summary["static_worst"]["II"]
    report.paragraph(
        f"Static worst case: over the experiments' pose box (x, y ± {TRANSLATION_AMPLITUDE_M * 1e3:.0f} mm, roll, "
        f"pitch ± {np.degrees(ORIENTATION_AMPLITUDE_RAD):.0f}° around home), its reachable corners and centre "
        f"then random poses, {box['pose_count']} poses in all: a sampled estimate of the supremum.")
    for experiment, result in zip(summary["experiments"], results, strict=True):
        report.heading(f"Case {result.case}, {result.kind}")
        rows = [[f"{LABELS[n][0]} [{LABELS[n][1]}]", *(f"{v:.3f}" for v in experiment["peaks"][n])]
                for n in PEAK_QUANTITIES]
        report.table(["quantity", *(f"leg {i}" for i in range(1, 7))], rows, "Peak per joint")
        report.figure(f"loads_{result.name}.png", f"Joint loads, case {result.case} {result.kind}")
    report.inputs(design, dataclasses.asdict(settings), "The design (each case's payload replaces its payload)")
    return report
