"""Convex decomposition: volume coverage, the torus hole, the cache, bad meshes."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from planner.exceptions import InvalidInputError, MeshError
from planner.hand import ConvexDecomposition, coacd_parts, convex_decomposition
from planner.hand import decompose as decompose_module
from planner.isolate import Isolated, stop_server


@pytest.fixture(autouse=True, scope="module")
def _no_child_process_left():
    """CoACD's fork server is a child of this process: stop it after this module (a
    later test may count this process's children)."""
    yield
    stop_server()


R_MAJOR, R_MINOR = 0.04, 0.015


def _torus() -> trimesh.Trimesh:
    return trimesh.creation.torus(
        major_radius=R_MAJOR, minor_radius=R_MINOR, major_sections=16, minor_sections=8
    )


def _l_prism() -> trimesh.Trimesh:
    """An L-shaped prism 6 x 6 x 2 cm with 2 cm thick arms (non-convex)."""
    outline = np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6]], dtype=float) * 0.01
    triangles = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    return trimesh.creation.extrude_triangulation(outline, triangles, height=0.02)


#: No time limits for real CoACD runs in tests: a loaded machine must not turn them
#: into hull fallbacks (the limits' own tests are in test_decompose_isolation.py).
NO_LIMITS = {"part_timeout_s": None, "total_timeout_s": None}


@pytest.fixture(scope="session")
def coacd_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("coacd_cache")


@pytest.fixture(scope="module")
def torus_parts(coacd_cache: Path) -> ConvexDecomposition:
    mesh = _torus()
    return convex_decomposition(mesh.vertices, mesh.faces, cache_dir=coacd_cache, **NO_LIMITS)


def _inside_hulls(points: np.ndarray, parts: ConvexDecomposition) -> np.ndarray:
    """Points inside any part, by the half-spaces of each part's own hull (qhull)."""
    inside = np.zeros(len(points), dtype=bool)
    for v, f in parts.parts:
        hull = trimesh.Trimesh(v, f).convex_hull
        offsets = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
        inside |= np.all(points @ hull.face_normals.T <= offsets + 1e-12, axis=1)
    return inside


def _coverage(mesh: trimesh.Trimesh, parts: ConvexDecomposition) -> tuple[float, float]:
    """(fraction of the mesh's volume covered, volume outside it / mesh volume)."""
    rng = np.random.default_rng(0)
    lo, hi = mesh.bounds
    points = rng.uniform(lo - 0.003, hi + 0.003, size=(60_000, 3))
    in_mesh = mesh.contains(points)  # ray tests on the original mesh: the oracle
    in_parts = _inside_hulls(points, parts)
    return (in_mesh & in_parts).sum() / in_mesh.sum(), (in_parts & ~in_mesh).sum() / in_mesh.sum()


@pytest.mark.parametrize("shape", ["torus", "l_prism"])
def test_parts_cover_volume_and_spill_little(shape: str, coacd_cache: Path) -> None:
    # A mug (planner.objects.shapes.mug(16), threshold 0.03) also passes (cover 0.9997,
    # spill 0.017) but takes 7-50 s on this shared machine, so it is not run here.
    mesh = _torus() if shape == "torus" else _l_prism()
    parts = convex_decomposition(mesh.vertices, mesh.faces, cache_dir=coacd_cache, **NO_LIMITS)
    assert not parts.convex_input and len(parts.parts) >= 2
    assert parts.volume == pytest.approx(mesh.volume)
    cover, spill = _coverage(mesh, parts)
    print(f"{shape}: {len(parts.parts)} parts, cover {cover:.4f}, spill {spill:.4f}")
    assert cover >= 0.97
    assert spill <= 0.05


def _capsule_model(parts: list[tuple[np.ndarray, np.ndarray]]) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="object")
    body.add_freejoint()
    for i, (v, f) in enumerate(parts):
        spec.add_mesh(name=f"part{i}", uservert=v.ravel(), userface=f.ravel())
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"part{i}")
    # A capsule along z through the centre of the hole (hole radius 0.025 m).
    spec.worldbody.add_geom(
        name="rod", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0.05, 0], pos=[0, 0, 0]
    )
    return spec.compile()


