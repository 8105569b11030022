"""Closed-loop simulation on the exact constrained plant.

The plant is the open tree of :mod:`rss6_pin.model` with its six loop closures,
integrated by ``pinocchio.constraintDynamics`` (exact KKT, mu = 0) and a
semi-implicit Euler step on the tree state (v ← v + h a, q ← q ⊕ h v).  The
closures are held by Baumgarte stabilisation inside the KKT solve, and the
worst closure residual over the run is reported.

The loop, as in the paper's section 5 (its sample time is not given; 1 ms is
our assumption):

    every sample_time_s:  encoders (4096 lines × 4 = 16384 counts/rev, 0.022°)
                          → backward-difference rates → controller → torque command
    every plant step:     drive (first-order current loop, torque limit; held command)
                          → unmodelled effects → constrained dynamics

Optional unmodelled effects (:class:`UnmodelledEffects`, all off by default):
Coulomb friction at the motors, the stepper's detent torque, encoder noise.  A
payload unknown to the controller is simply a plant design with ``payload_mass``
set while the controller keeps the nominal design.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .control import Controller, JointReference, Measurement
from .design import Design
from .errors import InvalidInputError, SimulationDivergedError
from .exact import ExactModel
from .kinematics import home_pose
from .motor import Drive
from .paper import ASSUMED_SAMPLE_TIME_S, ENCODER_COUNTS_PER_REV
from .trajectory import JointReferences

#: The closure residual is read every this many control periods (reading it costs more than a plant step).
RESIDUAL_EVERY = 10
#: Projected-Jacobi sweeps of the implicit Coulomb friction (the motor-space inverse inertia is
#: diagonally dominant: off-diagonal row sums ≈ 0.55 of the diagonal at home).
FRICTION_SWEEPS = 4


@dataclass(frozen=True)
class UnmodelledEffects:
    """Effects of the real machine that no rigid-body model holds (all off by default).

    Parameters
    ----------
    coulomb_friction_nm : float
        Coulomb (dry) friction torque at each motor [N·m].  It is set-valued (stiction
        included) and applied implicitly at every plant step: the friction torques solve
        the box problem |τ_f,i| ≤ τ_c of maximal dissipation for the rates the step would
        reach without it (projected Jacobi with the motor-space inverse inertia of the start
        pose), then enter a second, exact constrained solve: a stuck motor stays stuck
        without the chatter of an explicit smooth sign, and the closures stay exact.
    detent_torque_nm : float
        Amplitude of the hybrid stepper's detent torque [N·m], −T_d sin(4 N θ) with N rotor teeth.
    encoder_noise_counts : float
        Standard deviation of the encoder noise, in counts (added before quantisation).
    seed : int
        Seed of the encoder-noise generator.
    """

    coulomb_friction_nm: float = 0.0
    detent_torque_nm: float = 0.0
    encoder_noise_counts: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("coulomb_friction_nm", "detent_torque_nm", "encoder_noise_counts"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(name, value, "must be finite and >= 0")

    def detent(self, theta: np.ndarray, teeth: int) -> np.ndarray:
        """Detent torque on the motor shafts [N·m], shape (6,)."""
        return -self.detent_torque_nm * np.sin(4 * teeth * theta)


@dataclass(frozen=True)
class SimulationSettings:
    """Numerical settings of the closed loop.

    Parameters
    ----------
    sample_time_s : float
        Control period [s]; 1 ms by default (an assumption: the paper does not say).
    substeps : int
        Plant steps per control period (plant step = sample_time_s / substeps).
    counts_per_rev : int
        Encoder resolution after quadrature (paper: 4096 × 4).
    baumgarte_frequency_hz : float
        Natural frequency of the closure stabilisation (critically damped) [Hz].
    max_error_rad : float
        A joint error above this stops the run as diverged.
    closure_limit_m : float
        A closure residual above this stops the run.
    """

    sample_time_s: float = ASSUMED_SAMPLE_TIME_S
    substeps: int = 5
    counts_per_rev: int = ENCODER_COUNTS_PER_REV
    baumgarte_frequency_hz: float = 40.0
    max_error_rad: float = 0.35
    closure_limit_m: float = 1e-6

    def __post_init__(self) -> None:
        if not (self.sample_time_s > 0 and np.isfinite(self.sample_time_s)):
            raise InvalidInputError("sample_time_s", self.sample_time_s, "must be > 0")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InvalidInputError("substeps", self.substeps, "must be a positive integer")
        if self.counts_per_rev < 1:
            raise InvalidInputError("counts_per_rev", self.counts_per_rev, "must be >= 1")

    @property
    def plant_step_s(self) -> float:
        return self.sample_time_s / self.substeps


@dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run, sampled at the control instants (K samples).

    Attributes
    ----------
    time_s : (K,)
    theta_rad, theta_ref_rad, theta_measured_rad : (K, 6) true, desired and encoder angles
    torque_command_nm, torque_nm : (K, 6) controller output and mean delivered torque over the period
    position, rotation : (K, 3), (K, 3, 3) true platform pose
    closure_residual_max_m : float, the worst closure residual of the run
    """

    time_s: np.ndarray
    theta_rad: np.ndarray
    theta_ref_rad: np.ndarray
    theta_measured_rad: np.ndarray
    torque_command_nm: np.ndarray
    torque_nm: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    closure_residual_max_m: float
    settings: SimulationSettings = field(repr=False)

    @property
    def joint_error_rad(self) -> np.ndarray:
        """True joint error θ − θ_d, (K, 6)."""
        return self.theta_rad - self.theta_ref_rad

    @property
    def measured_error_rad(self) -> np.ndarray:
        """Joint error as the encoders see it, (K, 6)."""
        return self.theta_measured_rad - self.theta_ref_rad


