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
    after latency_s:      the command reaches the drive (a delay of whole samples plus a fraction)
    every plant step:     drive (:class:`~rss6_pin.motor.Drive`: current loop, torque limit, optionally the
                          stepper's d-q electrical equations) → unmodelled effects → constrained dynamics
                          (:meth:`~rss6_pin.exact.ExactModel.constrained_acceleration`)

Optional unmodelled effects (:class:`UnmodelledEffects`, all off by default):
Coulomb friction at the motors (solved exactly as a box-constrained QP with proxsuite at
every plant step, :func:`coulomb_friction_torque`), the stepper's detent torque, encoder
noise.  A payload unknown to the controller is simply a plant design with ``payload_mass``
set while the controller keeps the nominal design.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import proxsuite

from .checks import count, finite_number, vector
from .control import Controller, JointReference, Measurement
from .design import Design, as_design
from .errors import InvalidInputError, SimulationDivergedError
from .exact import ExactModel
from .motor import Drive
from .paper import ASSUMED_SAMPLE_TIME_S, ENCODER_COUNTS_PER_REV
from .trajectory import JointReferences

#: The closure residual is read every this many control periods (reading it costs more than a plant step).
RESIDUAL_EVERY = 10
#: Absolute tolerance of the friction QP's KKT residual [N·m and rad/s mixed, as proxsuite scales it]: far below
#: a rate quantum of the encoders (0.38 rad/s / 16384 per count at 1 ms) and a micro-N·m of torque.
FRICTION_QP_TOLERANCE = 1e-12


@dataclass(frozen=True)
class UnmodelledEffects:
    """Effects of the real machine that no rigid-body model holds (all off by default).

    Parameters
    ----------
    coulomb_friction_nm : float
        Coulomb (dry) friction torque at each motor [N·m].  It is set-valued (stiction
        included) and applied implicitly at every plant step: the friction torques solve
        the box-constrained QP of maximal dissipation for the rates the step would reach
        without it, with the step's exact motor-space inverse inertia
        (:func:`coulomb_friction_torque`, proxsuite), then enter a second, exact constrained
        solve: a stuck motor stays stuck without the chatter of an explicit smooth sign.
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
    latency_s : float
        Loop latency [s]: the command computed at t_k reaches the drive at t_k + latency_s
        (:attr:`latency_samples` whole samples plus :attr:`latency_fraction` of one).
    """

    sample_time_s: float = ASSUMED_SAMPLE_TIME_S
    substeps: int = 5
    counts_per_rev: int = ENCODER_COUNTS_PER_REV
    baumgarte_frequency_hz: float = 40.0
    max_error_rad: float = 0.35
    closure_limit_m: float = 1e-6
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        if not (self.sample_time_s > 0 and np.isfinite(self.sample_time_s)):
            raise InvalidInputError("sample_time_s", self.sample_time_s, "must be > 0")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InvalidInputError("substeps", self.substeps, "must be a positive integer")
        count("counts_per_rev", self.counts_per_rev, minimum=1)
        for name in ("max_error_rad", "closure_limit_m"):
            finite_number(name, getattr(self, name), positive=True)
        finite_number("baumgarte_frequency_hz", self.baumgarte_frequency_hz, non_negative=True)
        if not (np.isfinite(self.latency_s) and 0 <= self.latency_s <= 0.1):
            raise InvalidInputError("latency_s", self.latency_s, "must be in [0, 0.1] s")

    @property
    def plant_step_s(self) -> float:
        return self.sample_time_s / self.substeps

    @property
    def latency_samples(self) -> int:
        """Whole samples of the latency."""
        return int(np.floor(self.latency_s / self.sample_time_s + 1e-9))

    @property
    def latency_fraction(self) -> float:
        """The latency's fraction of a sample beyond :attr:`latency_samples`, in [0, 1)."""
        return max(0.0, self.latency_s / self.sample_time_s - self.latency_samples)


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


def coulomb_friction_torque(inverse_inertia: np.ndarray, rate_free: np.ndarray, step_s: float,
                            limit_nm: float) -> np.ndarray:
    """Implicit Coulomb friction of one step: the box-constrained QP of maximal dissipation (proxsuite).

    With W the motor-space inverse inertia (∂θ̈/∂τ) and u the rates the step would reach without friction,
    the rates with friction are θ̇⁺ = u + h W τ_f.  The friction torques solve

        min_τ ½ h τᵀ W τ + uᵀ τ   subject to  −τ_c ≤ τ_i ≤ τ_c,

    whose KKT conditions are Coulomb's law: θ̇⁺_i = 0 where |τ_f,i| < τ_c (stick), and τ_f,i = −τ_c sgn θ̇⁺_i
    otherwise (slip).  For one joint (W = 1/J) it is τ_f = clip(−J u / h, −τ_c, τ_c).

    Returns
    -------
    numpy.ndarray, shape (6,)
        τ_f [N·m].
    """
    hessian = step_s * 0.5 * (inverse_inertia + inverse_inertia.T)
    bound = np.full(len(rate_free), float(limit_nm))
    result = proxsuite.proxqp.dense.solve(
        H=hessian, g=np.asarray(rate_free, dtype=float), l_box=-bound, u_box=bound,
        eps_abs=FRICTION_QP_TOLERANCE, eps_rel=0.0)
    return np.clip(np.asarray(result.x), -bound, bound)


class Plant:
    """The exact constrained plant and its drive, stepped by :func:`simulate`.

    It owns one :class:`~rss6_pin.exact.ExactModel` (which owns the closures' stabilisation) and
    steps the :class:`~rss6_pin.motor.Drive` through its public :meth:`~rss6_pin.motor.Drive.step`.
    The d-axis current of the d-q drive model is plant state kept here.
    """

    def __init__(self, design: Design, drive: Drive, settings: SimulationSettings,
                 effects: UnmodelledEffects | None = None) -> None:
        self.exact = ExactModel(design)
        self.drive = drive
        self.settings = settings
        self.effects = effects or UnmodelledEffects()
        self._i_d = np.zeros(6)

    def _motor_torque(self, q: np.ndarray, drive_nm: np.ndarray) -> np.ndarray:
        """Net motor-shaft torque of a step but the viscous and Coulomb friction: drive plus detent."""
        if not self.effects.detent_torque_nm:
            return drive_nm
        return drive_nm + self.effects.detent(q[self.exact.chain.motor_q], self.exact.design.rotor_teeth)

    def _drive_torque(self, current_a, command_nm, held_nm, start_s, rate) -> tuple[np.ndarray, np.ndarray]:
        """Mean drive torque over one plant step and the q current at its end; the command switches from
        ``held_nm`` to ``command_nm`` at the latency's fraction of the period."""
        h = self.settings.plant_step_s
        switch_s = self.settings.latency_fraction * self.settings.sample_time_s
        pieces = [(command_nm, h)]
        if held_nm is not None and switch_s > start_s:
            first = min(h, switch_s - start_s)
            pieces = [(held_nm, first), (command_nm, h - first)]
        mean = np.zeros(6)
        for command, length in pieces:
            if length <= 0:
                continue
            out = self.drive.step(current_a, command, length, rate, self._i_d)
            mean += out.mean_torque_nm * (length / h)
            current_a, self._i_d = out.i_q_a, out.i_d_a * np.ones(6)
        return mean, current_a

    def run(self, q: np.ndarray, v: np.ndarray, command_nm: np.ndarray, current_a: np.ndarray,
            held_nm: np.ndarray | None = None):
        """Advance one control period: ``held_nm`` (if given) until the latency's fraction, then ``command_nm``.

        Returns the new (q, v), the drive q current at the end and the mean delivered torque over the period.
        """
        exact, settings = self.exact, self.settings
        h, motors, frequency = settings.plant_step_s, exact.chain.motor_v, settings.baumgarte_frequency_hz
        delivered = np.zeros(6)
        for step in range(settings.substeps):
            drive_nm, current_a = self._drive_torque(current_a, command_nm, held_nm, step * h, v[motors])
            delivered += drive_nm / settings.substeps
            torque = self._motor_torque(q, drive_nm)
            a = exact.constrained_acceleration(q, v, torque, frequency)
            if self.effects.coulomb_friction_nm > 0:  # implicit Coulomb friction: a second, exact solve
                friction = coulomb_friction_torque(exact.motor_inverse_inertia(), v[motors] + h * a[motors], h,
                                                   self.effects.coulomb_friction_nm)
                a = exact.constrained_acceleration(q, v, torque + friction, frequency)
            v = v + h * a
            q = pin.integrate(exact.model, q, h * v)
        return q, v, current_a, delivered

    def closure_residual(self) -> float:
        """Largest closure residual |B_i(coupler) − B_i(platform)| at the last plant step [m]."""
        return self.exact.step_closure_residual_m()


def _check_inputs(plant_design, controller, references, settings: SimulationSettings) -> None:
    """The arguments of :func:`simulate`, refused with the field and the rule before any model is built."""
    as_design(plant_design, "plant_design")
    if not isinstance(references, JointReferences):
        raise InvalidInputError("references", type(references).__name__,
                                "must be JointReferences (rss6_pin.trajectory.joint_reference)")
    if len(references.poses.time_s) == 0:
        raise InvalidInputError("references", "0 samples", "must hold at least one sample to start from")
    if not (callable(controller) and all(hasattr(controller, a) for a in ("name", "sample_time_s", "reset"))):
        raise InvalidInputError("controller", type(controller).__name__, "must follow rss6_pin.control.Controller: "
                                "name, sample_time_s, reset() and __call__(measurement, reference)")
    period = finite_number("controller.sample_time_s", controller.sample_time_s, positive=True)
    if not math.isclose(period, settings.sample_time_s, rel_tol=1e-9):
        raise InvalidInputError("controller.sample_time_s", period, f"must equal the simulation's sample time "
                                f"{settings.sample_time_s:g} s (the controller was designed for another rate)")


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
    _check_inputs(plant_design, controller, references, settings)
    effects = effects or UnmodelledEffects()
    drive = drive or Drive.from_design(plant_design)
    times = references.poses.time_s
    if len(times) > 1 and not np.allclose(np.diff(times), settings.sample_time_s, rtol=1e-9, atol=1e-12):
        raise InvalidInputError("references", "time step", f"must be the sample time {settings.sample_time_s} s")
    poses = references.poses
    plant = Plant(plant_design, drive, settings, effects)
    start = plant.exact.assemble(poses.position[0], poses.rotation[0])
    q, v = start.q, start.v
    count = len(times)
    log = {name: np.zeros((count, 6)) for name in ("theta", "measured", "command", "torque")}
    positions, rotations = np.zeros((count, 3)), np.zeros((count, 3, 3))
    rng = np.random.default_rng(effects.seed)
    resolution = 2 * np.pi / settings.counts_per_rev
    chain = plant.exact.chain
    home = chain.model.jointPlacements[chain.platform_joint].translation
    controller.reset()
    current, previous, worst_residual, commands = None, None, 0.0, []
    for k in range(count):
        theta = q[chain.motor_q]
        noisy = theta + effects.encoder_noise_counts * resolution * rng.standard_normal(6)
        measured = np.round(noisy / resolution) * resolution
        rate = np.zeros(6) if previous is None else (measured - previous) / settings.sample_time_s
        previous = measured
        command = vector("controller output [N·m]", controller(Measurement(times[k], measured, rate),
                                                               _reference(references, k)), 6)
        if current is None:
            current = drive.current_reference(command)
        commands.append(command)
        positions[k] = q[chain.platform_q][:3] + home
        rotations[k] = pin.Quaternion(q[chain.platform_q][3:]).normalized().toRotationMatrix()
        log["theta"][k], log["measured"][k], log["command"][k] = theta, measured, command
        _check(times[k], theta, references.theta_rad[k], command, worst_residual, settings)
        delay = settings.latency_samples  # the command of sample k − delay, after the one before it
        q, v, current, log["torque"][k] = plant.run(q, v, commands[max(0, k - delay)], current,
                                                    commands[max(0, k - delay - 1)])
        if k % RESIDUAL_EVERY == 0 or k == count - 1:
            worst_residual = max(worst_residual, plant.closure_residual())
        if progress is not None and (k + 1) % 100 == 0:
            progress(100)
    return SimulationResult(
        time_s=times, theta_rad=log["theta"], theta_ref_rad=references.theta_rad,
        theta_measured_rad=log["measured"], torque_command_nm=log["command"], torque_nm=log["torque"],
        position=positions, rotation=rotations, closure_residual_max_m=worst_residual, settings=settings,
    )


def _reference(references: JointReferences, k: int) -> JointReference:
    """The controller's view of the k-th reference sample."""
    poses = references.poses
    return JointReference(theta_rad=references.theta_rad[k], theta_dot=references.theta_dot[k],
                          theta_ddot=references.theta_ddot[k], position=poses.position[k], rotation=poses.rotation[k])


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
