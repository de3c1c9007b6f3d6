"""Tests of planner.mesh: loading, validation, repair, mass properties, sharp features.

Every expected number is a closed form (box, tetrahedron, L-prism, regular-polygon
prism, polygonal torus, ellipsoid), never the code's own output. Every bad mesh is
generated here and must give a MeshError (or InvalidInputError) naming the problem,
or a documented repair, never another exception.
"""

from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from planner.exceptions import InvalidInputError, MeshError, PlannerError
from planner.mesh import (
    MAX_HOLE_EDGES,
    face_adjacency,
    load_mesh,
    mesh_from_arrays,
    sharp_edges,
    sharp_vertices,
)

# ----------------------------------------------------------------------- test meshes


def box_arrays(size=(0.1, 0.06, 0.04), centre=(0.0, 0.0, 0.0)):
    """A box as 8 vertices and 12 outward (counter-clockwise) triangles, by hand."""
    h = 0.5 * np.asarray(size)
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    v = signs * h + np.asarray(centre)
    # vertex index = 4*(x>0) + 2*(y>0) + (z>0)
    quads = [
        (0, 1, 3, 2),  # x-
        (4, 6, 7, 5),  # x+
        (0, 4, 5, 1),  # y-
        (2, 3, 7, 6),  # y+
        (0, 2, 6, 4),  # z-
        (1, 5, 7, 3),  # z+
    ]
    f = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    return v, f


def prism_arrays(polygon, height, centre=(0.0, 0.0, 0.0)):
    """Right prism over a counter-clockwise polygon (fan-triangulated from vertex 0)."""
    p = np.asarray(polygon, float)
    n = len(p)
    bottom = np.column_stack([p, np.zeros(n)])
    top = np.column_stack([p, np.full(n, height)])
    v = np.vstack([bottom, top]) + np.asarray(centre)
    faces = []
    for i in range(1, n - 1):
        faces.append((0, i + 1, i))  # bottom, seen from below
        faces.append((n, n + i, n + i + 1))
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i)]
    return v, np.array(faces, dtype=np.int64)


def regular_prism_arrays(radius, height, n, centre=(0.0, 0.0, 0.0)):
    """Regular n-gon prism (a faceted circular cylinder), z from 0 to height."""
    t = 2 * np.pi * np.arange(n) / n
    return prism_arrays(np.column_stack([radius * np.cos(t), radius * np.sin(t)]), height, centre)


def torus_arrays(big_r, small_r, n, m, centre=(0.0, 0.0, 0.0)):
    """Polygonal torus: n sections around z, each a regular m-gon of circumradius small_r."""
    u = 2 * np.pi * np.arange(n) / n
    w = 2 * np.pi * np.arange(m) / m
    uu, ww = np.meshgrid(u, w, indexing="ij")
    rho = big_r + small_r * np.cos(ww)
    v = np.stack([rho * np.cos(uu), rho * np.sin(uu), small_r * np.sin(ww)], -1).reshape(-1, 3)
    idx = np.arange(n * m).reshape(n, m)
    a, b = idx, np.roll(idx, -1, axis=0)
    c, d = np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)
    f = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    return v + np.asarray(centre), f


L_POLYGON = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]  # reflex vertex at (1, 1)


def l_prism_arrays(unit=0.03, height=0.02):
    """L-shaped prism: three unit squares, fan-triangulated from the reflex vertex."""
    p = np.asarray(L_POLYGON, float) * unit
    p = np.roll(p, -3, axis=0)  # start the fan at the reflex vertex (1, 1)
    return prism_arrays(p, height)


def signed_volume(v, f):
    """Independent oracle of a closed mesh's volume (tetrahedra from the origin)."""
    t = v[f]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6)


BOX = (0.1, 0.06, 0.04)
BOX_VOLUME = 0.1 * 0.06 * 0.04


# ------------------------------------------------------------------- mass properties


