"""Design sweeps: vary :class:`~rss6_pin.Design` fields over ranges and compare the designs.

A config file (TOML) names the fields and their ranges::

    method = "lhs"          # "grid" (every combination), "lhs" (seeded Latin hypercube, scipy.stats.qmc)
                            # or "optimise" (NSGA-II over the ranges: :mod:`.optimise`)
    samples = 16            # lhs: number of designs
    seed = 0                # lhs: seed of the hypercube; optimise: seed of the search
    population = 12         # optimise: designs per generation
    generations = 5         # optimise: generations
    [base]                  # optional: fixed Design fields (default: the paper's design, or --design)
    payload_mass = 0.2
    [fields.r_p]            # a scalar field ...
    range = [0.12, 0.17]
    points = 3              # grid: values per field (default 3)
    [fields."lambda_p[0]"]  # ... or one entry of a sequence field
    range = [0.5, 0.6]
    [fields.lambda_b_half_gap_rad]  # a symmetric variation: every pair of base points moves apart
    range = [0.1, 0.3]      # or together about its centre (lambda_p_half_gap_rad: the platform's)
    [metrics]               # optional overrides of the per-design settings
    resolution_m = 0.005
    task_box_m = [[-0.015, 0.015], [-0.015, 0.015], [-0.01, 0.01]]
    task_resolution_m = 0.0025
    [objectives]            # the Pareto set's objectives, two or more (default: these two)
    volume_m3 = "max"
    peak_holding_torque_nm = "min"
    constraints = ["gci >= 0.25"]   # optional: a design is feasible when it meets every one

Per design (one chunk of the executor each): the workspace volume at R = I (the admissible component that
holds home, the declared joint limits included) and its GCI, the volume where every Γ_i ≥ 0 (see
:mod:`~rss6_pin.analysis.sweeps.workspace`), the worst condition number of J over the task box (offsets
from home at R = I; inf if the box is not wholly reachable), and the peak static holding torque over
the task box's corners and home (exact model, gravity and payload), and the largest model-error bound
max_i F_i of the paper's decoupled model (the SMC's, Eq. 37) over the experiments' region
(:func:`~rss6_pin.analysis.model_error.job.default_region`) with the coarse search of ``rss6 model-error --quick``,
about a second a design (NaN where that region holds no reachable pose of the design).  A design that cannot be
built (:class:`~rss6_pin.errors.DesignError`) or assembled is recorded with its status and reason, and the sweep
goes on.  The Pareto set is taken over the chosen objectives among the feasible designs
(:func:`~rss6_pin.analysis.sweeps.pareto.pareto_mask`).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import os
import re
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import qmc

from rss6_pin.analysis.executor import Executor
from rss6_pin.analysis.model_error.bounds_search import compute_bounds
from rss6_pin.analysis.model_error.error_region import (
    SafetyFactors,
    check_region,
    default_region,
    experiment_envelope,
)
from rss6_pin.analysis.model_error.search_settings import QUICK
from rss6_pin.design import Design
from rss6_pin.errors import DesignError, InvalidInputError, Rss6Error
from rss6_pin.files import claim_output_folder, output_set, write_json_atomic
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy
from rss6_pin.records import NOT_IN_JSON

from .chunks import check_memory, design_fields, run_sweep
from .grid import Grid
from .optimise import SearchSettings, nsga2
from .pareto import pareto_mask
from .workspace import (
    BYTES_PER_POINT,
    WorkspaceSettings,
    home_component,
    pose_measures,
    position_chunk,
    position_grid,
    torque_chunk,
    workspace_measures,
)

#: The job named in the manifest of its output folder (:mod:`rss6_pin.files`).
JOB = "design-sweep"
METRICS = ("volume_m3", "reachable_volume_m3", "gci", "worst_condition", "peak_holding_torque_nm",
           "task_box_reachable", "model_error_f_max_nm")
#: The objectives of the Pareto set where a config names none.
DEFAULT_OBJECTIVES = {"volume_m3": "max", "peak_holding_torque_nm": "min"}
#: Pseudo-fields of a symmetric variation: the half-angle between the two legs of each pair [rad], the pairs
#: keeping their centres (base points: ``lambda_b``, platform points: ``lambda_p``).
SYMMETRIC_FIELDS = {"lambda_b_half_gap_rad": "lambda_b", "lambda_p_half_gap_rad": "lambda_p"}
_FIELD_KEY = re.compile(r"^(?P<name>[a-z_0-9]+)(\[(?P<index>\d+)\])?$")
_CONSTRAINT = re.compile(r"^\s*(?P<metric>[a-z_0-9]+)\s*(?P<op>>=|<=)\s*(?P<value>[-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class MetricSettings:
    """Per-design grids: workspace step, task box (offsets from home [m]) and its step."""

    resolution_m: float = 0.005
    search_resolution_m: float = 0.02
    #: ±15 mm in x and y, ±10 mm in z: inside the paper design's cube around home (±15.2 mm), so that its
    #: worst condition number is finite.
    task_box_m: tuple[tuple[float, float], ...] = ((-0.015, 0.015), (-0.015, 0.015), (-0.01, 0.01))
    task_resolution_m: float = 0.0025


QUICK_METRICS = MetricSettings(resolution_m=0.02, search_resolution_m=0.03, task_resolution_m=0.01)


@dataclass(frozen=True)
class DesignSweepSettings:
    """What :func:`run_design_sweep` evaluates, read from a config by :func:`load_config`.

    Parameters
    ----------
    fields : tuple of str
        The varied fields (``name`` or ``name[i]``).
    values : ndarray, shape (designs, fields)
        One row of field values per design.
    metrics : MetricSettings
        The per-design grids.
    objectives : dict
        Metric -> "min" or "max": the Pareto set's objectives.
    constraints : tuple of (metric, ">=" or "<=", value)
        What a feasible design meets.
    base_fields : dict
        The config's ``[base]`` table: fixed Design fields set on the job's design before the varied ones.
    source : dict
        The config as read.
    ranges : ndarray, shape (fields, 2), optional
        Each field's [lo, hi].
    search : SearchSettings, optional
        With ``method = "optimise"``: NSGA-II's settings; ``values`` is then empty and the designs are the ones the
        search asks for (:func:`run_design_sweep`).
    """

    fields: tuple[str, ...]
    values: np.ndarray
    metrics: MetricSettings
    base_fields: dict
    source: dict
    objectives: dict = dataclasses.field(default_factory=lambda: dict(DEFAULT_OBJECTIVES))
    constraints: tuple[tuple[str, str, float], ...] = ()
    ranges: np.ndarray | None = None
    search: SearchSettings | None = None

    def base(self, design: Design) -> Design:
        """``design`` with the config's ``[base]`` fields."""
        return dataclasses.replace(design, **self.base_fields)


