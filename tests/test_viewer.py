"""Viewer tests without a browser: colours, hand geoms, region meshes, scene nodes."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import viser

from planner.exceptions import InvalidInputError
from planner.grasp_prototype import load_prototype
from planner.hand.model import forward_kinematics, keyframe, load_hand_model
from planner.mesh import load_mesh
from planner.rotations import matrix_to_quaternion as matrix_to_quat
from planner.rotations import unit_quaternion_to_matrix as quat_to_matrix
from planner.viewer import ViewerApp, ViewerOptions
from planner.viewer.colors import (
    BELOW_COLOR,
    CONTACT_COLORS,
    HEAT_STOPS,
    contact_color,
    heat_colors,
    unshared_face_colors,
)
from planner.viewer.gui import numbers_markdown
from planner.viewer.hand import HandGeoms, geom_mesh
from planner.viewer.planar import is_planar_file, prism
from planner.viewer.planfile import state_from_plan
from planner.viewer.scene import arrow_points, region_mesh
from planner.viewer.session import RegionCache

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "objects" / "box.stl"


class TestColors:
    def test_heat_scale_ends_middle_and_below(self) -> None:
        rgb = heat_colors([0.0, 0.5, 1.0, -0.1, np.nan, 2.0], 0.0, 1.0)
        np.testing.assert_array_equal(rgb[0], HEAT_STOPS[0])
        np.testing.assert_array_equal(rgb[1], HEAT_STOPS[2])  # 5 stops: 0.5 is the middle one
        np.testing.assert_array_equal(rgb[2], HEAT_STOPS[-1])
        np.testing.assert_array_equal(rgb[3], BELOW_COLOR)
        np.testing.assert_array_equal(rgb[4], BELOW_COLOR)
        np.testing.assert_array_equal(rgb[5], HEAT_STOPS[-1])  # clipped above vmax
        assert rgb.dtype == np.uint8

    def test_heat_interpolates_between_stops(self) -> None:
        rgb = heat_colors([0.125], 0.0, 1.0)  # halfway between stops 0 and 1
        np.testing.assert_array_equal(rgb[0], np.rint((HEAT_STOPS[0] + HEAT_STOPS[1]) / 2))

    def test_vmax_defaults_to_largest_value(self) -> None:
        rgb = heat_colors([0.0, 3.0], 0.0)
        np.testing.assert_array_equal(rgb[1], HEAT_STOPS[-1])

    def test_unshared_face_colors(self) -> None:
        v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
        f = np.array([[0, 1, 2], [0, 2, 3]])
        c = np.array([[255, 0, 0], [0, 0, 255]])
        out_v, out_f, out_c = unshared_face_colors(v, f, c)
        np.testing.assert_array_equal(out_v, v[f.ravel()])
        np.testing.assert_array_equal(out_f, [[0, 1, 2], [3, 4, 5]])
        np.testing.assert_array_equal(out_c[:3], [[255, 0, 0]] * 3)
        np.testing.assert_array_equal(out_c[3:], [[0, 0, 255]] * 3)
        with pytest.raises(InvalidInputError):
            unshared_face_colors(v, f, c[:1])

    def test_contact_colors_distinct(self) -> None:
        assert len({contact_color(i) for i in range(len(CONTACT_COLORS))}) == len(CONTACT_COLORS)
        assert contact_color(len(CONTACT_COLORS)) == contact_color(0)
        with pytest.raises(InvalidInputError):
            contact_color(-1)


class TestHandGeoms:
    @classmethod
    def setup_class(cls) -> None:
        cls.hand = HandGeoms()

    def test_names_are_the_visual_geoms(self) -> None:
        names = self.hand.names
        assert names[0] == "palm"
        for f in ("f1", "f2", "th"):
            for link in ("proximal", "middle", "distal", "tip"):
                assert f"{f}_{link}" in names
        assert len(names) == 13

    def test_box_mesh_has_the_geom_size(self) -> None:
        m = self.hand.model
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "palm_visual")
        v, _ = geom_mesh(m, g)
        np.testing.assert_allclose(v.max(0) - v.min(0), 2 * m.geom_size[g])

    def test_tip_follows_forward_kinematics(self) -> None:
        """The fingertip sphere centre is 9 mm behind the tip contact site (from the
        model: sphere at z=0.036, site at z=0.045 of the distal link), for any pose."""
        rng = np.random.default_rng(3)
        model = load_hand_model()
        q = keyframe(model, "power_wrap") + rng.uniform(-0.2, 0.2, 9)
        pos = rng.normal(size=3) * 0.1
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        p, w = self.hand.poses(q, pos, quat)
        sites = forward_kinematics(model, q, pos, quat, names=("f1_tip_contact", "th_tip_contact"))
        for k, name in enumerate(("f1_tip", "th_tip")):
            i = self.hand.names.index(name)
            along = sites.positions[k] - p[i]
            assert np.linalg.norm(along) == pytest.approx(0.009, abs=1e-9)
            # the site z-axis (tip normal) is the geom's z-axis there
            np.testing.assert_allclose(along / 0.009, quat_to_matrix(w[i])[:, 2], atol=1e-9)

    def test_palm_translation_moves_everything(self) -> None:
        q = np.zeros(9)
        p0, w0 = self.hand.poses(q)
        p1, w1 = self.hand.poses(q, (0.1, -0.2, 0.3))
        np.testing.assert_allclose(p1 - p0, np.tile([0.1, -0.2, 0.3], (p0.shape[0], 1)))
        np.testing.assert_allclose(w1, w0)

    def test_bad_joints(self) -> None:
        with pytest.raises(InvalidInputError):
            self.hand.poses(np.zeros(8))
        with pytest.raises(InvalidInputError):
            self.hand.poses(np.zeros(9), (0, 0, 0), (0, 0, 0, 0))


def test_quaternion_round_trip() -> None:
    rng = np.random.default_rng(0)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    q *= np.sign(q[0])
    r = quat_to_matrix(q)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(matrix_to_quat(r), q, atol=1e-12)


class TestRegionMesh:
    @classmethod
    def setup_class(cls) -> None:
        cls.mesh = load_mesh(BOX)
        cls.cache = RegionCache(cls.mesh, load_prototype("barrel7"))

    def test_triangles_cover_the_region_and_are_lifted(self) -> None:
        regs = self.cache.regions(np.eye(3), 0.05)
        lift = 1e-3
        nonempty = [r for r in regs.regions if r.area > 0]
        assert nonempty, "barrel7 on the box should have regions at 5% of Q_proto"
        for r in nonempty:
            v, f = region_mesh(r, self.mesh.face_normals, lift)
            tri = v[f]
            area = 0.5 * np.linalg.norm(
                np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1
            )
            assert area.sum() == pytest.approx(r.area, rel=1e-9)
            _, face = r.triangles()
            n = self.mesh.face_normals[face]
            base = self.mesh.vertices[self.mesh.faces[face, 0]]
            np.testing.assert_allclose(np.einsum("ij,ij->i", tri[:, 0] - base, n), lift, atol=1e-9)

    def test_cache_returns_same_object_for_same_query(self) -> None:
        a = self.cache.regions(np.eye(3), 0.1)
        assert self.cache.regions(np.eye(3), 0.1) is a
        assert self.cache.regions(np.eye(3), 0.2) is not a

    def test_higher_threshold_smaller_regions(self) -> None:
        low = self.cache.regions(np.eye(3), 0.05).areas
        high = self.cache.regions(np.eye(3), 0.5).areas
        assert np.all(high <= low + 1e-15) and high.sum() < low.sum()


def test_arrow_points() -> None:
    pts = arrow_points(np.zeros((2, 3)), np.array([[1.0, 0, 0], [0, 2, 0]]))
    assert pts.shape == (2, 2, 3)
    np.testing.assert_allclose(pts[1, 1], [0, 2, 0])


def _plan_dict() -> dict:
    return {
        "status": "ok",
        "object": {"path": str(BOX)},
        "prototype": "barrel7",
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
        "prototype_quality": 0.0856,
        "lower_bound": 0.02,
        "quality": 0.0,
        "contacts": [
            {"link": "palm", "point": [0.03, 0, 0], "normal": [1, 0, 0], "contact_quality": 0.03},
            {"link": "f1_distal", "point": [-0.03, 0, 0], "normal": [-1, 0, 0]},
        ],
        "hand": {"qpos": [0.1] * 9, "palm_pos": [0, 0, 0.1], "palm_wxyz": [0, 1, 0, 0]},
        "realized": {"quality": 0.05},
        "timings_s": {"total": 1.5},
    }


def test_state_from_plan() -> None:
    st = state_from_plan(_plan_dict(), load_prototype("barrel7"))
    g = st.grasps[0]
    assert g.links == ("palm", "f1_distal")
    assert g.wrenches.shape == (2, 1, 6)
    np.testing.assert_allclose(g.wrenches[0, 0, :3], [-1, 0, 0])  # force = -normal
    assert np.isnan(g.contact_quality[1])
    assert g.quality == 0.0  # a zero is kept, not taken for a missing value
    np.testing.assert_allclose(st.hands[0].joints, 0.1)
    assert st.realized_quality == 0.05
    text = numbers_markdown(st, None, 0.25, None)
    assert "0.0856" in text and "0.0500" in text and "total" in text


def test_plan_without_numbers_gets_them_recomputed() -> None:
    """power7's own contacts at the identity orientation: bound and Q are the
    prototype's own (Q = Q_proto and every cq_i >= Q_proto)."""
    proto = load_prototype("power7")
    plan = {
        "contacts": [
            {"link": k, "point": list(x), "normal": list(n)}
            for k, x, n in zip(proto.links, proto.points, proto.normals, strict=True)
        ],
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
    }
    g = state_from_plan(plan, proto).grasps[0]
    q_proto = proto.generalize().quality
    assert g.quality == pytest.approx(q_proto, rel=1e-9)
    assert g.lower_bound == pytest.approx(q_proto, rel=1e-6)
    assert np.all(g.contact_quality >= q_proto * (1 - 1e-6))


