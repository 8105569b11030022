"""The SMC retuned from computed bounds on its estimation error F (Eqs. 36-39): the bounds, the SMCs compared side by
side, and the certificate each run carries.

The sliding-mode argument of §4.2 (Eqs. 38-39) holds while the estimation error of the model the SMC uses,
Δf = τ̂ − τ = (M̂ − M) q̈_r + (N̂ − N) (Eq. 36), stays within F − η on every joint.  The paper takes F = 1.6 N·m on
every joint; :func:`~rss6_pin.analysis.model_error.bounds_search.compute_bounds` computes sup |Δf_i| over a region.
For each of the paper's four experiments, :func:`tunings` lists the SMCs compared:

- ``paper``: F = 1.6 N·m, the declared Φ;
- ``bound-held``: F_i = bound_i + η from the paper variant's bound over the declared region, Φ held at its declared
  value (the literal retune: a smaller F is a softer switching term);
- ``bound-scaled``: the same F with Φ scaled with F (the constant-slope retune: inside the boundary layer the loop
  is the paper SMC's);
- ``envelope-held``: F from the paper variant's bound over the region the experiment visits (its own trajectory's
  envelope with the declared margins, :data:`~rss6_pin.analysis.model_error.error_region.SafetyFactors`), Φ held;
- ``consistent-held``: SPEC's consistent model as the estimate, with its own bound, Φ held;
- ``exact-held``: the exact model (no payload) as the estimate, F the bound of the payload's torque alone, Φ held.

The bounds are computed by the job (:func:`bound_regions`, one task per region on the executor) with
:data:`RETUNE_SEARCH`, or read from a user's ``bounds.json`` (:func:`checked_bounds`).  :func:`certificate` is the
check along a run: max_t |Δf_i(t)| / (F_i − η_i) per joint at the states the controller measured, Δf from the
estimate the controller recorded and the exact model with the plant's true payload; a ratio above 1 puts the run
outside its guarantee.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from rss6_pin.analysis.model_error.bounds_search import compute_bounds
from rss6_pin.analysis.model_error.error_bounds import Bounds, load_bounds
from rss6_pin.analysis.model_error.error_region import (
    EXPERIMENTS,
    ErrorRegion,
    SafetyFactors,
    default_region,
    experiment_envelope,
)
from rss6_pin.analysis.model_error.search_settings import SearchSettings
from rss6_pin.controllers.smc import SMCGains, SMCHistory
from rss6_pin.design import Design
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import InvalidInputError
from rss6_pin.paper import SMC_ETA_NM, SMC_LAMBDA_PER_S, SMC_SWITCHING_GAIN_NM
from rss6_pin.sim.assumptions import Assumptions

#: The search behind the job's bounds: 1000 sampled poses and two refinements per joint (about 12 s for the
#: declared region's three estimates on one core; the full search of ``rss6 model-error`` adds 1-4 % to F).
RETUNE_SEARCH = SearchSettings(samples=1000, refine_starts=2, refine_rounds=2, refine_iterations=25)
#: The estimates bounded over the declared region (the decoupled variants and the exact model).
DECLARED_ESTIMATES = ("paper", "consistent", "exact")
#: The payload of the run built to break its guarantee [kg]: beyond the bounds' 0-0.2 kg, unknown to the SMC.
BREAK_PAYLOAD_KG = 0.5
#: The experiment of that run: case II (the payload case), translation, with the exact estimate.
BREAK_EXPERIMENT = ("II", "translation", "exact-held")


@dataclass(frozen=True)
class SMCTuning:
    """One SMC of the comparison: its estimate, the bound F is set from and how Φ follows.

    Parameters
    ----------
    label : str
        Short name, in file names and tables (``paper``, ``bound-held``...).
    estimate : {"paper", "consistent", "exact"}
        The model of M̂, N̂ (:class:`rss6_pin.controllers.smc.SMC`).
    bound_nm : six floats or None
        The bound on |Δf_i| [N·m] F is set from (F_i = bound_i + η); None for the paper's F = 1.6.
    boundary_layer : {"held", "scaled"}
        Φ held at the declared value, or scaled with F (Φ_i = Φ F_i / 1.6).
    region : str
        Where the bound was computed: ``declared``, ``envelope`` or ``none``.
    """

    label: str
    estimate: str = "paper"
    bound_nm: tuple[float, ...] | None = None
    boundary_layer: str = "held"
    region: str = "none"

    @property
    def switching_gain_nm(self) -> np.ndarray:
        """F_i [N·m], shape (6,)."""
        if self.bound_nm is None:
            return np.full(6, SMC_SWITCHING_GAIN_NM)
        return np.asarray(self.bound_nm, dtype=float) + SMC_ETA_NM

    def gains(self, assumptions: Assumptions) -> SMCGains:
        """λ, η of the paper, F of this tuning, A and Φ from the declared assumptions (Φ scaled with F or held)."""
        f = self.switching_gain_nm
        scale = f / SMC_SWITCHING_GAIN_NM if self.boundary_layer == "scaled" else 1.0
        return SMCGains(lambda_per_s=SMC_LAMBDA_PER_S, switching_gain_nm=f,
                        damping_nms_per_rad=assumptions.smc_damping_nms_per_rad,
                        boundary_layer_rad_s=assumptions.smc_boundary_layer_rad_s * scale, eta_nm=SMC_ETA_NM,
                        sample_time_s=assumptions.sample_time_s)


#: The paper's SMC: F = 1.6 N·m on every joint, the declared Φ.
PAPER_SMC = SMCTuning("paper")


def bound_regions(safety: SafetyFactors | None = None) -> dict[str, ErrorRegion]:
    """The regions the job bounds: ``declared`` (the four experiments' envelope with the margins, as
    ``rss6 model-error``) and one per experiment, ``<case>_<trajectory>``, its own trajectory's envelope with the
    same margins."""
    safety = safety or SafetyFactors()
    regions = {"declared": default_region(safety)}
    for case, kind in EXPERIMENTS:
        regions[f"{case}_{kind}"] = default_region(safety, experiment_envelope(experiments=((case, kind),)))
    return regions


def region_bounds(design: Design, region: ErrorRegion, estimates: tuple[str, ...],
                  search: SearchSettings = RETUNE_SEARCH) -> tuple[Bounds, ...]:
    """The bounds of ``estimates`` over ``region`` (one task of the job: a picklable function, serial inside),
    each recording the design it is for."""
    found = compute_bounds(design, region, estimates, search).bounds
    record = dataclasses.asdict(design)
    return tuple(dataclasses.replace(b, details={**b.details, "design": record}) for b in found)


def load_declared_bounds(path: str | os.PathLike, design: Design) -> dict[str, Bounds]:
    """The bounds per estimate of a user's ``bounds.json`` (``rss6 model-error``), checked by :func:`checked_bounds`;
    the estimates the file has no bounds for are left out (their SMCs are not run)."""
    found = {}
    for estimate in DECLARED_ESTIMATES:
        try:
            found[estimate] = load_bounds(path, estimate)
        except InvalidInputError as exc:
            if exc.field != "variant":
                raise
    if not found:
        raise InvalidInputError("bounds", str(path), f"holds no bounds for any of {DECLARED_ESTIMATES}")
    return checked_bounds(found, design, str(path))


def tunings(declared: dict[str, Bounds], envelope: Bounds | None) -> list[SMCTuning]:
    """The SMCs of one experiment (module docstring), from the declared region's bounds per estimate and the
    experiment's envelope bound of the paper variant; an SMC whose bound is missing is left out."""
    def bound(b: Bounds) -> tuple[float, ...]:
        return tuple(float(v) for v in b.F_per_joint_nm)

    out = [PAPER_SMC]
    if "paper" in declared:
        out += [SMCTuning("bound-held", "paper", bound(declared["paper"]), "held", "declared"),
                SMCTuning("bound-scaled", "paper", bound(declared["paper"]), "scaled", "declared")]
    if envelope is not None:
        out.append(SMCTuning("envelope-held", "paper", bound(envelope), "held", "envelope"))
    for estimate in ("consistent", "exact"):
        if estimate in declared:
            out.append(SMCTuning(f"{estimate}-held", estimate, bound(declared[estimate]), "held", "declared"))
    return out


