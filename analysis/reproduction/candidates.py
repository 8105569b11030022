"""The reproduction as model selection: which single unmodelled effect explains the paper's Tables II-III.

Each candidate is one physical scalar, a field of :class:`~rss6_pin.sim.assumptions.Assumptions`, with its
physical range and a sentence on why it might be there (:data:`CANDIDATES`).  The protocol, fixed before any
figure is compared:

1. **fit** the scalar to ONE published figure, chosen beforehand: the LQR's x MSE of Table II, and separately the
   SMC's (:data:`FIT_TARGETS`), by bracketing (:class:`~.fitting.ScalarSearch` on a unit variable that
   :meth:`Candidate.value` maps onto the range, so that the errors grow along it);
2. **predict** the 48 figures with the eight runs at the fitted value;
3. **score** the fit (:func:`score`) on all 48 figures (how many within a factor 2, the median and the worst
   |log10| factor), on the paper's eight orderings (SMC below LQR in each experiment, case II below case I for each
   controller and trajectory) and on the waveform signature (the velocity lag against the paper's, the share of
   error power at the reference frequency, the runs that are limit cycles).

The fits are ranked by the figures within 2×, then by the median factor (:func:`ranked`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rss6_pin.design import Design
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import TABLES as PAPER_TABLES

from .experiments import CASES, METRICS, PAPER_KEY, TRAJECTORIES, RunResult, find_run, peak_error
from .signature import paper_signature


class Candidate(NamedTuple):
    """One candidate explanation: an :class:`~rss6_pin.sim.assumptions.Assumptions` field and its search.

    ``low``, ``high`` bound its physical range (SI); ``log`` searches it on a log scale; ``grows`` says whether the
    errors grow with the value (the search runs from the value with the smaller errors to the other);
    ``label`` names it, ``unit`` is its display unit and ``display`` the factor from SI; ``why`` is the sentence
    the report prints.
    """

    field: str
    short: str
    low: float
    high: float
    log: bool
    grows: bool
    label: str
    unit: str
    display: float
    why: str

    def shown(self, value: float) -> str:
        """A value (SI) in the display unit, four significant digits: "207.9 ms"."""
        return f"{value * self.display:.4g} {self.unit}".strip()

    def value(self, unit: float) -> float:
        """The candidate's value at ``unit`` in [0, 1] of its search (0: the end with the smaller errors)."""
        share = unit if self.grows else 1.0 - unit
        if self.log:
            return float(self.low * (self.high / self.low) ** share)
        return float(self.low + (self.high - self.low) * share)


def _open_loop_hz(design: Design) -> float:
    """The winding's own pole R / (2π L) [Hz]: the current loop's bandwidth with no current loop at all."""
    return design.phase_resistance / (2 * math.pi * design.phase_inductance)


#: The candidates (module docstring), each one scalar over its physical range.
CANDIDATES = (
    Candidate("latency_s", "latency", 0.0, 10e-3, False, True, "latency", "ms", 1e3,
              "I/O, PWM and the driver add delay to any real-time loop; up to ten samples at 1 ms"),
    Candidate("current_loop_bandwidth_hz", "bandwidth", _open_loop_hz(Design.paper()), 2000.0, True, False,
              "current-loop bandwidth", "Hz", 1.0,
              "the drive's current loop may be slow, down to none at all (the winding's own L/R pole)"),
    Candidate("coulomb_friction_nm", "coulomb", 0.0, 0.5, False, True, "Coulomb friction", "N·m", 1.0,
              "the steppers' bearings and the spherical joints have dry friction, which Eq. (22) leaves out"),
    Candidate("torque_gain", "gain", 0.02, 1.0, True, False, "torque gain", "", 1.0,
              "the gains may be in other units than SI, or the command path may scale the torque"),
    Candidate("rate_source_gain_rad_s_per_nm", "rate", 2e-3, 2.0, True, False, "rate-source gain",
              "rad/s per N·m", 1.0,
              "the paper's microstepping drives take step-rate (PWM) commands: the command may set a speed"),
    Candidate("log_time_offset_s", "offset", 0.0, 0.4, False, True, "log time offset", "ms", 1e3,
              "the logged measurement may be stamped late against the reference (a pure lag in Eq. 40)"),
    Candidate("encoder_noise_counts", "noise", 0.0, 10.0, False, True, "encoder noise", "counts", 1.0,
              "electrical noise on the encoder lines adds counts the controller acts on"),
)
#: The published figure each fit is fitted to, by the controller that names it: Table II, case I translation,
#: "X Position MSE Value".
FIT_TARGETS = {"LQR": ("I", "translation", "LQR", "mse_x_m2"), "SMC": ("I", "translation", "SMC", "mse_x_m2")}
#: The fit whose plant is the reproduction's "fitted" one (its retuned SMCs and its encoder-phase replicas).
PRIMARY_FIT = ("latency_s", "LQR")
#: A figure counts as explained within this factor of the paper's.
WITHIN_FACTOR = 2.0


