"""Closed-loop simulation on the exact constrained plant.

The plant is the open tree of :mod:`rss6_pin.dynamics.model` with its six loop closures, whose constrained acceleration
a = f(q, v) + W(q) τ is the exact KKT solve (mu = 0; the closures held by Baumgarte stabilisation inside the
solve) of ``pinocchio.constraintDynamics``, computed in compiled code (:mod:`rss6_pin.dynamics.plant_kernels`;
``SimulationSettings.engine="numpy"`` runs Pinocchio's own, the reference).  It is integrated by one of two
schemes (:data:`INTEGRATORS`):

- ``"ab2"`` (the default): second order with ONE constrained solve per step.  The smooth part's rate of change
  ḟ is estimated from the previous step, ḟ ≈ (a_n − W_n (τ_n − τ_{n−1}) − a_{n−1}) / h, so that the torque's jump
  at each sample (the zero-order hold) never enters the extrapolation (W Δτ and W (τ̃ − τ̄) come with
  the step's solve, :meth:`~rss6_pin.dynamics.exact.StepSolver.responses`); then

      v ← v + h a + ½ h² ḟ,     q ← q ⊕ (h v + ½ h² (a + W (τ̃ − τ̄)) + ⅙ h³ ḟ),

  with τ̄ the step's mean drive torque and τ̃ its position-weighted mean (:class:`~rss6_pin.dynamics.motor.DriveStep`:
  the current loop's exponential within the step, and the latency's switch, are integrated exactly).  One step
  per 1 ms sample keeps the platform within 2e-7 m of a converged run over the paper's case I translation (the
  first step, with no history, is the Taylor step with ḟ = 0);
- ``"euler"``: semi-implicit Euler (v ← v + h a, q ← q ⊕ h v), first order, the simple reference.

The closure residual is read every :data:`RESIDUAL_EVERY` samples and its worst value over the run reported.

The loop, as in the paper's section 5 (its sample time is not given; 1 ms is our assumption):

    every sample_time_s:  encoders (4096 lines × 4 = 16384 counts/rev, 0.022°)
                          → backward-difference rates → controller → torque command
    after latency_s:      the command reaches the drive (a delay of whole samples plus a fraction)
    every plant step:     drive (:class:`~rss6_pin.dynamics.motor.Drive`: current loop, torque limit, optionally the
                          stepper's d-q electrical equations) → unmodelled effects → constrained dynamics
                          (:class:`~rss6_pin.dynamics.exact.StepSolver`; one compiled call fills its buffers,
                          :func:`rss6_pin.sim.step_kernels.plant_load_kernel`)

For a controller with a static linear law (``linear_law``: the PD, the LQR) or a compiled law of its own
(``compiled_law``: the SMC on a decoupled model) the whole loop runs compiled, 100 samples per call
(:mod:`rss6_pin.sim.loop_kernels`; ``SimulationSettings.compiled_loop=False`` runs the Python loop, its reference),
unless Euler or Pinocchio's solve need Python.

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

from rss6_pin.checks import count, finite_array, finite_number, vector
from rss6_pin.design import Design, as_design
from rss6_pin.dynamics.exact import ExactModel, StepSolver
from rss6_pin.dynamics.motor import Drive
from rss6_pin.engines import check_engine, kernels
from rss6_pin.errors import InvalidInputError, SimulationDivergedError
from rss6_pin.kinematics.rotations import from_quaternion
from rss6_pin.kinematics.trajectory import JointReferences
from rss6_pin.paper import ASSUMED_SAMPLE_TIME_S, ENCODER_COUNTS_PER_REV

from .assumptions import STARTS
from .control import Controller, JointReference, Measurement, prechecked

#: The closure residual is read every this many control periods (50 ms at 1 ms; reading it costs about two plant
#: steps).  A run that diverges between two readings is stopped by its joint errors.
RESIDUAL_EVERY = 50
#: Integration schemes of the plant (module docstring).
INTEGRATORS = ("ab2", "euler")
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
        (:func:`coulomb_friction_torque`, proxsuite), and their accelerations are added exactly
        from the step's KKT factorisation (:meth:`~rss6_pin.dynamics.exact.ExactModel.acceleration_response`):
        a stuck motor stays stuck without the chatter of an explicit smooth sign.
    detent_torque_nm : float
        Amplitude of the hybrid stepper's detent torque [N·m], −T_d sin(4 N θ) with N rotor teeth.
    encoder_noise_counts : float
        Standard deviation of the encoder noise, in counts (added before quantisation).
    seed : int
        Seed of the encoder-noise generator.
    encoder_phase_counts : float
        Where the count boundaries lie: the reading is rint(θ/q + φ) q for the count q, so that the home pose
        (θ = 0) reads 0 for any |φ| < ½ (homing zeroes the count there) and the boundaries sit at (k ± ½ − φ) q.
        0 puts home mid-count.
    """

    coulomb_friction_nm: float = 0.0
    detent_torque_nm: float = 0.0
    encoder_noise_counts: float = 0.0
    seed: int = 0
    encoder_phase_counts: float = 0.0

    def __post_init__(self) -> None:
        for name in ("coulomb_friction_nm", "detent_torque_nm", "encoder_noise_counts"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInputError(name, value, "must be finite and >= 0")
        if not abs(self.encoder_phase_counts) < 0.5:  # NaN fails too; at ±½ home would sit on a boundary
            raise InvalidInputError("encoder_phase_counts", self.encoder_phase_counts, "must be within (-0.5, 0.5)")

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
        Plant steps per control period (plant step = sample_time_s / substeps); one by default (the ``"ab2"``
        scheme holds 2e-7 m at one step per 1 ms sample).
    integrator : {"ab2", "euler"}
        The plant's integration scheme (module docstring).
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
    engine : {"numba", "numpy"}
        The plant's constrained solve: compiled (default, :mod:`rss6_pin.dynamics.plant_kernels`) or
        ``pinocchio.constraintDynamics``, the reference it is tested against (:meth:`ExactModel.step_solver`).
    compiled_loop : bool
        Run the whole loop compiled where it can (default; :mod:`rss6_pin.sim.loop_kernels`: a controller with a
        static linear law, the compiled solve, ``"ab2"``); False always runs
        the Python loop, the reference it is tested against.
    start : {"rest", "reference"}
        The mechanism starts on the first reference pose at rest (default) or moving with the reference's first
        twist.
    """

    sample_time_s: float = ASSUMED_SAMPLE_TIME_S
    substeps: int = 1
    integrator: str = "ab2"
    counts_per_rev: int = ENCODER_COUNTS_PER_REV
    baumgarte_frequency_hz: float = 40.0
    max_error_rad: float = 0.35
    closure_limit_m: float = 1e-6
    latency_s: float = 0.0
    engine: str = "numba"
    compiled_loop: bool = True
    start: str = "rest"

    def __post_init__(self) -> None:
        if not (self.sample_time_s > 0 and np.isfinite(self.sample_time_s)):
            raise InvalidInputError("sample_time_s", self.sample_time_s, "must be > 0")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InvalidInputError("substeps", self.substeps, "must be a positive integer")
        if self.integrator not in INTEGRATORS:
            raise InvalidInputError("integrator", self.integrator, f"must be one of {INTEGRATORS}")
        check_engine(self.engine)
        if not isinstance(self.compiled_loop, bool):
            raise InvalidInputError("compiled_loop", self.compiled_loop, "must be True or False")
        if self.start not in STARTS:
            raise InvalidInputError("start", self.start, f"must be one of {STARTS}")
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

    It owns one :class:`~rss6_pin.dynamics.exact.ExactModel` and its :class:`~rss6_pin.dynamics.exact.StepSolver` (the
    closures' stabilisation).  Each plant step is one compiled call that steps the drive
    (:func:`rss6_pin.dynamics.motor_kernels.drive_kernel`, as :meth:`~rss6_pin.dynamics.motor.Drive.advance`) and
    fills the solver's
    generalised forces and torque columns (:func:`rss6_pin.sim.step_kernels.plant_load_kernel`), the constrained solve
    and its back-substitution, then the update.  The d-axis current of the d-q drive model, and the ``"ab2"``
    scheme's previous step (acceleration and drive torque), are plant state kept here.
    """

    def __init__(self, design: Design, drive: Drive, settings: SimulationSettings,
                 effects: UnmodelledEffects | None = None) -> None:
        self.exact = ExactModel(design)
        self.drive = drive
        self.settings = settings
        self.effects = effects or UnmodelledEffects()
        self._solver = self.exact.step_solver(settings.baumgarte_frequency_hz, settings.engine)
        self._i_d = np.zeros(6)
        self._zeros = np.zeros(6)
        self._previous: tuple[np.ndarray, np.ndarray] | None = None
        self._step_s = settings.plant_step_s
        self._switch_s = settings.latency_fraction * settings.sample_time_s  # when the new command reaches the drive
        self._kernels = kernels("rss6_pin.sim.step_kernels")
        solver = self._solver
        #: The steps' shared inputs (:class:`rss6_pin.sim.step_kernels.PlantStep`), as the kernels take them.
        self.step_fields = tuple(self._kernels.PlantStep(
            tuple(drive.kernel_constants), self._step_s, self.exact.chain.motor_v, self.exact.design.viscous_friction,
            solver.tau_tree, solver.rhs, solver.motor_rows, 1.0 / settings.substeps))

    @property
    def solver(self) -> StepSolver:
        """The plant's :class:`~rss6_pin.dynamics.exact.StepSolver` (its buffers and, compiled, its layout)."""
        return self._solver

    def hand_over(self, i_d: np.ndarray, previous: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Take the drive's d-axis current and the ``"ab2"`` step's history (acceleration, mean torque; None before
        the first step) from a loop that stepped the plant outside :meth:`run` (:mod:`rss6_pin.sim.loop_kernels`)."""
        self._i_d, self._previous = i_d, previous

    def _detent(self, q: np.ndarray) -> np.ndarray:
        """The stepper's detent torque at the motor shafts at the step's start (zeros when it is off)."""
        if not self.effects.detent_torque_nm:
            return self._zeros
        return self.effects.detent(q[self.exact.chain.motor_q], self.exact.design.rotor_teeth)

    def run(self, q: np.ndarray, v: np.ndarray, command_nm: np.ndarray, current_a: np.ndarray,
            held_nm: np.ndarray | None = None):
        """Advance one control period: ``held_nm`` (if given) until the latency's fraction, then ``command_nm``.

        Returns the new (q, v), the drive q current at the end and the mean delivered torque over the period.
        """
        substeps, h = self.settings.substeps, self._step_s
        held = command_nm if held_nm is None else held_nm
        delivered = np.zeros(6)  # the period's mean torque, summed by the kernel
        for step in range(substeps):
            drive = np.empty((5, 6))  # i_q, torque, mean τ̄, position-weighted τ̃, i_d (motor_kernels.drive_kernel)
            first = self._previous is None
            self._kernels.plant_load_kernel(
                current_a, self._i_d, held, command_nm, self._switch_s - step * h if held_nm is not None else 0.0, v,
                self._detent(q), self._zeros if first else self._previous[1], first, self.step_fields, delivered,
                drive)
            current_a, self._i_d = drive[0], drive[4]
            q, v = self._step(q, v, drive[2], first)
        return q, v, current_a, delivered

    def _step(self, q: np.ndarray, v: np.ndarray, mean_nm: np.ndarray, first: bool):
        """One plant step of length h, the solver's buffers filled (module docstring); ``first``: no previous step."""
        exact, h = self.exact, self._step_s
        a = self._solver.acceleration(q, v)
        if self.settings.integrator == "euler":
            if self.effects.coulomb_friction_nm > 0:  # implicit: the rates the step would reach, then exactly W τ_f
                a = a + exact.acceleration_response(self._friction(v + h * a))
            v = v + h * a
            return pin.integrate(exact.model, q, h * v), v
        responses = self._solver.responses()
        out = np.empty((3, len(a)))
        self._kernels.second_order_step_kernel(a, responses, a if first else self._previous[0], v, h, first, out)
        self._previous = (a, mean_nm)
        step_q, v_next = out[1], out[2]
        if self.effects.coulomb_friction_nm > 0:  # implicit: the rates the step would reach, then exactly W τ_f
            extra = exact.acceleration_response(self._friction(v_next))
            step_q, v_next = step_q + 0.5 * h * h * extra, v_next + h * extra
        return pin.integrate(exact.model, q, step_q), v_next

    def _friction(self, v_free: np.ndarray) -> np.ndarray:
        """Implicit Coulomb friction torques of the step for the tree rates it would reach without them."""
        motors = self.exact.chain.motor_v
        return coulomb_friction_torque(self.exact.motor_inverse_inertia(), v_free[motors],
                                       self.settings.plant_step_s, self.effects.coulomb_friction_nm)

    def closure_residual(self) -> float:
        """Largest closure residual |B_i(coupler) − B_i(platform)| at the last plant step [m]."""
        return self.exact.step_closure_residual_m()


def _check_inputs(plant_design, controller, references, settings: SimulationSettings) -> None:
    """The arguments of :func:`simulate`, refused with the field and the rule before any model is built."""
    as_design(plant_design, "plant_design")
    if not isinstance(references, JointReferences):
        raise InvalidInputError("references", type(references).__name__,
                                "must be JointReferences (rss6_pin.kinematics.trajectory.joint_reference)")
    if len(references.poses.time_s) == 0:
        raise InvalidInputError("references", "0 samples", "must hold at least one sample to start from")
    if not (callable(controller) and all(hasattr(controller, a) for a in ("name", "sample_time_s", "reset"))):
        raise InvalidInputError("controller", type(controller).__name__, "must follow rss6_pin.sim.control.Controller: "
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

    The mechanism starts on the first reference pose, at rest or with the reference's first twist
    (``settings.start``), with the drive already delivering the first command (as if it had been holding the
    pose).

    Parameters
    ----------
    plant_design : Design
        The real machine (its payload may be unknown to the controller).
    controller : Controller
        Called once per sample; see :mod:`rss6_pin.sim.control`.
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
    plant = Plant(plant_design, drive, settings, effects)
    twist = references.poses.twist[0] if settings.start == "reference" else None
    loop = _Loop(plant, controller, _reference_samples(references), times, progress, twist)
    compiled = _compiled_law(controller, plant, loop)
    loop.run_python(0 if compiled is None else loop.run_compiled(*compiled))
    return loop.result(references)


def _compiled_law(controller, plant: Plant, loop: _Loop) -> tuple | None:
    """(the loop kernel, its ``law`` and ``references`` arguments) where the whole loop can run compiled
    (:mod:`rss6_pin.sim.loop_kernels`): ``compiled_loop`` set, the compiled plant solve, the ``"ab2"`` step, and a
    controller with a static ``linear_law`` (3, 6) or a ``compiled_law(samples, offsets)`` of its own that returns
    them (or None); None otherwise.  Coulomb friction runs compiled too
    (:func:`rss6_pin.sim.step_kernels.box_qp_kernel` in place of proxsuite's solve), and encoder noise (drawn up
    front, :attr:`_Loop.offsets`)."""
    settings = plant.settings
    if not settings.compiled_loop or plant.solver.layout is None or settings.integrator != "ab2":
        return None
    if hasattr(controller, "compiled_law"):
        return controller.compiled_law(loop.samples, loop.offsets)
    law = getattr(controller, "linear_law", None)
    if law is None:
        return None
    law = np.ascontiguousarray(law, dtype=float)
    if law.shape != (3, 6) or not np.isfinite(law).all():
        raise InvalidInputError("controller.linear_law", law.shape, "must be three finite rows of six: τ₀, K_θ, K_ω")
    samples = loop.samples
    return (kernels("rss6_pin.sim.loop_kernels").samples_kernel, law,
            (samples["theta_rad"], samples["theta_dot"], loop.offsets))


class _Loop:
    """One run of :func:`simulate`: the plant, the controller, the references and the logs, with the loop's state
    (q, v, the drive's current, the worst closure residual read), stepped sample by sample in Python
    (:meth:`run_python`) or, for a static linear law, in compiled chunks of 100 samples (:meth:`run_compiled`)."""

    def __init__(self, plant: Plant, controller, samples: dict, times: np.ndarray, progress,
                 twist: np.ndarray | None = None) -> None:
        self.plant, self.controller, self.samples, self.times = plant, controller, samples, times
        self.progress = progress
        start = plant.exact.assemble(samples["position"][0], samples["rotation"][0], twist)
        self.q, self.v, self.current, self.worst_residual = start.q, start.v, None, 0.0
        count = len(times)
        self.logs = np.zeros((5, count, 6))  # θ, θ_m, θ̇_m, τ command, τ delivered
        self.log = dict(zip(("theta", "measured", "rate", "command", "torque"), self.logs, strict=True))
        self.platform_q = np.zeros((count, 7))
        self.resolution = 2 * np.pi / plant.settings.counts_per_rev
        #: (K, 6) what each sample's encoders add to θ before they quantise it [rad]: the phase of the count
        #: boundaries and the encoder noise, drawn up front (seeded) so that both loops read the same counts.
        self.offsets = np.full((count, 6), plant.effects.encoder_phase_counts * self.resolution)
        if plant.effects.encoder_noise_counts:
            rng = np.random.default_rng(plant.effects.seed)
            self.offsets += plant.effects.encoder_noise_counts * self.resolution * rng.standard_normal((count, 6))
        controller.reset()

    def run_python(self, begin: int) -> None:
        """Samples ``begin``.. to the end, one Python call per step."""
        plant, samples, log = self.plant, self.samples, self.log
        settings = plant.settings
        seen = {name: _read_only(log[name]) for name in ("measured", "rate")}  # what the controller is handed
        chain, count, delay = plant.exact.chain, len(self.times), settings.latency_samples
        time_s, theta_ref = self.times.tolist(), samples["theta_rad"]
        q, v, current = self.q, self.v, self.current
        for k in range(begin, count):
            theta = log["theta"][k]
            plant._kernels.encoder_kernel(q, chain.motor_q, self.offsets[k], self.resolution, log["measured"][k - 1],
                                        settings.sample_time_s, k == 0, theta, log["measured"][k], log["rate"][k])
            measurement = prechecked(Measurement, time_s=time_s[k], theta_rad=seen["measured"][k],
                                     theta_dot=seen["rate"][k])
            target = prechecked(JointReference, theta_rad=theta_ref[k], theta_dot=samples["theta_dot"][k],
                                theta_ddot=samples["theta_ddot"][k], position=samples["position"][k],
                                rotation=samples["rotation"][k])
            command = _command(self.controller(measurement, target), log["command"][k])
            if current is None:
                current = plant.drive.current_reference(command, v[chain.motor_v])
            self.platform_q[k] = q[chain.platform_q]
            if not (plant._kernels.within_limits_kernel(theta, theta_ref[k], command, settings.max_error_rad)
                    and self.worst_residual <= settings.closure_limit_m):
                _stop(time_s[k], theta, theta_ref[k], command, self.worst_residual, settings)
            q, v, current, log["torque"][k] = plant.run(q, v, log["command"][max(0, k - delay)], current,
                                                        log["command"][max(0, k - delay - 1)])
            if k % RESIDUAL_EVERY == 0 or k == count - 1:
                self.worst_residual = max(self.worst_residual, plant.closure_residual())
            if self.progress is not None and (k + 1) % 100 == 0:
                self.progress(100)

    def run_compiled(self, kernel, law, references) -> int:
        """Samples from the first on, in compiled chunks of ``kernel`` (:func:`rss6_pin.sim.loop_kernels.samples_kernel`
        or a controller's), until the end, a step the compiled solve refuses or a sample the law leaves to Python;
        returns the sample the Python loop goes on from, with the plant's state handed over (and the controller's,
        through its ``compiled_handover(k)``)."""
        loop_kernels = kernels("rss6_pin.sim.loop_kernels")
        plant, settings, samples, count = self.plant, self.plant.settings, self.samples, len(self.times)
        exact, solver, nv = plant.exact, plant.solver, plant.exact.model.nv
        run_settings = loop_kernels.LoopSettings(
            settings.sample_time_s, settings.plant_step_s, settings.latency_fraction * settings.sample_time_s,
            self.resolution, settings.max_error_rad, settings.closure_limit_m, plant.effects.detent_torque_nm,
            float(exact.design.rotor_teeth), settings.substeps, settings.latency_samples, RESIDUAL_EVERY, count,
            plant.effects.coulomb_friction_nm)
        state = loop_kernels.empty_state(self.q, self.v)
        logs = loop_kernels.LoopLogs(*self.logs, self.platform_q)
        buffers = loop_kernels.LoopBuffers(np.empty((nv, 2)), np.empty(nv), np.empty((3, nv)), np.empty((5, 6)),
                                           np.zeros(6), np.empty(exact.model.nq), solver.work, np.eye(6),
                                           np.empty((nv, 6)), np.empty((6, 6)), np.empty((2, 6)), np.empty((8, 6)))
        fields = (tuple(run_settings), tuple(solver.layout), plant.step_fields, tuple(state), tuple(logs),
                  tuple(buffers))  # as the kernels take them
        k, status = 0, loop_kernels.RAN
        while k < count and status == loop_kernels.RAN:
            k, status = kernel(k, min(k - k % 100 + 100, count), law, references, *fields)
            if status == loop_kernels.STOPPED:
                _stop(float(self.times[k]), self.log["theta"][k], samples["theta_rad"][k], self.log["command"][k],
                      float(state.worst[0]), settings)
            if status == loop_kernels.RAN and self.progress is not None and k % 100 == 0:
                self.progress(100)
        self.q, self.v, self.worst_residual = state.q, state.v, float(state.worst[0])
        self.current = state.drive[0].copy() if state.driven[0] else None
        plant.hand_over(state.drive[1].copy(),
                        (state.previous_a.copy(), state.previous_mean.copy()) if state.stepped[0] else None)
        if hasattr(self.controller, "compiled_handover"):
            self.controller.compiled_handover(k)
        return k

    def result(self, references: JointReferences) -> SimulationResult:
        """The run's record (:class:`SimulationResult`)."""
        chain, log = self.plant.exact.chain, self.log
        home = chain.model.jointPlacements[chain.platform_joint].translation
        return SimulationResult(
            time_s=self.times, theta_rad=log["theta"], theta_ref_rad=references.theta_rad,
            theta_measured_rad=log["measured"], torque_command_nm=log["command"], torque_nm=log["torque"],
            position=self.platform_q[:, :3] + home, rotation=from_quaternion(self.platform_q[:, 3:]),
            closure_residual_max_m=self.worst_residual, settings=self.plant.settings,
        )


def _reference_samples(references: JointReferences) -> dict[str, np.ndarray]:
    """The references' arrays, checked once for the whole run (shapes, finite) and read-only, keyed by the fields
    of :class:`~rss6_pin.sim.control.JointReference`: each sample is then handed to the controller unchecked."""
    count = len(references.poses.time_s)
    arrays = {"theta_rad": (references.theta_rad, (count, 6)), "theta_dot": (references.theta_dot, (count, 6)),
              "theta_ddot": (references.theta_ddot, (count, 6)), "position": (references.poses.position, (count, 3)),
              "rotation": (references.poses.rotation, (count, 3, 3))}
    samples = {}
    for name, (value, shape) in arrays.items():
        array = np.array(finite_array(f"references.{name}", value))
        if array.shape != shape:
            raise InvalidInputError(f"references.{name}", array.shape, f"must have shape {shape}")
        array.setflags(write=False)
        samples[name] = array
    return samples


def _read_only(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array`` (its rows are read-only views too)."""
    view = array.view()
    view.setflags(write=False)
    return view


def _command(value: object, row: np.ndarray) -> np.ndarray:
    """The controller's output written into its log ``row`` (6,), refused unless it is six numbers."""
    if type(value) is np.ndarray and value.shape == (6,):
        row[:] = value
    else:
        row[:] = vector("controller output [N·m]", value, 6)
    return row


def _stop(time_s, theta, theta_ref, command, residual, settings: SimulationSettings) -> None:
    """Stop a run that has left the meaningful region, with a message naming time and state."""
    error = theta - theta_ref
    worst = max(error.max(), -error.min())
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
