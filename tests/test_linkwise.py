"""Hand placement inside the regions (planner.hand.placement.linkwise): regions with one
threshold, the finger kinematics and surface distances the sampler uses, the verdict on
MuJoCo's contacts, and whole placements on the prototype's own object."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from planner.boundary import boundary_surface
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.hand.model import JOINT_NAMES, forward_kinematics, load_hand_model
from planner.hand.placement.linkwise import Placement, place_hand
from planner.hand.placement.linkwise.checks import contact_qualities, evaluate
from planner.hand.placement.linkwise.context import Context, align, kabsch
from planner.hand.placement.linkwise.kinematics import FingerChain
from planner.hand.placement.linkwise.region_rows import regions_at
from planner.hand.placement.linkwise.surface import ObjectSurface
from planner.hand.realized import ContactReport, RealizedContact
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


def independent_quality(pl: Placement, proto) -> tuple[float, float]:
    """Q (hull) and the GGP bound of a placement's realized contacts, recomputed here."""
    points = np.array([c.point for c in pl.contacts])
    normals = np.array([c.normal for c in pl.contacts])
    w = contact_wrenches(points, normals, torque_scale=proto.torque_scale, friction=proto.friction)
    w = w @ rotation_block(pl.rotation).T
    return float(grasp_quality(w, proto.task)), float(proto.generalize().lower_bound(w))


def check_valid(pl: Placement, proto) -> None:
    assert pl.success and pl.in_regions
    assert pl.collision.max_penetration_m <= 1e-3
    assert not pl.collision.self_collision
    assert [c.link for c in pl.contacts] == list(proto.links)  # every link touches
    assert pl.threshold > 0
    assert min(c.margin for c in pl.contacts) >= 0
    q, bound = independent_quality(pl, proto)
    assert q == pytest.approx(pl.quality, abs=1e-9)
    assert bound == pytest.approx(pl.lower_bound, abs=1e-9)
    assert q >= bound >= pl.threshold > 0  # the theorem, on MuJoCo's contacts
    assert pl.joints.shape == (9,) and pl.palm_pos.shape == (3,) and pl.palm_wxyz.shape == (4,)
    assert np.linalg.norm(pl.palm_wxyz) == pytest.approx(1.0)


def test_regions_have_one_positive_threshold() -> None:
    values = np.array([[0.5, 0.1, 0.3, -0.2], [0.9, 0.8, 0.7, 0.6]])
    reg = regions_at(values, 0.5)
    assert not isinstance(reg, str)
    assert reg.bound == pytest.approx(0.5) and reg.threshold == pytest.approx(0.25)
    np.testing.assert_allclose(reg.thresholds, [0.25, 0.25])
    np.testing.assert_array_equal(reg.sizes(), [2, 4])
    # Bound <= 0: no region, a reason, never a threshold below zero.
    why = regions_at(np.array([[0.5, 0.2], [-0.1, -0.3]]), 0.5)
    assert isinstance(why, str) and "bound -0.1000 <= 0" in why
    for bad in (0.0, 1.0, -0.5):
        with pytest.raises(InvalidInputError):
            regions_at(values, bad)


def test_finger_chain_matches_mujoco_kinematics() -> None:
    """The vectorized FK (numpy) against MuJoCo's, at random joints and palm poses."""
    model = load_hand_model()
    rng = np.random.default_rng(5)
    for finger in ("f1", "f2", "th"):
        chain = FingerChain(model, finger)
        k = [JOINT_NAMES.index(f"{finger}_j{j}") for j in (1, 2, 3)]
        for _ in range(3):
            q = rng.uniform(-1.0, 1.5, size=9)
            rot = Rotation.random(random_state=int(rng.integers(1000))).as_matrix()
            pos = rng.normal(size=3) * 0.1
            wxyz = Rotation.from_matrix(rot).as_quat(scalar_first=True)
            names = (
                f"{finger}_middle_contact",
                f"{finger}_distal_contact",
                f"{finger}_tip_contact",
            )
            ref = forward_kinematics(model, q, pos, wxyz, names=names).positions
            frames = chain.frames(q[k][None], pos, rot)
            local = np.array([[0.009, 0, 0.025], [0.009, 0, 0.018], [0, 0, 0.045]])
            got = [chain.points(frames[b], local[j : j + 1])[0, 0] for j, b in enumerate((1, 2, 2))]
            np.testing.assert_allclose(got, ref, atol=1e-9)


