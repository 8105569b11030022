"""The waveform signature of a tracking error, on synthetic series with known answers and on the paper's tables."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rss6_pin.analysis.reproduction.experiments import METRICS, PAPER_KEY
from rss6_pin.analysis.reproduction.signature import limit_cycle, paper_signature, signature
from rss6_pin.paper import TABLES as PAPER_TABLES

T = 1e-3
OMEGA = math.pi / 10
TIME = np.arange(0.0, 2 * math.pi / OMEGA, T)  # one period
RATE = 0.03 * OMEGA * np.cos(OMEGA * TIME)  # ẋ_d of x_d = 0.03 sin(ωt)


def test_a_pure_lag_is_a_sine_at_the_reference_frequency_with_that_lag():
    """x(t) = x_d(t − 0.2 s) to first order: e = −0.2 ẋ_d, crest √2, mean 0, all its power at ω."""
    shape = signature(-0.2 * RATE, RATE, T, OMEGA)
    assert shape["crest"] == pytest.approx(math.sqrt(2), rel=1e-4)
    assert abs(shape["mean_over_rms"]) < 1e-9 and shape["lag_s"] == pytest.approx(0.2, rel=1e-12)
    assert shape["share_at_reference"] == pytest.approx(1.0, abs=1e-9)


def test_a_square_wave_at_20_hz_is_a_limit_cycle_signature():
    """A ±1e-4 square at 20 Hz: crest 1, no power at the reference frequency, no lag to speak of."""
    error = 1e-4 * np.sign(np.sin(2 * math.pi * 20 * TIME + 0.1))
    shape = signature(error, RATE, T, OMEGA)
    assert shape["crest"] == pytest.approx(1.0, rel=1e-9)
    assert shape["share_at_reference"] < 1e-3 and abs(shape["lag_s"]) < 1e-3
    assert limit_cycle(shape["share_at_reference"], 0.9) and not limit_cycle(shape["share_at_reference"], 0.0)


def test_white_noise_spreads_its_power_and_a_short_run_has_no_share():
    """Gaussian noise: crest about 3-5 over 20 000 samples, a share at ω near its bandwidth fraction; a run shorter
    than one period cannot resolve ω (None)."""
    noise = np.random.default_rng(0).standard_normal(len(TIME))
    shape = signature(noise, RATE, T, OMEGA)
    assert 3.0 < shape["crest"] < 5.5 and shape["share_at_reference"] < 0.01
    assert signature(noise[:1000], RATE[:1000], T, OMEGA)["share_at_reference"] is None


@pytest.mark.parametrize("key", sorted(PAPER_TABLES), ids=lambda k: "-".join(k))
def test_the_papers_signature_is_a_sine_read_as_a_lag(key):
    """The paper's 16 series have crests 1.38-1.49 (a sine: 1.41); the lag is amplitude / (A ω), computed here by
    hand from the printed figures of the first component."""
    case, kind, _ = key
    amplitude, omega = (0.03 if kind == "translation" else 5.0), (math.pi / 10 if case == "I" else math.pi / 15)
    keys = tuple(PAPER_KEY[name] for name in METRICS[kind])
    shape = paper_signature(PAPER_TABLES[key], keys, kind, amplitude, omega)
    assert 1.38 <= shape["crest"] <= 1.49
    figures = PAPER_TABLES[key]
    first = (abs(figures[keys[0]]) + abs(figures[keys[2]])) / 2 / (amplitude * omega)
    second = (abs(figures[keys[1]]) + abs(figures[keys[3]])) / 2 / (amplitude * omega)
    assert shape["lag_s"] == pytest.approx((first + second) / 2, rel=1e-12)


def test_a_time_offset_logs_a_perfect_tracker_with_the_lag_of_its_offset():
    """A perfect tracker (θ_m = θ_d) whose measurement is logged δ late (Assumptions.log_time_offset_s): the
    Eq. (40) error pairs θ_d(t) with the reference of t + δ, so it is x_d(t) − x_d(t + δ) = A sin ωt − A sin ω(t + δ)
    (of amplitude 2 A sin(ωδ/2)) to first order in the step Δx = A ω δ ≈ 0.1 mm, and its signature's lag is
    sin(ωδ)/ω.  The second-order term of the inverse kinematics is about Δx / (2 l) ≈ 1e-3 of it for links of
    l ≈ 5 cm: the tolerance is ten times that."""
    from rss6_pin import Design
    from rss6_pin.analysis.reproduction.experiments import logged_references, platform_errors
    from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
    from rss6_pin.sim.simulation import SimulationResult, SimulationSettings

    design, trajectory, offset = Design.paper(), paper_trajectory("I", "translation"), 0.01
    times = np.arange(0.0, trajectory.period_s, 0.01)
    references = joint_reference(design, trajectory.sample(design, times))
    poses = references.poses
    tracker = SimulationResult(times, references.theta_rad, references.theta_rad, references.theta_rad,
                               np.zeros_like(times), np.zeros_like(times), poses.position, poses.rotation, 0.0,
                               SimulationSettings())
    logged = logged_references(design, trajectory, times, offset)
    estimated, true = platform_errors(design, tracker, references, logged)
    amplitude, omega = trajectory.amplitude_position_m[0], trajectory.frequency_rad_s
    expected = amplitude * (np.sin(omega * times) - np.sin(omega * (times + offset)))
    scale = 2 * amplitude * math.sin(omega * offset / 2)
    np.testing.assert_allclose(estimated[:, 0], expected, rtol=0, atol=1e-2 * scale)
    np.testing.assert_allclose(true, 0.0, atol=1e-15)  # the true error knows no log
    shape = signature(estimated[:, 0], logged.poses.twist[:, 0], 0.01, omega)
    assert shape["lag_s"] == pytest.approx(math.sin(omega * offset) / omega, rel=1e-3)