def by_field(field: str) -> Candidate:
    """The candidate of an Assumptions field."""
    return next(c for c in CANDIDATES if c.field == field)


def fit_plant(field: str, target: str) -> str:
    """The plant label of a fit's eight runs: ``fitted`` for :data:`PRIMARY_FIT`, else ``<short>@<target>``."""
    return "fitted" if (field, target) == PRIMARY_FIT else f"{by_field(field).short}@{target}"


def _orderings(peak) -> dict[str, bool | None]:
    """The eight orderings (module docstring), named, from ``peak(case, kind, controller)`` (None: no figure)."""
    def below(a: float | None, b: float | None) -> bool | None:
        return None if a is None or b is None else bool(a < b)

    out = {}
    for case in CASES:
        for kind in TRAJECTORIES:
            out[f"SMC below LQR, {case} {kind}"] = below(peak(case, kind, "SMC"), peak(case, kind, "LQR"))
    for kind in TRAJECTORIES:
        for controller in ("LQR", "SMC"):
            out[f"II below I, {kind} {controller}"] = below(peak("II", kind, controller), peak("I", kind, controller))
    return out


def paper_orderings(paper: dict = PAPER_TABLES) -> dict[str, bool]:
    """The eight orderings of the published peak errors, each True where ``paper`` (the paper's tables, or a
    synthetic set of the same shape) has it."""
    return _orderings(lambda case, kind, controller: max(
        abs(paper[(case, kind, controller)][PAPER_KEY[name]]) for name in METRICS[kind][:4]))


def orderings(runs: list[RunResult], plant: str) -> dict[str, bool | None]:
    """The same eight orderings among a plant's runs (None where a run is missing or stopped)."""
    def peak(case: str, kind: str, controller: str) -> float | None:
        run = find_run(runs, case, kind, controller, plant)
        return None if run is None else peak_error(run)

    return _orderings(peak)


def figure_factors(runs: list[RunResult], plant: str, published: dict = PAPER_TABLES) -> dict[tuple, float]:
    """|log10(x / published)| of each of the 48 figures, keyed (case, kind, controller, metric), from the plant's
    runs; ∞ for a figure of a stopped or missing run, or of the other sign."""
    out = {}
    for (case, kind, controller), paper in published.items():
        run = find_run(runs, case, kind, controller, plant)
        for name in METRICS[kind]:
            value, printed = (None if run is None else run.metric(name)), paper[PAPER_KEY[name]]
            out[(case, kind, controller, name)] = (math.inf if not value or value * printed <= 0
                                                   else abs(math.log10(value / printed)))
    return out


def paper_shape(case: str, kind: str, controller: str, paper: dict = PAPER_TABLES) -> dict[str, float]:
    """The crest factor and the velocity lag [s] the published figures give (:func:`~.signature.paper_signature`)."""
    trajectory = paper_trajectory(case, kind)
    amplitude = (trajectory.amplitude_position_m[0] if kind == "translation"
                 else math.degrees(trajectory.amplitude_rpy_rad[0]))
    keys = tuple(PAPER_KEY[name] for name in METRICS[kind])
    return paper_signature(paper[(case, kind, controller)], keys, kind, amplitude, trajectory.frequency_rad_s)


