"""The shipped hand prototypes (planner/data/prototypes/): the original power7, power7f,
precision3 and the library authored by scripts/make_hand_prototypes.py."""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from planner.grasp_prototype import available_prototypes, load_prototype
from planner.hand.model import (
    CONTACT_SITE_NAMES,
    FINGERS,
    JOINT_NAMES,
    forward_kinematics,
    joint_ranges,
    load_hand_model,
)
from planner.hand.realized import (
    SURFACE_BY_SITE,
    hand_pose,
    read_contacts,
    set_hand_pose,
    set_report_margin,
)
from planner.hand.scene import build_scene
from planner.mesh import load_mesh
from planner.quality import grasp_quality
from planner.wrench import contact_wrenches

HAND_PROTOTYPES = ("power7", "precision3")
#: The library (issue 13): wraps at three cross-sections, a sphere wrap, a tripod, a pinch,
#: two cylinder-side tripods.
WRAPS = ("wrap35", "wrap35f", "wrap55", "wrap55f", "wrap80", "wrap80f")
LIBRARY = WRAPS + ("sphere5f", "tripod3f", "pinch2f", "side40f", "side50f", "handle36f")
ALL_HAND = ("power7", "power7f", "precision3") + LIBRARY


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


def test_every_hand_prototype_file_is_tested() -> None:
    shipped = {name for name in available_prototypes() if "hand" in load_prototype(name).extra}
    assert shipped == set(ALL_HAND)


def _rebuild(proto, cache_dir):
    """The prototype's scene in its recorded pose, and MuJoCo's contacts there."""
    mesh = load_mesh(proto.object_path)
    model, info = build_scene(
        (mesh.vertices, mesh.faces), base="floating", gravity=False, cache_dir=cache_dir
    )
    set_report_margin(model, info, 2e-4)
    data = mujoco.MjData(model)
    hand = proto.extra["hand"]
    set_hand_pose(
        model, data, info, np.asarray(hand["joints"]), np.asarray(hand["palm_pos"]),
        np.asarray(hand["palm_wxyz"]),
    )  # fmt: skip
    return model, info, read_contacts(model, data, info, proto.links)


@pytest.mark.parametrize("name", ALL_HAND)
def test_mujoco_contacts_in_the_recorded_pose_give_q_proto(name: str, cache_dir) -> None:
    """Rebuild the scene in the recorded pose, re-read MuJoCo's contacts and recompute
    Q from them with the hull: it is the recorded Q_proto (> 0); every named link
    touches, nothing penetrates more than 1 mm, no self-collision."""
    proto = load_prototype(name)
    model, info, report = _rebuild(proto, cache_dir)
    assert report.complete, report.missing(proto.links)
    assert not report.self_collision, report.self_pairs
    assert report.max_penetration_m <= 1e-3
    points = np.array([c.point for c in report.contacts])
    normals = np.array([c.normal for c in report.contacts])
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=proto.friction)
    q = grasp_quality(w, proto.task)
    assert q > 0
    assert q == pytest.approx(proto.quality, rel=1e-3, abs=1e-5)
    if name in LIBRARY:  # the library's own rule: no unnamed hand link touches the object
        bodies = {SURFACE_BY_SITE[link].body for link in proto.links}
        for geom in report.penetration:
            assert model.body(model.geom(geom).bodyid[0]).name in bodies, geom


def _cross_section(proto) -> float:
    """Smallest extent [m] of the prototype object (its cross-section's small axis)."""
    return float(np.ptp(load_mesh(proto.object_path).vertices, axis=0).min())


def test_the_library_spans_sizes_and_contact_models() -> None:
    sizes = {}
    for name in WRAPS:
        proto = load_prototype(name)
        assert proto.links[0] == "palm_contact" and proto.n_contacts >= 5  # palm + 4 links
        assert (proto.friction is None) == (not name.endswith("f"))
        if proto.friction is not None:
            assert (proto.friction.mu, proto.friction.edges) == (0.5, 6)
        sizes[name] = float(np.ptp(load_mesh(proto.object_path).vertices, axis=0)[:2].max())
    assert min(sizes.values()) <= 0.04 and max(sizes.values()) >= 0.075
    power7 = load_prototype("power7").quality
    for name in ("wrap35", "wrap55", "wrap80"):  # frictionless, and the rolls help
        assert load_prototype(name).quality > 0
    assert max(load_prototype(n).quality for n in ("wrap55", "wrap80")) > power7
    tips = load_prototype("tripod3f")
    assert tips.links == tuple(f"{f}_tip_contact" for f in FINGERS)
    assert _cross_section(tips) < 0.035
    pinch = load_prototype("pinch2f")
    assert pinch.friction is not None and {link[:2] for link in pinch.links} == {"f1", "th"}
    sphere = load_prototype("sphere5f")
    assert sphere.links[0] == "palm_contact" and sphere.friction is not None


