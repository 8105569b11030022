"""Physical limits of a 6-RSS pose that Eq. (4) does not see: joint cones, input-link travel, interference.

Γ_i ≥ 0 (Eq. 4) says that leg i can close; a real machine also needs

- **the spherical joints within their cones.** A ball joint tilts at most a half-angle α about the axis of its
  housing: at A_i the housing is fixed to input link i, at B_i to the platform. The tilt is the angle between
  the coupler, u_i = (B_i − A_i) / l2, and the housing's axis carried by its body;
- **the input links within their travel**, θ_min ≤ θ_i ≤ θ_max (the motors' end stops);
- **no interference**: every two couplers, and every coupler and every input link of another leg, kept apart by
  their radii and a clearance, the links taken as the segments O_jA_j and A_iB_i.

Each limit is reported as a margin that is positive where the pose is admissible, in SI (rad for the angles, m
for the clearances), so that a user can move a threshold without recomputing; :func:`admissible` combines them.
The paper gives none of these values, so each default in :class:`JointLimits` is an assumption with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array, finite_number
from rss6_pin.design import Design
from rss6_pin.engines import Engine, dispatch, kernels
from rss6_pin.errors import InvalidInputError

from .geometry import base_points, home_pose, platform_points, track_rotations
from .position import as_angles, as_poses, input_link_tips, platform_joint_points

#: Coupler-coupler pairs (i < j) and coupler-input link pairs of different legs (coupler i, link j ≠ i).
COUPLER_PAIRS: tuple[tuple[int, int], ...] = tuple((i, j) for i in range(6) for j in range(i + 1, 6))
COUPLER_LINK_PAIRS: tuple[tuple[int, int], ...] = tuple((i, j) for i in range(6) for j in range(6) if i != j)


@dataclass(frozen=True)
class JointLimits:
    """The limits a pose must respect beyond Eq. (4); every default is an assumption (the paper gives none).

    Attributes
    ----------
    cone_a_rad, cone_b_rad : float
        Half-angle of the cone of the spherical joints at A_i and at B_i [rad], in (0, π]. Default 40°: ball
        joints of the size of the paper's links tilt 25-45°, and 40° admits every pose of the paper's four
        experiments (which its machine ran) with 10° to spare at A_i (they tilt A_i by up to 29°, B_i by 19°).
    axis_a_link : ndarray (6, 3) or None
        Axis of each A_i housing in its input link's frame (track frame i turned by θ_i about z⁽ⁱ⁾), unit vectors.
        None: the coupler's direction at home, the mounting that centres the cone on the home pose.
    axis_b_platform : ndarray (6, 3) or None
        Axis of each B_i housing in the platform frame; None: the coupler's direction at home.
    theta_min_rad, theta_max_rad : float
        Travel of the input links [rad]. Default −60°…+90°: the paper's experiments turn the links over
        −50°…+34°; 10° more below, and up to the vertical above (past +90° the link leans inward over its
        motor).
    clearance_m : float
        Least gap kept between two links' surfaces [m], beyond their radii (the design's ``coupler_radius`` and
        ``input_link_radius``). Default 2 mm: the joints' housings and a manufacturing tolerance.
    """

    cone_a_rad: float = math.radians(40.0)
    cone_b_rad: float = math.radians(40.0)
    axis_a_link: np.ndarray | None = field(default=None, compare=False)
    axis_b_platform: np.ndarray | None = field(default=None, compare=False)
    theta_min_rad: float = math.radians(-60.0)
    theta_max_rad: float = math.radians(90.0)
    clearance_m: float = 0.002

    def __post_init__(self) -> None:
        for name in ("cone_a_rad", "cone_b_rad"):
            value = finite_number(name, getattr(self, name))
            if not 0.0 < value <= math.pi:
                raise InvalidInputError(name, value, "a cone half-angle must be in (0, π] rad (0°-180°)")
        low, high = (finite_number(n, getattr(self, n)) for n in ("theta_min_rad", "theta_max_rad"))
        if not low < high:
            raise InvalidInputError("theta_max_rad", high, f"must exceed theta_min_rad = {low:g} rad")
        if finite_number("clearance_m", self.clearance_m) < 0.0:
            raise InvalidInputError("clearance_m", self.clearance_m, "a clearance must be >= 0 m")
        for name in ("axis_a_link", "axis_b_platform"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _unit_axes(name, value))


class LimitMargins(NamedTuple):
    """Per pose (leading axis N), the margin of each limit: > 0 admissible, ≤ 0 violated (SI)."""

    cone_a_rad: np.ndarray  #: α_A − max_i tilt at A_i
    cone_b_rad: np.ndarray  #: α_B − max_i tilt at B_i
    travel_rad: np.ndarray  #: min_i min(θ_i − θ_min, θ_max − θ_i)
    coupler_clearance_m: np.ndarray  #: least coupler-coupler distance − 2 r_c − clearance
    link_clearance_m: np.ndarray  #: least coupler-to-other-leg's-input-link distance − r_c − r_l − clearance


def joint_tilts(design: Design, limits: JointLimits, position: ArrayLike, rotation: ArrayLike,
                theta_rad: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Tilt of each spherical joint from its housing's axis [rad], at A_i and at B_i, each (N, 6).

    The coupler u_i = (B_i − A_i) / |B_i − A_i| against the A_i housing's axis R_i Rz(θ_i) a_i (world frame) and
    the B_i housing's axis R b'_i; θ must close the legs at the pose (IK's angles).
    """
    p, r, _ = as_poses(position, rotation)
    theta, _ = as_angles(theta_rad)
    u = _couplers(design, p, r, theta)
    axis_a, axis_b = _housing_axes(design, limits)
    tracks = track_rotations(design)
    c, s = np.cos(theta), np.sin(theta)
    # The input link's frame: the track frame turned by θ about its z; its columns in the world frame.
    link_x = c[..., None] * tracks[:, :, 0] + s[..., None] * tracks[:, :, 1]
    link_y = -s[..., None] * tracks[:, :, 0] + c[..., None] * tracks[:, :, 1]
    a_world = axis_a[:, 0, None] * link_x + axis_a[:, 1, None] * link_y + axis_a[:, 2, None] * tracks[:, :, 2]
    b_world = np.einsum("nij,kj->nki", r, axis_b)
    return _angle(u, a_world), _angle(u, b_world)


