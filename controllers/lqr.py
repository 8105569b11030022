"""SISO linear quadratic regulator on the single-link model (paper §4.1, Eqs. 27-30).

Design
------
Eq. (13), τ = I θ̈ + c θ̇ + G cos θ, is linearised about the operating point
x* = [θ*, 0] (θ* = 0, home, by default) with :func:`rss6_pin.dynamics.single_link.linearize`:
Δẋ = A Δx + B Δu (Eq. 27), A = [[0, 1], [G sin θ*/I, −c/I]], B = [[0], [1/I]].  At
θ* = 0 with the printed c = c_d = 0 this is the double integrator I θ̈ = Δτ.  The
gain K (1x2) comes from the Riccati equation for the weights Q (2x2) and R (1x1):

- ``kind="continuous"``: the continuous algebraic Riccati equation, Eq. (30),
  AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0, K = R⁻¹ Bᵀ P (Eq. 29);
- ``kind="discrete"``: the sampled problem of Eq. (28), J = ½ Σ_k x_kᵀ Q x_k +
  u_kᵀ R u_k, on the zero-order-hold discretisation (A_d, B_d) at the sample time T;
  P solves the discrete Riccati equation and K = (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d.
  As T → 0, K_d → K_c (the same Q, R: scaling both by T leaves K unchanged).

``paper_lqr_design`` takes the paper's gain K = [80, 27.5e-3] (§5) as given.

Every :class:`LQRDesign` carries its closed-loop poles: eig(A − BK) for a
continuous design, eig(A_d − B_d K) for a discrete or given one, and
:meth:`LQRDesign.sampled_poles` gives those of the loop as it actually runs
(sampled, optionally with the backward-difference rate of the paper's encoders).

Control law
-----------
One SISO controller per motor, vectorised over the six:

    τ_i = u* − K [θ_i − θ_d,i, θ̇_i − θ̇_d,i]ᵀ,

u* = G cos θ* (+ c θ̇*) the operating torque of the linearisation (the gravity
feed-forward at home).  This is the paper's u_k = −K x_k on Δx = x − x* (Eq. 29,
Δu = u − u*) in tracking form: the operating point x* is replaced by the
reference x_d(t) = [θ_d, θ̇_d] in the state error, while u* stays the constant
torque of the linearisation point (the paper gives no other feed-forward).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike
from scipy.signal import cont2discrete

from rss6_pin.design import Design
from rss6_pin.dynamics.single_link import StateSpace, linearize
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import ASSUMED_SAMPLE_TIME_S as DEFAULT_SAMPLE_TIME_S
from rss6_pin.paper import LQR_GAIN
from rss6_pin.sim.control import JointReference, Measurement

from .base import VelocityMeasurement, positive_scalar, sampled_loop_poles

logger = logging.getLogger(__name__)

LQRKind = Literal["continuous", "discrete", "given"]
LQR_KINDS: tuple[str, ...] = ("continuous", "discrete", "given")



def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    if a is None:
        return None
    out = np.array(a)
    out.setflags(write=False)
    return out


def _weights(q: ArrayLike, r: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Validate Q (2x2, symmetric, positive semidefinite) and R (scalar or 1x1, > 0)."""
    q = np.asarray(q, dtype=float)
    if q.shape != (2, 2) or not np.all(np.isfinite(q)):
        raise InvalidInputError("Q", q.shape, "must be a finite (2, 2) matrix")
    if not np.allclose(q, q.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(q).max())):
        raise InvalidInputError("Q", q.tolist(), "must be symmetric")
    if np.linalg.eigvalsh(q).min() < -1e-12 * max(1.0, np.abs(q).max()):
        raise InvalidInputError("Q", q.tolist(), "must be positive semidefinite")
    r = np.asarray(r, dtype=float).reshape(-1)
    if r.size != 1 or not np.isfinite(r[0]) or r[0] <= 0.0:
        raise InvalidInputError("R", r.tolist(), "must be one finite number > 0 (or a (1, 1) matrix)")
    return q, r.reshape(1, 1)


