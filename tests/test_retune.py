"""The SMC retuned from computed bounds: the estimates, Φ held or scaled, the certificate, and the bounds refused."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rss6_pin import Design, forward_kinematics
from rss6_pin.analysis.executor import Executor
from rss6_pin.analysis.model_error.bounds_search import compute_bounds
from rss6_pin.analysis.model_error.error_region import ErrorRegion, default_region
from rss6_pin.analysis.model_error.error_terms import ErrorEvaluator
from rss6_pin.analysis.model_error.search_settings import QUICK as QUICK_SEARCH
from rss6_pin.analysis.reproduction.experiments import RunSpec, make_controller, run_experiment
from rss6_pin.analysis.reproduction.job import QUICK, run_retune
from rss6_pin.analysis.reproduction.retune import (
    PAPER_SMC,
    SMCTuning,
    certificate_record,
    checked_bounds,
    load_declared_bounds,
    region_bounds,
)
from rss6_pin.controllers.smc import SMC, SMCGains
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.poses import PoseBox
from rss6_pin.paper import SMC_ETA_NM
from rss6_pin.records import to_json
from rss6_pin.sim.assumptions import Assumptions
from rss6_pin.sim.control import JointReference, Measurement

DESIGN = Design.paper()
BOUND = (0.48,) * 6  # about the paper variant's bound over the declared region [N·m]


def short_run(tuning: SMCTuning, duration_s: float = 0.6, **kw):
    """Case I translation over ``duration_s`` with ``tuning``, certified."""
    return run_experiment(RunSpec("I", "translation", "SMC", duration_s, smc=tuning, certify=True, **kw))[0]


def test_phi_held_retune_differs_from_the_papers_smc_and_lowers_its_chatter():
    """F = bound + η < 1.6 with Φ held softens the switching term: less chatter than the paper's SMC, whereas Φ
    scaled with F keeps F/Φ, and so the whole loop inside the layer, the paper SMC's (to rounding)."""
    paper = short_run(PAPER_SMC)
    held = short_run(SMCTuning("bound-held", "paper", BOUND, "held", "declared"))
    scaled = short_run(SMCTuning("bound-scaled", "paper", BOUND, "scaled", "declared"))
    assert held.estimated != paper.estimated
    assert held.chatter_rms_nm < 0.8 * paper.chatter_rms_nm
    assert scaled.chatter_rms_nm == pytest.approx(paper.chatter_rms_nm, rel=1e-6)
    assert held.smc["switching_gain_nm"] == pytest.approx(np.add(BOUND, SMC_ETA_NM))
    assert held.smc["boundary_layer_rad_s"] == paper.smc["boundary_layer_rad_s"]


def test_smc_gains_retuned_holds_or_scales_the_boundary_layer():
    """Held: the paper's Φ on every joint; scaled: Φ_i ∝ F_i with the paper's slope F/Φ."""
    paper = SMCGains.paper()
    held = SMCGains.retuned(BOUND, boundary_layer="held")
    scaled = SMCGains.retuned(BOUND, boundary_layer="scaled")
    np.testing.assert_array_equal(held.boundary_layer_rad_s, paper.boundary_layer_rad_s)
    np.testing.assert_allclose(scaled.switching_gain_nm / scaled.boundary_layer_rad_s,
                               paper.switching_gain_nm / paper.boundary_layer_rad_s, rtol=1e-12)
    with pytest.raises(InvalidInputError, match="boundary_layer"):
        SMCGains.retuned(BOUND, boundary_layer="wide")


def test_the_exact_estimate_is_the_exact_model_at_the_state_it_was_called_with():
    """The SMC with estimate="exact" records τ̂ = M q̈_r + h of ExactModel.motor_terms at the measured state (its
    NumPy reference, assembled from the same θ, θ̇)."""
    controller = SMC(DESIGN, SMCGains.paper(), estimate="exact", record=True)
    theta = np.array([0.03, -0.02, 0.05, 0.01, -0.04, 0.02])
    theta_dot = np.array([0.2, -0.1, 0.05, 0.3, -0.2, 0.1])
    position, rotation = forward_kinematics(DESIGN, theta)
    reference = JointReference(theta + 0.001, theta_dot * 0.9, np.full(6, 0.5), position, rotation)
    controller(Measurement(0.0, theta, theta_dot), reference)
    record = controller.history()
    exact = ExactModel(DESIGN)
    mass, bias = exact.motor_terms(exact.assemble_motors(theta, theta_dot, engine="numpy"), engine="numpy")
    qdd_r = reference.theta_ddot - 18.0 * (theta_dot - reference.theta_dot)
    np.testing.assert_allclose(record.reference_acceleration[0], qdd_r, rtol=0, atol=1e-12)
    np.testing.assert_allclose(record.estimate_nm[0], mass @ qdd_r + bias, rtol=0, atol=1e-12)