class TestMassProperties:
    def test_box_off_origin_comes_back_centred(self):
        t = np.array([0.3, -0.2, 0.45])
        m = mesh_from_arrays(*box_arrays(BOX, t))
        assert m.watertight
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)
        np.testing.assert_allclose(m.com_in_file, t, atol=1e-12)
        np.testing.assert_allclose(m.vertices.min(axis=0), -0.5 * np.asarray(BOX), atol=1e-12)
        np.testing.assert_allclose(m.vertices.max(axis=0), 0.5 * np.asarray(BOX), atol=1e-12)
        assert m.repairs == () and m.warnings == ()
        assert m.max_radius == pytest.approx(0.5 * np.linalg.norm(BOX), rel=1e-12)
        assert m.area == pytest.approx(2 * (0.1 * 0.06 + 0.06 * 0.04 + 0.04 * 0.1), rel=1e-12)

    def test_normals_are_unit_and_outward(self):
        m = mesh_from_arrays(*box_arrays(BOX))
        np.testing.assert_allclose(np.linalg.norm(m.face_normals, axis=1), 1.0, atol=1e-12)
        # for a box centred at its COM each face's centroid is on the side its normal faces
        assert np.all(np.einsum("ij,ij->i", m.face_normals, m.face_centroids) > 0)
        np.testing.assert_allclose(m.face_areas.sum(), m.area)

    def test_tetrahedron_volume_and_centroid(self):
        v = np.array([[0.01, 0.02, 0.0], [0.09, 0.0, 0.01], [0.02, 0.07, 0.0], [0.03, 0.03, 0.06]])
        f = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
        expected = abs(np.linalg.det(v[1:] - v[0])) / 6
        m = mesh_from_arrays(v, f)
        assert m.volume == pytest.approx(expected, rel=1e-12)
        np.testing.assert_allclose(m.com_in_file, v.mean(axis=0), atol=1e-12)

    def test_l_prism_centroid_is_the_mean_of_its_three_squares(self):
        unit, height = 0.03, 0.02
        m = mesh_from_arrays(*l_prism_arrays(unit, height))
        assert m.volume == pytest.approx(3 * unit * unit * height, rel=1e-12)
        expected = np.array([2.5 / 3 * unit, 2.5 / 3 * unit, 0.5 * height])
        np.testing.assert_allclose(m.com_in_file, expected, atol=1e-12)

    def test_cylinder_volume_is_the_polygon_prism_closed_form(self):
        r, h, n, c = 0.03, 0.12, 64, np.array([0.1, 0.2, -0.05])
        m = mesh_from_arrays(*regular_prism_arrays(r, h, n, c))
        polygon_area = 0.5 * n * r * r * np.sin(2 * np.pi / n)
        assert m.volume == pytest.approx(polygon_area * h, rel=1e-12)
        assert m.volume == pytest.approx(np.pi * r * r * h, rel=2e-3)
        np.testing.assert_allclose(m.com_in_file, c + [0, 0, h / 2], atol=1e-12)

    def test_torus_volume_is_the_polygonal_pappus_closed_form(self):
        big_r, small_r, n, m_sec = 0.04, 0.015, 48, 24
        c = np.array([-0.02, 0.05, 0.01])
        m = mesh_from_arrays(*torus_arrays(big_r, small_r, n, m_sec, c))
        # a wedge between two sections has volume sin(2 pi / n) * area * centroid radius
        section = 0.5 * m_sec * small_r**2 * np.sin(2 * np.pi / m_sec)
        assert m.volume == pytest.approx(n * np.sin(2 * np.pi / n) * section * big_r, rel=1e-10)
        assert m.volume == pytest.approx(2 * np.pi**2 * big_r * small_r**2, rel=2e-2)
        np.testing.assert_allclose(m.com_in_file, c, atol=1e-12)

    def test_ellipsoid_volume_and_centre(self):
        axes, c = np.array([0.06, 0.04, 0.03]), np.array([0.5, 0.0, -0.25])
        sphere = trimesh.creation.icosphere(subdivisions=4)
        m = mesh_from_arrays(np.asarray(sphere.vertices) * axes + c, sphere.faces)
        exact = 4 / 3 * np.pi * axes.prod()
        assert 0.995 * exact < m.volume < exact  # inscribed polyhedron: slightly smaller
        np.testing.assert_allclose(m.com_in_file, c, atol=1e-10)

    def test_value_semantics(self):
        a = mesh_from_arrays(*box_arrays(BOX))
        b = mesh_from_arrays(*box_arrays(BOX))
        v, f = box_arrays(BOX)
        v[0, 0] -= 1e-3
        c = mesh_from_arrays(v, f)
        assert a.sha256 == b.sha256 and len(a.sha256) == 64
        assert c.sha256 != a.sha256
        with pytest.raises(dataclasses.FrozenInstanceError):
            a.scale = 2.0  # type: ignore[misc]
        with pytest.raises(ValueError):
            a.vertices[0, 0] = 1.0
        tm = a.to_trimesh()
        assert tm.volume == pytest.approx(BOX_VOLUME, rel=1e-12)


