"""The plant step's constrained dynamics, compiled: the tree's M and h, and the closures' KKT solve, written from
the tree's placements (universal joints at A_i).

``pinocchio.constraintDynamics`` (mu = 0), the reference, solves for the tree acceleration a and the closure
forces λ

    M a + Gᵀ λ = τ − h,      G a = γ,

where closure k's three rows are, in the LOCAL frame of the coupler end c (rotation R_c), the velocity of the
coupler end minus that of the platform point b, G_k = R_cᵀ (J_c − J_b), and, Baumgarte-stabilised
(K_p = ω², K_d = 2ω),

    γ_k = −R_cᵀ [(ä⁰_c − ä⁰_b) + K_p (p_c − p_b) + K_d (ṗ_c − ṗ_b)],

ä⁰ being a point's acceleration at zero joint accelerations.  Turning a closure's rows by R_c changes λ, not a,
so they are written here in the world frame.

- **M and h.**  Each leg and the platform is its own subtree of the base, so M is block diagonal.  A leg's block
  is Σ_b m_b J_v,bᵀ J_v,b + J_ω,bᵀ I_b J_ω,b over its bodies (plus the rotor's armature), with J_ω,b's columns
  the joint axes z_j and J_v,b's z_j × (c_b − o_j); its h_j = Σ_b z_j · [(c_b − o_j) × F_b + N_b] with the
  bodies' Newton-Euler wrenches at zero joint accelerations, F_b = m_b (ä⁰_c,b − g) and
  N_b = I_b α⁰_b + ω_b × I_b ω_b.  The platform's block is its constant spatial inertia I_p in its own frame
  and h_p = I_p [−Rᵀ g; 0] + ξ ×* I_p ξ (Pinocchio's free flyer: ξ = [v; ω] local).
- **The solve.**  Leg k's rows touch only its own three joints and the platform: G_k a = L_k a_k + P_k a_p.
  Where every L_k is invertible (no leg at a serial singularity) the closures give the legs' accelerations from
  the platform's, a_k = T_k a_p + c_k with T_k = −L_k⁻¹ P_k and c_k = L_k⁻¹ γ_k, and eliminating λ leaves

      (I_p + Σ_k T_kᵀ M_k T_k) a_p = f_p + Σ_k T_kᵀ (f_k − M_k c_k),       f = τ − h,

  the same a as the KKT solve.  The T_k and the inverse of that 6 × 6 matrix are kept for the accelerations that
  motor torques add (:func:`response_kernel`).
- **The motors' view.**  :func:`motor_terms_kernel` assembles the tree on the closures for (θ, pose, θ̇)
  (:func:`rss6_pin.dynamics.exact_kernels.tree_state_kernel`), solves at τ = 0 with the six unit motor torques as
  responses, and reads M(θ) and h(θ, θ̇) of τ = M θ̈ + h off them
  (:func:`~rss6_pin.dynamics.exact_kernels.motor_space_kernel`): the exact model as an SMC's estimate and a
  certificate's reference see it, with no Pinocchio call.
- **The step.**  :func:`integrate_kernel` is ``pinocchio.integrate`` on this tree (the free flyer's exp6), for
  the compiled closed loop of :mod:`rss6_pin.sim.loop_kernels`.

The leg's vectors are 3-tuples: a row or slice of an array is a new array whose reference count each use updates,
which cost more than the arithmetic.  The tests compare M and h with ``crba`` and ``nonLinearEffects``, a and the
responses with ``constraintDynamics`` and its KKT factorisation, and the step with ``pinocchio.integrate``, to
rounding.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rss6_pin._jit import cross, invert
from rss6_pin.errors import InvalidInputError

from .exact_kernels import ASSEMBLED, MOTOR_V, leg_indices, motor_space_kernel, quaternion_kernel, tree_state_kernel

#: Rows of a leg's entry in :attr:`PlantLayout.legs`: each joint's placement in its parent (rotation rows, then
#: translation: 4 rows) for the motor, the first and the second joint at A_i (rows 0-11); the coupler end in the
#: second joint's frame; B_i in the platform's; then per joint body [mass, armature, 1 if it has a mass or an
#: inertia else 0], the centre of mass in the joint frame and the inertia about it (5 rows each, from
#: :data:`BODIES`).
COUPLER_POINT, PLATFORM_POINT, BODIES = 12, 13, 14
#: The solver's work buffer (:func:`work_buffer`): T_k (6, 3, 6), then the inverse of the reduced mass matrix.
_T, _INVERSE = 6 * 3 * 6, 36


class PlantLayout(NamedTuple):
    """A universal-joint chain and its stabilised closures as the kernels read them (:func:`layout`).

    The kernels called from Python take it as ``tuple(layout)``, a plain tuple of these fields, and name it again
    on entry (``PlantLayout(*fields)``): Numba types a plain tuple in its C dispatcher, a NamedTuple in Python
    (a µs per call, a tenth of a plant step).
    """

    legs: np.ndarray  #: (6, 29, 3), rows as :data:`COUPLER_POINT` says
    platform: np.ndarray  #: (4, 3): the platform joint's placement, rotation rows then translation
    platform_inertia: np.ndarray  #: (6, 6): the platform's spatial inertia in its frame, [linear; angular]
    #: (7, 6): :func:`rss6_pin.dynamics.exact_kernels.leg_indices`, then the platform's first q and v index
    indices: np.ndarray
    gravity: np.ndarray  #: (3,) [m/s²], world frame
    position_gain: float  #: Baumgarte's K_p = ω² [1/s²]
    velocity_gain: float  #: Baumgarte's K_d = 2ω [1/s]


def layout(chain, constraints, baumgarte_frequency_hz: float = 0.0) -> PlantLayout:
    """The kernels' view of a universal-joint :class:`rss6_pin.dynamics.model.ClosedChainModel` and its closures (the
    leg order of :func:`rss6_pin.dynamics.exact_kernels.leg_indices`), stabilised critically damped at
    ``baumgarte_frequency_hz`` (ω = 2π f; 0: no stabilisation).

    Raises
    ------
    InvalidInputError
        If a closure does not join its leg's coupler to the platform.
    """
    model = chain.model
    table = leg_indices(chain)
    legs = np.zeros((6, 29, 3))
    for k, constraint in enumerate(constraints):
        second = constraint.joint1_id
        joints = [model.parents[model.parents[second]], model.parents[second], second]
        if ([model.joints[j].idx_q for j in joints] != table[k, :3].tolist() or model.parents[joints[0]] != 0
                or constraint.joint2_id != chain.platform_joint):
            raise InvalidInputError(f"constraints[{k}]", constraint.name,
                                    f"must join leg {k + 1}'s coupler to the platform")
        for j, joint in enumerate(joints):
            placement, body = model.jointPlacements[joint], model.inertias[joint]
            legs[k, 4 * j:4 * j + 3], legs[k, 4 * j + 3] = placement.rotation, placement.translation
            rows = BODIES + 5 * j
            legs[k, rows] = body.mass, model.armature[model.joints[joint].idx_v], float(
                body.mass != 0 or np.any(body.inertia != 0))
            legs[k, rows + 1], legs[k, rows + 2:rows + 5] = body.lever, body.inertia
        legs[k, COUPLER_POINT] = constraint.joint1_placement.translation
        legs[k, PLATFORM_POINT] = constraint.joint2_placement.translation
    home = model.jointPlacements[chain.platform_joint]
    indices = np.vstack([table, [chain.platform_q.start, chain.platform_v[0], 0, 0, 0, 0]]).astype(np.int64)
    w = 2 * np.pi * baumgarte_frequency_hz
    return PlantLayout(legs, np.vstack([home.rotation, home.translation]),
                       np.array(model.inertias[chain.platform_joint].matrix()), indices,
                       np.array(model.gravity.linear), float(w * w), float(2 * w))


def work_buffer() -> np.ndarray:
    """A fresh work buffer for :func:`solve_kernel` and :func:`response_kernel`."""
    return np.zeros(_T + _INVERSE)


@njit(cache=True, error_model="numpy")
def _views(work):
    """T (6, 3, 6) and the reduced mass matrix's inverse (6, 6) as views of ``work``."""
    return work[:_T].reshape(6, 3, 6), work[_T:_T + _INVERSE].reshape(6, 6)