def limit_margins(design: Design, limits: JointLimits, position: ArrayLike, rotation: ArrayLike,
                  theta_rad: ArrayLike, engine: Engine = "numba") -> LimitMargins:
    """The :class:`LimitMargins` of N poses with their motor angles θ (N, 6) (IK's, branch of the caller).

    ``engine="numba"`` runs :func:`rss6_pin.kinematics.limits_kernels.margins_kernel`, ``"numpy"`` the reference
    below, which the tests hold it to.
    """
    p, r, _ = as_poses(position, rotation)
    theta, _ = as_angles(theta_rad)
    return dispatch({"numba": _compiled_margins, "numpy": _margins}, engine)(design, limits, p, r, theta)


def _compiled_margins(design: Design, limits: JointLimits, p: np.ndarray, r: np.ndarray,
                      theta: np.ndarray) -> LimitMargins:
    module = kernels("rss6_pin.kinematics.limits_kernels")
    axis_a, axis_b = _housing_axes(design, limits)
    geometry = module.LimitGeometry(
        base_points(design), platform_points(design), track_rotations(design), np.ascontiguousarray(axis_a),
        np.ascontiguousarray(axis_b), float(design.l1), float(limits.cone_a_rad), float(limits.cone_b_rad),
        float(limits.theta_min_rad), float(limits.theta_max_rad),
        float(2.0 * design.coupler_radius + limits.clearance_m),
        float(design.coupler_radius + design.input_link_radius + limits.clearance_m))
    out = np.empty((len(p), 5))
    module.margins_kernel(geometry, np.ascontiguousarray(p), np.ascontiguousarray(r), np.ascontiguousarray(theta),
                          out)
    return LimitMargins(*out.T)


def _margins(design: Design, limits: JointLimits, p: np.ndarray, r: np.ndarray, theta: np.ndarray) -> LimitMargins:
    """The NumPy reference of :func:`limit_margins`."""
    tilt_a, tilt_b = joint_tilts(design, limits, p, r, theta)
    o, a, b = base_points(design)[None], input_link_tips(design, theta), platform_joint_points(design, p, r)
    i, j = np.array(COUPLER_PAIRS).T
    coupler = segment_distances(a[:, i], b[:, i], a[:, j], b[:, j]).min(axis=1)
    i, j = np.array(COUPLER_LINK_PAIRS).T
    link = segment_distances(a[:, i], b[:, i], np.broadcast_to(o, a.shape)[:, j], a[:, j]).min(axis=1)
    return LimitMargins(
        cone_a_rad=limits.cone_a_rad - tilt_a.max(axis=1),
        cone_b_rad=limits.cone_b_rad - tilt_b.max(axis=1),
        travel_rad=np.minimum(theta - limits.theta_min_rad, limits.theta_max_rad - theta).min(axis=1),
        coupler_clearance_m=coupler - 2.0 * design.coupler_radius - limits.clearance_m,
        link_clearance_m=link - design.coupler_radius - design.input_link_radius - limits.clearance_m,
    )


