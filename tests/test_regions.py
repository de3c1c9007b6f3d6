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
from planner.generalized_prototype import GeneralizedPrototype
from planner.mesh import ObjectMesh, load_mesh
from planner.objects import as_object, box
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
def _mc_compare(mesh, ggp, lam, rotation, fraction, friction, seed, contacts=None, dense=64):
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
        for faces, n in ((np.flatnonzero(partial), dense), (np.flatnonzero(inside), 8)):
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
    rows = _mc_compare(
        barrel, ggp, lam, np.eye(3), 0.5, FRICTION_NEW, seed=7, contacts=[0, 1], dense=48
    )
    _assert_close(rows, barrel)


def test_frictionless_prototype_friction_contacts_box(cube, cube_proto):
    """Union over the new contact's cone edges (eq. 6 with k' > 1)."""
    ggp, _, _, _, lam = cube_proto
    rows = _mc_compare(
        cube, ggp, lam, np.eye(3), 0.1, (0.2, 5), seed=8, contacts=range(4), dense=48
    )
    _assert_close(rows, cube)


# ------------------------------------------------- points in and out of regions
def _classification(mesh, ggp, lam, rotation, q, friction, contacts, seed):
    res = contact_regions(mesh, ggp, rotation, torque_scale=lam, threshold=q, friction=friction)
    rng = np.random.default_rng(seed)
    face, st, pts, _ = stratified(mesh, 5, rng)
    checked = 0
    for i in contacts:
        region = res.regions[i]
        cq = oracle(ggp, mesh, face, pts, rotation, lam, friction, i)
        inside = region.contains(face, st)
        assert np.all(cq[inside] >= q - 1e-9)
        assert np.all(inside[cq >= q + 1e-7])
        assert not np.any(inside[cq <= q - 1e-7])
        # points drawn inside the reported polygons (uniform in their triangulation)
        tri, tri_face = region.triangles()
        if tri.shape[0]:
            bary = rng.dirichlet([1, 1, 1], tri.shape[0] * 3)
            p_in = np.einsum("nk,nkd->nd", bary, np.repeat(tri, 3, axis=0))
            f_in = np.repeat(tri_face, 3)
            cq_in = oracle(ggp, mesh, f_in, p_in, rotation, lam, friction, i)
            assert cq_in.min() >= q - 1e-9
            checked += p_in.shape[0]
    return checked


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_points_in_regions_have_quality_frictionless(barrel, barrel_proto, seed):
    ggp, _, _, _, lam = barrel_proto
    rot = np.eye(3) if seed == 0 else Rotation.random(random_state=seed).as_matrix()
    if seed == 2:
        rot = ROT
    checked = _classification(barrel, ggp, lam, rot, 0.2 * ggp.quality, None, range(10), seed)
    assert checked > 100 or seed == 1  # a random orientation may leave few regions


@pytest.mark.parametrize("rotated", [False, True])
def test_points_in_regions_have_quality_friction(barrel, barrel_friction, rotated):
    ggp, _, _, _, lam = barrel_friction
    rot = ROT_SMALL if rotated else np.eye(3)
    checked = _classification(barrel, ggp, lam, rot, 0.2 * ggp.quality, FRICTION_NEW, [0, 1], 3)
    assert checked > 50


@pytest.mark.parametrize("friction", [False, True])
def test_prototype_contacts_lie_in_their_own_regions(
    barrel, barrel_proto, barrel_friction, friction
):
    """Property 2 of section 6: at any ``Q <= Q_proto`` the prototype is in ``GGP(TS, Q)``."""
    ggp, faces, st, _, lam = barrel_friction if friction else barrel_proto
    fr = FRICTION_PROTO if friction else None  # same cone: the same primitive wrenches
    solver = RegionSolver(barrel, ggp, torque_scale=lam, friction=fr)
    for fraction in (0.0, 0.3, 0.7, 0.95, 0.9999):
        res = solver.regions(np.eye(3), fraction * ggp.quality)
        for i, region in enumerate(res.regions):
            assert region.contains(faces[i : i + 1], st[i : i + 1])[0], (fraction, i)
            assert region.best_quality >= fraction * ggp.quality - 1e-12
            assert region.largest_component >= 0 and region.best_component >= 0


