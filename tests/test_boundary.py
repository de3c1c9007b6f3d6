"""The boundary surface: samples lie on their features and their slack covers them."""

from __future__ import annotations

import numpy as np
import pytest

from planner import contact_wrenches
from planner.boundary import EDGE, FACE, VERTEX, boundary_surface
from planner.mesh import load_mesh
from planner.objects import as_object, box


@pytest.fixture(scope="module")
def plane():
    return load_mesh("objects/toy_plane.stl")


def _random_face_points(mesh, rng, per_face):
    f = np.repeat(np.arange(mesh.faces.shape[0]), per_face)
    a, b = rng.uniform(size=(2, f.size))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    tri = mesh.vertices[mesh.faces[f]]
    return f, tri[:, 0] + a[:, None] * (tri[:, 1] - tri[:, 0]) + b[:, None] * (
        tri[:, 2] - tri[:, 0]
    )


@pytest.mark.parametrize("spacing", [None, 0.01])
def test_face_samples_cover_their_faces_within_slack(plane, spacing) -> None:
    s = boundary_surface(plane, torque_scale=10.0, face_spacing=spacing)
    face = s.kind == FACE
    if spacing is not None:
        assert s.slack[face].max() <= spacing + 1e-12
    rng = np.random.default_rng(0)
    fid, pts = _random_face_points(plane, rng, 3)
    rows_of = {f: np.flatnonzero(face & (s.feature == f)) for f in np.unique(fid)}
    for f, p in zip(fid, pts, strict=True):
        rows = rows_of[f]
        d = np.linalg.norm(s.points[rows] - p, axis=1) - s.slack[rows]
        assert d.min() <= 1e-12  # some sample of the same face covers p
    # Samples lie on their face's plane, with its normal.
    offset = np.einsum(
        "md,md->m",
        s.points[face] - plane.vertices[plane.faces[s.feature[face], 0]],
        s.normals[face],
    )
    np.testing.assert_allclose(offset, 0.0, atol=1e-12)
    np.testing.assert_allclose(s.normals[face], plane.face_normals[s.feature[face]])


def test_box_has_its_edges_and_corners() -> None:
    mesh = as_object(box((0.1, 0.06, 0.04), k=1))
    s = boundary_surface(mesh, torque_scale=10.0, arc_samples=3)
    assert np.count_nonzero(s.kind == EDGE) == 12 * 3
    assert len(np.unique(s.feature[s.kind == VERTEX])) == 8
    edge = s.kind == EDGE
    # Edge normals are unit, inside the arc: at 45 degrees-ish between two box axes.
    n = s.normals[edge]
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.sum(np.abs(n) > 1e-9, axis=1) == 2)
    # Edge points are edge midpoints: two coordinates at the box's half extents.
    p = np.abs(s.points[edge])
    assert np.all(np.sum(np.isclose(p, [0.05, 0.03, 0.02]), axis=1) == 2)
    # Vertex normals point into the octant of their corner.
    v = s.kind == VERTEX
    assert np.all(np.sign(s.normals[v]) == np.sign(s.points[v]))


def test_wrenches_are_the_contact_wrenches(plane) -> None:
    s = boundary_surface(plane, torque_scale=7.0, friction=(0.5, 4))
    w = contact_wrenches(s.points, s.normals, torque_scale=7.0, friction=(0.5, 4))
    np.testing.assert_array_equal(s.wrenches, w)
    assert s.wrenches.shape == (len(s), 4, 6)
