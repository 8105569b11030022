"""Tests of rss6_pin.dynamics.single_link: Eqs. (12)-(13) and the linearisation of Eq. (27)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rss6_pin import Design, InvalidInputError
from rss6_pin.dynamics.single_link import (
    StateSpace,
    equivalent_mass,
    gravity_torque,
    linearize,
    operating_torque,
    single_link_dynamics,
    single_link_inertia,
    single_link_torque,
)

PAPER = Design.paper()
DAMPED = dataclasses.replace(PAPER, link_damping=0.013)


def _linearize_numeric(design: Design, theta_op_rad: float, theta_dot_op: float = 0.0, *,
                       motor_friction: bool = False) -> tuple[StateSpace, float]:
    """Central-difference linearisation of :func:`single_link_dynamics`, the reference :func:`linearize` is checked on.

    Each variable v is perturbed by h = ε^(1/3) · max(1, |v|) ≈ 6e-6 · max(1, |v|), which balances the O(h²)
    truncation error against the O(ε/h) rounding error of a central difference.
    """
    kw = {"motor_friction": motor_friction}
    rel = float(np.finfo(float).eps ** (1.0 / 3.0))
    u_op = operating_torque(design, theta_op_rad, theta_dot_op, **kw)
    x0 = np.array([theta_op_rad, theta_dot_op], dtype=float)
    a = np.zeros((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h = rel * max(1.0, abs(x0[j]))
        a[:, j] = (single_link_dynamics(design, x0 + e, u_op, **kw)
                   - single_link_dynamics(design, x0 - e, u_op, **kw)) / (2.0 * h)
    hu = rel * max(1.0, abs(u_op))
    b = (single_link_dynamics(design, x0, u_op + hu, **kw)
         - single_link_dynamics(design, x0, u_op - hu, **kw)) / (2.0 * hu)
    return StateSpace(A=a, B=b[:, None], C=[[1.0, 0.0]], D=[[0.0]]), u_op


def _eq13_terms(d: Design, payload: bool = False) -> tuple[float, float]:
    """Inertia and gravity amplitude of Eq. (13), written out from the Design fields."""
    m_eq = d.m_l2 + d.m_p / 6 + (d.payload_mass / 6 if payload else 0.0)
    inertia = d.m_l1 * d.l1**2 / 3 + m_eq * d.l1**2 + d.rotor_inertia
    grav = d.l1 * d.gravity_mps2 * (d.m_l1 / 2 + m_eq)
    return inertia, grav


# ------------------------------------------------------------ Eqs. 12-13
def test_equivalent_mass() -> None:
    assert equivalent_mass(PAPER) == pytest.approx(PAPER.m_l2 + PAPER.m_p / 6, rel=1e-15)
    loaded = dataclasses.replace(PAPER, payload_mass=0.2)
    assert equivalent_mass(loaded) == pytest.approx(PAPER.m_l2 + PAPER.m_p / 6, rel=1e-15)
    assert equivalent_mass(loaded, include_payload=True) == pytest.approx(
        PAPER.m_l2 + (PAPER.m_p + 0.2) / 6, rel=1e-15)
    assert single_link_inertia(loaded, include_payload=True) > single_link_inertia(loaded)


@pytest.mark.parametrize("design", [PAPER, DAMPED], ids=["c_d = 0", "c_d = 0.013"])
def test_eq13_at_zero_and_ninety_degrees(design: Design) -> None:
    inertia, grav = _eq13_terms(design)
    assert single_link_inertia(design) == pytest.approx(inertia, rel=1e-14)
    thd, thdd = 0.7, -1.3
    # θ = 0: link horizontal, the full gravity moment
    tau0 = single_link_torque(design, 0.0, thd, thdd)
    assert float(tau0) == pytest.approx(inertia * thdd + design.link_damping * thd + grav, rel=1e-14)
    # θ = 90°: link up, no gravity moment
    tau90 = single_link_torque(design, math.pi / 2, thd, thdd)
    assert float(tau90) == pytest.approx(inertia * thdd + design.link_damping * thd, rel=1e-12, abs=1e-15)
    assert float(single_link_torque(design, math.pi / 2, 0.0, 0.0)) == pytest.approx(0.0, abs=1e-15)
    assert float(single_link_torque(design, 0.0, 0.0, 0.0)) == pytest.approx(grav, rel=1e-14)


def test_motor_friction_adds_k_v() -> None:
    thd = 2.5
    base = single_link_torque(DAMPED, 0.4, thd, 0.1)
    with_kv = single_link_torque(DAMPED, 0.4, thd, 0.1, motor_friction=True)
    assert float(with_kv - base) == pytest.approx(DAMPED.viscous_friction * thd, rel=1e-12)


def test_payload_option() -> None:
    loaded = dataclasses.replace(PAPER, payload_mass=0.2)
    inertia, grav = _eq13_terms(loaded, payload=True)
    tau = single_link_torque(loaded, 0.3, 0.0, 2.0, include_payload=True)
    assert float(tau) == pytest.approx(inertia * 2.0 + grav * math.cos(0.3), rel=1e-14)


def test_vectorised_and_inverse_of_dynamics() -> None:
    rng = np.random.default_rng(11)
    th = rng.uniform(-math.pi, math.pi, (4, 5))
    thd = rng.uniform(-5, 5, (4, 5))
    thdd = rng.uniform(-50, 50, (4, 5))
    for friction in (False, True):
        tau = single_link_torque(DAMPED, th, thd, thdd, motor_friction=friction)
        assert tau.shape == (4, 5)
        xdot = single_link_dynamics(DAMPED, np.stack([th, thd], axis=-1), tau, motor_friction=friction)
        np.testing.assert_allclose(xdot[..., 0], thd, rtol=0, atol=0)
        np.testing.assert_allclose(xdot[..., 1], thdd, rtol=1e-12, atol=1e-12)
    # broadcasting of a scalar θ̈ over arrays of θ
    np.testing.assert_allclose(single_link_torque(PAPER, th, 0.0, 0.0), gravity_torque(PAPER, th), rtol=1e-15)


# ----------------------------------------------------------- linearisation
def _central_difference(design: Design, x0: np.ndarray, u0: float, friction: bool) -> tuple[np.ndarray, ...]:
    def f(x: np.ndarray, u: float) -> np.ndarray:
        return single_link_dynamics(design, x, u, motor_friction=friction)

    h = 1e-5
    a = np.column_stack([(f(x0 + h * e, u0) - f(x0 - h * e, u0)) / (2 * h) for e in np.eye(2)])
    b = (f(x0, u0 + h) - f(x0, u0 - h)) / (2 * h)
    return a, b[:, None]


@pytest.mark.parametrize("friction", [False, True])
def test_linearisation_matches_central_differences(friction: bool) -> None:
    # f is linear in θ̇ and u, so those columns differ only by rounding; in θ the truncation
    # error of a central difference is h²/6·|∂³f/∂θ³| ≤ h²/6·G/I ≈ 2e-9 (h = 1e-5, G/I ≈ 1.2e2 s⁻²)
    # and the rounding error is ≈ ε·(|u| + G + c|θ̇|)/(I h) ≈ 1e-8, against entries of order
    # G/I ≈ 1.2e2 and 1/I ≈ 5.9e2: an absolute tolerance of 1e-6 (≈ 1e-8 relative) has two
    # orders of margin and would still catch any wrong term.
    rng = np.random.default_rng(12)
    for _ in range(20):
        th, thd = rng.uniform(-math.pi, math.pi), rng.uniform(-5.0, 5.0)
        ss, u_op = linearize(DAMPED, th, thd, motor_friction=friction)
        a_fd, b_fd = _central_difference(DAMPED, np.array([th, thd]), u_op, friction)
        np.testing.assert_allclose(ss.A, a_fd, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ss.B, b_fd, rtol=0, atol=1e-6)
        ss_num, u_num = _linearize_numeric(DAMPED, th, thd, motor_friction=friction)
        assert u_num == u_op
        np.testing.assert_allclose(ss_num.A, ss.A, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ss_num.B, ss.B, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(ss.C, [[1.0, 0.0]])
        np.testing.assert_array_equal(ss.D, [[0.0]])


@pytest.mark.parametrize("theta_op", [-1.2, 0.0, 0.5, math.pi / 2])
def test_operating_torque_is_gravity_feed_forward(theta_op: float) -> None:
    inertia, grav = _eq13_terms(PAPER)
    ss, u_op = linearize(PAPER, theta_op)
    assert u_op == pytest.approx(grav * math.cos(theta_op), rel=1e-14, abs=1e-16)
    assert u_op == pytest.approx(float(gravity_torque(PAPER, theta_op)), rel=1e-14, abs=1e-16)
    # x* is an equilibrium under u*
    np.testing.assert_allclose(single_link_dynamics(PAPER, [theta_op, 0.0], u_op), [0.0, 0.0], atol=1e-12)
    assert ss.A[1, 0] == pytest.approx(grav * math.sin(theta_op) / inertia, rel=1e-14, abs=1e-14)
    assert ss.B[1, 0] == pytest.approx(1 / inertia, rel=1e-14)


def test_operating_torque_with_speed_cancels_damping() -> None:
    u_op = operating_torque(DAMPED, 0.3, 2.0, motor_friction=True)
    _, grav = _eq13_terms(DAMPED)
    c = DAMPED.link_damping + DAMPED.viscous_friction
    assert u_op == pytest.approx(c * 2.0 + grav * math.cos(0.3), rel=1e-14)
    assert float(single_link_dynamics(DAMPED, [0.3, 2.0], u_op, motor_friction=True)[1]) == pytest.approx(
        0.0, abs=1e-12)


def test_linear_model_physics() -> None:
    # hanging (θ* = −90°): oscillates at √(G/I); upright (θ* = +90°): a real unstable pole √(G/I)
    inertia, grav = _eq13_terms(PAPER)
    w = math.sqrt(grav / inertia)
    down = np.linalg.eigvals(linearize(PAPER, -math.pi / 2)[0].A)
    np.testing.assert_allclose(np.sort(down.imag), [-w, w], rtol=1e-12)
    np.testing.assert_allclose(down.real, 0.0, atol=1e-12)
    up = np.linalg.eigvals(linearize(PAPER, math.pi / 2)[0].A)
    np.testing.assert_allclose(np.sort(up.real), [-w, w], rtol=1e-12)


def test_state_space_is_frozen() -> None:
    ss, _ = linearize(PAPER, 0.2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ss.A = np.eye(2)  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        ss.A[0, 0] = 1.0
    assert ss.A.shape == (2, 2) and ss.B.shape == (2, 1) and ss.C.shape == (1, 2) and ss.D.shape == (1, 1)


# ------------------------------------------------------------- bad input
def test_bad_inputs() -> None:
    cases = [
        (lambda: single_link_torque(PAPER, math.nan, 0.0, 0.0), "theta_rad"),
        (lambda: single_link_torque(PAPER, 0.0, [0.0, math.inf], 0.0), "theta_dot"),
        (lambda: single_link_torque(PAPER, 0.0, 0.0, "x"), "theta_ddot"),
        (lambda: single_link_dynamics(PAPER, [0.0, 0.0, 0.0], 0.0), "x"),
        (lambda: single_link_dynamics(PAPER, [0.0, 0.0], math.nan), "u"),
        (lambda: linearize(PAPER, [0.0, 1.0]), "theta_op_rad"),
        (lambda: linearize(PAPER, math.nan), "theta_op_rad"),
        (lambda: linearize(PAPER, 0.0, math.inf), "theta_dot_op"),
        (lambda: gravity_torque(PAPER, [math.nan]), "theta_rad"),
        (lambda: StateSpace(A=np.zeros((2, 3)), B=np.zeros((2, 1)), C=np.zeros((1, 2)), D=np.zeros((1, 1))),
         "A"),
        (lambda: StateSpace(A=np.zeros((2, 2)), B=np.zeros((3, 1)), C=np.zeros((1, 2)), D=np.zeros((1, 1))),
         "B"),
        (lambda: StateSpace(A=np.zeros((2, 2)), B=np.zeros((2, 1)), C=np.zeros((1, 3)), D=np.zeros((1, 1))),
         "C"),
        (lambda: StateSpace(A=np.zeros((2, 2)), B=np.zeros((2, 1)), C=np.zeros((1, 2)), D=np.zeros((2, 1))),
         "D"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidInputError) as info:
            call()
        assert info.value.field == field
