"""Tests of the test objects: planner.objects builders and the files in objects/.

Expected values are closed forms (the barrel's prismatoid volume, polygon prisms,
Euler characteristics of the handles and holes), not the builders' own output.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from planner.exceptions import InvalidInputError
from planner.mesh import face_adjacency, load_mesh, mesh_from_arrays, sharp_vertices
from planner.objects import (
    CATALOGUE,
    as_object,
    barrel,
    box,
    cylinder,
    densify,
    l_bracket,
    mug,
    revolve,
    subdivide,
    torus,
    toy_plane,
)

OBJECTS = Path(__file__).resolve().parent.parent / "objects"
FILES = sorted(OBJECTS.glob("*.stl"))


def euler_characteristic(m) -> int:
    """V - E + F of a closed mesh (2 - 2 * genus)."""
    return len(m.vertices) - 3 * m.n_faces // 2 + m.n_faces


class TestFiles:
    def test_every_catalogue_object_has_a_file_and_a_row(self):
        names = {p.stem for p in FILES}
        assert {spec.name for spec in CATALOGUE} <= names
        assert len(CATALOGUE) >= 11
        readme = (OBJECTS / "README.md").read_text()
        for spec in CATALOGUE:
            assert f"`{spec.name}.stl`" in readme

    @pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
    def test_file_loads_closed_and_of_hand_size(self, path):
        m = load_mesh(path)
        assert m.watertight and m.volume is not None and m.volume > 0
        assert m.warnings == ()
        assert all(r.startswith("merged") for r in m.repairs)  # only STL's vertex soup
        assert 0.05 <= m.extents.max() <= 0.25
        assert 400 <= m.n_faces <= 10_000
        assert euler_characteristic(m) % 2 == 0

    @pytest.mark.parametrize("spec", CATALOGUE, ids=[s.name for s in CATALOGUE])
    def test_file_is_up_to_date_with_its_builder(self, spec):
        built = spec.build()
        stored = trimesh.load(OBJECTS / f"{spec.name}.stl", force="mesh", process=False)
        assert len(stored.faces) == len(built.faces)
        np.testing.assert_allclose(stored.bounds, built.bounds, atol=1e-6)
        assert abs(stored.volume) == pytest.approx(built.volume, rel=1e-5)


@pytest.fixture(scope="module")
def plane():
    return load_mesh(OBJECTS / "toy_plane.stl")


@pytest.fixture(scope="module")
def loaded():
    return load_mesh(OBJECTS / "prototype_barrel.stl")


class TestToyPlane:
    def test_dimensions(self, plane):
        length, span, height = plane.extents
        assert 0.19 <= length <= 0.21  # about 20 cm long, along x
        assert 0.15 <= span <= 0.20
        assert 0.04 <= height <= 0.08

    def test_fuselage_diameter(self, plane):
        # a cut across the fuselage 5.5 cm behind the nose, ahead of the wing
        tm = plane.to_trimesh()
        x = plane.vertices[:, 0].min() + 0.055
        segments = trimesh.intersections.mesh_plane(tm, [1.0, 0, 0], [x, 0, 0])
        pts = segments.reshape(-1, 3)
        assert len(pts) > 0
        width, depth = np.ptp(pts[:, 1]), np.ptp(pts[:, 2])
        assert 0.03 <= width <= 0.04 and 0.03 <= depth <= 0.04

    def test_one_closed_body_and_fin_up_at_the_tail(self, plane):
        assert plane.watertight
        assert euler_characteristic(plane) == 2  # one sphere-like body, no handles
        top = plane.vertices[np.argmax(plane.vertices[:, 2])]
        assert top[0] > 0.05  # the highest point is the fin, at the tail (+x)
        assert not trimesh.Trimesh(plane.vertices, plane.faces).is_convex


class TestBarrel:
    A, B, H, TAPER, SEG, RINGS = 0.04, 0.028, 0.12, 0.8, 24, 8

    def prismatoid_volume(self) -> float:
        """Sum over bands of h/6 (A0 + 4 Am + A1), A(s) = s^2 * polygon area."""
        z = np.linspace(-self.H / 2, self.H / 2, self.RINGS + 1)
        s = 1 - (1 - self.TAPER) * (2 * z / self.H) ** 2
        area = 0.5 * self.SEG * self.A * self.B * np.sin(2 * np.pi / self.SEG)
        mid = 0.5 * (s[:-1] + s[1:])
        dz = self.H / self.RINGS
        return float(np.sum(dz / 6 * area * (s[:-1] ** 2 + 4 * mid**2 + s[1:] ** 2)))

    def test_dimensions_and_faces(self, loaded):
        np.testing.assert_allclose(loaded.extents, [2 * self.A, 2 * self.B, self.H], atol=1e-7)
        assert loaded.n_faces == 2 * self.SEG * (self.RINGS + 1)
        np.testing.assert_allclose(loaded.com_in_file, 0.0, atol=1e-7)  # symmetric

    def test_cross_sections(self, loaded):
        v = loaded.vertices
        for z, s in ((0.0, 1.0), (self.H / 2, self.TAPER), (-self.H / 2, self.TAPER)):
            ring = v[np.isclose(v[:, 2], z, atol=1e-7) & (np.linalg.norm(v[:, :2], axis=1) > 1e-6)]
            assert len(ring) == self.SEG
            r = (ring[:, 0] / (s * self.A)) ** 2 + (ring[:, 1] / (s * self.B)) ** 2
            np.testing.assert_allclose(r, 1.0, atol=1e-5)

    def test_convex(self, loaded):
        assert face_adjacency(loaded).convex.all()
        hull = trimesh.convex.convex_hull(loaded.vertices)
        assert hull.volume == pytest.approx(loaded.volume, rel=1e-6)  # float32 file

    def test_volume_closed_form(self, loaded):
        m = as_object(barrel(), name="barrel")
        assert m.repairs == () and m.warnings == ()
        assert m.volume == pytest.approx(self.prismatoid_volume(), rel=1e-12)
        assert loaded.volume == pytest.approx(self.prismatoid_volume(), rel=1e-6)

    def test_parameters(self):
        m = barrel(a=0.05, b=0.05, height=0.1, taper=1.0, segments=8, rings=2)
        assert len(m.faces) == 2 * 8 * 3
        with pytest.raises(InvalidInputError):
            barrel(segments=2)
        with pytest.raises(InvalidInputError):
            barrel(taper=0.0)


class TestShapes:
    def test_cylinder_is_a_regular_prism(self):
        r, h, n = 0.03, 0.12, 128
        m = mesh_from_arrays(cylinder(r, h, n).vertices, cylinder(r, h, n).faces)
        assert m.volume == pytest.approx(0.5 * n * r * r * np.sin(2 * np.pi / n) * h, rel=1e-12)
        radial = np.linalg.norm(m.vertices[:, :2], axis=1)
        assert np.all(np.isclose(radial, r) | np.isclose(radial, 0.0, atol=1e-12))

    @pytest.mark.parametrize(
        "build, genus", [(torus, 1), (mug, 1), (l_bracket, 2), (toy_plane, 0), (box, 0)]
    )
    def test_topology(self, build, genus):
        tm = build()
        m = mesh_from_arrays(tm.vertices, tm.faces)
        assert m.watertight
        assert euler_characteristic(m) == 2 - 2 * genus

    def test_mug_is_not_convex_and_hollow(self):
        tm = mug()
        assert not tm.is_convex
        assert tm.volume < 0.5 * trimesh.convex.convex_hull(tm.vertices).volume
        assert not tm.contains([[0.0, 0.0, 0.05]])[0]  # the inside of the cup is empty

    def test_revolve_needs_poles(self):
        with pytest.raises(InvalidInputError, match="axis"):
            revolve([(0.01, 0.0), (0.02, 0.05), (0.0, 0.1)], 16)


class TestSubdivision:
    @pytest.mark.parametrize("k", [1, 2, 5])
    def test_subdivide_keeps_the_shape(self, k):
        base = box((0.1, 0.06, 0.04), k=1)
        fine = subdivide(base, k)
        assert len(fine.faces) == 12 * k * k
        m = mesh_from_arrays(fine.vertices, fine.faces)
        assert m.watertight and m.repairs == ()
        assert m.volume == pytest.approx(0.1 * 0.06 * 0.04, rel=1e-12)
        assert m.area == pytest.approx(2 * (0.006 + 0.0024 + 0.004), rel=1e-12)
        assert len(sharp_vertices(m)) == 8

    @pytest.mark.parametrize("target", [1_000, 10_000, 100_000])
    def test_densify_reaches_the_target(self, target):
        base = cylinder()  # 512 faces
        dense = densify(base, target)
        assert 0.5 * target <= len(dense.faces) <= 2 * target
        m = mesh_from_arrays(dense.vertices, dense.faces)
        assert m.watertight
        assert m.volume == pytest.approx(base.volume, rel=1e-9)

    def test_densify_plane(self):
        plane = toy_plane()
        dense = densify(plane, 10_000)
        assert len(dense.faces) == 4 * len(plane.faces)
        assert dense.is_watertight and dense.volume == pytest.approx(plane.volume, rel=1e-9)

    def test_bad_k(self):
        with pytest.raises(InvalidInputError):
            subdivide(box(), 0)
