"""The rows of issue 8's table: each call as a multiple of one bare ``pinocchio.constraintDynamics``.

Every row times the public API as it is today ("now") and, where a compiled kernel of ``rss6_pin.kinematics.kernels``
covers the call, the kernel behind today's input checks ("kernel + checks": what the call would cost once
wired in) and the kernel alone on validated arrays (for one pose or one state, the one-pose call the public
function runs, whose checks are compiled into it: what is left above it in "now" is the Python around it; for
batched IK + J, the IK kernel and ``kernels.jacobian_matrices``).  Each figure is measured against the same bare
``constraintDynamics`` (the closed chain of ExactModel at a random state, τ = 0), interleaved in the same
run, so the machine's speed and load cancel from the ratio.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from timing import Row, Subject, measure

import rss6_pin
from rss6_pin.controllers import smc_kernels as law
from rss6_pin.controllers.smc import FK_TOLERANCE_M, SMC
from rss6_pin.dynamics import decoupled_kernels
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.motor import Drive
from rss6_pin.kinematics import jacobian as jac_module
from rss6_pin.kinematics import kernels
from rss6_pin.kinematics import position as kinematics
from rss6_pin.kinematics.poses import PoseBox, poses_from_coordinates, sample_poses
from rss6_pin.kinematics.rotations import ORTHONORMAL_TOL
from rss6_pin.sim.control import JointReference, Measurement
from rss6_pin.sim.simulation import Plant, SimulationSettings

N_STATES = 32
BATCH_IK = 100_000
BATCH_FK = 10_000
#: Well inside the reachable workspace (as tests/test_exact.py).
BOX = PoseBox(((-0.02, 0.02), (-0.02, 0.02), (-0.01, 0.015)), ((-0.08, 0.08), (-0.08, 0.08), (-0.05, 0.05)))
TWIST_SCALE = np.array([0.1, 0.1, 0.1, 0.5, 0.5, 0.5])  # [m/s, rad/s]


@dataclass(frozen=True)
class TableRow:
    """One row of the issue's table: ratios to the bare constraintDynamics (None where not applicable)."""

    call: str
    target: float
    now: Row
    kernel_checked: Row | None = None
    kernel_alone: Row | None = None
    kernel_compiled_checks: Row | None = None


@dataclass(frozen=True)
class Context:
    design: rss6_pin.Design
    exact: ExactModel
    states: list
    bare: Subject


def make_context(seed: int = 0) -> Context:
    rng = np.random.default_rng(seed)
    design = rss6_pin.Design.paper()
    exact = ExactModel(design)
    p, r = poses_from_coordinates(design, sample_poses(design, BOX, N_STATES, rng))
    twist = rng.uniform(-1.0, 1.0, (N_STATES, 6)) * TWIST_SCALE
    states = [exact.assemble(*args) for args in zip(p, r, twist, strict=True)]
    zero = np.zeros(exact.model.nv)
    state = states[0]

    def bare():
        return pin.constraintDynamics(exact.model, exact.data, state.q, state.v, zero, exact.chain.constraints,
                                      exact.constraint_data, exact.prox_settings)

    return Context(design, exact, states, Subject("constraintDynamics", bare))


def _cycled(items: list) -> Callable[[], object]:
    return itertools.cycle(items).__next__


def _row(ctx: Context, call: str, target: float, now: Callable, units: int = 1, checked: Callable | None = None,
         alone: Callable | None = None, compiled: Callable | None = None, repeats: int = 5,
         min_repeat_s: float = 0.05) -> TableRow:
    def timed(label, function):
        return None if function is None else measure(Subject(label, function, units), ctx.bare, repeats,
                                                     min_repeat_s, f"≤ {target:g}×")

    return TableRow(call, target, timed("now", now), timed("kernel + checks", checked), timed("kernel", alone),
                    timed("kernel + compiled checks", compiled))


def compiled_checks(position, rotation) -> tuple[np.ndarray, np.ndarray]:
    """What ``as_poses`` costs once its finiteness and rotation tests use the compiled kernels.

    The shape tests of ``as_poses`` (cheap attribute reads) and ``kernels.all_finite``,
    ``kernels.first_non_rotation`` (the fast paths of its NumPy tests); a failing pose would fall back to
    today's NumPy path for its message, so only the passing path is modelled.
    """
    p, r = np.asarray(position, dtype=float), np.asarray(rotation, dtype=float)
    if p.ndim == 1:
        p, r = p[None], r[None]
    if p.shape[-1] != 3 or r.shape[-2:] != (3, 3) or not kernels.all_finite(p):
        raise ValueError("position")
    if kernels.first_non_rotation(r, ORTHONORMAL_TOL) >= 0:
        raise ValueError("rotation")
    return p, r