def test_planar_files(tmp_path: Path) -> None:
    tri = ROOT / "objects" / "planar" / "triangle.json"
    assert is_planar_file(tri)
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps(_plan_dict()))
    assert not is_planar_file(plan)
    square = np.array([[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]])
    m = prism(square, 0.02)
    assert np.abs(m.vertices[:, 2]).max() == pytest.approx(0.01)
    assert m.face_areas.sum() == pytest.approx(2 * 0.01 + 4 * 0.1 * 0.02)


class TestScene:
    """A server without a browser: the node names the viewer promises."""

    @classmethod
    def setup_class(cls) -> None:
        plan = _plan_dict()
        cls.app = ViewerApp(
            load_mesh(BOX),
            ViewerOptions(port=0, prototype="barrel7"),
            state=state_from_plan(plan, load_prototype("barrel7")),
        )

    @classmethod
    def teardown_class(cls) -> None:
        cls.app.stop()

    def nodes(self) -> set[str]:
        return set(self.app.server.scene._handle_from_node_name)

    def test_node_names(self) -> None:
        nodes = self.nodes()
        for name in ("/object", "/object/mesh", "/regions", "/contacts/points", "/hand"):
            assert name in nodes
        assert {f"/regions/contact_{i}" for i in range(7)} <= nodes
        assert {"/hand/f1_distal", "/hand/th_tip", "/hand/palm"} <= nodes
        assert {"/contacts/normals", "/contacts/forces", "/prototype/contacts"} <= nodes

    def test_hand_pose_from_plan(self) -> None:
        pos, wxyz = self.app.hand.poses(np.full(9, 0.1), (0, 0, 0.1), (0, 1, 0, 0))
        i = self.app.hand.names.index("f1_distal")
        np.testing.assert_allclose(self.app.hand_nodes[i].position, pos[i])
        np.testing.assert_allclose(self.app.hand_nodes[i].wxyz, wxyz[i])
        assert self.app.hand_frame.visible

    def test_heatmap_for_one_contact(self) -> None:
        self.app.gui.contact.value = "contact 0 (palm)"
        assert "/object/heatmap" in self.nodes()
        self.app.gui.contact.value = "all contacts"
        assert "/object/heatmap" not in self.nodes()

    def test_threshold_callback_records_event(self) -> None:
        n = len(self.app.gui_events)
        self.app.gui.threshold.value = 0.3
        assert len(self.app.gui_events) == n + 1
        assert "0.300 Q_proto" in self.app.gui.numbers.content


