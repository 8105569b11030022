"""The open-tree URDF: freshness of the committed file, assembly at zero, joint margins."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rss6_pin import Design, home_pose
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.model import build_model
from rss6_pin.dynamics.urdf import urdf_string, write_urdf
from rss6_pin.errors import InvalidInputError
from rss6_pin.kinematics.position import motor_axes

COMMITTED = Path(__file__).resolve().parent.parent / "urdf" / "rss6.urdf"


def test_committed_urdf_is_fresh():
    """urdf/rss6.urdf is exactly what the generator writes for the paper's design."""
    assert COMMITTED.read_text() == urdf_string(Design.paper()), (
        "urdf/rss6.urdf is stale: regenerate it with `rss6 urdf --out urdf/rss6.urdf`"
    )


def test_write_urdf_round_trip(tmp_path):
    path = write_urdf(Design.paper(), tmp_path / "x.urdf")
    assert path.read_text() == urdf_string(Design.paper())


@pytest.mark.parametrize("a_joint", ["universal", "gimbal"])
def test_zero_configuration_is_assembled_home(a_joint):
    """Every joint zero is the home pose: all six closures hold to rounding error."""
    chain = build_model(Design.paper(), a_joint)
    data = chain.model.createData()
    pin.framesForwardKinematics(chain.model, data, pin.neutral(chain.model))
    for fc, fp in zip(chain.coupler_frames, chain.platform_frames, strict=True):
        gap = data.oMf[int(fc)].translation - data.oMf[int(fp)].translation
        assert np.linalg.norm(gap) < 1e-15 * 100  # rounding of a 0.3 m chain
    platform = data.oMi[chain.platform_joint]
    p, r = home_pose(Design.paper())
    np.testing.assert_allclose(platform.translation, p, atol=1e-15)
    np.testing.assert_allclose(platform.rotation, r, atol=1e-15)


def test_model_is_depth_first_and_consistent():
    """Pinocchio's own consistency check (it catches a non depth-first joint order)."""
    chain = build_model(Design.paper())
    assert chain.model.check(chain.model.createData())
    assert (chain.model.nq, chain.model.nv) == (25, 24)


def test_inertias_follow_spec():
    """Masses and the coupler's missing axial inertia, read back from the parsed model."""
    design = Design.paper()
    chain = build_model(design)
    model = chain.model
    names = {model.names[j]: j for j in range(model.njoints)}
    assert model.inertias[names["motor_1"]].mass == pytest.approx(design.m_l1)
    coupler = model.inertias[names["a_1_2"]]
    assert coupler.mass == pytest.approx(design.m_l2)
    # Inertia about the coupler's own axis (its frame x is along the coupler) is zero.
    inertia_com = coupler.inertia
    assert abs(inertia_com[0, 0]) < 1e-18
    transverse = design.m_l2 * (3 * design.coupler_radius**2 + design.l2**2) / 12
    assert inertia_com[1, 1] == pytest.approx(transverse, rel=1e-12)
    assert model.inertias[chain.platform_joint].mass == pytest.approx(design.m_p)
    np.testing.assert_allclose(np.asarray(model.armature)[chain.motor_v], design.rotor_inertia)


def test_payload_is_a_point_mass_on_the_platform():
    design = dataclasses.replace(Design.paper(), payload_mass=0.2, payload_offset=(0.01, 0.0, 0.02))
    chain = build_model(design)
    platform = chain.model.inertias[chain.platform_joint]
    assert platform.mass == pytest.approx(design.m_p + 0.2)
    np.testing.assert_allclose(platform.lever, np.array([0.01, 0, 0.02]) * 0.2 / (design.m_p + 0.2))


def test_urdf_has_visual_geometry():
    root = ET.fromstring(urdf_string(Design.paper()))
    visuals = root.findall(".//visual/geometry/cylinder")
    assert len(visuals) == 1 + 1 + 6 + 6  # base, platform disc, input links, couplers


def test_unknown_a_joint_is_refused():
    with pytest.raises(InvalidInputError, match="a_joint"):
        urdf_string(Design.paper(), "ball")


def test_universal_joints_far_from_lock_over_the_workspace(reachable_poses):
    """The universal joint at A_i locks when the coupler is parallel to its first axis (the motor axis).

    Over the sampled workspace the angle between coupler and motor axis stays far from 0° and 180°.
    """
    design = Design.paper()
    model = ExactModel(design)
    axes = motor_axes(design)
    worst = 90.0
    for p, r in zip(*reachable_poses(design, np.random.default_rng(3), 300), strict=True):
        state = model.assemble(p, r)
        pin.framesForwardKinematics(model.model, model.data, state.q)
        for leg, fc in enumerate(model.chain.coupler_frames):
            d = model.data.oMf[int(fc)].rotation[:, 0]
            angle = np.degrees(np.arccos(abs(d @ axes[leg])))
            worst = min(worst, angle)
    assert worst > 45.0, f"a universal joint comes within {worst:.1f}° of lock"
