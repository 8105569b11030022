"""The compiled closed loop (rss6_pin.sim.loop_kernels) against simulate's Python loop (``compiled_loop=False``: the
controller called from Python, Pinocchio's integrate, proxsuite's friction QP), over latency, substeps, detent,
encoder phase and noise, Coulomb friction, the drive's command paths (torque gain, rate source) and both
controllers with a static law."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rss6_pin import Design
from rss6_pin.controllers.base import PD
from rss6_pin.controllers.lqr import LQR
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.errors import SimulationDivergedError
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.sim import loop_kernels as lk
from rss6_pin.sim.simulation import SimulationSettings, UnmodelledEffects, simulate

DESIGN = Design.paper()
FINE = 2**40  # encoder counts per revolution fine enough that no count flips between the two loops' roundings


def _references(duration_s: float, trajectory: str = "translation"):
    times = np.arange(0.0, duration_s, 1e-3)
    return joint_reference(DESIGN, paper_trajectory("I", trajectory).sample(DESIGN, times))


def _both(controller, duration_s=0.4, settings=None, effects=None, trajectory="translation", drive=None):
    settings = settings or SimulationSettings(counts_per_rev=FINE)
    references = _references(duration_s, trajectory)
    return [simulate(DESIGN, controller, references, dataclasses.replace(settings, compiled_loop=compiled), effects,
                     drive) for compiled in (True, False)]


def _pd() -> PD:
    return PD(20.0, 0.5, ExactModel(DESIGN).gravity_torque(np.zeros(6)))


CASES = {
    "default": (SimulationSettings(counts_per_rev=FINE), None, None),
    "latency 2.4 samples, 3 substeps": (SimulationSettings(counts_per_rev=FINE, latency_s=2.4e-3, substeps=3), None,
                                        None),
    "detent and encoder phase": (SimulationSettings(counts_per_rev=FINE),
                                 UnmodelledEffects(detent_torque_nm=0.01, encoder_phase_counts=0.3), None),
    "torque gain 0.6": (SimulationSettings(counts_per_rev=FINE), None, Drive.from_design(DESIGN, torque_gain=0.6)),
    "rate source, latency 1.5 samples": (SimulationSettings(counts_per_rev=FINE, latency_s=1.5e-3), None,
                                         Drive.from_design(DESIGN, rate_gain_rad_s_per_nm=0.5)),
    "Coulomb friction 0.03 N·m": (SimulationSettings(counts_per_rev=FINE), UnmodelledEffects(coulomb_friction_nm=0.03),
                                  None),
    "encoder noise": (SimulationSettings(counts_per_rev=FINE), UnmodelledEffects(encoder_noise_counts=2e6, seed=3),
                      None),
}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("make", [_pd, lambda: LQR.paper(DESIGN)], ids=["PD", "LQR"])
def test_the_compiled_loop_is_the_python_loop(case, make):
    settings, effects, drive = CASES[case]
    compiled, python = _both(make(), settings=settings, effects=effects, trajectory="orientation", drive=drive)
    np.testing.assert_allclose(compiled.theta_rad, python.theta_rad, rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled.position, python.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.rotation, python.rotation, rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled.torque_command_nm, python.torque_command_nm, rtol=0, atol=1e-7)
    np.testing.assert_allclose(compiled.torque_nm, python.torque_nm, rtol=0, atol=1e-7)
    np.testing.assert_allclose(compiled.theta_measured_rad, python.theta_measured_rad, rtol=0, atol=1e-11)
    assert compiled.closure_residual_max_m == pytest.approx(python.closure_residual_max_m, rel=1e-6, abs=1e-16)


@pytest.mark.parametrize("make", [_pd, lambda: LQR.paper(DESIGN)], ids=["PD", "LQR"])
def test_a_static_linear_law_runs_compiled_in_chunks_of_100_samples(monkeypatch, make):
    """The comparisons above compare two loops: the compiled one does run, every sample of it, with progress
    reported per 100 samples as the Python loop reports it."""
    real, chunks, reported = lk.samples_kernel, [], []

    def counting(begin, end, *args):
        chunks.append((begin, end))
        return real(begin, end, *args)

    monkeypatch.setattr(lk, "samples_kernel", counting)
    simulate(DESIGN, make(), _references(0.25), progress=reported.append)
    assert chunks == [(0, 100), (100, 200), (200, 250)] and reported == [100, 100]


def test_the_papers_encoders_read_the_same_counts():
    """At 16384 counts per revolution both loops read the same counts over the paper's case I translation, so
    their measured angles are equal exactly and everything else to rounding."""
    compiled, python = _both(LQR.paper(DESIGN), duration_s=1.0, settings=SimulationSettings())
    np.testing.assert_array_equal(compiled.theta_measured_rad, python.theta_measured_rad)
    np.testing.assert_allclose(compiled.theta_rad, python.theta_rad, rtol=0, atol=1e-12)


def test_a_diverging_law_stops_both_loops_with_the_same_message():
    """A law that pushes away (negative stiffness) breaks the joint-error limit: the same error, time and state."""
    runaway = PD(1e-3, 0.0, ExactModel(DESIGN).gravity_torque(np.zeros(6)) + 0.5)
    errors = []
    for compiled in (True, False):
        with pytest.raises(SimulationDivergedError) as info:
            simulate(DESIGN, runaway, _references(2.0), SimulationSettings(counts_per_rev=FINE, compiled_loop=compiled))
        errors.append(str(info.value))
    assert errors[0] == errors[1] and "exceeds" in errors[0]


def test_a_refused_step_hands_the_run_to_the_python_loop(monkeypatch):
    """Where the compiled solve refuses a step (a leg at its serial singularity), the Python loop goes on from that
    sample with the state handed over (q, v, the drive's currents, the second-order step's history): forced here at
    sample 150, the run equals the Python loop's throughout."""
    real = lk.samples_kernel

    def refusing(begin, end, *args):
        if end <= 150:
            return real(begin, end, *args)
        reached, status = real(begin, 150, *args)
        return reached, (lk.SINGULAR if status == lk.RAN else status)

    monkeypatch.setattr(lk, "samples_kernel", refusing)
    compiled, python = _both(_pd(), settings=SimulationSettings(counts_per_rev=FINE, latency_s=1.5e-3))
    np.testing.assert_allclose(compiled.theta_rad, python.theta_rad, rtol=0, atol=1e-11)
    np.testing.assert_allclose(compiled.torque_nm, python.torque_nm, rtol=0, atol=1e-7)


def test_a_controller_without_a_compiled_law_and_friction_keep_the_python_loop(monkeypatch):
    """The SMC on the exact estimate (no compiled law), Euler, Pinocchio's solve and compiled_loop=False never
    reach the kernel."""
    from rss6_pin.controllers.smc import SMC

    def forbidden(*args):
        raise AssertionError("the compiled loop ran")

    monkeypatch.setattr(lk, "samples_kernel", forbidden)
    references = _references(0.05)
    simulate(DESIGN, SMC.paper(DESIGN, estimate="exact"), references)
    for settings, effects in [(SimulationSettings(integrator="euler"), None),
                              (SimulationSettings(engine="numpy"), None),
                              (SimulationSettings(compiled_loop=False), None)]:
        simulate(DESIGN, _pd(), references, settings, effects)
