"""Design sweeps: configs are checked, failed designs are recorded, the Pareto set over the chosen objectives
against a brute-force filter, constraints, the export round trip, the symmetric gap; the CLI."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from rss6_pin import Design
from rss6_pin.analysis.executor import SERIAL
from rss6_pin.analysis.sweeps import design as ds
from rss6_pin.cli.app import main
from rss6_pin.errors import InvalidInputError


def _config(tmp_path, text: str):
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_a_design_that_cannot_be_built_is_recorded_and_the_sweep_goes_on(tmp_path) -> None:
    # l2 = 0.15 m is shorter than the 0.224 m from A_i to B_i at θ = 0: Design refuses it.
    config = ds.load_config(_config(tmp_path, """
method = "grid"
[fields.l2]
range = [0.15, 0.285]
points = 2
[fields.r_p]
range = [0.135, 0.145]
points = 2
"""), ds.QUICK_METRICS)
    table = ds.run_design_sweep(tmp_path / "out", None, config, SERIAL).table
    assert list(table["status"]) == ["invalid", "invalid", "ok", "ok", "ok"]
    assert "'l2'" in table["reason"][0] and table["reason"][2] == ""
    assert np.isnan(table["volume_m3"][0]) and np.all(table["volume_m3"][2:] > 0)
    paper = table["is_paper"]
    assert list(paper) == [False] * 4 + [True]
    # The last grid design is the paper's (l2 = 0.285, r_p = 0.145): the same metrics as the base row.
    for name in ds.METRICS:
        assert table[name][3] == table[name][4]
    rows = pq.read_table(tmp_path / "out" / "designs.parquet").to_pandas()
    assert list(rows["status"]) == list(table["status"])
    assert {"l2", "r_p", "volume_m3", "gci", "worst_condition", "peak_holding_torque_nm", "status",
            "reason"} <= set(rows.columns)
    assert (tmp_path / "out" / "pareto.png").stat().st_size > 10_000


def test_each_design_carries_its_model_error_bound(tmp_path) -> None:
    """F = max_i F_i of the paper's decoupled model per design: the quick model-error search of that design (the
    paper's design equal to a direct call), a design whose region of the experiments is out of reach NaN."""
    import dataclasses

    from rss6_pin.analysis.model_error.job import SafetyFactors as Safety
    from rss6_pin.analysis.model_error.job import compute_bounds, default_region, experiment_envelope
    from rss6_pin.analysis.model_error.search_settings import QUICK

    paper = Design.paper()
    region = default_region(Safety(), experiment_envelope())
    direct = compute_bounds(paper, region, ("paper",), QUICK, seed=0).bounds[0].F_per_joint_nm
    assert ds.model_error_bound(paper) == float(np.max(direct))
    assert 0.1 < ds.model_error_bound(paper) < 2.0  # of the order of the switching gain the paper chose, F = 1.6 N·m
    # couplers barely longer than the 0.224 m from A_i to B_i at θ = 0: every leg near its type I boundary
    assert np.isnan(ds.model_error_bound(dataclasses.replace(paper, l2=0.2245)))
    config = ds.load_config(_config(tmp_path, """
method = "grid"
[fields.r_p]
range = [0.135, 0.145]
points = 2
"""), ds.QUICK_METRICS)
    table = ds.run_design_sweep(tmp_path / "out", None, config, SERIAL).table
    assert np.all(np.isfinite(table["model_error_f_max_nm"]))
    assert table["model_error_f_max_nm"][-1] == ds.model_error_bound(paper)  # the base row is the paper's design
    assert table["model_error_f_max_nm"][0] != table["model_error_f_max_nm"][1]


def test_latin_hypercube_is_seeded_and_spans_the_ranges(tmp_path) -> None:
    text = 'method = "lhs"\nsamples = 8\nseed = 3\n[fields.r_p]\nrange = [0.12, 0.17]\n' \
           '[fields."payload_offset[2]"]\nrange = [0.0, 0.05]\n'
    one, two = (ds.load_config(_config(tmp_path, text)) for _ in range(2))
    np.testing.assert_array_equal(one.values, two.values)
    assert one.values.shape == (8, 2)
    # Latin hypercube: exactly one sample in each eighth of each range.
    for k, (lo, hi) in enumerate([(0.12, 0.17), (0.0, 0.05)]):
        bins = np.floor((one.values[:, k] - lo) / (hi - lo) * 8).astype(int)
        assert sorted(bins) == list(range(8))
    design = ds.apply_values(Design.paper(), one.fields, one.values[0])
    assert design.payload_offset == (0.0, 0.0, one.values[0, 1]) and design.r_p == one.values[0, 0]


