"""The reproduction job: metrics, Eq. (40), the friction search, the speed limit, and the outputs."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rss6_pin import Design, forward_kinematics, inverse_kinematics
from rss6_pin.analysis.executor import Executor
from rss6_pin.analysis.model_error.search_settings import QUICK as QUICK_SEARCH
from rss6_pin.analysis.reproduction import job as reproduce_module
from rss6_pin.analysis.reproduction.candidates import CANDIDATES, FIT_TARGETS, ranked
from rss6_pin.analysis.reproduction.experiments import PAPER_KEY, RunResult, RunSpec, table_metrics
from rss6_pin.analysis.reproduction.feasibility import highest_feasible_frequency
from rss6_pin.analysis.reproduction.fitting import ScalarSearch
from rss6_pin.analysis.reproduction.job import ReproduceSettings, run_reproduce
from rss6_pin.analysis.reproduction.sensitivity import FACTORS
from rss6_pin.cli.app import main
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError, OutputError
from rss6_pin.kinematics.jacobian import jacobian
from rss6_pin.kinematics.rotations import log_so3
from rss6_pin.kinematics.trajectory import paper_trajectory
from rss6_pin.paper import SMC_ETA_NM, SMC_SWITCHING_GAIN_NM
from rss6_pin.paper import TABLES as PAPER_TABLES
from rss6_pin.sim.assumptions import Assumptions, rate_quantum_rad_s

DESIGN = Design.paper()
FIT_TARGET = FIT_TARGETS["LQR"]  # the primary fit's figure


def test_table_metrics_of_a_sine_are_its_amplitude_and_half_its_square():
    """Max/min of a sine are ±its amplitude, its MSE a²/2: in m² for positions, in deg·rad (deg² × π/180) for angles."""
    t = np.linspace(0, 2 * np.pi, 100001)
    errors = np.zeros((len(t), 6))
    errors[:, 0], errors[:, 1] = 1e-3 * np.sin(t), -2e-3 * np.sin(t)
    errors[:, 3], errors[:, 4] = np.radians(0.1) * np.sin(t), np.radians(0.2) * np.cos(t)
    m = table_metrics(errors, "translation")
    assert m["max_x_m"] == pytest.approx(1e-3) and m["min_y_m"] == pytest.approx(-2e-3)
    assert m["mse_x_m2"] == pytest.approx(0.5e-6, rel=1e-4)
    o = table_metrics(errors, "orientation")
    assert o["max_phi_deg"] == pytest.approx(0.1) and o["min_theta_deg"] == pytest.approx(-0.2)
    assert o["mse_theta_deg_rad"] == pytest.approx(0.02 * np.pi / 180, rel=1e-4)
    assert {PAPER_KEY[k] for k in m} == set(PAPER_TABLES[("I", "translation", "LQR")])
    assert {PAPER_KEY[k] for k in o} == set(PAPER_TABLES[("I", "orientation", "LQR")])


@pytest.mark.parametrize("key", sorted(PAPER_TABLES), ids=lambda k: "-".join(k))
def test_the_papers_mses_are_half_their_squared_amplitude_in_the_units_we_compare_in(key):
    """SPEC: every published MSE ≈ a²/2 of its own max/min: in m² for positions and in deg·rad for angles.

    With a = the mean of |max| and |min|, the ratio MSE / (a²/2 [× π/180]) lies within a factor 1.6 of one
    (a sine's MSE is exactly a²/2; the paper's errors are not pure sines).  Read as deg², the orientation
    ones would be 57 times too small: that is the unit our comparison avoids.
    """
    paper = PAPER_TABLES[key]
    for axis in ("x", "y") if key[1] == "translation" else ("phi", "theta"):
        unit = "m" if key[1] == "translation" else "deg"
        amplitude = (abs(paper[f"max_{axis}_{unit}"]) + abs(paper[f"min_{axis}_{unit}"])) / 2
        expected = amplitude**2 / 2 * (1.0 if unit == "m" else np.pi / 180)
        assert 1 / 1.6 < paper[f"mse_{axis}"] / expected < 1.6


def test_eq40_estimate_is_the_true_error_to_first_order():
    """A joint error δθ moves the platform by J⁻¹ δθ (position and small rotation), up to O(δθ²)."""
    p_d, r_d = forward_kinematics(DESIGN, np.radians([1.0, -2.0, 0.5, 1.5, -1.0, 0.0]))
    delta = np.radians(0.02) * np.array([1.0, -0.5, 0.3, 0.8, -1.0, 0.2])
    p, r = forward_kinematics(DESIGN, inverse_kinematics(DESIGN, p_d, r_d) + delta, guess=(p_d, r_d))
    estimated = np.linalg.solve(jacobian(DESIGN, p_d, r_d), delta)
    true = np.concatenate([p - p_d, log_so3(r @ r_d.T)])
    np.testing.assert_allclose(estimated, true, atol=1e-3 * np.abs(true).max())  # δθ ~ 3e-4 rad: O(δθ) relative


def test_scalar_search_brackets_a_monotone_target():
    """On a synthetic metric x², four rounds of two probes put x at least within the 3⁻⁴ bracket of thirds alone."""
    search = ScalarSearch(target=0.04, lower=0.0, upper=1.0, rounds=4)
    while not search.finished:
        search.update({probe: probe**2 for probe in search.probes()})
    x, value, reached = search.best()
    assert value == pytest.approx(x**2)
    assert abs(x - 0.2) < 2 * 1.0 / 3**4
    assert reached


def test_scalar_search_interpolates_once_both_ends_are_known():
    """After the first round of thirds brackets the answer of x² = 0.04 in [0, 1/3] (0 untried: thirds again), then
    [1/9, 2/9] with both ends known, each interpolating round shrinks the bracket about tenfold: three of them put x
    within 1e-3 of 0.2, where thirds would leave a bracket of 3⁻⁵ ≈ 4e-3."""
    search = ScalarSearch(target=0.04, lower=0.0, upper=1.0, rounds=5)
    while not search.finished:
        search.update({probe: probe**2 for probe in search.probes()})
    x, _, reached = search.best()
    assert abs(x - 0.2) < 1e-3 and reached


def test_scalar_search_treats_a_diverged_run_as_too_much():
    search = ScalarSearch(target=1.0, lower=0.0, upper=1.0, rounds=1)
    low, high = search.probes()
    search.update({low: 0.1, high: np.inf})
    assert (search.lower, search.upper) == (low, high)


def test_scalar_search_records_probes_in_order_whichever_finished_first():
    """The pool returns a round's two probes in either order; the record (tables.json's "tried") must not care."""
    searches = [ScalarSearch(target=0.04, lower=0.0, upper=1.0, rounds=2) for _ in range(2)]
    for flip, search in enumerate(searches):
        while not search.finished:
            results = [(probe, probe**2) for probe in search.probes()]
            search.update(dict(results[::-1] if flip else results))
    order = list(searches[0].tried)
    assert list(searches[1].tried) == order
    assert order[0] < order[1] and order[2] < order[3]  # each round's pair in x's order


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
        ReproduceSettings(duration_fraction=0.0)
    with pytest.raises(InvalidInputError, match="fit_rounds"):
        ReproduceSettings(fit_rounds=0)
    with pytest.raises(OutputError, match="out"):
        run_reproduce("/proc/rss6-cannot-write-here", DESIGN, ReproduceSettings(duration_fraction=0.01))


def test_a_run_result_round_trips_through_json():
    run = RunResult("I", "translation", "LQR", "declared", 1.0, estimated={"mse_x_m2": 1e-9}, true={"mse_x_m2": 2e-9},
                    paper=PAPER_TABLES[("I", "translation", "LQR")], closure_residual_max_m=1e-9)
    assert RunResult.from_dict(json.loads(json.dumps(run.to_dict()))) == run
    diverged = RunResult("I", "translation", "SMC", "declared", 1.0, diverged_message="stopped")
    assert not diverged.finished and diverged.metric("mse_x_m2") is None


# ------------------------------------------------------------------------------------ assumptions
def test_every_assumption_has_a_reason_and_a_unit_in_its_name():
    for name, _value, reason, changed in Assumptions().rows():
        assert len(reason) > 20 and not changed, name
        units = ("_s", "_rad_s", "_nm", "_hz", "_per_rad", "_per_nm", "_counts")
        dimensionless = ("motor_model", "start", "torque_gain")
        assert name in dimensionless or name.endswith(units), name


def test_assumptions_from_toml(tmp_path):
    path = tmp_path / "a.toml"
    path.write_text("latency_s = 0.003\nsmc_boundary_layer_rad_s = 0.5\n")
    assumptions = Assumptions.from_toml(path)
    assert (assumptions.latency_s, assumptions.smc_boundary_layer_rad_s) == (0.003, 0.5)
    assert [name for name, _, _, changed in assumptions.rows() if changed] == ["smc_boundary_layer_rad_s",
                                                                              "latency_s"]
    path.write_text("latency = 0.003\n")
    with pytest.raises(InvalidInputError, match="unknown"):
        Assumptions.from_toml(path)
    path.write_text("torque_limit_nm = -1.0\n")
    with pytest.raises(InvalidInputError, match="torque_limit_nm"):
        Assumptions.from_toml(path)
    assert main(["reproduce", "--out", str(tmp_path / "out"), "--assumptions", str(path)]) == 2


def test_the_declared_boundary_layer_is_its_rule():
    """Φ = F q_ω / η: a one-count flicker of the measured rate moves F sat(s/Φ) by exactly η."""
    phi = Assumptions().smc_boundary_layer_rad_s
    assert SMC_SWITCHING_GAIN_NM * rate_quantum_rad_s(1e-3) / phi == pytest.approx(SMC_ETA_NM, rel=1e-12)
    assert rate_quantum_rad_s(1e-3) == pytest.approx(2 * np.pi / 16384 / 1e-3, rel=1e-12)


# ------------------------------------------------------------------------------ the whole job
def test_a_tiny_reproduction_writes_every_output(tmp_path, monkeypatch, capsys):
    """0.3 % of each period and one fit round: the whole pipeline, its schema and its files."""
    settings = ReproduceSettings(duration_fraction=0.003, sensitivity_fraction=0.003, fit_rounds=1,
                                 feasibility_phases=48, bound_search=QUICK_SEARCH, smoke=True)
    simulated = []  # the runs sent to the pool
    queue_run = reproduce_module._Scheduler.queue_run

    def recording_queue_run(scheduler, priority, tag, spec):
        simulated.append(spec.name)
        queue_run(scheduler, priority, tag, spec)

    monkeypatch.setattr(reproduce_module._Scheduler, "queue_run", recording_queue_run)
    summary = run_reproduce(tmp_path, DESIGN, settings, Executor(workers=2))
    tables = summary.tables
    messages = [line.split("] ", 1)[-1] for line in capsys.readouterr().err.splitlines()]
    on_disk = json.loads((tmp_path / "tables.json").read_text())
    assert summary.folder == tmp_path and all((tmp_path / name).is_file() for name in summary.files)
    assert summary.fitted_latency_s == on_disk["fit"]["latency_s"] and list(summary.ranking) == on_disk["ranking"]
    assert on_disk["runs"] == json.loads(json.dumps(tables["runs"]))
    runs = [RunResult.from_dict(r) for r in on_disk["runs"]]
    assert {(r.plant, r.controller) for r in runs} == {(p, c) for p in ("declared", "fitted") for c in ("LQR", "SMC")}
    for run in runs:
        assert run.finished
        assert run.paper == PAPER_TABLES[(run.case, run.trajectory, run.controller)]  # exactly as printed
        assert {PAPER_KEY[k] for k in run.estimated} == set(run.paper)
    assert on_disk["assumptions"] == Assumptions().to_dict()
    assert len(on_disk["predictions"]) == 48 and sum(p["fitted"] for p in on_disk["predictions"]) == 1
    # the model selection: every candidate fitted to each target, the declared plant first and the pair last
    selection = on_disk["candidates"]["rows"]
    assert selection[0]["plant"] == "declared" and selection[-1]["target"] == "both"
    assert {(r["field"], r["target"]) for r in selection[1:-1]} == {
        (c.field, t) for c in CANDIDATES for t in FIT_TARGETS}
    assert list(summary.candidates) == json.loads(json.dumps(tables["candidates"]["rows"]))
    # the fitted tables again at the other encoder phases, and those of each target's winning fit
    winners = {ranked([r for r in selection[1:-1] if r["target"] == t and r["value"] is not None])[0]["plant"]
               for t in FIT_TARGETS}
    replicated = [r["plant"].rsplit("-phase", 1)[0] for r in on_disk["replicas"]["runs"]]
    assert set(replicated) == {"fitted"} | winners
    for plant in winners:  # the winning fits' time series are written, the other candidates' are not
        assert len(list((tmp_path / "runs").glob(f"*_{plant}.npz"))) == 8
    assert len(list((tmp_path / "runs").glob("*@*.npz"))) == 8 * len(winners - {"fitted"})
    assert len(replicated) == 8 * len(reproduce_module.REPLICA_PHASES_COUNTS) * len({"fitted"} | winners)
    assert on_disk["replicas"]["encoder_phases_counts"] == list(reproduce_module.REPLICA_PHASES_COUNTS)
    for row in on_disk["predictions"]:
        low, high = row["factor_range"]
        assert low <= row["factor"] <= high and set(row["phase_factors"]) == {
            f"{p:+.4g}" for p in reproduce_module.REPLICA_PHASES_COUNTS}
    assert on_disk["closure_residual_max_m"] < 1e-5
    assert len(on_disk["feasible_frequency"]) == 4
    assert {r["factor"] for r in on_disk["sensitivity"]["rows"]} == set(FACTORS)
    for name in ("report.md", "report.html", "index.html", "scene.html", "errors_caseI_translation.png",
                 "sensitivity.png", "candidates_lag.png", "candidates_factors.png", "candidates_errors.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert 'src="scene.html"' in (tmp_path / "index.html").read_text()
    report = (tmp_path / "report.md").read_text()
    assert report.index("## Assumptions") < report.index("## Case I (Table II)") and "before any" in report.lower()
    with np.load(tmp_path / "runs" / "I_translation_SMC_declared.npz") as data:
        k = len(data["time_s"])
        shapes = {name: data[name].shape for name in data.files}
    assert shapes == {"time_s": (k,), "theta_rad": (k, 6), "theta_ref_rad": (k, 6), "torque_nm": (k, 6),
                      "position_m": (k, 3), "rotation": (k, 3, 3), "eq40_error": (k, 6)}
    assert any(m.startswith("fit") for m in messages)
    # the fitted plant's run of the fitted figure is the fit's best probe, handed over and not simulated again
    fitted = next(r for r in runs if r.plant == "fitted" and (r.case, r.trajectory, r.controller) == FIT_TARGET[:3])
    assert fitted.metric(FIT_TARGET[3]) == on_disk["fit"]["fitted_value"]
    assert "I_translation_LQR_fitted" not in simulated and len(simulated) == len(set(simulated))
    assert (tmp_path / "runs" / "I_translation_LQR_fitted.npz").stat().st_size > 1000


# ------------------------------------------------------------------------------ sensitivity's direction
def test_a_thinner_boundary_layer_makes_the_smc_stiffer():
    """The sensitivity's direction: holding home, the SMC's offset is the model error over its stiffness (A + F/Φ) λ.

    Reference: the closed form e = (Ĝ − G) / ((A + F/Φ) λ) per joint (G exact holding torque, Ĝ the decoupled
    model's), within 5 % (the encoders are made fine so that only the dynamics speak); the thinner Φ gives the
    smaller offset, by the ratio of the two stiffnesses.
    """
    from rss6_pin import home_pose
    from rss6_pin.analysis.reproduction.experiments import make_controller
    from rss6_pin.dynamics.exact import ExactModel
    from rss6_pin.kinematics.trajectory import SineTrajectory, joint_reference
    from rss6_pin.sim.simulation import SimulationSettings, simulate

    refs = joint_reference(DESIGN, SineTrajectory(frequency_rad_s=1.0).sample(DESIGN, np.arange(0.0, 1.5, 1e-3)))
    exact = ExactModel(DESIGN).gravity_torque(np.zeros(6))
    offsets = []
    for phi in (2.0, 15.0):
        spec = RunSpec("I", "translation", "SMC", 1.5, dataclasses.replace(Assumptions(), smc_boundary_layer_rad_s=phi))
        controller = make_controller(spec)
        result = simulate(DESIGN, controller, refs, SimulationSettings(counts_per_rev=2**40))
        gains = controller.gains
        model = controller.model.gravity_torque(np.zeros(6), pose=home_pose(DESIGN))
        predicted = (model - exact) / (gains.linear_gain_nms_per_rad * gains.lambda_per_s)
        np.testing.assert_allclose(result.joint_error_rad[-1], predicted, rtol=0.05, atol=2e-6)
        offsets.append(np.abs(result.joint_error_rad[-1]).max())
    assert offsets[0] < offsets[1] / 3  # (0.2 + 1.6/2) / (0.2 + 1.6/15) = 3.3 times stiffer


def test_the_cases_payloads_are_added_to_the_designs_own():
    """`rss6 reproduce --payload KG`: the machine carries KG, the cases add 0 or 0.2 kg; controllers know neither."""
    from rss6_pin.analysis.reproduction.experiments import make_controller, plant_design

    heavy = dataclasses.replace(DESIGN, payload_mass=0.1)
    specs = {s.case: s for s in ReproduceSettings().table_specs(heavy, Assumptions(), "declared")}
    assert plant_design(specs["I"]).payload_mass == pytest.approx(0.1)
    assert plant_design(specs["II"]).payload_mass == pytest.approx(0.3)
    lqr = make_controller(dataclasses.replace(specs["II"], controller="LQR"))
    assert lqr.gain_design.u_op == pytest.approx(make_controller(
        dataclasses.replace(specs["II"], controller="LQR", design=DESIGN)).gain_design.u_op)


# ------------------------------------------------------------------------------ the headline claims
def _peak(case: str, kind: str, controller: str, latency_s: float, duration_s: float) -> float:
    from rss6_pin.analysis.reproduction.experiments import peak_error, run_experiment

    spec = RunSpec(case, kind, controller, duration_s, dataclasses.replace(Assumptions(), latency_s=latency_s))
    run, _ = run_experiment(spec)
    assert run.finished, run.diverged_message
    return peak_error(run)


def test_under_the_declared_assumptions_the_smc_does_not_beat_the_lqr_in_case_ii_orientation():
    """The headline: on the rigid plant under the declared assumptions the paper's ranking fails (here case II
    orientation over its full period, as in tables.json: SMC 0.057° against LQR 0.022°).  The margin asked for,
    1.3×, is well inside the 2.6× the run gives and far from the paper's 0.28×.  (Over the first 2 s only, the
    LQR's peak is a few encoder counts, and the ratio moves between 1.28 and 1.56 with the plant's integrator and
    step: quantisation, not the ranking; the full period is not that sensitive.)"""
    period = paper_trajectory("II", "orientation").period_s
    smc, lqr = (_peak("II", "orientation", c, Assumptions().latency_s, period) for c in ("SMC", "LQR"))
    assert smc > 1.3 * lqr


def test_at_the_fitted_latency_the_lqr_errs_by_the_papers_millimetres():
    """With 5.25 ms of loop latency (about the fit's result) the LQR (K_p = 80 N·m/rad) falls into a limit cycle
    whose peak is of the paper's order (2.0-2.2 mm in Table II) within 2 s, while at the declared 1 ms it stays ten
    times below."""
    assert _peak("I", "translation", "LQR", 5.25e-3, 2.0) > 1e-3
    assert _peak("I", "translation", "LQR", Assumptions().latency_s, 2.0) < 2e-4


def test_the_latency_search_range_holds_the_fit_target():
    """The fit can reach its target: over the full case I translation period the LQR's x MSE (Eq. 40) rises with the
    loop latency through Table II's 1.96e-6 m², below it at 5 ms (1.5e-6) and above it at 6 ms (2.3e-6), both inside
    the search range, and both runs finish (the second-order plant step holds the closures to about 4e-6 m through
    the torque-limited limit cycle, below the runs' 1e-5 m check)."""
    from rss6_pin.analysis.reproduction.experiments import run_experiment

    fit = ReproduceSettings().fits()[0]
    case, kind, controller, metric = fit.figure
    target = PAPER_TABLES[(case, kind, controller)][PAPER_KEY[metric]]
    below, above = 5e-3, 6e-3  # the search's unit runs linearly from 0 to 10 ms
    assert fit.candidate.field == "latency_s" and fit.candidate.value(0.5) == 5e-3
    runs = [run_experiment(fit.spec(latency / 10e-3, DESIGN, ReproduceSettings()))[0] for latency in (below, above)]
    assert all(run.finished for run in runs), [run.diverged_message for run in runs]
    assert runs[0].metric(metric) < target < runs[1].metric(metric)


def test_a_reproduction_whose_every_run_stops_writes_its_record_and_fails(tmp_path):
    """A payload of 10⁶ kg the controllers do not know: every declared run stops within 0.1 s; tables.json still
    records each run (strict JSON, null figures and the reason), and the job raises JobFailedError naming the first
    reason."""
    from rss6_pin.errors import JobFailedError

    settings = ReproduceSettings(duration_fraction=0.01, sensitivity_fraction=0.003, fit_rounds=1,
                                 feasibility_phases=48, bound_search=QUICK_SEARCH, smoke=True)
    heavy = dataclasses.replace(DESIGN, payload_mass=1e6)
    with pytest.raises(JobFailedError, match="every one of the paper's 8 runs"):
        run_reproduce(tmp_path, heavy, settings, Executor(workers=2))
    tables = json.loads((tmp_path / "tables.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    declared = [r for r in tables["runs"] if r["plant"] == "declared"]
    assert len(declared) == 8 and all(r["estimated"] is None and r["diverged_message"] for r in declared)


def test_the_ranking_shows_translations_in_mm_and_orientations_in_degrees():
    """The ranking's cells (report and console) read the paper's Table II in a designer's units: case I
    translation's largest |max| or |min| of the SMC is y's min, −0.0018 m = 1.8 mm; orientation's is θ's max,
    0.2939°, printed as is."""
    from rss6_pin.analysis.reproduction.experiments import paper_peak_error
    from rss6_pin.analysis.reproduction.report import ranking_cells

    for kind, expected in (("translation", "1.8000"), ("orientation", "0.2939")):
        row = {"trajectory": kind, "paper_smc_peak": paper_peak_error("I", kind, "SMC"), "paper_lqr_peak": None,
               "smc_peak": None, "lqr_peak": None}
        assert ranking_cells(row) == [expected, "—", "—", "—"]