@njit(cache=True, inline="always", error_model="numpy")
def _apply(r, x, out):
    """out ← r x for a 3 × 3 r (loops: no BLAS call for three numbers)."""
    for i in range(3):
        out[i] = r[i, 0] * x[0] + r[i, 1] * x[1] + r[i, 2] * x[2]


@njit(cache=True, inline="always", error_model="numpy")
def _vadd(a, b):
    return a[0] + b[0], a[1] + b[1], a[2] + b[2]


@njit(cache=True, inline="always", error_model="numpy")
def _vsub(a, b):
    return a[0] - b[0], a[1] - b[1], a[2] - b[2]


@njit(cache=True, inline="always", error_model="numpy")
def _vscale(a, s):
    return a[0] * s, a[1] * s, a[2] * s


@njit(cache=True, inline="always", error_model="numpy")
def _vdot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always", error_model="numpy")
def _row(a, i):
    """Row i of a 2-D array (three columns) as a tuple."""
    return a[i, 0], a[i, 1], a[i, 2]


@njit(cache=True, inline="always", error_model="numpy")
def _rotate(frames, j, x):
    """R_j x, R_j the rotation of frames[j] (rows 0-2)."""
    return (frames[j, 0, 0] * x[0] + frames[j, 0, 1] * x[1] + frames[j, 0, 2] * x[2],
            frames[j, 1, 0] * x[0] + frames[j, 1, 1] * x[1] + frames[j, 1, 2] * x[2],
            frames[j, 2, 0] * x[0] + frames[j, 2, 1] * x[1] + frames[j, 2, 2] * x[2])


