"""Closed loop on the exact plant: holding, tracking, closures, drive, friction, divergence."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rss6_pin import Design, home_pose
from rss6_pin.controllers.base import PD
from rss6_pin.controllers.lqr import LQR
from rss6_pin.controllers.smc import SMC, SMCGains
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.errors import InvalidInputError, SimulationDivergedError
from rss6_pin.kinematics.trajectory import SineTrajectory, joint_reference, paper_trajectory
from rss6_pin.sim.simulation import SimulationSettings, UnmodelledEffects, coulomb_friction_torque, simulate

DESIGN = Design.paper()
#: No quantisation: these tests look at the dynamics and the sampled loop, not the encoders.
FINE = dict(counts_per_rev=2**40)


def references(trajectory: SineTrajectory, duration_s: float, sample_time_s: float = 1e-3):
    times = np.arange(0.0, duration_s, sample_time_s)
    return joint_reference(DESIGN, trajectory.sample(DESIGN, times))


HOLD = SineTrajectory(frequency_rad_s=1.0)  # zero amplitude: hold home
SLOW = SineTrajectory((0.01, 0.01, 0.0), (0.0, 0.0, 0.0), np.pi / 2)


def _holding_offset(controller) -> np.ndarray:
    """Steady-state joint error at rest: each joint balances τ_exact = τ_model − stiffness · e.

    LQR: τ_model = u* (single-link gravity), stiffness K_θ.  SMC: τ_model = Ĝ (decoupled model),
    stiffness (A + F/Φ) λ inside the boundary layer.
    """
    exact = ExactModel(DESIGN).gravity_torque(np.zeros(6))
    if isinstance(controller, LQR):
        return (controller.gain_design.u_op - exact) / controller.gain_design.K[0][0]
    gains = controller.gains
    model = controller.model.gravity_torque(np.zeros(6), pose=home_pose(DESIGN))
    return (model - exact) / (gains.linear_gain_nms_per_rad * gains.lambda_per_s)


@pytest.mark.parametrize("make", [lambda t: LQR.paper(DESIGN, t), lambda t: SMC.paper(DESIGN, t)])
def test_both_controllers_hold_home_under_gravity(make):
    """From home at rest, each controller settles at the offset its gravity-model error predicts."""
    controller = make(1e-3)
    result = simulate(DESIGN, controller, references(HOLD, 1.5), SimulationSettings(**FINE))
    offset = _holding_offset(controller)
    np.testing.assert_allclose(result.joint_error_rad[-1], offset, rtol=0.05, atol=2e-6)
    # settled: the last 0.3 s stay at that offset
    assert np.abs(result.joint_error_rad[-300:] - offset).max() < 0.05 * np.abs(offset).max() + 2e-6


def test_tracking_error_shrinks_with_the_sample_time():
    """SMC (consistent model, gain k = 0.5 M/T): the tracking error of a slow path falls with T.

    Inside the boundary layer the error is the model error over the stiffness kλ, and k ∝ 1/T:
    halving T should cut the error by about half (we ask for at least 20 % per halving).  From 2 ms to 1 ms
    the converged plant gives only 18 % (1.72e-5 → 1.41e-5 rad: the law is not yet in that linear regime
    at 2 ms; a first-order plant step of 1 ms used to inflate the 2 ms figure to 2.96e-5), so the halvings
    tested start at 1 ms (0.61 and 0.55 with the converged plant).
    """
    errors = []
    for sample_time in (1e-3, 5e-4, 2.5e-4):
        k = 0.5 * 1.2e-3 / sample_time  # k T / M_ref = 0.5: A = k/3, F/Φ = 2k/3
        gains = SMCGains(lambda_per_s=18.0, switching_gain_nm=1.6, damping_nms_per_rad=k / 3,
                         boundary_layer_rad_s=1.6 / (2 * k / 3), sample_time_s=sample_time)
        controller = SMC(DESIGN, gains, estimate="consistent")
        result = simulate(DESIGN, controller, references(SLOW, 1.0, sample_time),
                          SimulationSettings(sample_time_s=sample_time, **FINE))
        settled = result.time_s > 0.5
        errors.append(np.abs(result.joint_error_rad[settled]).max())
    assert errors[1] < 0.8 * errors[0] and errors[2] < 0.8 * errors[1], errors


def test_closure_residual_stays_below_a_micron_over_an_experiment():
    """A whole case-I translation run (one period, 20 s): Baumgarte keeps the loops closed to < 1e-6 m."""
    trajectory = paper_trajectory("I", "translation")
    result = simulate(DESIGN, LQR.paper(DESIGN), references(trajectory, trajectory.period_s),
                      SimulationSettings(substeps=1))
    assert result.closure_residual_max_m < 1e-6
    assert np.abs(result.position[-1] - home_pose(DESIGN)[0]).max() < 1e-3  # back home after one period


def test_a_diverging_controller_stops_the_run_with_time_and_state():
    """The LQR with its sign flipped pushes the joints away: the run stops with a message, never a NaN table.

    (At rest at home the flipped law would balance exactly, since the single-link gravity u* equals the exact
    holding torque there; the slow path supplies the perturbation.)
    """
    class WrongSign:
        """The paper's LQR with its feedback sign flipped."""

        name, sample_time_s = "wrong sign", 1e-3
        lqr = LQR.paper(DESIGN)

        def reset(self) -> None:
            pass

        def __call__(self, measurement, reference):
            return 2 * self.lqr.gain_design.u_op - self.lqr(measurement, reference)

    wrong = WrongSign()
    with pytest.raises(SimulationDivergedError) as info:
        simulate(DESIGN, wrong, references(SLOW, 2.0), SimulationSettings())
    message = str(info.value)
    assert "t = " in message and "error_deg" in message and "theta_deg" in message
    assert 0 < info.value.time_s < 2.0


