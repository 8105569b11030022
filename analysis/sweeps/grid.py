"""Regular grids of the sweeps: point (i_1..i_d) is lo + i · step, in C order, generated a slice at a time."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rss6_pin.errors import InvalidInputError

#: The steps a position grid may have [m], and why: finer than 0.05 mm the grid of the reachable box (about
#: 330 × 330 × 200 mm) would hold 1e11 points or more; coarser than 100 mm it has fewer points than the workspace
#: has features (its ranges through home are 80-190 mm).
RESOLUTION_RANGE_M = (5e-5, 0.1)
RESOLUTION_REASON = ("finer, the grid of the reachable box would hold 1e11 points or more; coarser, fewer points "
                     "than the workspace has features")
#: A grid axis may hold at most this many points (a larger figure is an error in the step, not a sweep).
MAX_AXIS_POINTS = 10**9


@dataclass(frozen=True)
class Grid:
    """A regular grid in d coordinates: point (i_1..i_d) is lo + i * step, i_k < counts[k] (C order)."""

    lo: tuple[float, ...]
    step: tuple[float, ...]
    counts: tuple[int, ...]

    @classmethod
    def over(cls, field: str, ranges: Sequence[Sequence[float]], step: Sequence[float] | float) -> Grid:
        """The grid from ``lo`` to ``hi`` (included when it falls on the grid) of each (lo, hi) range.

        Raises
        ------
        InvalidInputError
            For a range that is empty, inverted or not finite, or a step that is not > 0.
        """
        bounds = np.asarray(ranges, dtype=float)
        if bounds.ndim != 2 or bounds.shape[1] != 2:
            raise InvalidInputError(field, np.asarray(ranges).tolist(), "must be a list of [lo, hi] pairs")
        steps = np.broadcast_to(np.asarray(step, dtype=float), (len(bounds),))
        for k, ((lo, hi), h) in enumerate(zip(bounds, steps, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise InvalidInputError(f"{field}[{k}]", [float(lo), float(hi)],
                                        "is empty or inverted: need finite lo < hi")
            if not (np.isfinite(h) and h > 0.0):
                raise InvalidInputError(f"{field} step", float(h), "must be finite and > 0")
        spans = np.floor((bounds[:, 1] - bounds[:, 0]) / steps + 1e-9)
        for k, (points, h) in enumerate(zip(spans + 1, steps, strict=True)):
            if not points <= MAX_AXIS_POINTS:
                raise InvalidInputError(f"{field} step", float(h), f"gives {points:.3g} points on axis {k} "
                                        f"(more than {MAX_AXIS_POINTS:.0e}): a step this fine is not a sweep")
        counts = spans.astype(np.int64) + 1
        return cls(tuple(bounds[:, 0].tolist()), tuple(steps.tolist()), tuple(int(c) for c in counts))

    @property
    def size(self) -> int:
        return int(np.prod(self.counts, dtype=np.float64))

    def axis(self, k: int) -> np.ndarray:
        """The coordinates of axis ``k``, shape (counts[k],)."""
        return self.lo[k] + self.step[k] * np.arange(self.counts[k])

    def points(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Coordinates of the points with flat (C-order) indices start..stop−1, shape (n, d)."""
        index = np.unravel_index(np.arange(start, self.size if stop is None else stop), self.counts)
        return np.asarray(self.lo) + np.stack(index, axis=1) * np.asarray(self.step)

    def to_dict(self) -> dict:
        return {"lo": list(self.lo), "step": list(self.step), "counts": list(self.counts)}
