"""Single-link approximation of one leg (paper §3.3.1, Eqs. 12-13) and its linearisation (§4.1, Eq. 27).

Each input link is modelled alone: a uniform rod of mass m_l1 and length l1
turning about the motor axis, with the equivalent mass m_eq = m_l2 + m_p/6
(Eq. 12) lumped at its tip, and the motor rotor inertia I_m = J_m:

    τ = I θ̈ + c θ̇ + G cos θ,                                         (Eq. 13)
    I = (1/3) m_l1 l1² + m_eq l1² + I_m,
    G = l1 g (½ m_l1 + m_eq).

θ is the SPEC actuator angle: 0 with the link horizontal, +90° pointing up, so
the gravity torque is largest at θ = 0 and vanishes at θ = 90°.

Damping.  Eq. (13) as printed has only c = c_d (``Design.link_damping``, which
the paper does not give and which defaults to 0).  With ``motor_friction=True``
the motor's viscous friction is added, c = c_d + K_v, as Eq. (25) does.  The
default is the printed Eq. (13).  The rotor inertia J_m that Eq. (25) adds to
M(q) is already the I_m of Eq. (13), so it is never added twice.

Payload.  With ``include_payload=True`` the payload mass is shared by the six
legs like the platform mass: m_eq = m_l2 + (m_p + m_payload)/6.

State space.  x = [θ, θ̇] [rad, rad/s], input u = τ [N·m], output y = θ [rad];
f(x, u) = [θ̇, (u − c θ̇ − G cos θ)/I].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError


# ----------------------------------------------------------------- helpers
def _scalar(field: str, value: float) -> float:
    a = finite_array(field, value)
    if a.ndim != 0:
        raise InvalidInputError(field, a.shape, "must be a scalar")
    return float(a)


def _frozen(a: ArrayLike) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


# ------------------------------------------------------------- parameters
def equivalent_mass(design: Design, include_payload: bool = False) -> float:
    """Equivalent tip mass m_eq = m_l2 + m_p/6 of Eq. (12) [kg].

    Parameters
    ----------
    design : Design
        Uses m_l2, m_p (and payload_mass).
    include_payload : bool
        Add the payload's share, payload_mass/6 (not in the paper's Eq. 12).
    """
    m = design.m_l2 + design.m_p / 6.0
    if include_payload:
        m += design.payload_mass / 6.0
    return float(m)


def single_link_inertia(design: Design, include_payload: bool = False) -> float:
    """I = (1/3) m_l1 l1² + m_eq l1² + I_m, the θ̈ coefficient of Eq. (13) [kg·m²].

    I_m is ``design.rotor_inertia`` (J_m of §3.4).
    """
    l1 = design.l1
    return float(design.m_l1 * l1**2 / 3.0 + equivalent_mass(design, include_payload) * l1**2
                 + design.rotor_inertia)


def single_link_damping(design: Design, motor_friction: bool = False) -> float:
    """Viscous coefficient c [N·m·s/rad]: c_d (Eq. 13), or c_d + K_v with ``motor_friction`` (Eq. 25)."""
    c = design.link_damping
    if motor_friction:
        c += design.viscous_friction
    return float(c)


def gravity_moment(design: Design, include_payload: bool = False) -> float:
    """G = l1 g (½ m_l1 + m_eq), the amplitude of the gravity torque of Eq. (13) [N·m]."""
    return float(design.l1 * design.gravity_mps2 * (0.5 * design.m_l1 + equivalent_mass(design, include_payload)))


def gravity_torque(design: Design, theta_rad: ArrayLike, include_payload: bool = False) -> np.ndarray:
    """Gravity term G cos θ of Eq. (13) [N·m], elementwise over ``theta_rad``."""
    return gravity_moment(design, include_payload) * np.cos(finite_array("theta_rad", theta_rad))


# --------------------------------------------------------------- dynamics
def single_link_torque(
    design: Design,
    theta_rad: ArrayLike,
    theta_dot: ArrayLike,
    theta_ddot: ArrayLike,
    *,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> np.ndarray:
    """Actuator torque of Eq. (13) [N·m], elementwise over broadcast arrays.

    τ = I θ̈ + c θ̇ + l1 g (½ m_l1 + m_eq) cos θ.

    Parameters
    ----------
    design : Design
    theta_rad : array_like
        Link angle θ [rad] (0 horizontal, +π/2 up).
    theta_dot : array_like
        θ̇ [rad/s].
    theta_ddot : array_like
        θ̈ [rad/s²].
    motor_friction : bool
        False (default): c = c_d, Eq. (13) as printed.  True: c = c_d + K_v, as Eq. (25).
    include_payload : bool
        Share the payload among the six legs in m_eq.
    """
    th = finite_array("theta_rad", theta_rad)
    thd = finite_array("theta_dot", theta_dot)
    thdd = finite_array("theta_ddot", theta_ddot)
    return (
        single_link_inertia(design, include_payload) * thdd
        + single_link_damping(design, motor_friction) * thd
        + gravity_moment(design, include_payload) * np.cos(th)
    )


def single_link_dynamics(
    design: Design,
    x: ArrayLike,
    u: ArrayLike,
    *,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> np.ndarray:
    """State derivative f(x, u) = [θ̇, (u − c θ̇ − G cos θ)/I] of Eq. (13), shape (..., 2).

    Parameters
    ----------
    x : array_like, shape (..., 2)
        State [θ [rad], θ̇ [rad/s]].
    u : array_like, broadcastable to (...)
        Actuator torque τ [N·m].
    """
    xa = finite_array("x", x)
    if xa.ndim == 0 or xa.shape[-1] != 2:
        raise InvalidInputError("x", xa.shape, "must have shape (..., 2): [theta_rad, theta_dot]")
    ua = finite_array("u", u)
    th, thd = xa[..., 0], xa[..., 1]
    inertia = single_link_inertia(design, include_payload)
    thdd = (ua - single_link_damping(design, motor_friction) * thd
            - gravity_moment(design, include_payload) * np.cos(th)) / inertia
    return np.stack(np.broadcast_arrays(thd, thdd), axis=-1)


# ---------------------------------------------------------- linearisation
@dataclass(frozen=True)
class StateSpace:
    """Continuous linear model Δẋ = A Δx + B Δu, Δy = C Δx + D Δu (Eq. 27).

    State x = [θ, θ̇], input u = τ, output y = θ.  Arrays are read-only.

    Attributes
    ----------
    A : numpy.ndarray, shape (2, 2)
    B : numpy.ndarray, shape (2, 1)
    C : numpy.ndarray, shape (1, 2)
    D : numpy.ndarray, shape (1, 1)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        for name in ("A", "B", "C", "D"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise InvalidInputError("A", self.A.shape, "must be square")
        if self.B.ndim != 2 or self.B.shape[0] != n:
            raise InvalidInputError("B", self.B.shape, f"must have shape ({n}, m)")
        if self.C.ndim != 2 or self.C.shape[1] != n:
            raise InvalidInputError("C", self.C.shape, f"must have shape (p, {n})")
        if self.D.shape != (self.C.shape[0], self.B.shape[1]):
            expected = (self.C.shape[0], self.B.shape[1])
            raise InvalidInputError("D", self.D.shape, f"must have shape {expected}")


def operating_torque(
    design: Design,
    theta_op_rad: float,
    theta_dot_op: float = 0.0,
    *,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> float:
    """u* = c θ̇* + G cos θ*, the torque that gives θ̈ = 0 at the operating point [N·m].

    With θ̇* = 0 (an equilibrium) it is the gravity feed-forward G cos θ*.
    """
    th = _scalar("theta_op_rad", theta_op_rad)
    thd = _scalar("theta_dot_op", theta_dot_op)
    return float(single_link_damping(design, motor_friction) * thd
                 + gravity_moment(design, include_payload) * math.cos(th))


def linearize(
    design: Design,
    theta_op_rad: float,
    theta_dot_op: float = 0.0,
    *,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> tuple[StateSpace, float]:
    """Analytic linearisation of Eq. (13) about x* = [θ*, θ̇*], u = u* (Eq. 27).

    A = [[0, 1], [G sin θ* / I, −c / I]],  B = [[0], [1/I]],  C = [[1, 0]],  D = [[0]].

    Parameters
    ----------
    design : Design
    theta_op_rad : float
        Operating angle θ* [rad].
    theta_dot_op : float
        Operating speed θ̇* [rad/s].  Nonzero values give a point on a
        trajectory (θ keeps moving), not an equilibrium.
    motor_friction, include_payload : bool
        As in :func:`single_link_torque`.

    Returns
    -------
    StateSpace
        (A, B, C, D) of Eq. (27).
    float
        u* of :func:`operating_torque` (θ̈ = 0 at x*).
    """
    th = _scalar("theta_op_rad", theta_op_rad)
    u_op = operating_torque(design, th, theta_dot_op, motor_friction=motor_friction,
                            include_payload=include_payload)
    inertia = single_link_inertia(design, include_payload)
    g = gravity_moment(design, include_payload)
    c = single_link_damping(design, motor_friction)
    ss = StateSpace(
        A=[[0.0, 1.0], [g * math.sin(th) / inertia, -c / inertia]],
        B=[[0.0], [1.0 / inertia]],
        C=[[1.0, 0.0]],
        D=[[0.0]],
    )
    return ss, u_op
