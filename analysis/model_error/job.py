"""Bounds on the decoupled model's torque error over a declared region (Eqs. 26, 34-37): the whole job.

The sliding-mode controller of §4.2 computes τ̂ = M̂ q̈ + N̂ (Eq. 34) from the
decoupled model and needs a bound F_i ≥ |Δf_i| (Eq. 37) on the estimation error

    Δf = τ̂ − τ = (M̂ − M) q̈ + (N̂ − h)                                   (Eq. 36, SPEC's (M̂ − M))

where τ = M q̈ + h is the exact model (:class:`~rss6_pin.dynamics.exact.ExactModel`).
:func:`run_model_error` computes F_i = sup |Δf_i| over an
:class:`~rss6_pin.analysis.model_error.error_region.ErrorRegion` and reports on it; the pieces, each
importing only those above it:

- :mod:`~rss6_pin.analysis.model_error.error_region`: the region and the default one of the experiments;
- :mod:`~rss6_pin.analysis.model_error.error_terms`: Δf at given states and its exact supremum over
  (ξ, ξ̇, payload) at one pose;
- :mod:`~rss6_pin.analysis.model_error.error_bounds`: the bounds, their worst cases and bounds.json;
- :mod:`~rss6_pin.analysis.model_error.search_settings`, :mod:`~rss6_pin.analysis.model_error.pose_refinement`,
  :mod:`~rss6_pin.analysis.model_error.bounds_search`: the search over the pose (:func:`compute_bounds`);
- :mod:`~rss6_pin.analysis.model_error.model_comparison`, :mod:`~rss6_pin.analysis.model_error.figures`,
  :mod:`~rss6_pin.analysis.model_error.report`: what report.md shows.

Output: :func:`run_model_error` writes ``bounds.json`` (one object per variant: an
object when one variant was run, a list of objects in the order run when several
were; :func:`load_bounds` reads either), ``report.md``, ``report.html``, ``index.html`` and its PNG figures, all
as one set (:func:`rss6_pin.files.write_file_set`) and only after every result has been computed.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from rss6_pin.analysis.executor import LOCAL, Executor
from rss6_pin.design import Design
from rss6_pin.dynamics.decoupled import VARIANTS
from rss6_pin.errors import InvalidInputError
from rss6_pin.files import check_output_folder, write_file_set
from rss6_pin.records import NOT_IN_JSON, to_json

from . import search_settings
from .bounds_search import SearchResult, check_seed, checked_variants, compute_bounds
from .error_bounds import Bounds, load_bounds
from .error_region import ErrorRegion, SafetyFactors, check_region, default_region, experiment_envelope
from .error_terms import ESTIMATES, ErrorEvaluator, pose_supremum
from .model_comparison import error_map, home_comparison
from .report import ModelErrorReport, render_report, report_files
from .search_settings import SearchSettings

#: The public names, with those the CLI and the reproduce job import from here.
__all__ = [
    "ESTIMATES",
    "FULL",
    "QUICK",
    "SENSITIVITY_MARGINS_M2",
    "VARIANTS",
    "ModelErrorSettings",
    "ModelErrorSummary",
    "SafetyFactors",
    "compute_bounds",
    "default_region",
    "experiment_envelope",
    "load_bounds",
    "run_model_error",
]

logger = logging.getLogger(__name__)

#: The job named in the manifest of its output folder (:mod:`rss6_pin.files`).
JOB = "model-error"

#: Reachability margins [m²] of the sensitivity table of a full run (the default region's is 1e-3).
SENSITIVITY_MARGINS_M2 = (2e-3, 5e-3, 1e-2)


@dataclass(frozen=True)
class ModelErrorSettings:
    """What :func:`run_model_error` computes.

    Parameters
    ----------
    variants : tuple of {"paper", "consistent"}
    seed : int
        Seed of the search's random samples.
    search : SearchSettings
        Effort of the main search (:data:`~rss6_pin.analysis.model_error.search_settings.FULL` or ``QUICK``).
    margins_m2 : tuple of float
        Larger reachability margins [m²] for the sensitivity table (smaller regions, each searched with
        ``margin_search``); the main search is warm-started from them.
    margin_search : SearchSettings
        Effort per margin of the sensitivity table.
    region : ErrorRegion or None
        The region; None for :func:`default_region` (the experiments' envelope with :class:`SafetyFactors`).
    region_origin : dict or None
        How a given ``region`` was made (recorded in bounds.json and described in the report); for the
        default region it is filled in by the job.
    smoke : bool
        A smoke run (the :data:`QUICK` preset): the report says so and leaves out what only a full run computes.
    """

    variants: tuple[str, ...] = VARIANTS
    seed: int = 0
    search: SearchSettings = search_settings.FULL
    margins_m2: tuple[float, ...] = SENSITIVITY_MARGINS_M2
    margin_search: SearchSettings = search_settings.SENSITIVITY
    region: ErrorRegion | None = None
    region_origin: dict | None = field(default=None, compare=False)
    smoke: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "variants", checked_variants(self.variants))
        object.__setattr__(self, "margins_m2", tuple(self.margins_m2))
        check_seed(self.seed)


#: The full run (about 3 minutes on two cores) and the smoke run of ``rss6 model-error --quick`` (about 10 s).
FULL = ModelErrorSettings()
QUICK = ModelErrorSettings(search=search_settings.QUICK, margins_m2=(), smoke=True)


@dataclass(frozen=True)
class ModelErrorSummary:
    """What :func:`run_model_error` wrote into ``folder`` and its bounds, one per variant in the order run.

    ``F_max_nm`` is max_i F_i per variant and ``F_per_joint_nm`` the F_i of each variant [N·m].
    """

    folder: Path
    files: tuple[str, ...]
    variants: tuple[str, ...]
    F_max_nm: tuple[float, ...]
    F_per_joint_nm: tuple[tuple[float, ...], ...]
    bounds: tuple[Bounds, ...] = field(metadata=NOT_IN_JSON)


def run_model_error(out: str | os.PathLike, design: Design | None = None, settings: ModelErrorSettings = FULL,
                    executor: Executor | None = None) -> ModelErrorSummary:
    """Compute the bounds and write ``bounds.json``, ``report.md``, its PNGs and ``index.html`` into ``out``.

    Every input is checked before any model is built; every file is rendered in memory
    first and then written atomically, so a failed run leaves no (partial) output file.

    Parameters
    ----------
    out : path
        Created if missing.
    design : Design, optional
        Default: the paper's (its ``payload_mass`` is ignored: the payload is the region's range).
    settings : ModelErrorSettings
        :data:`FULL` (default), :data:`QUICK` or your own.
    executor : Executor, optional
        Where the refinements run, with progress bars (default: :data:`~rss6_pin.analysis.executor.LOCAL`).
    """
    started = time.perf_counter()
    executor = executor or LOCAL
    design, region, origin = _checked_inputs(design, settings)
    folder = check_output_folder(out, JOB)
    check_region(design, region)
    variants, seed = settings.variants, settings.seed
    sensitivity = _margin_sensitivity(design, region, variants, sorted(settings.margins_m2, reverse=True),
                                      settings.margin_search, seed, executor)
    result = compute_bounds(design, region, variants, settings.search, seed, executor,
                            warm_start=[b for r in sensitivity for b in r.bounds])
    evaluator = ErrorEvaluator(design, region.payload_mass_range_kg, variants)
    maps = tuple(error_map(evaluator, region, axes, settings.search.map_points) for axes in ((0, 1), (3, 4)))
    centre = pose_supremum(evaluator, region.box.bounds.mean(axis=1), region)
    home = home_comparison(evaluator)
    total_s = time.perf_counter() - started
    bounds = tuple(
        dataclasses.replace(b, details={**b.details, "region_origin": origin, "total_runtime_s": total_s,
                                        "margin_sensitivity": _sensitivity_table(sensitivity, v),
                                        "design": dataclasses.asdict(design)})
        for v, b in enumerate(result.bounds))
    report = ModelErrorReport(design, dataclasses.replace(result, bounds=bounds), home, maps, origin, settings.smoke,
                              centre, tuple(sensitivity), total_s)
    page, figures = render_report(report)
    payload = [b.to_dict() for b in bounds]
    encoded = to_json(payload[0] if len(payload) == 1 else payload) + "\n"
    files = {**figures, "bounds.json": encoded, **report_files(page, design)}
    write_file_set(folder, files, JOB)
    return ModelErrorSummary(folder, tuple(files), variants,
                             tuple(float(b.F_per_joint_nm.max()) for b in bounds),
                             tuple(tuple(float(f) for f in b.F_per_joint_nm) for b in bounds), bounds)


def _checked_inputs(design: Design | None, settings: ModelErrorSettings) -> tuple[Design, ErrorRegion, dict | None]:
    """The design, the region and its origin of a run, checked (and defaulted) before any model is built."""
    design = Design.paper() if design is None else design
    if not isinstance(design, Design):
        raise InvalidInputError("design", type(design).__name__, "must be a rss6_pin.Design")
    if not isinstance(settings, ModelErrorSettings):
        raise InvalidInputError("settings", type(settings).__name__, "must be a ModelErrorSettings")
    region, origin = settings.region, settings.region_origin
    if region is None:
        envelope, safety = experiment_envelope(), SafetyFactors()
        region = default_region(safety, envelope)
        origin = {"envelope": envelope.to_dict(), "safety": safety.to_dict()}
    for k, margin in enumerate(settings.margins_m2):
        if not (math.isfinite(margin) and margin > region.gamma_margin_m2):
            raise InvalidInputError(f"margins_m2[{k}]", margin,
                                    f"must exceed the region's {region.gamma_margin_m2:g} m²")
    return design, region, origin


def _sensitivity_table(sensitivity: Sequence[SearchResult], variant: int) -> list[dict]:
    return [{"gamma_margin_m2": r.bounds[variant].region.gamma_margin_m2,
             "F_per_joint_nm": r.bounds[variant].F_per_joint_nm.tolist()} for r in sensitivity]


def _margin_sensitivity(design, region, variants, margins, settings, seed, executor) -> list[SearchResult]:
    """F for the region with larger reachability margins (smaller regions), largest margin first.

    Each run is warm-started from the previous one, so F can only grow as the margin
    shrinks; margins whose region holds no reachable pose are skipped.
    """
    results: list[SearchResult] = []
    for margin in margins:
        smaller = dataclasses.replace(region, gamma_margin_m2=margin)
        try:
            check_region(design, smaller)
        except InvalidInputError:
            logger.warning("margin %g m²: no reachable pose, skipped", margin)
            continue
        warm = results[-1].bounds if results else ()
        results.append(compute_bounds(design, smaller, variants, settings, seed, executor, warm_start=warm))
    return results