# ------------------------------------------------------------------------ bad meshes


class TestBadArrays:
    @pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
    def test_non_finite_vertex_is_an_error(self, bad):
        v, f = box_arrays(BOX)
        v[3, 1] = bad
        with pytest.raises(MeshError, match=r"NaN or infinite.*vertex 3"):
            mesh_from_arrays(v, f, name="nanbox")

    def test_unused_nan_vertex_is_removed(self):
        v, f = box_arrays(BOX)
        m = mesh_from_arrays(np.vstack([v, [np.nan, 0, 0]]), f)
        assert any("unreferenced" in r and "NaN" in r for r in m.repairs)
        assert len(m.vertices) == 8 and m.volume == pytest.approx(BOX_VOLUME)

    @pytest.mark.parametrize(
        "vertices, faces",
        [(np.zeros((0, 3)), np.zeros((0, 3), int)), (np.eye(3), np.zeros((0, 3), int)), ([], [])],
    )
    def test_empty_is_an_error(self, vertices, faces):
        with pytest.raises(MeshError, match="empty"):
            mesh_from_arrays(vertices, faces, name="nothing")

    def test_all_degenerate_is_an_error(self):
        collinear = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.03, 0, 0]], float)
        with pytest.raises(MeshError, match="degenerate"):
            mesh_from_arrays(collinear, [[0, 1, 2], [1, 2, 3], [0, 0, 1]])
        with pytest.raises(MeshError, match="degenerate"):
            mesh_from_arrays(np.zeros((3, 3)), [[0, 1, 2]])

    @pytest.mark.parametrize(
        "vertices, faces, message",
        [
            (np.zeros((4, 2)), [[0, 1, 2]], r"shape \(V, 3\)"),
            (np.eye(4, 3), [[0, 1, 2, 3]], r"shape \(F, 3\)"),
            (np.eye(3), [[0, 1, 3]], r"indices must be in \[0, 2\]"),
            (np.eye(3), [[0, 1, -1]], "indices must be in"),
            (np.eye(3), [[0.0, 1.5, 2.0]], "integers"),
            ([["a", "b", "c"]], [[0, 0, 0]], "numeric"),
        ],
    )
    def test_malformed_arrays(self, vertices, faces, message):
        with pytest.raises(MeshError, match=message):
            mesh_from_arrays(vertices, faces)

    def test_degenerate_faces_are_dropped(self):
        v, f = box_arrays(BOX)
        v = np.vstack([v, 0.5 * (v[0] + v[1])])  # a point on edge 0-1
        bad = [[0, 0, 1], [2, 2, 2], [0, 1, 8]]  # repeated index; all same; zero area
        m = mesh_from_arrays(v, np.vstack([f, bad]))
        assert any("3 degenerate faces" in r for r in m.repairs)
        assert m.watertight and m.n_faces == 12
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)

    def test_duplicate_vertices_are_merged(self):
        v, f = box_arrays(BOX)
        soup = v[f].reshape(-1, 3)  # like STL: every triangle has its own three vertices
        m = mesh_from_arrays(soup, np.arange(36).reshape(12, 3))
        assert any("merged 28 duplicate vertices" in r for r in m.repairs)
        assert len(m.vertices) == 8 and m.watertight
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)

    def test_nearly_coincident_vertices_are_merged(self):
        v, f = box_arrays(BOX)
        soup = v[f].reshape(-1, 3) + np.random.default_rng(0).uniform(-1e-12, 1e-12, (36, 3))
        m = mesh_from_arrays(soup, np.arange(36).reshape(12, 3))
        assert len(m.vertices) == 8 and m.watertight

    def test_duplicate_faces_are_dropped(self):
        v, f = box_arrays(BOX)
        m = mesh_from_arrays(v, np.vstack([f, f[:2], f[3:4, ::-1]]))
        assert any("3 duplicate faces" in r for r in m.repairs)
        assert m.watertight and m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)

    @pytest.mark.parametrize("drop", [[5], [4, 5]])  # a triangular hole, a quad hole
    def test_small_hole_is_filled(self, drop):
        v, f = box_arrays(BOX, (0.2, 0.0, 0.0))
        m = mesh_from_arrays(v, np.delete(f, drop, axis=0))
        assert any("filled 1 small hole" in r for r in m.repairs)
        assert m.watertight
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)
        np.testing.assert_allclose(m.com_in_file, [0.2, 0, 0], atol=1e-12)

    def test_open_mesh_uses_the_surface_centroid(self):
        # A faceted cup: one cap and the side, open top with more edges than are filled.
        n, r, h = 2 * MAX_HOLE_EDGES, 0.03, 0.1
        v, f = regular_prism_arrays(r, h, n)
        top = np.all(v[f][:, :, 2] == h, axis=1)
        m = mesh_from_arrays(v, f[~top], name="cup")
        assert not m.watertight and m.volume is None
        assert any("not watertight" in w and "surface centroid" in w for w in m.warnings)
        side = n * 2 * r * np.sin(np.pi / n) * h
        cap = 0.5 * n * r * r * np.sin(2 * np.pi / n)
        np.testing.assert_allclose(m.com_in_file, [0, 0, side * h / 2 / (side + cap)], atol=1e-12)

    def test_inverted_normals_are_flipped(self):
        v, f = box_arrays(BOX)
        m = mesh_from_arrays(v, f[:, ::-1])
        assert any("inverted all faces" in r for r in m.repairs)
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)
        assert np.all(np.einsum("ij,ij->i", m.face_normals, m.face_centroids) > 0)
        assert signed_volume(m.vertices, m.faces) == pytest.approx(BOX_VOLUME, rel=1e-12)

    def test_inconsistent_winding_is_fixed(self):
        v, f = box_arrays(BOX)
        f = f.copy()
        f[[1, 6, 7]] = f[[1, 6, 7], ::-1]
        m = mesh_from_arrays(v, f)
        assert any("winding" in r for r in m.repairs)
        assert m.watertight and m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)

    def test_one_inverted_part_of_two(self):
        v1, f1 = box_arrays(BOX, (-0.2, 0, 0))
        v2, f2 = box_arrays((0.02, 0.02, 0.02), (0.2, 0, 0))
        m = mesh_from_arrays(np.vstack([v1, v2]), np.vstack([f1, f2[:, ::-1] + 8]))
        assert any("inverted 1 of 2 parts" in r for r in m.repairs)
        assert any("2 disconnected parts" in w for w in m.warnings)
        assert m.volume == pytest.approx(BOX_VOLUME + 0.02**3, rel=1e-12)

    def test_random_mis_winding_of_a_fine_mesh(self):
        s = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
        f = np.asarray(s.faces).copy()
        flip = np.random.default_rng(3).random(len(f)) < 0.3
        f[flip] = f[flip][:, ::-1]
        m = mesh_from_arrays(s.vertices, f)
        assert m.watertight
        assert signed_volume(m.vertices, m.faces) == pytest.approx(abs(s.volume), rel=1e-12)

    def test_non_manifold_edge_is_reported_not_raised(self):
        v, f = box_arrays(BOX)
        fin = np.vstack([v, [0.0, 0.2, 0.0]])  # a flap hanging off box edge 0-1
        m = mesh_from_arrays(fin, np.vstack([f, [[0, 1, 8]]]))
        assert not m.watertight and m.volume is None
        assert any("non-manifold" in w for w in m.warnings)

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(
        st.integers(1, 12).flatmap(
            lambda n: st.tuples(
                st.lists(
                    st.tuples(*[st.sampled_from([0.0, 0.01, -0.02, 0.03, np.nan, 1e3])] * 3),
                    min_size=n,
                    max_size=n,
                ),
                st.lists(st.tuples(*[st.integers(-1, n)] * 3), min_size=0, max_size=16),
            )
        )
    )
    def test_any_input_gives_a_mesh_or_a_mesh_error(self, data):
        vertices, faces = data
        try:
            m = mesh_from_arrays(vertices, faces if faces else np.zeros((0, 3), int))
        except MeshError as exc:
            assert str(exc).startswith("mesh: ")
        else:
            assert np.all(np.isfinite(m.vertices)) and np.all(m.face_areas > 0)
            np.testing.assert_allclose(np.linalg.norm(m.face_normals, axis=1), 1.0)
            assert (m.volume is None) == (not m.watertight)


