"""The plant's compiled constrained dynamics (rss6_pin.dynamics.plant_kernels) against Pinocchio, computed apart: the
tree's M and h against ``crba`` and ``nonLinearEffects``, the step's acceleration against ``constraintDynamics``
and its responses against that solve's KKT factorisation, at states off the closures (Baumgarte terms active)
with joint rates off the closures' tangent space; and the closed loop on both engines."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design, home_pose
from rss6_pin.controllers.base import PD
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.dynamics.plant_kernels import (
    BODIES,
    integrate_kernel,
    layout,
    solve_kernel,
    tree_terms_kernel,
    work_buffer,
)
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.trajectory import joint_reference, paper_trajectory
from rss6_pin.sim.simulation import SimulationSettings, UnmodelledEffects, simulate

DESIGN = Design.paper()
#: A payload off the platform's axis, so that the platform's inertia has a first moment (its lever is not zero).
LOADED = dataclasses.replace(DESIGN, payload_mass=0.2, payload_offset=(0.01, -0.02, 0.03))
FREQUENCY_HZ = 40.0


def _states(exact: ExactModel, count: int, seed: int):
    """Tree states near the closures: an assembled state moved by 1e-3 in q and 0.05 in v at random."""
    rng = np.random.default_rng(seed)
    p_home, _ = home_pose(exact.design)
    for _ in range(count):
        state = exact.assemble(p_home + 0.01 * rng.standard_normal(3),
                               pin.rpy.rpyToMatrix(*(0.03 * rng.standard_normal(3))), 0.1 * rng.standard_normal(6))
        q = pin.integrate(exact.model, state.q, 1e-3 * rng.standard_normal(exact.model.nv))
        yield q, state.v + 0.05 * rng.standard_normal(exact.model.nv), rng


def _reference(solver, q, v, tau, torques):
    """constraintDynamics' acceleration and the KKT back-substitution of the torque columns (the reference)."""
    solver.tau_tree[:] = tau
    acceleration = pin.constraintDynamics(solver._model, solver.data, q, v, tau, solver.constraints, solver.datas,
                                          solver._settings)
    rhs = np.zeros((solver.size + solver._model.nv, torques.shape[1]))
    rhs[solver.size + solver._motor_v] = torques
    return acceleration, solver.data.constraint_chol.solve(rhs)[solver.size:]


@pytest.mark.parametrize("design", [DESIGN, LOADED], ids=["paper", "payload"])
def test_tree_terms_equal_crba_and_nonlinear_effects(design):
    exact = ExactModel(design)
    plan = layout(exact.chain, exact.chain.constraints)
    assert plan.legs[:, BODIES, 1].tolist() == [design.rotor_inertia] * 6  # the rotor, as armature on the motor
    mass, bias = np.empty((24, 24)), np.empty(24)
    for q, v, _ in _states(exact, 10, seed=2):
        tree_terms_kernel(tuple(plan), q, v, mass, bias)
        expected_mass = pin.crba(exact.model, exact.data, q)
        expected_mass = np.triu(expected_mass) + np.triu(expected_mass, 1).T
        expected_bias = pin.nonLinearEffects(exact.model, exact.data, q, v)
        np.testing.assert_allclose(mass, expected_mass, rtol=0, atol=1e-14 * np.abs(expected_mass).max())
        np.testing.assert_allclose(bias, expected_bias, rtol=0, atol=1e-13 * np.abs(expected_bias).max())


@pytest.mark.parametrize("mass_kg", [0.05, 0.0], ids=["with mass", "inertia only"])
def test_tree_terms_hold_for_a_body_at_every_joint(mass_kg):
    """The paper's first joint at A_i carries no body; given one (a mass off its axis and a full inertia tensor, or
    an inertia alone), the tree's M and h still equal crba's and nonLinearEffects'."""
    exact = ExactModel(DESIGN)
    rng = np.random.default_rng(4)
    for k in range(6):
        joint = exact.model.parents[exact.chain.constraints[k].joint1_id]
        inertia = pin.Inertia.Random()
        exact.model.inertias[joint] = pin.Inertia(mass_kg, 0.01 * rng.standard_normal(3), 1e-4 * inertia.inertia)
    exact.data = exact.model.createData()
    plan = layout(exact.chain, exact.chain.constraints)
    mass, bias = np.empty((24, 24)), np.empty(24)
    for q, v, _ in _states(exact, 5, seed=5):
        tree_terms_kernel(tuple(plan), q, v, mass, bias)
        expected_mass = pin.crba(exact.model, exact.data, q)
        expected_mass = np.triu(expected_mass) + np.triu(expected_mass, 1).T
        np.testing.assert_allclose(mass, expected_mass, rtol=0, atol=1e-14 * np.abs(expected_mass).max())
        np.testing.assert_allclose(bias, pin.nonLinearEffects(exact.model, exact.data, q, v), rtol=0,
                                   atol=1e-13 * np.abs(bias).max())


