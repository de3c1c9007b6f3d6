"""Real-mesh failure classes of issue 16: open, non-manifold, inconsistently wound,
degenerate and multi-part meshes are repaired into solids with the repair recorded;
large meshes are simplified in bounded memory; the time budget stops a plan with exit 3.

Oracles are analytic volumes (boxes: exact, since hole caps of planar holes are planar)
and, for the width, the closed form of boxes, prisms and spheres and the brute-force
facet-normal formula on small point sets.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from planner import budget
from planner.boundary import boundary_surface
from planner.budget import BudgetExceeded, Deadline
from planner.exceptions import InvalidInputError, MeshError
from planner.mesh import mesh_from_arrays
from planner.mesh.distance import hausdorff, point_triangle_distance
from planner.mesh.remesh import voxel_remesh
from planner.mesh.topology import edge_report
from planner.mesh.width import smallest_width

ROOT = Path(__file__).resolve().parents[1]
SIDE = (0.08, 0.06, 0.04)  # [m] box sides
BOX_VOLUME = float(np.prod(SIDE))


def fine_box(levels: int = 4, sides=SIDE, offset=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    """A box whose sides are subdivided ``levels`` times (4**levels triangles per pair)."""
    box = trimesh.creation.box(sides)
    v, f = np.asarray(box.vertices), np.asarray(box.faces)
    for _ in range(levels):
        v, f = trimesh.remesh.subdivide(v, f)
    return trimesh.Trimesh(v + np.asarray(offset), f, process=True)


def without_top(m: trimesh.Trimesh) -> np.ndarray:
    """Faces of ``m`` except those of its +z side (a hole of many edges)."""
    normals = m.face_normals
    return np.asarray(m.faces)[normals[:, 2] < 0.99]


def solid(v, f, **kw):
    return mesh_from_arrays(v, f, solid=True, **kw)


class TestRepairToSolid:
    def test_box_with_a_whole_side_missing(self):
        m = fine_box()
        f = without_top(m)
        assert edge_report(f)[0] > 32  # more boundary edges than the small-hole filler takes
        s = solid(m.vertices, f)
        assert s.watertight and s.volume == pytest.approx(BOX_VOLUME, rel=1e-9)
        assert s.solid is not None and s.solid.holes_filled == 1 and not s.solid.remeshed
        # The input surface lies on the solid; the cap is new (at most half the side away).
        assert s.solid.input_to_solid_m < 1e-9
        assert 0.0 < s.solid.solid_to_input_m <= 0.5 * max(SIDE[:2]) + 1e-9

    def test_open_cup_becomes_a_closed_bowl(self):
        sphere = trimesh.creation.icosphere(3, radius=0.04)
        lower = np.asarray(sphere.faces)[sphere.triangles_center[:, 2] < 0.0]
        s = solid(sphere.vertices, lower)
        hemisphere = 2.0 / 3.0 * np.pi * 0.04**3
        assert s.watertight and 0.85 * hemisphere < s.volume < 1.05 * hemisphere
        assert s.solid.holes_filled == 1
        assert s.solid.input_to_solid_m < 1e-9

    def test_two_boxes_sharing_an_edge(self):
        a = trimesh.creation.box((0.04, 0.04, 0.04))
        v = np.vstack([a.vertices, a.vertices + [0.04, 0.04, 0.0]])
        f = np.vstack([a.faces, a.faces + 8])
        v, inverse = np.unique(np.round(v, 12), axis=0, return_inverse=True)
        f = inverse.ravel()[f]
        assert edge_report(f)[1] > 0  # non-manifold: four faces on the shared edge
        s = solid(v, f)
        assert s.watertight and s.volume == pytest.approx(2 * 0.04**3, rel=1e-9)
        assert any("non-manifold" in step for step in s.solid.steps)
        assert s.solid.hausdorff_m == 0.0 and not s.solid.remeshed

    def test_inconsistent_winding_with_a_large_hole(self):
        m = fine_box()
        f = without_top(m).copy()
        flip = np.random.default_rng(3).random(len(f)) < 0.3
        f[flip] = f[flip][:, ::-1]
        s = solid(m.vertices, f)
        assert s.watertight and s.volume == pytest.approx(BOX_VOLUME, rel=1e-9)
        assert any("winding" in step for step in s.solid.steps)

    def test_degenerate_and_duplicate_faces(self):
        m = fine_box(1)
        v = np.vstack([m.vertices, [[0.0, 0.0, 0.0]]])
        extra = [[0, 0, 1], [len(v) - 1, len(v) - 1, len(v) - 1], *m.faces[:5]]
        s = solid(v, np.vstack([m.faces, extra]))
        assert s.watertight and s.volume == pytest.approx(BOX_VOLUME, rel=1e-9)
        assert np.all(s.face_areas > 0) and np.allclose(np.linalg.norm(s.face_normals, axis=1), 1)

    def test_disjoint_parts_one_open(self):
        a = fine_box()
        b = fine_box(offset=(0.2, 0.0, 0.0))
        v = np.vstack([a.vertices, b.vertices])
        f = np.vstack([a.faces, without_top(b) + len(a.vertices)])
        s = solid(v, f)
        assert s.watertight and s.volume == pytest.approx(2 * BOX_VOLUME, rel=1e-9)
        # The centre of mass of the two equal boxes is midway.
        assert np.allclose(s.com_in_file, [0.1, 0.0, 0.0], atol=1e-9)

    def test_disjoint_spheres_one_with_a_cap_cut_off(self):
        radii, spheres = (0.01, 0.015, 0.02), []
        for i, r in enumerate(radii):
            s = trimesh.creation.icosphere(3, radius=r)
            s.apply_translation([0.06 * i, 0.0, 0.0])
            spheres.append(s)
        cut = spheres[2]
        keep = cut.triangles_center[:, 2] < 0.5 * radii[2]  # a cap of many edges removed
        v = np.vstack([s.vertices for s in spheres])
        offsets = np.cumsum([0] + [len(s.vertices) for s in spheres[:-1]])
        f = np.vstack([spheres[0].faces, spheres[1].faces + offsets[1],
                       cut.faces[keep] + offsets[2]])  # fmt: skip
        s = solid(v, f)
        closed = spheres[0].volume + spheres[1].volume
        # The cut sphere gets a flat cap: a sphere less a segment of height about r / 2.
        h = 0.5 * radii[2]
        segment = np.pi * h * h * (3 * radii[2] - h) / 3
        expected = closed + cut.volume - segment
        assert s.watertight and s.volume == pytest.approx(expected, rel=0.03)
        assert s.solid.holes_filled == 1 and not s.solid.remeshed

    def test_holes_meeting_at_a_vertex_are_filled(self):
        m = fine_box(2)
        f = np.asarray(m.faces)
        # Two faces that share only a vertex: their holes touch there (a bow tie); the
        # walk around both is split into two loops, each closed by its own cap.
        corner = f[0, 0]
        touching = [i for i in np.flatnonzero(np.any(f == corner, axis=1)) if i != 0]
        other = next(i for i in touching if len(set(f[i]) & set(f[0])) == 1)
        s = solid(m.vertices, np.delete(f, [0, other], axis=0))
        assert s.watertight and not s.solid.remeshed and s.solid.holes_filled == 2
        assert s.volume == pytest.approx(BOX_VOLUME, rel=1e-9)

    def test_watertight_remesh_of_an_open_box(self):
        m = fine_box(2)
        f = without_top(m)
        v, faces, pitch = voxel_remesh(m.vertices, f)
        assert edge_report(faces) == (0, 0, 0)
        assert 0 < pitch <= max(SIDE) / 60
        # Closed by the remesh: about the box (the open side wider than a pitch).
        remeshed = trimesh.Trimesh(v, faces, process=False)
        assert remeshed.volume == pytest.approx(BOX_VOLUME, rel=0.05)
        assert hausdorff(m.vertices, f, v, faces).a_to_b < 1.5 * pitch

    def test_a_mesh_needing_the_remesh_records_it(self):
        # A Moebius band glued into a box: not orientable, so no winding fix closes it.
        box = fine_box(2)
        n = 24
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        centre = np.stack([0.02 * np.cos(t), 0.02 * np.sin(t), 0 * t], axis=1)
        half = t / 2
        width = 0.005 * np.stack([np.cos(half) * np.cos(t), np.cos(half) * np.sin(t),
                                  np.sin(half)], axis=1)  # fmt: skip
        ring = np.vstack([centre + width, centre - width])
        faces = []
        for i in range(n):
            j = (i + 1) % n
            a, b = i, n + i
            c, d = (j, n + j) if j else (n + j, j)  # the half twist joins the ends crossed
            faces += [[a, b, c], [b, d, c]]
        v = np.vstack([box.vertices, ring])
        f = np.vstack([box.faces, np.asarray(faces) + len(box.vertices)])
        s = solid(v, f)
        assert s.watertight and s.solid.remeshed and s.solid.remesh_pitch_m > 0
        assert s.volume == pytest.approx(BOX_VOLUME, rel=0.1)
        assert s.solid.input_to_solid_m < 2.0 * s.solid.remesh_pitch_m

    def test_large_mesh_is_simplified_to_the_budget(self):
        sphere = trimesh.creation.icosphere(5, radius=0.04)  # 20,480 faces
        s = solid(sphere.vertices, sphere.faces, face_budget=5000)
        assert s.watertight and s.n_faces <= 5000 and s.solid.simplified
        assert s.solid.input_faces == 20480 and s.solid.faces == s.n_faces
        assert s.volume == pytest.approx(sphere.volume, rel=5e-3)
        assert 0.0 < s.solid.hausdorff_m < 5e-4  # [m]

    def test_one_open_triangle_has_no_volume(self):
        with pytest.raises(MeshError, match="encloses no volume"):
            solid([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], [[0, 1, 2]])

    def test_a_flat_open_sheet_has_no_volume(self):
        grid = trimesh.creation.box((0.05, 0.05, 0.05))
        bottom = np.asarray(grid.faces)[grid.face_normals[:, 2] < -0.99]
        with pytest.raises(MeshError, match="encloses no volume"):
            solid(grid.vertices, bottom)


class TestBoundaryOfDegenerateMeshes:
    def test_a_folded_sheet_gives_finite_normals(self):
        # Two faces folded onto each other: their shared edges have opposite normals,
        # whose arc has no midway normal (issue 16: "normals has NaN entries").
        v = [[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]]
        m = mesh_from_arrays(v, [[0, 1, 2], [0, 2, 1]])
        surface = boundary_surface(m, torque_scale=20.0)
        assert len(surface) > 0
        assert np.all(np.isfinite(surface.normals)) and np.all(np.isfinite(surface.wrenches))


class TestDistance:
    def test_point_triangle_distance_closed_forms(self):
        tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]] * 4)
        p = np.array([[0.2, 0.2, 0.5], [2.0, 0, 0], [-1.0, -1, 0], [0.5, 0.5, -1]])
        d = point_triangle_distance(p, tri)
        assert d == pytest.approx([0.5, 1.0, np.sqrt(2), 1.0])

    def test_hausdorff_of_offset_boxes(self):
        a = fine_box(2)
        b = fine_box(2, offset=(0.003, 0.0, 0.0))
        h = hausdorff(a.vertices, a.faces, b.vertices, b.faces)
        assert h.distance == pytest.approx(0.003, abs=2e-4)


class TestSmallestWidth:
    def test_box(self):
        assert smallest_width(trimesh.creation.box((0.1, 0.07, 0.03)).vertices) == pytest.approx(
            0.03, abs=1e-12
        )

    def test_cylinder_is_the_polygon_width(self):
        n, r = 64, 0.03
        c = trimesh.creation.cylinder(radius=r, height=0.2, sections=n)
        assert smallest_width(c.vertices) == pytest.approx(2 * r * np.cos(np.pi / n), rel=1e-9)

    def test_fine_icosphere_in_bounded_memory(self):
        # 81,920 faces: the vertices x facets array of the old formula was 27 GB.
        s = trimesh.creation.icosphere(6, radius=0.05)
        assert 0.0999 < smallest_width(s.vertices) <= 0.1

    @pytest.mark.parametrize("seed", range(4))
    def test_matches_the_brute_force_formula(self, seed):
        p = np.random.default_rng(seed).standard_normal((300, 3)) * [1.0, 2.0, 0.5]
        hull = ConvexHull(p)
        extent = p[hull.vertices] @ hull.equations[:, :3].T
        brute = float(np.min(extent.max(axis=0) - extent.min(axis=0)))
        assert smallest_width(p) == pytest.approx(brute, rel=1e-12)

    def test_flat_is_zero(self):
        assert smallest_width(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])) == 0.0


class TestBudget:
    def test_deadline_values(self):
        with pytest.raises(InvalidInputError):
            Deadline.after(0)
        with pytest.raises(InvalidInputError):
            Deadline.after(float("nan"))
        d = Deadline(1e-9, 0.0, os.getpid())
        with pytest.raises(BudgetExceeded, match="'search'"):
            d.check("search")
        Deadline(1e-9, 0.0, os.getpid() + 1).check("search")  # another process: no raise
        Deadline.after(float("inf")).check("search")

    def test_the_search_stops_in_its_loop(self):
        from planner.grasp_prototype import load_prototype
        from planner.synthesis import synthesize_contacts

        m = mesh_from_arrays(trimesh.creation.box((0.06, 0.05, 0.04)).vertices,
                             trimesh.creation.box((0.06, 0.05, 0.04)).faces)  # fmt: skip
        with budget.active(Deadline(1e-9, 0.0, os.getpid())):
            with pytest.raises(BudgetExceeded) as info:
                synthesize_contacts(m, load_prototype("precision3"), covering_deg=40.0)
        assert info.value.stage == "search"

    def test_grasp_plan_stops_with_exit_3_naming_the_stage(self, tmp_path, capsys):
        from planner.plan import main

        out = tmp_path / "plan.json"
        code = main([str(ROOT / "objects" / "box.stl"), "--budget", "1e-6", "--out", str(out),
                     "--quiet"])  # fmt: skip
        assert code == 3
        plan = json.loads(out.read_text())
        assert plan["status"] == "no_grasp" and plan["budget"]["ran_out_in"] == "load"
        assert "time budget" in plan["reasons"][0]
        assert main([str(ROOT / "objects" / "box.stl"), "--budget", "0", "--quiet"]) == 2

    def test_one_open_triangle_is_one_message(self, tmp_path, capsys):
        from planner.plan import main

        path = tmp_path / "triangle.stl"
        trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], [[0, 1, 2]]).export(path)
        assert main([str(path), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "encloses no volume" in err and "not closed" not in err


def test_a_300k_face_mesh_plans_in_bounded_memory(tmp_path):
    """The suite's one large-mesh check: a 327,680-face sphere, a ``grasp plan`` process
    with a short budget: exit 0 or 3 and a peak memory (``ru_maxrss``) under 2 GB."""
    path = tmp_path / "sphere.ply"
    trimesh.creation.icosphere(7, radius=0.035).export(path)
    out = tmp_path / "plan.json"
    cmd = [sys.executable, "-m", "planner.cli", "plan", str(path), "--out", str(out),
           "--prototype", "precision3", "--budget", "10", "--quiet"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    assert proc.stderr is not None
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert os.waitstatus_to_exitcode(status) in (0, 3), err
    assert usage.ru_maxrss * 1024 < 2 * 1024**3
    plan = json.loads(out.read_text())
    assert "Traceback" not in err
    if "repair" in plan["object"]:
        assert plan["object"]["repair"]["input_faces"] == 327680
