"""Pinocchio's generic algorithms on a fixture they were not tuned for: example-robot-data's double pendulum.

``robots/double_pendulum_description/urdf/double_pendulum.urdf`` has two revolute joints about parallel x axes,
links whose centres of mass are offset in all three directions and full inertia tensors.  Its closed-form
equations of motion are written out here from the URDF's numbers (read with ``xml.etree``, not through
Pinocchio) and checked against ``crba``, ``rnea``, ``aba`` and ``constraintDynamics`` with no constraints, the
symmetrised ``crba`` pattern of :mod:`rss6_pin.dynamics.exact`, and energy conservation of the free motion.

Closed form
-----------
Only components perpendicular to the x axes move, so every vector below is its (y, z) part and a rotation by q
about x acts on it as the plane rotation R(q) = [[cos q, −sin q], [sin q, cos q]].  With c1, c2 the centres of mass
of links 1 and 2 in their own frames, L the origin of joint 2 in the link-1 frame, o1 the origin of joint 1 in the
base frame, and Ixx the inertia about the x axis through each centre of mass:

    I1 = Ixx1 + m1 |c1|²,   I2 = Ixx2 + m2 |c2|²          (parallel-axis theorem, y-z distances)
    a  = m2 |L| |c2|,       φ = atan2(c2z, c2y) − atan2(Lz, Ly)

    M(q) = [[I1 + I2 + m2 |L|² + 2 a cos(q2 + φ),  I2 + a cos(q2 + φ)],
            [I2 + a cos(q2 + φ),                  I2                ]]
    C(q, q̇) q̇ = a sin(q2 + φ) [−(2 q̇1 q̇2 + q̇2²),  q̇1²]
    G(q) = g [m1 (c1y cos q1 − c1z sin q1) + m2 (Ly cos q1 − Lz sin q1 + c2y cos q12 − c2z sin q12),
              m2 (c2y cos q12 − c2z sin q12)],      q12 = q1 + q2, gravity (0, 0, −g), g = 9.81 m/s²

    τ = M(q) q̈ + C(q, q̇) q̇ + G(q),   KE = ½ q̇ᵀ M q̇,   PE = g (m1 z1 + m2 z2),
    z1 = o1z + c1y sin q1 + c1z cos q1,   z2 = o1z + Ly sin q1 + Lz cos q1 + c2y sin q12 + c2z cos q12.

The x components of the offsets and the products of inertia Ixy, Ixz do not enter: the angular velocities are
along x, so they only load the bearings.  The URDF also declares a damping of 0.05 N·m·s/rad per joint (and
zero effort and position limits); Pinocchio parses the damping into ``model.damping`` but none of its dynamics
algorithms applies it, which the tests below check, so the closed form is undamped.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

URDF_RELATIVE = "robots/double_pendulum_description/urdf/double_pendulum.urdf"
GRAVITY = 9.81  # [m/s²], along −z (Pinocchio's default model.gravity)

#: Relative agreement between the closed form and Pinocchio.  Both are double-precision evaluations
#: (ε = 2.2e-16) of the same physics in ~100 flops, and cond(M) ≤ 52 over all q bounds the amplification in the
#: forward dynamics, so rounding disagreements stay below ~1e-13 (measured: 3e-16 for M, 2e-14 for aba).  The
#: smallest term in the URDF, link 2's y offset c2y = 1.9e-10 m against c2z = 0.1 m, moves G by up to 1.5e-8
#: relative at these samples, so 1e-10 still sees it (test_the_tolerance_resolves_the_smallest_urdf_term): no
#: term can be dropped unnoticed.
RTOL = 1e-10
N_STATES = 20
#: Sample ranges, chosen so that the inertial (~M q̈), velocity-product (~a q̇²) and gravity (~m2 g |c2|) torques
#: are all of the same size, 0.3 to 1 N·m: q̇ in ±10 rad/s, q̈ in ±50 rad/s², τ in ±1 N·m.
V_MAX, A_MAX, TAU_MAX = 10.0, 50.0, 1.0


# ============================================================================= the URDF, read directly
def urdf_path() -> Path:
    """The double-pendulum URDF shipped by example-robot-data (its files, else the cmeel prefix)."""
    for entry in importlib.metadata.files("example-robot-data") or ():
        if str(entry).replace("\\", "/").endswith(URDF_RELATIVE):
            return Path(entry.locate())
    fallback = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix/share/example-robot-data" / URDF_RELATIVE
    if fallback.is_file():
        return fallback
    raise FileNotFoundError(f"{URDF_RELATIVE} not found in the example-robot-data distribution")


def _floats(text: str) -> np.ndarray:
    return np.array([float(x) for x in text.split()])


@dataclass(frozen=True)
class PendulumParameters:
    """The URDF's numbers that enter the planar equations; 2-vectors are (y, z) parts [m], in the parent frames."""

    m1: float  # [kg]
    m2: float
    ixx1: float  # inertia about the x axis through the centre of mass [kg·m²]
    ixx2: float
    c1: np.ndarray  # centre of mass of link 1 in the link-1 frame
    c2: np.ndarray  # centre of mass of link 2 in the link-2 frame
    o1: np.ndarray  # origin of joint 1 in the base frame (= world frame)
    length: np.ndarray  # L: origin of joint 2 in the link-1 frame
    damping: tuple[float, float]  # declared joint damping [N·m·s/rad] (ignored by Pinocchio's algorithms)

    @property
    def i1(self) -> float:
        """Link 1 about the joint-1 axis [kg·m²]."""
        return self.ixx1 + self.m1 * float(self.c1 @ self.c1)

    @property
    def i2(self) -> float:
        """Link 2 about the joint-2 axis [kg·m²]."""
        return self.ixx2 + self.m2 * float(self.c2 @ self.c2)

    @property
    def coupling(self) -> float:
        """a = m2 |L| |c2| [kg·m²]."""
        return self.m2 * float(np.linalg.norm(self.length) * np.linalg.norm(self.c2))

    @property
    def phase(self) -> float:
        """φ, the angle from L to c2 in the y-z plane [rad]."""
        return float(np.arctan2(self.c2[1], self.c2[0]) - np.arctan2(self.length[1], self.length[0]))