def _field_setter(key: str):
    """(name, index) of a config field key ``name`` or ``name[i]``, checked against Design's fields (or a
    symmetric pseudo-field of :data:`SYMMETRIC_FIELDS`, index None)."""
    if key in SYMMETRIC_FIELDS:
        return key, None
    match = _FIELD_KEY.match(key)
    known = {f.name: f for f in dataclasses.fields(Design)}
    if match is None or match["name"] not in known:
        raise InvalidInputError(f"fields.{key}", key, f"is not a Design field; known: {sorted(known)}")
    name, index = match["name"], match["index"]
    sequence = isinstance(getattr(Design(), name), tuple)
    if sequence != (index is not None):
        rule = "is a sequence: vary one entry, name[i]" if sequence else "is a scalar: no [i]"
        raise InvalidInputError(f"fields.{key}", key, rule)
    if sequence and int(index) >= len(getattr(Design(), name)):
        raise InvalidInputError(f"fields.{key}", key, f"index out of range (length {len(getattr(Design(), name))})")
    return name, None if index is None else int(index)


def apply_values(base: Design, fields: tuple[str, ...], values: np.ndarray) -> Design:
    """The design ``base`` with ``fields`` set to ``values`` (DesignError if it cannot be built)."""
    changes: dict[str, object] = {}
    for key, value in zip(fields, values, strict=True):
        name, index = _field_setter(key)
        if name in SYMMETRIC_FIELDS:
            target = SYMMETRIC_FIELDS[name]
            changes[target] = with_half_gap(getattr(base, target), float(value))
        elif index is None:
            changes[name] = int(value) if name == "rotor_teeth" else float(value)
        else:
            entries = list(changes.get(name, getattr(base, name)))
            entries[index] = float(value)
            changes[name] = tuple(entries)
    return dataclasses.replace(base, **changes)


