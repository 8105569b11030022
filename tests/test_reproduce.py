"""The reproduction job: metrics, Eq. (40), the friction search, the speed limit, and the outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rss6_pin import Design, forward_kinematics, inverse_kinematics
from rss6_pin.analysis.experiments import table_metrics
from rss6_pin.analysis.feasibility import highest_feasible_frequency
from rss6_pin.analysis.reproduce import FrictionSearch, ReproduceOptions, reproduce
from rss6_pin.errors import InvalidInputError, OutputError
from rss6_pin.exact import ExactModel
from rss6_pin.jacobian import jacobian
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.rotations import log_so3
from rss6_pin.trajectory import paper_trajectory

DESIGN = Design.paper()


def test_table_metrics_of_a_sine_are_its_amplitude_and_half_its_square():
    t = np.linspace(0, 2 * np.pi, 100001)
    errors = np.zeros((len(t), 6))
    errors[:, 0], errors[:, 1] = 1e-3 * np.sin(t), -2e-3 * np.sin(t)
    errors[:, 3], errors[:, 4] = np.radians(0.1) * np.sin(t), np.radians(0.2) * np.cos(t)
    m = table_metrics(errors, "translation")
    assert m["max_x_m"] == pytest.approx(1e-3) and m["min_y_m"] == pytest.approx(-2e-3)
    assert m["mse_x"] == pytest.approx(0.5e-6, rel=1e-4)
    o = table_metrics(errors, "orientation")
    assert o["max_phi_deg"] == pytest.approx(0.1) and o["min_theta_deg"] == pytest.approx(-0.2)
    assert o["mse_theta"] == pytest.approx(0.02, rel=1e-4)
    assert set(m) == set(PAPER_TABLES[("I", "translation", "LQR")])
    assert set(o) == set(PAPER_TABLES[("I", "orientation", "LQR")])


def test_eq40_estimate_is_the_true_error_to_first_order():
    """A joint error δθ moves the platform by J⁻¹ δθ (position and small rotation), up to O(δθ²)."""
    p_d, r_d = forward_kinematics(DESIGN, np.radians([1.0, -2.0, 0.5, 1.5, -1.0, 0.0]))
    delta = np.radians(0.02) * np.array([1.0, -0.5, 0.3, 0.8, -1.0, 0.2])
    p, r = forward_kinematics(DESIGN, inverse_kinematics(DESIGN, p_d, r_d) + delta, guess=(p_d, r_d))
    estimated = np.linalg.solve(jacobian(DESIGN, p_d, r_d), delta)
    true = np.concatenate([p - p_d, log_so3(r @ r_d.T)])
    np.testing.assert_allclose(estimated, true, atol=1e-3 * np.abs(true).max())  # δθ ~ 3e-4 rad: O(δθ) relative


def test_friction_search_brackets_a_monotone_target():
    """On a synthetic metric τ², four rounds of two probes put τ within the 3⁻⁴ log-bracket of the answer."""
    search = FrictionSearch(target=0.04, upper_nm=1.0, rounds=4)
    while not search.finished:
        search.update({probe: probe**2 for probe in search.probes()})
    friction, value, reached = search.best()
    assert value == pytest.approx(friction**2)
    bracket = np.log(1.0 / 1e-3) / 3**4
    assert abs(np.log(friction / 0.2)) < 2 * bracket
    assert reached


def test_friction_search_treats_a_diverged_run_as_too_much():
    search = FrictionSearch(target=1.0, upper_nm=1.0, rounds=1)
    low, high = search.probes()
    search.update({low: 0.1, high: np.inf})
    assert (search.lower_nm, search.upper_nm) == (low, high)


def test_the_highest_feasible_frequency_puts_the_peak_torque_at_the_limit():
    """At ω_max the exact feed-forward torque along the path peaks at the torque limit (to the phase grid)."""
    trajectory = paper_trajectory("I", "orientation")
    limit = 0.3
    omega = highest_feasible_frequency(DESIGN, trajectory, limit, phases=60)
    assert omega > trajectory.frequency_rad_s
    model = ExactModel(DESIGN)
    samples = trajectory.with_frequency(omega).sample(DESIGN, np.linspace(0, 2 * np.pi / omega, 60, endpoint=False))
    peak = max(np.abs(model.inverse_dynamics(p, r, xi, xid)).max() for p, r, xi, xid in
               zip(samples.position, samples.rotation, samples.twist, samples.twist_dot, strict=True))
    assert peak == pytest.approx(limit, rel=1e-6)


def test_bad_options_are_refused_before_work():
    with pytest.raises(InvalidInputError, match="duration_fraction"):
        ReproduceOptions(duration_fraction=0.0)
    with pytest.raises(InvalidInputError, match="fit_rounds"):
        ReproduceOptions(fit_rounds=0)
    with pytest.raises(OutputError, match="out"):
        reproduce("/proc/rss6-cannot-write-here", ReproduceOptions(duration_fraction=0.01))


def test_a_tiny_reproduction_writes_every_output(tmp_path):
    """0.5 % of each period and one fit round: the whole pipeline, its schema and its files."""
    options = ReproduceOptions(duration_fraction=0.005, fit_rounds=1, bounds_F_nm=(0.5,) * 6, workers=2)
    messages = []
    tables = reproduce(tmp_path, options, progress=messages.append)
    on_disk = json.loads((tmp_path / "tables.json").read_text())
    assert on_disk["runs"] == json.loads(json.dumps(tables["runs"]))
    runs = on_disk["runs"]
    assert len(runs) == 4 * 3 * 2  # LQR, SMC, SMC-retuned on the ideal and the fitted plant, 4 trajectories
    assert {r["controller"] for r in runs} == {"LQR", "SMC", "SMC-retuned"}
    for run in runs:
        assert "diverged" not in run
        assert set(run["estimated"]) == set(run["true"])
        if run["controller"] != "SMC-retuned":
            assert set(run["paper"]) == set(run["estimated"])
    assert on_disk["closure_residual_max_m"] < 1e-6
    assert len(on_disk["feasible_frequency"]) == 4
    for name in ("report.md", "report.html", "errors_caseI_translation_ideal.png", "retuned_smc_fitted.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert "Table II" in (tmp_path / "report.md").read_text()
    assert any("fit round 1" in m for m in messages)