def read_parameters(path: Path) -> PendulumParameters:
    """Masses, COMs, Ixx and joint origins from the XML, after checking the closed form's assumptions."""
    root = ET.parse(path).getroot()
    links = {link.get("name"): link for link in root.iter("link")}
    joints = {joint.get("name"): joint for joint in root.iter("joint")}
    inertial = {}
    for name in ("link1", "link2"):
        node = links[name].find("inertial")
        origin = node.find("origin")
        if np.any(_floats(origin.get("rpy", "0 0 0")) != 0):
            raise ValueError(f"{name}: a rotated inertial frame is outside this closed form")
        inertial[name] = (float(node.find("mass").get("value")), float(node.find("inertia").get("ixx")),
                          _floats(origin.get("xyz"))[1:])
    for name, (parent, child) in {"joint1": ("base_link", "link1"), "joint2": ("link1", "link2")}.items():
        joint = joints[name]
        if (joint.get("type"), joint.find("parent").get("link"), joint.find("child").get("link")) != (
                "revolute", parent, child):
            raise ValueError(f"{name}: expected a revolute joint {parent} → {child}")
        if np.any(_floats(joint.find("axis").get("xyz")) != [1, 0, 0]):
            raise ValueError(f"{name}: the closed form needs the axis x")
        if np.any(_floats(joint.find("origin").get("rpy", "0 0 0")) != 0):
            raise ValueError(f"{name}: the closed form needs unrotated joint frames")
    (m1, ixx1, c1), (m2, ixx2, c2) = inertial["link1"], inertial["link2"]
    return PendulumParameters(
        m1=m1, m2=m2, ixx1=ixx1, ixx2=ixx2, c1=c1, c2=c2,
        o1=_floats(joints["joint1"].find("origin").get("xyz"))[1:],
        length=_floats(joints["joint2"].find("origin").get("xyz"))[1:],
        damping=tuple(float(joints[j].find("dynamics").get("damping")) for j in ("joint1", "joint2")),
    )


# ============================================================================= closed-form dynamics
def mass_matrix(par: PendulumParameters, q: np.ndarray) -> np.ndarray:
    """M(q) [kg·m²], (2, 2)."""
    cos = par.coupling * np.cos(q[1] + par.phase)
    return np.array([[par.i1 + par.i2 + par.m2 * float(par.length @ par.length) + 2 * cos, par.i2 + cos],
                     [par.i2 + cos, par.i2]])