def test_prototype_inset_shows_the_prototype_hand() -> None:
    """A hand prototype (power7) carries its hand pose: the inset draws that hand."""
    proto = load_prototype("power7")
    app = ViewerApp(
        load_mesh(BOX),
        ViewerOptions(port=0, prototype="power7"),
        state=state_from_plan({**_plan_dict(), "prototype": "power7"}, proto),
    )
    try:
        nodes = set(app.server.scene._handle_from_node_name)
        assert {"/prototype/hand/palm", "/prototype/hand/th_distal"} <= nodes
        hand = proto.extra["hand"]
        pos, _ = app.hand.poses(hand["joints"], hand["palm_pos"], hand["palm_wxyz"])
        node = app.server.scene._handle_from_node_name["/prototype/hand/palm"]
        np.testing.assert_allclose(node.position, pos[0])
    finally:
        app.stop()


class TestSqueezePlayback:
    """The playback re-runs the squeeze protocol; a hand far from the object does not
    touch it, so every push moves the free object by (1/2) g t^2 along the force."""

    @classmethod
    def setup_class(cls) -> None:
        from planner.viewer.playback import run_squeeze
        from planner.viewer.session import HandPose

        cls.mesh = load_mesh(BOX)
        cls.hand = HandPose(np.zeros(9), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0, 0, 0]))
        cls.result, cls.frames = run_squeeze(cls.mesh, cls.hand, "frictionless")

    def test_phases_and_free_drift(self) -> None:
        from planner.hand.squeeze import GRAVITY, SqueezeConfig

        cfg = SqueezeConfig()
        phases = list(dict.fromkeys(f.phase for f in self.frames))
        assert phases == ["squeeze"] + [f"push {d}" for d in ("+x", "-x", "+y", "-y", "+z", "-z")]
        settled = [f for f in self.frames if f.phase == "squeeze"][-1].object_pos
        expected = 0.5 * GRAVITY * cfg.push_s**2
        for name, axis in (("+x", 0), ("-z", 2)):
            last = [f for f in self.frames if f.phase == f"push {name}"][-1]
            moved = last.object_pos - settled
            sign = 1.0 if name[0] == "+" else -1.0
            assert moved[axis] == pytest.approx(sign * expected, rel=0.01)
            assert last.time_s == pytest.approx(cfg.push_s)

    def test_result_matches_squeeze_test(self) -> None:
        """The official numbers (squeeze_test) say the same: the object flew away."""
        assert self.result["mode"] == "frictionless" and not self.result["passed"]
        moves = [d["translation_m"] for d in self.result["directions"] if d["kind"] == "force"]
        last = {
            f.phase: f.object_pos for f in self.frames if f.phase.startswith("push")
        }  # final frame of each push
        settled = [f for f in self.frames if f.phase == "squeeze"][-1].object_pos
        ours = [float(np.linalg.norm(p - settled)) for p in last.values()]
        np.testing.assert_allclose(ours, moves, rtol=0.02)

    def test_markdown_table(self) -> None:
        from planner.viewer.playback import results_markdown

        text = results_markdown(self.result)
        assert "FAILED" in text and text.count("| f ") == 6

    def test_app_plays_back_and_restores(self) -> None:
        state = state_from_plan(_plan_dict(), load_prototype("barrel7"))
        state.hands[0] = self.hand
        app = ViewerApp(
            self.mesh,
            ViewerOptions(port=0, prototype="barrel7", playback_speed=1000.0),
            state=state,
        )
        try:
            app.gui.mode.value = "frictionless"
            assert "squeezing" in app.start_squeeze()
            deadline = 60.0
            import time

            t0 = time.monotonic()
            while not app.frames or app.squeeze_running.is_set():
                assert time.monotonic() - t0 < deadline
                time.sleep(0.05)
            assert "frictionless" in app.gui.squeeze_text.content
            assert "push -z" in app.gui.phase.content  # the last phase played
            np.testing.assert_allclose(app.frames_by_name["/object"].position, 0.0)
            assert "squeeze frictionless | False" in app.gui.numbers.content
        finally:
            app.stop()