def checked_bounds(bounds: dict[str, Bounds], design: Design, path: str = "bounds") -> dict[str, Bounds]:
    """A user's bounds per estimate, refused unless they are for ``design`` and a region that holds the
    experiments' envelope (the states the runs visit), naming the file and the field."""
    envelope = default_region(SafetyFactors(pose_factor=1.0, position_allowance_m=0.0, angle_allowance_rad=0.0,
                                            rate_factor=1.0))
    for estimate, b in bounds.items():
        record = b.details.get("design")
        if record is None:
            raise InvalidInputError(f"{path}[{estimate}].design", None,
                                    "must name the design it was computed for (rerun rss6 model-error)")
        if Design(**record) != design:
            changed = sorted(k for k, v in dataclasses.asdict(Design(**record)).items()
                             if v != getattr(design, k))
            raise InvalidInputError(f"{path}[{estimate}].design", changed,
                                    "differs from the design of this run in these fields: the bounds are for "
                                    "another machine")
        if not b.region.contains(envelope):
            raise InvalidInputError(f"{path}[{estimate}].region", b.region.to_dict(),
                                    "must contain the experiments' envelope (the states the runs visit), "
                                    "payload 0-0.2 kg included")
    return bounds


def certificate(plant: Design, gains: SMCGains, history: SMCHistory) -> dict:
    """max_t |Δf_i(t)| / (F_i − η_i) per joint along a run (Eqs. 36-39), at the states the controller measured.

    Δf = τ̂ − τ: the estimate τ̂ = M̂ q̈_r + N̂ the SMC recorded, minus M q̈_r + h of the exact model with the plant's
    true payload at the same measured (θ, θ̇) and the pose the SMC's forward kinematics found there.
    """
    mass, bias = ExactModel(plant).motor_dynamics_along(history.theta_rad, history.theta_dot, history.position_m,
                                                        history.rotation)
    exact = np.einsum("kij,kj->ki", mass, history.reference_acceleration) + bias
    return certificate_record(history.estimate_nm - exact, gains)


def certificate_record(delta_f_nm: np.ndarray, gains: SMCGains) -> dict:
    """The certificate of realised errors Δf (K, 6) [N·m] against F − η: per joint max |Δf_i|, F_i − η_i, their
    ratio, and whether every ratio is at most 1."""
    worst = np.abs(delta_f_nm).max(axis=0)
    margin = gains.model_error_bound_nm
    ratio = worst / margin
    return {"max_delta_f_nm": worst.tolist(), "F_minus_eta_nm": margin.tolist(), "ratio": ratio.tolist(),
            "ratio_max": float(ratio.max()), "within_guarantee": bool(ratio.max() <= 1.0)}