def test_the_certificate_of_a_run_is_the_same_from_its_record_and_from_both_models_again():
    """max |Δf_i| along a run: from what the SMC recorded (the job's way) and by evaluating the decoupled and the
    exact models again at the measured states the simulation logged, with the NumPy references."""
    tuning = SMCTuning("bound-held", "paper", BOUND, "held", "declared")
    spec = RunSpec("II", "translation", "SMC", 0.15, smc=tuning, certify=True)
    run = run_experiment(spec)[0]
    # again, independently: the logged measured angles, their backward-difference rates, both models
    from rss6_pin.analysis.reproduction.experiments import plant_design, simulation_inputs
    from rss6_pin.dynamics.motor import Drive
    from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
    from rss6_pin.sim.simulation import simulate

    settings, effects = simulation_inputs(spec.assumptions, spec.substeps)
    times = np.arange(0.0, spec.duration_s, settings.sample_time_s)
    references = joint_reference(DESIGN, paper_trajectory("II", "translation").sample(DESIGN, times))
    plant = plant_design(spec)
    drive = Drive.from_design(plant, spec.assumptions.current_loop_bandwidth_hz, spec.assumptions.torque_limit_nm,
                              spec.assumptions.motor_model)
    result = simulate(plant, make_controller(spec), references, settings, effects, drive)
    measured = result.theta_measured_rad
    rate = np.vstack([np.zeros(6), np.diff(measured, axis=0) / settings.sample_time_s])
    gains = tuning.gains(spec.assumptions)
    model, exact = DecoupledModel(DESIGN, "paper"), ExactModel(plant)
    delta = np.empty_like(measured)
    for k in range(len(measured)):
        qdd_r = references.theta_ddot[k] - gains.lambda_per_s * (rate[k] - references.theta_dot[k])
        terms = model.evaluate(measured[k], rate[k], engine="numpy")
        mass, bias = exact.motor_dynamics(measured[k], rate[k], engine="numpy")
        delta[k] = (terms.mass_matrix @ qdd_r + terms.bias) - (mass @ qdd_r + bias)
    again = certificate_record(delta, gains)
    np.testing.assert_allclose(run.smc["certificate"]["max_delta_f_nm"], again["max_delta_f_nm"], rtol=1e-6)
    assert run.smc["certificate"]["ratio"] == pytest.approx(again["ratio"], rel=1e-6)


def test_a_payload_beyond_the_bounds_range_breaks_the_certificate_and_none_breaks_nothing():
    """The exact estimate knows no payload: with none its Δf is zero (to rounding); with 0.5 kg, beyond the 0-0.2 kg
    its F was bounded for, |Δf| exceeds F − η and the run is marked outside its guarantee."""
    exact = SMCTuning("exact-held", "exact", (0.055,) * 6, "held", "declared")
    none = short_run(exact, 0.3)
    assert none.smc["certificate"]["ratio_max"] < 1e-12 and none.smc["certificate"]["within_guarantee"]  # rounding
    heavy = short_run(exact, 0.3, payload_kg=0.5)
    assert heavy.smc["certificate"]["ratio_max"] > 1.0 and not heavy.smc["certificate"]["within_guarantee"]
    assert heavy.smc["unknown_payload_kg"] == pytest.approx(0.5)


def test_the_exact_estimates_error_at_rest_is_the_payloads_weight_by_virtual_work():
    """Δf of the exact estimate at rest (ξ = 0, ξ̇ = 0) is −m g ∂z/∂θ_i of the payload point: its weight through
    the finite-difference derivative of forward kinematics (an independent derivation), and linear in m."""
    evaluator = ErrorEvaluator(DESIGN, (0.0, 0.2), ("exact",))
    terms = evaluator.terms(np.zeros((1, 6)), np.zeros((1, 6)), with_gravity=True)
    delta = (terms.offset[0, 1, 0])  # estimate (no payload) minus the exact model with 0.2 kg, at rest
    offset = np.asarray(DESIGN.payload_offset)
    step, dz = 1e-6, np.empty(6)
    for i in range(6):
        heights = []
        for sign in (1, -1):
            theta = np.zeros(6)
            theta[i] = sign * step
            p, r = forward_kinematics(DESIGN, theta)
            heights.append((p + r @ offset)[2])
        dz[i] = (heights[0] - heights[1]) / (2 * step)
    np.testing.assert_allclose(delta, -0.2 * DESIGN.gravity_mps2 * dz, rtol=1e-6, atol=1e-9)
    assert np.all(terms.offset[0, 0, 0] == 0.0)  # the nominal end: no error at all


def test_exact_estimate_needs_a_payload_range_from_zero():
    with pytest.raises(InvalidInputError, match="payload_mass_range_kg"):
        ErrorEvaluator(DESIGN, (0.1, 0.2), ("exact",))