def leg_pairs(angles: tuple[float, ...]) -> list[tuple[int, int]]:
    """The three pairs of legs whose angles lie closest together on the circle (each leg in one pair)."""
    a = np.asarray(angles)
    gap = lambda i, j: abs((a[i] - a[j] + np.pi) % (2 * np.pi) - np.pi)  # noqa: E731
    order = sorted((gap(i, j), i, j) for i in range(6) for j in range(i + 1, 6))
    pairs, used = [], set()
    for _, i, j in order:
        if i not in used and j not in used:
            pairs.append((i, j))
            used |= {i, j}
    return sorted(pairs)


def half_gap(angles: tuple[float, ...]) -> float:
    """The mean half-angle between the two legs of each pair of :func:`leg_pairs` [rad]."""
    a = np.asarray(angles)
    return float(np.mean([abs((a[j] - a[i] + np.pi) % (2 * np.pi) - np.pi) / 2 for i, j in leg_pairs(angles)]))


def with_half_gap(angles: tuple[float, ...], half_gap_rad: float) -> tuple[float, ...]:
    """``angles`` with each pair of :func:`leg_pairs` set ``half_gap_rad`` either side of its centre."""
    original = np.asarray(angles, dtype=float)
    a = original.copy()
    for i, j in leg_pairs(angles):
        difference = (a[j] - a[i] + np.pi) % (2 * np.pi) - np.pi
        centre, sign = a[i] + difference / 2, 1.0 if difference >= 0 else -1.0
        a[i], a[j] = centre - sign * half_gap_rad, centre + sign * half_gap_rad
    moved = (a - original + np.pi) % (2 * np.pi) - np.pi  # each angle keeps its own turn of the circle
    return tuple(float(v) for v in original + moved)


def _ranges(table: dict) -> tuple[tuple[str, ...], np.ndarray, list[int]]:
    fields = table.get("fields")
    if not isinstance(fields, dict) or not fields:
        raise InvalidInputError("fields", fields, "the config must vary at least one field ([fields.NAME])")
    names, ranges, points = [], [], []
    for key, spec in fields.items():
        _field_setter(key)
        span = spec.get("range") if isinstance(spec, dict) else None
        try:
            lo, hi = (float(v) for v in span)
        except (TypeError, ValueError):
            raise InvalidInputError(f"fields.{key}.range", span, "must be [lo, hi]") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidInputError(f"fields.{key}.range", [lo, hi], "is empty or inverted: need finite lo < hi")
        count = spec.get("points", 3)
        if not isinstance(count, int) or isinstance(count, bool) or count < 2:
            raise InvalidInputError(f"fields.{key}.points", count, "must be an integer >= 2")
        names.append(key)
        ranges.append((lo, hi))
        points.append(count)
    return tuple(names), np.array(ranges), points


def design_values(table: dict) -> tuple[tuple[str, ...], np.ndarray]:
    """The varied fields and one row of values per design, from a config table (none for a search)."""
    names, ranges, points = _ranges(table)
    method = table.get("method", "grid")
    if method == "optimise":
        return names, np.empty((0, len(names)))
    if method == "grid":
        axes = [np.linspace(lo, hi, n) for (lo, hi), n in zip(ranges, points, strict=True)]
        check_memory("designs (grid)", math.prod(points), 1e6)  # each design: ~1 MB of grids while it runs
        return names, np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, len(names))
    if method == "lhs":
        samples, seed = table.get("samples", 16), table.get("seed", 0)
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            raise InvalidInputError("samples", samples, "must be an integer >= 1")
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise InvalidInputError("seed", seed, "must be an integer")
        unit = qmc.LatinHypercube(d=len(names), rng=np.random.default_rng(seed)).random(samples)
        return names, qmc.scale(unit, ranges[:, 0], ranges[:, 1])
    raise InvalidInputError("method", method, 'must be "grid", "lhs" or "optimise"')