@njit(cache=True, inline="always", error_model="numpy")
def _inertia_times(frames, j, leg, row, x):
    """R_j I R_jᵀ x: the world-frame inertia of body j's frame, I = leg[row: row + 3] in that frame."""
    local = (frames[j, 0, 0] * x[0] + frames[j, 1, 0] * x[1] + frames[j, 2, 0] * x[2],
             frames[j, 0, 1] * x[0] + frames[j, 1, 1] * x[1] + frames[j, 2, 1] * x[2],
             frames[j, 0, 2] * x[0] + frames[j, 1, 2] * x[1] + frames[j, 2, 2] * x[2])
    return _rotate(frames, j, (_vdot(_row(leg, row), local), _vdot(_row(leg, row + 1), local),
                               _vdot(_row(leg, row + 2), local)))


@njit(cache=True, inline="always", error_model="numpy")
def _quaternion_rotation(q, at):
    """The rotation (rows, as 3-tuples) of the unit quaternion q[at: at + 4] = (x, y, z, w)."""
    x, y, z, w = q[at], q[at + 1], q[at + 2], q[at + 3]
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
            (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
            (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)))


@njit(cache=True, inline="always", error_model="numpy")
def _turn_z(leg, joint, frames, angle):
    """frames[joint + 1] ← frames[joint] · jointPlacement · Rz(angle), the placement leg[4 joint: 4 joint + 4]
    and the frames (4, 3) as :attr:`PlantLayout.legs` holds them (rotation rows, then origin)."""
    c, s = math.cos(angle), math.sin(angle)
    row = 4 * joint
    for i in range(3):
        origin, b0, b1, b2 = frames[joint, 3, i], 0.0, 0.0, 0.0
        for j in range(3):
            origin += frames[joint, i, j] * leg[row + 3, j]
            b0 += frames[joint, i, j] * leg[row + j, 0]
            b1 += frames[joint, i, j] * leg[row + j, 1]
            b2 += frames[joint, i, j] * leg[row + j, 2]
        frames[joint + 1, 3, i] = origin
        frames[joint + 1, i, 0], frames[joint + 1, i, 1], frames[joint + 1, i, 2] = c * b0 + s * b1, c * b1 - s * b0, b2


@njit(cache=True, inline="always", error_model="numpy")
def _acceleration_at_zero(axes, origins, omegas, origin_rates, rates, j_last, point, rate):
    """(ä⁰, α⁰) of a point on body j_last: Σ_{j ≤ j_last} q̇_j [(ω_{j−1} × z_j) × (p − o_j) + z_j × (ṗ − ȯ_j)]
    and Σ_j q̇_j ω_{j−1} × z_j (ω_{−1} = 0)."""
    acceleration, angular = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    for j in range(j_last + 1):
        turn = cross(omegas[j - 1], axes[j]) if j > 0 else (0.0, 0.0, 0.0)
        term = _vadd(cross(turn, _vsub(point, origins[j])), cross(axes[j], _vsub(rate, origin_rates[j])))
        acceleration = _vadd(acceleration, _vscale(term, rates[j]))
        angular = _vadd(angular, _vscale(turn, rates[j]))
    return acceleration, angular


