"""The screened orientation search (friction cones) against the dense evaluation.

:class:`planner.search.FrictionScreen` skips most of the dense product; these tests
check that what it reports is the dense result exactly (the same float32 numbers):
the max-min contact quality per orientation above a floor (and a proof that the others
are below it), the cell bound, the refinement's objective, and whole searches, for a
prototype with friction (``precision3``: large facet groups) and a frictionless one
(``barrel7``: simplex groups), both with friction cones on the target.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from planner import InvalidInputError
from planner.boundary import boundary_surface
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh, mesh_from_arrays
from planner.search import (
    DenseLevels,
    FrictionScreen,
    OrientationEvaluator,
    ScreenedLevels,
    search_orientations,
)
from planner.so3 import initial_cells
from planner.synthesis import synthesize_contacts

PROTOTYPES = ["precision3", "barrel7", "power7f"]


@pytest.fixture(scope="module")
def meshes():
    """The box for the small prototypes; for the whole-hand ``power7f`` (1286 facets in
    42 groups of 297 slots: the dense oracle is 15x wider) a 12-sided cylinder, tilted."""
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.09, sections=12)
    cyl.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 0, 0]))
    box = load_mesh("objects/box.stl")
    return {"power7f": mesh_from_arrays(cyl.vertices, cyl.faces), "box": box}


def _mesh(meshes, name):
    return meshes.get(name, meshes["box"])


def _evaluator(name, mesh, friction=(0.5, 6)):
    proto = load_prototype(name)
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=friction)
    return ggp, surface, OrientationEvaluator(ggp, surface, 0.25 * ggp.quality, mesh.face_areas)


def _nearby(rng, n, spread):
    """``n`` rotations around a random one (a batch of neighbours, as in the grid)."""
    centre = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
    axes = rng.normal(size=(n, 3))
    axes *= (spread * rng.uniform(size=n) / np.linalg.norm(axes, axis=1))[:, None]
    return np.array([centre @ Rotation.from_rotvec(a).as_matrix() for a in axes])


@pytest.mark.parametrize("name", PROTOTYPES)
def test_screened_values_are_the_dense_ones_above_the_floor(name, meshes):
    ggp, surface, ev = _evaluator(name, _mesh(meshes, name))
    rng = np.random.default_rng(3)
    screen = FrictionScreen(ev)
    radius = 0.2
    offsets = ev.face_slack + np.float32(radius) * ev.lipschitz
    for batch in range(6):  # neighbours, then far jumps: the assignments go stale
        rotations = (
            _nearby(rng, 8, 0.3)
            if batch < 4
            else Rotation.random(8, random_state=batch).as_matrix()
        )
        dense = ev.evaluate(rotations, radius=radius)
        rows = ev.rotated_rows(rotations)
        order = np.sort(dense.lower)
        for floor in (-np.inf, order[2], order[5], order[-1] + 1.0):
            value, upper, bound = screen.values(rows, np.full(8, floor), bound_offsets=offsets)
            exact = np.isfinite(value)
            assert np.array_equal(exact, dense.lower > floor)
            assert np.array_equal(value[exact], dense.lower[exact])  # bit for bit
            assert np.all(upper >= dense.lower) and np.all(bound >= dense.upper)
        # The cell bound (cq + slack) is another objective of the same form.
        for floor in (-np.inf, float(np.median(dense.upper))):
            value, upper, _ = screen.values(rows, np.full(8, floor), offsets)
            exact = np.isfinite(value)
            assert np.array_equal(exact, dense.upper > floor)
            assert np.array_equal(value[exact], dense.upper[exact])
            assert np.all(upper >= dense.upper)


_DENSE_GRIDS: dict = {}


def _dense_grid(name, box):  # noqa: ANN001, ANN202
    """The evaluator, a coarse grid and its dense evaluation, by `evaluate` and as a
    `DenseLevels` level (the same numbers), computed once per prototype for the tests
    of this module (power7f's dense oracle is the slow part)."""
    if name not in _DENSE_GRIDS:
        _, _, ev = _evaluator(name, box)
        cells = initial_cells(4)
        dense = ev.evaluate(cells.rotations(), radius=float(cells.radius().max()))
        dense_lv = DenseLevels(ev).level(cells)
        assert np.array_equal(dense_lv.lower, dense.lower)
        assert np.array_equal(dense_lv.upper, dense.upper)
        _DENSE_GRIDS[name] = (ev, cells, dense, dense_lv)
    return _DENSE_GRIDS[name]


def _grid_level(name, box):  # noqa: ANN001, ANN202
    """A coarse grid, evaluated densely and as a (new) screened level of 16 kept cells."""
    ev, cells, dense, _ = _dense_grid(name, box)
    levels = ScreenedLevels(ev, keep=16)
    return ev, cells, dense, levels, levels.level(cells)


@pytest.mark.parametrize("name", PROTOTYPES)
def test_top_orientation_values_match_the_dense_evaluation(name, meshes):
    """A grid level through the screen: the best cells exactly, the rest shown below."""
    ev, cells, dense, levels, lv = _grid_level(name, _mesh(meshes, name))
    exact = np.isfinite(lv.lower)
    assert np.array_equal(lv.lower[exact], dense.lower[exact])
    assert np.all(dense.lower[~exact] <= levels.floor)  # every cell above it is exact
    top = np.sort(dense.lower)[::-1][:16]
    top = top[top > levels.floor]  # (ties at the floor stay unresolved)
    assert top.size >= 8
    assert np.array_equal(np.sort(lv.lower)[::-1][: top.size], top)
    assert lv.lower.max() == dense.lower.max()
    assert np.all(lv.ubl >= dense.lower) and np.all(lv.upper >= dense.upper)
    assert lv.cert == dense.upper.max()  # the certificate's number, exactly
    # Resolving below the floor makes more cells exact, with the dense values.
    floor = float(np.quantile(dense.lower, 0.5))
    levels.resolve([lv], floor)
    exact = np.isfinite(lv.lower)
    assert np.all(exact[dense.lower > floor])
    assert np.array_equal(lv.lower[exact], dense.lower[exact])


@pytest.mark.parametrize("name", PROTOTYPES)
def test_branch_and_bound_decisions_match_the_dense_evaluation(name, meshes):
    """Which cells the branch and bound keeps, and the next level's values."""
    ev, cells, dense, levels, lv = _grid_level(name, _mesh(meshes, name))
    dense_lv = _dense_grid(name, _mesh(meshes, name))[3]

    def dense_levels_alive(_lv, idx, thr, limit):
        return DenseLevels(ev).alive(dense_lv, idx, thr, limit)

    idx = np.arange(len(cells))
    for thr in np.quantile(dense.upper, [0.0, 0.3, 0.7, 0.99]) - 1e-9:
        want = dense.upper > thr
        assert np.array_equal(levels.alive(lv, idx, float(thr), idx.size), want)
        # With a limit below the count it may stop early (None), never with a wrong mask.
        few = levels.alive(lv, idx, float(thr), int(want.sum()) - 1)
        assert few is None or np.array_equal(few, want)
        assert dense_levels_alive(lv, idx, float(thr), int(want.sum()) - 1) is None
        enough = levels.alive(lv, idx, float(thr), int(want.sum()))
        assert enough is not None and np.array_equal(enough, want)
    keep = np.flatnonzero(dense.upper > np.quantile(dense.upper, 0.9))
    children = cells.subset(keep).children()
    dense_c = ev.evaluate(children.rotations(), radius=float(children.radius().max()))
    lc = levels.level(children)
    exact = np.isfinite(lc.lower)
    assert np.array_equal(lc.lower[exact], dense_c.lower[exact])
    assert np.all(dense_c.lower[~exact] <= levels.floor)
    assert lc.cert == dense_c.upper.max()


@pytest.mark.parametrize("name", PROTOTYPES)
def test_refinement_objective_is_the_dense_one(name, meshes):
    ggp, surface, ev = _evaluator(name, _mesh(meshes, name))
    levels = ScreenedLevels(ev, keep=16)
    rng = np.random.default_rng(7)
    start = Rotation.random(random_state=11).as_matrix()
    path = [start]
    for step in rng.normal(scale=0.05, size=(40, 3)):  # a wandering path, as Nelder-Mead
        path.append(path[-1] @ Rotation.from_rotvec(step).as_matrix())
    path += list(Rotation.random(5, random_state=5).as_matrix())  # and far jumps
    rotations = np.array(path)
    dense = ev.evaluate(rotations).lower
    assert np.array_equal(levels.lowers(rotations), dense)


def _same(a, b):
    # Every figure of the certificates, except the seconds of their curves.
    assert dataclasses.replace(a.certificate, curve=()) == dataclasses.replace(
        b.certificate, curve=()
    )
    assert [c[1:] for c in a.certificate.curve] == [c[1:] for c in b.certificate.curve]
    assert len(a.top) == len(b.top)
    for x, y in zip(a.top, b.top, strict=True):
        assert np.array_equal(x.rotation, y.rotation)
        assert x.objective == y.objective and x.area == y.area
        assert np.array_equal(x.rows, y.rows)


@pytest.mark.parametrize("name", PROTOTYPES)
@pytest.mark.parametrize("objective", ["quality", "area"])
def test_screened_search_gives_the_dense_answers(name, objective, meshes):
    box = _mesh(meshes, name)
    proto = load_prototype(name)
    ggp = proto.generalize()
    surface = boundary_surface(box, torque_scale=proto.torque_scale, friction=(0.5, 6))
    kw = dict(objective=objective, covering_deg=40, top_k=2, refine_iterations=120)
    dense = search_orientations(ggp, surface, box.face_areas, method="dense", **kw)
    fast = search_orientations(ggp, surface, box.face_areas, method="screened", **kw)
    _same(dense, fast)


def test_screened_branch_and_bound_gives_the_dense_answers():
    """The prototype's own object: cells are pruned and split, the bound is tight."""
    mesh = load_mesh("objects/prototype_barrel.stl")
    proto = load_prototype("barrel3f")
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=(0.5, 6))
    kw = dict(covering_deg=40, top_k=2, refine_iterations=120, bnb_budget=1024)
    dense = search_orientations(ggp, surface, mesh.face_areas, method="dense", **kw)
    fast = search_orientations(ggp, surface, mesh.face_areas, method="screened", **kw)
    _same(dense, fast)


def test_frictionless_candidates_keep_the_dense_path(meshes):
    box = meshes["box"]
    proto = load_prototype("barrel7")
    ggp = proto.generalize()
    surface = boundary_surface(box, torque_scale=proto.torque_scale)
    with pytest.raises(InvalidInputError, match="friction cones"):
        search_orientations(ggp, surface, box.face_areas, method="screened")
    with pytest.raises(InvalidInputError, match="method"):
        search_orientations(ggp, surface, box.face_areas, method="fast")
    auto = synthesize_contacts(box, proto, covering_deg=40, top_k=2)
    dense = synthesize_contacts(box, proto, covering_deg=40, top_k=2, method="dense")
    assert [g.quality for g in auto.grasps] == [g.quality for g in dense.grasps]
