"""The Pareto set of a table of designs over named objectives, each minimised or maximised.

A design dominates another when it is at least as good in every objective and better in one; the Pareto set is
the designs no other dominates.  pymoo's non-dominated sort does the work on the objectives turned into costs
(a maximised metric negated); a design with a NaN objective (one that could not be evaluated) is never in the set.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from rss6_pin.errors import InvalidInputError

#: The senses an objective can have.
SENSES = ("min", "max")


def pareto_mask(designs: pd.DataFrame, objectives: Mapping[str, str]) -> np.ndarray:
    """True (N,) for the designs of the Pareto set over ``objectives`` (column name -> "min" or "max").

    Raises
    ------
    InvalidInputError
        For fewer than two objectives, a column the table lacks, or a sense other than "min" and "max".
    """
    if len(objectives) < 2:
        raise InvalidInputError("objectives", list(objectives), "a Pareto set needs two objectives or more")
    for name, sense in objectives.items():
        if name not in designs.columns:
            raise InvalidInputError("objectives", name, f"not a metric of the table ({', '.join(designs.columns)})")
        if sense not in SENSES:
            raise InvalidInputError(f"objectives.{name}", sense, "must be 'min' or 'max'")
    costs = np.column_stack([designs[n].to_numpy(dtype=float) * (1.0 if s == "min" else -1.0)
                             for n, s in objectives.items()])
    valid = np.flatnonzero(np.isfinite(costs).all(axis=1))
    mask = np.zeros(len(designs), dtype=bool)
    if valid.size:
        front = NonDominatedSorting().do(costs[valid], only_non_dominated_front=True)
        mask[valid[np.asarray(front, dtype=int)]] = True
    return mask