def test_the_drive_limits_the_delivered_torque():
    """A huge gain asks for more than the limit; the plant receives at most the limit (mean over a period)."""
    drive = Drive.from_design(DESIGN, torque_limit_nm=0.3)
    aggressive = PD(kp_nm_per_rad=400.0, kd_nms_per_rad=0.5, feedforward_nm=0.2071)
    step = SineTrajectory((0.005, 0.0, 0.0), (0.0, 0.0, 0.0), 20.0)
    result = simulate(DESIGN, aggressive, references(step, 0.3), SimulationSettings(max_error_rad=1.0), drive=drive)
    assert np.abs(result.torque_command_nm).max() > 0.3
    assert np.abs(result.torque_nm).max() <= 0.3 + 1e-12


def test_encoders_quantise_to_the_papers_resolution():
    result = simulate(DESIGN, LQR.paper(DESIGN), references(SLOW, 0.2), SimulationSettings())
    counts = result.theta_measured_rad / (2 * np.pi / 16384)
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(result.theta_measured_rad - result.theta_rad).max() <= np.pi / 16384 + 1e-12


@pytest.mark.parametrize("phase", [-0.49, -1 / 3, 0.3, 0.49])
def test_the_encoder_phase_moves_the_count_boundaries_and_home_still_reads_zero(phase):
    """reading = rint(θ/q + φ) q: each sample within (½ + |φ|) q of the truth, at a whole count, and home = 0."""
    quantum = 2 * np.pi / 16384
    effects = UnmodelledEffects(encoder_phase_counts=phase)
    result = simulate(DESIGN, LQR.paper(DESIGN), references(SLOW, 0.2), SimulationSettings(), effects)
    np.testing.assert_array_equal(result.theta_measured_rad,
                                  np.rint(result.theta_rad / quantum + phase) * quantum)
    home = simulate(DESIGN, LQR.paper(DESIGN), references(SineTrajectory((0, 0, 0), (0, 0, 0), 20.0), 0.01),
                    SimulationSettings(), effects)
    assert np.all(home.theta_measured_rad[0] == 0.0)
    for bad in (0.5, -0.5, np.nan):  # at half a count home would sit on a boundary
        with pytest.raises(InvalidInputError, match="encoder_phase_counts"):
            UnmodelledEffects(encoder_phase_counts=bad)