# `grasp plan objects/box.stl --prototype precision3`: three fingertips on the box (hand
# qpos, palm pose in its centre-of-mass frame); it holds with the balanced squeeze.
BOX_GRASP = (
    [0.05000000000000002, -0.456080758, 1.9585358600616454, -0.645148656,
     -0.26232775799999997, 0.5214493038177489, 0.0, -0.464898529, 1.7500242408752438],
    [-0.019886111106553472, 0.08173106359487672, -0.011408646142043816],
    [0.5360844746883985, 0.5957946550833435, -0.29376007313979946, 0.520909958055213],
)  # fmt: skip


def test_playback_is_the_squeeze_test_run() -> None:
    """The frames are squeeze_test's own run (its model, its balanced servo targets): the
    last frame of a push is the pose an independent squeeze_test reports for that push,
    bit for bit, and the result is the same."""
    from planner.hand.squeeze import squeeze_test
    from planner.viewer.playback import run_squeeze
    from planner.viewer.session import HandPose

    mesh = load_mesh(BOX)
    joints, palm_pos, palm_wxyz = (np.array(v) for v in BOX_GRASP)
    result, frames = run_squeeze(mesh, HandPose(joints, palm_pos, palm_wxyz), "frictional")
    official = squeeze_test((mesh.vertices, mesh.faces), joints, palm_pos, palm_wxyz)
    assert official.squeeze.method == "balanced" and official.passed
    for name in ("+x", "-z"):
        last = [f for f in frames if f.phase == f"push {name}"][-1]
        pushed = official.direction(name)
        np.testing.assert_array_equal(last.object_pos, pushed.object_pos)
        np.testing.assert_array_equal(last.object_wxyz, pushed.object_wxyz)
    first = frames[0]  # the planned pose, the hand at the contact joints
    np.testing.assert_array_equal(first.joints, joints)
    settled = [f for f in frames if f.phase == "squeeze"][-1]
    assert settled.time_s == pytest.approx(official.config.settle_s)
    theirs = official.to_dict()
    for d in (result, theirs):
        d.pop("wall_time_s")
    assert result == theirs