@njit(cache=True, error_model="numpy")
def _leg(legs, q, v, indices, gravity, k, frames, rows, mass, bias):
    """Leg k: its closure's coupler-end terms and its dynamics, in place.

    ``frames`` (4, 4, 3) gets each joint's world placement after the base's (frames[0], the identity);
    rows[:, :3] (3, 3) the coupler end's d p_c / d q̇_j = z_j × (p_c − o_j); rows[:, 3] its position, rows[:, 4]
    its velocity and rows[:, 5] its acceleration at zero joint accelerations; ``mass`` (3, 3) and ``bias`` (3,)
    the leg's M and h (module docstring).
    """
    leg = legs[k]
    for j in range(3):
        _turn_z(leg, j, frames, q[indices[k, j]])
    rates = (v[indices[k, MOTOR_V]], v[indices[k, MOTOR_V + 1]], v[indices[k, MOTOR_V + 2]])
    axes = ((frames[1, 0, 2], frames[1, 1, 2], frames[1, 2, 2]), (frames[2, 0, 2], frames[2, 1, 2], frames[2, 2, 2]),
            (frames[3, 0, 2], frames[3, 1, 2], frames[3, 2, 2]))
    origins = (_row(frames[1], 3), _row(frames[2], 3), _row(frames[3], 3))
    omega0 = _vscale(axes[0], rates[0])
    omega1 = _vadd(omega0, _vscale(axes[1], rates[1]))
    omegas = (omega0, omega1, _vadd(omega1, _vscale(axes[2], rates[2])))
    rate1 = cross(omega0, _vsub(origins[1], origins[0]))  # joint j's origin moves with body j − 1
    origin_rates = ((0.0, 0.0, 0.0), rate1, _vadd(rate1, cross(omega1, _vsub(origins[2], origins[1]))))
    g = (gravity[0], gravity[1], gravity[2])
    mass[:], bias[:] = 0.0, 0.0
    for body in range(3):  # each body with a mass or an inertia, and the coupler (body 2) always, for its end
        m, empty = leg[BODIES + 5 * body, 0], leg[BODIES + 5 * body, 2] == 0.0
        if empty and body < 2:
            continue
        centre = _vadd(origins[body], _rotate(frames, body + 1, _row(leg, BODIES + 5 * body + 1)))
        rate = _vadd(origin_rates[body], cross(omegas[body], _vsub(centre, origins[body])))
        acceleration, angular = _acceleration_at_zero(axes, origins, omegas, origin_rates, rates, body, centre, rate)
        if body == 2:
            _coupler_end(leg, frames, axes, origins, omegas[2], centre, rate, acceleration, angular, rows)
        if empty:
            continue
        row = BODIES + 5 * body + 2
        moment = _vadd(_inertia_times(frames, body + 1, leg, row, angular),
                       cross(omegas[body], _inertia_times(frames, body + 1, leg, row, omegas[body])))
        _body_terms(frames, leg, row, body, axes, origins, centre, m, _vscale(_vsub(acceleration, g), m), moment,
                    mass, bias)  # F = m (ä⁰_c − g), N = I α⁰ + ω × I ω
    for j in range(3):
        mass[j, j] += leg[BODIES + 5 * j, 1]


@njit(cache=True, inline="always", error_model="numpy")
def _coupler_end(leg, frames, axes, origins, omega, centre, centre_rate, acceleration, angular, rows):
    """rows (3, 6) of the coupler end e from the coupler's centre of mass c (same body, module docstring):
    [d p_e / d q̇_j (3 columns), p_e, ṗ_e = ṗ_c + ω × r, ä⁰_e = ä⁰_c + α⁰ × r + ω × (ω × r)], r = p_e − c."""
    end = _vadd(_row(frames[3], 3), _rotate(frames, 3, _row(leg, COUPLER_POINT)))
    r = _vsub(end, centre)
    t = cross(omega, r)
    rate = _vadd(centre_rate, t)
    end_acceleration = _vadd(_vadd(acceleration, cross(angular, r)), cross(omega, t))
    for i in range(3):
        rows[i, 3], rows[i, 4], rows[i, 5] = end[i], rate[i], end_acceleration[i]
    for j in range(3):
        column = cross(axes[j], _vsub(end, origins[j]))
        rows[0, j], rows[1, j], rows[2, j] = column


@njit(cache=True, inline="always", error_model="numpy")
def _body_terms(frames, leg, row, body, axes, origins, centre, m, force, moment, mass, bias):
    """Add body ``body``'s part of the leg's M and h (module docstring): its columns J_v (z_j × (c − o_j)) and
    J_ω (z_j) for the joints j ≤ body, and its wrench (F, N) at zero joint accelerations; I = leg[row: row + 3].
    M is symmetric: its upper triangle is computed and mirrored."""
    for j in range(body + 1):
        arm = _vsub(centre, origins[j])
        linear = cross(axes[j], arm)
        bias[j] += _vdot(axes[j], _vadd(cross(arm, force), moment))
        for n in range(j, body + 1):
            value = (m * _vdot(linear, cross(axes[n], _vsub(centre, origins[n])))
                     + _vdot(axes[j], _inertia_times(frames, body + 1, leg, row, axes[n])))
            mass[j, n] += value
            if n != j:
                mass[n, j] += value