def test_coulomb_friction_sticks_a_motor_that_the_torque_cannot_break_away():
    """With τ_c above what the controller applies, the mechanism stays where it started."""
    drive = Drive.from_design(DESIGN)
    hold = ExactModel(DESIGN).gravity_torque(np.zeros(6))
    weak = PD(kp_nm_per_rad=1e-6, kd_nms_per_rad=0.0, feedforward_nm=hold + 0.02)
    effects = UnmodelledEffects(coulomb_friction_nm=0.05)
    result = simulate(DESIGN, weak, references(HOLD, 0.3), SimulationSettings(**FINE), effects, drive)
    assert np.abs(result.theta_rad).max() < 1e-9  # the exact QP: only the closures' Baumgarte drift remains
    free = simulate(DESIGN, weak, references(HOLD, 0.3), SimulationSettings(**FINE), drive=drive)
    assert np.abs(free.theta_rad).max() > 1e-4  # without friction the 0.02 N·m excess moves it


def test_unknown_payload_is_a_plant_design_the_controller_does_not_know():
    heavy = dataclasses.replace(DESIGN, payload_mass=0.2)
    light = simulate(DESIGN, LQR.paper(DESIGN), references(HOLD, 0.5), SimulationSettings(**FINE))
    loaded = simulate(heavy, LQR.paper(DESIGN), references(HOLD, 0.5), SimulationSettings(**FINE))
    # The LQR's stiffness is 80 N·m/rad: the extra holding torque 0.0268 N·m sags each joint ~3.4e-4 rad.
    sag = loaded.joint_error_rad[-1] - light.joint_error_rad[-1]
    np.testing.assert_allclose(sag, -(0.2339521 - 0.2071381) / 80.0, rtol=0.05)


def test_bad_settings_are_refused():
    with pytest.raises(InvalidInputError, match="sample_time_s"):
        SimulationSettings(sample_time_s=0.0)
    with pytest.raises(InvalidInputError, match="substeps"):
        SimulationSettings(substeps=0)
    with pytest.raises(InvalidInputError, match="engine"):
        SimulationSettings(engine="pinocchio")
    with pytest.raises(InvalidInputError, match="compiled_loop"):
        SimulationSettings(compiled_loop="yes")
    with pytest.raises(InvalidInputError, match="coulomb_friction_nm"):
        UnmodelledEffects(coulomb_friction_nm=-1.0)
    with pytest.raises(InvalidInputError, match="references"):
        simulate(DESIGN, LQR.paper(DESIGN), references(HOLD, 0.1, 2e-3), SimulationSettings())


# ----------------------------------------------------------------- Coulomb friction as a QP (proxsuite)
def test_friction_qp_is_the_closed_form_for_one_joint():
    """One joint (W = 1/J): τ_f = clip(−J u / h, ±τ_c): stick below breakaway, slip at ∓τ_c above it."""
    inertia, h, limit = 2e-3, 5e-4, 0.3
    for rate in (-2.0, -0.05, 0.0, 0.04, 1.0):
        torque = coulomb_friction_torque(np.array([[1 / inertia]]), np.array([rate]), h, limit)
        assert float(torque[0]) == pytest.approx(np.clip(-inertia * rate / h, -limit, limit), abs=1e-9)


def test_friction_qp_satisfies_coulombs_law_on_six_coupled_joints():
    """KKT of the box QP: a stuck joint (|τ| < τ_c) ends at rest, a slipping one opposes its new rate at τ_c."""
    rng = np.random.default_rng(7)
    a = rng.normal(size=(6, 6))
    inverse_inertia = a @ a.T + 3 * np.eye(6)
    rate, h, limit = np.array([1e-4, -2e-4, 3.0, -2.0, 5e-5, 1.0]), 1e-3, 0.3
    torque = coulomb_friction_torque(inverse_inertia, rate, h, limit)
    after = rate + h * inverse_inertia @ torque
    stuck = np.abs(torque) < limit - 1e-9
    assert stuck.any() and (~stuck).any()  # the draw exercises both branches
    np.testing.assert_allclose(after[stuck], 0.0, atol=1e-10)
    assert np.all(np.sign(torque[~stuck]) == -np.sign(after[~stuck]))