def test_planar_mode_plans_and_plots() -> None:
    from planner.viewer import open_viewer

    app = open_viewer(ROOT / "objects" / "planar" / "triangle.json", ViewerOptions(port=0))
    try:
        assert app.planar is not None and app.gui.plot is not None
        assert app.start_plan()
        assert app.plan_thread is not None
        app.plan_thread.join(120)
        assert app.state is not None, app.gui.status.content
        g = app.state.grasps[0]
        np.testing.assert_allclose(g.points[:, 2], 0.0)
        assert g.quality >= g.lower_bound - 1e-12  # the theorem, as the planner reports it
        image = app.gui.plot.image
        assert image.ndim == 3 and image.shape[0] > 200 and image.std() > 20
        nodes = app.server.scene._handle_from_node_name
        assert "/contacts/points" in nodes
        assert f"{app.state.prototype_quality:.4f}" in app.gui.numbers.content
        # edge regions as strips on the prism: each contact lies in its own region
        from planner.viewer.planar import region_quads

        quads = region_quads(app.planar_ctx, 0.25)
        assert quads, "no planar region at 25% of Q_proto"
        for i, (v, _) in quads.items():
            assert isinstance(nodes[f"/regions/contact_{i}"], viser.MeshHandle)
            assert np.ptp(v[:, 2]) == pytest.approx(np.ptp(app.mesh.vertices[:, 2]))
            # the region-size objective puts contact i at the centre of one of its regions
            p = g.points[i, :2]
            a, b = v[0::4, :2], v[1::4, :2]
            t = np.clip(np.einsum("kj,kj->k", p - a, b - a) / np.sum((b - a) ** 2, 1), 0, 1)
            gap = np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1).min()
            assert gap <= 0.011 * np.ptp(app.mesh.vertices[:, 2])
    finally:
        app.stop()