def load_config(path: str | os.PathLike, metrics: MetricSettings | None = None) -> DesignSweepSettings:
    """Read and check a design-sweep config (see the module docstring).

    ``metrics`` are the per-design grids where the config has no ``[metrics]`` table (default
    :class:`MetricSettings`; :data:`QUICK_METRICS` is the quick preset).
    """
    try:
        with open(path, "rb") as stream:
            table = tomllib.load(stream)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError("config", str(path), f"is not valid TOML: {exc}") from exc
    known = {"method", "samples", "seed", "population", "generations", "base", "fields", "metrics", "objectives",
             "constraints"}
    for key in table:
        if key not in known:
            raise InvalidInputError(key, table[key], f"unknown key in {path}; known keys: {sorted(known)}")
    known_fields = {f.name for f in dataclasses.fields(Design)}
    for key, value in table.get("base", {}).items():
        if key not in known_fields:
            raise InvalidInputError(f"base.{key}", value, f"is not a Design field; known: {sorted(known_fields)}")
    metric_fields = {f.name for f in dataclasses.fields(MetricSettings)}
    for key in table.get("metrics", {}):
        if key not in metric_fields:
            raise InvalidInputError(f"metrics.{key}", table["metrics"][key], f"unknown; known: {sorted(metric_fields)}")
    given = dict(table.get("metrics", {}))
    if "task_box_m" in given:
        Grid.over("metrics.task_box_m", given["task_box_m"], 1.0)
        given["task_box_m"] = tuple(tuple(float(v) for v in pair) for pair in given["task_box_m"])
    fields, values = design_values(table)
    chosen = MetricSettings(**given) if "metrics" in table or metrics is None else metrics
    objectives = _objectives(table.get("objectives", DEFAULT_OBJECTIVES))
    search = None
    if table.get("method") == "optimise":
        search = SearchSettings(**{key: table[key] for key in ("population", "generations", "seed") if key in table})
    return DesignSweepSettings(fields, values, chosen, dict(table.get("base", {})), table, objectives,
                               _constraints(table.get("constraints", [])), _ranges(table)[1], search)


def _objectives(table: object) -> dict[str, str]:
    """The config's ``[objectives]``, checked: two or more metrics, each "min" or "max"."""
    if not isinstance(table, dict) or len(table) < 2:
        raise InvalidInputError("objectives", table, 'name two or more metrics, each "min" or "max"')
    for name, sense in table.items():
        if name not in METRICS:
            raise InvalidInputError(f"objectives.{name}", sense, f"unknown metric; known: {', '.join(METRICS)}")
        if sense not in ("min", "max"):
            raise InvalidInputError(f"objectives.{name}", sense, 'must be "min" or "max"')
    return dict(table)


def _constraints(entries: object) -> tuple[tuple[str, str, float], ...]:
    """The config's ``constraints``, a list of "metric >= value" or "metric <= value", checked."""
    if not isinstance(entries, list):
        raise InvalidInputError("constraints", entries, 'must be a list of "metric >= value" or "metric <= value"')
    parsed = []
    for entry in entries:
        match = _CONSTRAINT.match(entry) if isinstance(entry, str) else None
        if match is None:
            raise InvalidInputError("constraints", entry, 'must read "metric >= value" or "metric <= value"')
        if match["metric"] not in METRICS:
            raise InvalidInputError("constraints", entry, f"unknown metric; known: {', '.join(METRICS)}")
        try:
            value = float(match["value"])
        except ValueError:
            raise InvalidInputError("constraints", entry, "the bound must be a number") from None
        parsed.append((match["metric"], match["op"], value))
    return tuple(parsed)