def test_the_compiled_friction_qp_is_the_exact_solution_proxsuite_approaches():
    """box_qp_kernel (the compiled loop's friction QP) on 500 random coupled problems: its KKT residual is
    rounding (1e-14 of the rates), it agrees with proxsuite's solve to proxsuite's own accuracy (1e-7 of τ_c:
    its eps_abs of 1e-12 is on the scaled problem), and for one joint it is the closed form clip(−J u / h)."""
    from rss6_pin.sim.step_kernels import box_qp_kernel

    rng, h = np.random.default_rng(11), 1e-3
    x, work = np.empty(6), np.empty((8, 6))
    for _ in range(500):
        a = rng.normal(size=(6, 6))
        inverse_inertia = a @ a.T + 0.05 * np.eye(6)
        rate, limit = rng.normal(size=6) * rng.uniform(0.01, 10.0), rng.uniform(0.01, 1.0)
        hessian = 0.5 * h * (inverse_inertia + inverse_inertia.T)
        assert box_qp_kernel(hessian, rate, limit, x, work) >= 0
        residual = hessian @ x + rate
        at_bound = np.abs(x) == limit
        assert np.all(np.abs(x) <= limit) and np.all(np.sign(x[at_bound]) * residual[at_bound] <= 0)
        np.testing.assert_allclose(residual[~at_bound], 0.0, atol=1e-14 * np.abs(rate).max())
        np.testing.assert_allclose(x, coulomb_friction_torque(inverse_inertia, rate, h, limit), rtol=0,
                                   atol=1e-7 * limit)
    one, work1 = np.empty(1), np.empty((8, 1))
    for rate in (-2.0, -0.05, 0.0, 0.04, 1.0):
        box_qp_kernel(np.array([[h / 2e-3]]), np.array([rate]), 0.3, one, work1)
        assert one[0] == pytest.approx(np.clip(-2e-3 * rate / h, -0.3, 0.3), rel=1e-15, abs=1e-300)


def test_stick_slip_of_one_joint_follows_the_closed_form():
    """J θ̈ = τ₀ sin t − τ_f with Coulomb friction τ_c < τ₀: stuck until τ₀ sin t₁ = τ_c, then
    ω(t) = (τ₀ (cos t₁ − cos t) − τ_c (t − t₁)) / J until ω returns to 0 at t₂, where τ₀ sin t₂ < τ_c: stuck again.

    The implicit step (:func:`coulomb_friction_torque` with W = 1/J) against that closed form: the step's error is
    O(h) in the switching instants, so the rate may differ by about (τ₀/J) h = 1e-3 rad/s at h = 1e-3 s.
    Compared up to π + t₁, where the torque breaks the joint away backwards.
    """
    inertia, tau0, limit, h = 1.0, 1.0, 0.5, 1e-3
    t1 = np.arcsin(limit / tau0)
    times = np.arange(0.0, 2 * np.pi, h)
    exact = np.maximum(0.0, (tau0 * (np.cos(t1) - np.cos(times)) - limit * (times - t1)) / inertia)
    exact[times < t1] = 0.0
    t2 = times[(times > t1 + 0.1) & (exact == 0.0)][0]
    exact[times >= t2] = 0.0  # stuck again: from t₂ on |τ₀ sin t| < τ_c until π + t₁
    assert tau0 * np.sin(t2) < limit
    rate, simulated = 0.0, np.zeros_like(times)
    for k, t in enumerate(times):
        simulated[k] = rate
        free = rate + h * tau0 * np.sin(t) / inertia
        rate = free + h * float(coulomb_friction_torque(np.array([[1 / inertia]]), np.array([free]), h, limit)[0])
    window = times < np.pi + t1 - 0.01
    np.testing.assert_allclose(simulated[window], exact[window], atol=2 * tau0 / inertia * h)