def dynamics_rows(ctx: Context, repeats: int, min_repeat_s: float) -> list[TableRow]:
    """Plant step and the ExactModel calls (no kernel covers them yet)."""
    design, exact = ctx.design, ctx.exact
    settings = SimulationSettings()
    drive = Drive.from_design(design)
    plant = Plant(design, drive, settings)
    home = exact.assemble(*kinematics.home_pose(design))
    hold = exact.gravity_torque(np.zeros(6))
    current = drive.current_reference(hold)
    state = _cycled(ctx.states)
    rng = np.random.default_rng(1)
    accelerations = _cycled(list(rng.uniform(-1.0, 1.0, (N_STATES, 6))))
    common = dict(repeats=repeats, min_repeat_s=min_repeat_s)

    def inverse_dynamics():
        s = state()
        return exact.inverse_dynamics(s.position, s.rotation, s.twist, accelerations())

    def forward_dynamics():
        s = state()
        return exact.forward_dynamics(s.position, s.rotation, s.twist, hold)

    def motor_dynamics():
        s = state()
        return exact.motor_dynamics(s.theta, s.theta_dot)

    return [
        _row(ctx, "Plant step (drive + KKT + integration)", 1.2,
             lambda: plant.run(home.q, home.v, hold, current), settings.substeps, **common),
        _row(ctx, "ExactModel.motor_terms(state)", 3.0, lambda: exact.motor_terms(state()), **common),
        _row(ctx, "ExactModel.inverse_dynamics(p, R, ξ, ξ̇)", 3.0, inverse_dynamics, **common),
        _row(ctx, "ExactModel.forward_dynamics(p, R, ξ, τ)", 3.0, forward_dynamics, **common),
        _row(ctx, "ExactModel.motor_dynamics(θ, θ̇) (FK included)", 4.0, motor_dynamics, **common),
    ]


def geometry_rows(ctx: Context, repeats: int, min_repeat_s: float) -> list[TableRow]:
    """Single-pose FK, IK and J: today's functions, and the kernels with and without today's checks."""
    design = ctx.design
    home_p, home_r = kinematics.home_pose(design)
    state = _cycled(ctx.states)
    common = dict(repeats=repeats, min_repeat_s=min_repeat_s)

    def fk_checked():
        theta, _ = kinematics.as_angles(state().theta)
        return kernels.forward_kinematics(design, theta, home_p, home_r, single=True)

    def ik_checked():
        s = state()
        p, r, single = kinematics.as_poses(s.position, s.rotation)
        return kernels.inverse_kinematics(design, p, r, single=single)

    def jacobian_checked():
        s = state()
        p, r, single = kinematics.as_poses(s.position, s.rotation)
        _, _, jq, jac = kernels.jacobians(design, p, r, single=single)
        jac_module.check_type_one(design, jq)
        return jac

    def s_pose():
        s = state()
        return s.position, s.rotation

    def fk_compiled():
        theta = np.asarray(state().theta, dtype=float)[None]
        if theta.shape[-1] != 6 or not kernels.all_finite(theta):
            raise ValueError("theta")
        return kernels.forward_kinematics(design, theta, home_p, home_r, single=True)

    def ik_compiled():
        return kernels.inverse_kinematics(design, *compiled_checks(*s_pose()), single=True)

    def jacobian_compiled():
        _, _, jq, jac = kernels.jacobians(design, *compiled_checks(*s_pose()), single=True)
        if not kernels.smallest_abs(jq) / (design.l1 * design.l2) > 1.0 / jac_module.TYPE_ONE_LIMIT:
            raise ValueError("type I")  # today's check_type_one, with its np.min(np.abs(...)) compiled
        return jac

    limits = (kinematics.MAX_COORDINATE_M, ORTHONORMAL_TOL)

    def fk_alone():
        """The one-pose call the public function runs (its checks compiled in), on a copy of the home pose."""
        p, r = home_p.copy(), home_r.copy()
        kernels.forward_kinematics_pose(design, state().theta, p, r, 1e-12, 30, -1, *limits)
        return p, r

    return [
        _row(ctx, "forward_kinematics, one pose, cold start from home", 2.0,
             lambda: kinematics.forward_kinematics(design, state().theta), checked=fk_checked, alone=fk_alone,
             compiled=fk_compiled, **common),
        _row(ctx, "inverse_kinematics, one pose", 0.2, lambda: kinematics.inverse_kinematics(design, *s_pose()),
             checked=ik_checked, alone=lambda: kernels.inverse_kinematics_pose(design, *s_pose(), -1, *limits),
             compiled=ik_compiled, **common),
        _row(ctx, "jacobian, one pose", 0.3, lambda: jac_module.jacobian(design, *s_pose()),
             checked=jacobian_checked,
             alone=lambda: kernels.jacobian_pose(design, *s_pose(), -1, *limits, 1.0 / jac_module.TYPE_ONE_LIMIT),
             compiled=jacobian_compiled, **common),
    ]


