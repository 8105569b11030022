"""Tests of rss6_pin.dynamics.motor: a-b and d-q stepper models (Eqs. 21-23), Park transform, drive."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from rss6_pin import Design, InvalidInputError
from rss6_pin.dynamics.motor import (
    DEFAULT_BANDWIDTH_HZ,
    DEFAULT_TORQUE_LIMIT_NM,
    Drive,
    MotorParameters,
    ab_current_derivatives,
    ab_torque,
    back_emf_ab,
    dq_current_derivatives,
    dq_torque,
    inverse_park,
    park,
)

PAPER = MotorParameters.from_design(Design.paper())
# A hypothetical K_m of a realistic magnitude: with the printed 0.000455 the
# back-EMF is ~1e-4 V and would hardly exercise the back-EMF terms.
STRONG = dataclasses.replace(PAPER, K_m=0.3)
BOTH = pytest.mark.parametrize("params", [PAPER, STRONG], ids=["K_m printed", "K_m 0.3"])


def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    i_ab = rng.uniform(-3.0, 3.0, (n, 2))
    u_ab = rng.uniform(-12.0, 12.0, (n, 2))
    theta = rng.uniform(-math.pi, math.pi, n)
    omega = rng.uniform(-20.0, 20.0, n)
    return i_ab, u_ab, theta, omega


# ------------------------------------------------------------- parameters
def test_from_design_and_describe() -> None:
    d = Design.paper()
    p = MotorParameters.from_design(d)
    assert (p.R, p.L, p.K_m, p.N, p.J_m, p.K_v) == (
        d.phase_resistance, d.phase_inductance, d.torque_constant, d.rotor_teeth,
        d.rotor_inertia, d.viscous_friction,
    )
    text = p.describe()
    assert "K_m = 0.000455 N·m/A" in text and "misprint" in text
    assert "user value" in STRONG.describe() and "K_m = 0.3" in STRONG.describe()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.R = 2.0  # type: ignore[misc]


# ------------------------------------------------------------------- Park
def test_park_inverse_is_identity() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 2))
    theta = rng.uniform(-10.0, 10.0, 200)
    np.testing.assert_allclose(inverse_park(park(x, theta, 50), theta, 50), x, atol=1e-13)
    np.testing.assert_allclose(park(inverse_park(x, theta, 50), theta, 50), x, atol=1e-13)
    # a rotation: norms are preserved
    np.testing.assert_allclose(np.linalg.norm(park(x, theta, 50), axis=-1), np.linalg.norm(x, axis=-1),
                               rtol=1e-13)


def test_park_broadcasts_a_scalar_angle() -> None:
    x = np.array([[1.0, 0.0], [0.0, 1.0]])
    out = park(x, math.pi / 2 / 50, 50)  # θ_e = 90°
    np.testing.assert_allclose(out, [[0.0, -1.0], [1.0, 0.0]], atol=1e-15)


@BOTH
def test_torque_equals_k_m_i_q(params: MotorParameters) -> None:
    rng = np.random.default_rng(2)
    i_ab, _, theta, _ = _random_states(rng, 300)
    i_dq = park(i_ab, theta, params.N)
    tau = ab_torque(params, i_ab, theta)
    np.testing.assert_allclose(tau, params.K_m * i_dq[:, 1], rtol=1e-12, atol=1e-15 * params.K_m)
    np.testing.assert_allclose(dq_torque(params, i_dq), tau, rtol=1e-12, atol=1e-15 * params.K_m)


# ------------------------------------------------------- a-b vs d-q models
def _dpark_dtheta_e(x_ab: np.ndarray, theta: np.ndarray, n: int) -> np.ndarray:
    """∂(P(θ_e) x)/∂θ_e for P = [[c, s], [−s, c]]."""
    c, s = np.cos(n * theta), np.sin(n * theta)
    return np.stack([-x_ab[:, 0] * s + x_ab[:, 1] * c, -x_ab[:, 0] * c - x_ab[:, 1] * s], axis=-1)


@BOTH
def test_instantaneous_derivatives_agree(params: MotorParameters) -> None:
    # d/dt (P i_ab) = P di_ab/dt + N ω ∂P/∂θ_e i_ab must equal the d-q model's di_dq/dt.
    rng = np.random.default_rng(3)
    i_ab, u_ab, theta, omega = _random_states(rng, 500)
    di_ab = ab_current_derivatives(params, i_ab, u_ab, theta, omega)
    rotation = params.N * omega[:, None] * _dpark_dtheta_e(i_ab, theta, params.N)
    expected = park(di_ab, theta, params.N) + rotation
    got = dq_current_derivatives(params, park(i_ab, theta, params.N), park(u_ab, theta, params.N), omega)
    # Terms are up to ~|u|/L ≈ 2e3 A/s and N ω |i| ≈ 3e3 A/s; agreement to 1e-12 of that scale
    # is rounding level (a few ulp of each term).
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * scale)


def test_printed_eq23_sign_does_not_match() -> None:
    # Documenting the correction: the printed U_q term "− L p ω i_d" gives di_q/dt larger by
    # 2 N ω i_d than the transformed a-b model.
    rng = np.random.default_rng(4)
    i_ab, u_ab, theta, omega = _random_states(rng, 50)
    p = PAPER
    i_dq, u_dq = park(i_ab, theta, p.N), park(u_ab, theta, p.N)
    printed_diq = (u_dq[:, 1] - p.R * i_dq[:, 1] + p.L * p.N * omega * i_dq[:, 0] - p.K_m * omega) / p.L
    di_ab = ab_current_derivatives(p, i_ab, u_ab, theta, omega)
    truth = (park(di_ab, theta, p.N) + p.N * omega[:, None] * _dpark_dtheta_e(i_ab, theta, p.N))[:, 1]
    np.testing.assert_allclose(printed_diq - truth, 2 * p.N * omega * i_dq[:, 0], rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(printed_diq - truth)) > 100.0


@BOTH
def test_power_balance(params: MotorParameters) -> None:
    # u·i = R |i|² + d/dt(½ L |i|²) + τ_em ω: the energy-consistent back-EMF sign of Eq. (21).
    rng = np.random.default_rng(5)
    i_ab, u_ab, theta, omega = _random_states(rng, 300)
    di = ab_current_derivatives(params, i_ab, u_ab, theta, omega)
    lhs = np.sum(u_ab * i_ab, axis=-1)
    rhs = (params.R * np.sum(i_ab**2, axis=-1) + params.L * np.sum(i_ab * di, axis=-1)
           + ab_torque(params, i_ab, theta) * omega)
    np.testing.assert_allclose(rhs, lhs, rtol=0, atol=1e-12 * np.max(np.abs(u_ab * i_ab)))
    # and the printed "− K_m ω cos Nθ" would break it (only visible at a sizeable K_m)
    if params is STRONG:
        e_printed = params.K_m * omega[:, None] * np.stack(
            [-np.sin(params.N * theta), -np.cos(params.N * theta)], axis=-1)
        assert not np.allclose(np.sum(e_printed * i_ab, axis=-1), ab_torque(params, i_ab, theta) * omega)
    np.testing.assert_allclose(np.sum(back_emf_ab(params, theta, omega) * i_ab, axis=-1),
                               ab_torque(params, i_ab, theta) * omega, rtol=1e-12, atol=1e-14)


@BOTH
def test_ab_and_dq_trajectories_agree(params: MotorParameters) -> None:
    # Prescribed rotor motion that reverses (θ = 0.3 sin 6t, electrical angle swinging ±15 rad) and
    # a-b voltages; both models integrated from the same currents.  Each integration has local
    # error ≲ rtol·|i| ≈ 1e-10 A and the electrical dynamics are contractive (pole −R/L), so the
    # global error stays at that level (observed ≈ 7e-11 A); 1e-8 A leaves two orders of margin,
    # while the back-EMF alone moves the currents by ≳ 1e-4 A even at the printed K_m.
    n = params.N

    def theta(t: float) -> float:
        return 0.3 * math.sin(6.0 * t)

    def omega(t: float) -> float:
        return 1.8 * math.cos(6.0 * t)

    def u_ab(t: float) -> np.ndarray:
        return np.array([3.0 * math.sin(7.0 * t), 2.0 * math.cos(5.0 * t) + 0.5])

    def rhs_ab(t: float, i: np.ndarray) -> np.ndarray:
        return ab_current_derivatives(params, i, u_ab(t), theta(t), omega(t))

    def rhs_dq(t: float, i: np.ndarray) -> np.ndarray:
        return dq_current_derivatives(params, i, park(u_ab(t), theta(t), n), omega(t))

    i0_ab = np.array([0.4, -0.7])
    t_end = 0.5
    t_eval = np.linspace(0.0, t_end, 101)
    tight = {"method": "DOP853", "rtol": 1e-10, "atol": 1e-12, "t_eval": t_eval}
    sol_ab = solve_ivp(rhs_ab, (0.0, t_end), i0_ab, **tight)
    sol_dq = solve_ivp(rhs_dq, (0.0, t_end), park(i0_ab, theta(0.0), n), **tight)
    assert sol_ab.success and sol_dq.success
    th = np.array([theta(t) for t in t_eval])
    i_ab, i_dq = sol_ab.y.T, sol_dq.y.T
    np.testing.assert_allclose(park(i_ab, th, n), i_dq, rtol=0, atol=1e-8)
    np.testing.assert_allclose(inverse_park(i_dq, th, n), i_ab, rtol=0, atol=1e-8)
    np.testing.assert_allclose(dq_torque(params, i_dq), ab_torque(params, i_ab, th), rtol=0,
                               atol=1e-8 * params.K_m)
    assert np.ptp(i_ab) > 1.0  # the currents really moved


# ------------------------------------------------------------------- drive
def test_drive_defaults_and_describe() -> None:
    drive = Drive(PAPER)
    assert drive.bandwidth_hz == DEFAULT_BANDWIDTH_HZ == 500.0
    assert drive.torque_limit_nm == DEFAULT_TORQUE_LIMIT_NM == 1.2
    assert drive.pole_rad_s == pytest.approx(2 * math.pi * 500.0)
    assert drive.current_limit_a == pytest.approx(1.2 / PAPER.K_m)
    text = drive.describe()
    assert "500 Hz" in text and "1.2 N·m" in text and "K_m = 0.000455" in text and "assumption" in text
    assert Drive.from_design(Design.paper(), bandwidth_hz=200.0).bandwidth_hz == 200.0


@pytest.mark.parametrize("bandwidth_hz", [50.0, 500.0, 2000.0])
def test_step_response_reaches_63_percent_at_time_constant(bandwidth_hz: float) -> None:
    drive = Drive(PAPER, bandwidth_hz=bandwidth_hz)
    tau_cmd = 0.5
    out = drive.step(0.0, tau_cmd, 1.0 / (2 * math.pi * bandwidth_hz))
    assert float(out.torque_nm) == pytest.approx(tau_cmd * (1 - math.exp(-1)), rel=1e-12)
    assert float(out.torque_nm) / tau_cmd == pytest.approx(0.632, abs=5e-4)
    assert drive.time_constant_s == pytest.approx(1.0 / (2 * math.pi * bandwidth_hz))


def test_saturation_at_torque_limit() -> None:
    drive = Drive(PAPER, torque_limit_nm=0.8)
    np.testing.assert_allclose(drive.limited_torque([5.0, -5.0, 0.3]), [0.8, -0.8, 0.3])
    np.testing.assert_allclose(drive.current_reference([5.0, -5.0]),
                               [drive.current_limit_a, -drive.current_limit_a])
    out = drive.step(np.zeros(2), [5.0, -5.0], 1.0)  # 1 s ≫ 0.3 ms time constant
    np.testing.assert_allclose(out.torque_nm, [0.8, -0.8], rtol=1e-12)
    # a random command sequence never delivers more than the limit
    rng = np.random.default_rng(6)
    i_q = np.zeros(6)
    for _ in range(200):
        out = drive.step(i_q, rng.uniform(-3.0, 3.0, 6), rng.uniform(0.0, 2e-3))
        i_q = out.i_q_a
        assert np.all(np.abs(out.torque_nm) <= 0.8 * (1 + 1e-12))
        assert np.all(np.abs(out.mean_torque_nm) <= 0.8 * (1 + 1e-12))


@settings(max_examples=60, deadline=None)
@given(
    dt=st.floats(0.0, 0.05),
    steps=st.integers(1, 20),
    i0_frac=st.floats(-1.0, 1.0),
    tau_cmd=st.floats(-2.0, 2.0),
)
def test_exact_discretisation_equals_closed_form(
    dt: float, steps: int, i0_frac: float, tau_cmd: float
) -> None:
    drive = Drive(PAPER)
    i0 = i0_frac * drive.current_limit_a
    ref = float(drive.current_reference(tau_cmd))
    i = i0
    for _ in range(steps):
        i = drive.step(i, tau_cmd, dt).i_q_a
    t = steps * dt
    closed = ref + (i0 - ref) * math.exp(-drive.pole_rad_s * t)
    assert float(i) == pytest.approx(closed, rel=1e-10, abs=1e-10 * drive.current_limit_a)
    one = drive.step(i0, tau_cmd, t)
    assert float(one.i_q_a) == pytest.approx(closed, rel=1e-10, abs=1e-10 * drive.current_limit_a)


@pytest.mark.parametrize("dt", [1e-5, 3e-4, 5e-3])
def test_mean_torque_is_the_exact_average(dt: float) -> None:
    drive = Drive(PAPER)
    i0, tau_cmd = 0.2 * drive.current_limit_a, -0.7
    ref = float(drive.current_reference(tau_cmd))

    def torque(t: float) -> float:
        return PAPER.K_m * (ref + (i0 - ref) * math.exp(-drive.pole_rad_s * t))

    impulse, _ = quad(torque, 0.0, dt, epsabs=1e-15, epsrel=1e-13)
    assert float(drive.step(i0, tau_cmd, dt).mean_torque_nm) == pytest.approx(impulse / dt, rel=1e-10)


@pytest.mark.parametrize("electrical", ["current-source", "dq"])
@pytest.mark.parametrize("dt", [1e-7, 3e-4, 1e-3, 5e-3])
def test_position_weighted_torque_is_the_exact_moment(dt: float, electrical: str) -> None:
    """τ̃ = ∫ 2 (dt − t)/dt² τ(t) dt, the torque's weight on the end position, against quadrature of the drive's own
    torque at intermediate times (for the d-q model the rotor speed is held, as in the step)."""
    drive = Drive(PAPER, electrical=electrical)
    i0, tau_cmd, omega = np.array([0.2 * drive.current_limit_a]), np.array([-0.7]), np.array([3.0])

    def torque(t: float) -> float:
        return float(drive.step(i0, tau_cmd, t, omega, 0.01).torque_nm[0])

    moment, _ = quad(lambda t: 2 * (dt - t) / dt**2 * torque(t), 0.0, dt, epsabs=1e-15, epsrel=1e-12, limit=200)
    out = drive.step(i0, tau_cmd, dt, omega, 0.01)
    assert float(out.position_torque_nm[0]) == pytest.approx(moment, rel=1e-9)


#: The drive's command paths: a torque source, a torque gain, a rate source.
COMMAND_PATHS = {"torque": {}, "gain 0.6": {"torque_gain": 0.6}, "rate source": {"rate_gain_rad_s_per_nm": 0.7}}


@pytest.mark.parametrize("path", COMMAND_PATHS)
@pytest.mark.parametrize("electrical", ["current-source", "dq"])
@pytest.mark.parametrize("dt", [0.0, 1e-7, 1e-3])
def test_the_compiled_drive_step_is_the_reference_step(dt: float, electrical: str, path: str) -> None:
    """Drive.advance (the simulator's compiled drive) equals Drive.step (NumPy) to rounding, both models and every
    command path, with rotor speeds (read by the d-q model and the rate source) and a d current for the d-q
    model."""
    rng = np.random.default_rng(3)
    drive = Drive(PAPER, torque_limit_nm=0.8, electrical=electrical, **COMMAND_PATHS[path])
    i_q, command = rng.uniform(-1, 1, 6) * drive.current_limit_a, rng.uniform(-2, 2, 6)
    moving = electrical == "dq" or drive.rate_gain_rad_s_per_nm > 0
    omega = rng.uniform(-5, 5, 6) if moving else np.zeros(6)
    i_d = rng.uniform(-0.1, 0.1, 6) if electrical == "dq" else np.zeros(6)
    fast, reference = drive.advance(i_q, command, dt, omega, i_d), drive.step(i_q, command, dt, omega, i_d)
    for name in ("i_q_a", "torque_nm", "mean_torque_nm", "position_torque_nm", "i_d_a"):
        np.testing.assert_allclose(getattr(fast, name), getattr(reference, name), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("electrical", ["current-source", "dq"])
@pytest.mark.parametrize("switch_s", [-1e-4, 0.0, 2.7e-4, 1e-3, 2e-3])
def test_the_drive_step_with_a_command_switch_is_exact(switch_s: float, electrical: str) -> None:
    """A step whose command changes at ``switch_s`` (the latency's fraction): the end currents are those of two
    Drive.step calls in a row, and the mean and position-weighted torques are the quadratures of the piecewise
    torque (switches at or before the start, or beyond the end, are one piece)."""
    drive = Drive(PAPER, electrical=electrical)
    dt, held, command = 1e-3, np.array([0.3]), np.array([-0.9])
    i_q, i_d, omega = np.array([0.1 * drive.current_limit_a]), np.array([0.01]), np.array([4.0])
    first = min(dt, max(switch_s, 0.0))
    one = drive.step(i_q, held, first, omega, i_d)
    two = drive.step(one.i_q_a, command, dt - first, omega, one.i_d_a)

    def torque(t: float) -> float:
        if t <= first:
            return float(drive.step(i_q, held, t, omega, i_d).torque_nm[0])
        return float(drive.step(one.i_q_a, command, t - first, omega, one.i_d_a).torque_nm[0])

    points = [first] if 0 < first < dt else None
    mean, _ = quad(torque, 0.0, dt, points=points, epsabs=1e-15, epsrel=1e-12, limit=200)
    moment, _ = quad(lambda t: 2 * (dt - t) / dt**2 * torque(t), 0.0, dt, points=points, epsabs=1e-15,
                     epsrel=1e-12, limit=200)
    out = drive.advance(i_q, command, dt, omega, i_d, held, switch_s)
    np.testing.assert_allclose([out.i_q_a[0], out.i_d_a[0]], [two.i_q_a[0], two.i_d_a[0]], rtol=1e-12, atol=1e-15)
    assert float(out.mean_torque_nm[0]) == pytest.approx(mean / dt, rel=1e-9)
    assert float(out.position_torque_nm[0]) == pytest.approx(moment, rel=1e-9)


def test_a_torque_gain_scales_the_demanded_torque_before_the_limit() -> None:
    drive = Drive(PAPER, torque_limit_nm=0.8, torque_gain=0.5)
    np.testing.assert_allclose(drive.limited_torque([1.0, 2.0, -0.3]), [0.5, 0.8, -0.15], rtol=1e-15)


def test_a_rate_source_drive_tracks_a_ramp_with_the_closed_form_lag() -> None:
    """A rotor (inertia J, viscous K_v) on a rate-source drive (G, B) under the sampled position law
    u = K_θ (θ_d − θ) at 1 kHz tracks a ramp θ_d = r t with the steady lag e = r (1 + K_v / B) / (G K_θ).

    At the steady ramp ω = r and the drive's torque B (G u − ω) balances K_v r, so u = r (B + K_v) / (B G); the
    loop is of type 1, so neither the sampling nor the current loop changes its velocity error constant.  The rotor
    is stepped by the drive's exact mean torque over ten substeps a sample (Euler on ω, whose fixed point is the
    same balance)."""
    gain, loop, stiffness, inertia, viscous, rate, h = 0.5, 0.4, 20.0, 2e-3, 0.178, 0.3, 1e-3
    drive = Drive(PAPER, torque_limit_nm=50.0, rate_gain_rad_s_per_nm=gain, rate_loop_nms_per_rad=loop)
    theta, omega, i_q, zero, substeps = 0.0, np.zeros(1), np.zeros(1), np.zeros(1), 10
    for k in range(4000):
        error = rate * k * h - theta
        command = np.array([stiffness * error])
        for _ in range(substeps):
            out = drive.advance(i_q, command, h / substeps, omega, zero)
            i_q = out.i_q_a
            omega = omega + h / substeps * (out.mean_torque_nm - viscous * omega) / inertia
            theta += h / substeps * float(omega[0])
    assert error == pytest.approx(rate * (1 + viscous / loop) / (gain * stiffness), rel=1e-9)


def test_zero_step_and_continuous_derivative() -> None:
    drive = Drive(PAPER)
    i0 = np.array([10.0, -20.0, 0.0])
    out = drive.step(i0, 0.4, 0.0)
    np.testing.assert_array_equal(out.i_q_a, i0)
    np.testing.assert_array_equal(out.mean_torque_nm, PAPER.K_m * i0)
    # the exact step's slope at dt → 0 is the continuous derivative (central difference, h ≪ τ)
    h = 1e-9
    slope = (drive.step(i0, 0.4, h).i_q_a - i0) / h
    np.testing.assert_allclose(slope, drive.current_derivative(i0, 0.4), rtol=1e-5)
    np.testing.assert_allclose(drive.torque(i0), PAPER.K_m * i0)


# ------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("field", "value"),
    [("R", 0.0), ("R", -1.5), ("R", math.nan), ("L", 0.0), ("L", -1e-3), ("L", math.inf),
     ("K_m", 0.0), ("K_m", -1.0), ("N", 0), ("N", 2.5), ("N", True), ("N", "50"),
     ("J_m", -1e-6), ("K_v", -0.1), ("K_v", math.nan)],
)
def test_bad_motor_parameters(field: str, value: object) -> None:
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(PAPER, **{field: value})
    assert info.value.field == field


def test_bad_motor_parameter_type() -> None:
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(PAPER, R="abc")
    assert info.value.field == "R"


@pytest.mark.parametrize(
    ("field", "value"),
    [("bandwidth_hz", 0.0), ("bandwidth_hz", -500.0), ("bandwidth_hz", math.inf),
     ("torque_limit_nm", 0.0), ("torque_limit_nm", -1.0), ("torque_limit_nm", math.nan),
     ("torque_gain", 0.0), ("torque_gain", math.inf), ("rate_gain_rad_s_per_nm", -0.1),
     ("rate_loop_nms_per_rad", 0.0), ("params", Design.paper())],
)
def test_bad_drive(field: str, value: object) -> None:
    kwargs = {"params": PAPER, field: value}
    with pytest.raises(InvalidInputError) as info:
        Drive(**kwargs)
    assert info.value.field == field


def test_bad_drive_step() -> None:
    drive = Drive(PAPER)
    for dt in (-1e-3, math.nan, math.inf):
        with pytest.raises(InvalidInputError) as info:
            drive.step(0.0, 0.1, dt)
        assert info.value.field == "dt_s"
    with pytest.raises(InvalidInputError) as info:
        drive.step(0.0, math.nan, 1e-3)
    assert info.value.field == "tau_cmd_nm"
    with pytest.raises(InvalidInputError) as info:
        drive.step([0.0, math.inf], 0.1, 1e-3)
    assert info.value.field == "i_q_a"


def test_bad_array_inputs() -> None:
    with pytest.raises(InvalidInputError) as info:
        park(np.zeros(3), 0.0, 50)
    assert info.value.field == "x_ab"
    with pytest.raises(InvalidInputError) as info:
        inverse_park(np.zeros((4, 3)), 0.0, 50)
    assert info.value.field == "x_dq"
    with pytest.raises(InvalidInputError) as info:
        ab_current_derivatives(PAPER, [math.nan, 0.0], [0.0, 0.0], 0.0, 0.0)
    assert info.value.field == "i_ab"
    with pytest.raises(InvalidInputError) as info:
        ab_current_derivatives(PAPER, [0.0, 0.0], [0.0, 0.0], math.inf, 0.0)
    assert info.value.field == "theta_rad"
    with pytest.raises(InvalidInputError) as info:
        dq_current_derivatives(PAPER, [0.0, 0.0], 1.0, 0.0)
    assert info.value.field == "u_dq"
    with pytest.raises(InvalidInputError) as info:
        dq_current_derivatives(PAPER, [0.0, 0.0], [1.0, 0.0], math.nan)
    assert info.value.field == "omega"
    with pytest.raises(InvalidInputError) as info:
        ab_torque(PAPER, [[1.0, 2.0, 3.0]], 0.0)
    assert info.value.field == "i_ab"


# ------------------------------------------------------------------- the d-q drive in the loop
def _dq_drive(params: MotorParameters) -> Drive:
    return Drive(params, bandwidth_hz=500.0, torque_limit_nm=2.0, electrical="dq")


def test_dq_drive_at_rest_is_the_current_source_drive() -> None:
    """With the rotor at rest (ω = 0) the d-q equations behind the loop are the first-order loop exactly."""
    rng = np.random.default_rng(3)
    ideal, dq = Drive(STRONG, 500.0, 2.0), _dq_drive(STRONG)
    i0, tau = rng.uniform(-2, 2, 6), rng.uniform(-1.5, 1.5, 6)
    a, b = ideal.step(i0, tau, 7e-4), dq.step(i0, tau, 7e-4, np.zeros(6))
    np.testing.assert_allclose(b.i_q_a, a.i_q_a, rtol=1e-13)
    np.testing.assert_allclose(b.mean_torque_nm, a.mean_torque_nm, rtol=1e-13)
    np.testing.assert_allclose(b.i_d_a, 0.0, atol=1e-15)


@BOTH
def test_dq_drive_step_is_the_ab_model_under_the_current_loop(params: MotorParameters) -> None:
    """The closed-form d-q step against Eq. (21) integrated in the a-b frame (corrected b-phase sign).

    The rotor turns at a constant ω; the loop's voltages U_dq = R i + L ω_c (i* − i) are applied in the a-b
    frame through the inverse Park transform.  Reference: an RK45 integration (rtol 1e-10) of the a-b
    equations; agreement to 1e-7 relative shows the two frames and the signs of Eqs. (21), (23) agree.
    """
    drive = _dq_drive(params)
    omega, theta0, dt, tau = 3.0, 0.2, 2e-3, 0.8
    i_ref = np.array([0.0, float(drive.current_reference(tau))])
    w_c = drive.pole_rad_s

    def rhs(t, i_ab):
        theta = theta0 + omega * t
        i_dq = park(i_ab, theta, params.N)
        u_ab = inverse_park(params.R * i_dq + params.L * w_c * (i_ref - i_dq), theta, params.N)
        return ab_current_derivatives(params, i_ab, u_ab, theta, omega)

    i0_dq = np.array([0.1, 0.5 * i_ref[1]])
    sol = solve_ivp(rhs, (0.0, dt), inverse_park(i0_dq, theta0, params.N), rtol=1e-10, atol=1e-12 * i_ref[1],
                    dense_output=True)
    end = park(sol.y[:, -1], theta0 + omega * dt, params.N)
    step = drive.step(i0_dq[1], tau, dt, omega, i0_dq[0])
    np.testing.assert_allclose([step.i_d_a, step.i_q_a], end, rtol=1e-7, atol=1e-9 * i_ref[1])
    torque = quad(lambda t: float(ab_torque(params, sol.sol(t), theta0 + omega * t)), 0.0, dt, epsrel=1e-10)[0]
    assert float(step.mean_torque_nm) == pytest.approx(torque / dt, rel=1e-7)


def test_back_emf_lowers_the_dq_drive_torque_when_moving() -> None:
    """Turning forward, back-EMF and the rotating frame lower i_q: the d-q drive delivers less than the source.

    Steady state of di_d/dt = ω_c(0 − i_d) + Nω i_q, di_q/dt = ω_c(i* − i_q) − Nω i_d − K_m ω/L, solved by hand:
    i_q = ω_c (ω_c i* − K_m ω/L) / (ω_c² + N²ω²).
    """
    ideal, dq = Drive(STRONG, 500.0, 2.0), _dq_drive(STRONG)
    i_ss, w_c, omega = float(ideal.current_reference(1.0)), ideal.pole_rad_s, 10.0
    slow = dq.step(i_ss, 1.0, 1.0, omega)  # 1 s ≫ the loop's time constant: the steady state
    expected = w_c * (w_c * i_ss - STRONG.K_m * omega / STRONG.L) / (w_c**2 + (STRONG.N * omega) ** 2)
    assert float(slow.i_q_a) == pytest.approx(expected, rel=1e-12)
    assert float(slow.i_q_a) < i_ss
