"""Polygon loading and validation, and the boundary curve against the core wrenches."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from planner import InvalidInputError, contact_wrenches
from planner.planar.boundary import boundary_curve
from planner.planar.grasp_prototype import load_prototype
from planner.planar.polygon import load_polygon, make_polygon

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"


def test_rectangle_centroid_area_radius():
    p = make_polygon([(1, 1), (3, 1), (3, 2), (1, 2)], "r")
    np.testing.assert_allclose(p.centroid, [2.0, 1.5])
    assert p.area == pytest.approx(2.0)
    assert p.max_radius == pytest.approx(np.hypot(1.0, 0.5))
    assert p.torque_scale == pytest.approx(1 / np.hypot(1.0, 0.5))
    np.testing.assert_allclose(p.vertices.mean(axis=0), 0.0, atol=1e-15)


def test_triangle_centroid_is_vertex_mean_and_clockwise_is_reversed():
    cw = [(0, 0), (0.04, 0.09), (0.11, 0.01)]
    p = make_polygon(cw, "t")
    np.testing.assert_allclose(p.centroid, np.mean(cw, axis=0), atol=1e-15)
    assert p.area == pytest.approx(0.5 * abs(0.11 * 0.09 - 0.01 * 0.04))
    # counter-clockwise: outward normals point away from the centroid
    mids = p.vertices + 0.5 * p.edge_vectors
    assert np.all(np.sum(mids * p.edge_normals, axis=1) > 0)
    assert np.sum(p.turn_angles) == pytest.approx(2 * np.pi)


def test_l_shape_centroid_and_one_reflex_vertex():
    p = make_polygon([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], "L")
    # two unit-width bars: [0,2]x[0,1] (area 2, centre (1, .5)) + [0,1]x[1,2] (area 1)
    np.testing.assert_allclose(p.centroid, [(2 * 1 + 0.5) / 3, (2 * 0.5 + 1.5) / 3])
    assert np.count_nonzero(~p.convex_vertices) == 1
    assert not p.convex_vertices[3]


@pytest.mark.parametrize(
    ("vertices", "message"),
    [
        ([(0, 0), (1, 0)], "at least 3"),
        ([(0, 0), (1, 0), (2, 0)], "zero area"),
        ([(0, 0), (1, 1), (1, 0), (0, 1)], "self-intersecting"),
        ([(0, 0), (1, 0), (1, 0), (0, 1)], "zero-length"),
        ([(0, 0), (1, 0), (0, 1), (0, 0)], "zero-length"),
        ([(0, 0), (1, 0), (np.nan, 1)], "NaN"),
        ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], r"\(n, 2\)"),
        ([(0, 0), (2, 0), (2, 2), (1, 2), (1, -1), (0, 2)], "self-intersecting"),
    ],
)
def test_bad_polygons_raise_clear_errors(vertices, message):
    with pytest.raises(InvalidInputError, match=message):
        make_polygon(vertices, "bad")


def test_load_polygon_errors(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text("{not json")
    with pytest.raises(InvalidInputError, match="cannot read"):
        load_polygon(bad)
    bad.write_text(json.dumps({"verts": []}))
    with pytest.raises(InvalidInputError, match="missing key 'vertices'"):
        load_polygon(bad)


def test_every_object_file_loads():
    files = sorted(OBJECTS.glob("*.json"))
    assert len(files) >= 9
    for f in files:
        assert load_polygon(f).area > 0


def test_clockwise_prototype_file_gives_the_same_contacts(tmp_path):
    proto = load_prototype(OBJECTS / "prototype_pentagon.json")
    data = json.loads((OBJECTS / "prototype_pentagon.json").read_text())
    n = len(data["vertices"])
    data["vertices"] = data["vertices"][::-1]
    data["contacts"] = [
        {"edge": (n - 2 - c["edge"]) % n, "t": 1 - c["t"]} for c in data["contacts"]
    ]
    path = tmp_path / "cw.json"
    path.write_text(json.dumps(data))
    again = load_prototype(path)
    np.testing.assert_allclose(
        np.sort(again.points, axis=0), np.sort(proto.points, axis=0), atol=1e-15
    )
    assert again.quality == pytest.approx(proto.quality, abs=1e-12)


def test_boundary_wrenches_match_core_contact_wrenches(rng):
    poly = load_polygon(OBJECTS / "l_shape.json")
    lam = 7.5
    curve = boundary_curve(poly, lam)
    e = rng.integers(0, poly.n, 50)
    s = rng.uniform(0, 1, 50) * curve.edge_length[e]
    pts = poly.vertices[e] + s[:, None] * poly.edge_vectors[e] / curve.edge_length[e, None]
    expected = contact_wrenches(pts, poly.edge_normals[e], torque_scale=lam)[:, 0]
    np.testing.assert_allclose(curve.edge_wrenches(e, s), expected, atol=1e-14)
    k = rng.integers(0, curve.n_vertices, 50)
    phi = curve.vertex_phi0[k] + rng.uniform(0, 1, 50) * curve.vertex_sweep[k]
    normals = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    expected = contact_wrenches(curve.vertex_point[k], normals, torque_scale=lam)[:, 0]
    np.testing.assert_allclose(curve.vertex_wrenches(k, phi), expected, atol=1e-14)


def test_vertex_arcs_join_the_adjacent_edge_normals():
    poly = load_polygon(OBJECTS / "star.json")
    curve = boundary_curve(poly, 1.0)
    assert curve.n_vertices == 5  # the five tips; the inner vertices are reflex
    v = curve.vertex_index
    start = curve.vertex_normals(curve.vertex_phi0)
    end = curve.vertex_normals(curve.vertex_phi0 + curve.vertex_sweep)
    np.testing.assert_allclose(start, poly.edge_normals[(v - 1) % poly.n], atol=1e-14)
    np.testing.assert_allclose(end, poly.edge_normals[v], atol=1e-14)
    assert np.all((curve.vertex_sweep > 0) & (curve.vertex_sweep < np.pi))