def test_open_plan_file(tmp_path: Path) -> None:
    from planner.viewer import open_viewer

    path = tmp_path / "plan.json"
    path.write_text(json.dumps(_plan_dict()))
    app = open_viewer(path, ViewerOptions(port=0, prototype="power7"))
    try:
        assert app.prototype is not None and app.prototype.name == "barrel7"  # the plan's
        assert app.state is not None and app.state.grasps[0].links == ("palm", "f1_distal")
        assert "status ok" in app.gui.status.content
    finally:
        app.stop()
    path.write_text(json.dumps({"contacts": []}))
    with pytest.raises(ValueError, match="not a plan"):
        open_viewer(path, ViewerOptions(port=0))


INLINE_GEOMS = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.02 0 0  0 0.03 0  0 0 0.04"/>
  </asset>
  <worldbody>
    <geom name="cap" type="capsule" size="0.01 0.02"/>
    <geom name="cyl" type="cylinder" size="0.015 0.025"/>
    <geom name="ell" type="ellipsoid" size="0.01 0.02 0.03"/>
    <geom name="tet" type="mesh" mesh="tet"/>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize(
    ("name", "extent"),
    [
        ("cap", (0.02, 0.02, 0.06)),  # radius 0.01, half-length 0.02 plus the caps
        ("cyl", (0.03, 0.03, 0.05)),
        ("ell", (0.02, 0.04, 0.06)),
    ],
)
def test_geom_mesh_primitives(name: str, extent: tuple[float, float, float]) -> None:
    model = mujoco.MjModel.from_xml_string(INLINE_GEOMS)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    v, f = geom_mesh(model, g)
    np.testing.assert_allclose(v.max(0) - v.min(0), extent, atol=1e-9)
    assert f.max() < v.shape[0]


def test_geom_mesh_of_a_mesh_geom_is_the_compiled_mesh() -> None:
    model = mujoco.MjModel.from_xml_string(INLINE_GEOMS)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tet")
    v, f = geom_mesh(model, g)
    assert f.shape == (4, 3) and v.shape[0] == 4
    mid = model.geom_dataid[g]
    np.testing.assert_allclose(v, model.mesh_vert[model.mesh_vertadr[mid] :][:4])


def test_orientation_selector_redraws_contacts() -> None:
    """Top-k orientations from a real (coarse) search: choosing another one redraws
    its contacts, and the numbers follow the selection."""
    app = ViewerApp(load_mesh(BOX), ViewerOptions(port=0, prototype="barrel7"))
    try:
        from planner.viewer.session import run_plan

        state = run_plan(app.mesh, app.prototype, lambda *_: None, covering_deg=20, top_k=3)
        assert len(state.grasps) >= 2
        app._show_state(state)
        handles = app.server.scene._handle_from_node_name
        np.testing.assert_allclose(
            handles["/contacts/points"].points, state.grasps[0].points, atol=1e-6
        )
        app.gui.orientation.value = app.gui.orientation.options[1]
        assert app.gui.grasp_index() == 1
        np.testing.assert_allclose(
            handles["/contacts/points"].points, state.grasps[1].points, atol=1e-6
        )
        assert f"{state.grasps[1].lower_bound:.4f}" in app.gui.numbers.content
    finally:
        app.stop()


def test_cli_bad_input_is_exit_code_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from planner.cli import main as grasp

    assert grasp(["view", str(tmp_path / "missing.stl"), "--port", "0"]) == 2
    assert "grasp view:" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert grasp(["view", str(bad), "--port", "0"]) == 2


def test_open_plan_reads_a_current_plan_through_the_plan_dataclass(tmp_path: Path) -> None:
    """A plan as `grasp plan` writes it is read through `Plan.from_json` with no note; a
    hand-made or older file is still shown, with a note saying it is not a current plan
    and why (the field `Plan.from_json` refused)."""
    from test_plan_schema import full_plan

    from planner.viewer import open_viewer

    current = {**full_plan(), "object": {**full_plan()["object"], "path": str(BOX)}}
    current["prototype"] = "barrel7"
    path = tmp_path / "plan.json"
    for doc, noted in ((current, False), (_plan_dict(), True)):
        path.write_text(json.dumps(doc))
        app = open_viewer(path, ViewerOptions(port=0))
        try:
            assert app.state is not None
            notes = [n for n in app.state.notes if "not a current plan" in n]
            assert bool(notes) is noted, app.state.notes
            if noted:
                assert "(" in notes[0] and "\n" not in notes[0]
        finally:
            app.stop()