class Plant:
    """The exact constrained plant and its drive, stepped by :func:`simulate`.

    It owns one :class:`~rss6_pin.exact.ExactModel` (model and data are built once)
    and sets its closures' Baumgarte gains.  ``start_pose`` (position, rotation), home by
    default, is where the Coulomb friction's inertia is evaluated.
    """

    def __init__(self, design: Design, drive: Drive, settings: SimulationSettings,
                 effects: UnmodelledEffects | None = None, start_pose=None) -> None:
        self.exact = ExactModel(design)
        self.drive = drive
        self.settings = settings
        self.effects = effects or UnmodelledEffects()
        w = 2 * np.pi * settings.baumgarte_frequency_hz
        gains = pin.BaumgarteCorrectorParameters(w * w, 2 * w)
        for constraint in self.exact.chain.constraints:
            constraint.setBaumgarteCorrectorParameters(gains)
        h, pole = settings.plant_step_s, drive.pole_rad_s
        steps = np.arange(settings.substeps)[:, None]
        # Exact first-order current loop with the command held: i(t) = i* + (i0 − i*) e^{−ω_c t}.
        self._decay = np.exp(-pole * h * settings.substeps)
        self._mean_weights = np.exp(-pole * h * steps) * (-np.expm1(-pole * h) / (pole * h))
        self._inverse_inertia = None
        if self.effects.coulomb_friction_nm > 0:
            state = self.exact.assemble(*(start_pose or home_pose(design)))
            self._inverse_inertia = np.linalg.inv(self.exact.motor_terms(state)[0])

    def _coulomb(self, rate_free: np.ndarray) -> np.ndarray:
        """Friction torques τ_f, |τ_f,i| ≤ τ_c, that stop what they can of ``rate_free`` in one step."""
        inverse_inertia = self._inverse_inertia
        h, limit = self.settings.plant_step_s, self.effects.coulomb_friction_nm
        diagonal = h * np.diag(inverse_inertia)
        torque = np.zeros(6)
        for _ in range(FRICTION_SWEEPS):
            torque = np.clip(torque - (rate_free + h * inverse_inertia @ torque) / diagonal, -limit, limit)
        return torque

    def run(self, q: np.ndarray, v: np.ndarray, command_nm: np.ndarray, current_a: np.ndarray):
        """Advance one control period with the command held.

        Returns the new (q, v), the drive current at the end and the mean delivered torque over
        the period.
        """
        exact, chain = self.exact, self.exact.chain
        model, data, constraints, datas, prox = (
            exact.model, exact.data, chain.constraints, exact.constraint_data, exact.prox_settings)
        h, motor_q, motor_v = self.settings.plant_step_s, chain.motor_q, chain.motor_v
        friction, teeth = exact.design.viscous_friction, exact.design.rotor_teeth
        limit, k_m = self.drive.torque_limit_nm, self.drive.params.K_m
        target = np.clip(command_nm, -limit, limit) / k_m
        torques = k_m * (target + (current_a - target) * self._mean_weights)
        tau_tree = np.zeros(model.nv)
        for torque in torques:
            tau_tree[motor_v] = torque - friction * v[motor_v]
            if self.effects.detent_torque_nm:
                tau_tree[motor_v] += self.effects.detent(q[motor_q], teeth)
            a = pin.constraintDynamics(model, data, q, v, tau_tree, constraints, datas, prox)
            if self._inverse_inertia is not None:  # implicit Coulomb friction: a second, exact solve
                tau_tree[motor_v] += self._coulomb(v[motor_v] + h * a[motor_v])
                a = pin.constraintDynamics(model, data, q, v, tau_tree, constraints, datas, prox)
            v = v + h * a
            q = pin.integrate(model, q, h * v)
        current_a = target + (current_a - target) * self._decay
        return q, v, current_a, torques.mean(axis=0)

    def closure_residual(self) -> float:
        """Largest closure residual |B_i(coupler) − B_i(platform)| after the last plant step [m]."""
        return max(float(np.linalg.norm(cd.contact_placement_error.linear)) for cd in self.exact.constraint_data)


