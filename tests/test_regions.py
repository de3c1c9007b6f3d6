"""Independent contact regions on meshes (planner.regions), against independent oracles.

The oracle everywhere is ``ggp.contact_quality`` on ``contact_wrenches`` of sampled
surface points, rotated by ``B = blockdiag(R, R)``: it shares no code with the
clipping (which works on corner values in face coordinates). Monte-Carlo areas use
stratified sampling: every face is cut into ``n^2`` congruent sub-triangles with one
uniform point in each, so the estimate is unbiased and its error comes only from the
few sub-triangles a region boundary crosses.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from planner.exceptions import InvalidInputError, PrototypeError
from planner.mesh import ObjectMesh, load_mesh
from planner.objects import as_object, box
from planner.prototype import GeneralizedPrototype
from planner.regions import RegionSolver, contact_regions, region_areas
from planner.task import BallTask
from planner.wrench import contact_wrenches, rotation_block

BARREL = "objects/prototype_barrel.stl"
PLANE = "objects/toy_plane.stl"
FRICTION_PROTO = (0.5, 4)
FRICTION_NEW = (0.6, 6)


# ------------------------------------------------------------------ helpers
def sub_triangles(n: int) -> np.ndarray:
    """The reference triangle cut into ``n^2`` congruent triangles ``(n^2, 3, 2)``."""
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append([(i, j), (i + 1, j), (i, j + 1)])
            if i + j < n - 1:
                tris.append([(i + 1, j), (i + 1, j + 1), (i, j + 1)])
    return np.array(tris, dtype=float) / n


def stratified(mesh: ObjectMesh, n: int, rng: np.random.Generator, faces=None):
    """One uniform point per sub-triangle of every face (or of ``faces``): faces, (s, t),
    points, weights (the sub-triangle areas)."""
    faces = np.arange(mesh.n_faces) if faces is None else np.asarray(faces)
    tri = sub_triangles(n)
    u = rng.random((faces.size, tri.shape[0], 2))
    flip = u.sum(-1) > 1
    u[flip] = 1 - u[flip]
    st = tri[None, :, 0] + u[..., :1] * (tri[None, :, 1] - tri[None, :, 0])
    st = st + u[..., 1:] * (tri[None, :, 2] - tri[None, :, 0])
    face = np.repeat(faces, tri.shape[0])
    st = st.reshape(-1, 2)
    return face, st, to_points(mesh, face, st), mesh.face_areas[face] / tri.shape[0]


def to_points(mesh: ObjectMesh, face: np.ndarray, st: np.ndarray) -> np.ndarray:
    c = mesh.vertices[mesh.faces[face]]
    return c[:, 0] + st[:, :1] * (c[:, 1] - c[:, 0]) + st[:, 1:] * (c[:, 2] - c[:, 0])


def oracle(ggp, mesh, face, points, rotation, lam, friction, contact) -> np.ndarray:
    """``cq_i`` of face contacts at ``points`` on the object rotated by ``rotation``."""
    w = contact_wrenches(points, mesh.face_normals[face], torque_scale=lam, friction=friction)
    return ggp.contact_quality(contact, w @ rotation_block(rotation).T)


def face_prototype(mesh, n_contacts, seed, friction=None, tries=30):
    """The best of ``tries`` random face-contact prototypes on ``mesh`` (force closure)."""
    rng = np.random.default_rng(seed)
    lam = 1.0 / mesh.max_radius
    best = None
    for _ in range(tries):
        face = rng.choice(mesh.n_faces, n_contacts, replace=False)
        st = rng.dirichlet([4, 4, 4], n_contacts)[:, 1:]
        pts = to_points(mesh, face, st)
        w = contact_wrenches(pts, mesh.face_normals[face], torque_scale=lam, friction=friction)
        try:
            ggp = GeneralizedPrototype.from_wrenches(w)
        except PrototypeError:
            continue
        if best is None or ggp.quality > best[0].quality:
            best = (ggp, face, st, pts)
    assert best is not None
    return (*best, lam)


@pytest.fixture(scope="module")
def barrel() -> ObjectMesh:
    return load_mesh(BARREL)


@pytest.fixture(scope="module")
def cube() -> ObjectMesh:
    return as_object(box((0.10, 0.06, 0.04), k=5))


@pytest.fixture(scope="module")
def barrel_proto(barrel):
    return face_prototype(barrel, 10, seed=1)


@pytest.fixture(scope="module")
def cube_proto(cube):
    return face_prototype(cube, 10, seed=1)


@pytest.fixture(scope="module")
def barrel_friction(barrel):
    return face_prototype(barrel, 4, seed=3, friction=FRICTION_PROTO, tries=12)


ROT = Rotation.from_rotvec([0.15, -0.1, 0.2]).as_matrix()
ROT_SMALL = Rotation.from_rotvec([0.02, -0.01, 0.015]).as_matrix()


# ----------------------------------------------------------- exact areas
def _mc_compare(mesh, ggp, lam, rotation, fraction, friction, seed, contacts=None):
    """(contact, exact area, Monte-Carlo area) rows.

    Every face is sampled coarsely (16 points); faces that the exact region or the
    coarse sample covers partly are then sampled densely (4096 fresh points), faces
    either covers fully with 64 fresh points. Per-face densities may be chosen freely:
    each face's estimate stays unbiased.
    """
    q = fraction * ggp.quality
    res = contact_regions(mesh, ggp, rotation, torque_scale=lam, threshold=q, friction=friction)
    rng = np.random.default_rng(seed)
    face, _, pts, weight = stratified(mesh, 4, rng)
    rows = []
    for i in contacts if contacts is not None else range(ggp.n_contacts):
        cq = oracle(ggp, mesh, face, pts, rotation, lam, friction, i)
        coarse = np.bincount(face, weight * (cq >= q), minlength=mesh.n_faces)
        exact = res.regions[i].face_area
        full = mesh.face_areas
        partial = ((coarse > 0) & (coarse < full)) | ((exact > 0) & (exact < full * (1 - 1e-12)))
        inside = ~partial & ((coarse > 0) | (exact > 0))
        mc = 0.0
        for faces, n in ((np.flatnonzero(partial), 64), (np.flatnonzero(inside), 8)):
            f2, _, p2, w2 = stratified(mesh, n, rng, faces)
            cq2 = oracle(ggp, mesh, f2, p2, rotation, lam, friction, i)
            mc += float(w2[cq2 >= q].sum())
        rows.append((i, res.regions[i].area, mc))
    return rows


def _assert_close(rows, mesh, rel=0.01):
    for i, exact, mc in rows:
        # 1% of the region, with a floor of 2e-5 of the surface for tiny (sliver) regions
        assert abs(exact - mc) <= rel * exact + 2e-5 * mesh.area, (i, exact, mc)
    big = [r for r in rows if r[1] > 1e-3 * mesh.area]
    assert len(big) >= len(rows) // 2, rows  # most regions are not trivial
    print([(i, f"{e:.4e}", f"{(m - e) / e:+.2%}") for i, e, m in big])


@pytest.mark.parametrize("rotated", [False, True])
def test_frictionless_areas_match_monte_carlo_barrel(barrel, barrel_proto, rotated):
    ggp, _, _, _, lam = barrel_proto
    rot = ROT if rotated else np.eye(3)
    rows = _mc_compare(barrel, ggp, lam, rot, 0.4, None, seed=5)
    _assert_close(rows, barrel)


def test_frictionless_areas_match_monte_carlo_box(cube, cube_proto):
    ggp, _, _, _, lam = cube_proto
    rows = _mc_compare(cube, ggp, lam, ROT_SMALL, 0.1, None, seed=6)
    _assert_close(rows, cube)


def test_friction_areas_match_monte_carlo_barrel(barrel, barrel_friction):
    ggp, _, _, _, lam = barrel_friction
    rows = _mc_compare(barrel, ggp, lam, np.eye(3), 0.5, FRICTION_NEW, seed=7, contacts=[0, 1])
    _assert_close(rows, barrel)


def test_frictionless_prototype_friction_contacts_box(cube, cube_proto):
    """Union over the new contact's cone edges (eq. 6 with k' > 1)."""
    ggp, _, _, _, lam = cube_proto
    rows = _mc_compare(cube, ggp, lam, np.eye(3), 0.1, (0.2, 6), seed=8)
    _assert_close(rows, cube)
