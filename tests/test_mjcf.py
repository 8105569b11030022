"""The MJCF export (rss6_pin.dynamics.mjcf) against the exact Pinocchio model.

MuJoCo computes its own joint-space mass matrix (CRBA) and bias (RNE) from the MJCF, on a different tree (ball
joints at A_i, the coupler's spin free): projected onto the motor coordinates with MuJoCo's own closure
Jacobians, they must be ExactModel's M(θ) and h(θ, θ̇).  The projection v = S θ̇ solves C v = 0 for the 18
connect rows (mj_jacSite) and six rows that hold each coupler's spin about its own axis at zero (SPEC: it
starts at rest and stays so); the drift a₀ solves C a₀ = −Ċ v, with Ċ v by a central difference.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rss6_pin import cli
from rss6_pin.dynamics import mjcf
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.position import home_pose
from rss6_pin.kinematics.rotations import rpy

mujoco = pytest.importorskip("mujoco", reason="MuJoCo is in the test extra: pip install -e '.[test]'")

#: M from two exact algorithms on the same masses: rounding only, relative to max |M|.
MASS_ROUNDING = 1e-12
#: h carries the central difference of the closure rows (step 1e-6 s): truncation ~1e-12 and rounding
#: ~eps |C| / h ~ 1e-10, relative to max |h|.
BIAS_TOLERANCE = 1e-9
#: What the issue asks of the holding test [m].
HOLD_TOLERANCE_M = 1e-6
DIFFERENCE_STEP_S = 1e-6


def _load(design, timestep_s=1e-3, integrator="RK4"):
    model = mujoco.MjModel.from_xml_string(mjcf.mjcf_string(design, timestep_s, integrator))
    return model, mujoco.MjData(model)


def _closure_rows(model, data) -> np.ndarray:
    """The connect rows (B_i on the coupler minus B_i on the platform) and the six coupler-spin rows."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    rows = np.zeros((24, model.nv))
    for i, n in enumerate(mjcf.LEGS):
        coupler, platform = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, coupler, None, model.site(f"b_{n}_coupler").id)
        mujoco.mj_jacSite(model, data, platform, None, model.site(f"b_{n}_platform").id)
        rows[3 * i: 3 * i + 3] = coupler - platform
        body = model.body(f"coupler_{n}").id
        angular = np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, None, angular, body)
        rows[18 + i] = data.xmat[body].reshape(3, 3)[:, 0] @ angular
    return rows


def _motor_terms(model, data, qpos, qvel) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's dynamics projected onto the motor rates: M_θ = Sᵀ M S, h_θ = Sᵀ(bias + M a₀ − passive)."""
    motor = np.array([model.jnt_dofadr[model.joint(f"motor_{n}").id] for n in mjcf.LEGS])
    dependent = np.setdiff1d(np.arange(model.nv), motor)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    rows = _closure_rows(model, data)
    s = np.zeros((model.nv, 6))
    s[motor] = np.eye(6)
    s[dependent] = -np.linalg.solve(rows[:, dependent], rows[:, motor])

    def rows_at(t):
        moved = mujoco.MjData(model)
        q = qpos.copy()
        mujoco.mj_integratePos(model, q, qvel, t)
        moved.qpos[:] = q
        return _closure_rows(model, moved)

    drift = (rows_at(DIFFERENCE_STEP_S) - rows_at(-DIFFERENCE_STEP_S)) @ qvel / (2 * DIFFERENCE_STEP_S)
    a0 = np.zeros(model.nv)
    a0[dependent] = -np.linalg.solve(rows[:, dependent], drift)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    mujoco.mj_forward(model, data)  # the bias of the state itself (rows_at used other datas)
    return s.T @ mass @ s, s.T @ (data.qfrc_bias + mass @ a0 - data.qfrc_passive)


def _states(design):
    rng = np.random.default_rng(12)
    p_home, _ = home_pose(design)
    for _ in range(3):
        yield (p_home + rng.uniform(-0.01, 0.01, 3), rpy(*rng.uniform(-0.05, 0.05, 3)),
               rng.uniform(-1.0, 1.0, 6) * np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5]))


def test_mujoco_loads_the_model(design):
    model, _ = _load(design)
    assert (model.nq, model.nv, model.neq, model.nu) == (37, 30, 6, 6)
    total = 6 * (design.m_l1 + design.m_l2) + design.m_p + design.payload_mass
    assert model.body_mass.sum() == pytest.approx(total, rel=1e-15)
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    motor = model.joint("motor_1")
    assert model.dof_armature[motor.dofadr[0]] == design.rotor_inertia
    assert model.dof_damping[motor.dofadr[0]] == design.viscous_friction