def simulate(
    plant_design: Design,
    controller: Controller,
    references: JointReferences,
    settings: SimulationSettings | None = None,
    effects: UnmodelledEffects | None = None,
    drive: Drive | None = None,
    progress: Callable[[int], None] | None = None,
) -> SimulationResult:
    """Run ``controller`` on the exact plant along ``references`` (sampled at the control instants).

    The mechanism starts at rest on the first reference pose, with the drive
    already delivering the first command (as if it had been holding the pose).

    Parameters
    ----------
    plant_design : Design
        The real machine (its payload may be unknown to the controller).
    controller : Controller
        Called once per sample; see :mod:`rss6_pin.control`.
    references : JointReferences
        Desired motion at t_k = k · sample_time_s, k = 0..K−1.
    progress : callable, optional
        Called with the number of samples done, every 100 samples.

    Raises
    ------
    SimulationDivergedError
        When a joint error exceeds ``settings.max_error_rad``, the closure residual
        ``settings.closure_limit_m``, or the state stops being finite; the message names
        the time and the state.
    """
    settings = settings or SimulationSettings()
    effects = effects or UnmodelledEffects()
    drive = drive or Drive.from_design(plant_design)
    times = references.poses.time_s
    if len(times) > 1 and not np.allclose(np.diff(times), settings.sample_time_s, rtol=1e-9, atol=1e-12):
        raise InvalidInputError("references", "time step", f"must be the sample time {settings.sample_time_s} s")
    poses = references.poses
    plant = Plant(plant_design, drive, settings, effects, (poses.position[0], poses.rotation[0]))
    start = plant.exact.assemble(poses.position[0], poses.rotation[0])
    q, v = start.q, start.v
    count = len(times)
    log = {name: np.zeros((count, 6)) for name in ("theta", "measured", "command", "torque")}
    positions, rotations = np.zeros((count, 3)), np.zeros((count, 3, 3))
    rng = np.random.default_rng(effects.seed)
    resolution = 2 * np.pi / settings.counts_per_rev
    chain = plant.exact.chain
    home = plant.exact.chain.model.jointPlacements[chain.platform_joint].translation
    controller.reset()
    current, previous, worst_residual = None, None, 0.0
    for k in range(count):
        theta = q[chain.motor_q]
        noisy = theta + effects.encoder_noise_counts * resolution * rng.standard_normal(6)
        measured = np.round(noisy / resolution) * resolution
        rate = np.zeros(6) if previous is None else (measured - previous) / settings.sample_time_s
        previous = measured
        reference = JointReference(
            theta_rad=references.theta_rad[k], theta_dot=references.theta_dot[k],
            theta_ddot=references.theta_ddot[k], position=poses.position[k], rotation=poses.rotation[k],
        )
        command = np.asarray(controller(Measurement(times[k], measured, rate), reference), dtype=float)
        if current is None:
            current = drive.current_reference(command)
        positions[k] = q[chain.platform_q][:3] + home
        rotations[k] = pin.Quaternion(q[chain.platform_q][3:]).normalized().toRotationMatrix()
        log["theta"][k], log["measured"][k], log["command"][k] = theta, measured, command
        _check(times[k], theta, references.theta_rad[k], command, worst_residual, settings)
        q, v, current, log["torque"][k] = plant.run(q, v, command, current)
        if k % RESIDUAL_EVERY == 0 or k == count - 1:
            worst_residual = max(worst_residual, plant.closure_residual())
        if progress is not None and (k + 1) % 100 == 0:
            progress(100)
    return SimulationResult(
        time_s=times, theta_rad=log["theta"], theta_ref_rad=references.theta_rad,
        theta_measured_rad=log["measured"], torque_command_nm=log["command"], torque_nm=log["torque"],
        position=positions, rotation=rotations, closure_residual_max_m=worst_residual, settings=settings,
    )


def _check(time_s, theta, theta_ref, command, residual, settings: SimulationSettings) -> None:
    """Stop a run that has left the meaningful region, with a message naming time and state."""
    error = theta - theta_ref
    worst = np.max(np.abs(error))
    if worst <= settings.max_error_rad and residual <= settings.closure_limit_m and np.isfinite(command).all():
        return
    if not (np.isfinite(worst) and np.isfinite(command).all()):
        reason = "the state or the torque command is not finite"
    elif worst > settings.max_error_rad:
        leg = int(np.argmax(np.abs(error))) + 1
        reason = f"joint {leg} error exceeds {np.degrees(settings.max_error_rad):.1f}° (controller diverged?)"
    else:
        reason = f"closure residual {residual:.3g} m exceeds {settings.closure_limit_m:g} m"
    raise SimulationDivergedError(time_s, reason, {
        "theta_deg": np.round(np.degrees(theta), 3).tolist(),
        "error_deg": np.round(np.degrees(error), 3).tolist(),
        "torque_command_nm": np.round(command, 4).tolist(),
    })