def _zoh(plant: StateSpace, sample_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    a_d, b_d, *_ = cont2discrete((plant.A, plant.B, plant.C, plant.D), sample_time_s, method="zoh")
    return a_d, b_d


@dataclass(frozen=True)
class LQRDesign:
    """A single-link gain with the plant it was designed on and the closed-loop poles it gives.

    Build it with :func:`lqr_design` or :func:`paper_lqr_design`.

    Attributes
    ----------
    K : numpy.ndarray, shape (1, 2)
        Gain [N·m/rad, N·m·s/rad] on Δx = [θ − θ_d, θ̇ − θ̇_d].
    poles : numpy.ndarray, complex, shape (2,)
        Closed-loop poles: continuous eig(A − BK) [1/s] for ``kind="continuous"``;
        discrete eig(A_d − B_d K) (z-plane) for ``"discrete"`` and ``"given"``.
    Q, R : numpy.ndarray or None
        Weights (2x2, 1x1) of Eq. (28)/(30); None for a given gain.
    kind : {"continuous", "discrete", "given"}
        Which Riccati equation produced K (Eq. 30, or the sampled Eq. 28), or
        ``"given"`` for a gain taken as it is.
    sample_time_s : float
        Sample period T [s] the controller runs at (also used for the discrete design).
    u_op : float
        Operating torque u* = G cos θ* (+ c θ̇*) [N·m], the constant feed-forward.
    theta_op_rad : float
        Operating angle θ* [rad].
    plant : StateSpace
        The continuous linearisation of Eq. (27) at θ*.
    A_d, B_d : numpy.ndarray
        Its zero-order-hold discretisation at ``sample_time_s``.
    P : numpy.ndarray or None
        The Riccati solution (None for a given gain).
    """

    K: np.ndarray
    poles: np.ndarray
    Q: np.ndarray | None
    R: np.ndarray | None
    kind: LQRKind
    sample_time_s: float
    u_op: float
    theta_op_rad: float
    plant: StateSpace
    A_d: np.ndarray
    B_d: np.ndarray
    P: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in LQR_KINDS:
            raise InvalidInputError("kind", self.kind, f"must be one of {LQR_KINDS}")
        k = np.asarray(self.K, dtype=float)
        if k.shape not in ((2,), (1, 2)) or not np.all(np.isfinite(k)):
            raise InvalidInputError("K", k.shape, "must be a finite gain of shape (1, 2) or (2,): "
                                    "[K_theta, K_theta_dot]")
        object.__setattr__(self, "K", _frozen(k.reshape(1, 2)))
        object.__setattr__(self, "sample_time_s", positive_scalar("sample_time_s", self.sample_time_s))
        for name in ("poles", "Q", "R", "A_d", "B_d", "P"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    # ------------------------------------------------------------------ self-checks
    @property
    def continuous_poles(self) -> np.ndarray:
        """eig(A − BK) [1/s]: the poles of the gain on the continuous plant (no sampling)."""
        return np.linalg.eigvals(self.plant.A - self.plant.B @ self.K)

    def sampled_poles(self, velocity: VelocityMeasurement = "exact") -> np.ndarray:
        """z-plane poles of the loop sampled at ``sample_time_s`` with a zero-order hold.

        ``velocity="exact"`` feeds back θ̇ itself (eig(A_d − B_d K)); ``"backward_difference"``
        feeds back (θ_k − θ_{k−1})/T as the paper's encoder loop does (one pole more).
        See :func:`~rss6_pin.controllers.base.sampled_loop_poles`.
        """
        return sampled_loop_poles(self.plant.A, self.plant.B, self.K[0], self.sample_time_s, velocity)

    @property
    def is_stable(self) -> bool:
        """Whether :attr:`poles` are stable: Re s < 0 (continuous) or |z| < 1 (discrete, given)."""
        if self.kind == "continuous":
            return bool(np.all(self.poles.real < 0.0))
        return bool(np.all(np.abs(self.poles) < 1.0))

    def riccati_residual(self) -> float:
        """max |entry| of the Riccati equation's left side at P (0 for an exact solution), relative to ‖Q‖.

        Continuous: AᵀP + PA − P B R⁻¹ Bᵀ P + Q (Eq. 30).  Discrete:
        A_dᵀ P A_d − P − A_dᵀ P B_d (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d + Q.  NaN for a given gain.
        """
        if self.P is None or self.Q is None or self.R is None:
            return float("nan")
        p, q, r = self.P, self.Q, self.R
        if self.kind == "continuous":
            a, b = self.plant.A, self.plant.B
            res = a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T @ p) + q
        else:
            a, b = self.A_d, self.B_d
            res = a.T @ p @ a - p - a.T @ p @ b @ np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a) + q
        return float(np.abs(res).max() / max(1.0, np.abs(q).max()))