@pytest.mark.parametrize("payload_kg", [0.0, 0.2])
def test_state_mapping_closes_every_loop(design, payload_kg):
    """mujoco_state puts MuJoCo's B_i on the platform's and its velocities on the closures."""
    design = dataclasses.replace(design, payload_mass=payload_kg, payload_offset=(0.01, -0.02, 0.03))
    exact = ExactModel(design)
    model, data = _load(design)
    for p, r, twist in _states(design):
        qpos, qvel = mjcf.mujoco_state(exact, exact.assemble(p, r, twist))
        data.qpos[:], data.qvel[:] = qpos, qvel
        rows = _closure_rows(model, data)
        gap = [np.linalg.norm(data.site(f"b_{n}_coupler").xpos - data.site(f"b_{n}_platform").xpos)
               for n in mjcf.LEGS]
        assert max(gap) <= 1e-12
        assert np.abs(rows @ qvel).max() <= 1e-12
        np.testing.assert_allclose(data.qpos[30:33], p, rtol=0, atol=1e-15)


@pytest.mark.parametrize("payload_kg", [0.0, 0.2])
def test_motor_space_mass_and_bias_agree_with_exact_model(design, payload_kg):
    """M(θ) and h(θ, θ̇) of MuJoCo's projected dynamics are ExactModel.motor_terms (payload off the origin)."""
    design = dataclasses.replace(design, payload_mass=payload_kg, payload_offset=(0.01, -0.02, 0.03))
    exact = ExactModel(design)
    model, data = _load(design)
    for p, r, twist in _states(design):
        state = exact.assemble(p, r, twist)
        mass, bias = _motor_terms(model, data, *mjcf.mujoco_state(exact, state))
        mass_ref, bias_ref = exact.motor_terms(state)
        assert np.abs(mass - mass_ref).max() <= MASS_ROUNDING * np.abs(mass_ref).max()
        assert np.abs(bias - bias_ref).max() <= BIAS_TOLERANCE * np.abs(bias_ref).max()


def test_exact_holding_torques_hold_the_platform_for_one_second(design):
    """At the stiff limit MuJoCo holds home under ExactModel.gravity_torque within 1 µm for 1 s.

    The sag its soft closures allow is ~ (1 − d) g τ² ≈ 1e-4 · 10 m/s² · (2 ms)² = 4e-9 m.
    """
    exact = ExactModel(design)
    model, data = _load(design, 1e-3, "implicitfast")
    start = exact.assemble(*home_pose(design))
    data.qpos[:], data.qvel[:] = mjcf.mujoco_state(exact, start)
    data.ctrl[:] = exact.gravity_torque(np.zeros(6))
    worst = 0.0
    for _ in range(1000):
        mujoco.mj_step(model, data)
        worst = max(worst, float(np.abs(data.qpos[30:33] - start.position).max()))
    assert worst <= HOLD_TOLERANCE_M


def test_without_the_holding_torques_the_platform_falls(design):
    """The hold test can fail: with zero torques the platform sinks far more than 1 µm within 0.1 s."""
    exact = ExactModel(design)
    model, data = _load(design, 1e-3, "implicitfast")
    start = exact.assemble(*home_pose(design))
    data.qpos[:], data.qvel[:] = mjcf.mujoco_state(exact, start)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert start.position[2] - data.qpos[32] > 1e3 * HOLD_TOLERANCE_M


@pytest.mark.parametrize(("field", "kwargs"), [("timestep_s", {"timestep_s": 0.0}),
                                               ("timestep_s", {"timestep_s": float("nan")}),
                                               ("integrator", {"integrator": "leapfrog"})])
def test_bad_arguments_are_refused(design, field, kwargs):
    with pytest.raises(InvalidInputError, match=field):
        mjcf.mjcf_string(design, **kwargs)


def test_cli_writes_a_model_mujoco_loads(design, tmp_path, capsys):
    target = tmp_path / "rss6.xml"
    code = cli.main(["export-mjcf", "--out", str(target), "--payload", "0.2", "--timestep", "0.5"])
    assert code == 0
    assert str(target) in capsys.readouterr().out
    model = mujoco.MjModel.from_xml_path(str(target))
    assert model.opt.timestep == pytest.approx(5e-4, rel=1e-15)
    total = 6 * (design.m_l1 + design.m_l2) + design.m_p + 0.2
    assert model.body_mass.sum() == pytest.approx(total, rel=1e-15)