def coriolis_torque(par: PendulumParameters, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """C(q, q̇) q̇ [N·m], (2,)."""
    sin = par.coupling * np.sin(q[1] + par.phase)
    return sin * np.array([-(2 * v[0] * v[1] + v[1] ** 2), v[0] ** 2])


def gravity_torque(par: PendulumParameters, q: np.ndarray) -> np.ndarray:
    """G(q) = ∂PE/∂q [N·m], (2,)."""
    (c1y, c1z), (c2y, c2z), (ly, lz) = par.c1, par.c2, par.length
    q12 = q[0] + q[1]
    link2 = par.m2 * (c2y * np.cos(q12) - c2z * np.sin(q12))
    link1 = par.m1 * (c1y * np.cos(q[0]) - c1z * np.sin(q[0])) + par.m2 * (ly * np.cos(q[0]) - lz * np.sin(q[0]))
    return GRAVITY * np.array([link1 + link2, link2])


def inverse_dynamics(par: PendulumParameters, q, v, a) -> np.ndarray:
    """τ = M q̈ + C q̇ + G [N·m]."""
    return mass_matrix(par, q) @ a + coriolis_torque(par, q, v) + gravity_torque(par, q)


def forward_dynamics(par: PendulumParameters, q, v, tau) -> np.ndarray:
    """q̈ = M⁻¹ (τ − C q̇ − G) [rad/s²]."""
    return np.linalg.solve(mass_matrix(par, q), tau - coriolis_torque(par, q, v) - gravity_torque(par, q))


def energies(par: PendulumParameters, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """Kinetic and gravitational potential energy [J] (potential zero at the base-frame origin height)."""
    (c1y, c1z), (c2y, c2z), (ly, lz) = par.c1, par.c2, par.length
    q12 = q[0] + q[1]
    z1 = par.o1[1] + c1y * np.sin(q[0]) + c1z * np.cos(q[0])
    z2 = par.o1[1] + ly * np.sin(q[0]) + lz * np.cos(q[0]) + c2y * np.sin(q12) + c2z * np.cos(q12)
    return 0.5 * float(v @ mass_matrix(par, q) @ v), GRAVITY * float(par.m1 * z1 + par.m2 * z2)


# ============================================================================= fixtures and helpers
@pytest.fixture(scope="module")
def path() -> Path:
    return urdf_path()


@pytest.fixture(scope="module")
def par(path) -> PendulumParameters:
    return read_parameters(path)


@pytest.fixture(scope="module")
def model(path) -> pin.Model:
    return pin.buildModelFromUrdf(str(path))


def random_states(rng: np.random.Generator, n: int = N_STATES):
    """(q, q̇, q̈, τ) with q uniform on [−π, π]² and the ranges of V_MAX, A_MAX, TAU_MAX."""
    return [(rng.uniform(-np.pi, np.pi, 2), rng.uniform(-V_MAX, V_MAX, 2), rng.uniform(-A_MAX, A_MAX, 2),
             rng.uniform(-TAU_MAX, TAU_MAX, 2)) for _ in range(n)]


def assert_relative(actual, expected, scale: float | None = None, rtol: float = RTOL) -> None:
    """‖actual − expected‖ ≤ rtol · scale, the scale being ‖expected‖ unless given."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = float(np.linalg.norm(expected)) if scale is None else scale
    error = float(np.linalg.norm(actual - expected))
    assert error <= rtol * scale, f"‖Δ‖ = {error:.3g} > {rtol:g} × {scale:.3g}\n{actual}\n{expected}"


# ============================================================================= tests
def test_the_model_is_the_urdf(model, par):
    assert (model.nq, model.nv, list(model.names)) == (2, 2, ["universe", "joint1", "joint2"])
    np.testing.assert_array_equal(model.gravity.linear, [0.0, 0.0, -GRAVITY])
    np.testing.assert_array_equal(model.damping, par.damping)  # parsed, but see test_declared_damping_...
    assert par.coupling > 0 and par.i1 > 0 and par.i2 > 0


def test_mass_matrix_matches_crba(model, par):
    data = model.createData()
    for q, _, _, _ in random_states(np.random.default_rng(1)):
        mass = pin.crba(model, data, q)
        assert_relative(np.triu(mass) + np.triu(mass, 1).T, mass_matrix(par, q))


def test_rss6_symmetrised_crba_equals_the_closed_form(model, par):
    """rss6_pin.dynamics.exact symmetrises crba as triu(M) + triu(M, 1)ᵀ: only the upper triangle is relied on."""
    data = model.createData()
    for q, _, _, _ in random_states(np.random.default_rng(2)):
        mass = pin.crba(model, data, q).copy()
        mass[1, 0] = np.nan  # a garbage lower triangle must not leak into the result
        symmetric = np.triu(mass) + np.triu(mass, 1).T
        np.testing.assert_array_equal(symmetric, symmetric.T)
        assert_relative(symmetric, mass_matrix(par, q))


def test_inverse_dynamics_matches_rnea_term_by_term(model, par):
    data = model.createData()
    zero = np.zeros(2)
    for q, v, a, _ in random_states(np.random.default_rng(3)):
        gravity = pin.rnea(model, data, q, zero, zero).copy()
        assert_relative(gravity, gravity_torque(par, q))
        # C q̇ vanishes where sin(q2 + φ) = 0: hold it to its natural size a |q̇|², not to its own norm.
        velocity_product = pin.rnea(model, data, q, v, zero) - gravity
        assert_relative(velocity_product, coriolis_torque(par, q, v), scale=par.coupling * float(v @ v))
        assert_relative(pin.rnea(model, data, q, v, a), inverse_dynamics(par, q, v, a))


def test_forward_dynamics_matches_aba_and_unconstrained_constraint_dynamics(model, par):
    data = model.createData()
    cmodels, cdatas = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    pin.initConstraintDynamics(model, data, cmodels, cdatas)
    prox = pin.ProximalSettings(1e-14, 0.0, 1)  # mu = 0: an exact solve (there is nothing to regularise)
    for q, v, _, tau in random_states(np.random.default_rng(4)):
        expected = forward_dynamics(par, q, v, tau)
        assert_relative(pin.aba(model, data, q, v, tau), expected)
        assert_relative(pin.constraintDynamics(model, data, q, v, tau, cmodels, cdatas, prox), expected)


def test_energies_match_pinocchio(model, par):
    data = model.createData()
    for q, v, _, _ in random_states(np.random.default_rng(5)):
        kinetic, potential = energies(par, q, v)
        assert pin.computeKineticEnergy(model, data, q, v) == pytest.approx(kinetic, rel=RTOL)
        # PE changes sign along the swing: hold it to the largest |PE| reachable, g (m1 + m2) × the longest reach.
        reach = abs(par.o1[1]) + np.linalg.norm(par.c1) + np.linalg.norm(par.length) + np.linalg.norm(par.c2)
        scale = GRAVITY * (par.m1 + par.m2) * reach
        assert pin.computePotentialEnergy(model, data, q) == pytest.approx(potential, abs=RTOL * scale)


def test_declared_damping_is_parsed_but_ignored(model, par):
    """model.damping holds the URDF's 0.05 N·m·s/rad, yet rnea/aba match the undamped closed form."""
    data = model.createData()
    assert min(par.damping) > 0
    for q, v, a, _ in random_states(np.random.default_rng(6), n=5):
        undamped = inverse_dynamics(par, q, v, a)
        damped = undamped + np.asarray(par.damping) * v
        assert_relative(pin.rnea(model, data, q, v, a), undamped)
        assert np.linalg.norm(damped - undamped) > 1e6 * RTOL * np.linalg.norm(undamped)


def test_the_tolerance_resolves_the_smallest_urdf_term(model, par):
    """Dropping link 2's 1.9e-10 m y offset of the COM is visible at RTOL: the tolerance is not loose."""
    data = model.createData()
    assert abs(par.c2[0]) < 1e-9
    truncated = dataclasses.replace(par, c2=np.array([0.0, par.c2[1]]))
    worst = max(
        np.linalg.norm(pin.rnea(model, data, q, np.zeros(2), np.zeros(2)) - gravity_torque(truncated, q))
        / np.linalg.norm(gravity_torque(truncated, q))
        for q, _, _, _ in random_states(np.random.default_rng(7))
    )
    assert worst > RTOL


def _rk4_energy_drift(model, par, q0, v0, step_s: float, duration_s: float = 1.0) -> tuple[float, float]:
    """Largest |E(t) − E(0)| of a free (τ = 0) RK4 run with aba, and ∫ Σ b_j q̇_j² dt that damping would take."""
    data = model.createData()
    zero = np.zeros(2)

    def rate(x):
        return np.concatenate([x[2:], pin.aba(model, data, x[:2], x[2:], zero)])

    x = np.concatenate([q0, v0])
    start = sum(energies(par, q0, v0))
    drift = dissipated = 0.0
    for _ in range(round(duration_s / step_s)):
        k1 = rate(x)
        k2 = rate(x + 0.5 * step_s * k1)
        k3 = rate(x + 0.5 * step_s * k2)
        k4 = rate(x + step_s * k3)
        x = x + step_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(sum(energies(par, x[:2], x[2:])) - start))
        dissipated += step_s * float(np.asarray(par.damping) @ x[2:] ** 2)
    return drift, dissipated


def test_free_motion_conserves_energy_at_fourth_order(model, par):
    """Released from rest at q = (2, −1) rad (large, irregular swings), RK4 for 1 s at h and h/2.

    The closed-form energy drifts by ~4e-8 J at h = 1 ms and ~2.5e-9 J at 0.5 ms (E ≈ 0.21 J): a ratio of 15.3,
    the 2⁴ = 16 of a fourth-order method less its O(h⁵) terms; rounding (~1e-16 E per step) is 1e4 smaller.  The
    band 12-20 is for "fourth order", not for a tuned number.  Along this path the URDF's damping would dissipate
    ∫ Σ b q̇² dt ≈ 13 J, 60 times the total energy and 3e8 times the drift: the dynamics are undamped.
    """
    q0, v0 = np.array([2.0, -1.0]), np.zeros(2)
    coarse, dissipated = _rk4_energy_drift(model, par, q0, v0, 1e-3)
    fine, _ = _rk4_energy_drift(model, par, q0, v0, 5e-4)
    assert coarse < 1e-6 * sum(energies(par, q0, v0))
    assert 12.0 < coarse / fine < 20.0, (coarse, fine)
    assert dissipated > 1e5 * coarse