@pytest.mark.parametrize(("name", "diameter"), [("side40f", 0.04), ("side50f", 0.05)])
def test_side_tripods_hold_a_cylinder_by_its_side(name: str, diameter: float) -> None:
    """Three fingertips on the curved side (not a cap) of a cylinder of that diameter,
    axis z: each normal is radial, each point at the radius, all three around the axis
    (they span more than a half circle, or the cylinder would slip out sideways)."""
    proto = load_prototype(name)
    assert proto.links == tuple(f"{f}_tip_contact" for f in FINGERS)
    assert proto.friction is not None and proto.friction.mu == pytest.approx(0.5)
    extent = np.ptp(load_mesh(proto.object_path).vertices, axis=0)
    assert extent[:2] == pytest.approx([diameter, diameter], abs=1e-4)
    radial = np.linalg.norm(proto.points[:, :2], axis=1)
    assert radial == pytest.approx(np.full(3, diameter / 2), abs=2e-4)
    assert np.abs(proto.normals[:, 2]).max() < 1e-6
    assert proto.normals[:, :2] == pytest.approx(proto.points[:, :2] / radial[:, None], abs=0.05)
    angles = np.sort(np.arctan2(proto.points[:, 1], proto.points[:, 0]))
    gaps = np.diff(np.append(angles, angles[0] + 2 * np.pi))
    assert gaps.max() < np.pi  # no half circle free of contacts
    assert np.abs(proto.points[:, 2]).max() < extent[2] / 2 - 1e-3  # off the caps' rims


def test_the_handle_wrap_holds_a_long_body_away_from_its_com() -> None:
    """handle36f: palm + middle and distal link of every finger around a 20 cm handle
    (axis z, 3.6 x 3 cm), the palm centre 5.3-5.8 cm from the COM along the axis and
    every contact within 3.5 cm of it along the axis (the grasp fits between a
    fuselage's nose and wings), with friction, each normal across the axis."""
    proto = load_prototype("handle36f")
    assert proto.links[0] == "palm_contact" and proto.n_contacts == 7
    assert proto.friction is not None and proto.friction.mu == pytest.approx(0.5)
    extent = np.ptp(load_mesh(proto.object_path).vertices, axis=0)
    assert extent == pytest.approx([0.036, 0.030, 0.20], abs=1e-3)
    _, palm_pos, _ = hand_pose(proto)
    assert 0.053 - 1e-9 <= abs(palm_pos[2]) <= 0.058 + 1e-9
    assert np.abs(proto.points[:, 2] - palm_pos[2]).max() <= 0.035 + 1e-9
    assert np.abs(proto.normals[:, 2]).max() < 0.05  # a straight handle: no taper
    assert proto.quality > 0.05


def test_tip_start_points_the_fingertip_at_the_target() -> None:
    """The authoring script's planar IK (scripts/make_hand_prototypes.py), checked by
    the model's forward kinematics: the fingertip is `reach` short of the target along
    the distal link, and the returned joint rates move it along that link."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
    from make_hand_prototypes import aimed_rolls, tip_start

    model = load_hand_model()
    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(40):
        target = np.array([*rng.uniform(-0.02, 0.02, 2), rng.uniform(0.05, 0.1)])
        reach = float(rng.uniform(0.005, 0.02))
        rolls = aimed_rolls(target)
        for i, f in enumerate(FINGERS):
            sol = tip_start(i, rolls[i], target, reach)
            if sol is None:
                continue
            j2, j3, u, rates = sol
            q = np.zeros(9)
            q[3 * i : 3 * i + 3] = rolls[i], j2, j3
            site = (f"{f}_tip_contact",)
            tip = forward_kinematics(model, q, names=site).positions[0]
            np.testing.assert_allclose(tip + reach * u, target, atol=1e-9)
            axis = forward_kinematics(model, q, names=site).normals[0]
            np.testing.assert_allclose(axis, u, atol=1e-9)
            q[3 * i + 1 : 3 * i + 3] += 1e-5 * rates
            moved = forward_kinematics(model, q, names=site).positions[0] - tip
            np.testing.assert_allclose(moved / 1e-5, u, atol=1e-3)
            checked += 1
    assert checked > 40
