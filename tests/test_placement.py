"""The approach placement (planner.hand.placement.approach): ik, targets, realized."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from planner.boundary import boundary_surface
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import OBJECTS_DIR, load_prototype
from planner.hand.model import forward_kinematics, load_hand_model
from planner.hand.placement.approach import Placement, place_hand
from planner.hand.placement.approach.ik import ContactTarget, HandIK
from planner.hand.placement.approach.targets import RegionRows, align, kabsch
from planner.mesh import ObjectMesh, load_mesh, mesh_from_arrays
from planner.objects import box
from planner.quality import grasp_quality
from planner.search import _candidate
from planner.synthesis import ContactSynthesis, contacts_at, synthesize_contacts
from planner.wrench import contact_wrenches, rotation_block


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.mktemp("coacd")


def synthesis_at(mesh: ObjectMesh, proto, rotations) -> ContactSynthesis:
    """A ContactSynthesis at given orientations (the search itself is tested elsewhere)."""
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=proto.friction)
    grasps = tuple(contacts_at(ggp, surface, _candidate(ggp, surface, r, 0.0)) for r in rotations)
    return ContactSynthesis(grasps, None, surface, ggp.quality, {})  # type: ignore[arg-type]


def _angle_deg(q1: np.ndarray, q2: np.ndarray) -> float:
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(q1 @ q2))))))


def core_quality(pl: Placement, proto) -> float:
    """The core's hull Q of the placement's contacts, independent of the placement: their
    wrenches in the object frame (friction pyramids about the object-frame normals),
    rotated by blockdiag(R, R) into the prototype frame (R the reported orientation)."""
    points = np.array([c.point for c in pl.contacts])
    normals = np.array([c.normal for c in pl.contacts])
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=proto.friction)
    return grasp_quality(w @ rotation_block(pl.rotation).T, proto.generalize().task)


def check_valid(pl: Placement, proto=None) -> None:
    assert pl.success
    assert pl.collision.max_penetration_m <= 1e-3
    assert not pl.collision.self_collision
    assert pl.quality > 0
    assert pl.quality >= pl.lower_bound - 1e-9  # the GGP bound is a theorem
    if proto is not None:
        assert [c.link for c in pl.contacts] == list(proto.links)
        assert pl.quality == pytest.approx(core_quality(pl, proto), rel=1e-9, abs=1e-12)
    assert pl.joints.shape == (9,) and pl.palm_pos.shape == (3,) and pl.palm_wxyz.shape == (4,)
    assert np.linalg.norm(pl.palm_wxyz) == pytest.approx(1.0)


class TestPrototypeObject:
    """precision3 placed on its own box, at the identity and at a rotated copy."""

    proto = load_prototype("precision3")
    mesh = load_mesh(proto.object_path)

    def test_identity(self, cache_dir) -> None:
        syn = synthesis_at(self.mesh, self.proto, [np.eye(3)])
        pl = place_hand(self.mesh, self.proto, syn, cache_dir=cache_dir)
        check_valid(pl, self.proto)
        assert pl.orientation_index == 0
        assert [c.link for c in pl.contacts] == list(self.proto.links)
        # Realized Q measured 0.079 against Q_proto 0.111.
        assert pl.quality >= 0.5 * self.proto.quality
        points = np.array([c.point for c in pl.contacts])
        assert np.linalg.norm(points - self.proto.points, axis=1).max() < 0.012
        hand = self.proto.extra["hand"]
        assert np.linalg.norm(pl.palm_pos - np.asarray(hand["palm_pos"])) < 0.02
        assert _angle_deg(pl.palm_wxyz, np.asarray(hand["palm_wxyz"])) < 20.0

    def test_frames_of_a_rotated_target(self, cache_dir) -> None:
        """The target is the box rotated by Rt: its orientation relative to the prototype
        frame is R = Rt^T, and the hand comes back in the TARGET's frame: about Rt times
        the recorded pose."""
        rt = Rotation.from_euler("xyz", [30.0, -50.0, 110.0], degrees=True).as_matrix()
        target = mesh_from_arrays(self.mesh.vertices @ rt.T, self.mesh.faces)
        syn = synthesis_at(target, self.proto, [rt.T])
        pl = place_hand(target, self.proto, syn, cache_dir=cache_dir)
        check_valid(pl, self.proto)
        np.testing.assert_allclose(pl.rotation, rt.T)
        hand = self.proto.extra["hand"]
        assert np.linalg.norm(pl.palm_pos - rt @ np.asarray(hand["palm_pos"])) < 0.02
        expected = Rotation.from_matrix(rt) * Rotation.from_quat(
            hand["palm_wxyz"], scalar_first=True
        )
        assert _angle_deg(pl.palm_wxyz, expected.as_quat(scalar_first=True)) < 20.0
        points = np.array([c.point for c in pl.contacts])
        assert np.linalg.norm(points - self.proto.points @ rt.T, axis=1).max() < 0.012
        # The realized contacts lie on the target's surface (object frame).
        d = np.abs(
            np.einsum(
                "fj,cfj->cf",
                target.face_normals,
                points[:, None] - target.vertices[target.faces[:, 0]],
            )
        ).min(axis=1)
        assert d.max() < 1e-3


def test_too_large_object_fails_with_reasons(cache_dir) -> None:
    proto = load_prototype("power7")
    big = mesh_from_arrays(*(lambda m: (m.vertices, m.faces))(box((0.6, 0.6, 0.6), k=2)))
    syn = synthesize_contacts(big, proto, top_k=2, covering_deg=20.0, refine_iterations=60)
    pl = place_hand(big, proto, syn, max_attempts=4, cache_dir=cache_dir)
    assert not pl.success
    assert 1 <= len(pl.reasons) <= 4
    assert all(r.startswith("orientation ") for r in pl.reasons)


def test_not_a_hand_prototype_is_misuse(cache_dir) -> None:
    proto = load_prototype("barrel7")
    mesh = load_mesh(proto.object_path)
    syn = synthesis_at(mesh, proto, [np.eye(3)])
    with pytest.raises(InvalidInputError, match="not a hand prototype"):
        place_hand(mesh, proto, syn, cache_dir=cache_dir)


def test_toy_plane_power7_is_a_value_not_an_error(cache_dir) -> None:
    """power7 (frictionless, Q_proto 0.0107) on the toy plane, which measured fails
    (the closed fingers miss the fuselage or penetrate it). Whatever the outcome, the
    placement is a value whose figures check against independent computations: a
    success passes every validity check; a failure gives one reason per attempt, each
    naming its orientation; and the reported Q is the core's hull quality of the
    reported contacts (recomputed here from their points and normals at the reported
    orientation), at least the GGP bound when every contact is realized."""
    proto = load_prototype("power7")
    mesh = load_mesh(OBJECTS_DIR / "toy_plane.stl")
    syn = synthesize_contacts(mesh, proto, top_k=3)
    pl = place_hand(mesh, proto, syn, max_attempts=6, cache_dir=cache_dir)
    assert pl.attempts >= 1
    if pl.success:
        check_valid(pl, proto)
    else:
        assert len(pl.reasons) == pl.attempts
        assert all(r.startswith("orientation ") and ": " in r for r in pl.reasons)
    assert pl.contacts, "the palm at least is placed against the object"
    assert pl.quality == pytest.approx(core_quality(pl, proto), abs=1e-12)
    if len(pl.contacts) == proto.n_contacts:
        assert pl.quality >= pl.lower_bound - 1e-9


class TestIK:
    ik = HandIK()
    hand = load_hand_model()

    def test_reaches_forward_kinematics_targets(self) -> None:
        """Targets made by forward kinematics of other joints (an independent oracle) are
        reached to 1 mm, normals to 5 degrees, from the prototype posture."""
        proto = load_prototype("power7")
        start = np.asarray(proto.extra["hand"]["joints"])
        goal = start + np.array([0.1, 0.15, -0.1, -0.1, 0.1, 0.1, 0.05, -0.1, 0.15])
        frames = forward_kinematics(
            self.hand, goal, names=("f1_middle_contact", "f1_distal_contact")
        )
        targets = [
            ContactTarget(n, p, on)
            for n, p, on in zip(frames.names, frames.positions, frames.object_normals, strict=True)
        ]
        q0 = self.ik.initial_q(start, np.zeros(3), np.array([1.0, 0, 0, 0]))
        _, res = self.ik.solve(q0, targets, finger="f1", posture=goal)
        assert res.max_position_error < 1e-3
        assert res.max_normal_error_deg < 5.0
        # Only f1 moved; the palm stayed at the origin.
        np.testing.assert_allclose(res.joints[3:], start[3:])
        np.testing.assert_allclose(res.palm_pos, 0.0, atol=1e-12)

    def test_sliding_contact_reaches_an_offset_point(self) -> None:
        """A target 12 mm along the middle link from its site is reached by sliding, with
        the joints unchanged (posture toward the start)."""
        start = np.zeros(9)
        frames = forward_kinematics(self.hand, start, names=("f1_middle_contact",))
        axis = forward_kinematics(self.hand, start, names=("f1_distal_contact",)).positions[0]
        along = (axis - frames.positions[0]) / np.linalg.norm(axis - frames.positions[0])
        target = ContactTarget(
            "f1_middle_contact", frames.positions[0] + 0.012 * along, frames.object_normals[0]
        )
        q0 = self.ik.initial_q(start, np.zeros(3), np.array([1.0, 0, 0, 0]))
        _, res = self.ik.solve(q0, [target], finger="f1", posture=start)
        assert res.max_position_error < 1e-3
        np.testing.assert_allclose(res.joints, start, atol=2e-3)


def test_kabsch_and_align_recover_rotations() -> None:
    rng = np.random.default_rng(3)
    rot = Rotation.random(random_state=4).as_matrix()
    src = rng.normal(size=(5, 3))
    r, t = kabsch(src, src @ rot.T + [0.1, -0.2, 0.3], np.ones(5))
    np.testing.assert_allclose(r, rot, atol=1e-10)
    np.testing.assert_allclose(t, [0.1, -0.2, 0.3], atol=1e-10)
    a, b = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, -0.8])
    np.testing.assert_allclose(align(a, b) @ a, b, atol=1e-12)
    np.testing.assert_allclose(align(a, -a) @ a, -a, atol=1e-12)


def test_regions_keep_at_least_min_rows() -> None:
    values = np.array([[0.5, 0.1, 0.3, -0.2], [0.9, 0.8, 0.7, 0.6]])
    reg = RegionRows.at(values, 0.4, min_rows=2)
    np.testing.assert_allclose(reg.thresholds, [0.3, 0.4])
    np.testing.assert_array_equal(reg.sizes(), [2, 4])