@njit(cache=True, error_model="numpy")
def _platform(platform, platform_inertia, gravity, q, v, q0, v0, rotation, origin, bias):
    """The platform's world rotation and origin from its free flyer's q, and its h_p (6,) (module docstring)."""
    local = _quaternion_rotation(q, q0 + 3)
    for i in range(3):
        origin[i] = platform[3, i]
        for j in range(3):
            origin[i] += platform[i, j] * q[q0 + j]
            rotation[i, j] = platform[i, 0] * local[0][j] + platform[i, 1] * local[1][j] + platform[i, 2] * local[2][j]
    pull = (-(rotation[0, 0] * gravity[0] + rotation[1, 0] * gravity[1] + rotation[2, 0] * gravity[2]),
            -(rotation[0, 1] * gravity[0] + rotation[1, 1] * gravity[1] + rotation[2, 1] * gravity[2]),
            -(rotation[0, 2] * gravity[0] + rotation[1, 2] * gravity[1] + rotation[2, 2] * gravity[2]))  # −g, local
    linear, angular = (v[v0], v[v0 + 1], v[v0 + 2]), (v[v0 + 3], v[v0 + 4], v[v0 + 5])
    momentum = (_inertia_row(platform_inertia, 0, v, v0), _inertia_row(platform_inertia, 1, v, v0),
                _inertia_row(platform_inertia, 2, v, v0))
    moment = (_inertia_row(platform_inertia, 3, v, v0), _inertia_row(platform_inertia, 4, v, v0),
              _inertia_row(platform_inertia, 5, v, v0))
    force_term = cross(angular, momentum)  # ξ ×* (I ξ) = [ω × p; ω × L + v × p]
    moment_term = _vadd(cross(angular, moment), cross(linear, momentum))
    for i in range(6):
        weight = platform_inertia[i, 0] * pull[0] + platform_inertia[i, 1] * pull[1] + platform_inertia[i, 2] * pull[2]
        bias[i] = weight + (force_term[i] if i < 3 else moment_term[i - 3])


@njit(cache=True, inline="always", error_model="numpy")
def _inertia_row(inertia, i, v, v0):
    """Row i of a 6 × 6 inertia times the six velocities v[v0: v0 + 6]."""
    total = 0.0
    for j in range(6):
        total += inertia[i, j] * v[v0 + j]
    return total


@njit(cache=True, error_model="numpy")
def tree_terms_kernel(fields, q, v, mass, bias):
    """The tree's M (nv, nv) and h (nv,) in place (zero outside the diagonal blocks) for a :class:`PlantLayout`'s
    ``fields``: the reference's ``crba`` and ``nonLinearEffects``, for the tests."""
    plant = PlantLayout(*fields)
    legs, platform, platform_inertia = plant.legs, plant.platform, plant.platform_inertia
    indices, gravity = plant.indices, plant.gravity
    frames, rows = np.zeros((4, 4, 3)), np.empty((3, 6))
    frames[0, 0, 0] = frames[0, 1, 1] = frames[0, 2, 2] = 1.0
    leg_mass, leg_bias, rotation, origin = np.empty((3, 3)), np.empty(3), np.empty((3, 3)), np.empty(3)
    mass[:] = 0.0
    for k in range(6):
        _leg(legs, q, v, indices, gravity, k, frames, rows, leg_mass, leg_bias)
        for i in range(3):
            bias[indices[k, MOTOR_V + i]] = leg_bias[i]
            for j in range(3):
                mass[indices[k, MOTOR_V + i], indices[k, MOTOR_V + j]] = leg_mass[i, j]
    v0 = indices[6, 1]
    _platform(platform, platform_inertia, gravity, q, v, indices[6, 0], v0, rotation, origin, bias[v0:v0 + 6])
    for i in range(6):
        for j in range(6):
            mass[v0 + i, v0 + j] = platform_inertia[i, j]


@njit(cache=True, error_model="numpy")
def _inverse3(a, out):
    """out ← a⁻¹ (3, 3) by the adjugate; False if a is singular to working precision (|det| at most 1e-12 of
    the product of its columns' norms) or not finite."""
    out[0, 0], out[0, 1], out[0, 2] = (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1], a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2],
                                       a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1])
    out[1, 0], out[1, 1], out[1, 2] = (a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2], a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0],
                                       a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2])
    out[2, 0], out[2, 1], out[2, 2] = (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0], a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1],
                                       a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0])
    det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
    scale = 1.0
    for j in range(3):
        scale *= math.sqrt(a[0, j] ** 2 + a[1, j] ** 2 + a[2, j] ** 2)
    if not abs(det) > 1e-12 * scale:
        return False
    for i in range(3):
        for j in range(3):
            out[i, j] /= det
    return True


