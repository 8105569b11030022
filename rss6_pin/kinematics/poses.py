"""Pose regions around home and reachable-pose sampling.

A :class:`PoseBox` is a box of position offsets from the home position and of
roll/pitch/yaw angles (SPEC's R = Rz(yaw) Ry(pitch) Rx(roll)).  Not every pose
in a box is reachable: :func:`sample_poses` keeps those whose every leg has
Γ_i (Eq. 4) above a margin, so that the samples stay off the type I boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError

from .position import gamma, home_pose
from .rotations import rpy

Interval = tuple[float, float]


def _intervals(field: str, value) -> tuple[Interval, Interval, Interval]:
    array = np.asarray(value, dtype=float)
    if array.shape != (3, 2):
        raise InvalidInputError(field, array.tolist(), "must be three [lo, hi] pairs")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(field, array.tolist(), "must be finite")
    for k, (lo, hi) in enumerate(array):
        if lo > hi:
            raise InvalidInputError(f"{field}[{k}]", [lo, hi], "is reversed: lo must be <= hi")
    return tuple((float(lo), float(hi)) for lo, hi in array)


@dataclass(frozen=True)
class PoseBox:
    """A box of poses around home.

    Parameters
    ----------
    position_box_m : three (lo, hi) pairs
        Offsets of the platform origin from the home position, world x, y, z [m].
    rpy_box_rad : three (lo, hi) pairs
        Roll, pitch and yaw ranges [rad].
    """

    position_box_m: tuple[Interval, Interval, Interval] = ((-0.03, 0.03), (-0.03, 0.03), (-0.01, 0.01))
    rpy_box_rad: tuple[Interval, Interval, Interval] = ((-0.1, 0.1), (-0.1, 0.1), (-0.02, 0.02))

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_box_m", _intervals("position_box_m", self.position_box_m))
        object.__setattr__(self, "rpy_box_rad", _intervals("rpy_box_rad", self.rpy_box_rad))

    @property
    def bounds(self) -> np.ndarray:
        """The six (lo, hi) pairs [x, y, z, roll, pitch, yaw], shape (6, 2)."""
        return np.array(self.position_box_m + self.rpy_box_rad)

    def contains(self, box: PoseBox) -> bool:
        """True if ``box`` lies inside this box."""
        mine, other = self.bounds, box.bounds
        return bool(np.all(mine[:, 0] <= other[:, 0]) and np.all(other[:, 1] <= mine[:, 1]))

    def to_dict(self) -> dict:
        return {"position_box_m": [list(i) for i in self.position_box_m],
                "rpy_box_rad": [list(i) for i in self.rpy_box_rad]}


def poses_from_coordinates(design: Design, coordinates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses from (N, 6) rows [dx, dy, dz, roll, pitch, yaw] (offsets from home, rad)."""
    c = np.atleast_2d(np.asarray(coordinates, dtype=float))
    return home_pose(design)[0] + c[:, :3], rpy(c[:, 3], c[:, 4], c[:, 5])


def reachable(design: Design, coordinates: np.ndarray, margin_m2: float = 0.0) -> np.ndarray:
    """Boolean mask of the (N, 6) pose coordinates whose every Γ_i exceeds ``margin_m2``."""
    return gamma_margin(design, coordinates) > margin_m2


def sample_poses(
    design: Design,
    box: PoseBox,
    n: int,
    rng: np.random.Generator,
    margin_m2: float = 1e-3,
    max_draws: int = 200,
) -> np.ndarray:
    """Draw ``n`` reachable pose coordinates uniformly from ``box`` (rejection sampling).

    Returns
    -------
    ndarray, shape (n, 6)
        Rows [dx, dy, dz, roll, pitch, yaw]; see :func:`poses_from_coordinates`.

    Raises
    ------
    InvalidInputError
        If the box holds no reachable pose (none found in ``max_draws`` rounds).
    """
    if n < 1:
        raise InvalidInputError("n", n, "must be >= 1")
    bounds = box.bounds
    kept: list[np.ndarray] = []
    count = 0
    for _ in range(max_draws):
        draw = rng.uniform(bounds[:, 0], bounds[:, 1], size=(max(2 * n, 64), 6))
        good = draw[reachable(design, draw, margin_m2)]
        kept.append(good)
        count += len(good)
        if count >= n:
            return np.concatenate(kept)[:n]
    if count == 0:
        raise InvalidInputError(
            "region", box.to_dict(),
            f"holds no reachable pose (every Γ_i > {margin_m2 * 1e6:g} mm² failed in {max_draws} rounds)",
        )
    raise InvalidInputError("region", box.to_dict(), f"only {count} of {n} reachable poses found")


def gamma_margin(design: Design, coordinates: np.ndarray) -> np.ndarray:
    """min_i Γ_i [m²] of (N, 6) pose coordinates (negative where unreachable)."""
    p, r = poses_from_coordinates(design, coordinates)
    return np.min(gamma(design, p, r), axis=-1)