#: Each margin as a designer reads it: (field of :class:`LimitMargins`, what it limits, unit, factor from SI).
MARGIN_LABELS = (
    ("cone_a_rad", "cone of the joints at A_i", "deg", 180.0 / math.pi),
    ("cone_b_rad", "cone of the joints at B_i", "deg", 180.0 / math.pi),
    ("travel_rad", "travel of the input links", "deg", 180.0 / math.pi),
    ("coupler_clearance_m", "clearance between couplers", "mm", 1e3),
    ("link_clearance_m", "clearance coupler - other input link", "mm", 1e3),
)


class PoseLimits(NamedTuple):
    """The limits at one pose: each joint's tilt and each limit's margin (SI), and whether every margin is positive."""

    tilt_a_rad: np.ndarray  #: (6,) tilt of each joint at A_i from its housing's axis
    tilt_b_rad: np.ndarray  #: (6,) the same at B_i
    margins: LimitMargins  #: each a float
    admissible: bool


def limits_at_pose(design: Design, limits: JointLimits, position: ArrayLike, rotation: ArrayLike,
                   theta_rad: ArrayLike) -> PoseLimits:
    """The :class:`PoseLimits` of one pose and its motor angles θ (6,), on the NumPy reference (no compilation: a
    single pose answers at once, as ``rss6 ik`` does)."""
    p, r, theta = (np.asarray(v, dtype=float)[None] for v in (position, rotation, theta_rad))
    tilt_a, tilt_b = joint_tilts(design, limits, p.tolist(), r.tolist(), theta.tolist())
    margins = LimitMargins(*(float(m[0]) for m in limit_margins(design, limits, p.tolist(), r.tolist(),
                                                                 theta.tolist(), engine="numpy")))
    return PoseLimits(tilt_a[0], tilt_b[0], margins, bool(admissible(margins)))


def admissible(margins: LimitMargins) -> np.ndarray:
    """True (N,) where every margin is positive (NaN fails)."""
    return np.logical_and.reduce([np.asarray(m) > 0.0 for m in margins])


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Least distance between the segments p0p1 and q0q1 [m], for arrays of 3-D points (..., 3) of non-zero length.

    The closest points are p0 + s (p1 − p0) and q0 + t (q1 − q0): s minimises the distance of the lines and is
    clamped to [0, 1]; t follows from s, is clamped, and s is recomputed from the clamped t.
    """
    d1, d2, w = p1 - p0, q1 - q0, p0 - q0
    a, e = np.einsum("...i,...i", d1, d1), np.einsum("...i,...i", d2, d2)
    b, c, f = np.einsum("...i,...i", d1, d2), np.einsum("...i,...i", d1, w), np.einsum("...i,...i", d2, w)
    denominator = a * e - b * b
    parallel = denominator <= 1e-12 * a * e
    s = np.clip(np.where(parallel, 0.0, (b * f - c * e) / np.where(parallel, 1.0, denominator)), 0.0, 1.0)
    t = np.clip((b * s + f) / e, 0.0, 1.0)
    s = np.clip((b * t - c) / a, 0.0, 1.0)
    gap = w + s[..., None] * d1 - t[..., None] * d2
    return np.sqrt(np.einsum("...i,...i", gap, gap))


def _couplers(design: Design, p: np.ndarray, r: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Unit coupler directions u_i = (B_i − A_i) / |B_i − A_i| in the world frame, (N, 6, 3)."""
    d = platform_joint_points(design, p, r) - input_link_tips(design, theta)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _housing_axes(design: Design, limits: JointLimits) -> tuple[np.ndarray, np.ndarray]:
    """The housings' axes, A_i's in its input link's frame and B_i's in the platform frame, (6, 3) each."""
    if limits.axis_a_link is not None and limits.axis_b_platform is not None:
        return limits.axis_a_link, limits.axis_b_platform
    p, r = home_pose(design)
    u = _couplers(design, p[None], r[None], np.zeros((1, 6)))[0]
    home_a = np.einsum("kji,kj->ki", track_rotations(design), u)  # R_iᵀ u_i: the link frame at θ = 0
    home_b = u @ r  # Rᵀ u_i (R = I at home)
    a = home_a if limits.axis_a_link is None else limits.axis_a_link
    b = home_b if limits.axis_b_platform is None else limits.axis_b_platform
    return a, b


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle between unit vectors (…, 3) [rad], accurate near 0 and π (atan2 of |u × v| and u · v)."""
    return np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), np.einsum("...i,...i", u, v))


def _unit_axes(field_name: str, value: ArrayLike) -> np.ndarray:
    axes = finite_array(field_name, value)
    if axes.shape != (6, 3):
        raise InvalidInputError(field_name, axes.shape, "must be six 3-vectors, shape (6, 3)")
    norms = np.linalg.norm(axes, axis=1)
    if not np.all(norms > 1e-9):
        raise InvalidInputError(field_name, axes.tolist(), "each axis must be a non-zero vector")
    axes = axes / norms[:, None]
    axes.setflags(write=False)
    return axes