def feasible(table: dict[str, np.ndarray], constraints: tuple[tuple[str, str, float], ...]) -> np.ndarray:
    """True for the designs that were evaluated and meet every constraint (NaN fails)."""
    ok = table["status"] == "ok"
    with np.errstate(invalid="ignore"):
        for metric, op, value in constraints:
            column = np.asarray(table[metric], dtype=float)
            ok &= column >= value if op == ">=" else column <= value
    return ok


def closest_design(table: dict[str, np.ndarray], constraints: tuple[tuple[str, str, float], ...]) -> dict | None:
    """The evaluated design that misses the constraints by the least (violations relative to each bound,
    summed), with its misses; None if no design was evaluated."""
    ok = np.flatnonzero(table["status"] == "ok")
    if not ok.size:
        return None
    miss = np.zeros(len(ok))
    for metric, op, value in constraints:
        column = np.asarray(table[metric], dtype=float)[ok]
        short = (value - column) if op == ">=" else (column - value)
        miss += np.where(np.isfinite(short), np.maximum(short, 0.0), np.inf) / max(abs(value), 1e-12)
    k = ok[int(np.argmin(miss))]
    return {"design": int(table["design"][k]), "relative_miss": float(miss.min()),
            **{metric: float(table[metric][k]) for metric, _, _ in constraints}}


# ----------------------------------------------------------------------------- one design
def design_metrics(design: Design, metrics: MetricSettings) -> dict[str, float]:
    """The metrics of one design (see the module docstring); raises Rss6Error if it cannot assemble."""
    identity = np.eye(3)
    settings = WorkspaceSettings(resolution_m=metrics.resolution_m, search_resolution_m=metrics.search_resolution_m)
    home = home_pose(design)[0]
    grid = position_grid(design, identity, settings)
    data = position_chunk(design, identity[None], grid, (0, grid.size), limits=settings.limits)
    component, _, _ = home_component(grid, data["admissible"])
    workspace = workspace_measures(grid, component, data, component, "m3")
    reachable_volume = float(np.count_nonzero(data["reachable"]) * np.prod(grid.step))
    task = Grid.over("metrics.task_box_m", metrics.task_box_m, metrics.task_resolution_m)
    check_memory("metrics.task_box_m", task.size, BYTES_PER_POINT)
    inside = pose_measures(design, home + task.points(), identity)
    corners = np.array(list(itertools.product(*metrics.task_box_m)))
    poses = np.concatenate([home[None], home + corners])
    peak = torque_chunk(design, (poses, np.broadcast_to(rpy(0.0, 0.0, 0.0), (len(poses), 3, 3))))["peak_torque_nm"]
    if not np.isfinite(peak[0]):
        raise InvalidInputError("design", "home pose", "the exact model cannot assemble it")
    reachable = bool(np.all(inside["reachable"]))
    return {"volume_m3": workspace["volume_m3"], "reachable_volume_m3": reachable_volume,
            "gci": workspace.get("gci", math.nan),
            "worst_condition": float(np.max(inside["condition"])) if reachable else math.inf,
            "peak_holding_torque_nm": float(np.nanmax(peak)), "task_box_reachable": float(reachable),
            "model_error_f_max_nm": model_error_bound(design)}


@functools.cache
def _experiments_region():
    """The default model-error region (the experiments' envelope with the safety factors), made once."""
    return default_region(SafetyFactors(), experiment_envelope())


def model_error_bound(design: Design) -> float:
    """max_i F_i [N·m] of the paper's decoupled model over the experiments' region, by the coarse search of
    ``rss6 model-error --quick`` (seed 0); NaN if the region holds no reachable pose of ``design``."""
    region = _experiments_region()
    try:
        check_region(design, region)
    except InvalidInputError:
        return math.nan
    bounds = compute_bounds(design, region, ("paper",), QUICK, seed=0).bounds[0]
    return float(np.max(bounds.F_per_joint_nm))


