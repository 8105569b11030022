"""Tests of rss6_pin.controllers.smc (§4.2, Eqs. 31-39) on the decoupled model.

References: the algebraic identity M ṡ = −A s − F sat(s/Φ) of a perfect model, a closed-loop
simulation whose plant is the decoupled model itself (RK4, torque held for T = 1 ms), the
sliding condition (Eq. 33) and the surface's exponential decay measured on that run, and the
linear sampled-loop poles that justify A and Φ.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rss6_pin import ConvergenceError, Design, InvalidInputError, forward_kinematics, home_pose
from rss6_pin import controllers as ctl
from rss6_pin.controllers import smc_kernels
from rss6_pin.dynamics import decoupled_kernels
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.sim.assumptions import REFERENCE_INERTIA_KG_M2

smc_module = ctl.smc  # the module (its forward_kinematics is patched below)
PAPER = Design.paper()
T_S = 1e-3
P_HOME, R_HOME = home_pose(PAPER)


# ----------------------------------------------------------------------- sat and the surface
@given(st.floats(-1e3, 1e3))
def test_sat_boundary_layer(x: float) -> None:
    value = float(ctl.sat(x))
    if abs(x) <= 1.0:
        assert value == x
    else:
        assert value == math.copysign(1.0, x)


def test_switching_term_is_continuous_across_the_layer() -> None:
    gains = ctl.SMCGains.paper()
    phi, f = gains.boundary_layer_rad_s[0], gains.switching_gain_nm[0]
    s = phi * np.array([1.0 - 1e-12, 1.0, 1.0 + 1e-12])
    term = f * ctl.sat(s / phi)
    np.testing.assert_allclose(term, f, rtol=1e-11)
    # Lipschitz with constant F/Φ everywhere: no jump anywhere on a fine grid
    grid = np.linspace(-3 * phi, 3 * phi, 20001)
    jumps = np.abs(np.diff(f * ctl.sat(grid / phi)))
    assert jumps.max() <= f / phi * (grid[1] - grid[0]) * (1 + 1e-9)


def test_surface_sign_gives_exponential_decay() -> None:
    """On s = q̃̇ + λ q̃ = 0 the error is q̃0 e^{−λt}; the printed q̃̇ − λ q̃ = 0 would grow as e^{+λt}."""
    lam = ctl.SMCGains.paper().lambda_per_s
    t = np.linspace(0.0, 0.5, 11)[:, None]
    q0 = np.linspace(-0.1, 0.1, 6)
    decaying = q0 * np.exp(-lam * t)
    np.testing.assert_allclose(ctl.sliding_variable(decaying, -lam * decaying, lam), 0.0, atol=1e-15)
    growing = q0 * np.exp(lam * t)
    assert np.abs(ctl.sliding_variable(growing, lam * growing, lam)).max() > 1.0


def test_perfect_model_gives_the_reaching_law() -> None:
    """With M = M̂, N = N̂: M ṡ = −A s − F sat(s/Φ) exactly (Eq. 36 with Δf = 0)."""
    rng = np.random.default_rng(11)
    gains = ctl.SMCGains.paper()
    root = rng.normal(size=(6, 6))
    mass = 2e-3 * (np.eye(6) + 0.1 * root @ root.T)
    bias = rng.normal(scale=0.2, size=6)
    err, err_rate, qdd_d = rng.normal(scale=0.1, size=6), rng.normal(scale=3.0, size=6), rng.normal(size=6)
    tau, s = ctl.smc_torque(mass, bias, err, err_rate, qdd_d, gains)
    qdd = np.linalg.solve(mass, tau - bias)
    s_dot = qdd - qdd_d + gains.lambda_per_s * err_rate
    expected = -gains.damping_nms_per_rad * s - gains.switching_gain_nm * ctl.sat(s / gains.boundary_layer_rad_s)
    np.testing.assert_allclose(mass @ s_dot, expected, rtol=1e-10, atol=1e-13)


# --------------------------------------------------------- closed loop on the decoupled model
def _reference(t: float, centre: np.ndarray, guess):
    """q_d = centre + 0.03 sin(2π t + φ_i) [rad] with its pose (FK warm-started)."""
    phase = np.arange(6) * np.pi / 3
    w = 2 * np.pi
    q = centre + 0.03 * np.sin(w * t + phase)
    qd = 0.03 * w * np.cos(w * t + phase)
    qdd = -0.03 * w**2 * np.sin(w * t + phase)
    pose = forward_kinematics(PAPER, q, guess=guess)
    return ctl.JointReference(q, qd, qdd, *pose), pose


INITIAL_OFFSET_RAD = np.array([0.05, -0.04, 0.03, -0.05, 0.04, -0.03])
INITIAL_RATE_OFFSET = np.array([8.0, -8.0, 6.0, -6.0, 7.0, -7.0])


def _simulate(controller: ctl.SMC, duration_s: float):
    """RK4 of M̂ q̈ + N̂ = τ (the decoupled model as the plant), τ held for T, exact measurements."""
    model = controller.model
    centre = np.array([0.05, -0.03, 0.02, 0.04, -0.02, 0.01])
    ref_pose = forward_kinematics(PAPER, centre)
    start, _ = _reference(0.0, centre, ref_pose)
    q = start.theta_rad + INITIAL_OFFSET_RAD
    q_dot = start.theta_dot + INITIAL_RATE_OFFSET  # |s| ≥ 6 rad/s > Φ = 4 rad/s: starts outside the layer
    plant_pose = forward_kinematics(PAPER, q)

    def acceleration(q, q_dot, tau, guess):
        pose = forward_kinematics(PAPER, q, guess=guess)
        terms = model.evaluate(q, q_dot, pose)
        return np.linalg.solve(terms.mass_matrix, tau - terms.bias), pose

    errors, surfaces = [], []
    for k in range(round(duration_s / T_S)):
        reference, ref_pose = _reference(k * T_S, centre, ref_pose)
        tau = controller(ctl.Measurement(k * T_S, q, q_dot), reference)
        errors.append(q - reference.theta_rad)
        surfaces.append(controller.last_sliding_variable)
        h = T_S
        a1, plant_pose = acceleration(q, q_dot, tau, plant_pose)
        v1 = q_dot
        v2 = q_dot + h / 2 * a1
        a2, _ = acceleration(q + h / 2 * v1, v2, tau, plant_pose)
        v3 = q_dot + h / 2 * a2
        a3, _ = acceleration(q + h / 2 * v2, v3, tau, plant_pose)
        v4 = q_dot + h * a3
        a4, _ = acceleration(q + h * v3, v4, tau, plant_pose)
        q = q + h / 6 * (v1 + 2 * v2 + 2 * v3 + v4)
        q_dot = q_dot + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return np.array(errors), np.array(surfaces)


@pytest.fixture(scope="module")
def perfect_model_run():
    controller = ctl.SMC.paper(PAPER, T_S)
    errors, surfaces = _simulate(controller, 0.6)
    return controller, errors, surfaces


def test_perfect_model_tracking_converges(perfect_model_run) -> None:
    controller, errors, _ = perfect_model_run
    assert controller.fallback_count == 0
    np.testing.assert_allclose(errors[0], INITIAL_OFFSET_RAD, atol=1e-15)
    # On the surface q̃ decays as e^{−λt} down to a floor: the torque held for T against a moving
    # reference leaves |s| ≈ 2e-4 rad/s, so q̃ ≈ s/λ ≈ 1e-5 rad.  5e-5 rad is 0.13 encoder count.
    assert np.abs(errors[-1]).max() < 5e-5


def test_error_decays_at_lambda_on_the_surface(perfect_model_run) -> None:
    controller, errors, _ = perfect_model_run
    lam = controller.gains.lambda_per_s[0]
    # from 0.1 s to 0.3 s every joint is in sliding mode (|s| < 3e-3 rad/s, |q̃| ≥ 0.02 rad falling to
    # ~1e-3 rad, well above the 1e-5 rad floor): the ratio is e^{−λ·0.2} ≈ 0.027 within 10 %
    early, late = np.abs(errors[100]), np.abs(errors[300])
    assert early.min() > 0.01
    np.testing.assert_allclose(late / early, math.exp(-lam * 0.2), rtol=0.1)


def test_sliding_condition_outside_the_boundary_layer(perfect_model_run) -> None:
    """Eq. (33): ½ d/dt s_i² ≤ −η_i |s_i| while |s_i| > Φ_i; then the layer is reached and kept."""
    controller, _, surfaces = perfect_model_run
    gains = controller.gains
    phi = gains.boundary_layer_rad_s
    s, s_next = surfaces[:-1], surfaces[1:]
    outside = np.abs(s) > phi
    assert outside[0].all() and outside.sum() > 20
    # η [N·m] of F = bound + η, seen through the largest inertia of M̂, as a rate [rad/s²]
    m_hat = controller.model.evaluate(np.zeros(6), np.zeros(6)).mass_matrix
    eta_rate = gains.eta_nm / np.linalg.eigvalsh(m_hat).max()
    half_d_s2 = s * (s_next - s) / T_S  # one-sample difference of ½ s²
    assert np.all(half_d_s2[outside] <= -(eta_rate * np.abs(s))[outside])
    # reached in finite time and never left (the layer is invariant)
    inside = np.abs(surfaces) <= phi
    reach = np.argmax(inside.all(axis=1))
    assert 0 < reach < 200 and inside[reach:].all()


# ---------------------------------------------------------------------- presets and A, Φ
def test_paper_preset_and_the_choice_of_a_and_phi() -> None:
    gains = ctl.SMCGains.paper(T_S)
    np.testing.assert_array_equal(gains.lambda_per_s, 18.0)
    np.testing.assert_array_equal(gains.eta_nm, 0.1)
    np.testing.assert_array_equal(gains.switching_gain_nm, 1.6)
    np.testing.assert_allclose(gains.damping_nms_per_rad, 0.2, rtol=1e-12)
    # Φ = F q_ω / η: one count per sample (2π/16384 rad in 1 ms ≈ 0.38 rad/s) moves F sat(s/Φ) by η
    np.testing.assert_allclose(gains.boundary_layer_rad_s, 1.6 * (2 * np.pi / 16384) / T_S / 0.1, rtol=1e-12)
    np.testing.assert_allclose(gains.model_error_bound_nm, 1.5, rtol=1e-12)
    k = gains.linear_gain_nms_per_rad
    assert np.all(k * T_S / REFERENCE_INERTIA_KG_M2 < 0.5)
    # the reference inertia is no larger than the smallest eigenvalue of the exact M at home
    exact_mass, _ = ExactModel(PAPER).motor_dynamics(np.zeros(6), np.zeros(6))
    assert REFERENCE_INERTIA_KG_M2 <= np.linalg.eigvalsh(exact_mass).min()


def test_the_paper_preset_is_the_reproductions_smc() -> None:
    """One paper SMC: SMCGains.paper() equals the reproduction's SMC under the default assumptions, and both follow
    the declared rules of A and Φ when the sample time moves."""
    from rss6_pin.analysis.reproduction.retune import PAPER_SMC
    from rss6_pin.sim.assumptions import Assumptions

    for t in (T_S, 0.5e-3, 2e-3):
        preset, job = ctl.SMCGains.paper(t), PAPER_SMC.gains(Assumptions().at_sample_time(t))
        for name in ("lambda_per_s", "switching_gain_nm", "damping_nms_per_rad", "boundary_layer_rad_s", "eta_nm"):
            np.testing.assert_allclose(getattr(preset, name), getattr(job, name), rtol=1e-12, err_msg=name)
    moved = Assumptions(smc_boundary_layer_rad_s=2.0).at_sample_time(2e-3)
    assert moved.smc_boundary_layer_rad_s == 2.0 and moved.smc_damping_nms_per_rad == pytest.approx(0.1)


@pytest.mark.parametrize("plant_inertia", [1.2e-3, 1.8e-3, 2.7e-3])
@pytest.mark.parametrize("variant", ["paper", "consistent"])
def test_paper_switching_gain_is_stable_when_sampled(plant_inertia: float, variant: str) -> None:
    """Inside the layer, F = 1.6 with Φ = 6.14 rad/s, A = 0.2: sampled poles inside the unit circle."""
    gains = ctl.SMCGains.paper(T_S)
    m_hat = DecoupledModel(PAPER, variant).evaluate(np.zeros(6), np.zeros(6)).mass_matrix
    for velocity in ("exact", "backward_difference"):
        poles = gains.boundary_layer_poles(plant_inertia, float(np.diag(m_hat).max()), velocity)
        assert poles.shape == (6, 2 if velocity == "exact" else 3)
        assert np.abs(poles).max() < 0.99
    # with a perfect model the slowest pole is the surface itself, z ≈ e^{−λT}; the hold and the
    # backward difference shift it by O(λT · kT/M) ≈ 2e-4 relative
    for velocity in ("exact", "backward_difference"):
        perfect = gains.boundary_layer_poles(plant_inertia, velocity=velocity)
        np.testing.assert_allclose(np.abs(perfect).max(axis=1), math.exp(-18 * T_S), rtol=5e-4)


def test_too_large_switching_slope_is_flagged_by_the_poles() -> None:
    """The same check catches a boundary layer that is too thin for T: F/Φ = 16 N·m·s/rad."""
    thin = ctl.SMCGains(18.0, 1.6, 0.2, 0.1, sample_time_s=T_S)
    assert np.abs(thin.boundary_layer_poles(1.2e-3, velocity="backward_difference")).max() > 1.0


def test_retuned_switching_gain() -> None:
    bounds = [0.5, 0.8, 1.1, 0.5, 0.8, 1.1]
    gains = ctl.SMCGains.retuned(bounds, eta=0.1)
    np.testing.assert_allclose(gains.switching_gain_nm, np.add(bounds, 0.1), rtol=1e-15)
    # Φ scales with F, so the switching slope F/Φ (and the sampled loop) is that of the paper preset
    paper = ctl.SMCGains.paper()
    np.testing.assert_allclose(gains.linear_gain_nms_per_rad, paper.linear_gain_nms_per_rad, rtol=1e-12)
    controller = ctl.SMC.retuned(PAPER, bounds, eta=0.1, estimate="consistent")
    assert controller.model.variant == "consistent" and controller.name == "SMC (retuned)"
    np.testing.assert_allclose(controller.gains.switching_gain_nm, gains.switching_gain_nm)
    with pytest.raises(InvalidInputError) as info:
        ctl.SMC.retuned(PAPER, [1.0] * 5)
    assert info.value.field == "bounds_F_per_joint_nm"
    with pytest.raises(InvalidInputError) as info:
        ctl.SMCGains.retuned(1.0)
    assert info.value.field == "bounds_F_per_joint_nm"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"lambda_per_s": -18.0}, "lambda_per_s"),
        ({"lambda_per_s": 0.0}, "lambda_per_s"),
        ({"boundary_layer_rad_s": 0.0}, "boundary_layer_rad_s"),
        ({"boundary_layer_rad_s": [4.0] * 6 + [-1.0]}, "boundary_layer_rad_s"),
        ({"switching_gain_nm": [1.6] * 5}, "switching_gain_nm"),
        ({"switching_gain_nm": -1.0}, "switching_gain_nm"),
        ({"damping_nms_per_rad": np.nan}, "damping_nms_per_rad"),
        ({"eta_nm": 0.0}, "eta_nm"),
        ({"sample_time_s": -1e-3}, "sample_time_s"),
    ],
)
def test_bad_gains_raise_naming_the_field(kwargs: dict, field: str) -> None:
    args = {"lambda_per_s": 18.0, "switching_gain_nm": 1.6, "damping_nms_per_rad": 0.2,
            "boundary_layer_rad_s": 4.0, **kwargs}
    with pytest.raises(InvalidInputError) as info:
        ctl.SMCGains(**args)
    assert info.value.field == field


def test_bad_estimate_and_gains_type() -> None:
    with pytest.raises(InvalidInputError) as info:
        ctl.SMC(PAPER, ctl.SMCGains.paper(), estimate="lumped")
    assert info.value.field == "estimate"
    with pytest.raises(InvalidInputError) as info:
        ctl.SMC(PAPER, {"lambda_per_s": 18.0})
    assert info.value.field == "gains"


# ------------------------------------------------------------------ model at the measured state
class _RecordingFK:
    """Wraps the compiled measured model (FK warm start + decoupled model) the SMC calls every period, recording
    the start poses; optionally raising FK's error instead."""

    def __init__(self, fail: bool = False) -> None:
        self.guesses: list = []
        self.fail = fail
        self.kernel = decoupled_kernels.measured_model

    def __call__(self, model, theta, theta_dot, position, rotation, *args):
        self.guesses.append((position, rotation))
        if self.fail:
            raise ConvergenceError("forward kinematics (test)", 30, 1e-3, 1e-12)
        return self.kernel(model, theta, theta_dot, position, rotation, *args)


