"""Tests of rss6_pin.controllers.lqr (§4.1, Eqs. 27-30) and of the controller protocol of controllers.base.

References: the closed-form Riccati solution of the single-link plant (derived below), the ZOH
discretisation by a block matrix exponential (one algorithm against another), the characteristic
polynomial of the closed loop, and closed-loop simulations of the linear and nonlinear plants.
"""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from rss6_pin import Design, InvalidInputError, home_pose
from rss6_pin import controllers as ctl
from rss6_pin.dynamics.single_link import (
    gravity_moment,
    operating_torque,
    single_link_damping,
    single_link_dynamics,
    single_link_inertia,
)
from rss6_pin.paper import LQR_GAIN

PAPER = Design.paper()
T_S = 1e-3
INERTIA = single_link_inertia(PAPER)          # ≈ 1.70e-3 kg·m²
G_MOMENT = gravity_moment(PAPER)              # ≈ 0.207 N·m
P_HOME, R_HOME = home_pose(PAPER)


def _closed_form_gain(q1: float, q2: float, r: float, theta_op: float, c: float, inertia: float,
                      g_moment: float) -> np.ndarray:
    """Continuous ctl.LQR gain of Eq. (27)'s plant A = [[0, 1], [a, −c/I]], B = [[0], [1/I]], a = G sin θ*/I.

    With P = [[p1, p2], [p2, p3]] the (1,1) and (2,2) entries of Eq. (30) read
    2 a p2 − p2²/(I² r) + q1 = 0 and 2 p2 − 2 c p3 / I − p3²/(I² r) + q2 = 0, and K = [p2, p3]/(I r):
    K_θ = G sin θ* + √((G sin θ*)² + q1/r),  K_θ̇ = −c + √(c² + q2/r + 2 I K_θ).
    At θ* = 0, c = 0 (the double integrator) K = [√(q1/r), √(q2/r + 2 I √(q1/r))].
    """
    gs = g_moment * math.sin(theta_op)
    k_theta = gs + math.sqrt(gs**2 + q1 / r)
    k_rate = -c + math.sqrt(c**2 + q2 / r + 2.0 * inertia * k_theta)
    return np.array([[k_theta, k_rate]])