def design_chunk(base: Design, settings: DesignSweepSettings, row: np.ndarray | None) -> dict[str, np.ndarray]:
    """Metrics, status and reason of the design with the fields' values ``row`` (None: the base design itself, e.g.
    the paper's)."""
    values = {name: math.nan for name in METRICS}
    try:
        design = base if row is None else apply_values(base, settings.fields, row)
        values |= design_metrics(design, settings.metrics)
        status, reason = "ok", ""
    except DesignError as exc:
        status, reason = "invalid", str(exc)
    except Rss6Error as exc:
        status, reason = "not assembled", str(exc)
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:  # Pinocchio's own failures
        status, reason = "not assembled", f"{type(exc).__name__}: {exc}"
    return {**{k: np.array(v) for k, v in values.items()}, "status": np.array(status), "reason": np.array(reason)}


# ----------------------------------------------------------------------------- the sweep
@dataclass(frozen=True)
class DesignSweepSummary:
    """What :func:`run_design_sweep` wrote into ``folder``, its counts and its table (one entry per design).

    ``table`` holds the columns of ``designs.parquet``; ``pareto`` the indices (``design`` column) of the designs
    on the volume-torque front.
    """

    folder: Path
    files: tuple[str, ...]
    designs: int
    ok: int
    pareto: tuple[int, ...]
    computed_chunks: int
    reused_chunks: int
    table: dict[str, np.ndarray] = field(metadata=NOT_IN_JSON)


def run_design_sweep(out: str | os.PathLike, design: Design | None = None, settings: DesignSweepSettings | None = None,
                     executor: Executor | None = None) -> DesignSweepSummary:
    """Evaluate every design of ``settings`` and the base design (``design`` with the config's ``[base]``).

    Writes DIR/designs.parquet, DIR/pareto.png, DIR/summary.json and the report (report.md, report.html,
    index.html with the table of designs: :mod:`.pages`); ``executor`` runs the
    designs (default: :data:`~rss6_pin.analysis.executor.LOCAL`).
    """
    from .outputs import write_design_outputs  # lazy: pyarrow, matplotlib
    from .pages import design_sweep_report, write_report

    if settings is None:
        raise InvalidInputError("settings", None, "a design sweep needs its config: load_config(path)")
    base = settings.base(design or Design.paper())
    out = claim_output_folder(out, JOB)
    runs = []

    def evaluate(name: str, rows: list[np.ndarray | None]) -> list[dict[str, np.ndarray]]:
        fingerprint = {"base": design_fields(base), "fields": list(settings.fields),
                       "values": [None if row is None else np.asarray(row).tolist() for row in rows],
                       "metrics": dataclasses.asdict(settings.metrics)}
        runs.append(run_sweep(functools.partial(design_chunk, base, settings), rows, out / "chunks" / name,
                              fingerprint, executor, f"design sweep ({name})"))
        return list(runs[-1].chunks)

    if settings.search is None:
        results = evaluate("designs", [*settings.values, None])
        values, generation = settings.values, None
    else:
        asked = nsga2(settings.ranges, settings.objectives, settings.constraints, settings.search,
                      lambda g, rows: evaluate(f"generation-{g:03d}", list(rows)))
        results = [c for run in runs for c in run.chunks]  # every generation's, in order
        results += evaluate("base", [None])
        values = np.concatenate(asked)
        generation = np.concatenate([np.full(len(rows), g) for g, rows in enumerate(asked)] + [[-1]])
    count = len(values)
    columns = {name: np.stack([c[name] for c in results]) for name in (*METRICS, "status", "reason")}
    values = np.concatenate([values, [[_base_value(base, key) for key in settings.fields]]])
    table = {"design": np.r_[np.arange(count), -1], **{key: values[:, k] for k, key in enumerate(settings.fields)},
             **({} if generation is None else {"generation": generation}),
             **columns, "is_paper": np.array([False] * count + [base == Design.paper()])}
    table["task_box_reachable"] = table["task_box_reachable"] == 1.0
    table["feasible"] = feasible(table, settings.constraints)
    table["pareto"] = np.zeros(count + 1, dtype=bool)
    candidates = np.flatnonzero(table["feasible"])
    if candidates.size:
        chosen = pd.DataFrame({name: table[name][candidates] for name in settings.objectives})
        table["pareto"][candidates] = pareto_mask(chosen, settings.objectives)
    summary = {
        "designs": count + 1, "ok": int(np.sum(table["status"] == "ok")), "fields": list(settings.fields),
        "metrics": dataclasses.asdict(settings.metrics), "objectives": settings.objectives,
        "constraints": [f"{m} {op} {v:g}" for m, op, v in settings.constraints],
        "feasible": int(candidates.size), "pareto": [int(k) for k in table["design"][table["pareto"]]],
        "closest_design": None if candidates.size else closest_design(table, settings.constraints),
        "computed_chunks": sum(run.computed for run in runs), "reused_chunks": sum(run.reused for run in runs),
        "search": None if settings.search is None else dataclasses.asdict(settings.search)}
    with output_set(out, JOB, kept=("chunks",)) as staging:
        write_design_outputs(staging, table, settings.fields, settings.objectives)
        write_json_atomic(staging / "summary.json", summary)
        pages = write_report(staging, design_sweep_report(summary, table, base), base,
                             ("designs.parquet", "summary.json"))
    files = ("designs.parquet", "pareto.png", "summary.json", *pages)
    pareto = tuple(int(k) for k in table["design"][table["pareto"]])
    return DesignSweepSummary(out, files, summary["designs"], summary["ok"], pareto, summary["computed_chunks"],
                              summary["reused_chunks"], table)