@pytest.fixture(scope="module")
def bounds_file(tmp_path_factory):
    """A bounds.json of the paper's design over the declared region, for all three estimates (quick search)."""
    found = region_bounds(DESIGN, default_region(), ("paper", "consistent", "exact"), QUICK_SEARCH)
    path = tmp_path_factory.mktemp("bounds") / "bounds.json"
    path.write_text(to_json([b.to_dict() for b in found]))
    return path


def _edited(path, tmp_path, edit):
    entries = json.loads(path.read_text())
    for entry in entries:
        edit(entry)
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(entries))
    return out


def test_bounds_of_another_design_are_refused_naming_the_fields(bounds_file, tmp_path):
    other = dataclasses.replace(DESIGN, l1=DESIGN.l1 * 1.05)
    with pytest.raises(InvalidInputError, match=r"\.design.*l1"):
        load_declared_bounds(bounds_file, other)


def test_bounds_without_a_design_record_are_refused(bounds_file, tmp_path):
    path = _edited(bounds_file, tmp_path, lambda e: e.pop("design"))
    with pytest.raises(InvalidInputError, match="must name the design"):
        load_declared_bounds(path, DESIGN)


def test_bounds_of_a_region_that_misses_the_experiments_are_refused(bounds_file):
    bounds = load_declared_bounds(bounds_file, DESIGN)
    small = ErrorRegion(PoseBox(np.zeros((3, 2)), np.zeros((3, 2))), (0.0,) * 6, (0.0,) * 6)
    narrowed = {k: dataclasses.replace(b, region=small) for k, b in bounds.items()}
    with pytest.raises(InvalidInputError, match=r"region.*must contain the experiments"):
        checked_bounds(narrowed, DESIGN)


@pytest.mark.parametrize("values, rule", [
    ([0.4, float("nan"), 0.4, 0.4, 0.4, 0.4], "six finite bounds"),
    ([0.4, -0.1, 0.4, 0.4, 0.4, 0.4], "six finite bounds"),
    ([0.4] * 5, "six finite bounds"),
], ids=["nan", "negative", "five"])
def test_bad_bound_values_are_refused(bounds_file, tmp_path, values, rule):
    path = _edited(bounds_file, tmp_path, lambda e: e.update(F_per_joint_nm=values))
    with pytest.raises(InvalidInputError, match=rule):
        load_declared_bounds(path, DESIGN)


def test_rss6_retune_runs_the_smcs_of_a_bounds_file_with_their_certificates(bounds_file, tmp_path):
    """The standalone job on the quick preset: six SMCs per experiment, the break case, every record with its F,
    Φ, region and certificate, and the report with its table and figure."""
    settings = dataclasses.replace(QUICK, duration_fraction=0.01)
    summary = run_retune(tmp_path / "out", load_declared_bounds(bounds_file, DESIGN), DESIGN, settings,
                         Executor(workers=2))
    rows = summary.rows
    assert {r["tuning"] for r in rows} == {"paper", "bound-held", "bound-scaled", "envelope-held",
                                           "consistent-held", "exact-held"}
    assert len(rows) == 4 * 6
    for r in rows:
        assert len(r["switching_gain_nm"]) == 6 and len(r["certificate_ratio"]) == 6
        assert r["within_guarantee"] == (r["certificate_ratio_max"] <= 1.0)
    tables = json.loads((tmp_path / "out" / "tables.json").read_text())
    broken = tables["retune"]["rows"]["declared-0.5kg"]
    assert len(broken) == 1 and not broken[0]["within_guarantee"]
    assert set(tables["retune"]["bounds"]) == {"declared", "I_translation", "I_orientation", "II_translation",
                                               "II_orientation"}
    report = (tmp_path / "out" / "report.md").read_text()
    assert "retune.png" in report and "within guarantee" in report
    assert (tmp_path / "out" / "runs" / "I_translation_SMC-bound-held_declared.npz").is_file()
    assert Assumptions().to_dict() == tables["assumptions"]


def test_compute_bounds_of_the_exact_estimate_scales_with_the_payload_range():
    """The exact estimate's error is the payload's torque, linear in its mass: at the same poses, the bound of a
    0-0.1 kg range is half that of 0-0.2 kg."""
    region = default_region()
    small = dataclasses.replace(region, payload_mass_range_kg=(0.0, 0.1))
    settings = dataclasses.replace(QUICK_SEARCH, samples=50, refine_starts=1, refine_rounds=0)
    full = compute_bounds(DESIGN, region, ("exact",), settings).bounds[0]
    half = compute_bounds(DESIGN, small, ("exact",), settings).bounds[0]
    np.testing.assert_allclose(half.F_per_joint_nm, full.F_per_joint_nm / 2, rtol=1e-9)
