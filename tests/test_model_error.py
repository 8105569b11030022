"""Model-error bounds of the decoupled model (rss6_pin.analysis.model_error.job and its parts, Eqs. 36-37).

References (STYLE.md):
- one algorithm against another: the closed-form sup over ξ̇ against enumerating the 64
  vertices with ``DecoupledModel.torque`` and ``ExactModel.motor_terms``; θ̈ = J ξ̇ + J̇ ξ
  against ``ExactModel.inverse_dynamics``; the box QP against a dense grid; the worst
  case's Δf against its direct recomputation;
- closed forms: the known holding torques at home (0.2071381 N·m exact, ≈ 0.190 N·m Eq. 20);
  the experiments' envelope (amplitude × frequency^k);
- invariants: M and h affine in the payload mass, c quadratic in the twist, F never below
  a fresh random sample, F monotone in the region.

Round-off sets the tolerances: torques are O(0.1) N·m and the models are accurate to
~1e-15 relative, so 1e-12 N·m leaves three orders of magnitude for accumulated error
(the exact model's projections solve 18x18 systems with condition numbers ~1e2).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest

from rss6_pin import Design, InvalidInputError, inverse_kinematics
from rss6_pin.analysis.executor import SERIAL
from rss6_pin.analysis.model_error import error_terms
from rss6_pin.analysis.model_error import job as model_error
from rss6_pin.analysis.model_error.bounds_search import SearchResult, compute_bounds
from rss6_pin.analysis.model_error.error_bounds import load_bounds
from rss6_pin.analysis.model_error.error_region import ErrorRegion, SafetyFactors, default_region, experiment_envelope
from rss6_pin.analysis.model_error.error_terms import (
    ErrorEvaluator,
    box_quadratic_extrema,
    fit_quadratic,
    polarisation_points,
    rate_supremum,
    worst_rate,
)
from rss6_pin.analysis.model_error.job import ModelErrorSettings, run_model_error
from rss6_pin.analysis.model_error.model_comparison import home_comparison
from rss6_pin.analysis.model_error.search_settings import SearchSettings
from rss6_pin.cli.app import main
from rss6_pin.dynamics.decoupled import VARIANTS, DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import OutputError
from rss6_pin.kinematics.jacobian import jacobian_rate
from rss6_pin.kinematics.poses import PoseBox, gamma_margin, poses_from_coordinates
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy

DESIGN = Design.paper()
#: Torque round-off tolerance [N·m] (module docstring).
TORQUE_TOL = 1e-12
#: Few samples, one short refinement: enough to exercise every stage in about a second.
TINY = SearchSettings(samples=12, refine_starts=1, refine_rounds=1, refine_iterations=3, map_points=3)


def small_region(scale: float = 1.0) -> ErrorRegion:
    """A region well inside the workspace (min Γ_i ≫ margin), ``scale`` times the base size."""
    box = PoseBox(
        [[-0.010 * scale, 0.010 * scale], [-0.010 * scale, 0.010 * scale], [-0.003 * scale, 0.003 * scale]],
        [[-math.radians(2) * scale, math.radians(2) * scale]] * 2 + [[-math.radians(0.5), math.radians(0.5)]],
    )
    return ErrorRegion(box, [0.02 * scale] * 3 + [0.05 * scale] * 3, [0.01 * scale] * 3 + [0.03 * scale] * 3,
                       (0.0, 0.1 * scale))


@pytest.fixture(scope="module")
def evaluator() -> ErrorEvaluator:
    return ErrorEvaluator(DESIGN, (0.0, 0.2), VARIANTS)


@pytest.fixture(scope="module")
def small_bounds() -> SearchResult:
    return compute_bounds(DESIGN, small_region(), settings=TINY, seed=0)


def direct_delta_f(variant: str, exact: ExactModel, coordinates, twist, twist_dot) -> np.ndarray:
    """Δf = τ̂ − τ from the public model APIs only (DecoupledModel.torque, ExactModel.motor_terms)."""
    p, r = poses_from_coordinates(DESIGN, np.asarray(coordinates)[None])
    theta = inverse_kinematics(DESIGN, p[0], r[0])
    jac, jac_dot = jacobian_rate(DESIGN, p[0], r[0], twist)
    theta_dot = jac @ twist
    theta_ddot = np.einsum("ij,...j->...i", jac, twist_dot) + jac_dot @ twist
    mass, bias = exact.motor_terms(exact.assemble(p[0], r[0], twist))
    tau = np.einsum("ij,...j->...i", mass, theta_ddot) + bias
    model = DecoupledModel(dataclasses.replace(DESIGN, payload_mass=0.0), variant)
    many = np.atleast_2d(theta_ddot)
    tau_hat = model.torque(np.tile(theta, (len(many), 1)), np.tile(theta_dot, (len(many), 1)), many,
                           pose=(np.tile(p[0], (len(many), 1)), np.tile(r[0], (len(many), 1, 1))))
    return tau_hat.reshape(np.shape(tau)) - tau


# ------------------------------------------------------------------------ exact structure
def test_theta_ddot_from_twist_rate_matches_exact_inverse_dynamics():
    """τ = M (J ξ̇ + J̇ ξ) + h in motor coordinates equals the platform-coordinate inverse dynamics."""
    exact = ExactModel(DESIGN)
    p, r = home_pose(DESIGN)
    p = p + np.array([0.01, -0.005, 0.004])
    r = rpy(0.03, -0.02, 0.01)
    twist = np.array([0.02, -0.01, 0.015, 0.05, 0.03, -0.04])
    twist_dot = np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])
    jac, jac_dot = jacobian_rate(DESIGN, p, r, twist)
    mass, bias = exact.motor_terms(exact.assemble(p, r, twist))
    tau = mass @ (jac @ twist_dot + jac_dot @ twist) + bias
    np.testing.assert_allclose(tau, exact.inverse_dynamics(p, r, twist, twist_dot), rtol=0, atol=1e-10)


@pytest.mark.parametrize("variant", VARIANTS)
def test_closed_form_rate_supremum_equals_vertex_enumeration(evaluator, variant):
    """sup over the ξ̇ box of |Δf_i| (closed form) = max over its 64 vertices (brute force, direct models)."""
    region = small_region()
    rng = np.random.default_rng(3)
    coords = np.array([0.006, -0.004, 0.002, 0.02, -0.01, 0.005])
    twist = rng.uniform(-1, 1, 6) * np.asarray(region.twist_max)
    v = VARIANTS.index(variant)
    terms = evaluator.terms(coords[None], twist[None])
    closed = rate_supremum(terms.rate_gain[v, :, 0], terms.offset[v, :, 0], region.twist_dot_max)   # (E, 6)
    vertices = np.array(list(itertools.product((-1.0, 1.0), repeat=6))) * np.asarray(region.twist_dot_max)
    for e, exact in enumerate(evaluator.exact):
        brute = np.abs(direct_delta_f(variant, exact, coords, twist, vertices)).max(axis=0)
        np.testing.assert_allclose(closed[e], brute, rtol=0, atol=TORQUE_TOL)
        # and the vertex worst_rate picks attains it
        picks = worst_rate(terms.rate_gain[v, e, 0], terms.offset[v, e, 0], region.twist_dot_max)
        attained = np.array([abs(direct_delta_f(variant, exact, coords, twist, picks[i])[i]) for i in range(6)])
        np.testing.assert_allclose(attained, closed[e], rtol=0, atol=TORQUE_TOL)


def test_exact_terms_are_affine_in_the_payload_mass():
    """M and h of a point-mass payload are affine in the mass: the values at 0.05 and 0.13 kg lie on the chord."""
    p, r = home_pose(DESIGN)
    p = p + np.array([-0.008, 0.006, -0.002])
    r = rpy(-0.03, 0.02, 0.01)
    twist = np.array([0.01, 0.02, -0.01, -0.04, 0.03, 0.02])
    masses = (0.0, 0.05, 0.13, 0.2)
    models = [ExactModel(dataclasses.replace(DESIGN, payload_mass=m)) for m in masses]
    terms = [m.motor_terms(m.assemble(p, r, twist)) for m in models]
    for k in (1, 2):
        t = masses[k] / masses[-1]
        for part in (0, 1):
            chord = (1 - t) * terms[0][part] + t * terms[-1][part]
            np.testing.assert_allclose(terms[k][part], chord, rtol=0, atol=1e-13)
    assert not np.allclose(terms[0][1], terms[-1][1])  # the payload does change h


def test_offset_is_quadratic_in_the_twist(evaluator):
    """c(ξ) = (M̂ − M) J̇ ξ + N̂ − h is a quadratic: the 28-point fit predicts it at random twists."""
    region = small_region()
    coords = np.array([-0.007, 0.005, 0.001, -0.02, 0.03, -0.004])
    units = polarisation_points()
    fit_terms = evaluator.terms(np.repeat(coords[None], len(units), 0), units * np.asarray(region.twist_max))
    c0, lin, quad = fit_quadratic(np.moveaxis(fit_terms.offset, 2, -1))
    rng = np.random.default_rng(11)
    u = rng.uniform(-1.5, 1.5, (5, 6))
    direct = evaluator.terms(np.repeat(coords[None], len(u), 0), u * np.asarray(region.twist_max)).offset
    predicted = c0[:, :, None] + np.einsum("veij,nj->veni", lin, u) + np.einsum("nj,veijk,nk->veni", u, quad, u)
    np.testing.assert_allclose(predicted, direct, rtol=0, atol=TORQUE_TOL)
    # a = (M̂ − M) J does not depend on the twist
    np.testing.assert_allclose(fit_terms.rate_gain[:, :, 1:], np.broadcast_to(
        fit_terms.rate_gain[:, :, :1], fit_terms.rate_gain[:, :, 1:].shape), rtol=0, atol=1e-15)


@pytest.mark.parametrize("dimension", [2, 3])
def test_box_quadratic_extrema_against_a_dense_grid(dimension):
    """Face enumeration finds the global extremes of indefinite quadratics on [−1, 1]ⁿ.

    A grid of spacing h misses the extreme by at most |∇f| h / 2 + |Q| n h² / 4 per axis; the
    exact value must lie in [grid, grid + that slack] and be attained at the returned point.
    """
    rng = np.random.default_rng(dimension)
    axis = np.linspace(-1, 1, 201 if dimension == 2 else 61)
    grid = np.array(list(itertools.product(axis, repeat=dimension)))
    step = axis[1] - axis[0]
    for _ in range(20):
        c0 = rng.normal()
        lin = rng.normal(size=dimension)
        a = rng.normal(size=(dimension, dimension))
        quad = 0.5 * (a + a.T)
        f_max, u_max, f_min, u_min = box_quadratic_extrema(np.array(c0), lin, quad)
        values = c0 + grid @ lin + np.einsum("nj,jk,nk->n", grid, quad, grid)
        slack = dimension * ((np.abs(lin).sum() + 2 * np.abs(quad).sum()) * step / 2 + np.abs(quad).sum() * step**2)
        assert values.max() - 1e-12 <= f_max <= values.max() + slack
        assert values.min() - slack <= f_min <= values.min() + 1e-12
        for f, u in ((f_max, u_max), (f_min, u_min)):
            assert np.all(np.abs(u) <= 1.0)
            assert c0 + lin @ u + u @ quad @ u == pytest.approx(float(f), abs=1e-12)


# --------------------------------------------------------------------------- known values
def test_holding_torque_error_at_home(evaluator):
    """Exact 0.2071381 N·m (SPEC's check), Eq. (20) ≈ 0.190 N·m; the error is their difference.

    The references are printed to 7 and 3 decimals, hence tolerances of one unit in the last place.
    """
    home = home_comparison(evaluator)
    exact = ExactModel(DESIGN).gravity_torque(np.zeros(6))
    paper = DecoupledModel(DESIGN, "paper").gravity_torque(np.zeros(6), pose=home_pose(DESIGN))
    np.testing.assert_allclose(home.holding_exact_nm[0], 0.2071381, rtol=0, atol=1e-7)
    np.testing.assert_allclose(home.holding_model_nm[0], 0.190, rtol=0, atol=1e-3)
    k = VARIANTS.index("paper")
    error = home.holding_exact_nm[0] - home.holding_model_nm[k]
    np.testing.assert_allclose(error, exact - paper, rtol=0, atol=TORQUE_TOL)
    np.testing.assert_allclose(error, 0.2071381 - paper, rtol=0, atol=1e-7)


def test_experiment_envelope_and_default_region():
    """Envelope = amplitude × ω^k at ω = π/10 (the faster case); ω of roll/pitch against dR/dt Rᵀ."""
    env = experiment_envelope()
    w, a, phi = math.pi / 10, 0.03, math.radians(5)
    np.testing.assert_allclose(env.offset_m, [a, a, 0], atol=1e-12)
    np.testing.assert_allclose(env.rpy_rad, [phi, phi, 0], atol=1e-12)
    np.testing.assert_allclose(env.twist[:3], [a * w, a * w, 0], rtol=1e-6)
    np.testing.assert_allclose(env.twist[3:5], [phi * w, phi * w], rtol=1e-6)
    # world angular velocity of R(t) = Ry(p) Rx(r), roll = pitch = φ sin(ωt): skew(ω) = Ṙ Rᵀ
    t, h = 3.7, 1e-6
    angle = lambda s: phi * math.sin(w * s)  # noqa: E731
    rot = lambda s: rpy(angle(s), angle(s), 0.0)  # noqa: E731
    omega_skew = (rot(t + h) - rot(t - h)) / (2 * h) @ rot(t).T
    omega = np.array([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
    rate = phi * w * math.cos(w * t)
    np.testing.assert_allclose(omega, [rate * math.cos(angle(t)), rate, -rate * math.sin(angle(t))], atol=1e-9)
    region = default_region()
    safety = SafetyFactors()
    np.testing.assert_allclose(region.box.bounds[:, 1], [0.036, 0.036, 0.005, 1.2 * phi, 1.2 * phi,
                                                         math.radians(1)], atol=1e-12)
    np.testing.assert_allclose(region.twist_max, safety.rate_factor * np.repeat(
        [env.twist[:3].max(), env.twist[3:].max()], 3))
    assert region.payload_mass_range_kg == (0.0, 0.2)


# ------------------------------------------------------------------------------- the bound
def test_worst_cases_check_themselves(small_bounds):
    """Each worst case's Δf, recomputed from the public model APIs, equals F_i in magnitude."""
    for bounds in small_bounds.bounds:
        for i, w in enumerate(bounds.worst_cases):
            assert abs(w.delta_f_nm) == pytest.approx(bounds.F_per_joint_nm[i], abs=TORQUE_TOL)
            assert w.check_delta_f_nm == pytest.approx(w.delta_f_nm, abs=1e-10)
            parts = sum(w.contributions_nm.values())
            assert parts == pytest.approx(w.check_delta_f_nm, abs=TORQUE_TOL)
        assert np.all(bounds.F_per_joint_nm >= bounds.sample_max_per_joint_nm - TORQUE_TOL)


def test_no_fresh_sample_exceeds_the_bound(small_bounds):
    """Fresh random (pose, ξ, ξ̇, payload) in the region, another seed: |Δf_i| ≤ F_i."""
    region = small_region()
    rng = np.random.default_rng(2024)
    bounds = region.box.bounds
    masses = rng.uniform(*region.payload_mass_range_kg, 2)
    exacts = [ExactModel(dataclasses.replace(DESIGN, payload_mass=m)) for m in masses]
    worst = np.zeros((len(VARIANTS), 6))
    for _ in range(25):
        coords = rng.uniform(bounds[:, 0], bounds[:, 1])
        assert gamma_margin(DESIGN, coords[None])[0] > region.gamma_margin_m2
        twist = rng.uniform(-1, 1, 6) * np.asarray(region.twist_max)
        rates = rng.uniform(-1, 1, (4, 6)) * np.asarray(region.twist_dot_max)
        for exact in exacts:
            for v, variant in enumerate(VARIANTS):
                worst[v] = np.maximum(worst[v], np.abs(direct_delta_f(variant, exact, coords, twist, rates)).max(0))
    for v, b in enumerate(small_bounds.bounds):
        assert np.all(worst[v] <= b.F_per_joint_nm + TORQUE_TOL), (b.variant, worst[v], b.F_per_joint_nm)


def test_bound_is_monotone_in_the_region(small_bounds):
    """A larger region never gives a smaller F: guaranteed with warm_start, and seen without it."""
    region = small_region()
    larger = small_region(1.5)
    assert larger.contains(region) and not region.contains(larger)
    warm = compute_bounds(DESIGN, larger, settings=TINY, seed=7, warm_start=small_bounds.bounds)
    cold = compute_bounds(DESIGN, larger, settings=TINY, seed=7)
    for small, big_warm, big_cold in zip(small_bounds.bounds, warm.bounds, cold.bounds, strict=True):
        assert np.all(big_warm.F_per_joint_nm >= small.F_per_joint_nm - TORQUE_TOL)
        assert np.all(big_cold.F_per_joint_nm >= small.F_per_joint_nm - TORQUE_TOL)
    # the same region warm-started from itself reproduces its F exactly or improves it
    again = compute_bounds(DESIGN, region, settings=TINY, seed=99, warm_start=small_bounds.bounds)
    for first, second in zip(small_bounds.bounds, again.bounds, strict=True):
        assert np.all(second.F_per_joint_nm >= first.F_per_joint_nm - TORQUE_TOL)


# ------------------------------------------------------------------------------- the files
def test_bounds_json_schema_report_and_loader(tmp_path):
    out = tmp_path / "run"
    summary = run_model_error(out, None, ModelErrorSettings(region=small_region(), search=TINY, margins_m2=(2e-3,),
                                                            margin_search=TINY), SERIAL)
    bounds = summary.bounds
    assert summary.variants == VARIANTS and set(summary.files) >= {"bounds.json", "report.md", "index.html"}
    assert summary.F_max_nm == tuple(float(b.F_per_joint_nm.max()) for b in bounds)
    content = json.loads((out / "bounds.json").read_text())
    assert isinstance(content, list) and [c["variant"] for c in content] == list(VARIANTS)
    for entry, b in zip(content, bounds, strict=True):
        assert {"variant", "region", "F_per_joint_nm", "worst_case", "seed"} <= set(entry)
        assert set(entry["region"]) >= {"position_box_m", "rpy_box_rad", "twist_max", "twist_dot_max",
                                        "payload_mass_range_kg"}
        assert np.shape(entry["region"]["position_box_m"]) == (3, 2)
        assert np.shape(entry["region"]["rpy_box_rad"]) == (3, 2)
        assert len(entry["region"]["twist_max"]) == len(entry["region"]["twist_dot_max"]) == 6
        assert len(entry["F_per_joint_nm"]) == 6
        assert {"joint", "position_m", "twist", "twist_dot", "payload_mass_kg", "per_joint"} <= set(
            entry["worst_case"])
        loaded = load_bounds(out / "bounds.json", variant=entry["variant"])
        np.testing.assert_array_equal(loaded.F_per_joint_nm, b.F_per_joint_nm)
        assert loaded.region == b.region
        np.testing.assert_array_equal(loaded.worst_cases[2].twist, b.worst_cases[2].twist)
        # the smaller region of the sensitivity table (larger margin) never has a larger F
        (row,) = entry["margin_sensitivity"]
        assert row["gamma_margin_m2"] == 2e-3
        assert np.all(np.asarray(row["F_per_joint_nm"]) <= b.F_per_joint_nm + TORQUE_TOL)
    report = (out / "report.md").read_text()
    assert "## Verdict" in report and "0.2071381" in report
    for name in ("bounds.png", "maps_mass.png", "maps_gravity.png", "histograms.png"):
        assert f"({name})" in report
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp*"))
    # one variant: a single object
    single = tmp_path / "single"
    run_model_error(single, None, ModelErrorSettings(region=small_region(), variants=("consistent",), search=TINY,
                                                     margins_m2=()), SERIAL)
    assert json.loads((single / "bounds.json").read_text())["variant"] == "consistent"
    with pytest.raises(InvalidInputError, match="variant"):
        load_bounds(single / "bounds.json", variant="paper")


def test_failed_run_leaves_no_file(tmp_path, monkeypatch):
    out = tmp_path / "run"

    def broken(report):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(model_error, "render_report", broken)
    with pytest.raises(RuntimeError, match="figure failed"):
        run_model_error(out, None, ModelErrorSettings(region=small_region(), variants=("paper",), search=TINY,
                                                      margins_m2=()), SERIAL)
    assert list(tmp_path.iterdir()) == []  # no output folder, no temporary litter


@pytest.fixture
def no_work(monkeypatch):
    """Make any model construction fail: the error must come before the work starts."""

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    monkeypatch.setattr(error_terms, "ExactModel", forbidden)  # every ErrorEvaluator builds ExactModels


def test_region_without_reachable_pose_is_refused_before_work(tmp_path, no_work):
    far = ErrorRegion(PoseBox([[0.2, 0.3], [0.0, 0.01], [0.0, 0.01]], [[0, 0]] * 3), [0.01] * 6, [0.01] * 6)
    with pytest.raises(InvalidInputError, match="holds no reachable pose") as info:
        run_model_error(tmp_path, None, ModelErrorSettings(region=far, search=TINY), SERIAL)
    assert info.value.field == "region.box"
    with pytest.raises(InvalidInputError, match=r"region\.box"):
        compute_bounds(DESIGN, far, settings=TINY)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"twist_max": [0.01, 0.01, -0.01, 0.1, 0.1, 0.1]}, "twist_max[2]"),
        ({"twist_dot_max": [0.01] * 5 + [-1.0]}, "twist_dot_max[5]"),
        ({"twist_max": [0.01] * 5}, "twist_max"),
        ({"payload_mass_range_kg": (0.2, 0.0)}, "payload_mass_range_kg"),
        ({"payload_mass_range_kg": (-0.1, 0.2)}, "payload_mass_range_kg"),
        ({"gamma_margin_m2": -1e-3}, "gamma_margin_m2"),
    ],
)
def test_bad_region_is_refused_at_construction(change, field, no_work):
    base = dict(box=PoseBox(), twist_max=[0.01] * 6, twist_dot_max=[0.01] * 6)
    with pytest.raises(InvalidInputError) as info:
        ErrorRegion(**{**base, **change})
    assert info.value.field == field
    assert "must" in str(info.value) or "reversed" in str(info.value)


