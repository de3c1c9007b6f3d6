"""Orientation search and contact synthesis on meshes (paper sections 10-11).

Theorems and independent recomputation: the exact quality of every reported grasp is
at least its bound; the upper bounds hold over whole faces and whole cells; the
certificate is never beaten by an exhaustive finer search.
"""

from __future__ import annotations

import glob

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from search_cells import exhaustive_best

from planner import InvalidInputError, contact_wrenches, grasp_quality
from planner.boundary import boundary_surface
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.search import OrientationEvaluator, search_orientations
from planner.so3 import rotation_angle
from planner.synthesis import synthesize_contacts
from planner.wrench import rotation_block

OBJECTS = sorted(glob.glob("objects/*.stl"))


@pytest.fixture(scope="module")
def barrel7():
    return load_prototype("barrel7")


@pytest.fixture(scope="module")
def meshes():
    return {p: load_mesh(p) for p in OBJECTS}


def _check_grasps(result, proto, friction) -> None:
    for g in result.grasps:
        # Independent recomputation from the reported contacts.
        w = contact_wrenches(
            g.points, g.normals, torque_scale=proto.torque_scale, friction=friction
        )
        w = w @ rotation_block(g.orientation.rotation).T
        q = grasp_quality(w)
        assert q == pytest.approx(g.quality, abs=1e-12)
        assert g.lower_bound == pytest.approx(g.orientation.objective, abs=1e-9)
        assert q >= g.lower_bound - 1e-9


@pytest.mark.parametrize("friction", [None, (0.5, 4)], ids=["frictionless", "friction"])
@pytest.mark.parametrize("path", OBJECTS)
def test_exact_quality_is_at_least_the_bound_on_every_object(path, friction, barrel7, meshes):
    result = synthesize_contacts(meshes[path], barrel7, friction=friction, covering_deg=20, top_k=3)
    assert len(result.grasps) == 3
    _check_grasps(result, barrel7, friction)


@pytest.mark.parametrize("path", ["objects/box.stl", "objects/prototype_barrel.stl"])
def test_frictional_prototype_bound_holds(path, meshes):
    proto = load_prototype("barrel3f")
    result = synthesize_contacts(
        meshes[path], proto, friction=(0.5, 6), covering_deg=40, top_k=2, refine_iterations=120
    )
    _check_grasps(result, proto, (0.5, 6))
    assert result.best.lower_bound > 0  # friction makes a guaranteed grasp possible


def test_prototype_object_recovers_its_prototype(barrel7, meshes):
    """Self-consistency: identity (or a symmetry of the barrel) and Q within 2% of Q_proto."""
    mesh = meshes["objects/prototype_barrel.stl"]
    result = synthesize_contacts(mesh, barrel7, covering_deg=10)
    best = result.best
    symmetries = [np.eye(3)] + [Rotation.from_rotvec(np.pi * e).as_matrix() for e in np.eye(3)]
    angle = min(rotation_angle(best.orientation.rotation, s) for s in symmetries)
    assert angle <= np.radians(result.certificate.covering_radius_deg)
    q_proto = barrel7.generalize().quality
    assert best.lower_bound >= 0.98 * q_proto
    assert best.quality >= 0.98 * q_proto


def _face_points(mesh, rng, n):
    f = rng.integers(mesh.faces.shape[0], size=n)
    a, b = rng.uniform(size=(2, n))
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    t = mesh.vertices[mesh.faces[f]]
    return t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0]), f


def test_upper_bounds_hold_over_whole_faces_and_cells(barrel7, meshes):
    mesh = meshes["objects/box.stl"]
    ggp = barrel7.generalize()
    lam = barrel7.torque_scale
    surface = boundary_surface(mesh, torque_scale=lam)
    ev = OrientationEvaluator(ggp, surface, 0.0, mesh.face_areas)
    rng = np.random.default_rng(5)
    pts, f = _face_points(mesh, rng, 20000)
    dense = contact_wrenches(
        np.vstack([pts, surface.points]),
        np.vstack([mesh.face_normals[f], surface.normals]),
        torque_scale=lam,
    )
    radius = 0.15
    centres = Rotation.random(20, random_state=3).as_matrix()
    upper = ev.evaluate(centres, radius=radius).upper
    for centre, up in zip(centres, upper, strict=True):
        axis = rng.normal(size=(5, 3))
        axis *= (rng.uniform(0, radius, 5) / np.linalg.norm(axis, axis=1))[:, None]
        for r in [centre] + [centre @ Rotation.from_rotvec(a).as_matrix() for a in axis]:
            value = ggp.contact_qualities(dense @ rotation_block(r).T).max(axis=0).min()
            assert value <= up + 1e-5


def test_certificate_is_never_beaten_by_an_exhaustive_finer_search(barrel7, meshes):
    mesh = meshes["objects/convex_polyhedron.stl"]
    ggp = barrel7.generalize()
    surface = boundary_surface(mesh, torque_scale=barrel7.torque_scale)
    result = search_orientations(ggp, surface, mesh.face_areas, covering_deg=20, bnb_budget=2048)
    cert = result.certificate
    assert cert.gap >= 0 and cert.upper_bound >= cert.best
    assert cert.best == pytest.approx(result.best.objective)
    # Exhaustive: a 5-degree grid (131k orientations would be slow; 16k at 9.7 deg plus
    # 20k random rotations) on a denser surface (face points at <= 3 mm spacing).
    values, exact = exhaustive_best(ggp, mesh, barrel7.torque_scale, 0.003, 16, 20000)
    assert values.max() <= cert.upper_bound
    # And the best few of them exactly, in float64.
    assert max(exact) <= cert.upper_bound


def test_area_objective_maximizes_the_screened_region_size(barrel7, meshes):
    mesh = meshes["objects/prototype_barrel.stl"]
    by_area = synthesize_contacts(mesh, barrel7, objective="area", covering_deg=10, top_k=3)
    by_q = synthesize_contacts(mesh, barrel7, objective="quality", covering_deg=10, top_k=3)
    areas = [g.orientation.area for g in by_area.grasps]
    assert areas == sorted(areas, reverse=True) and areas[0] > 0
    assert areas[0] >= by_q.best.orientation.area - 1e-12
    for g in by_area.grasps:
        assert g.quality >= g.lower_bound - 1e-9


def test_bad_search_arguments(barrel7, meshes):
    mesh = meshes["objects/box.stl"]
    ggp = barrel7.generalize()
    surface = boundary_surface(mesh, torque_scale=barrel7.torque_scale)
    with pytest.raises(InvalidInputError, match="objective"):
        search_orientations(ggp, surface, mesh.face_areas, objective="speed")
    with pytest.raises(InvalidInputError, match="threshold"):
        search_orientations(ggp, surface, mesh.face_areas, threshold_fraction=0.0)
    with pytest.raises(InvalidInputError, match="top_k"):
        search_orientations(ggp, surface, mesh.face_areas, top_k=0)
    with pytest.raises(InvalidInputError, match="torque_scale"):
        synthesize_contacts(mesh, ggp)
