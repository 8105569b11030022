"""The region over which the decoupled model's torque error Δf is bounded (SI, world frame).

An :class:`ErrorRegion` holds platform poses in a :class:`~rss6_pin.kinematics.poses.PoseBox`
(reachable ones only), world twists |ξ_j| ≤ twist_max_j, twist rates |ξ̇_j| ≤
twist_dot_max_j and a payload the controller does not know, m ∈ [m_lo, m_hi].
:func:`default_region` is the envelope of the paper's four experiment trajectories
(:func:`experiment_envelope`) widened by :class:`SafetyFactors`; :func:`check_region`
refuses a region without a reachable pose before any model is built.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.poses import PoseBox, gamma_margin
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy_from_matrix
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import CASE_FREQUENCY_RAD_S, LEGS

#: Pose coordinates [dx, dy, dz, roll, pitch, yaw], twist components [v; ω] and joints: six of each.
DOF = LEGS


def _bound_vector(name: str, value: ArrayLike) -> tuple[float, ...]:
    array = np.asarray(value, dtype=float)
    if array.shape != (DOF,):
        raise InvalidInputError(name, np.asarray(value).tolist(), "must hold six values (world frame [v; ω])")
    for j, entry in enumerate(array):
        if not math.isfinite(entry):
            raise InvalidInputError(f"{name}[{j}]", float(entry), "must be finite")
        if entry < 0:
            raise InvalidInputError(f"{name}[{j}]", float(entry), "must be >= 0 (it bounds an absolute value)")
    return tuple(float(v) for v in array)


def _payload_range(value: ArrayLike) -> tuple[float, float]:
    array = np.asarray(value, dtype=float)
    name = "payload_mass_range_kg"
    if array.shape != (2,) or not np.all(np.isfinite(array)):
        raise InvalidInputError(name, np.asarray(value).tolist(), "must be a finite pair [lo, hi] in kg")
    lo, hi = (float(v) for v in array)
    if lo < 0:
        raise InvalidInputError(name, [lo, hi], "lo must be >= 0 kg (a payload mass)")
    if lo > hi:
        raise InvalidInputError(name, [lo, hi], "is reversed: lo must be <= hi")
    return lo, hi


@dataclass(frozen=True)
class ErrorRegion:
    """The region over which the torque error Δf is bounded (SI, world frame).

    Parameters
    ----------
    box : PoseBox
        Position offsets from home [m] and roll/pitch/yaw ranges [rad]; only the poses
        with every Γ_i (Eq. 4) at or above ``gamma_margin_m2`` belong to the region.
    twist_max : six floats
        Bounds |ξ_j| ≤ twist_max_j on the world twist [v; ω] [m/s ×3, rad/s ×3].
    twist_dot_max : six floats
        Bounds |ξ̇_j| ≤ twist_dot_max_j on ξ̇ = [p̈; ω̇] [m/s² ×3, rad/s² ×3].
    payload_mass_range_kg : (lo, hi)
        Point mass at ``Design.payload_offset`` on the platform, unknown to the controller [kg].
    gamma_margin_m2 : float
        Reachability margin [m²]: keeps the region off the type I boundary Γ_i = 0.

    Raises
    ------
    InvalidInputError
        Naming the field, the value and the limit, for a negative or non-finite bound,
        a reversed or negative payload range, or a negative margin.
    """

    box: PoseBox
    twist_max: tuple[float, ...]
    twist_dot_max: tuple[float, ...]
    payload_mass_range_kg: tuple[float, float] = (0.0, 0.2)
    gamma_margin_m2: float = 1e-3

    def __post_init__(self) -> None:
        if not isinstance(self.box, PoseBox):
            raise InvalidInputError("box", type(self.box).__name__, "must be a rss6_pin.kinematics.poses.PoseBox")
        object.__setattr__(self, "twist_max", _bound_vector("twist_max", self.twist_max))
        object.__setattr__(self, "twist_dot_max", _bound_vector("twist_dot_max", self.twist_dot_max))
        object.__setattr__(self, "payload_mass_range_kg", _payload_range(self.payload_mass_range_kg))
        margin = float(self.gamma_margin_m2)
        if not (math.isfinite(margin) and margin >= 0):
            raise InvalidInputError("gamma_margin_m2", self.gamma_margin_m2, "must be finite and >= 0 m²")
        object.__setattr__(self, "gamma_margin_m2", margin)

    def contains(self, other: ErrorRegion) -> bool:
        """True if ``other`` lies inside this region (box, rate bounds, payload range, margin)."""
        return bool(
            self.box.contains(other.box)
            and np.all(np.asarray(other.twist_max) <= self.twist_max)
            and np.all(np.asarray(other.twist_dot_max) <= self.twist_dot_max)
            and self.payload_mass_range_kg[0] <= other.payload_mass_range_kg[0]
            and other.payload_mass_range_kg[1] <= self.payload_mass_range_kg[1]
            and self.gamma_margin_m2 <= other.gamma_margin_m2
        )

    def to_dict(self) -> dict:
        return {
            **self.box.to_dict(),
            "twist_max": list(self.twist_max),
            "twist_dot_max": list(self.twist_dot_max),
            "payload_mass_range_kg": list(self.payload_mass_range_kg),
            "gamma_margin_m2": self.gamma_margin_m2,
            "frame": "world; twist = [v; omega] of the platform origin, twist_dot its time derivative",
            "units": {"position_box_m": "m", "rpy_box_rad": "rad", "twist_max": "m/s x3, rad/s x3",
                      "twist_dot_max": "m/s^2 x3, rad/s^2 x3", "payload_mass_range_kg": "kg"},
        }

    @classmethod
    def from_dict(cls, table: dict) -> ErrorRegion:
        box = PoseBox(table["position_box_m"], table["rpy_box_rad"])
        return cls(box, table["twist_max"], table["twist_dot_max"], table["payload_mass_range_kg"],
                   table.get("gamma_margin_m2", 1e-3))


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class ExperimentEnvelope:
    """Per-component maxima of |·| over the paper's four experiment trajectories (§5).

    Case I (no load, ω = π/10 rad/s) and case II (0.2 kg, ω = π/15): translation
    x_d = y_d = 0.03 sin(ωt) m with R = I, and orientation roll = pitch = 5° sin(ωt)
    (R = Ry(pitch) Rx(roll), SPEC) at the home position.
    """

    offset_m: np.ndarray       # |dx|, |dy|, |dz|
    rpy_rad: np.ndarray        # |roll|, |pitch|, |yaw|
    twist: np.ndarray          # |v|, |ω| (world)
    twist_dot: np.ndarray      # |p̈|, |ω̇|

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("offset_m", "rpy_rad", "twist", "twist_dot")}


#: The paper's four experiments as (case, trajectory).
EXPERIMENTS = tuple((case, kind) for case in CASE_FREQUENCY_RAD_S for kind in ("translation", "orientation"))


def experiment_envelope(samples: int = 4001, design: Design | None = None,
                        experiments: tuple[tuple[str, str], ...] = EXPERIMENTS) -> ExperimentEnvelope:
    """The envelope of the trajectories of §5 (:func:`~rss6_pin.kinematics.trajectory.paper_trajectory`), one
    period each: the four of :data:`EXPERIMENTS` by default, or those named as (case, trajectory)."""
    design = design or Design.paper()
    offset, angles = np.zeros(3), np.zeros(3)
    twist, twist_dot = np.zeros(6), np.zeros(6)
    home = home_pose(design)[0]
    for case, kind in experiments:
        path = paper_trajectory(case, kind)
        motion = path.sample(design, np.linspace(0.0, path.period_s, samples))
        offset = np.maximum(offset, np.abs(motion.position - home).max(axis=0))
        angles = np.maximum(angles, np.abs(rpy_from_matrix(motion.rotation)).max(axis=0))
        twist = np.maximum(twist, np.abs(motion.twist).max(axis=0))
        twist_dot = np.maximum(twist_dot, np.abs(motion.twist_dot).max(axis=0))
    return ExperimentEnvelope(offset, angles, twist, twist_dot)


@dataclass(frozen=True)
class SafetyFactors:
    """How :func:`default_region` widens the experiment envelope.

    Pose box half-widths are max(pose_factor × envelope, allowance) per axis: the
    allowances (5 mm, 1°) cover the axes the trajectories do not move (z, yaw) with
    more than twice the largest tracking errors of Tables II-III (2.2 mm, 0.39°).
    Rate bounds are rate_factor × the largest component of their group (linear or
    angular), applied to every component of the group, so that unexcited directions
    are covered too.
    """

    pose_factor: float = 1.2
    position_allowance_m: float = 0.005
    angle_allowance_rad: float = math.radians(1.0)
    rate_factor: float = 2.0
    payload_mass_range_kg: tuple[float, float] = (0.0, 0.2)

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "rule": (
            "pose half-width = max(pose_factor * envelope, allowance) per axis; rate bound = rate_factor * "
            "max over the group (v or omega, p_ddot or omega_dot) of the envelope, for every component")}


def default_region(safety: SafetyFactors | None = None, envelope: ExperimentEnvelope | None = None) -> ErrorRegion:
    """The region of the paper's experiments (:func:`experiment_envelope`) widened by ``safety``."""
    safety = safety or SafetyFactors()
    env = envelope or experiment_envelope()
    half_p = np.maximum(safety.pose_factor * env.offset_m, safety.position_allowance_m)
    half_r = np.maximum(safety.pose_factor * env.rpy_rad, safety.angle_allowance_rad)
    box = PoseBox(np.stack([-half_p, half_p], 1), np.stack([-half_r, half_r], 1))

    def grouped(values: np.ndarray) -> np.ndarray:
        return safety.rate_factor * np.repeat([values[:3].max(), values[3:].max()], 3)

    return ErrorRegion(box, grouped(env.twist), grouped(env.twist_dot), safety.payload_mass_range_kg)


def check_region(design: Design, region: ErrorRegion, probes: int = 4096) -> None:
    """Refuse a region without a reachable pose, cheaply (Γ_i only), before any model is built.

    Probes the box's centre, vertices and ``probes`` seeded uniform points.

    Raises
    ------
    InvalidInputError
        ``region.box`` with the largest min_i Γ_i found and the margin it had to exceed.
    """
    bounds = region.box.bounds
    corners = np.array(list(itertools.product(*bounds)))
    rng = np.random.default_rng(0)
    coords = np.vstack([bounds.mean(axis=1), corners, rng.uniform(bounds[:, 0], bounds[:, 1], (probes, DOF))])
    best = float(np.max(gamma_margin(design, coords)))
    if not best > region.gamma_margin_m2:
        raise InvalidInputError(
            "region.box", region.box.to_dict(),
            f"holds no reachable pose: the largest min_i Γ_i over {len(coords)} probe poses is {best:.3g} m², "
            f"the limit is > {region.gamma_margin_m2:g} m² (gamma_margin_m2)",
        )
