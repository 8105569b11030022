"""The bounds F_i = sup |Δf_i| (Eq. 37) of one decoupled variant, where they are attained, and bounds.json.

A :class:`Bounds` carries one :class:`WorstCase` per joint (the state attaining F_i, with
Δf_i recomputed there); :meth:`Bounds.to_dict` is one object of ``bounds.json``
(:data:`SCHEMA`), which :func:`load_bounds` reads back.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rss6_pin.errors import InvalidInputError

from .error_region import DOF, ErrorRegion

#: Schema tag written into bounds.json.
SCHEMA = "rss6-model-error-bounds/1"


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class WorstCase:
    """Where sup |Δf_i| is attained for one joint, with a direct recomputation of Δf_i there.

    ``coordinates`` are [dx, dy, dz, roll, pitch, yaw] from home [m, rad]; ``twist`` and
    ``twist_dot`` are world-frame ξ = [v; ω] and ξ̇; θ̈ = J ξ̇ + J̇ ξ.  ``contributions_nm``
    splits Δf_i into ``inertia_twist_dot`` (M̂ − M) J ξ̇, ``inertia_twist`` (M̂ − M) J̇ ξ,
    ``gravity`` Ĝ − g and ``velocity`` (the rest of N̂ − h: Coriolis, centrifugal).
    ``check_delta_f_nm`` is Δf_i recomputed from ExactModel.motor_terms and
    DecoupledModel.torque at this state (it must equal ``delta_f_nm``); ``leg_gamma_m2``
    the Γ_i of every leg there (Eq. 4; small Γ_i: leg i near its type I boundary).
    """

    joint: int
    delta_f_nm: float
    coordinates: np.ndarray
    position_m: np.ndarray
    twist: np.ndarray
    twist_dot: np.ndarray
    payload_mass_kg: float
    theta_rad: np.ndarray
    theta_dot_rad_s: np.ndarray
    theta_ddot_rad_s2: np.ndarray
    contributions_nm: dict
    check_delta_f_nm: float
    leg_gamma_m2: np.ndarray

    def to_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else value
        out["offset_from_home_m"] = out["coordinates"][:3]
        out["rpy_rad"] = out["coordinates"][3:]
        return out

    @classmethod
    def from_dict(cls, table: dict) -> WorstCase:
        names = {f.name for f in dataclasses.fields(cls)}
        values = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v)
                  for k, v in table.items() if k in names}
        return cls(**values)


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields explicitly
class Bounds:
    """F_i = sup |Δf_i| over a region for one decoupled variant (Eq. 37), with its worst cases.

    Attributes
    ----------
    variant : "paper" or "consistent"
    region : ErrorRegion
    F_per_joint_nm : (6,) the bounds [N·m]
    worst_cases : six :class:`WorstCase`, one per joint
    sample_max_per_joint_nm : (6,) the largest sampled |Δf_i| before the exact twist
        supremum and the refinement (how much the refinement added)
    seed : int
    details : dict  search effort, runtime, region origin, definitions
    """

    variant: str
    region: ErrorRegion
    F_per_joint_nm: np.ndarray
    worst_cases: tuple[WorstCase, ...]
    sample_max_per_joint_nm: np.ndarray
    seed: int
    details: dict = field(default_factory=dict)

    @property
    def worst_joint(self) -> int:
        """One-based joint with the largest F_i."""
        return int(np.argmax(self.F_per_joint_nm)) + 1

    def to_dict(self) -> dict:
        return {
            "schema": SCHEMA,
            "variant": self.variant,
            "region": self.region.to_dict(),
            "F_per_joint_nm": self.F_per_joint_nm.tolist(),
            "F_max_nm": float(np.max(self.F_per_joint_nm)),
            "worst_case": {
                "joint": self.worst_joint,
                **self.worst_cases[self.worst_joint - 1].to_dict(),
                "per_joint": [w.to_dict() for w in self.worst_cases],
            },
            "sample_max_per_joint_nm": self.sample_max_per_joint_nm.tolist(),
            "seed": self.seed,
            "definition": ("F_i = sup |delta_f_i| over the region, delta_f = tau_hat - tau_exact = "
                           "(M_hat - M) theta_ddot + (N_hat - h) (Eq. 36 with (M_hat - M)); theta_ddot = "
                           "J twist_dot + J_dot twist; the decoupled model knows no payload"),
            **self.details,
        }

    @classmethod
    def from_dict(cls, table: dict) -> Bounds:
        worst = table["worst_case"]
        cases = tuple(WorstCase.from_dict(w) for w in worst.get("per_joint", [worst]))
        known = {"schema", "variant", "region", "F_per_joint_nm", "F_max_nm", "worst_case",
                 "sample_max_per_joint_nm", "seed", "definition"}
        return cls(
            variant=table["variant"], region=ErrorRegion.from_dict(table["region"]),
            F_per_joint_nm=np.asarray(table["F_per_joint_nm"], dtype=float), worst_cases=cases,
            sample_max_per_joint_nm=np.asarray(table.get("sample_max_per_joint_nm", table["F_per_joint_nm"]),
                                               dtype=float),
            seed=int(table.get("seed", 0)), details={k: v for k, v in table.items() if k not in known},
        )


def load_bounds(path: str | os.PathLike, variant: str = "paper") -> Bounds:
    """Read the bounds of ``variant`` from a ``bounds.json`` written by
    :func:`~rss6_pin.analysis.model_error.job.run_model_error`.

    The file holds one object (one variant run) or a list of objects (several).

    Raises
    ------
    InvalidInputError
        If the file is not valid JSON, holds no bounds for ``variant``, or they lack a key.
    """
    try:
        content = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InvalidInputError("path", str(path), f"is not valid JSON: {exc}") from exc
    entries = content if isinstance(content, list) else [content]
    for entry in entries:
        if isinstance(entry, dict) and entry.get("variant") == variant:
            try:
                bounds = Bounds.from_dict(entry)
            except (KeyError, TypeError, ValueError) as exc:
                raise InvalidInputError("path", str(path), f"is not a bounds file of this schema ({exc!r})") from exc
            values = bounds.F_per_joint_nm
            if values.shape != (DOF,) or not np.all(np.isfinite(values) & (values >= 0)):
                raise InvalidInputError("F_per_joint_nm", values.tolist(), f"in {path} must be six finite bounds "
                                        ">= 0 [N·m]")
            return bounds
    found = [e.get("variant") for e in entries if isinstance(e, dict)]
    raise InvalidInputError("variant", variant, f"has no bounds in {path} (it holds {found})")