def test_reversed_pose_box_is_refused():
    with pytest.raises(InvalidInputError, match="reversed"):
        PoseBox([[0.01, -0.01], [0, 0], [0, 0]], [[0, 0]] * 3)


def test_unwritable_output_folder_is_refused_before_work(tmp_path, no_work):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError, match="a-file is a file, not a folder") as info:
        run_model_error(blocker / "out", None, ModelErrorSettings(region=small_region(), search=TINY), SERIAL)
    assert info.value.field == "out"


def test_unknown_variant_is_refused_before_work(tmp_path, no_work):
    with pytest.raises(InvalidInputError, match="must be one of"):
        run_model_error(tmp_path, None, ModelErrorSettings(variants=("lumped",), region=small_region(), search=TINY),
                        SERIAL)


@pytest.mark.parametrize(("kwargs", "field"), [({"seed": -1}, "seed"), ({"margins_m2": (5e-4,)}, "margins_m2[0]"),
                                               ({"design": "paper"}, "design")])
def test_other_bad_arguments_are_refused_before_work(tmp_path, no_work, kwargs, field):
    design = kwargs.pop("design", None)
    with pytest.raises(InvalidInputError) as info:
        run_model_error(tmp_path / "out", design, ModelErrorSettings(region=small_region(), search=TINY, **kwargs),
                        SERIAL)
    assert info.value.field == field
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------- CLI
def test_cli_quick_writes_bounds_report_and_figures(tmp_path, capsys):
    out = tmp_path / "quick"
    code = main(["model-error", "--quick", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "F_i paper" in printed and "F_i consistent" in printed
    content = json.loads((out / "bounds.json").read_text())
    assert [c["variant"] for c in content] == ["paper", "consistent"]
    assert all(len(c["F_per_joint_nm"]) == 6 and min(c["F_per_joint_nm"]) > 0 for c in content)
    assert content[0]["region"]["payload_mass_range_kg"] == [0.0, 0.2]
    assert (out / "report.md").stat().st_size > 0
    for name in ("bounds.png", "maps_mass.png", "maps_gravity.png", "histograms.png"):
        assert (out / name).stat().st_size > 1000
    index = (out / "index.html").read_text()  # gathers the verdict, the bounds, every figure and the scene
    assert all(f'src="{name}"' in index for name in ("bounds.png", "histograms.png", "scene.html"))
    assert 'href="report.md"' in index and 'href="report.html"' in index and 'href="bounds.json"' in index
    assert (out / "scene.html").is_file()
    # report.html from the same blocks as report.md: it opens on the verdict, the bounds before the inputs
    page = (out / "report.html").read_text()
    assert page.index("Verdict") < page.index("Bounds F_i") < page.index(">Region<") < page.index("The run")
    # fresh random states of the default region stay within the coarse bound
    paper = load_bounds(out / "bounds.json", variant="paper")
    region = paper.region
    rng = np.random.default_rng(77)
    exact = ExactModel(dataclasses.replace(DESIGN, payload_mass=0.2))
    coords = rng.uniform(region.box.bounds[:, 0], region.box.bounds[:, 1], (40, 6))
    coords = coords[gamma_margin(DESIGN, coords) >= region.gamma_margin_m2][:8]
    for x in coords:
        twist = rng.uniform(-1, 1, 6) * np.asarray(region.twist_max)
        rates = rng.uniform(-1, 1, (3, 6)) * np.asarray(region.twist_dot_max)
        assert np.all(np.abs(direct_delta_f("paper", exact, x, twist, rates)) <= paper.F_per_joint_nm)


def test_cli_reversed_payload_range_is_a_usage_error(tmp_path, capsys, no_work):
    code = main(["model-error", "--quick", "--out", str(tmp_path), "--payload-range", "0.2", "0"])
    err = capsys.readouterr().err
    assert code == 2
    assert "payload_mass_range_kg" in err and "reversed" in err