def test_capsule_in_torus_hole_collides_only_with_the_hull(
    torus_parts: ConvexDecomposition,
) -> None:
    mesh = _torus()
    for parts, expect_contact in (
        (list(torus_parts.parts), False),
        ([(mesh.vertices, mesh.faces)], True),
    ):
        model = _capsule_model(parts)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        assert (data.ncon > 0) == expect_contact
    # The gap to the parts is about the hole's clearance: the polygonal hole's inner
    # radius (R - r) cos(pi/16) minus the capsule radius, less what the parts spill.
    model = _capsule_model(list(torus_parts.parts))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rod = model.geom("rod").id
    gap = min(
        mujoco.mj_geomDistance(model, data, rod, g, 0.1, None)
        for g in range(model.ngeom)
        if g != rod
    )
    clearance = (R_MAJOR - R_MINOR) * np.cos(np.pi / 16) - 0.012
    print(f"capsule gap {gap * 1e3:.2f} mm, analytic clearance {clearance * 1e3:.2f} mm")
    assert 0.5 * clearance < gap <= clearance + 1e-6


def test_convex_mesh_is_returned_as_is(coacd_cache: Path) -> None:
    box = trimesh.creation.box(extents=(0.03, 0.02, 0.01))
    result = convex_decomposition(box.vertices, box.faces, cache_dir=coacd_cache)
    assert result.convex_input and len(result.parts) == 1
    np.testing.assert_array_equal(result.parts[0][0], box.vertices)
    np.testing.assert_array_equal(result.parts[0][1], box.faces)
    assert result.volume == pytest.approx(0.03 * 0.02 * 0.01)


def test_cache_hit_and_key(
    torus_parts: ConvexDecomposition, coacd_cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    mesh = _torus()

    def must_not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("CoACD ran despite a cached result")

    monkeypatch.setattr(coacd_parts, "run_isolated", must_not_run)
    again = convex_decomposition(mesh.vertices, mesh.faces, cache_dir=coacd_cache)
    assert again.from_cache and again.key == torus_parts.key
    for (v1, f1), (v2, f2) in zip(again.parts, torus_parts.parts, strict=True):
        np.testing.assert_array_equal(v1, v2)
        np.testing.assert_array_equal(f1, f2)
    assert (coacd_cache / f"{torus_parts.key}.npz").is_file()
    with pytest.raises(AssertionError, match="cached"):  # other parameters: other key
        convex_decomposition(mesh.vertices, mesh.faces, cache_dir=coacd_cache, threshold=0.1)
    moved = mesh.vertices + [0.001, 0.0, 0.0]
    with pytest.raises(AssertionError, match="cached"):  # other mesh: other key
        convex_decomposition(moved, mesh.faces, cache_dir=coacd_cache)


def test_meshes_without_volume_raise_mesh_error() -> None:
    square = (
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * 0.01,
        np.array([[0, 1, 2], [0, 2, 3]]),
    )
    double_triangle = (
        np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]]),
        np.array([[0, 1, 2], [0, 2, 1]]),
    )
    line = (np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]]), np.array([[0, 1, 2]]))
    for v, f in (square, double_triangle, line):
        with pytest.raises(MeshError, match="no volume"):
            convex_decomposition(v, f, use_cache=False)


def test_open_mesh_cannot_be_decomposed() -> None:
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    with pytest.raises(MeshError, match="not closed"):
        convex_decomposition(box.vertices, box.faces[:-2], use_cache=False)