# ------------------------------------------------------------------------------------ latency
def test_latency_delays_the_delivered_torque_by_whole_samples_plus_a_fraction():
    """A torque step commanded at t = 10 T reaches the drive at 10 T + L; delivered torque = Drive.step exactly."""

    class Step:
        name, sample_time_s = "step", 1e-3

        def reset(self) -> None:
            pass

        def __call__(self, measurement, reference):
            hold = np.full(6, 0.2071)
            return hold + (0.05 if measurement.time_s >= 10e-3 - 1e-12 else 0.0)

    drive = Drive.from_design(DESIGN, bandwidth_hz=500.0)
    latency = 2.4e-3
    result = simulate(DESIGN, Step(), references(HOLD, 0.02),
                      SimulationSettings(substeps=5, latency_s=latency, **FINE), drive=drive)
    first = int(np.argmax(np.abs(result.torque_nm[:, 0] - 0.2071) > 1e-12))
    assert first == 12  # the command of sample 10 arrives 2.4 samples later, inside period 12
    start = drive.current_reference(np.full(1, 0.2071))
    late = drive.step(start, np.full(1, 0.2571), 0.6e-3)  # the part of period 12 after the switch at 0.4 T
    np.testing.assert_allclose(result.torque_nm[12, 0], 0.2071 * 0.4 + float(late.mean_torque_nm[0]) * 0.6,
                               rtol=1e-12)


