"""What the paper's controllers share: argument checks, a minimal :class:`PD` and the sampled-loop check.

The protocol they implement (:class:`~rss6_pin.sim.control.Measurement`,
:class:`~rss6_pin.sim.control.JointReference`, :class:`~rss6_pin.sim.control.Controller`) is in the
core, :mod:`rss6_pin.sim.control`, because the simulator calls it.  :class:`PD` is the smallest useful
example; :mod:`.lqr` and :mod:`.smc` hold the
paper's two controllers.  :func:`sampled_loop_poles` is the linear check they
share: the poles of a PD-like law on a two-state plant, sampled with a
zero-order hold, with the rate measured exactly or by backward difference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import cont2discrete

from rss6_pin.checks import finite_number, vector
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import ASSUMED_SAMPLE_TIME_S, LEGS
from rss6_pin.sim.control import JointReference, Measurement

VelocityMeasurement = Literal["exact", "backward_difference"]


# ------------------------------------------------------------------------ validation helpers
def per_joint(field: str, value: ArrayLike, *, positive: bool = False, non_negative: bool = False) -> np.ndarray:
    """A scalar or six values as a read-only (6,) array, checked finite (and > 0 or >= 0)."""
    return vector(field, value, LEGS, broadcast=True, positive=positive, non_negative=non_negative)


def positive_scalar(field: str, value: float) -> float:
    """``value`` as a finite float > 0, else :class:`InvalidInputError` naming ``field``."""
    return finite_number(field, value, positive=True)


# --------------------------------------------------------------------------- a minimal example
@dataclass(frozen=True)
class PD:
    """Joint PD with constant feed-forward: τ = τ_ff − K_p (θ − θ_d) − K_d (θ̇ − θ̇_d).

    A third controller written against the protocol in a few lines (six independent
    loops, vectorised).  With ``feedforward_nm`` set to the holding torque at home
    (e.g. :func:`rss6_pin.dynamics.single_link.operating_torque` at θ* = 0) it is the LQR law
    of :mod:`.lqr` with hand-picked gains.

    Parameters
    ----------
    kp_nm_per_rad : float or array_like (6,)
        Proportional gain K_p [N·m/rad], > 0.
    kd_nms_per_rad : float or array_like (6,)
        Derivative gain K_d [N·m·s/rad], >= 0.
    feedforward_nm : float or array_like (6,)
        Constant torque τ_ff [N·m] (gravity hold), default 0.
    sample_time_s : float
        Sample period T [s], default 1 ms.
    name : str

    Raises
    ------
    InvalidInputError
        Naming the field, for a wrong length, a non-finite value or a wrong sign.
    """

    kp_nm_per_rad: np.ndarray
    kd_nms_per_rad: np.ndarray
    feedforward_nm: np.ndarray = 0.0
    sample_time_s: float = ASSUMED_SAMPLE_TIME_S
    name: str = "PD"

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp_nm_per_rad", per_joint("kp_nm_per_rad", self.kp_nm_per_rad, positive=True))
        object.__setattr__(self, "kd_nms_per_rad",
                           per_joint("kd_nms_per_rad", self.kd_nms_per_rad, non_negative=True))
        object.__setattr__(self, "feedforward_nm", per_joint("feedforward_nm", self.feedforward_nm))
        object.__setattr__(self, "sample_time_s", positive_scalar("sample_time_s", self.sample_time_s))

    def reset(self) -> None:
        """Nothing to forget: the law is static."""

    @property
    def linear_law(self) -> np.ndarray:
        """[τ_ff, K_p, K_d] (3, 6): the law as τ = τ₀ − K_θ (θ − θ_d) − K_ω (θ̇ − θ̇_d), static (see
        :mod:`rss6_pin.sim.control`: the simulator then runs the whole loop compiled)."""
        return np.array([self.feedforward_nm, self.kp_nm_per_rad, self.kd_nms_per_rad])

    def __call__(self, measurement: Measurement, reference: JointReference) -> np.ndarray:
        """τ = τ_ff − K_p (θ − θ_d) − K_d (θ̇ − θ̇_d) [N·m], shape (6,)."""
        error = measurement.theta_rad - reference.theta_rad
        error_rate = measurement.theta_dot - reference.theta_dot
        return self.feedforward_nm - self.kp_nm_per_rad * error - self.kd_nms_per_rad * error_rate


# ---------------------------------------------------------------------- linear sampled-loop check
def sampled_loop_poles(
    a: ArrayLike,
    b: ArrayLike,
    gain: ArrayLike,
    sample_time_s: float,
    velocity: VelocityMeasurement = "backward_difference",
) -> np.ndarray:
    """Closed-loop poles z of u_k = −K [x_k, v̂_k] on ẋ = A x + B u, sampled with a zero-order hold.

    The plant state is x = [position, rate] (as Eq. 27's Δx = [Δθ, Δθ̇]); (A_d, B_d) is
    its exact ZOH discretisation at T.  The rate fed back is

    - ``"exact"``: v̂_k = rate_k; the poles are eig(A_d − B_d K) (2 poles);
    - ``"backward_difference"``: v̂_k = (position_k − position_{k−1}) / T, as the
      paper's encoder loop (§5); the state is augmented with position_{k−1}
      (3 poles).

    The sampled loop is stable when every |z| < 1.

    Parameters
    ----------
    a : array_like, shape (2, 2)
    b : array_like, shape (2, 1) or (2,)
    gain : array_like, shape (..., 2)
        Gains K = [K_θ [N·m/rad], K_θ̇ [N·m·s/rad]]; a stack of gains (one per joint,
        say) is handled at once.
    sample_time_s : float
    velocity : {"exact", "backward_difference"}

    Returns
    -------
    numpy.ndarray, complex, shape (..., 2) for "exact" or (..., 3) for "backward_difference"
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != (2, 2):
        raise InvalidInputError("a", a.shape, "must have shape (2, 2)")
    if b.size != 2:
        raise InvalidInputError("b", b.shape, "must have shape (2, 1) or (2,)")
    k = np.asarray(gain, dtype=float)
    if k.ndim == 0 or k.shape[-1] != 2 or not np.all(np.isfinite(k)):
        raise InvalidInputError("gain", k.shape, "must be finite with shape (..., 2)")
    t = positive_scalar("sample_time_s", sample_time_s)
    if velocity not in ("exact", "backward_difference"):
        raise InvalidInputError("velocity", velocity, "must be 'exact' or 'backward_difference'")
    a_d, b_d, *_ = cont2discrete((a, b.reshape(2, 1), np.eye(2), np.zeros((2, 1))), t, method="zoh")
    b_d = b_d[:, 0]
    k_pos, k_rate = k[..., 0, None], k[..., 1, None]
    if velocity == "exact":
        closed = a_d - b_d[:, None] * k[..., None, :]
        return np.linalg.eigvals(closed)
    z = np.zeros((*k.shape[:-1], 3, 3))
    z[..., :2, :2] = a_d
    z[..., :2, 0] -= b_d * (k_pos + k_rate / t)
    z[..., :2, 2] = b_d * k_rate / t
    z[..., 2, 0] = 1.0
    return np.linalg.eigvals(z)


def rigid_joint(inertia_kg_m2: float, damping_nms_per_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of one joint I θ̈ = τ − c θ̇ with state [θ, θ̇], for :func:`sampled_loop_poles`."""
    inertia = positive_scalar("inertia_kg_m2", inertia_kg_m2)
    c = float(damping_nms_per_rad)
    return np.array([[0.0, 1.0], [0.0, -c / inertia]]), np.array([[0.0], [1.0 / inertia]])
