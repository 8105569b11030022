"""The Pareto set of rss6_pin.analysis.sweeps.pareto against a brute-force non-dominated filter."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rss6_pin.analysis.sweeps.pareto import pareto_mask
from rss6_pin.errors import InvalidInputError


def _brute_force(costs: np.ndarray) -> np.ndarray:
    """Design k is in the set iff no design is <= in every cost and < in one (NaN rows are out)."""
    ok = np.isfinite(costs).all(axis=1)
    keep = np.zeros(len(costs), dtype=bool)
    for k in np.flatnonzero(ok):
        others = costs[ok]
        dominated = np.any(np.all(others <= costs[k], axis=1) & np.any(others < costs[k], axis=1))
        keep[k] = not dominated
    return keep


@pytest.mark.parametrize("seed", range(5))
def test_pareto_set_equals_a_brute_force_filter(seed):
    rng = np.random.default_rng(seed)
    table = pd.DataFrame({"volume_m3": rng.random(60), "torque_nm": rng.random(60),
                          "gci": rng.integers(0, 4, 60).astype(float)})  # ties included
    table.loc[rng.integers(0, 60, 3), "torque_nm"] = np.nan
    objectives = {"volume_m3": "max", "torque_nm": "min", "gci": "max"}
    costs = np.column_stack([-table.volume_m3, table.torque_nm, -table.gci])
    np.testing.assert_array_equal(pareto_mask(table, objectives), _brute_force(costs))


def test_bad_objectives_are_refused():
    table = pd.DataFrame({"a": [1.0, 2.0], "b": [2.0, 1.0]})
    with pytest.raises(InvalidInputError, match="two objectives"):
        pareto_mask(table, {"a": "min"})
    with pytest.raises(InvalidInputError, match="objectives"):
        pareto_mask(table, {"a": "min", "c": "max"})
    with pytest.raises(InvalidInputError, match=r"objectives\.b"):
        pareto_mask(table, {"a": "min", "b": "largest"})