@njit(cache=True, error_model="numpy")
def _accelerations(indices, transfer, offsets, platform_rate, out):
    """out (nv,) ← the tree's accelerations from the platform's (6,): a_k = T_k a_p + c_k per leg."""
    v0 = indices[6, 1]
    for i in range(6):
        out[v0 + i] = platform_rate[i]
    for k in range(6):
        for i in range(3):
            total = offsets[k, i]
            for c in range(6):
                total += transfer[k, i, c] * platform_rate[c]
            out[indices[k, MOTOR_V + i]] = total


@njit(cache=True, error_model="numpy")
def response_kernel(indices, work, torques, out):
    """The tree accelerations (nv, k) that motor torques (6, k) add at the last :func:`solve_kernel`'s state, in
    place (from the T_k and the reduced inverse it left in ``work``; c_k is zero for them)."""
    transfer, inverse = _views(work)
    force, platform_rate, zero = np.empty(6), np.empty(6), np.zeros((6, 3))
    for column in range(torques.shape[1]):
        for c in range(6):  # Σ_k T_kᵀ e_motor τ_k: the motor is a leg's first joint
            total = 0.0
            for k in range(6):
                total += transfer[k, 0, c] * torques[k, column]
            force[c] = total
        for i in range(6):
            total = 0.0
            for c in range(6):
                total += inverse[i, c] * force[c]
            platform_rate[i] = total
        _accelerations(indices, transfer, zero, platform_rate, out[:, column])


@njit(cache=True, inline="always", error_model="numpy")
def _eliminate(indices, k, tau, rotation, arm, gamma, leg_mass, leg_bias, leg_inverse, transfer, offsets, residue,
               weighted, reduced, force):
    """Leg k eliminated (module docstring): T_k = −L_k⁻¹ P_k with P_k = [−R, [r]× R] and c_k = L_k⁻¹ γ_k into
    ``transfer`` and ``offsets``, then reduced += T_kᵀ M_k T_k and force += T_kᵀ (f_k − M_k c_k), from the leg's
    M_k, h_k and L_k⁻¹, the platform's rotation R and the arm r = R b_k; ``residue``, ``weighted`` are work space."""
    for i in range(3):
        offsets[k, i] = leg_inverse[i, 0] * gamma[0] + leg_inverse[i, 1] * gamma[1] + leg_inverse[i, 2] * gamma[2]
        for c in range(3):
            total_v, total_w = 0.0, 0.0
            for n in range(3):
                j, m = (n + 1) % 3, (n + 2) % 3
                total_v -= leg_inverse[i, n] * rotation[n, c]
                total_w += leg_inverse[i, n] * (arm[j] * rotation[m, c] - arm[m] * rotation[j, c])
            transfer[k, i, c], transfer[k, i, 3 + c] = -total_v, -total_w
    for i in range(3):  # f_k − M_k c_k, and M_k T_k
        residue[i] = tau[indices[k, MOTOR_V + i]] - leg_bias[i]
        for j in range(3):
            residue[i] -= leg_mass[i, j] * offsets[k, j]
        for c in range(6):
            weighted[i, c] = (leg_mass[i, 0] * transfer[k, 0, c] + leg_mass[i, 1] * transfer[k, 1, c]
                              + leg_mass[i, 2] * transfer[k, 2, c])
    for c in range(6):
        force[c] += transfer[k, 0, c] * residue[0] + transfer[k, 1, c] * residue[1] + transfer[k, 2, c] * residue[2]
        for d in range(6):
            reduced[c, d] += (transfer[k, 0, c] * weighted[0, d] + transfer[k, 1, c] * weighted[1, d]
                              + transfer[k, 2, c] * weighted[2, d])


