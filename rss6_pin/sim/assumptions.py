"""Every value the reproduction needs that the paper does not give, with the reason for each default.

The paper (§5) gives the gains (K = [80, 27.5e-3]; λ = 18, η = 0.1, F = 1.6), the encoders (4096 lines, ×4) and
the trajectories, and nothing else of the loop.  The record :class:`Assumptions` holds the rest.  Each default
was chosen from the paper's text, the hardware it names, or physics, *before* any simulated figure was compared
with Tables II-III, and none of them is tuned on those tables; the reasons are written beside the fields
(``dataclasses.fields(Assumptions)[i].metadata["reason"]``) and printed at the top of every report.  A TOML file
(``rss6 reproduce --assumptions FILE.toml``) overrides any of them::

    latency_s = 0.003
    smc_boundary_layer_rad_s = 0.5
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field

from rss6_pin.checks import finite_number
from rss6_pin.dynamics.motor import ELECTRICAL_MODELS
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import ASSUMED_SAMPLE_TIME_S, ENCODER_COUNTS_PER_REV, SMC_ETA_NM, SMC_SWITCHING_GAIN_NM

#: How a run starts (:class:`rss6_pin.sim.simulation.SimulationSettings`'s ``start``).
STARTS = ("rest", "reference")


def rate_quantum_rad_s(sample_time_s: float) -> float:
    """The backward-difference rate of one encoder count per sample, 2π / (16384 T) [rad/s]."""
    return 2.0 * math.pi / ENCODER_COUNTS_PER_REV / sample_time_s


def _assumed(default: object, unit: str, reason: str, low: float | None = None, high: float | None = None):
    return field(default=default, metadata={"unit": unit, "reason": reason, "range": (low, high)})


#: The SMC's reference joint inertia [kg·m²]: about the smallest eigenvalue (1.23e-3) of the exact motor-space
#: mass matrix at home, the inertia its sampled loop must stay damped on.
REFERENCE_INERTIA_KG_M2 = 1.2e-3
#: The loop gain ρ = k T / M_ref the SMC's damping A is a third of (a sampled loop stays damped while k T / M < 1).
LOOP_GAIN_RATIO = 0.5


def smc_damping_rule(sample_time_s: float) -> float:
    """A of Eq. (34) by its declared rule: a third of the gain ρ M_ref / T, 0.2 N·m·s/rad at 1 ms."""
    return LOOP_GAIN_RATIO * REFERENCE_INERTIA_KG_M2 / sample_time_s / 3.0


def smc_boundary_layer_rule(sample_time_s: float, switching_gain_nm: float = SMC_SWITCHING_GAIN_NM) -> float:
    """Φ of sat(s/Φ) by its declared rule, F q_ω / η: a one-count flicker of the measured rate (q_ω, one count per
    sample) moves the switching torque F sat(s/Φ) by at most η; 6.14 rad/s at 1 ms for F = 1.6 N·m."""
    return switching_gain_nm * rate_quantum_rad_s(sample_time_s) / SMC_ETA_NM


DEFAULT_BOUNDARY_LAYER_RAD_S = smc_boundary_layer_rule(ASSUMED_SAMPLE_TIME_S)


@dataclass(frozen=True)
class Assumptions:
    """The values the paper does not give (module docstring); SI units, each validated at construction."""

    sample_time_s: float = _assumed(
        ASSUMED_SAMPLE_TIME_S, "s",
        "1 kHz, the usual rate of a Simulink/QUARC real-time target with the Quanser Q-PIDe board the paper names",
        1e-4, 1e-2)
    smc_damping_nms_per_rad: float = _assumed(
        smc_damping_rule(ASSUMED_SAMPLE_TIME_S), "N·m·s/rad",
        "A of Eq. (34): a third of the gain k = 0.5 M_ref/T that keeps the sampled loop well damped "
        "(M_ref = 1.2e-3 kg·m², the smallest eigenvalue of the exact motor inertia at home)", 0.0, 5.0)
    smc_boundary_layer_rad_s: float = _assumed(
        DEFAULT_BOUNDARY_LAYER_RAD_S, "rad/s",
        "Φ of sat(s/Φ) = F q_ω / η: a one-count flicker of the encoder rate (q_ω = 2π/16384/T = 0.38 rad/s) moves "
        "the switching torque by at most η = 0.1 N·m, the margin of the sliding condition (Eq. 33)", 1e-3, 100.0)
    torque_limit_nm: float = _assumed(
        2.0, "N·m",
        "the paper's own F = 1.6 N·m on top of the 0.21 N·m holding torque needs 1.81 N·m: the motors are of the "
        "2 N·m class (76-mm NEMA-23 hybrid steppers), so the paper's switching gain is never clipped", 0.05, 20.0)
    current_loop_bandwidth_hz: float = _assumed(
        500.0, "Hz",
        "a chopper stepper driver's current loop (L/R = 4.3 ms is 37 Hz open loop; drivers close it at a few "
        "hundred Hz to a kHz)", 1.0, 1e5)
    latency_s: float = _assumed(
        1e-3, "s",
        "one sample: QUARC's HIL Read-Write block writes in each step the output computed in the previous one", 0.0,
        0.05)
    coulomb_friction_nm: float = _assumed(
        0.0, "N·m", "none: Eq. (22) models the motors' friction as viscous (K_v) only", 0.0, 5.0)
    detent_torque_nm: float = _assumed(
        0.0, "N·m", "none: Eq. (22) has no detent term", 0.0, 1.0)
    encoder_noise_counts: float = _assumed(
        0.0, "counts", "none beyond the quantisation: optical encoders do not miss counts", 0.0, 10.0)
    encoder_phase_counts: float = _assumed(
        0.0, "counts",
        "home mid-count: homing zeroes the count at home, and where the count boundaries lie around it (within "
        "half a count) is not known; the reproduction runs its fitted tables again at other phases", -0.49, 0.49)
    torque_gain: float = _assumed(
        1.0, "",
        "1: the drive delivers the torque commanded (the gains in SI, K_m of SPEC); a gain in other units or a "
        "mis-scaled command path would show as another value", 0.01, 20.0)
    rate_source_gain_rad_s_per_nm: float = _assumed(
        0.0, "rad/s per N·m",
        "0: a torque source, as the paper's Eq. (22) models the motors; the paper's microstepping drives take "
        "step-rate commands, which a rate source of this gain models (Drive)", 0.0, 100.0)
    log_time_offset_s: float = _assumed(
        0.0, "s",
        "0: the logged measurement and the reference share one clock; a late stamp on the measurement would add "
        "a pure lag to the error of Eq. (40)", -0.5, 0.5)
    start: str = _assumed(
        "rest", "",
        "at rest on the first reference pose: the paper's runs start from the machine at home, while its sine "
        "references start at speed (9.4 mm/s in case I translation); 'reference' starts the mechanism moving with "
        "the reference")
    motor_model: str = _assumed(
        "current-source", "",
        "the controllers command torque and the paper's K_m = 0.000455 is probably a misprint (SPEC): a current "
        "source behind the current loop; 'dq' puts the stepper's Eq. (23) in the loop")

    def __post_init__(self) -> None:
        for spec in dataclasses.fields(self):
            value = getattr(self, spec.name)
            if spec.name in ("motor_model", "start"):
                allowed = ELECTRICAL_MODELS if spec.name == "motor_model" else STARTS
                if value not in allowed:
                    raise InvalidInputError(spec.name, value, f"must be one of {allowed}")
                continue
            value = finite_number(spec.name, value)
            low, high = spec.metadata["range"]
            if not low <= value <= high:
                raise InvalidInputError(spec.name, value, f"must be in [{low:g}, {high:g}] {spec.metadata['unit']}")
            object.__setattr__(self, spec.name, value)

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Assumptions:
        """The defaults with the keys of a TOML file (top level or an ``[assumptions]`` table) replaced.

        Raises
        ------
        InvalidInputError
            The file is unreadable or not TOML, a key is unknown, or a value is out of its range.
        """
        try:
            with open(path, "rb") as handle:
                data = tomllib.load(handle)
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise InvalidInputError("assumptions", str(path), f"cannot be read as TOML: {exc}") from exc
        data = data.get("assumptions", data)
        known = {spec.name for spec in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidInputError("assumptions", unknown, f"unknown key(s); known: {sorted(known)}")
        return cls(**data)

    def to_dict(self) -> dict[str, float | str]:
        """Field name (its unit in the name) → value, for tables.json."""
        return dataclasses.asdict(self)

    def at_sample_time(self, sample_time_s: float) -> Assumptions:
        """The same assumptions at another sample time, with A and Φ recomputed by their rules
        (:func:`smc_damping_rule`, :func:`smc_boundary_layer_rule`) where they hold their rule's value (a value set
        on its own stays)."""
        moved: dict[str, float] = {"sample_time_s": sample_time_s}
        if math.isclose(self.smc_damping_nms_per_rad, smc_damping_rule(self.sample_time_s), rel_tol=1e-12):
            moved["smc_damping_nms_per_rad"] = smc_damping_rule(sample_time_s)
        if math.isclose(self.smc_boundary_layer_rad_s, smc_boundary_layer_rule(self.sample_time_s), rel_tol=1e-12):
            moved["smc_boundary_layer_rad_s"] = smc_boundary_layer_rule(sample_time_s)
        return dataclasses.replace(self, **moved)

    def rows(self) -> list[tuple[str, str, str, bool]]:
        """(name, value with unit, reason, whether it differs from the default) per field, for reports."""
        default = Assumptions()
        out = []
        for spec in dataclasses.fields(self):
            value = getattr(self, spec.name)
            shown = value if isinstance(value, str) else f"{value:.4g} {spec.metadata['unit']}".strip()
            out.append((spec.name, shown, spec.metadata["reason"], value != getattr(default, spec.name)))
        return out