def paper_lag_s(case: str, kind: str, controller: str, paper: dict = PAPER_TABLES) -> float:
    """The velocity lag the published figures give [s] (:func:`paper_shape`)."""
    return paper_shape(case, kind, controller, paper)["lag_s"]


def score(runs: list[RunResult], plant: str, published: dict = PAPER_TABLES) -> dict:
    """A fit's scores (module docstring) from its plant's eight runs, on all 48 ``published`` figures (the fitted
    one among them).  A figure of a stopped run counts as not explained (factor ∞)."""
    lags, crests, shares, cycles = [], [], [], 0
    for case, kind, controller in published:
        run = find_run(runs, case, kind, controller, plant)
        if run is not None and run.signature is not None:
            shape = paper_shape(case, kind, controller, published)
            lag, crest = run.signature.get("lag_s"), run.signature.get("crest")
            if lag is not None and lag > 0:
                lags.append(abs(math.log10(lag / shape["lag_s"])))
            if crest is not None:
                crests.append(abs(math.log10(crest / shape["crest"])))
            if run.signature.get("share_at_reference") is not None:
                shares.append(run.signature["share_at_reference"])
            cycles += bool(run.signature.get("limit_cycle"))
    paper = paper_orderings(published)
    ours = orderings(runs, plant)
    ratio = smc_lqr_ratio(runs, plant)
    factors = np.array(list(figure_factors(runs, plant, published).values()))
    return {
        "within_2x": int(np.sum(factors <= math.log10(WITHIN_FACTOR))), "figures": len(factors),
        "median_log10_factor": float(np.median(factors)), "worst_log10_factor": float(np.max(factors)),
        "orderings_kept": sum(ours[k] is paper[k] for k in paper), "orderings": len(paper),
        "median_log10_lag": float(np.median(lags)) if lags else None,
        "median_log10_crest": float(np.median(crests)) if crests else None,
        "median_share_at_reference": float(np.median(shares)) if shares else None,
        "limit_cycles": cycles, "runs": sum(find_run(runs, c, k, ctl, plant) is not None
                                            for (c, k, ctl) in published),
        "smc_lqr_mse_ratio": ratio, "targets_within_10_percent": targets_within(runs, plant, published),
    }


def smc_lqr_ratio(runs: list[RunResult], plant: str) -> float | None:
    """The SMC's x MSE over the LQR's, case I translation (the paper's: 1.2967e-6 / 1.9606e-6 = 0.66)."""
    smc, lqr = (find_run(runs, "I", "translation", c, plant) for c in ("SMC", "LQR"))
    if smc is None or lqr is None or not lqr.metric("mse_x_m2"):
        return None
    return smc.metric("mse_x_m2") / lqr.metric("mse_x_m2")


def targets_within(runs: list[RunResult], plant: str, published: dict = PAPER_TABLES) -> dict[str, bool | None]:
    """Per target figure (:data:`FIT_TARGETS`), whether the plant's run gives it within 10 % (None: no run)."""
    out = {}
    for target, (case, kind, controller, metric) in FIT_TARGETS.items():
        run = find_run(runs, case, kind, controller, plant)
        printed = published[(case, kind, controller)][PAPER_KEY[metric]]
        value = None if run is None else run.metric(metric)
        out[target] = None if value is None else bool(value > 0 and abs(math.log(value / printed)) < math.log(1.1))
    return out


def ranked(rows: list[dict]) -> list[dict]:
    """Fit rows (each with its ``score``) best first: the most figures within 2×, then the smallest median
    factor (an infinite one, null in JSON, last)."""
    def median(row: dict) -> float:
        value = row["score"]["median_log10_factor"]
        return math.inf if value is None else value

    return sorted(rows, key=lambda row: (-row["score"]["within_2x"], median(row)))
