"""Cell bounds of the orientation search against dense sampling of the cells.

Both directions: a bound below a sampled value fails (soundness), and so does a bound
far above the sampled maximum (tightness). The oracle is independent of the bounds:
``GeneralizedPrototype.contact_qualities`` (float64) of the candidate wrenches rotated by
sampled rotations of each cell, at sampled points of each face piece.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from search_cells import cell_rotations, face_piece_wrenches, setup

from planner.boundary import VERTEX
from planner.mesh import load_mesh
from planner.search.cellbound import CellBound
from planner.wrench import rotation_block


@pytest.fixture(scope="module")
def box():
    return load_mesh("objects/box.stl")


def _sampled(ggp, wrenches, rotations):
    """``(c, M)`` the largest cq of each candidate over the rotations (float64)."""
    return np.max(
        [ggp.contact_qualities(wrenches @ rotation_block(r).T).T for r in rotations], axis=0
    )


def _violations(bound, sampled):
    return int(np.count_nonzero(sampled > bound + 1e-9))


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_pair_bounds_hold_over_cells_and_face_pieces(name, box):
    """Every candidate's bound over a cell and its face piece is above every sampled
    value of it, and the sampled maximum comes within 1e-3 of the bound somewhere."""
    proto, ggp, surface, ev = setup(name, box)
    bound = CellBound(ev)
    rng = np.random.default_rng(1)
    closest = np.inf
    for radius in (1e-4, 0.05, 0.2, 0.35):
        for centre in Rotation.random(3, random_state=int(1e4 * radius)).as_matrix():
            b = bound.contact_bounds(centre, radius)
            rots = cell_rotations(rng, centre, radius, 12)
            worst = _sampled(ggp, surface.wrenches, rots)
            for _ in range(3):  # other points of the face pieces
                w = face_piece_wrenches(box, surface, proto, rng, (0.5, 6))
                worst = np.maximum(worst, _sampled(ggp, w, rots))
            assert _violations(b, worst) == 0, f"radius {radius}"
            cell = bound.cell(centre, radius)
            assert worst.max(axis=1).min() <= cell + 1e-9
            closest = min(closest, float(np.min(b - worst)))
    assert closest < 1e-3  # the bounds are tight somewhere: a shift of 1e-3 would fail


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_rotation_term_is_needed(name, box):
    """Vertex candidates (no piece): without the rotation's spread the bound is below
    sampled values; with it, never (the term is what makes the bound sound)."""
    proto, ggp, surface, ev = setup(name, box, keep=[VERTEX])
    rng = np.random.default_rng(2)
    bad = good = 0
    for centre in Rotation.random(4, random_state=3).as_matrix():
        rots = cell_rotations(rng, centre, 0.2, 12)
        worst = _sampled(ggp, surface.wrenches, rots)
        good += _violations(CellBound(ev).contact_bounds(centre, 0.2), worst)
        bad += _violations(CellBound(ev, rotation_term=False).contact_bounds(centre, 0.2), worst)
    assert good == 0 and bad > 0


@pytest.mark.parametrize("name", ["precision3", "barrel7"])
def test_evaluator_cell_bound_needs_its_radius_term(name, box):
    """The search's own cell bound (``OrientationEvaluator.evaluate(..., radius)``) on
    candidates without slack (vertices and, frictionless, nothing else): every sampled
    rotation of the cell is below it. Deleting its ``radius * lipschitz`` term fails
    here (sampled values above the centre's value)."""
    proto, ggp, surface, ev = setup(name, box, keep=[VERTEX])
    rng = np.random.default_rng(4)
    radius = 0.2
    centres = Rotation.random(8, random_state=5).as_matrix()
    upper = ev.evaluate(centres, radius=radius, area=False).upper
    above = []
    for centre, up in zip(centres, upper, strict=True):
        rots = cell_rotations(rng, centre, radius, 12)
        value = _sampled(ggp, surface.wrenches, rots).max(axis=1).min()
        above.append(value - up)
    assert max(above) <= 1e-5, f"a sampled rotation is {max(above):.4f} above its cell bound"


def test_pair_bounds_are_tight_over_small_cells(box):
    """Tightness: over the sampled contacts (no pieces) at 5 degrees, the bound of the
    max-min contact quality exceeds the sampled maximum by at most 0.5 Q_proto (the
    certificate's target), and by at most half of what the Lipschitz bound adds."""
    proto, ggp, surface, ev = setup("precision3", box, keep=None)
    bound = CellBound(ev, pieces=False)
    rng = np.random.default_rng(6)
    radius = np.radians(5.0)
    centres = Rotation.random(6, random_state=7).as_matrix()
    tight_gap, loose_gap = [], []
    for centre in centres:
        worst = _sampled(ggp, surface.wrenches, cell_rotations(rng, centre, radius, 24))
        sampled = worst.max(axis=1).min()
        tight_gap.append(bound.cell(centre, radius) - sampled)
        # The Lipschitz bound of the same (sampled) candidates: cq + r |a| |w|.
        cq = ev.contact_values(centre[None], exact=True)[0]
        loose_gap.append((cq + radius * ev.lipschitz).max(axis=1).min() - sampled)
    assert min(tight_gap) >= -1e-9
    assert np.median(tight_gap) <= 0.5 * ggp.quality
    assert np.median(tight_gap) <= 0.5 * np.median(loose_gap)