def _measurement_and_reference(k: int = 0):
    theta_d = np.array([0.02, -0.01, 0.03, 0.0, -0.02, 0.01])
    reference = ctl.JointReference.at_rest(theta_d, *forward_kinematics(PAPER, theta_d, engine="numpy"))
    theta = theta_d + 0.004 * np.array([1, -1, 1, -1, 1, -1]) * (k + 1)
    return ctl.Measurement(k * T_S, theta, np.full(6, 0.3)), reference


def test_model_uses_the_measured_state_with_warm_started_fk(monkeypatch) -> None:
    fk = _RecordingFK()
    monkeypatch.setattr(decoupled_kernels, "measured_model", fk)
    controller = ctl.SMC.paper(PAPER)
    assert isinstance(controller, ctl.Controller) and controller.sample_time_s == T_S
    m0, reference = _measurement_and_reference(0)
    m1, _ = _measurement_and_reference(1)
    tau0 = controller(m0, reference)
    controller(m1, reference)
    # first sample: warm start from the reference pose; then from the previous sample's pose
    assert fk.guesses[0][0] is reference.position
    np.testing.assert_allclose(fk.guesses[1][0], forward_kinematics(PAPER, m0.theta_rad, engine="numpy")[0],
                               atol=1e-12)
    controller.reset()
    controller(m0, reference)
    assert fk.guesses[2][0] is reference.position
    # the torque is built from M̂, N̂ at the measured θ, θ̇
    terms = controller.model.evaluate(m0.theta_rad, m0.theta_dot, engine="numpy")
    expected, _ = ctl.smc_torque(terms.mass_matrix, terms.bias, m0.theta_rad - reference.theta_rad,
                                 m0.theta_dot - reference.theta_dot, reference.theta_ddot, controller.gains)
    np.testing.assert_allclose(tau0, expected, rtol=1e-9, atol=1e-12)


