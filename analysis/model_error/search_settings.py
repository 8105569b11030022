"""How hard the pose search of :func:`~rss6_pin.analysis.model_error.bounds_search.compute_bounds` works, and its
presets."""

from __future__ import annotations

from dataclasses import dataclass

from rss6_pin.errors import InvalidInputError


@dataclass(frozen=True)
class SearchSettings:
    """Effort of the supremum search.

    Attributes
    ----------
    samples : int
        Uniform random poses (each with a random twist) besides the box's vertices,
        face centres and centre.
    refine_starts : int
        Worst samples per (variant, joint) refined by local maximisation.
    refine_rounds : int
        Alternations of (pose refinement at fixed ξ) and (exact sup over ξ).
    refine_iterations : int
        SLSQP iterations per refinement run.
    map_points : int
        Grid points per axis of each error map of the report.

    The refinements run on the job's :class:`~rss6_pin.analysis.executor.Executor`, which decides the processes.
    """

    samples: int = 4000
    refine_starts: int = 6
    refine_rounds: int = 2
    refine_iterations: int = 40
    map_points: int = 21

    def __post_init__(self) -> None:
        for name in ("samples", "refine_starts", "refine_rounds", "refine_iterations", "map_points"):
            value = getattr(self, name)
            low = 0 if name in ("samples", "refine_rounds") else 1
            if int(value) != value or value < low:
                raise InvalidInputError(name, value, f"must be an integer >= {low}")


#: The full search: about 3 minutes in one process on this project's reference machine, half that on two.
FULL = SearchSettings()
#: A coarse search for smoke runs (--quick): about 10 s.
QUICK = SearchSettings(samples=300, refine_starts=1, refine_rounds=1, refine_iterations=15, map_points=9)
#: Search effort per margin of the sensitivity table.
SENSITIVITY = SearchSettings(samples=1000, refine_starts=2, refine_rounds=2, refine_iterations=25)