class TestUnits:
    def test_millimetres_warn_and_scale_fixes_it(self, caplog):
        v, f = box_arrays((100.0, 60.0, 40.0), (10.0, 0.0, 0.0))
        with caplog.at_level(logging.WARNING, logger="planner.mesh"):
            raw = mesh_from_arrays(v, f, name="mm_box")
        assert any("millimetres" in w and "scale=0.001" in w for w in raw.warnings)
        assert any(
            "mm_box" in r.getMessage() and "millimetres" in r.getMessage() for r in caplog.records
        )
        m = mesh_from_arrays(v, f, scale=0.001)
        assert m.warnings == () and m.scale == 0.001
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-12)
        np.testing.assert_allclose(m.com_in_file, [0.01, 0, 0], atol=1e-12)

    @pytest.mark.parametrize("scale", [0.0, -1.0, np.nan, np.inf, "abc"])
    def test_bad_scale(self, scale):
        with pytest.raises(InvalidInputError, match="scale"):
            mesh_from_arrays(*box_arrays(BOX), scale=scale)


# ------------------------------------------------------------------------------- files


FORMATS = ["stl", "obj", "ply", "glb", "off"]


class TestFiles:
    @pytest.mark.parametrize("fmt", FORMATS)
    def test_round_trip(self, tmp_path, fmt):
        t = np.array([0.05, -0.03, 0.2])
        v, f = box_arrays(BOX, t)
        path = tmp_path / f"box.{fmt}"
        trimesh.Trimesh(v, f, process=False).export(path)
        m = load_mesh(path)
        assert m.path == str(path)
        assert m.watertight and m.warnings == ()
        assert m.n_faces == 12 and len(m.vertices) == 8
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-6)  # float32 in STL and GLB
        np.testing.assert_allclose(m.com_in_file, t, atol=1e-7)

    def test_scale_from_file(self, tmp_path):
        path = tmp_path / "mm.stl"
        trimesh.Trimesh(*box_arrays((100.0, 60.0, 40.0)), process=False).export(path)
        assert any("millimetres" in w for w in load_mesh(path).warnings)
        m = load_mesh(path, scale=0.001)
        assert m.volume == pytest.approx(BOX_VOLUME, rel=1e-6) and m.warnings == ()

    def test_missing_file(self, tmp_path):
        with pytest.raises(MeshError, match=r"nope\.stl: no such file"):
            load_mesh(tmp_path / "nope.stl")

    def test_directory(self, tmp_path):
        with pytest.raises(MeshError, match="not a regular file"):
            load_mesh(tmp_path)

    def test_unknown_format(self, tmp_path):
        path = tmp_path / "box.xyz"
        path.write_text("0 0 0\n")
        with pytest.raises(MeshError, match=r"box\.xyz: unknown mesh format '\.xyz'.*\.stl"):
            load_mesh(path)

    @pytest.mark.parametrize("fmt", FORMATS)
    def test_garbage_file(self, tmp_path, fmt):
        path = tmp_path / f"garbage.{fmt}"
        path.write_bytes(np.random.default_rng(1).bytes(600))
        with pytest.raises(MeshError, match=rf"garbage\.{fmt}"):
            load_mesh(path)

    @pytest.mark.parametrize("fmt", FORMATS)
    def test_empty_file(self, tmp_path, fmt):
        path = tmp_path / f"empty.{fmt}"
        path.write_bytes(b"")
        with pytest.raises(MeshError, match=rf"empty\.{fmt}"):
            load_mesh(path)

    def test_text_garbage_obj(self, tmp_path):
        path = tmp_path / "words.obj"
        path.write_text("this is not\na mesh at all\n")
        with pytest.raises(MeshError, match="no triangles"):
            load_mesh(path)

    def test_nan_in_a_file(self, tmp_path):
        v, f = box_arrays(BOX)
        v[2] = np.nan
        path = tmp_path / "nan.stl"
        trimesh.Trimesh(v, f, process=False).export(path)
        with pytest.raises(MeshError, match=r"nan\.stl: .*NaN"):
            load_mesh(path)

    def test_scene_with_two_meshes(self, tmp_path):
        a = trimesh.Trimesh(*box_arrays(BOX, (-0.1, 0, 0)), process=False)
        b = trimesh.Trimesh(*box_arrays(BOX, (0.1, 0, 0)), process=False)
        path = tmp_path / "two.glb"
        trimesh.Scene([a, b]).export(path)
        m = load_mesh(path)
        assert m.volume == pytest.approx(2 * BOX_VOLUME, rel=1e-6)
        np.testing.assert_allclose(m.com_in_file, 0.0, atol=1e-7)
        assert any("2 disconnected parts" in w for w in m.warnings)

    def test_errors_are_planner_errors(self):
        # The CLI catches PlannerError; MeshError must be one (and a ValueError).
        assert issubclass(MeshError, PlannerError) and issubclass(MeshError, ValueError)

    def test_str_and_pathlike(self, tmp_path):
        path = tmp_path / "box.stl"
        trimesh.Trimesh(*box_arrays(BOX), process=False).export(path)
        assert load_mesh(str(path)).sha256 == load_mesh(Path(path)).sha256


