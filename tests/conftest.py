"""Shared fixtures: the paper's design and reachable poses drawn around home.

Rotations are built with SciPy (``Rotation.from_rotvec``), not with the package's
own rotation helpers, so that the kinematics tests do not depend on the code that
``test_rotations.py`` checks.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import rss6_pin

#: Smallest Γ_i [m²] a sampled pose may have.  Γ_i = 0.031 m² at home; 1e-3 m² keeps
#: every leg well away from the type I singularity (|J_q,ii| = l1 √Γ_i ≥ 2.6 mm²).
GAMMA_MARGIN = 1e-3


def sample_reachable_poses(
    design: rss6_pin.Design,
    rng: np.random.Generator,
    n: int,
    margin: float = GAMMA_MARGIN,
    half_width_m: float = 0.015,
    half_angle_rad: float = 0.08,
) -> tuple[np.ndarray, np.ndarray]:
    """``n`` poses with every Γ_i > ``margin``, by rejection sampling around home.

    Positions are uniform in home ± ``half_width_m`` per axis [m]; rotations are
    exp of a rotation vector uniform in ± ``half_angle_rad`` per component (world
    frame).  About 95 % of that box is kept with the default margin.

    Returns positions (n, 3) [m] and rotations (n, 3, 3).
    """
    p_home, _ = rss6_pin.home_pose(design)
    positions, rotations, kept = [], [], 0
    while kept < n:
        m = 2 * (n - kept) + 16
        p = p_home + rng.uniform(-half_width_m, half_width_m, (m, 3))
        r = Rotation.from_rotvec(rng.uniform(-half_angle_rad, half_angle_rad, (m, 3))).as_matrix()
        ok = rss6_pin.gamma(design, p, r).min(axis=1) > margin
        positions.append(p[ok])
        rotations.append(r[ok])
        kept += int(ok.sum())
    return np.concatenate(positions)[:n], np.concatenate(rotations)[:n]


@pytest.fixture(scope="session")
def design() -> rss6_pin.Design:
    """The manipulator of the paper (Table I)."""
    return rss6_pin.Design.paper()


@pytest.fixture(scope="session")
def reachable_poses():
    """The function ``sample_reachable_poses(design, rng, n, ...)`` (see its docstring)."""
    return sample_reachable_poses