def design_sweep(config: str | os.PathLike | DesignSweepSettings, design: Design | None = None,
                 executor: Executor | None = None, quick: bool = False) -> pd.DataFrame:
    """Every design of a sweep config (a path, or :func:`load_config`'s settings) evaluated, in memory: one row
    per design with the varied fields, the metrics (SI), ``status``, ``reason``, ``feasible`` and ``pareto``.

    Examples
    --------
    >>> from rss6_pin.analysis.sweeps.design import design_sweep
    >>> table = design_sweep("sweep.toml", quick=True)               # doctest: +SKIP
    >>> table[table.pareto].sort_values("volume_m3")                 # doctest: +SKIP
    """
    settings = config if isinstance(config, DesignSweepSettings) else load_config(
        config, QUICK_METRICS if quick else None)
    with tempfile.TemporaryDirectory() as folder:
        summary = run_design_sweep(folder, design, settings, executor)
    return pd.DataFrame(summary.table)


def exported_design(settings: DesignSweepSettings, index: int, design: Design | None = None,
                    table: pd.DataFrame | None = None) -> Design:
    """Design ``index`` of a sweep (−1: the base design), to write with :meth:`~rss6_pin.Design.to_toml`.

    A search's designs exist only once it ran: ``table`` is then its ``designs.parquet``, whose row ``index`` gives
    the fields' values.
    """
    base = settings.base(design or Design.paper())
    if settings.search is not None and index != -1:
        if table is None:
            raise InvalidInputError("export", index, "an optimised sweep's designs are those it evaluated: pass its "
                                    "designs.parquet (--designs DIR/designs.parquet)")
        rows = table[table["design"] == index]
        if len(rows) != 1 or any(key not in table.columns for key in settings.fields):
            last = int(table["design"].max())
            raise InvalidInputError("export", index, f"is not a design of that table (0 to {last}, or -1) or the "
                                    "table is of another config")
        return apply_values(base, settings.fields, rows[list(settings.fields)].to_numpy(dtype=float)[0])
    if not (isinstance(index, int) and -1 <= index < len(settings.values)):
        raise InvalidInputError("export", index, f"a design of this sweep: -1 (the base) to {len(settings.values) - 1}")
    return base if index < 0 else apply_values(base, settings.fields, settings.values[index])


def _base_value(base: Design, key: str) -> float:
    name, index = _field_setter(key)
    if name in SYMMETRIC_FIELDS:
        return half_gap(getattr(base, SYMMETRIC_FIELDS[name]))
    value = getattr(base, name)
    return float(value if index is None else value[index])
