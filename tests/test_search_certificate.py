"""The certificate's pair-wise cell bound (``CellBound.bound_above``) and its use after
the search (``planner.search.bnb.tighten``).

Both directions: soundness against dense sampling of cells (rotations and points of
the face pieces, the oracle ``GeneralizedPrototype.contact_qualities`` in float64), with
cells where the sampled maximum comes within 1e-3 of the bound; exactness of the early
exit against the bound computed in full; and the certificate of a search on the box,
against the same formula evaluated independently over the cells left open, tighter
than the Lipschitz certificate and never beaten by an exhaustive finer search.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from search_cells import cell_rotations, exhaustive_best, face_piece_wrenches, setup

from planner import InvalidInputError
from planner.boundary import VERTEX, boundary_surface
from planner.grasp_prototype import load_prototype
from planner.mesh import load_mesh
from planner.search import OrientationEvaluator, search_orientations
from planner.search.cellbound import CellBound
from planner.search.evaluator import SCREEN_MARGIN
from planner.so3 import initial_cells
from planner.wrench import rotation_block


@pytest.fixture(scope="module")
def box():
    return load_mesh("objects/box.stl")


def _max_min(ggp, wrenches, rotations):
    """The largest sampled max-min contact quality over the rotations (float64)."""
    return max(
        float(ggp.contact_qualities(wrenches @ rotation_block(r).T).max(axis=0).min())
        for r in rotations
    )


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_cell_bounds_hold_over_cells_and_face_pieces(name, box):
    """Every cell's bound is above the max-min contact quality at every sampled rotation
    of the cell, with the face candidates anywhere on their faces."""
    proto, ggp, surface, ev = setup(name, box)
    bound = CellBound(ev)
    rng = np.random.default_rng(11)
    for radius in (0.05, 0.35):
        for centre in Rotation.random(2, random_state=int(1e3 * radius)).as_matrix():
            b, _ = bound.bound_above(centre, radius, -np.inf)
            rots = cell_rotations(rng, centre, radius, 8)
            worst = _max_min(ggp, surface.wrenches, rots)
            for _ in range(2):  # other points of the face pieces
                w = face_piece_wrenches(box, surface, proto, rng, (0.5, 6))
                worst = max(worst, _max_min(ggp, w, rots))
            assert worst <= b + 1e-9, f"radius {radius}: sampled {worst:.5f} > bound {b:.5f}"


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_cell_bounds_hold_where_they_are_nearly_reached(name, box):
    """Candidates without pieces (vertices), small cells: the bound is never below a
    sampled value, and some cell's sampled maximum comes within 1e-3 of its bound (so
    a bound 1e-3 too low, or a spread term missing, fails here)."""
    proto, ggp, surface, ev = setup(name, box, keep=[VERTEX])
    bound = CellBound(ev, pieces=False)
    rng = np.random.default_rng(12)
    closest = np.inf
    radius = 0.02
    for centre in Rotation.random(12, random_state=13).as_matrix():
        b, _ = bound.bound_above(centre, radius, -np.inf)
        worst = _max_min(ggp, surface.wrenches, cell_rotations(rng, centre, radius, 30))
        assert worst <= b + 1e-9
        closest = min(closest, b - worst)
    assert closest < 1e-3, f"the closest sampled value is {closest:.5f} below its bound"


def _full(bound, ev, centre, radius):
    """``min_i max_m min(C, U)`` over every candidate, no early exit (the definition),
    with ``C`` checked against the float64 cq at the centre plus the same offsets."""
    rows = ev.rotated_rows(centre[None], exact=True)[0]
    cheap = np.array([bound._contact_cheap(i, rows, radius) for i in range(ev.n_contacts)])
    cq = ev.contact_values(centre[None], exact=True)[0]
    assert np.all(cheap >= cq + bound._slack + radius * bound._lip)  # float32, widened
    assert np.all(cheap <= cq + bound._slack + radius * bound._lip + 2 * SCREEN_MARGIN)
    return float(np.minimum(cheap, bound.contact_bounds(centre, radius)).max(axis=1).min())


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_early_exit_is_exact(name, box):
    """``bound_above(floor)`` is ``max(floor, B)`` with ``B`` the bound over every
    candidate; and ``B`` is below both the Lipschitz cell bound and the pair-wise one."""
    proto, ggp, surface, ev = setup(name, box)
    bound = CellBound(ev)
    for radius in (0.1, 0.3):
        centres = Rotation.random(3, random_state=17).as_matrix()
        cheap = ev.evaluate(centres, radius=radius, area=False).upper
        for centre, up in zip(centres, cheap, strict=True):
            full = _full(bound, ev, centre, radius)
            assert full <= up + SCREEN_MARGIN
            assert full <= bound.cell(centre, radius) + 1e-12
            for floor in (-np.inf, full - 0.05, full - 1e-6, full + 1e-6, full + 0.05):
                for first in range(ev.n_contacts):  # any contact first: the same value
                    got, _ = bound.bound_above(centre, radius, floor, first)
                    assert got == pytest.approx(max(floor, full), abs=1e-12), (floor, first)


def test_running_floor_keeps_the_largest_bound(box):
    """``bounds_above(running=True)`` (a cell's floor: the largest bound before it in
    its block) has the same maximum as the bounds themselves, and is never below them."""
    proto, ggp, surface, ev = setup("barrel7", box)
    bound = CellBound(ev)
    rotations = Rotation.random(80, random_state=19).as_matrix()  # two blocks
    every = bound.bounds_above(rotations, 0.2, -np.inf)
    running = bound.bounds_above(rotations, 0.2, -np.inf, running=True)
    assert running.max() == every.max()
    assert np.all(running >= every)
    assert np.count_nonzero(running > every) > 0  # the floor did skip work


def test_certificate_is_the_pair_wise_bound_of_the_open_cells(box):
    """The box, barrel7, a 40-degree grid left open (no splitting budget), one round:
    the certificate is the pair-wise bound's maximum over the grid, recomputed here cell
    by cell in full; the answers are the same with and without it."""
    proto = load_prototype("barrel7")
    ggp = proto.generalize()
    surface = boundary_surface(box, torque_scale=proto.torque_scale)
    kw = dict(covering_deg=40, top_k=2, refine_iterations=120, bnb_budget=0)
    cells = initial_cells(4)
    loose = search_orientations(ggp, surface, box.face_areas, tight_cells=0, **kw)
    tight = search_orientations(ggp, surface, box.face_areas, tight_cells=len(cells), **kw)
    for a, b in zip(loose.top, tight.top, strict=True):
        assert np.array_equal(a.rotation, b.rotation) and a.objective == b.objective
    lc, tc = loose.certificate, tight.certificate
    assert tc.best == lc.best and lc.cells_tightened == 0 and tc.cells_tightened == len(cells)
    assert lc.cells_evaluated == len(cells) and lc.cells_pruned == 0
    ev = OrientationEvaluator(ggp, surface, 0.0, box.face_areas)
    bound = CellBound(ev)
    radius = float(cells.radius().max())
    full = np.array([_full(bound, ev, r, radius) for r in cells.rotations()])
    expected = max(min(float(full.max()), lc.upper_bound), tc.best)
    assert tc.upper_bound == pytest.approx(expected, abs=1e-9)
    assert tc.cells_pruned == int(np.count_nonzero(full <= tc.best - SCREEN_MARGIN))
    assert tc.curve[-1][3] == tc.upper_bound
    assert tc.upper_bound < lc.upper_bound - 0.03  # the Lipschitz bound is above it


def test_certificate_is_tighter_than_the_lipschitz_one_and_sound(box):
    """Two rounds (the grid's cells, then their children): the gap is well below the
    Lipschitz certificate's (0.36 against 0.80 when written), and no orientation of an
    exhaustive finer search (17k orientations, a denser surface) beats the upper bound."""
    proto = load_prototype("barrel7")
    ggp = proto.generalize()
    surface = boundary_surface(box, torque_scale=proto.torque_scale)
    kw = dict(covering_deg=40, top_k=2, refine_iterations=120, bnb_budget=0)
    loose = search_orientations(ggp, surface, box.face_areas, tight_cells=0, **kw)
    tight = search_orientations(ggp, surface, box.face_areas, tight_cells=9 * 256, **kw)
    lc, tc = loose.certificate, tight.certificate
    assert tc.cells_tightened == 256 + 8 * (256 - tc.cells_pruned)
    assert tc.gap <= 0.75 * lc.gap, (tc.gap, lc.gap)
    values, exact = exhaustive_best(ggp, box, proto.torque_scale, 0.004, 12, 10000)
    assert values.max() <= tc.upper_bound
    assert max(exact) <= tc.upper_bound


def test_negative_tight_budget_is_refused(box):
    proto = load_prototype("barrel7")
    surface = boundary_surface(box, torque_scale=proto.torque_scale)
    with pytest.raises(InvalidInputError, match="tight_cells"):
        search_orientations(proto.generalize(), surface, box.face_areas, tight_cells=-1)