@njit(cache=True, error_model="numpy")
def solve_kernel(fields, q, v, tau, torques, acceleration, responses, work):
    """One plant step's constrained solve: the tree acceleration (nv,) under the generalised forces ``tau``
    (nv,), and the responses (nv, k) to the motor torque columns ``torques`` (6, k), in place (module docstring).

    ``fields`` are a :class:`PlantLayout`'s.  Returns max_k |p_c − p_b| [m], or −1 if a leg's L_k or the reduced
    mass matrix is singular or a term is not finite: the caller then solves with Pinocchio.
    """
    plant = PlantLayout(*fields)
    legs, platform, platform_inertia = plant.legs, plant.platform, plant.platform_inertia
    indices, gravity = plant.indices, plant.gravity
    position_gain, velocity_gain = plant.position_gain, plant.velocity_gain
    transfer, inverse = _views(work)
    frames, threes, sixes = np.zeros((4, 4, 3)), np.empty((24, 3)), np.empty((14, 6))  # the temporaries, below
    frames[0, 0, 0] = frames[0, 1, 1] = frames[0, 2, 2] = 1.0
    leg_mass, leg_inverse, rotation, offsets = threes[0:3], threes[3:6], threes[6:9], threes[9:15]
    leg_bias, origin, arm, b_rate, t, gamma, residue, origin_rate, omega = threes[15:24]
    rows, weighted, reduced, force, platform_rate = sixes[0:3], sixes[3:6], sixes[6:12], sixes[12], sixes[13]
    q0, v0 = indices[6, 0], indices[6, 1]
    _platform(platform, platform_inertia, gravity, q, v, q0, v0, rotation, origin, force)
    for i in range(6):
        force[i] = tau[v0 + i] - force[i]
        for j in range(6):
            reduced[i, j] = platform_inertia[i, j]
    _apply(rotation, v[v0:v0 + 3], origin_rate)
    _apply(rotation, v[v0 + 3:v0 + 6], omega)
    residual = 0.0
    for k in range(6):
        _leg(legs, q, v, indices, gravity, k, frames, rows, leg_mass, leg_bias)
        _apply(rotation, legs[k, PLATFORM_POINT], arm)  # the platform point: ṗ_b = ṗ_o + ω × r, ä⁰_b = ω × ṗ_b
        t[0], t[1], t[2] = cross(omega, arm)
        for i in range(3):
            b_rate[i] = origin_rate[i] + t[i]
        t[0], t[1], t[2] = cross(omega, b_rate)
        square = 0.0
        for i in range(3):
            error = rows[i, 3] - origin[i] - arm[i]
            square += error * error
            gamma[i] = -(rows[i, 5] - t[i]) - position_gain * error - velocity_gain * (rows[i, 4] - b_rate[i])
        residual = max(residual, math.sqrt(square))
        if not _inverse3(rows[:, :3], leg_inverse):
            return -1.0
        _eliminate(indices, k, tau, rotation, arm, gamma, leg_mass, leg_bias, leg_inverse, transfer, offsets,
                   residue, weighted, reduced, force)
    if not invert(reduced, inverse):
        return -1.0
    for i in range(6):
        total = 0.0
        for c in range(6):
            total += inverse[i, c] * force[c]
        platform_rate[i] = total
    _accelerations(indices, transfer, offsets, platform_rate, acceleration)
    response_kernel(indices, work, torques, responses)
    for i in range(acceleration.shape[0]):
        if not np.isfinite(acceleration[i]):
            return -1.0
    return residual


class MotorBuffers(NamedTuple):
    """The work arrays of :func:`motor_terms_kernel` (:func:`motor_buffers`), made once per caller."""

    q: np.ndarray  #: (nq,) the assembled tree
    v: np.ndarray  #: (nv,)
    tangent: np.ndarray  #: (nv, 6) S at the motor rates
    drift: np.ndarray  #: (nv,) a₀
    no_torque: np.ndarray  #: (nv,) zeros: the solve at τ = 0
    unit_torques: np.ndarray  #: (6, 6) the identity: the six unit motor torques
    acceleration: np.ndarray  #: (nv,) the tree acceleration at τ = 0
    responses: np.ndarray  #: (nv, 6) the accelerations each unit motor torque adds
    work: np.ndarray  #: :func:`work_buffer`


def motor_buffers(nq: int, nv: int) -> MotorBuffers:
    """Fresh :class:`MotorBuffers` for a tree of nq coordinates and nv rates."""
    return MotorBuffers(np.empty(nq), np.zeros(nv), np.empty((nv, 6)), np.empty(nv), np.zeros(nv), np.eye(6),
                        np.empty(nv), np.empty((nv, 6)), work_buffer())