def test_closed_mesh_with_a_non_manifold_edge_is_accepted(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Two cubes touching along one edge (like a mug's handle on its cup): closed."""
    a = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    b = a.copy()
    b.apply_translation((0.02, 0.02, 0.0))
    both = trimesh.util.concatenate([a, b])
    both.merge_vertices()
    assert not both.is_watertight  # trimesh rejects the shared edge (4 faces on it)
    calls = []

    def fake(fn, v, f, params, **kwargs):
        calls.append(len(f))
        return Isolated(True, [(a.vertices, a.faces), (b.vertices, b.faces)], "ok", "", 0.0, 0)

    monkeypatch.setattr(coacd_parts, "run_isolated", fake)
    result = convex_decomposition(both.vertices, both.faces, use_cache=False)
    assert calls == [24] and len(result.parts) == 2  # one component: joined by the edge
    assert [c.method for c in result.components] == ["coacd"]
    assert result.volume == pytest.approx(2 * 0.02**3)


def test_malformed_arrays_raise_invalid_input() -> None:
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    bad_vertices = box.vertices.copy()
    bad_vertices[0, 0] = np.nan
    cases = [
        (bad_vertices, box.faces),
        (box.vertices[:, :2], box.faces),
        (box.vertices, box.faces + 100),
        (box.vertices, box.faces.astype(float)),
    ]
    for v, f in cases:
        with pytest.raises(InvalidInputError):
            convex_decomposition(v, f, use_cache=False)
    with pytest.raises(InvalidInputError):
        convex_decomposition(box.vertices, box.faces, threshold=0.0)


OBJECTS = Path(__file__).resolve().parents[1] / "objects"


def test_bundled_objects_ship_their_decompositions(tmp_path, monkeypatch):
    """A fresh machine (empty user cache) reads every bundled object's parts from the
    package: no CoACD run, nothing written; an explicit cache folder ignores them."""
    from planner.mesh import load_mesh

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "fresh"))
    shipped = 0
    for path in sorted(OBJECTS.glob("*.stl")):
        mesh = load_mesh(path)
        result = convex_decomposition(mesh.vertices, mesh.faces)
        assert result.convex_input or result.from_cache, f"{path.name}: not shipped"
        shipped += not result.convex_input
    assert shipped >= 5  # the mug, torus, L-bracket, toy plane, hammer, bottle
    assert not (tmp_path / "fresh").exists()
    assert len(list(decompose_module.BUNDLED_CACHE.glob("*.npz"))) == shipped  # no stale ones
    mesh = load_mesh(OBJECTS / "hammer.stl")
    own = convex_decomposition(mesh.vertices, mesh.faces, cache_dir=tmp_path / "own", **NO_LIMITS)
    assert not own.from_cache


def test_shipped_parts_are_what_coacd_makes():
    from planner.mesh import load_mesh

    mesh = load_mesh(OBJECTS / "hammer.stl")
    fresh = convex_decomposition(mesh.vertices, mesh.faces, use_cache=False, **NO_LIMITS)
    assert [c.method for c in fresh.components] == ["coacd"]
    path = decompose_module.BUNDLED_CACHE / f"{fresh.key}.npz"
    with np.load(path) as npz:
        shipped = [(npz[f"v{i}"], npz[f"f{i}"]) for i in range(len(npz.files) // 2)]
    assert len(shipped) == len(fresh.parts)
    for (sv, sf), (fv, ff) in zip(shipped, fresh.parts, strict=True):
        np.testing.assert_allclose(sv, fv, atol=1e-9)
        np.testing.assert_array_equal(sf, ff)


def test_each_refusal_names_one_defect_without_contradiction() -> None:
    """Issue 16 defect 11: a mesh is refused as flat, as not closed (with the count of
    unmatched edges) or as closed but enclosing no volume, never as two of these."""
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    side_open = (box.vertices, box.faces[:-2])  # one square side removed: 4 open edges
    glued = (box.vertices, np.vstack([box.faces[:-2], box.faces[:-2, ::-1]]))
    triangle = (np.array([[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0]], float), np.array([[0, 1, 2]]))
    expected = {
        "not closed (4 directed edges": side_open,
        "closed but encloses no volume": glued,
        "it is flat": triangle,
    }
    for phrase, (v, f) in expected.items():
        with pytest.raises(MeshError) as info:
            convex_decomposition(v, f, use_cache=False)
        message = str(info.value)
        assert phrase in message
        others = [p for p in ("not closed", "closed but", "flat") if p not in phrase]
        assert not any(p in message for p in others), message