def _zoh_by_expm(a: np.ndarray, b: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH discretisation from expm([[A, B], [0, 0]] T) (Van Loan), independent of scipy.signal."""
    block = np.zeros((3, 3))
    block[:2, :2] = a
    block[:2, 2:] = b
    e = scipy.linalg.expm(block * t)
    return e[:2, :2], e[:2, 2:]


# ------------------------------------------------------------------- closed forms (Eq. 30)
def test_double_integrator_closed_form() -> None:
    q1, q2, r = 1.0e4, 1.0, 1.0
    result = ctl.lqr_design(PAPER, np.diag([q1, q2]), r, kind="continuous")
    k1 = math.sqrt(q1 / r)
    expected = np.array([[k1, math.sqrt(q2 / r + 2.0 * INERTIA * k1)]])
    # CARE solved by a Schur method: ~1e-12 relative; 1e-9 leaves room for conditioning.
    np.testing.assert_allclose(result.K, expected, rtol=1e-9)
    assert result.riccati_residual() < 1e-9
    assert result.is_stable and np.all(result.poles.real < 0)


@settings(max_examples=40, deadline=None)
@given(
    q1=st.floats(1e-2, 1e6), q2=st.floats(0.0, 1e2), r=st.floats(1e-3, 1e2),
    theta_op=st.floats(-0.6, 0.6), c=st.floats(0.0, 0.5),
)
def test_continuous_gain_matches_closed_form(q1, q2, r, theta_op, c) -> None:
    design = dataclasses.replace(PAPER, link_damping=c)
    result = ctl.lqr_design(design, np.diag([q1, q2]), r, kind="continuous", theta_op_rad=theta_op)
    expected = _closed_form_gain(q1, q2, r, theta_op, c, INERTIA, G_MOMENT)
    # The weights span 8 decades, so the Riccati solution's conditioning varies: 1e-6 relative.
    np.testing.assert_allclose(result.K, expected, rtol=1e-6)
    # Poles are the roots of I s² + (c + K_θ̇) s + (K_θ − G sin θ*) = 0.
    roots = np.roots([INERTIA, c + expected[0, 1], expected[0, 0] - G_MOMENT * math.sin(theta_op)])
    np.testing.assert_allclose(np.sort_complex(result.poles), np.sort_complex(roots), rtol=1e-5)
    assert result.is_stable


@pytest.mark.parametrize("theta_op", [0.0, 0.3])
def test_discrete_design_checks_itself(theta_op: float) -> None:
    q, r = np.diag([1e4, 1.0]), 1.0
    result = ctl.lqr_design(PAPER, q, r, kind="discrete", sample_time_s=T_S, theta_op_rad=theta_op)
    assert result.kind == "discrete" and result.sample_time_s == T_S
    assert result.riccati_residual() < 1e-9
    a_d, b_d = _zoh_by_expm(result.plant.A, result.plant.B, T_S)
    # ZOH by scipy.signal vs. by the block exponential: both ~1e-15 relative.
    np.testing.assert_allclose(result.A_d, a_d, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(result.B_d, b_d, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.sort_complex(result.poles),
                               np.sort_complex(np.linalg.eigvals(a_d - b_d @ result.K)), rtol=1e-10)
    assert result.is_stable and np.all(np.abs(result.poles) < 1)
    assert result.u_op == pytest.approx(operating_torque(PAPER, theta_op), rel=1e-15)


def test_discrete_gain_converges_to_continuous() -> None:
    q, r = np.diag([1e4, 1.0]), 1.0
    continuous = ctl.lqr_design(PAPER, q, r, kind="continuous").K
    steps = [1e-3, 1e-4, 1e-5, 1e-6]
    errors = [np.abs(ctl.lqr_design(PAPER, q, r, sample_time_s=t).K - continuous).max() / np.abs(continuous).max()
              for t in steps]
    assert all(e2 < e1 for e1, e2 in itertools.pairwise(errors))
    # The gap is about T·|fast pole| ≈ 0.3 T·1e3/s: 3e-4 at T = 1 µs.
    assert errors[-1] < 1e-3
    # First order in T: each decade of T gains about a decade of accuracy.
    for e1, e2 in itertools.pairwise(errors):
        assert 5.0 < e1 / e2 < 20.0


# ----------------------------------------------------------------------- the paper's preset
def test_paper_preset_poles() -> None:
    paper = ctl.paper_lqr_design(PAPER, T_S)
    np.testing.assert_array_equal(paper.K, [list(LQR_GAIN)])
    assert paper.kind == "given" and paper.Q is None and math.isnan(paper.riccati_residual())
    k1, k2 = LQR_GAIN
    # continuous: I s² + K_θ̇ s + K_θ = 0, lightly damped (ζ ≈ 0.04), stable
    np.testing.assert_allclose(np.sort_complex(paper.continuous_poles),
                               np.sort_complex(np.roots([INERTIA, k2, k1])), rtol=1e-10)
    assert np.all(paper.continuous_poles.real < 0)
    # sampled at 1 ms without friction (Eq. 13 as printed): the ZOH lag makes it unstable
    a_d, b_d = _zoh_by_expm(paper.plant.A, paper.plant.B, T_S)
    np.testing.assert_allclose(np.abs(paper.poles), np.abs(np.linalg.eigvals(a_d - b_d @ paper.K)), rtol=1e-10)
    assert np.abs(paper.poles).max() == pytest.approx(1.0037, abs=1e-4)
    assert not paper.is_stable
    # with the motor friction K_v of Eq. (25) it is stable
    damped = ctl.paper_lqr_design(PAPER, T_S, motor_friction=True)
    assert damped.is_stable and np.abs(damped.poles).max() == pytest.approx(0.9525, abs=1e-4)
    # not a continuous ctl.LQR optimum for any diagonal Q ⪰ 0: that needs K_θ̇ ≥ √(2 I K_θ) − c
    c = single_link_damping(PAPER, motor_friction=True)
    assert k2 < math.sqrt(2.0 * INERTIA * k1) - c


def test_paper_preset_sampled_poles_with_backward_difference() -> None:
    damped = ctl.paper_lqr_design(PAPER, T_S, motor_friction=True)
    exact = damped.sampled_poles("exact")
    bd = damped.sampled_poles("backward_difference")
    np.testing.assert_allclose(np.sort_complex(exact), np.sort_complex(damped.poles), rtol=1e-12)
    assert bd.shape == (3,) and np.abs(bd).max() < 1.0


# ---------------------------------------------------------------------- closed-loop simulations
def _run_linear(design: ctl.LQRDesign, x0: np.ndarray, steps: int) -> np.ndarray:
    """Discrete closed loop x_{k+1} = A_d x_k + B_d (u_k − u*) for six joints at once; x is the error."""
    controller = ctl.LQR(design)
    x = np.array(x0, dtype=float)  # (6, 2): [θ − θ_d, θ̇ − θ̇_d], θ_d = 0
    reference = ctl.JointReference.at_rest(np.zeros(6), P_HOME, R_HOME)
    history = [x.copy()]
    for k in range(steps):
        tau = controller(ctl.Measurement(k * design.sample_time_s, x[:, 0], x[:, 1]), reference)
        x = x @ design.A_d.T + (tau - design.u_op)[:, None] * design.B_d[:, 0]
        history.append(x.copy())
    return np.array(history)


def test_lqr_converges_on_the_linear_plant() -> None:
    design = ctl.lqr_design(PAPER, np.diag([1e4, 1.0]), 1.0, sample_time_s=T_S)
    rng = np.random.default_rng(3)
    x0 = np.column_stack([rng.uniform(-0.1, 0.1, 6), rng.uniform(-1.0, 1.0, 6)])
    history = _run_linear(design, x0, 300)
    # the controller object in the loop reproduces (A_d − B_d K)^k x0, the loop its poles describe
    closed = np.linalg.matrix_power(design.A_d - design.B_d @ design.K, 300)
    np.testing.assert_allclose(history[-1], x0 @ closed.T, rtol=1e-6, atol=1e-15)
    assert np.abs(history[-1]).max() < 1e-6 * np.abs(x0).max()


def test_paper_gain_on_the_linear_plant_matches_its_poles() -> None:
    x0 = np.column_stack([np.full(6, 0.01), np.zeros(6)])
    unstable = _run_linear(ctl.paper_lqr_design(PAPER, T_S), x0, 2000)
    stable = _run_linear(ctl.paper_lqr_design(PAPER, T_S, motor_friction=True), x0, 2000)
    # |z| = 1.0037: the envelope grows ~ |z|^k; over the last 1000 samples by ~1.0037^1000 ≈ 39
    growth = np.abs(unstable[1000:, :, 0]).max() / np.abs(unstable[:1000, :, 0]).max()
    assert 10.0 < growth < 100.0
    assert np.abs(stable[-1]).max() < 1e-6


def test_lqr_on_the_nonlinear_single_link_plant() -> None:
    """RK4 of Eq. (13) per joint under the sampled ctl.LQR law with u* feed-forward: q̃ → 0 at θ_d = 0."""
    design = ctl.lqr_design(PAPER, np.diag([1e4, 1.0]), 1.0, sample_time_s=T_S)
    controller = ctl.LQR(design)
    reference = ctl.JointReference.at_rest(np.zeros(6), P_HOME, R_HOME)
    x = np.column_stack([np.linspace(-0.2, 0.2, 6), np.zeros(6)])
    h = T_S / 4
    for k in range(400):
        tau = controller(ctl.Measurement(k * T_S, x[:, 0], x[:, 1]), reference)
        for _ in range(4):  # RK4 substeps with the torque held (ZOH)
            k1 = single_link_dynamics(PAPER, x, tau)
            k2 = single_link_dynamics(PAPER, x + h / 2 * k1, tau)
            k3 = single_link_dynamics(PAPER, x + h / 2 * k2, tau)
            k4 = single_link_dynamics(PAPER, x + h * k3, tau)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    # u* = G cos 0 is the exact holding torque at θ_d = 0, so the error goes to zero (no offset).
    assert np.abs(x).max() < 1e-6


def test_lqr_law_is_the_tracking_form() -> None:
    design = ctl.lqr_design(PAPER, np.diag([1e4, 1.0]), 1.0)
    controller = ctl.LQR(design)
    rng = np.random.default_rng(7)
    theta, rate = rng.normal(size=6), rng.normal(size=6)
    ref = ctl.JointReference(rng.normal(size=6), rng.normal(size=6), rng.normal(size=6), P_HOME, R_HOME)
    tau = controller(ctl.Measurement(0.0, theta, rate), ref)
    expected = design.u_op - design.K[0, 0] * (theta - ref.theta_rad) - design.K[0, 1] * (rate - ref.theta_dot)
    np.testing.assert_allclose(tau, expected, rtol=1e-14)
    assert tau.shape == (6,) and isinstance(controller, ctl.Controller)
    assert controller.sample_time_s == T_S
    assert ctl.LQR.paper(PAPER).gain_design.K[0, 0] == 80.0


# --------------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"Q": np.eye(3)}, "Q"),
        ({"Q": [[1.0, 2.0], [0.0, 1.0]]}, "Q"),
        ({"Q": np.diag([-1.0, 1.0])}, "Q"),
        ({"R": 0.0}, "R"),
        ({"R": [1.0, 2.0]}, "R"),
        ({"sample_time_s": 0.0}, "sample_time_s"),
        ({"kind": "bilinear"}, "kind"),
    ],
)
def test_lqr_design_rejects_bad_input(kwargs: dict, field: str) -> None:
    args = {"Q": np.eye(2), "R": 1.0, **kwargs}
    with pytest.raises(InvalidInputError) as info:
        ctl.lqr_design(PAPER, **args)
    assert info.value.field == field


def test_bad_gain_shape_names_k() -> None:
    with pytest.raises(InvalidInputError) as info:
        ctl.paper_lqr_design(PAPER, gain=[80.0, 0.0275, 1.0])
    assert info.value.field == "K"
    good = ctl.paper_lqr_design(PAPER)
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(good, K=np.ones((2, 2)))
    assert info.value.field == "K"


# -------------------------------------------------------------------------- protocol and ctl.PD
def test_pd_example_follows_the_protocol_and_converges() -> None:
    hold = operating_torque(PAPER, 0.0)
    pd = ctl.PD(kp_nm_per_rad=40.0, kd_nms_per_rad=0.5, feedforward_nm=hold)
    assert isinstance(pd, ctl.Controller) and pd.name == "PD" and pd.sample_time_s == T_S
    pd.reset()
    # the sampled loop on the frictionless single joint is stable (backward-difference rate too)
    a, b = ctl.rigid_joint(INERTIA)
    assert np.abs(ctl.sampled_loop_poles(a, b, [40.0, 0.5], T_S)).max() < 1.0
    design = dataclasses.replace(ctl.paper_lqr_design(PAPER), K=np.array([[40.0, 0.5]]))
    reference = ctl.JointReference.at_rest(np.zeros(6), P_HOME, R_HOME)
    x = np.column_stack([np.full(6, 0.05), np.zeros(6)])
    for k in range(500):
        tau = pd(ctl.Measurement(k * T_S, x[:, 0], x[:, 1]), reference)
        x = x @ design.A_d.T + (tau - hold)[:, None] * design.B_d[:, 0]
    assert np.abs(x).max() < 1e-6
    with pytest.raises(InvalidInputError) as info:
        ctl.PD(kp_nm_per_rad=[1.0, 2.0], kd_nms_per_rad=0.1)
    assert info.value.field == "kp_nm_per_rad"
    with pytest.raises(InvalidInputError) as info:
        ctl.PD(kp_nm_per_rad=1.0, kd_nms_per_rad=-0.1)
    assert info.value.field == "kd_nms_per_rad"


def test_sampled_loop_poles_against_the_characteristic_polynomial() -> None:
    """Backward difference on I θ̈ = u: z³ − ... from the difference equation, vs. the augmented matrix."""
    a, b = ctl.rigid_joint(INERTIA)
    kp, kd = 40.0, 0.5
    a_d, b_d = _zoh_by_expm(a, b, T_S)
    exact = ctl.sampled_loop_poles(a, b, [kp, kd], T_S, "exact")
    np.testing.assert_allclose(np.sort_complex(exact), np.sort_complex(np.linalg.eigvals(a_d - b_d @ [[kp, kd]])),
                               rtol=1e-12)
    # For the double integrator, θ(z)/u(z) = (T²/2I)(z + 1)/(z − 1)²; with u = −(kp + kd (1 − z⁻¹)/T) θ:
    # z (z − 1)² + (T²/2I)(z + 1)(kp z + kd (z − 1)/T) = 0.
    g = T_S**2 / (2 * INERTIA)
    poly = np.polyadd(np.polymul([1.0, 0.0], [1.0, -2.0, 1.0]),
                      g * np.polymul([1.0, 1.0], [kp + kd / T_S, -kd / T_S]))
    bd = ctl.sampled_loop_poles(a, b, [kp, kd], T_S, "backward_difference")
    np.testing.assert_allclose(np.sort_complex(bd), np.sort_complex(np.roots(poly)), rtol=1e-9, atol=1e-12)
    stacked = ctl.sampled_loop_poles(a, b, np.array([[kp, kd]] * 6), T_S)
    assert stacked.shape == (6, 3)


@pytest.mark.parametrize(("field", "value"), [("theta_rad", np.zeros(5)), ("theta_dot", [np.nan] * 6)])
def test_measurement_validates(field: str, value) -> None:
    args = {"time_s": 0.0, "theta_rad": np.zeros(6), "theta_dot": np.zeros(6), field: value}
    with pytest.raises(InvalidInputError) as info:
        ctl.Measurement(**args)
    assert info.value.field == field


def test_reference_validates() -> None:
    with pytest.raises(InvalidInputError) as info:
        ctl.JointReference(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(2), R_HOME)
    assert info.value.field == "position"
    ref = ctl.JointReference.at_rest(np.ones(6), P_HOME, R_HOME)
    assert not ref.theta_rad.flags.writeable and np.all(ref.theta_ddot == 0)


def test_public_api_is_documented() -> None:
    """Every exported name has a docstring; the presets refuse unknown keyword arguments."""
    for name in ctl.__all__:
        obj = getattr(ctl, name)
        if inspect.isclass(obj) or inspect.isfunction(obj):
            assert inspect.getdoc(obj), name
    with pytest.raises(TypeError):
        ctl.LQR.paper(PAPER, no_such_option=1)
    with pytest.raises(TypeError):
        ctl.lqr_design(PAPER, np.eye(2), 1.0, no_such_option=1)