def test_surface_distances_and_projection() -> None:
    """Signed distances to a box (exact for it: every face is a plane) and the exact
    closest point of a sphere."""
    b = trimesh.creation.box(extents=(0.04, 0.06, 0.08))
    mesh = mesh_from_arrays(b.vertices, b.faces)
    surf = ObjectSurface(mesh)
    x = np.array([[0.0, 0.0, 0.041], [0.0, -0.028, 0.0], [0.019, 0.0, 0.0]])
    d, _ = surf.signed_distance(x)
    np.testing.assert_allclose(d, [0.001, -0.002, -0.001], atol=1e-9)
    s = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    sphere = mesh_from_arrays(s.vertices, s.faces)
    p, n = ObjectSurface(sphere).project(np.array([[0.0, 0.0, 0.05], [0.02, 0.02, 0.0]]))
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 0.03, atol=3e-4)
    np.testing.assert_allclose(np.sum(n * p / 0.03, axis=1), 1.0, atol=3e-3)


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


def test_not_a_hand_prototype_is_misuse(cache_dir) -> None:
    proto = load_prototype("barrel7")
    mesh = load_mesh(proto.object_path)
    syn = synthesis_at(mesh, proto, [np.eye(3)])
    with pytest.raises(InvalidInputError, match="not a hand prototype"):
        place_hand(mesh, proto, syn, cache_dir=cache_dir)


def test_too_large_object_fails_with_reasons(cache_dir) -> None:
    proto = load_prototype("precision3")
    big = mesh_from_arrays(*(lambda m: (m.vertices, m.faces))(box((0.6, 0.6, 0.6), k=2)))
    syn = synthesize_contacts(big, proto, top_k=2, covering_deg=40.0, refine_iterations=30)
    pl = place_hand(big, proto, syn, max_poses=4, cache_dir=cache_dir)
    assert not pl.success and not pl.in_regions
    assert pl.reasons and all(r.startswith("orientation ") for r in pl.reasons)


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


@pytest.fixture(scope="module")
def ctx(cache_dir) -> Context:
    """precision3 on its own box at the identity."""
    proto = load_prototype("precision3")
    mesh = load_mesh(proto.object_path)
    syn = synthesis_at(mesh, proto, [np.eye(3)])
    return Context(mesh, proto, syn, None, 1e-3, cache_dir)


class TestVerdict:
    """`evaluate` on hand-made MuJoCo reports: the prototype's own contacts on its box."""

    proto = load_prototype("precision3")
    mesh = load_mesh(proto.object_path)

    def report(self, points: np.ndarray, normals: np.ndarray) -> ContactReport:
        contacts = tuple(
            RealizedContact(link, ("g",), p, n, 0.0, 1)
            for link, p, n in zip(self.proto.links, points, normals, strict=True)
        )
        return ContactReport(contacts, 0.0, "", False, ())

    def test_in_regions_gives_the_theorem(self, ctx: Context) -> None:
        ev = evaluate(ctx, self.report(self.proto.points, self.proto.normals), np.eye(3), 0.05)
        assert ev.accepted and ev.min_margin >= 0
        # The prototype's own contacts: cq_i = Q_proto at every contact (eq. 6), up to
        # their projection onto the mesh (the recorded points are 0.3 mm inside it).
        np.testing.assert_allclose(ev.contact_quality, self.proto.quality, rtol=1e-2)
        assert ev.quality >= ev.lower_bound >= 0.05

    def test_a_contact_outside_its_region_is_rejected_with_its_reason(self, ctx: Context) -> None:
        """Move the thumb's contact to the box's opposite face: its cq drops below t."""
        points = self.proto.points.copy()
        normals = self.proto.normals.copy()
        i = self.proto.links.index("th_tip_contact")
        points[i], normals[i] = -points[i], -normals[i]
        cq = contact_qualities(ctx, [i], points[i : i + 1], normals[i : i + 1], np.eye(3))[0]
        ev = evaluate(ctx, self.report(points, normals), np.eye(3), 0.05)
        assert cq < 0.05 and ev.margins[i] < 0
        assert not ev.accepted
        assert any(
            r.startswith("contact outside its region: th_tip_contact cq") for r in ev.reasons
        )

    def test_a_missing_link_is_rejected(self, ctx: Context) -> None:
        rep = self.report(self.proto.points, self.proto.normals)
        rep = ContactReport((None,) + rep.contacts[1:], 0.0, "", False, ())
        ev = evaluate(ctx, rep, np.eye(3), 0.05)
        assert not ev.accepted and ev.lower_bound == -np.inf and ev.quality == 0.0
        assert any(r.startswith(f"no contact on {self.proto.links[0]}") for r in ev.reasons)
