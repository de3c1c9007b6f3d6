"""The shipped hand prototypes (planner/data/prototypes/power7.json, precision3.json)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from planner.hand.model import CONTACT_SITE_NAMES, FINGERS, JOINT_NAMES, joint_ranges
from planner.hand.realized import read_contacts, set_hand_pose, set_report_margin
from planner.hand.scene import build_scene
from planner.mesh import load_mesh
from planner.prototypes import load_prototype
from planner.quality import grasp_quality

HAND_PROTOTYPES = ("power7", "precision3")


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("coacd")


@pytest.mark.parametrize("name", HAND_PROTOTYPES)
def test_recorded_quality_reproduces(name: str) -> None:
    proto = load_prototype(name)
    q = grasp_quality(proto.wrenches(), proto.task)
    assert q > 0
    assert q == pytest.approx(proto.quality, rel=1e-9, abs=1e-12)
    assert proto.generalize().quality == pytest.approx(proto.quality, rel=1e-9)


def test_power7_is_the_papers_whole_hand_prototype() -> None:
    proto = load_prototype("power7")
    assert proto.friction is None
    assert proto.n_contacts == 7
    expected = ("palm_contact",) + tuple(
        f"{f}_{s}_contact" for f in FINGERS for s in ("middle", "distal")
    )
    assert proto.links == expected
    assert proto.torque_scale == pytest.approx(1.0 / load_mesh(proto.object_path).max_radius)


def test_precision3_is_three_fingertips_with_friction() -> None:
    proto = load_prototype("precision3")
    assert proto.friction is not None and proto.friction.mu == pytest.approx(0.5)
    assert proto.links == tuple(f"{f}_tip_contact" for f in FINGERS)
    extent = np.ptp(load_mesh(proto.object_path).vertices, axis=0)
    assert 0.02 < extent.min() and extent.max() <= 0.06  # a small object


@pytest.mark.parametrize("name", HAND_PROTOTYPES)
def test_hand_pose_is_valid(name: str) -> None:
    proto = load_prototype(name)
    hand = proto.extra["hand"]
    joints = np.asarray(hand["joints"])
    assert joints.shape == (len(JOINT_NAMES),)
    assert np.linalg.norm(hand["palm_wxyz"]) == pytest.approx(1.0, abs=1e-6)
    assert all(link in CONTACT_SITE_NAMES for link in proto.links)
    model = build_scene(
        (load_mesh(proto.object_path).vertices, load_mesh(proto.object_path).faces)
    )[0]
    rng = joint_ranges(model)
    assert np.all(joints >= rng[:, 0] - 1e-9) and np.all(joints <= rng[:, 1] + 1e-9)


@pytest.mark.parametrize("name", HAND_PROTOTYPES)
def test_recorded_pose_gives_the_recorded_contacts(name: str, cache_dir) -> None:
    """MuJoCo, with the hand in the recorded pose, reports a contact on every recorded
    link, at the recorded point and normal; nothing else penetrates."""
    proto = load_prototype(name)
    mesh = load_mesh(proto.object_path)
    model, info = build_scene(
        (mesh.vertices, mesh.faces), base="floating", gravity=False, cache_dir=cache_dir
    )
    set_report_margin(model, info, 2e-4)
    data = mujoco.MjData(model)
    hand = proto.extra["hand"]
    set_hand_pose(
        model,
        data,
        info,
        np.asarray(hand["joints"]),
        np.asarray(hand["palm_pos"]),
        np.asarray(hand["palm_wxyz"]),
    )
    report = read_contacts(model, data, info, proto.links)
    assert report.complete
    assert not report.self_collision
    assert report.max_penetration_m <= 1e-3
    for contact, p, n in zip(report.contacts, proto.points, proto.normals, strict=True):
        assert contact is not None
        assert np.linalg.norm(contact.point - p) < 2e-3
        assert np.degrees(np.arccos(np.clip(contact.normal @ n, -1, 1))) < 3.0
