"""Design parameters of a 6-RSS manipulator (paper Table I, section 3.4, SPEC).

A :class:`Design` is a frozen dataclass: every value is SI (m, rad, kg, s,
N·m, Ω, H) and is checked when the object is built, so that a ``Design`` that
exists is one that can be assembled.  ``Design.paper()`` is the manipulator of
the paper; ``dataclasses.replace(design, payload_mass=0.2)`` gives its case II.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from . import paper as published
from .checks import SINGULAR_CONDITION
from .errors import DesignError, InvalidInputError
from .files import write_text_atomic

_SEQUENCES = ("lambda_b", "lambda_p", "payload_offset")
_POSITIVE = (
    "l1", "l2", "r_b", "r_p", "m_l1", "m_l2", "m_p", "input_link_radius", "coupler_radius", "platform_thickness",
    "phase_resistance", "phase_inductance", "torque_constant",
)
#: Each dimensional value must lie in this range [SI] (or be 0 where 0 is allowed): products of a few of them,
#: such as m (3r² + l²)/12 or m g l, then stay far from the float range's ends (1e-308, 1e308).
_SMALLEST, _LARGEST = 1e-9, 1e9


def _deg(*angles: float) -> tuple[float, ...]:
    return tuple(math.radians(a) for a in angles)


@dataclass(frozen=True)
class Design:
    """Geometry, masses, motor and payload of one 6-RSS manipulator (SI units).

    Parameters
    ----------
    l1, l2 : float
        Input-link and coupler lengths |O_iA_i|, |A_iB_i| [m] (Table I).
    r_b, r_p : float
        Radii of the base circle (motor points O_i) and platform circle
        (points B_i) [m].
    lambda_b, lambda_p : tuple of six floats
        Offset angles λ_b,i and λ_p,i of the O_i and B_i [rad], Table I order.
    m_l1, m_l2, m_p : float
        Masses of one input link, one coupler and the platform [kg].
    input_link_radius, coupler_radius : float
        Radii of the solid cylinders that model the links (SPEC) [m].
    platform_thickness : float
        Thickness of the solid platform disc of radius ``r_p`` [m].
    rotor_inertia : float
        Rotor inertia J_m about the motor axis [kg·m²] (section 3.4).
    viscous_friction : float
        Motor viscous friction K_v [N·m·s/rad] (section 3.4).
    link_damping : float
        c_d of Eqs. (13)-(14) [N·m·s/rad]; not given by the paper, default 0.
    phase_resistance, phase_inductance : float
        Stepper phase resistance R [Ω] and inductance L [H] (Eq. 21).
    torque_constant : float
        K_m of Eqs. (21)-(23) [N·m/A], 0.000455 as printed; SPEC explains why
        this is almost surely a unit misprint, so it is a parameter.
    rotor_teeth : int
        N, the step number of the rotor (Eq. 21).
    payload_mass : float
        Point-mass payload on the platform [kg]; 0 for none (case II: 0.2).
    payload_offset : tuple of three floats
        Payload position in the platform frame [m].
    gravity_mps2 : float
        Magnitude of gravity along −z of the world frame [m/s²], >= 0 (0: no gravity).
    """

    l1: float = published.L1_M
    l2: float = published.L2_M
    r_b: float = published.BASE_RADIUS_M
    r_p: float = published.PLATFORM_RADIUS_M
    lambda_b: tuple[float, ...] = _deg(*published.LAMBDA_B_DEG)
    lambda_p: tuple[float, ...] = _deg(*published.LAMBDA_P_DEG)
    m_l1: float = published.INPUT_LINK_MASS_KG
    m_l2: float = published.COUPLER_MASS_KG
    m_p: float = published.PLATFORM_MASS_KG
    input_link_radius: float = 0.006
    coupler_radius: float = 0.004
    platform_thickness: float = 0.006
    rotor_inertia: float = published.ROTOR_INERTIA_KG_M2
    viscous_friction: float = published.VISCOUS_FRICTION_NMS_PER_RAD
    link_damping: float = 0.0
    phase_resistance: float = published.PHASE_RESISTANCE_OHM
    phase_inductance: float = published.PHASE_INDUCTANCE_H
    torque_constant: float = published.TORQUE_CONSTANT_NM_PER_A
    rotor_teeth: int = published.ROTOR_TEETH
    payload_mass: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_mps2: float = 9.81

    def __post_init__(self) -> None:
        self._convert_fields()
        self._check_ranges()
        self._check_geometry()

    def _convert_fields(self) -> None:
        """Every field as float (tuples of floats for the sequences); text, booleans and counts refused."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            sequence = f.name in _SEQUENCES
            items = tuple(value) if sequence and np.iterable(value) and not isinstance(value, str) else (value,)
            if any(isinstance(v, (bool, str)) for v in items):
                raise DesignError(f.name, value, "must hold numbers" if sequence else "must be a number")
            try:
                converted = tuple(float(v) for v in items) if sequence else float(value)
            except (TypeError, ValueError, OverflowError) as exc:
                raise DesignError(f.name, value, "must hold numbers" if sequence else "must be a number") from exc
            if f.name != "rotor_teeth":
                object.__setattr__(self, f.name, converted)
        _check_count("lambda_b", self.lambda_b, published.LEGS)
        _check_count("lambda_p", self.lambda_p, published.LEGS)
        _check_count("payload_offset", self.payload_offset, 3)

    def _check_ranges(self) -> None:
        """Finite values, signs, and derived quantities (weights, inertias, squared lengths) within float range."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if not all(math.isfinite(v) for v in values):
                raise DesignError(f.name, value, "must be finite")
        for name in _POSITIVE:
            if getattr(self, name) <= 0:
                raise DesignError(name, getattr(self, name), "must be > 0")
        for name in ("rotor_inertia", "viscous_friction", "link_damping", "payload_mass", "gravity_mps2"):
            if getattr(self, name) < 0:
                raise DesignError(name, getattr(self, name), "must be >= 0")
        if int(self.rotor_teeth) != self.rotor_teeth or self.rotor_teeth < 1:
            raise DesignError("rotor_teeth", self.rotor_teeth, "must be a positive integer")
        for name in (*_POSITIVE, "rotor_inertia", "payload_mass", "gravity_mps2"):
            if not _within_float_range(getattr(self, name)):
                raise DesignError(name, getattr(self, name), f"is outside [{_SMALLEST:g}, {_LARGEST:g}] in SI units: "
                                  "the model's weights, inertias and squared lengths would overflow or vanish")

    def _check_geometry(self) -> None:
        """A machine that assembles at home and holds its platform there (distinct legs, J_x of full rank)."""
        for name, angles in (("lambda_b", self.lambda_b), ("lambda_p", self.lambda_p)):
            gaps = np.abs(np.angle(np.exp(1j * (np.asarray(angles)[:, None] - np.asarray(angles)[None]))))
            i, j = np.unravel_index(np.argmin(gaps + 10.0 * np.eye(6)), gaps.shape)
            if gaps[i, j] < 1e-9:
                raise DesignError(name, angles, f"legs {i + 1} and {j + 1} coincide (same offset angle): "
                                  "six distinct legs are needed")
        reach = self.home_horizontal_distances()
        if np.ptp(reach) > 1e-9 * max(1.0, reach.max()):
            raise DesignError(
                "lambda_p", self.lambda_p,
                "the legs' horizontal distances |A_i − B_i| at θ = 0, R = I differ "
                f"({np.round(reach, 6).tolist()} m), so no home pose with every θ_i = 0 exists",
            )
        if self.l2 <= reach.max():
            raise DesignError(
                "l2", self.l2,
                f"must exceed {reach.max():.6g} m, the horizontal distance from A_i to B_i "
                "at θ = 0: shorter couplers cannot assemble the platform",
            )
        condition = self.home_condition_number()
        if not condition < SINGULAR_CONDITION:
            raise DesignError("lambda_p", self.lambda_p, f"the platform is not held at home: J_x (Eq. 10) is singular "
                              f"there (condition number {condition:.3g} > {SINGULAR_CONDITION:.3g}, a type II "
                              "singularity)")

    def __hash__(self) -> int:
        # Geometry caches look designs up by hash on every call: compute it once.
        cached = self.__dict__.get("_hash")
        if cached is None:
            cached = hash(tuple(getattr(self, f.name) for f in dataclasses.fields(self)))
            object.__setattr__(self, "_hash", cached)
        return cached

    # ------------------------------------------------------------------ presets
    @classmethod
    def paper(cls) -> Design:
        """The manipulator of the paper (Table I, section 3.4, SPEC mass model)."""
        return cls()

    # --------------------------------------------------------------- geometry
    def home_horizontal_distances(self) -> np.ndarray:
        """Horizontal distance |A_i − B_i| at θ_i = 0 and R = I, per leg [m], shape (6,)."""
        lb, lp = np.asarray(self.lambda_b), np.asarray(self.lambda_p)
        a_xy = (self.r_b + self.l1) * np.stack([np.cos(lb), np.sin(lb)], axis=1)
        b_xy = self.r_p * np.stack([np.cos(lp), np.sin(lp)], axis=1)
        return np.linalg.norm(a_xy - b_xy, axis=1)

    def home_condition_number(self) -> float:
        """2-norm condition number of J_x (Eq. 10) at home, rows [u_iᵀ, (b_i × u_i)ᵀ] with u_i = B_i − A_i [−].

        Scale-free (u_i divided by l2, b_i by r_p); large means the home pose is near a type II singularity.
        """
        lb, lp = np.asarray(self.lambda_b), np.asarray(self.lambda_p)
        b = self.r_p * np.stack([np.cos(lp), np.sin(lp), np.zeros(6)], axis=1)
        a = (self.r_b + self.l1) * np.stack([np.cos(lb), np.sin(lb), np.zeros(6)], axis=1)
        u = (b + np.array([0.0, 0.0, self.z_home]) - a) / self.l2
        rows = np.concatenate([u, np.cross(b / self.r_p, u)], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            condition = float(np.linalg.cond(rows))
        return condition if math.isfinite(condition) else math.inf

    @property
    def z_home(self) -> float:
        """Height of the home pose (R = I, every θ_i = 0) [m]; SPEC."""
        return float(math.sqrt(self.l2**2 - self.home_horizontal_distances().max() ** 2))

    # -------------------------------------------------------------------- TOML
    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Design:
        """Read a design from a TOML file written by :meth:`to_toml`.

        Keys are the field names; missing keys take the paper's value.  An unknown
        key raises :class:`~rss6_pin.errors.DesignError` naming it.
        """
        with open(path, "rb") as stream:
            try:
                table = tomllib.load(stream)
            except tomllib.TOMLDecodeError as exc:
                raise DesignError("<file>", str(path), f"is not valid TOML: {exc}") from exc
            except UnicodeDecodeError as exc:
                raise DesignError("<file>", str(path), f"is not UTF-8 text (byte {exc.start}): a TOML file is") from exc
        known = {f.name for f in dataclasses.fields(cls)}
        for key in table:
            if key not in known:
                raise DesignError(key, table[key], f"unknown key in {path}; known keys: {sorted(known)}")
        return cls(**table)

    def to_toml(self, path: str | os.PathLike) -> None:
        """Write this design as TOML (SI units, angles in radians), atomically."""
        table = {
            f.name: list(getattr(self, f.name)) if isinstance(getattr(self, f.name), tuple)
            else getattr(self, f.name)
            for f in dataclasses.fields(self)
        }
        header = (
            "# rss6-pin design file. All values SI: m, rad, kg, s, N·m, ohm, H.\n"
            "# Keys are the fields of rss6_pin.Design; see its docstring.\n"
        )
        write_text_atomic(Path(path), header + tomli_w.dumps(table))


def as_design(value: object, field: str = "design") -> Design:
    """``value`` if it is a :class:`Design`, else InvalidInputError naming ``field`` and what it was."""
    if not isinstance(value, Design):
        raise InvalidInputError(field, type(value).__name__, "must be a rss6_pin.Design (Design.paper(), "
                                "Design.from_toml(path) or dataclasses.replace of one)")
    return value


def _within_float_range(value: float) -> bool:
    return value == 0.0 or _SMALLEST <= abs(value) <= _LARGEST


def _check_count(name: str, values: tuple[float, ...], count: int) -> None:
    if len(values) != count:
        raise DesignError(name, values, f"must hold exactly {count} values, got {len(values)}")