# ---------------------------------------------------------------------- sharp features


class TestSharpFeatures:
    def test_box_has_12_sharp_edges_with_the_right_normals(self):
        m = mesh_from_arrays(*box_arrays(BOX))
        e = sharp_edges(m)
        assert len(e) == 12
        lengths = np.linalg.norm(e.endpoints[:, 1] - e.endpoints[:, 0], axis=1)
        np.testing.assert_allclose(np.sort(lengths), np.repeat(np.sort(BOX), 4), atol=1e-12)
        np.testing.assert_allclose(e.angles, np.pi / 2, atol=1e-12)
        half = 0.5 * np.asarray(BOX)
        for (a, b), (n0, n1) in zip(e.endpoints, e.normals, strict=True):
            for n in (n0, n1):  # an axis direction, and the edge lies on that face
                assert np.isclose(np.abs(n).max(), 1.0) and np.isclose(np.abs(n).sum(), 1.0)
                k = int(np.argmax(np.abs(n)))
                assert a[k] == pytest.approx(n[k] * half[k]) and b[k] == pytest.approx(
                    n[k] * half[k]
                )
            assert abs(n0 @ n1) < 1e-12
            d = np.cross(n0, n1)  # documented: b - a is along n0 x n1
            assert np.allclose(np.cross(b - a, d), 0) and (b - a) @ d > 0

    def test_box_has_8_sharp_vertices(self):
        m = mesh_from_arrays(*box_arrays(BOX))
        sv = sharp_vertices(m)
        assert len(sv) == 8
        np.testing.assert_allclose(np.abs(sv.positions), np.tile(0.5 * np.asarray(BOX), (8, 1)))
        np.testing.assert_array_equal(sv.counts, 3)
        np.testing.assert_allclose(sv.solid_angles, np.pi / 2, atol=1e-12)
        for i in range(8):
            n = sv.cone(i)
            np.testing.assert_allclose(n @ n.T, np.eye(3), atol=1e-12)
            assert np.cross(n[0], n[1]) @ n[2] > 0  # counter-clockwise seen from outside
            np.testing.assert_allclose(np.sign(n.sum(axis=0)), np.sign(sv.positions[i]))

    def test_subdivided_box_keeps_8_corners_and_splits_edges(self):
        tm = trimesh.Trimesh(*box_arrays(BOX), process=False)
        for _ in range(2):
            tm = tm.subdivide()  # each level halves every edge
        m = mesh_from_arrays(tm.vertices, tm.faces)
        assert len(sharp_vertices(m)) == 8
        assert len(sharp_edges(m)) == 12 * 4

    def test_threshold(self):
        m = mesh_from_arrays(*box_arrays(BOX))
        assert len(sharp_edges(m, angle_deg=89.0)) == 12
        assert len(sharp_edges(m, angle_deg=91.0)) == 0
        # a box corner's cone is pi/2 sr, that of a circular cone of apex angle 82.8 deg:
        # 2 pi (1 - cos(41.4 deg)) = pi/2
        assert len(sharp_vertices(m, angle_deg=80.0)) == 8  # 2 pi (1 - cos 40) = 1.47 sr
        assert len(sharp_vertices(m, angle_deg=85.0)) == 0  # 2 pi (1 - cos 42.5) = 1.65 sr
        with pytest.raises(InvalidInputError):
            sharp_edges(m, angle_deg=-1.0)
        with pytest.raises(InvalidInputError):
            sharp_vertices(m, angle_deg=float("nan"))

    def test_concave_edge_and_its_vertices_are_excluded(self):
        unit, height = 0.03, 0.02
        m = mesh_from_arrays(*l_prism_arrays(unit, height))
        e = sharp_edges(m)
        assert len(e) == 17  # 6 top + 6 bottom + 5 convex vertical edges
        reflex = np.array([unit, unit]) - m.com_in_file[:2]
        mid = e.endpoints.mean(axis=1)
        assert not np.any(np.linalg.norm(mid[:, :2] - reflex, axis=1) < 1e-9)
        sv = sharp_vertices(m)
        assert len(sv) == 10
        assert not np.any(np.linalg.norm(sv.positions[:, :2] - reflex, axis=1) < 1e-9)
        adj = face_adjacency(m)
        assert np.count_nonzero(~adj.convex) == 1

    def test_regular_tetrahedron(self):
        v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * 0.03
        m = mesh_from_arrays(v, [[0, 1, 2], [0, 2, 3], [0, 3, 1], [1, 3, 2]])
        e = sharp_edges(m)
        assert len(e) == 6
        np.testing.assert_allclose(e.angles, np.pi - np.arccos(1 / 3), atol=1e-12)
        sv = sharp_vertices(m)
        np.testing.assert_allclose(sv.solid_angles, np.pi, atol=1e-12)  # 2 pi - 3 * pi/3

    def test_smooth_sphere_has_no_sharp_features(self):
        s = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
        m = mesh_from_arrays(s.vertices, s.faces)
        assert len(sharp_edges(m)) == 0 and len(sharp_vertices(m)) == 0

    def test_face_adjacency_of_a_closed_box(self):
        m = mesh_from_arrays(*box_arrays(BOX))
        adj = face_adjacency(m)
        assert adj.pairs.shape == (18, 2) and adj.convex.all()
        assert np.count_nonzero(adj.angles > 1e-9) == 12
        for (f0, f1), (a, b) in zip(adj.pairs, adj.edges, strict=True):
            assert {a, b} <= set(m.faces[f0]) and {a, b} <= set(m.faces[f1])
            row = list(m.faces[f0])  # (a, b) is in f0's winding order
            assert row[(row.index(a) + 1) % 3] == b