@pytest.mark.parametrize(("text", "match"), [
    ("[fields.l3]\nrange = [0.1, 0.2]\n", "fields.l3 = 'l3': is not a Design field"),
    ("[fields.l2]\nrange = [0.3, 0.2]\n", r"fields.l2.range = \[0.3, 0.2\]: is empty or inverted"),
    ("[fields.l2]\nrange = [0.2, 0.2]\n", "is empty or inverted"),
    ("[fields.lambda_p]\nrange = [0.2, 0.3]\n", "is a sequence"),
    ("[fields.l2]\nrange = [0.2]\n", r"must be \[lo, hi\]"),
    ('method = "sobol"\n[fields.l2]\nrange = [0.2, 0.3]\n', "method = 'sobol'"),
    ("sample = 3\n[fields.l2]\nrange = [0.2, 0.3]\n", "sample = 3: unknown key"),
    ("[base]\nl9 = 1.0\n[fields.l2]\nrange = [0.2, 0.3]\n", "base.l9"),
    ("method = 'lhs'\nsamples = 0\n[fields.l2]\nrange = [0.2, 0.3]\n", "samples = 0"),
    ("", "the config must vary at least one field"),
    ('[fields.l2]\nrange = [0.2, 0.3]\n[objectives]\nvolume_m3 = "max"\n', "two or more"),
    ('[fields.l2]\nrange = [0.2, 0.3]\n[objectives]\nvolume_m3 = "max"\nspeed = "max"\n', "objectives.speed"),
    ('[fields.l2]\nrange = [0.2, 0.3]\n[objectives]\nvolume_m3 = "most"\ngci = "max"\n', "objectives.volume_m3"),
    ('constraints = ["gci > 0.2"]\n[fields.l2]\nrange = [0.2, 0.3]\n', "constraints"),
    ('constraints = ["speed >= 1"]\n[fields.l2]\nrange = [0.2, 0.3]\n', "unknown metric"),
    ('method = "optimise"\npopulation = 1\n[fields.l2]\nrange = [0.2, 0.3]\n', "population = 1: must be an integer"),
    ('method = "optimise"\ngenerations = 0\n[fields.l2]\nrange = [0.2, 0.3]\n', "generations = 0"),
    ('method = "optimise"\nseed = 1.5\n[fields.l2]\nrange = [0.2, 0.3]\n', "seed = 1.5"),
])
def test_bad_configs_name_the_field_and_value(tmp_path, text, match) -> None:
    """Fields, ranges, method, keys, objectives and constraints: each refusal names the field and the value."""
    with pytest.raises(InvalidInputError, match=match):
        ds.load_config(_config(tmp_path, text))


def _brute_force_front(costs: np.ndarray) -> np.ndarray:
    keep = np.zeros(len(costs), dtype=bool)
    for k in range(len(costs)):
        keep[k] = not np.any(np.all(costs <= costs[k], axis=1) & np.any(costs < costs[k], axis=1))
    return keep


def test_the_pareto_set_is_over_the_chosen_objectives_among_the_feasible_designs(tmp_path) -> None:
    config = ds.load_config(_config(tmp_path, """
method = "lhs"
samples = 5
seed = 3
constraints = ["gci >= 0.2"]
[fields.r_p]
range = [0.13, 0.16]
[fields.lambda_p_half_gap_rad]
range = [0.2, 0.4]
[objectives]
volume_m3 = "max"
gci = "max"
model_error_f_max_nm = "min"
"""), ds.QUICK_METRICS)
    table = ds.run_design_sweep(tmp_path / "out", None, config, SERIAL).table
    feasible = (table["status"] == "ok") & (table["gci"] >= 0.2)
    np.testing.assert_array_equal(table["feasible"], feasible)
    costs = np.column_stack([-table["volume_m3"], -table["gci"], table["model_error_f_max_nm"]])[feasible]
    np.testing.assert_array_equal(table["pareto"][feasible], _brute_force_front(costs))
    assert not np.any(table["pareto"] & ~feasible)
    # the report's table of designs: one row per design, the volume in litres, the Pareto set marked
    section = (tmp_path / "out" / "report.md").read_text().split("## The designs")[1].split("## Inputs")[0]
    rows = [line.split(" | ") for line in section.splitlines() if line.startswith("| ")][1:]  # past the header
    assert len(rows) == len(table["design"])
    volumes = [float(row[3]) for row in rows]
    np.testing.assert_allclose(volumes, table["volume_m3"] * 1e3, rtol=0, atol=5e-4 * max(volumes))
    assert [row[-2] == "yes" for row in rows] == list(table["pareto"])