def test_fk_failure_falls_back_to_the_reference_pose(monkeypatch, caplog) -> None:
    monkeypatch.setattr(decoupled_kernels, "measured_model", _RecordingFK(fail=True))
    controller = ctl.SMC.paper(PAPER)
    measurement, reference = _measurement_and_reference(0)
    with caplog.at_level(logging.WARNING, logger=smc_module.__name__):
        tau = controller(measurement, reference)
    assert controller.fallback_count == 1
    assert "reference angles and pose" in caplog.text
    terms = controller.model.evaluate(reference.theta_rad, measurement.theta_dot,
                                      (reference.position, reference.rotation), engine="numpy")
    expected, _ = ctl.smc_torque(terms.mass_matrix, terms.bias, measurement.theta_rad - reference.theta_rad,
                                 measurement.theta_dot - reference.theta_dot, reference.theta_ddot, controller.gains)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)
    controller.reset()
    assert controller.fallback_count == 0


def test_variants_give_different_models() -> None:
    measurement, reference = _measurement_and_reference(0)
    paper = ctl.SMC.paper(PAPER)(measurement, reference)
    consistent = ctl.SMC.paper(PAPER, estimate="consistent")(measurement, reference)
    assert np.abs(paper - consistent).max() > 1e-3


@pytest.mark.parametrize("boundary_layer", [0.05, 4.0, 100.0])
def test_the_compiled_law_is_smc_torque(boundary_layer: float) -> None:
    """The law the SMC runs every period (compiled) equals smc_torque (NumPy) to rounding, with the sliding
    variable inside and outside the boundary layer and per-joint gains."""
    rng = np.random.default_rng(4)
    gains = ctl.SMCGains(lambda_per_s=rng.uniform(5, 30, 6), switching_gain_nm=rng.uniform(0.5, 2, 6),
                         damping_nms_per_rad=rng.uniform(0, 0.5, 6), boundary_layer_rad_s=boundary_layer,
                         eta_nm=0.1, sample_time_s=T_S)
    for _ in range(5):
        a = rng.normal(size=(6, 6))
        mass, bias = a @ a.T + np.eye(6), rng.normal(size=6)
        theta, theta_ref, rate, rate_ref, acc_ref = rng.normal(scale=0.05, size=(5, 6))
        expected, s = ctl.smc_torque(mass, bias, theta - theta_ref, rate - rate_ref, acc_ref, gains)
        out = np.empty((2, 6))
        smc_kernels.smc_torque_kernel(mass, bias, theta, theta_ref, rate, rate_ref, acc_ref,
                                      tuple(smc_kernels.law_gains(gains)), out)
        np.testing.assert_allclose(out[0], expected, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(out[1], s, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("estimate", ["paper", "consistent", "exact"])
def test_the_compiled_smc_loop_is_the_python_loop_to_rounding(estimate) -> None:
    """simulate with the SMC's compiled law (smc_samples_kernel) and with its Python call each period: the same
    angles, commands and records, case II translation (a payload the model does not know) over 0.4 s."""
    import dataclasses

    from rss6_pin.analysis.reproduction.experiments import RunSpec, plant_design
    from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
    from rss6_pin.sim.simulation import SimulationSettings, simulate

    spec = RunSpec("II", "translation", "SMC", 0.4)
    times = np.arange(0.0, spec.duration_s, T_S)
    references = joint_reference(PAPER, paper_trajectory("II", "translation").sample(PAPER, times))
    runs = {}
    for compiled in (True, False):
        controller = ctl.SMC(PAPER, ctl.SMCGains.retuned([0.4] * 6, boundary_layer="held"), estimate=estimate,
                             record=True)
        settings = dataclasses.replace(SimulationSettings(), compiled_loop=compiled)
        runs[compiled] = simulate(plant_design(spec), controller, references, settings), controller.history()
    (fast, fast_record), (slow, slow_record) = runs[True], runs[False]
    np.testing.assert_allclose(fast.theta_rad, slow.theta_rad, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.torque_command_nm, slow.torque_command_nm, rtol=0, atol=1e-12)
    for name in fast_record._fields:
        np.testing.assert_allclose(getattr(fast_record, name), getattr(slow_record, name), rtol=0, atol=1e-12)
    assert len(fast_record.estimate_nm) == len(times)


def test_the_exact_estimate_kernel_is_the_exact_model_from_the_same_start():
    """measured_estimate with an exact SMC's fields, called from Python as the compiled loop calls it: the pose of
    forward_kinematics and M, h of ExactModel.motor_dynamics (the NumPy reference) there, to rounding."""
    controller = ctl.SMC(PAPER, ctl.SMCGains.paper(), estimate="exact")
    theta, rate = np.array([0.03, -0.02, 0.01, 0.04, -0.01, 0.02]), np.linspace(-0.5, 0.5, 6)
    p, r = np.empty((1, 3)), np.empty((1, 3, 3))
    outs = (np.empty((1, 4, 6)), np.empty((1, 6, 6, 6)), np.empty((1, 2)))
    status = smc_kernels.measured_estimate(controller._estimate_fields, theta, rate, home_pose(PAPER), 1e-12, p, r,
                                           np.empty((1, 3)), np.empty((1, 6)), outs)
    assert status == -1
    position, _ = forward_kinematics(PAPER, theta)
    np.testing.assert_allclose(p[0], position, rtol=0, atol=1e-11)
    mass, bias = ExactModel(PAPER).motor_dynamics(theta, rate, engine="numpy")
    np.testing.assert_allclose(outs[1][0, 4], mass, rtol=0, atol=1e-12 * np.abs(mass).max())
    np.testing.assert_allclose(outs[0][0, 2], bias, rtol=0, atol=1e-12 * np.abs(bias).max())


@pytest.mark.parametrize("estimate", ["paper", "exact"])
def test_the_compiled_smc_loop_hands_a_sample_it_leaves_to_python_over_with_its_state(monkeypatch, estimate) -> None:
    """Where the compiled SMC loop leaves a sample to Python (its LAW status: no compiled model at the measured
    state), forced here at sample 150, the Python loop goes on with the plant's and the law's state handed over
    (the warm-start pose, the records so far): the run and its records equal the Python loop's throughout."""
    import dataclasses

    from rss6_pin.analysis.reproduction.experiments import RunSpec, plant_design
    from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
    from rss6_pin.sim.loop_kernels import RAN
    from rss6_pin.sim.simulation import SimulationSettings, simulate

    real = smc_kernels.smc_samples_kernel
    reached = []

    def leaving(begin, end, *args):
        if end <= 150:
            return real(begin, end, *args)
        k, status = real(begin, 150, *args) if begin < 150 else (begin, RAN)
        assert status == RAN
        reached.append(k)
        return k, smc_kernels.LAW

    monkeypatch.setattr(smc_kernels, "smc_samples_kernel", leaving)
    spec = RunSpec("II", "translation", "SMC", 0.3)
    times = np.arange(0.0, spec.duration_s, T_S)
    references = joint_reference(PAPER, paper_trajectory("II", "translation").sample(PAPER, times))
    runs = {}
    for compiled in (True, False):
        controller = ctl.SMC(PAPER, ctl.SMCGains.paper(), estimate=estimate, record=True)
        settings = dataclasses.replace(SimulationSettings(), compiled_loop=compiled)
        runs[compiled] = simulate(plant_design(spec), controller, references, settings), controller.history()
    (fast, fast_record), (slow, slow_record) = runs[True], runs[False]
    assert reached == [150]  # the compiled loop ran the first 150 samples and handed the rest over
    np.testing.assert_allclose(fast.theta_rad, slow.theta_rad, rtol=0, atol=1e-13)
    np.testing.assert_allclose(fast.torque_command_nm, slow.torque_command_nm, rtol=0, atol=1e-12)
    for name in fast_record._fields:
        np.testing.assert_allclose(getattr(fast_record, name), getattr(slow_record, name), rtol=0, atol=1e-12)
    assert len(fast_record.estimate_nm) == len(times)