@pytest.mark.parametrize("design", [DESIGN, LOADED], ids=["paper", "payload"])
def test_solve_equals_constraint_dynamics_and_its_factorisation(design):
    exact = ExactModel(design)
    solver = exact.step_solver(FREQUENCY_HZ, engine="numpy")
    fields = tuple(layout(exact.chain, solver.constraints, FREQUENCY_HZ))
    acceleration, responses, work = np.empty(24), np.empty((24, 2)), work_buffer()
    for q, v, rng in _states(exact, 20, seed=1):
        tau, torques = 0.1 * rng.standard_normal(24), rng.standard_normal((6, 2))
        expected, expected_responses = _reference(solver, q, v, tau, torques)
        residual = solve_kernel(fields, q, v, tau, torques, acceleration, responses, work)
        np.testing.assert_allclose(acceleration, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
        np.testing.assert_allclose(responses, expected_responses, rtol=0,
                                   atol=1e-12 * np.abs(expected_responses).max())
        assert residual == pytest.approx(solver.closure_residual_m(), rel=1e-12)


@pytest.mark.parametrize("scale", [1e-9, 1e-5, 1e-3, 0.3])
def test_integrate_is_pinocchios(scale):
    """q ⊕ δv on the tree, the free flyer's exp6 on both sides of its small-angle series included."""
    exact = ExactModel(DESIGN)
    plan = layout(exact.chain, exact.chain.constraints)
    out = np.empty(exact.model.nq)
    for q, _, rng in _states(exact, 10, seed=2):
        step = scale * rng.standard_normal(exact.model.nv)
        integrate_kernel(plan.indices, q, step, out)
        np.testing.assert_allclose(out, pin.integrate(exact.model, q, step), rtol=0, atol=2e-15)


def test_a_closure_that_does_not_join_its_leg_to_the_platform_is_refused():
    exact = ExactModel(DESIGN)
    constraints = list(exact.chain.constraints)
    constraints[0], constraints[1] = constraints[1], constraints[0]
    with pytest.raises(InvalidInputError, match="constraints\\[0\\]"):
        layout(exact.chain, constraints)


def test_a_leg_at_its_serial_singularity_is_solved_by_pinocchio():
    """Leg 1's coupler along its first joint's axis (column 1 of L_1 is zero): the kernel refuses (-1) and the
    step solver falls back to constraintDynamics, whose answer it returns."""
    exact = ExactModel(DESIGN)
    compiled = exact.step_solver(FREQUENCY_HZ)
    plan = compiled.layout
    state = exact.assemble(*home_pose(DESIGN))
    q = state.q.copy()
    turn = plan.legs[0, 8:11]  # the second joint's placement rotation in the first joint's frame
    q[plan.indices[0, 2]] = np.arctan2(turn[2, 1], turn[2, 0])  # its x axis (the coupler) along z
    tau = np.zeros(24)
    assert solve_kernel(tuple(plan), q, state.v, tau, np.zeros((6, 2)), np.empty(24), np.empty((24, 2)),
                        work_buffer()) == -1.0
    compiled.tau_tree[:] = tau
    got = compiled.acceleration(q, state.v)
    expected, _ = _reference(ExactModel(DESIGN).step_solver(FREQUENCY_HZ, engine="numpy"), q, state.v, tau,
                             np.zeros((6, 1)))
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("effects", [UnmodelledEffects(), UnmodelledEffects(coulomb_friction_nm=0.02)],
                         ids=["frictionless", "coulomb friction"])
@pytest.mark.parametrize("integrator", ["ab2", "euler"])
def test_the_closed_loop_is_the_same_on_both_engines(effects, integrator):
    """The paper's case I translation under a joint PD for 0.3 s with fine encoders: the compiled plant and
    Pinocchio's agree to rounding carried through the loop (the friction QP included)."""
    exact = ExactModel(DESIGN)
    pd = PD(20.0, 0.5, exact.gravity_torque(np.zeros(6)))
    times = np.arange(0.0, 0.3, 1e-3)
    references = joint_reference(DESIGN, paper_trajectory("I", "translation").sample(DESIGN, times))
    runs = [simulate(DESIGN, pd, references, SimulationSettings(counts_per_rev=2**40, integrator=integrator,
                                                                engine=engine), effects,
                     drive=Drive.from_design(DESIGN)) for engine in ("numba", "numpy")]
    np.testing.assert_allclose(runs[0].theta_rad, runs[1].theta_rad, rtol=0, atol=1e-10)
    np.testing.assert_allclose(runs[0].position, runs[1].position, rtol=0, atol=1e-11)
    assert runs[0].closure_residual_max_m == pytest.approx(runs[1].closure_residual_max_m, rel=1e-6, abs=1e-15)