def test_the_plant_steps_through_the_exact_models_public_calls():
    """ExactModel.constrained_acceleration owns its stabilised closures (the frozen chain's stay untouched) and
    motor_inverse_inertia is M(θ)⁻¹ of the independent null-space projection (motor_terms), to rounding error."""
    exact = ExactModel(DESIGN)
    before = [np.copy(c.m_baumgarte_parameters.Kp) for c in exact.chain.constraints]
    state = exact.assemble(*home_pose(DESIGN), np.array([0.01, -0.02, 0.0, 0.05, 0.0, 0.0]))
    exact.constrained_acceleration(state.q, state.v, np.full(6, 0.2), 40.0)
    mass, _ = exact.motor_terms(state)
    np.testing.assert_allclose(exact.motor_inverse_inertia(), np.linalg.inv(mass), rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal([np.copy(c.m_baumgarte_parameters.Kp) for c in exact.chain.constraints], before)
    assert exact.step_closure_residual_m() < 1e-12


# ------------------------------------------------------------------------------------ the integrator
def _ideal_pd_run(substeps: int, integrator: str, duration_s: float = 1.0) -> np.ndarray:
    """Platform positions of the paper's case I translation under a joint PD with an ideal drive (the benchmark's
    loop): only the plant's integration differs between runs."""
    exact = ExactModel(DESIGN)
    pd = PD(20.0, 0.5, exact.gravity_torque(np.zeros(6)))
    drive = Drive.from_design(DESIGN, bandwidth_hz=1e9, torque_limit_nm=1e3)
    settings = SimulationSettings(substeps=substeps, integrator=integrator, **FINE)
    return simulate(DESIGN, pd, references(paper_trajectory("I", "translation"), duration_s), settings,
                    drive=drive).position


def test_the_default_step_is_second_order_and_holds_a_micron_at_one_step_per_sample():
    """Errors against a run at 16 steps per sample: "ab2" falls 4× per halving of the step (second order; we ask
    for 3×), semi-implicit Euler 2× (first order; we ask for 1.7×), and one "ab2" step per 1 ms sample is within
    1 µm of the converged run, which Euler needs more than four steps for (module docstring)."""
    reference = _ideal_pd_run(16, "ab2")
    ab2 = [np.abs(_ideal_pd_run(n, "ab2") - reference).max() for n in (1, 2, 4)]
    euler = [np.abs(_ideal_pd_run(n, "euler") - reference).max() for n in (1, 2)]
    assert ab2[0] / ab2[1] > 3 and ab2[1] / ab2[2] > 3, ab2
    assert euler[0] / euler[1] > 1.7, euler
    assert ab2[0] < 1e-6 < euler[0], (ab2, euler)


def test_passive_motion_keeps_its_energy():
    """No friction and constant motor torques (the holding torques at home) from a small initial twist: kinetic
    plus potential energy minus the motors' work τ·(θ − θ₀) stays constant (Pinocchio's energies of the tree,
    computed apart from the integrator), to a drift that falls with the step as h² (we ask for 3× per halving; it is
    2e-5 of the kinetic energy at one step per 1 ms sample, and we ask for 1e-4)."""
    import pinocchio as pin

    frictionless = dataclasses.replace(DESIGN, viscous_friction=0.0)
    exact = ExactModel(frictionless)
    hold = exact.gravity_torque(np.zeros(6))
    start = exact.assemble(*home_pose(frictionless), np.array([0.02, -0.01, 0.01, 0.1, 0.05, -0.08]))

    class Hold:
        name, sample_time_s = "hold", 1e-3

        def reset(self) -> None:
            pass

        def __call__(self, measurement, reference):
            return hold

    def drift(substeps: int) -> float:
        from rss6_pin.sim.simulation import Plant

        settings = SimulationSettings(substeps=substeps, **FINE)
        plant = Plant(frictionless, Drive.from_design(frictionless, bandwidth_hz=1e9, torque_limit_nm=1e3), settings)
        q, v, current = start.q, start.v, plant.drive.current_reference(hold)
        energies = []
        for _ in range(300):
            kinetic = pin.computeKineticEnergy(exact.model, exact.data, q, v)
            potential = pin.computePotentialEnergy(exact.model, exact.data, q)
            energies.append(kinetic + potential - hold @ (q[exact.chain.motor_q] - start.theta))
            q, v, current, _ = plant.run(q, v, hold, current)
        return float(np.ptp(energies)), kinetic

    coarse, kinetic = drift(1)
    fine, _ = drift(2)
    assert coarse < 1e-4 * kinetic and coarse / fine > 3, (coarse, fine, kinetic)


def test_acceleration_response_is_the_difference_of_two_solves():
    """W δτ by one back-substitution equals a second constrained solve with the extra torque (the KKT is linear)."""
    exact = ExactModel(DESIGN)
    state = exact.assemble(*home_pose(DESIGN), np.array([0.01, -0.02, 0.0, 0.05, 0.0, 0.0]))
    torque, extra = np.full(6, 0.2), np.array([0.05, -0.1, 0.0, 0.2, 0.01, -0.03])
    second = exact.constrained_acceleration(state.q, state.v, torque + extra, 40.0)
    first = exact.constrained_acceleration(state.q, state.v, torque, 40.0)
    np.testing.assert_allclose(exact.acceleration_response(extra), second - first, atol=1e-10)
    both = exact.acceleration_response(np.stack([extra, 2 * extra], axis=1))
    np.testing.assert_allclose(both[:, 1], 2 * both[:, 0], rtol=1e-12, atol=1e-12)


def test_a_run_starts_at_rest_or_moving_with_the_reference():
    """start="reference" assembles the first state with the reference's twist: its motor rates are θ̇_d(0) (J ξ,
    to rounding); start="rest" leaves them zero; anything else is refused."""
    from rss6_pin.sim.simulation import Plant, _Loop, _reference_samples

    refs = references(paper_trajectory("I", "translation"), 0.01)
    for start, expected in (("rest", np.zeros(6)), ("reference", refs.theta_dot[0])):
        settings = SimulationSettings(start=start)
        plant = Plant(DESIGN, Drive.from_design(DESIGN), settings, UnmodelledEffects())
        twist = refs.poses.twist[0] if start == "reference" else None
        loop = _Loop(plant, PD(20.0, 0.5), _reference_samples(refs), refs.poses.time_s, None, twist)
        np.testing.assert_allclose(loop.v[plant.exact.chain.motor_v], expected, rtol=1e-12, atol=1e-15)
    with pytest.raises(InvalidInputError, match="start"):
        SimulationSettings(start="moving")