@njit(cache=True, error_model="numpy")
def motor_terms_kernel(tree, fields, theta, position, rotation, theta_dot, viscous, buffers, mass, bias):
    """M (6, 6) and h (6,) of τ = M θ̈ + h at one state (θ, θ̇ (6,), its pose (3,), (3, 3)) in place (module
    docstring): ``tree`` a :class:`~rss6_pin.dynamics.exact_kernels.TreeLayout`'s fields, ``fields`` a
    :class:`PlantLayout`'s without stabilisation, ``viscous`` K_v [N·m·s/rad], ``buffers`` a
    :class:`MotorBuffers`' fields.  Returns False where the assembly is doubtful, a leg or the reduced mass
    matrix singular or M⁻¹ not invertible: the caller decides with Pinocchio."""
    work = MotorBuffers(*buffers)
    status = tree_state_kernel(tree, theta, position, rotation, theta_dot, True,
                               (work.q, work.v, work.tangent, work.drift))[0]
    if status != ASSEMBLED:
        return False
    if solve_kernel(fields, work.q, work.v, work.no_torque, work.unit_torques, work.acceleration, work.responses,
                    work.work) < 0:
        return False
    motor_v = PlantLayout(*fields).indices[:6, MOTOR_V].copy()
    return motor_space_kernel(work.responses, motor_v, work.acceleration, motor_v, viscous, theta_dot, mass, bias)


@njit(cache=True, error_model="numpy")
def motor_terms_along_kernel(tree, fields, theta, position, rotation, theta_dot, viscous, buffers, mass, bias,
                             assembled):
    """:func:`motor_terms_kernel` at K states (K, 6), poses (K, 3), (K, 3, 3) into mass (K, 6, 6), bias (K, 6)
    and ``assembled`` (K,) (1 where the kernel decided, 0 where the caller must)."""
    for k in range(theta.shape[0]):
        assembled[k] = motor_terms_kernel(tree, fields, theta[k], position[k], rotation[k], theta_dot[k], viscous,
                                          buffers, mass[k], bias[k])


@njit(cache=True, error_model="numpy")
def integrate_kernel(indices, q, step, out):
    """out (nq,) ← q ⊕ step (nv,), as ``pinocchio.integrate`` on this tree: each leg joint's angle plus its
    increment; the free flyer's placement times exp6 of its [v; ω] increment (platform frame), its quaternion taken
    on the same side as q's and first-order normalised."""
    for i in range(q.shape[0]):
        out[i] = q[i]
    for k in range(6):
        for j in range(3):
            out[indices[k, j]] = q[indices[k, j]] + step[indices[k, MOTOR_V + j]]
    q0, v0 = indices[6, 0], indices[6, 1]
    start = _quaternion_rotation(q, q0 + 3)
    linear, omega = (step[v0], step[v0 + 1], step[v0 + 2]), (step[v0 + 3], step[v0 + 4], step[v0 + 5])
    t2 = _vdot(omega, omega)
    t = math.sqrt(t2)
    if t < 1e-4:  # the series of sin t / t, (1 − cos t) / t², (t − sin t) / t³ and cos t
        a_v, a_wxv, a_w, diagonal = 1 - t2 / 6, 0.5 - t2 / 24, 1.0 / 6 - t2 / 120, 1 - t2 / 2
    else:
        a_v, a_wxv, diagonal = math.sin(t) / t, (1 - math.cos(t)) / t2, math.cos(t)
        a_w = (1 - a_v) / t2
    shift = _vadd(_vadd(_vscale(linear, a_v), _vscale(omega, a_w * _vdot(omega, linear))),
                  _vscale(cross(omega, linear), a_wxv))  # exp6's translation V v
    turn = ((diagonal + a_wxv * omega[0] * omega[0], a_wxv * omega[0] * omega[1] - a_v * omega[2],
             a_wxv * omega[0] * omega[2] + a_v * omega[1]),
            (a_wxv * omega[1] * omega[0] + a_v * omega[2], diagonal + a_wxv * omega[1] * omega[1],
             a_wxv * omega[1] * omega[2] - a_v * omega[0]),
            (a_wxv * omega[2] * omega[0] - a_v * omega[1], a_wxv * omega[2] * omega[1] + a_v * omega[0],
             diagonal + a_wxv * omega[2] * omega[2]))  # Rodrigues' rotation
    rotation = np.empty((3, 3))
    for i in range(3):
        out[q0 + i] = q[q0 + i] + _vdot(start[i], shift)
        for j in range(3):
            rotation[i, j] = start[i][0] * turn[0][j] + start[i][1] * turn[1][j] + start[i][2] * turn[2][j]
    quaternion = out[q0 + 3:q0 + 7]
    quaternion_kernel(rotation, quaternion)
    sign = 1.0 if (quaternion[0] * q[q0 + 3] + quaternion[1] * q[q0 + 4] + quaternion[2] * q[q0 + 5]
                   + quaternion[3] * q[q0 + 6]) >= 0 else -1.0  # on q's side
    scale = sign * (3.0 - (quaternion[0] ** 2 + quaternion[1] ** 2 + quaternion[2] ** 2 + quaternion[3] ** 2)) / 2
    for i in range(4):
        quaternion[i] *= scale