def controller_rows(ctx: Context, repeats: int, min_repeat_s: float) -> list[TableRow]:
    """The decoupled model at one state and one SMC control period (warm-started FK along a path)."""
    design = ctx.design
    decoupled = DecoupledModel(design)
    state = _cycled(ctx.states)
    smc = SMC.paper(design)
    smc.reset()
    path = sorted(ctx.states, key=lambda s: s.position[0])  # neighbours: the warm start is a near pose
    calls = _cycled([(Measurement(0.0, s.theta, s.theta_dot),
                      JointReference(theta_rad=s.theta, theta_dot=s.theta_dot, theta_ddot=np.zeros(6),
                                     position=s.position, rotation=s.rotation)) for s in path + path[::-1]])

    def decoupled_one():
        s = state()
        return decoupled.evaluate(s.theta, s.theta_dot, pose=(s.position, s.rotation))

    warm = [(path[0].position, path[0].rotation)]
    gains, out = tuple(law.law_gains(smc.gains)), np.empty((2, 6))

    def smc_kernels():
        """The SMC period's two compiled calls alone: FK warm-started at the last pose with the decoupled model
        there (decoupled_kernels.measured_model), then the law (the SMC's compiled smc_torque)."""
        measurement, reference = calls()
        mass, bias, *warm[0] = decoupled_kernels.measured_model(smc.model, measurement.theta_rad, measurement.theta_dot,
                                                      *warm[0], FK_TOLERANCE_M)
        law.smc_torque_kernel(mass, bias, measurement.theta_rad, reference.theta_rad, measurement.theta_dot,
                              reference.theta_dot, reference.theta_ddot, gains, out)
        return out[0]

    def decoupled_checked():
        s = state()
        theta, _ = kinematics.as_angles(s.theta)
        rate, _ = kinematics.as_angles(s.theta_dot, "theta_dot_rad_s")
        poses = kinematics.as_poses(s.position, s.rotation)[:2]
        return decoupled_kernels.decoupled_terms(decoupled, theta, rate, *poses)

    def decoupled_alone():
        """The one-state call evaluate runs (its checks compiled in), without building DecoupledTerms."""
        s = state()
        return decoupled_kernels.decoupled_state(decoupled.kernel_fields, s.theta, s.theta_dot, s.position, s.rotation)

    common = dict(repeats=repeats, min_repeat_s=min_repeat_s)
    return [
        _row(ctx, "DecoupledModel.evaluate, one state", 0.5, decoupled_one, checked=decoupled_checked,
             alone=decoupled_alone, **common),
        _row(ctx, "one SMC control period (FK warm start + decoupled model + law)", 2.0,
             lambda: smc(*calls()), alone=smc_kernels, **common),
    ]


def batch_rows(ctx: Context, repeats: int, min_repeat_s: float) -> list[TableRow]:
    """Batched IK + J (10⁵ poses) and batched FK (10⁴ poses from home), per pose."""
    design = ctx.design
    rng = np.random.default_rng(2)
    p, r = poses_from_coordinates(design, sample_poses(design, BOX, BATCH_IK, rng))
    p, r, _ = kinematics.as_poses(p, r)
    theta = kinematics.inverse_kinematics(design, p[:BATCH_FK], r[:BATCH_FK])
    home_p, home_r = kinematics.home_pose(design)

    def ik_j_now():
        return kinematics.inverse_kinematics(design, p, r), jac_module.jacobian(design, p, r)

    def ik_j_checked():
        q, rot, _ = kinematics.as_poses(p, r)
        _, _, jq, jac = kernels.jacobians(design, q, rot)
        jac_module.check_type_one(design, jq)
        return jac

    def fk_checked():
        angles, _ = kinematics.as_angles(theta)
        return kernels.forward_kinematics(design, angles, home_p, home_r)

    def ik_j_compiled():
        _, _, jq, jac = kernels.jacobians(design, *compiled_checks(p, r))
        if not kernels.smallest_abs(jq) / (design.l1 * design.l2) > 1.0 / jac_module.TYPE_ONE_LIMIT:
            raise ValueError("type I")
        return jac

    def ik_j_alone():
        """The kernels the public calls run: IK, and J without θ (kernels.jacobian_matrices)."""
        return kernels.inverse_kinematics(design, p, r), kernels.jacobian_matrices(design, p, r)[1]

    few = max(1, repeats // 3)  # a batch call lasts seconds: few repeats
    return [
        _row(ctx, f"batched IK + J, per pose ({BATCH_IK:.0e} poses)", 0.04, ik_j_now, BATCH_IK,
             checked=ik_j_checked, alone=ik_j_alone, compiled=ik_j_compiled, repeats=few, min_repeat_s=min_repeat_s),
        _row(ctx, f"batched FK, per pose ({BATCH_FK:.0e} poses from home)", 0.2,
             lambda: kinematics.forward_kinematics(design, theta), BATCH_FK, checked=fk_checked,
             alone=lambda: kernels.forward_kinematics(design, theta, home_p, home_r), repeats=few,
             min_repeat_s=min_repeat_s),
    ]
