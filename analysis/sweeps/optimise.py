"""A multi-objective search over a design sweep's fields: NSGA-II (pymoo), one generation at a time.

``method = "optimise"`` in a design-sweep config replaces the fixed list of designs by a search: pymoo's NSGA-II
asks for a generation of designs within the fields' ranges, the sweep evaluates them on the executor (each
generation a resumable sweep of its own), and the search is told their costs:

- each objective as a cost to minimise (a metric to maximise enters negated);
- each constraint ``metric >= v`` as ``v − metric ≤ 0`` (``<=`` the other way), so that NSGA-II prefers feasible
  designs (pymoo's constraint domination);
- a design that could not be built or assembled, or whose metric is not a number, costs :data:`FAILED_COST` in
  every objective and constraint: it loses to every design that was built.

The search is seeded (``seed``), so a rerun asks for the same designs and reuses their chunks.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rss6_pin.errors import InvalidInputError

#: The cost of a design that failed, in every objective and constraint: larger than any metric's.
FAILED_COST = 1e30


@dataclass(frozen=True)
class SearchSettings:
    """NSGA-II's settings: designs per generation, generations and the seed (a config's ``population``,
    ``generations`` and ``seed``)."""

    population: int = 12
    generations: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        for name, least in (("population", 2), ("generations", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < least:
                raise InvalidInputError(name, value, f"must be an integer >= {least}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise InvalidInputError("seed", self.seed, "must be an integer")


def costs(results: Sequence[Mapping[str, np.ndarray]], objectives: Mapping[str, str],
          constraints: Sequence[tuple[str, str, float]]) -> tuple[np.ndarray, np.ndarray]:
    """The objective costs F (designs, objectives) and constraint values G (designs, constraints) of evaluated
    designs (``status`` "ok" and the metrics), as NSGA-II minimises them."""
    sign = {"min": 1.0, "max": -1.0}
    f = np.full((len(results), len(objectives)), FAILED_COST)
    g = np.full((len(results), len(constraints)), FAILED_COST)
    for n, result in enumerate(results):
        if str(result["status"]) != "ok":
            continue
        for k, (name, sense) in enumerate(objectives.items()):
            value = float(result[name])
            f[n, k] = sign[sense] * value if np.isfinite(value) else FAILED_COST
        for k, (name, op, bound) in enumerate(constraints):
            value = float(result[name])
            g[n, k] = ((bound - value) if op == ">=" else (value - bound)) if np.isfinite(value) else FAILED_COST
    return f, g


def nsga2(ranges: np.ndarray, objectives: Mapping[str, str], constraints: Sequence[tuple[str, str, float]],
          settings: SearchSettings,
          evaluate: Callable[[int, np.ndarray], list[Mapping[str, np.ndarray]]]) -> list[np.ndarray]:
    """Run NSGA-II over the box ``ranges`` (fields, 2); returns the designs it asked for, one array
    (population, fields) per generation.

    ``evaluate(generation, values)`` evaluates one generation's designs and returns their results, in order.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2  # lazy: pymoo's import is slow
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem

    problem = Problem(n_var=len(ranges), n_obj=len(objectives), n_ieq_constr=len(constraints),
                      xl=ranges[:, 0], xu=ranges[:, 1])
    algorithm = NSGA2(pop_size=settings.population)
    algorithm.setup(problem, termination=("n_gen", settings.generations), seed=settings.seed, verbose=False)
    asked = []
    for generation in range(settings.generations):
        population = algorithm.ask()
        values = np.asarray(population.get("X"), dtype=float)
        f, g = costs(evaluate(generation, values), objectives, constraints)
        Evaluator().eval(StaticProblem(problem, F=f, G=g) if constraints else StaticProblem(problem, F=f),
                         population)
        algorithm.tell(infills=population)
        asked.append(values)
    return asked