# ------------------------------------------------------------- components
def _one_facet(normal) -> GeneralizedPrototype:
    """A one-contact, one-facet GGP (gamma = 1, Q_proto = 1): cq(w) = n.w exactly."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    return GeneralizedPrototype(
        n[None, None, :], BallTask(1.0), n[None, :], np.ones(1), np.ones((1, 1, 1), bool)
    )


@pytest.fixture(scope="module")
def slab() -> ObjectMesh:
    """Box with half-extents a, b, c = 0.05, 0.03, 0.02 [m], centred at the origin."""
    return as_object(box((0.10, 0.06, 0.04), k=5))


def test_components_two_opposite_patches(slab):
    """cq = lam (p x f)_z: +-y faces give -+lam x; with b < q < a only the two patches
    x <= -q on +y and x >= q on -y remain: 2 components of area 2c (a - q) each."""
    a, b, c, lam = 0.05, 0.03, 0.02, 10.0
    q = 0.04
    res = contact_regions(
        slab, _one_facet([0, 0, 0, 0, 0, 1]), np.eye(3), torque_scale=lam, threshold=lam * q
    )
    r = res.regions[0]
    assert b < q < a
    assert r.n_components == 2
    np.testing.assert_allclose(np.sort(r.component_area), [2 * c * (a - q)] * 2, rtol=1e-9)
    ys = np.array(
        [r.points[r.offsets[k] : r.offsets[k + 1], 1].mean() for k in range(r.offsets.size - 1)]
    )
    comp = r.piece_component[r.ring_piece]
    assert {np.sign(ys[comp == k]).mean() for k in range(2)} == {1.0, -1.0}


def test_components_four_pinwheel_patches(slab):
    a, b, c, lam = 0.05, 0.03, 0.02, 10.0
    q = 0.01
    r = contact_regions(
        slab, _one_facet([0, 0, 0, 0, 0, 1]), np.eye(3), torque_scale=lam, threshold=lam * q
    ).regions[0]
    assert r.n_components == 4
    expect = sorted([2 * c * (b - q)] * 2 + [2 * c * (a - q)] * 2)
    np.testing.assert_allclose(np.sort(r.component_area), expect, rtol=1e-9)
    assert r.largest_area == pytest.approx(2 * c * (a - q), rel=1e-9)


def test_components_join_across_a_box_edge(slab):
    """cq = (n_x + n_y) / sqrt 2: the +x and +y faces, joined along their common edge."""
    r = contact_regions(
        slab, _one_facet([-1, -1, 0, 0, 0, 0]), np.eye(3), torque_scale=10.0, threshold=0.5
    ).regions[0]
    assert r.n_components == 1
    assert r.area == pytest.approx(0.06 * 0.04 + 0.10 * 0.04, rel=1e-12)
    assert r.best_quality == pytest.approx(np.sqrt(0.5), rel=1e-12)
    # rotated by 90 degrees about z, the object's +x and -y faces point along +y and +x
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    r2 = contact_regions(
        slab, _one_facet([-1, -1, 0, 0, 0, 0]), rz, torque_scale=10.0, threshold=0.5
    ).regions[0]
    centroids = slab.face_centroids[r2.piece_face]
    assert np.all((centroids[:, 0] > 0.0499) | (centroids[:, 1] < -0.0299))  # +x and -y
    assert r2.n_components == 1


# ------------------------------------------------------ best point, centre
def test_face_maxima_match_linear_programs(barrel, barrel_proto):
    """Frictionless: max cq on a face is the LP max z s.t. z <= a_j.w(p), p in the face."""
    ggp, _, _, _, lam = barrel_proto
    res = contact_regions(barrel, ggp, ROT, torque_scale=lam, threshold=0.2 * ggp.quality)
    b = rotation_block(ROT)
    rng = np.random.default_rng(0)
    for i in (0, 3, 8):
        region = res.regions[i]
        (g,) = ggp.facet_sets(i)
        faces = np.r_[region.best_face, rng.choice(barrel.n_faces, 15, replace=False)]
        for f in faces:
            corners = barrel.vertices[barrel.faces[f]]
            w = (
                contact_wrenches(
                    corners, np.repeat(barrel.face_normals[f][None], 3, 0), torque_scale=lam
                )[:, 0]
                @ b.T
            )
            d = w @ ggp.scaled_normals[g].T  # (3 corners, |G_i|)
            # variables (s, t, z): maximize z, z <= d0 + (d1 - d0) s + (d2 - d0) t
            a_ub = np.c_[-(d[1] - d[0]), -(d[2] - d[0]), np.ones(g.size)]
            a_ub = np.vstack([a_ub, [1.0, 1.0, 0.0]])
            lp = linprog(
                [0, 0, -1],
                A_ub=a_ub,
                b_ub=np.r_[d[0], 1.0],
                bounds=[(0, 1), (0, 1), (None, None)],
                method="highs",
            )
            assert lp.status == 0
            assert region.face_quality[f] == pytest.approx(-lp.fun, abs=1e-10)
        # the best point's quality, by the oracle, is the reported one
        cq = oracle(
            ggp, barrel, np.array([region.best_face]), region.best_point[None], ROT, lam, None, i
        )
        assert cq[0] == pytest.approx(region.best_quality, abs=1e-12)


def test_best_point_beats_dense_samples(barrel, barrel_proto):
    ggp, _, _, _, lam = barrel_proto
    res = contact_regions(barrel, ggp, ROT, torque_scale=lam, threshold=0.2 * ggp.quality)
    face, _, pts, _ = stratified(barrel, 12, np.random.default_rng(9))
    cq = ggp.contact_qualities(
        contact_wrenches(pts, barrel.face_normals[face], torque_scale=lam) @ rotation_block(ROT).T
    )
    assert np.all(res.best_qualities >= cq.max(axis=0) - 1e-12)


@pytest.mark.parametrize("friction", [None, FRICTION_NEW])
def test_centre_is_in_the_largest_component(barrel, barrel_proto, friction):
    ggp, _, _, _, lam = barrel_proto
    q = 0.3 * ggp.quality
    res = contact_regions(barrel, ggp, ROT_SMALL, torque_scale=lam, threshold=q, friction=friction)
    solver = RegionSolver(barrel, ggp, torque_scale=lam, friction=friction)
    for i, r in enumerate(res.regions):
        if r.largest_component < 0:
            assert np.isnan(r.center).all() and r.center_face == -1
            continue
        st = solver.table.to_st(np.array([r.center_face]), r.center[None])
        on_face = r.piece_face == r.center_face
        assert np.any(r.piece_component[on_face] == r.largest_component)
        cq = oracle(
            ggp, barrel, np.array([r.center_face]), r.center[None], ROT_SMALL, lam, friction, i
        )
        assert cq[0] >= q - 1e-9
        assert r.contains([r.center_face], st)[0] or cq[0] == pytest.approx(q, abs=1e-9)
        assert r.largest_area == pytest.approx(r.component_area.max())


# ------------------------------------------------- sizes at many orientations
def test_areas_agree_with_regions(barrel, barrel_proto):
    ggp, _, _, _, lam = barrel_proto
    rots = Rotation.from_rotvec(0.1 * np.random.default_rng(4).normal(size=(3, 3))).as_matrix()
    q = 0.2 * ggp.quality
    total = region_areas(barrel, ggp, rots, torque_scale=lam, threshold=q)
    largest = region_areas(barrel, ggp, rots, torque_scale=lam, threshold=q, largest=True)
    for n, rot in enumerate(rots):
        res = contact_regions(barrel, ggp, rot, torque_scale=lam, threshold=q)
        np.testing.assert_allclose(total[n], res.areas, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(largest[n], res.largest_areas, rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(res.face_areas.sum(axis=1), res.areas, rtol=1e-12)
        tri, _ = res.regions[0].triangles()
        tri_area = (
            0.5
            * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
        )
        assert tri_area == pytest.approx(res.areas[0], rel=1e-9, abs=1e-18)
    assert np.all(largest <= total + 1e-18)


def test_toy_plane_timing(barrel_proto):
    """Region sizes for the search: one orientation of the toy plane (2230 faces)."""
    ggp, _, _, _, lam = barrel_proto
    plane = load_mesh(PLANE)
    solver = RegionSolver(plane, ggp, torque_scale=lam)
    rots = Rotation.random(4, random_state=1).as_matrix()
    q = 0.2 * ggp.quality
    solver.areas(rots[:1], q)
    t0 = time.perf_counter()
    solver.areas(rots, q)
    per_total = (time.perf_counter() - t0) / 4
    t0 = time.perf_counter()
    solver.areas(rots, q, largest=True)
    per_largest = (time.perf_counter() - t0) / 4
    t0 = time.perf_counter()
    solver.regions(rots[0], q)
    full = time.perf_counter() - t0
    print(
        f"toy plane, 10 contacts: areas {per_total * 1e3:.1f} ms, largest {per_largest * 1e3:.1f}"
        f" ms, full regions {full * 1e3:.1f} ms per orientation"
    )
    assert per_total < 1.0  # 12-35 ms measured; generous for a loaded shared machine


def test_empty_regions(barrel, barrel_proto):
    ggp, _, _, _, lam = barrel_proto
    res = contact_regions(barrel, ggp, np.eye(3), torque_scale=lam, threshold=100 * ggp.quality)
    assert np.all(res.areas == 0) and np.all(res.largest_areas == 0)
    for r in res.regions:
        assert r.largest_component == -1 and r.best_component == -1 and r.center_face == -1
        assert np.isnan(r.center).all() and r.best_quality < 100 * ggp.quality
        assert r.triangles()[0].shape == (0, 3, 3)
        assert not r.contains([0], [[0.2, 0.2]])[0]


# ------------------------------------------------------------- bad input
def test_bad_input(barrel, barrel_proto):
    ggp, _, _, _, lam = barrel_proto
    good = dict(torque_scale=lam, threshold=0.1)
    bad_rotations = [
        2 * np.eye(3),  # not orthonormal
        np.diag([1.0, 1.0, -1.0]),  # a reflection
        np.eye(2),
        np.full((3, 3), np.nan),
        "identity",
    ]
    for rot in bad_rotations:
        with pytest.raises(InvalidInputError):
            contact_regions(barrel, ggp, rot, **good)
    for kwargs in (
        dict(torque_scale=lam, threshold=-1.0),
        dict(torque_scale=lam, threshold=np.nan),
        dict(torque_scale=0.0, threshold=0.1),
        dict(torque_scale=lam, threshold=0.1, friction=(0.5, 2)),
        dict(torque_scale=lam, threshold=0.1, friction=(-0.5, 4)),
        dict(torque_scale=lam, threshold=0.1, friction="lots"),
    ):
        with pytest.raises(InvalidInputError):
            contact_regions(barrel, ggp, np.eye(3), **kwargs)
    with pytest.raises(InvalidInputError):
        contact_regions("mesh.stl", ggp, np.eye(3), **good)
    planar = GeneralizedPrototype.from_wrenches(
        [
            [1, 0, 0.1],
            [-1, 0, 0.1],
            [0, 1, -0.1],
            [0, -1, -0.1],
            [0.7, 0.7, 0.3],
            [-0.7, -0.7, -0.3],
        ]
    )
    with pytest.raises(InvalidInputError):
        contact_regions(barrel, planar, np.eye(3), **good)
    with pytest.raises(InvalidInputError):
        RegionSolver(barrel, ggp, torque_scale=lam).areas(np.eye(3)[None, :2], 0.1)
    region = contact_regions(barrel, ggp, np.eye(3), **good).regions[0]
    with pytest.raises(InvalidInputError):
        region.contains([0, 1], [[0.1, 0.1]])
    with pytest.raises(InvalidInputError):
        region.contains([barrel.n_faces], [[0.1, 0.1]])


def test_union_with_a_hole():
    """Friction path on one face: three strips (one per cone edge) whose union is the
    triangle minus a central triangle, (s, t) > 0.1, s + t < 0.9: area 0.5 - 0.7^2 / 2."""
    from planner.regions.clip import crossing_parity, ring_segments, segment_owner
    from planner.regions.pieces import region_pieces

    strips = np.array([[0.1, -0.9, 0.1], [0.1, 0.1, -0.9], [-0.9, 0.1, 0.1]])  # corner values
    values = np.full((3, 1, 3, 3), 10.0)  # (corner, face, k', facet): others never bind
    for kk in range(3):
        values[:, 0, kk, kk] = strips[kk]
    pieces = region_pieces(values, [np.arange(3)], 0.0)
    assert pieces.n_pieces == 1 and pieces.ring_hole.sum() == 1
    assert pieces.area_st[0] == pytest.approx(0.5 - 0.5 * 0.7**2, rel=1e-12)
    a, b = ring_segments(pieces.points, pieces.offsets)
    owner = np.zeros(a.shape[0], dtype=np.int64)
    inside = [
        crossing_parity(a, b, np.broadcast_to(p, a.shape), owner, 1)[0]
        for p in ([0.3, 0.3], [0.05, 0.5], [0.45, 0.5], [0.5, 0.05])
    ]
    assert inside == [False, True, True, True]
    # a second group (k) that keeps only s <= 0.5 cuts the frame: intersection of unions
    values2 = np.concatenate([values, values], axis=3)
    values2[:, 0, :, 3:] = 10.0
    values2[:, 0, :, 3] = np.array([0.5, -0.5, 0.5])[:, None]
    pieces2 = region_pieces(values2, [np.arange(3), np.arange(3, 6)], 0.0)
    # the frame's part with s <= 0.5: total minus the hole, both clipped at s = 0.5
    tri_part = 0.5 - 0.5 * 0.5**2  # {s <= 0.5} of the triangle
    hole_part = 0.5 * 0.7**2 - 0.5 * 0.3**2  # {s <= 0.5} of the hole (s from 0.1)
    assert pieces2.area_st.sum() == pytest.approx(tri_part - hole_part, rel=1e-12)
    assert segment_owner(pieces2.offsets).size == pieces2.points.shape[0]
