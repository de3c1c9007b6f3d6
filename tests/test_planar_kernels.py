"""The search kernels (:mod:`planner.planar.kernels`) against the exact closed forms.

The oracle is the per-feature path of :mod:`planner.planar.regions` and
:mod:`planner.planar.connected` (rotated normals, ``edge_maxima``, ``vertex_maxima``,
``edge_intervals``, ``vertex_cover``, ``merged_sizes``), itself tested against dense
scans in ``test_planar_regions.py``. The pruned searches are tested against full grids.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner.planar.connected import boundary_sequence
from planner.planar.grasp_prototype import load_prototype
from planner.planar.kernels import search_kernels
from planner.planar.orientation_search import (
    branch_and_bound,
    contact_lipschitz,
    contact_values,
    grid_branch_and_bound,
    kernel_values,
    stack_contacts,
)
from planner.planar.polygon import load_polygon
from planner.planar.regions import facet_normals, rotated_normals, vertex_cover, vertex_intervals

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"
PROTOS = {
    "optimal": load_prototype(OBJECTS / "prototype_pentagon.json"),
    "midedge": load_prototype(OBJECTS / "prototype_pentagon_midedge.json"),
}
NAMES = ["triangle", "l_shape", "star", "near_circle", "near_perturbed", "thin_rectangle"]


def _setup(proto_name, name, vertices):
    proto = PROTOS[proto_name]
    curve = proto.curve_of(load_polygon(OBJECTS / f"{name}.json"))
    seq = boundary_sequence(curve, vertices)
    stacked = stack_contacts([facet_normals(proto.ggp, i) for i in range(proto.ggp.n_contacts)])
    return proto, curve, seq, stacked, search_kernels(stacked, curve, seq, vertices)


@pytest.mark.parametrize("proto_name", list(PROTOS))
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("vertices", [True, False])
def test_contact_quality_kernel_matches_the_closed_forms(proto_name, name, vertices, rng):
    proto, curve, seq, stacked, kernels = _setup(proto_name, name, vertices)
    thetas = rng.uniform(0, 2 * np.pi, 257)
    ref = contact_values(stacked, curve, "contact_quality", 0.0, seq, vertices, thetas, 512)
    got = kernel_values(kernels, "contact_quality", 0.0, thetas, 512)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize("proto_name", list(PROTOS))
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("vertices", [True, False])
@pytest.mark.parametrize("fraction", [0.0, 0.25, 0.75])
def test_region_size_kernel_matches_the_closed_forms(proto_name, name, vertices, fraction, rng):
    proto, curve, seq, stacked, kernels = _setup(proto_name, name, vertices)
    q = fraction * proto.quality
    thetas = rng.uniform(0, 2 * np.pi, 257)
    relax = rng.uniform(0.0, 0.2, (thetas.size, stacked.shape[0]))  # some thresholds < 0
    for r in (None, relax):
        ref = contact_values(stacked, curve, "region_size", q, seq, vertices, thetas, 512, r)
        got = kernel_values(kernels, "region_size", q, thetas, 512, r)
        np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
        ok = np.isfinite(ref)
        assert ok.any()
        np.testing.assert_allclose(got[ok], ref[ok], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["triangle", "star", "l_shape"])
def test_relaxed_sizes_bound_every_orientation_within_the_radius(name, rng):
    """The pruning theorem: sizes at ``q - K_i r`` at ``c`` bound sizes at ``q`` within ``r``."""
    proto, _, _, stacked, kernels = _setup("optimal", name, True)
    k_i = contact_lipschitz(stacked)
    q = 0.25 * proto.quality
    for r in (0.002, 0.02, 0.2):
        centres = rng.uniform(0, 2 * np.pi, 64)
        bound = kernels.region_size(centres, q, np.broadcast_to(r * k_i, (64, k_i.size)))
        for offset in np.linspace(-r, r, 9):
            sizes = kernels.region_size(centres + offset, q)
            assert np.all(sizes <= bound + 1e-12)


def test_contact_lipschitz_bounds_the_contact_quality_change(rng):
    proto, _, _, stacked, kernels = _setup("optimal", "star", True)
    k_i = contact_lipschitz(stacked)
    thetas = rng.uniform(0, 2 * np.pi, 200)
    delta = rng.uniform(-0.05, 0.05, 200)
    change = np.abs(kernels.contact_quality(thetas + delta) - kernels.contact_quality(thetas))
    assert np.all(change <= np.abs(delta)[:, None] * k_i[None, :] + 1e-12)
    assert np.max(change / np.abs(delta)[:, None]) > 0.3 * np.max(k_i)  # not vacuous


def test_vertex_cover_relaxes_negative_thresholds_to_the_whole_arc():
    proto, curve, *_ = _setup("optimal", "star", True)
    m = rotated_normals(facet_normals(proto.ggp, 0), [0.3, 1.7])
    lo, hi = vertex_cover(m, curve, np.array([0.1, -0.1]))
    ref_lo, ref_hi = vertex_intervals(m[:1], curve, 0.1)
    np.testing.assert_array_equal(lo[:1], ref_lo)
    np.testing.assert_array_equal(hi[:1], ref_hi)
    np.testing.assert_allclose(lo[1], curve.vertex_phi0, atol=1e-15)
    np.testing.assert_allclose(hi[1], curve.vertex_phi0 + curve.vertex_sweep, atol=1e-15)


@pytest.mark.parametrize("n", [7, 64, 1800, 1801])
def test_grid_branch_and_bound_finds_the_first_grid_maximizer(n, rng):
    """A Lipschitz test function with a tie: the pruned answer is ``np.argmax``'s."""
    k = np.arange(n)
    x = 2 * np.pi * k / n
    values = np.cos(3 * x) + 0.3 * np.sin(7 * x)
    values[[n // 3, 2 * n // 3]] = values.max() + 0.5  # an exact tie: the first one wins
    lipschitz = 3 + 0.3 * 7 + 0.5 * n  # the spike is steep on the grid

    def f(idx, h):
        return values[idx] + lipschitz * (2 * np.pi / n) * h * (h > 0)

    top, _, best, value = grid_branch_and_bound(f, n)
    assert best == int(np.argmax(values)) and value == values.max()
    assert top.size <= n


def test_grid_branch_and_bound_reports_no_finite_point():
    top, profile, _, value = grid_branch_and_bound(lambda k, h: np.full(k.size, -np.inf), 100)
    assert value == -np.inf and np.all(profile == -np.inf) and top.size > 0


def test_branch_and_bound_with_contact_constants_is_within_its_gap():
    """Per-contact constants: the answer is within ``max K * radius`` of a fine grid."""
    k_i = np.array([1.0, 2.0])

    def f(t):
        return np.stack([np.sin(t), 0.5 * np.cos(2 * t) + 0.2], axis=1)

    grid = np.linspace(0, 2 * np.pi, 200001)
    best = float(f(grid).min(axis=1).max())
    _, _, theta, value, radius = branch_and_bound(f, 720, k_i)
    assert radius <= np.pi / 720
    assert best - 2.0 * radius - 1e-12 <= value <= best + 1e-12
    assert float(f(np.array([theta])).min()) == pytest.approx(value, abs=1e-15)