def test_a_constraint_no_design_meets_names_the_closest_design(tmp_path, capsys) -> None:
    path = _config(tmp_path, 'method = "lhs"\nsamples = 2\nconstraints = ["gci >= 0.99"]\n'
                             '[fields.r_p]\nrange = [0.14, 0.15]\n')
    assert main(["design-sweep", "--config", str(path), "--out", str(tmp_path / "out"), "--quick",
                 "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "no design meets every constraint; the closest is design" in out and "gci = " in out
    import json

    record = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert record["feasible"] == 0 and record["pareto"] == [] and record["closest_design"]["gci"] < 0.99


def test_an_exported_design_gives_the_same_metrics(tmp_path, capsys) -> None:
    path = _config(tmp_path, 'method = "lhs"\nsamples = 2\nseed = 1\n[fields.l2]\nrange = [0.27, 0.3]\n'
                             '[fields.lambda_b_half_gap_rad]\nrange = [0.12, 0.2]\n')
    settings = ds.load_config(path, ds.QUICK_METRICS)
    table = ds.run_design_sweep(tmp_path / "out", None, settings, SERIAL).table
    target = tmp_path / "design1.toml"
    assert main(["design-sweep", "--config", str(path), "--export", "1", "--out", str(target)]) == 0
    exported = Design.from_toml(target)
    again = ds.design_metrics(exported, ds.QUICK_METRICS)
    for name in ("volume_m3", "gci", "worst_condition", "peak_holding_torque_nm"):
        assert again[name] == pytest.approx(float(table[name][1]), rel=1e-12), name
    assert ds.half_gap(exported.lambda_b) == pytest.approx(settings.values[1, 1], abs=1e-12)
    with pytest.raises(InvalidInputError, match="export"):
        ds.exported_design(settings, 2)


def test_the_symmetric_gap_moves_every_pair_about_its_centre() -> None:
    paper = Design.paper()
    assert ds.leg_pairs(paper.lambda_b) == [(0, 5), (1, 2), (3, 4)]
    assert ds.leg_pairs(paper.lambda_p) == [(0, 1), (2, 3), (4, 5)]
    assert ds.half_gap(paper.lambda_b) == pytest.approx(np.radians(10.0), abs=1e-12)
    assert ds.half_gap(paper.lambda_p) == pytest.approx(np.radians(17.5), abs=1e-12)
    wider = ds.with_half_gap(paper.lambda_p, np.radians(25.0))
    np.testing.assert_allclose(np.degrees(wider), [25.0, 75.0, 145.0, 195.0, 265.0, 315.0], atol=1e-12)
    np.testing.assert_allclose(ds.with_half_gap(paper.lambda_b, np.radians(10.0)), paper.lambda_b, atol=1e-12)


def test_the_documented_config_runs(tmp_path) -> None:
    """The config examples of docs/sweeps.md, read and run on their first two designs (a search on one generation
    of two)."""
    import dataclasses
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parent.parent / "docs" / "sweeps.md").read_text(encoding="utf-8")
    examples = re.findall(r"```toml\n(.*?)```", page, re.S)
    assert examples
    for k, text in enumerate(examples):
        settings = ds.load_config(_config(tmp_path, text), ds.QUICK_METRICS)
        search = None if settings.search is None else dataclasses.replace(settings.search, population=2,
                                                                           generations=1)
        short = dataclasses.replace(settings, values=settings.values[:2], search=search)
        table = ds.run_design_sweep(tmp_path / f"doc{k}", None, short, SERIAL).table
        assert np.all(table["status"] == "ok")
        assert np.isfinite(table["worst_condition"][-1])  # the task box is reachable for the paper's design


def test_cli_design_sweep_and_a_clear_error(tmp_path, capsys) -> None:
    good = _config(tmp_path, 'method = "lhs"\nsamples = 1\n[fields.r_p]\nrange = [0.14, 0.15]\n')
    assert main(["design-sweep", "--config", str(good), "--out", str(tmp_path / "cli"), "--quick",
                 "--workers", "1"]) == 0
    assert "2 designs, 2 ok" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[fields.r_q]\nrange = [0.1, 0.2]\n")
    assert main(["design-sweep", "--config", str(bad), "--out", str(tmp_path / "bad")]) == 2
    assert "fields.r_q = 'r_q': is not a Design field" in capsys.readouterr().err


def test_the_python_api_returns_the_table_the_job_writes(tmp_path) -> None:
    settings = ds.load_config(_config(tmp_path, 'method = "lhs"\nsamples = 1\n[fields.r_p]\nrange = [0.14, 0.15]\n'),
                              ds.QUICK_METRICS)
    frame = ds.design_sweep(settings, executor=SERIAL)
    ds.run_design_sweep(tmp_path / "out", None, settings, SERIAL)
    written = pq.read_table(tmp_path / "out" / "designs.parquet").to_pandas()
    assert list(frame.columns) == list(written.columns) and frame.equals(written)


OPTIMISED = """
method = "optimise"
population = 4
generations = 2
seed = 0
constraints = ["gci >= 0.2"]
[fields.r_p]
range = [0.13, 0.16]
[objectives]
volume_m3 = "max"
peak_holding_torque_nm = "min"
"""


def test_the_search_costs_are_the_objectives_to_minimise_and_the_constraints_as_g_le_0() -> None:
    """By hand: a maximised metric enters negated, ``m >= v`` as v − m, ``m <= v`` as m − v; a failed design or a
    NaN metric costs FAILED_COST."""
    from rss6_pin.analysis.sweeps.optimise import FAILED_COST, costs

    ok = {"status": np.array("ok"), "volume_m3": np.array(2e-3), "gci": np.array(0.3), "worst_condition": np.array(9.0)}
    nan = {**ok, "worst_condition": np.array(np.nan)}
    failed = {**ok, "status": np.array("invalid")}
    f, g = costs([ok, nan, failed], {"volume_m3": "max", "worst_condition": "min"},
                 (("gci", ">=", 0.25), ("worst_condition", "<=", 10.0)))
    np.testing.assert_allclose(f, [[-2e-3, 9.0], [-2e-3, FAILED_COST], [FAILED_COST, FAILED_COST]])
    np.testing.assert_allclose(g, [[-0.05, -1.0], [-0.05, FAILED_COST], [FAILED_COST, FAILED_COST]])


def test_an_optimised_sweep_is_seeded_resumable_and_exports_the_designs_it_chose(tmp_path, capsys) -> None:
    """NSGA-II (method = "optimise"): population × generations designs within the range, then the base; a rerun
    asks for the same designs and reuses every chunk; the Pareto set is the brute-force front of the feasible
    designs; --export K --designs writes design K of the run."""
    path = _config(tmp_path, OPTIMISED)
    settings = ds.load_config(path, ds.QUICK_METRICS)
    assert settings.search == ds.SearchSettings(population=4, generations=2, seed=0) and len(settings.values) == 0
    first = ds.run_design_sweep(tmp_path / "out", None, settings, SERIAL)
    table = first.table
    assert list(table["generation"]) == [0] * 4 + [1] * 4 + [-1] and list(table["design"]) == [*range(8), -1]
    assert np.all((table["r_p"][:8] >= 0.13) & (table["r_p"][:8] <= 0.16)) and first.computed_chunks == 9
    again = ds.run_design_sweep(tmp_path / "out", None, settings, SERIAL)
    assert (again.computed_chunks, again.reused_chunks) == (0, 9)
    np.testing.assert_array_equal(again.table["r_p"], table["r_p"])
    feasible = table["feasible"] & (table["status"] == "ok")
    front = _brute_force_front(np.stack([-table["volume_m3"][feasible], table["peak_holding_torque_nm"][feasible]],
                                        axis=1))
    np.testing.assert_array_equal(table["pareto"][feasible], front)
    best = int(table["design"][table["pareto"]][0])
    target = tmp_path / "chosen.toml"
    assert main(["design-sweep", "--config", str(path), "--export", str(best), "--designs",
                 str(tmp_path / "out" / "designs.parquet"), "--out", str(target)]) == 0
    assert Design.from_toml(target).r_p == pytest.approx(float(table["r_p"][best]), abs=0.0)
    capsys.readouterr()
    assert main(["design-sweep", "--config", str(path), "--export", "1", "--out", str(tmp_path / "x.toml")]) == 2
    assert "--designs" in capsys.readouterr().err