def _plant(design: Design, theta_op_rad: float, motor_friction: bool, include_payload: bool):
    if not isinstance(design, Design):
        raise InvalidInputError("design", type(design).__name__, "must be a rss6_pin.Design")
    return linearize(design, theta_op_rad, 0.0, motor_friction=motor_friction, include_payload=include_payload)


def lqr_design(
    design: Design,
    Q: ArrayLike,
    R: ArrayLike,
    *,
    kind: Literal["continuous", "discrete"] = "discrete",
    sample_time_s: float = DEFAULT_SAMPLE_TIME_S,
    theta_op_rad: float = 0.0,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> LQRDesign:
    """LQR gain for the single-link model linearised at θ* (Eqs. 27-30).

    Parameters
    ----------
    design : Design
    Q : array_like, shape (2, 2)
        State weight on [Δθ [rad], Δθ̇ [rad/s]], symmetric positive semidefinite.
    R : float or array_like (1, 1)
        Input weight on Δτ [N·m], > 0.
    kind : {"continuous", "discrete"}
        Continuous Riccati equation (Eq. 30) or the sampled problem (Eq. 28) on the ZOH
        discretisation at ``sample_time_s`` (default).
    sample_time_s : float
        Sample period T [s] of the controller, default 1 ms.
    theta_op_rad : float
        Operating angle θ* [rad], default 0 (home).
    motor_friction, include_payload : bool
        Passed to :func:`rss6_pin.dynamics.single_link.linearize` (default: Eq. 13 as printed, c = c_d).

    Returns
    -------
    LQRDesign

    Raises
    ------
    InvalidInputError
        For malformed Q, R, T or kind, or when the Riccati equation has no stabilising
        solution for these weights (SciPy's error is chained).
    """
    q, r = _weights(Q, R)
    t = positive_scalar("sample_time_s", sample_time_s)
    if kind not in ("continuous", "discrete"):
        raise InvalidInputError("kind", kind, "must be 'continuous' or 'discrete'")
    plant, u_op = _plant(design, theta_op_rad, motor_friction, include_payload)
    a_d, b_d = _zoh(plant, t)
    try:
        if kind == "continuous":
            p = scipy.linalg.solve_continuous_are(plant.A, plant.B, q, r)
            k = np.linalg.solve(r, plant.B.T @ p)
            poles = np.linalg.eigvals(plant.A - plant.B @ k)
        else:
            p = scipy.linalg.solve_discrete_are(a_d, b_d, q, r)
            k = np.linalg.solve(r + b_d.T @ p @ b_d, b_d.T @ p @ a_d)
            poles = np.linalg.eigvals(a_d - b_d @ k)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise InvalidInputError("Q", q.tolist(), f"the {kind} Riccati equation has no stabilising solution "
                                f"with R = {r.item():g}: {exc}") from exc
    return LQRDesign(K=k, poles=poles, Q=q, R=r, kind=kind, sample_time_s=t, u_op=u_op,
                     theta_op_rad=float(theta_op_rad), plant=plant, A_d=a_d, B_d=b_d, P=p)


def paper_lqr_design(
    design: Design,
    sample_time_s: float = DEFAULT_SAMPLE_TIME_S,
    *,
    gain: ArrayLike = LQR_GAIN,
    theta_op_rad: float = 0.0,
    motor_friction: bool = False,
    include_payload: bool = False,
) -> LQRDesign:
    """The paper's gain K = [80, 27.5e-3] (§5) on the single-link plant at θ*, with its sampled poles.

    ``poles`` are eig(A_d − B_d K) at ``sample_time_s``.  Note: with Eq. (13) as printed
    (c = c_d = 0) the plant at home is the double integrator, and the paper's light
    derivative gain leaves the 1 ms sampled loop slightly unstable (|z| ≈ 1.004);
    with the motor friction K_v of Eq. (25) (``motor_friction=True``) it is stable
    (|z| ≈ 0.95).  ``is_stable`` says which.  The gain is also not the continuous
    LQR optimum for any diagonal Q ⪰ 0: that needs K_θ̇ ≥ √(2 I K_θ) − c.
    """
    t = positive_scalar("sample_time_s", sample_time_s)
    plant, u_op = _plant(design, theta_op_rad, motor_friction, include_payload)
    a_d, b_d = _zoh(plant, t)
    k = np.asarray(gain, dtype=float)
    if k.size != 2:
        raise InvalidInputError("K", k.shape, "must be a gain of shape (1, 2) or (2,): [K_theta, K_theta_dot]")
    poles = np.linalg.eigvals(a_d - b_d @ k.reshape(1, 2))
    result = LQRDesign(K=k, poles=poles, Q=None, R=None, kind="given", sample_time_s=t, u_op=u_op,
                       theta_op_rad=float(theta_op_rad), plant=plant, A_d=a_d, B_d=b_d)
    if not result.is_stable:
        logger.info("LQR gain %s is unstable on the sampled single-link plant at T = %g s: |z| = %s",
                       result.K.tolist(), t, np.round(np.abs(poles), 5).tolist())
    return result


# ----------------------------------------------------------------------------- controller
@dataclass(frozen=True)
class LQR:
    """Six SISO LQR loops: τ_i = u* − K [θ_i − θ_d,i, θ̇_i − θ̇_d,i] (Eq. 29 in tracking form).

    Parameters
    ----------
    gain_design : LQRDesign
        The gain, operating torque u* and sample time.
    name : str

    Examples
    --------
    >>> from rss6_pin import Design
    >>> lqr = LQR.paper(Design.paper())                      # K = [80, 27.5e-3]
    >>> tuned = LQR.from_weights(Design.paper(), Q=[[1e4, 0], [0, 1]], R=1.0)
    """

    gain_design: LQRDesign
    name: str = "LQR"

    def __post_init__(self) -> None:
        if not isinstance(self.gain_design, LQRDesign):
            raise InvalidInputError("gain_design", type(self.gain_design).__name__, "must be an LQRDesign")
        k_theta, k_rate = self.gain_design.K[0]  # as floats, once: the law runs every period
        object.__setattr__(self, "_law", (float(self.gain_design.u_op), float(k_theta), float(k_rate)))

    @property
    def sample_time_s(self) -> float:
        """Sample period T [s] (from the design)."""
        return self.gain_design.sample_time_s

    @classmethod
    def paper(cls, design: Design, sample_time_s: float = DEFAULT_SAMPLE_TIME_S, **kwargs) -> LQR:
        """The paper's preset K = [80, 27.5e-3]; keyword arguments go to :func:`paper_lqr_design`."""
        return cls(paper_lqr_design(design, sample_time_s, **kwargs), name="LQR (paper)")

    @classmethod
    def from_weights(cls, design: Design, Q: ArrayLike, R: ArrayLike, **kwargs) -> LQR:
        """Riccati gain for Q, R; keyword arguments (kind, sample_time_s, ...) go to :func:`lqr_design`."""
        return cls(lqr_design(design, Q, R, **kwargs))

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    @property
    def linear_law(self) -> np.ndarray:
        """[τ₀, K_θ, K_ω] (3, 6): the law as τ = τ₀ − K_θ (θ − θ_d) − K_ω (θ̇ − θ̇_d), static (see
        :mod:`rss6_pin.sim.control`: the simulator then runs the whole loop compiled)."""
        return np.repeat(np.array(self._law)[:, None], 6, axis=1)

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        """τ = u* − K_θ (θ − θ_d) − K_θ̇ (θ̇ − θ̇_d) [N·m], shape (6,)."""
        u_op, k_theta, k_rate = self._law
        return u_op - k_theta * (measurement.theta_rad - reference.theta_rad) - k_rate * (
            measurement.theta_dot - reference.theta_dot)
