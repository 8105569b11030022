"""Hybrid stepper motor (paper §3.4, Eqs. 21-23) and a current-controlled drive.

Electrical model
----------------
The a-b phase equations (Eq. 21) and the electromagnetic torque (first term of
Eq. 22), with θ the mechanical rotor angle, ω = θ̇ and N the number of rotor
teeth, are implemented as

    u_a = R i_a + L di_a/dt − K_m ω sin(Nθ)
    u_b = R i_b + L di_b/dt + K_m ω cos(Nθ)
    τ_em = K_m (−i_a sin(Nθ) + i_b cos(Nθ)).

**Sign of the b-phase back-EMF.** Eq. (21) prints ``− K_m ω cos(Nθ)`` in the
b equation.  With the torque of Eq. (22) the back-EMF e = (−K_m ω sin Nθ,
+K_m ω cos Nθ) is the only one for which the electrical power balance
u·i = R|i|² + d/dt(½ L |i|²) + τ_em ω holds (energy conservation), and it is
the standard model of a permanent-magnet/hybrid stepper (Bodson et al., 1993).
With the printed sign the back-EMF in the rotor frame would be
−K_m ω (sin 2Nθ, cos 2Nθ), which is not the constant K_m ω of Eq. (23); so
the printed sign is a misprint and the energy-consistent one is used.

Park transform (this module's convention)
-----------------------------------------
With θ_e = Nθ,

    i_d =  i_a cos θ_e + i_b sin θ_e
    i_q = −i_a sin θ_e + i_b cos θ_e,

i.e. i_dq = P(θ_e) i_ab with P = [[c, s], [−s, c]] (rotation by −θ_e), inverse
i_ab = Pᵀ i_dq.  Under it the torque is τ_em = K_m i_q (Eq. 23), and the voltage
equations derived from the a-b ones are

    U_d = R i_d + L di_d/dt − L N ω i_q
    U_q = R i_q + L di_q/dt + L N ω i_d + K_m ω.

**Difference from the printed Eq. (23).** The paper writes ``− L p ω i_d`` in
U_q; the derivation (d/dt Pᵀ = N ω Pᵀ J with J = [[0, −1], [1, 0]]) gives
``+ L N ω i_d`` (the two cross-coupling terms of a rotating frame always have
opposite signs).  This module implements the derived sign, with p = N.

Electrical / mechanical split
-----------------------------
Eq. (22) writes τ_motor = τ_em − J_m dω/dt − K_v ω.  Here only the
electromagnetic torque τ_em is a motor quantity; the rotor inertia J_m and the
viscous friction K_v are mechanical and belong to the plant (they are in
:class:`MotorParameters` for bookkeeping, and the plant adds them as in
Eq. 25).

K_m
---
K_m = 0.000455 is printed as a torque constant; at that value holding the
platform would take hundreds of amperes, so SPEC regards it as a unit
misprint.  It stays a parameter; every object that uses it carries it and says
which value it is (:meth:`MotorParameters.describe`, :meth:`Drive.describe`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from types import ModuleType
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from rss6_pin.checks import finite_array, finite_number
from rss6_pin.design import Design
from rss6_pin.engines import kernels
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import TORQUE_CONSTANT_NM_PER_A

#: Default current-loop bandwidth of :class:`Drive` [Hz] (assumption).
DEFAULT_BANDWIDTH_HZ = 500.0

#: Electrical models of :class:`Drive`: an ideal current source behind a first-order current loop, or the
#: stepper's d-q equations (Eq. 23, derived signs) behind the same loop.
ELECTRICAL_MODELS = ("current-source", "dq")

#: Default torque limit of :class:`Drive` [N·m]: an assumed typical NEMA-17/23
#: hybrid-stepper holding torque.  The paper gives no limit.
DEFAULT_TORQUE_LIMIT_NM = 1.2

#: The speed loop of a rate-source :class:`Drive` [N·m·s/rad]: B in τ = B (G u − ω).  A microstepping drive fed a
#: step rate holds the rotor on its step train through the stepper's magnetic stiffness; B = 0.4 N·m·s/rad puts
#: that follower's pole at B / J = 330 rad/s (53 Hz) on the 1.2e-3 kg·m² reference inertia of the motor space,
#: the mid-band resonance of a loaded hybrid stepper, and keeps the 1 ms explicit step well damped (h B / J = 0.33).
RATE_LOOP_NMS_PER_RAD = 0.4


# ----------------------------------------------------------------- validation
def _pair(field: str, value: ArrayLike) -> np.ndarray:
    a = finite_array(field, value)
    if a.ndim == 0 or a.shape[-1] != 2:
        raise InvalidInputError(field, a.shape, "must have shape (..., 2): the two phase (or d-q) components")
    return a


# ----------------------------------------------------------------- parameters
@dataclass(frozen=True)
class MotorParameters:
    """Hybrid stepper parameters of Eqs. (21)-(23), SI units.

    Parameters
    ----------
    R : float
        Phase resistance [Ω], > 0.
    L : float
        Phase inductance [H], > 0.
    K_m : float
        Torque constant [N·m/A] (= back-EMF constant [V·s/rad]), > 0.  The
        paper's 0.000455 is probably a unit misprint (SPEC); see :meth:`describe`.
    N : int
        Number of rotor teeth (electrical angle = N θ), positive integer.
    J_m : float
        Rotor inertia [kg·m²], >= 0 (mechanical: belongs to the plant).
    K_v : float
        Viscous friction [N·m·s/rad], >= 0 (mechanical: belongs to the plant).

    Raises
    ------
    InvalidInputError
        A value out of range (field name, value, reason).
    """

    R: float
    L: float
    K_m: float
    N: int
    J_m: float = 0.0
    K_v: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", finite_number("R", self.R, positive=True))
        object.__setattr__(self, "L", finite_number("L", self.L, positive=True))
        object.__setattr__(self, "K_m", finite_number("K_m", self.K_m, positive=True))
        object.__setattr__(self, "J_m", finite_number("J_m", self.J_m, non_negative=True))
        object.__setattr__(self, "K_v", finite_number("K_v", self.K_v, non_negative=True))
        n = self.N
        if isinstance(n, bool) or not isinstance(n, int | float | np.integer | np.floating):
            raise InvalidInputError("N", n, "must be a positive integer")
        if not math.isfinite(float(n)) or int(n) != n or n < 1:
            raise InvalidInputError("N", n, "must be a positive integer")
        object.__setattr__(self, "N", int(n))

    @classmethod
    def from_design(cls, design: Design) -> MotorParameters:
        """Motor parameters of a :class:`~rss6_pin.Design` (phase R, L, K_m, N, J_m, K_v)."""
        return cls(
            R=design.phase_resistance,
            L=design.phase_inductance,
            K_m=design.torque_constant,
            N=design.rotor_teeth,
            J_m=design.rotor_inertia,
            K_v=design.viscous_friction,
        )

    @property
    def k_m_note(self) -> str:
        """Where the K_m value comes from, for reports."""
        if math.isclose(self.K_m, TORQUE_CONSTANT_NM_PER_A, rel_tol=1e-12):
            return "as printed; SPEC: probably a unit misprint"
        return "user value, not the paper's 0.000455"

    def describe(self) -> str:
        """One-line summary naming the K_m value that is used."""
        return (
            f"hybrid stepper: R = {self.R:g} Ω, L = {self.L:g} H, "
            f"K_m = {self.K_m:g} N·m/A ({self.k_m_note}), N = {self.N}, "
            f"J_m = {self.J_m:g} kg·m², K_v = {self.K_v:g} N·m·s/rad"
        )


# -------------------------------------------------------------- a-b model
def back_emf_ab(params: MotorParameters, theta_rad: ArrayLike, omega: ArrayLike) -> np.ndarray:
    """Phase back-EMF e_ab = K_m ω (−sin Nθ, cos Nθ) [V], shape (..., 2) (Eq. 21, corrected sign).

    Parameters
    ----------
    params : MotorParameters
    theta_rad : array_like
        Mechanical rotor angle θ [rad].
    omega : array_like
        Rotor speed ω = θ̇ [rad/s].
    """
    th = finite_array("theta_rad", theta_rad)
    w = finite_array("omega", omega)
    ne = params.N * th
    return params.K_m * w[..., None] * np.stack(np.broadcast_arrays(-np.sin(ne), np.cos(ne)), axis=-1)


def ab_current_derivatives(
    params: MotorParameters,
    i_ab: ArrayLike,
    u_ab: ArrayLike,
    theta_rad: ArrayLike,
    omega: ArrayLike,
) -> np.ndarray:
    """Phase-current derivatives di_ab/dt of Eq. (21) [A/s], shape (..., 2).

    di_a/dt = (u_a − R i_a + K_m ω sin Nθ) / L,
    di_b/dt = (u_b − R i_b − K_m ω cos Nθ) / L.

    The b-phase back-EMF sign is the energy-consistent one (module docstring),
    not the printed ``− K_m ω cos(Nθ)``.

    Parameters
    ----------
    params : MotorParameters
        Uses R, L, K_m, N.
    i_ab, u_ab : array_like, shape (..., 2)
        Phase currents [A] and voltages [V].
    theta_rad, omega : array_like, broadcastable to (...)
        Mechanical rotor angle [rad] and speed [rad/s].
    """
    i = _pair("i_ab", i_ab)
    u = _pair("u_ab", u_ab)
    return (u - params.R * i - back_emf_ab(params, theta_rad, omega)) / params.L


def ab_torque(params: MotorParameters, i_ab: ArrayLike, theta_rad: ArrayLike) -> np.ndarray:
    """Electromagnetic torque τ_em = K_m (−i_a sin Nθ + i_b cos Nθ) [N·m] (Eq. 22, first term).

    The −J_m ω̇ − K_v ω terms of Eq. (22) are mechanical and are left to the plant.

    Parameters
    ----------
    params : MotorParameters
        Uses K_m, N.
    i_ab : array_like, shape (..., 2)
        Phase currents [A].
    theta_rad : array_like, broadcastable to (...)
        Mechanical rotor angle [rad].
    """
    i = _pair("i_ab", i_ab)
    ne = params.N * finite_array("theta_rad", theta_rad)
    return params.K_m * (-i[..., 0] * np.sin(ne) + i[..., 1] * np.cos(ne))


# -------------------------------------------------------------------- Park
def park(x_ab: ArrayLike, theta_rad: ArrayLike, N: int) -> np.ndarray:
    """Park transform a-b → d-q at electrical angle Nθ, shape (..., 2).

    x_d = x_a cos Nθ + x_b sin Nθ,  x_q = −x_a sin Nθ + x_b cos Nθ.
    Applies to currents and voltages alike; with it τ_em = K_m i_q (Eq. 23).

    Parameters
    ----------
    x_ab : array_like, shape (..., 2)
        Phase quantities (a, b).
    theta_rad : array_like, broadcastable to (...)
        Mechanical rotor angle θ [rad].
    N : int
        Number of rotor teeth.
    """
    x = _pair("x_ab", x_ab)
    ne = N * finite_array("theta_rad", theta_rad)
    c, s = np.cos(ne), np.sin(ne)
    return np.stack([x[..., 0] * c + x[..., 1] * s, -x[..., 0] * s + x[..., 1] * c], axis=-1)


def inverse_park(x_dq: ArrayLike, theta_rad: ArrayLike, N: int) -> np.ndarray:
    """Inverse Park transform d-q → a-b at electrical angle Nθ, shape (..., 2).

    x_a = x_d cos Nθ − x_q sin Nθ,  x_b = x_d sin Nθ + x_q cos Nθ.
    """
    x = _pair("x_dq", x_dq)
    ne = N * finite_array("theta_rad", theta_rad)
    c, s = np.cos(ne), np.sin(ne)
    return np.stack([x[..., 0] * c - x[..., 1] * s, x[..., 0] * s + x[..., 1] * c], axis=-1)


# --------------------------------------------------------------- d-q model
def dq_current_derivatives(
    params: MotorParameters,
    i_dq: ArrayLike,
    u_dq: ArrayLike,
    omega: ArrayLike,
) -> np.ndarray:
    """d-q current derivatives [A/s], shape (..., 2) (Eq. 23, derived sign).

    di_d/dt = (U_d − R i_d + L N ω i_q) / L,
    di_q/dt = (U_q − R i_q − L N ω i_d − K_m ω) / L.

    Derived from Eq. (21) under :func:`park`; the paper's Eq. (23) prints
    ``− L p ω i_d`` in U_q, the derivation gives ``+ L N ω i_d`` (module
    docstring).

    Parameters
    ----------
    params : MotorParameters
        Uses R, L, K_m, N.
    i_dq, u_dq : array_like, shape (..., 2)
        d-q currents [A] and voltages [V].
    omega : array_like, broadcastable to (...)
        Rotor speed [rad/s].
    """
    i = _pair("i_dq", i_dq)
    u = _pair("u_dq", u_dq)
    w = finite_array("omega", omega)
    we = params.N * w
    did = (u[..., 0] - params.R * i[..., 0] + params.L * we * i[..., 1]) / params.L
    diq = (u[..., 1] - params.R * i[..., 1] - params.L * we * i[..., 0] - params.K_m * w) / params.L
    return np.stack(np.broadcast_arrays(did, diq), axis=-1)


def dq_torque(params: MotorParameters, i_dq: ArrayLike) -> np.ndarray:
    """Electromagnetic torque τ_em = K_m i_q [N·m] (Eq. 23, first term)."""
    return params.K_m * _pair("i_dq", i_dq)[..., 1]


# ------------------------------------------------------------------- drive
class DriveStep(NamedTuple):
    """Result of :meth:`Drive.step`.

    Attributes
    ----------
    i_q_a : numpy.ndarray
        q-axis current at the end of the step [A] (the new drive state).
    torque_nm : numpy.ndarray
        Electromagnetic torque K_m i_q at the end of the step [N·m].
    mean_torque_nm : numpy.ndarray
        Exact mean of the torque over the step [N·m] (the impulse divided by dt): what the step adds to
        the rates is dt W τ̄ for a plant of inverse inertia W.
    position_torque_nm : numpy.ndarray
        The torque's mean weighted by 2 (dt − t) / dt² [N·m]: what the step adds to the angles is
        ½ dt² W τ̃ (the weight of a torque at time t on the position at the end of the step).
    i_d_a : numpy.ndarray or float
        d-axis current at the end of the step [A].
    """

    i_q_a: np.ndarray
    torque_nm: np.ndarray
    mean_torque_nm: np.ndarray
    position_torque_nm: np.ndarray
    i_d_a: np.ndarray | float = 0.0


@dataclass(frozen=True)
class Drive:
    """Current-controlled stepper drive with a first-order current loop.

    The drive takes a command u, turns it into the torque it demands (:meth:`demanded_torque`), limits that to
    ±``torque_limit_nm``, sets the references i_q* = τ* / K_m and i_d* = 0, and its closed current loop is first
    order with its pole at −2π·``bandwidth_hz``:

        di_q/dt = ω_c (i_q* − i_q),  ω_c = 2π f_bw,   τ_em = K_m i_q.

    The demanded torque is τ* = g u for a torque source (the controllers' command in N·m, g = 1 by default), or,
    for a rate source (``rate_gain_rad_s_per_nm`` G > 0, the microstepping drive turning the command into a step
    rate), τ* = g B (G u − ω): the rotor is held on the commanded speed G u by a stiff speed loop of gain B
    (:data:`RATE_LOOP_NMS_PER_RAD`), so that a position law u = K_θ e tracks a ramp of rate r with the lag
    r (1 + K_v / B) / (G K_θ) (a velocity servo: the plant's inertia then hardly matters).

    The d loop is the same, so i_d stays 0 from a zero start and is not a state.
    The drive is ideal beyond that: it ignores the back-EMF and any supply
    voltage limit (the loop is assumed to reject them).  Since i_q(t) is a
    convex combination of its start and i_q*, the delivered torque never
    exceeds the limit if it starts within it.

    Parameters
    ----------
    params : MotorParameters
        Uses K_m (for the current bookkeeping only: torque in = torque out).
    bandwidth_hz : float
        Closed current-loop bandwidth f_bw [Hz], > 0.  Default 500 Hz (assumption).
    torque_limit_nm : float
        Torque limit [N·m], > 0.  Default 1.2 N·m, an assumed typical
        NEMA-17/23 hybrid-stepper holding torque; the paper gives none.  It is
        a torque limit and not K_m × a current rating, because the printed K_m
        would need hundreds of amperes to hold the platform (SPEC).
    electrical : {"current-source", "dq"}
        What the loop drives: an ideal current source (the default), or the stepper's d-q electrical
        equations (Eq. 23 with the derived sign), so that back-EMF and the rotating-frame coupling
        perturb the currents (:meth:`step`).
    torque_gain : float
        g, the delivered torque per demanded torque, > 0 (1: the command is delivered as it is).
    rate_gain_rad_s_per_nm : float
        G, the commanded rotor speed per unit of command [rad/s per N·m], >= 0; 0 (the default) makes the drive a
        torque source.
    rate_loop_nms_per_rad : float
        B, the speed loop of a rate source [N·m·s/rad], > 0.

    Raises
    ------
    InvalidInputError
        A non-positive or non-finite bandwidth, torque limit, torque gain or speed loop, or a negative rate gain.
    """

    params: MotorParameters
    bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ
    torque_limit_nm: float = DEFAULT_TORQUE_LIMIT_NM
    electrical: str = "current-source"
    torque_gain: float = 1.0
    rate_gain_rad_s_per_nm: float = 0.0
    rate_loop_nms_per_rad: float = RATE_LOOP_NMS_PER_RAD

    def __post_init__(self) -> None:
        if not isinstance(self.params, MotorParameters):
            raise InvalidInputError("params", self.params, "must be a MotorParameters")
        if self.electrical not in ELECTRICAL_MODELS:
            raise InvalidInputError("electrical", self.electrical, f"must be one of {ELECTRICAL_MODELS}")
        for name in ("bandwidth_hz", "torque_limit_nm", "torque_gain", "rate_loop_nms_per_rad"):
            object.__setattr__(self, name, finite_number(name, getattr(self, name), positive=True))
        object.__setattr__(self, "rate_gain_rad_s_per_nm",
                           finite_number("rate_gain_rad_s_per_nm", self.rate_gain_rad_s_per_nm, non_negative=True))

    @classmethod
    def from_design(
        cls,
        design: Design,
        bandwidth_hz: float = DEFAULT_BANDWIDTH_HZ,
        torque_limit_nm: float = DEFAULT_TORQUE_LIMIT_NM,
        electrical: str = "current-source",
        torque_gain: float = 1.0,
        rate_gain_rad_s_per_nm: float = 0.0,
    ) -> Drive:
        """Drive for the motor of a :class:`~rss6_pin.Design`."""
        return cls(MotorParameters.from_design(design), bandwidth_hz, torque_limit_nm, electrical, torque_gain,
                   rate_gain_rad_s_per_nm)

    @property
    def pole_rad_s(self) -> float:
        """ω_c = 2π f_bw, the magnitude of the closed-loop pole [rad/s]."""
        return 2.0 * math.pi * self.bandwidth_hz

    @property
    def time_constant_s(self) -> float:
        """1/ω_c, the time to 63.2 % of a step [s]."""
        return 1.0 / self.pole_rad_s

    @property
    def current_limit_a(self) -> float:
        """Current that gives the torque limit, torque_limit_nm / K_m [A] (bookkeeping)."""
        return self.torque_limit_nm / self.params.K_m

    def demanded_torque(self, tau_cmd_nm: ArrayLike, omega_rad_s: ArrayLike = 0.0) -> np.ndarray:
        """τ* = g u (torque source) or g B (G u − ω) (rate source, ω the rotor speed) [N·m] (class docstring)."""
        command = finite_array("tau_cmd_nm", tau_cmd_nm)
        if self.rate_gain_rad_s_per_nm == 0.0:
            return self.torque_gain * command
        speed_error = self.rate_gain_rad_s_per_nm * command - finite_array("omega_rad_s", omega_rad_s)
        return self.torque_gain * self.rate_loop_nms_per_rad * speed_error

    def limited_torque(self, tau_cmd_nm: ArrayLike, omega_rad_s: ArrayLike = 0.0) -> np.ndarray:
        """The demanded torque clipped to ±``torque_limit_nm`` [N·m]."""
        return np.clip(self.demanded_torque(tau_cmd_nm, omega_rad_s), -self.torque_limit_nm, self.torque_limit_nm)

    def current_reference(self, tau_cmd_nm: ArrayLike, omega_rad_s: ArrayLike = 0.0) -> np.ndarray:
        """i_q* = clip(τ*) / K_m [A], with ω the rotor speed (read by a rate source only)."""
        return self.limited_torque(tau_cmd_nm, omega_rad_s) / self.params.K_m

    def torque(self, i_q_a: ArrayLike) -> np.ndarray:
        """Delivered electromagnetic torque K_m i_q [N·m] (Eq. 23)."""
        return self.params.K_m * finite_array("i_q_a", i_q_a)

    def current_derivative(self, i_q_a: ArrayLike, tau_cmd_nm: ArrayLike, omega_rad_s: ArrayLike = 0.0) -> np.ndarray:
        """di_q/dt = ω_c (i_q* − i_q) [A/s], for use inside an ODE right-hand side."""
        return self.pole_rad_s * (self.current_reference(tau_cmd_nm, omega_rad_s) - finite_array("i_q_a", i_q_a))

    def step(self, i_q_a: ArrayLike, tau_cmd_nm: ArrayLike, dt_s: float, omega_rad_s: ArrayLike = 0.0,
             i_d_a: ArrayLike = 0.0) -> DriveStep:
        """Advance the current loop exactly by dt with the command (and the rotor speed ω) held constant.

        ``electrical="current-source"``: i_q(dt) = i_q* + (i_q(0) − i_q*) e^{−ω_c dt} (exact, not Euler), and
        with x = ω_c dt the mean torque over the step is K_m [i_q* + (i_q(0) − i_q*)(1 − e^{−x})/x] and its
        position-weighted mean K_m [i_q* + (i_q(0) − i_q*) 2(x − 1 + e^{−x})/x²]; i_d stays 0.

        ``electrical="dq"``: the stepper's d-q equations (Eq. 23, derived signs) driven by the current loop
        U_dq = R i_dq + L ω_c (i*_dq − i_dq) (resistive drop compensated, no back-EMF or cross-coupling
        compensation).  With z = i_d + j i_q they are dz/dt = −(ω_c + j N ω) z + ω_c z* − j K_m ω / L,
        solved in closed form for ω constant over the step (the same formula as above with a complex
        pole); at ω = 0 the two models coincide.

        Parameters
        ----------
        i_q_a, i_d_a : array_like
            q and d currents at the start of the step [A].
        tau_cmd_nm : array_like
            Torque command, held over the step [N·m]; broadcast with ``i_q_a``.
        dt_s : float
            Step length [s], >= 0.
        omega_rad_s : array_like
            Rotor speed over the step [rad/s] (read by the d-q model and by a rate source's speed loop).
        """
        dt = finite_number("dt_s", dt_s, non_negative=True)
        i0 = finite_array("i_d_a", i_d_a) + 1j * finite_array("i_q_a", i_q_a)
        omega = finite_array("omega_rad_s", omega_rad_s)
        ref = 1j * self.current_reference(tau_cmd_nm, omega)
        pole, forcing = self.pole_rad_s, self.pole_rad_s * ref
        if self.electrical == "dq":
            pole = pole + 1j * self.params.N * omega
            forcing = forcing - 1j * self.params.K_m * omega / self.params.L
        final = forcing / pole
        x = pole * dt
        mean_factor, position_factor = _decay_moments(x)
        i1 = final + (i0 - final) * np.exp(-x)
        k = self.params.K_m
        return DriveStep(i_q_a=i1.imag, torque_nm=k * i1.imag,
                         mean_torque_nm=k * (final + (i0 - final) * mean_factor).imag,
                         position_torque_nm=k * (final + (i0 - final) * position_factor).imag, i_d_a=i1.real)

    def advance(self, i_q_a: np.ndarray, tau_cmd_nm: np.ndarray, dt_s: float, omega_rad_s: np.ndarray,
                i_d_a: np.ndarray, held_nm: np.ndarray | None = None, switch_s: float = 0.0) -> DriveStep:
        """:meth:`step` for checked float arrays of shape (6,) and dt >= 0, unchecked: the simulator's inner loop.

        With ``held_nm``, the command is ``held_nm`` until ``switch_s`` into the step and ``tau_cmd_nm`` after
        (the loop latency's fraction of a sample); the returned moments are those of the whole step.  Both
        electrical models run on one compiled kernel (:func:`rss6_pin.dynamics.motor_kernels.drive_kernel`, which the
        simulator's plant step calls too), tested against :meth:`step` (one piece) and against quadrature of
        :meth:`step` (two pieces).
        """
        out = np.empty((5, len(i_q_a)))
        _compiled().drive_kernel(i_q_a, i_d_a, tau_cmd_nm if held_nm is None else held_nm, tau_cmd_nm,
                                 switch_s if held_nm is not None else 0.0, dt_s, self.kernel_constants, omega_rad_s,
                                 out)
        return DriveStep(out[0], out[1], out[2], out[3], out[4])

    @functools.cached_property
    def kernel_constants(self):
        """The drive as :func:`rss6_pin.dynamics.motor_kernels.drive_kernel` reads it
        (:class:`rss6_pin.dynamics.motor_kernels.DriveConstants`)."""
        return _compiled().drive_constants(self)

    def describe(self) -> str:
        """One-line summary naming K_m and the assumed limits."""
        return (
            f"drive: first-order current loop, bandwidth {self.bandwidth_hz:g} Hz "
            f"(τ = {self.time_constant_s * 1e3:.4g} ms); torque limit {self.torque_limit_nm:g} N·m "
            f"(assumption: typical NEMA-17/23 holding torque; paper gives none); "
            f"K_m = {self.params.K_m:g} N·m/A ({self.params.k_m_note}) → "
            f"current limit {self.current_limit_a:.4g} A (bookkeeping)"
            + ("" if self.torque_gain == 1.0 else f"; torque gain {self.torque_gain:.4g}")
            + ("" if self.rate_gain_rad_s_per_nm == 0.0 else
               f"; rate source: {self.rate_gain_rad_s_per_nm:.4g} rad/s per N·m, speed loop "
               f"{self.rate_loop_nms_per_rad:g} N·m·s/rad")
        )


def _compiled() -> ModuleType:
    """:mod:`rss6_pin.dynamics.motor_kernels`, loaded on first use."""
    return kernels("rss6_pin.dynamics.motor_kernels")


def _decay_moments(x: np.ndarray | float) -> tuple[np.ndarray | float, np.ndarray | float]:
    """The two moments of e^{−x t/dt} over a step: (1 − e^{−x})/x and 2(x − 1 + e^{−x})/x² (both 1 at x = 0).

    Below |x| = 1e-3 the closed forms lose digits to cancellation, and their series (error < 1e-13) is used.
    The pole is never 0 for a step of positive length (Re x = ω_c dt > 0).
    """
    if isinstance(x, float):
        if abs(x) < 1e-3:
            return 1 - x / 2 + x * x / 6 - x**3 / 24, 1 - x / 3 + x * x / 12 - x**3 / 60
        return -math.expm1(-x) / x, 2 * (x + math.expm1(-x)) / (x * x)
    x = np.asarray(x)
    small = np.abs(x) < 1e-3
    safe = np.where(small, 1.0, x)
    mean = np.where(small, 1 - x / 2 + x * x / 6 - x**3 / 24, -np.expm1(-safe) / safe)
    position = np.where(small, 1 - x / 3 + x * x / 12 - x**3 / 60, 2 * (safe + np.expm1(-safe)) / (safe * safe))
    return mean, position

