"""Exact regions and contact-quality maxima against brute-force oracles.

The oracle rotates the *polygon* (points and normals) and evaluates the core's
``contact_wrenches`` and ``GeneralizedPrototype.contact_quality`` on a dense scan, with
bisection at every sign change: it shares no code with the closed forms under test,
which rotate the facet normals instead.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner import contact_wrenches
from planner.planar.connected import (
    boundary_sequence,
    merged_sizes,
    region_centre,
    sequence_pieces,
)
from planner.planar.grasp_prototype import load_prototype
from planner.planar.polygon import load_polygon
from planner.planar.regions import (
    constraint_set,
    contact_regions,
    edge_intervals,
    edge_maxima,
    facet_normals,
    rotated_normals,
    vertex_intervals,
    vertex_maxima,
)
from planner.planar.synthesis import rotation

OBJECTS = Path(__file__).resolve().parents[1] / "objects" / "planar"
PROTO = load_prototype(OBJECTS / "prototype_pentagon.json")
CASES = [("near_perturbed", 0.3), ("l_shape", 2.0), ("star", 4.0), ("triangle", 5.5)]


def _oracle_cq(i, theta, points, normals):
    r = rotation(theta)
    w = contact_wrenches(points @ r.T, normals @ r.T, torque_scale=PROTO.torque_scale)
    return PROTO.ggp.contact_quality(i, w)


def _edge_cq(i, theta, curve, e, s):
    s = np.atleast_1d(s)
    pts = curve.edge_start[e] + s[:, None] * curve.edge_dir[e]
    return _oracle_cq(i, theta, pts, np.repeat(curve.edge_normal[e][None], s.size, 0))


def _vertex_cq(i, theta, curve, k, phi):
    phi = np.atleast_1d(phi)
    pts = np.repeat(curve.vertex_point[k][None], phi.size, 0)
    return _oracle_cq(i, theta, pts, np.stack([np.cos(phi), np.sin(phi)], axis=1))


def _bisect(f, a, b, fa):
    """Root of the sign change of ``f`` between ``a`` (value ``fa``) and ``b``."""
    for _ in range(80):
        mid = 0.5 * (a + b)
        if (f(mid) >= 0) == fa:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


def _scan_interval(g, a, b, n=4001):
    """Brute-force ``{x in [a, b] : g(x) >= 0}`` as (lo, hi) or None (one interval)."""
    x = np.linspace(a, b, n)
    ok = g(x) >= 0
    if not ok.any():
        return None
    first, last = np.flatnonzero(ok)[[0, -1]]
    scalar = lambda t: float(g(np.array([t]))[0])  # noqa: E731
    lo = a if first == 0 else _bisect(scalar, x[first - 1], x[first], False)
    hi = b if last == n - 1 else _bisect(scalar, x[last], x[last + 1], True)
    return lo, hi


@pytest.mark.parametrize(("name", "theta"), CASES)
@pytest.mark.parametrize("fraction", [0.25, 0.75])
def test_edge_region_endpoints_match_brute_force(name, theta, fraction):
    curve = PROTO.curve_of(load_polygon(OBJECTS / f"{name}.json"))
    q = fraction * PROTO.quality
    found = 0
    for i in range(PROTO.ggp.n_contacts):
        lo, hi = edge_intervals(rotated_normals(facet_normals(PROTO.ggp, i), [theta]), curve, q)
        for e in range(curve.n_edges):
            ref = _scan_interval(
                lambda s, i=i, e=e: _edge_cq(i, theta, curve, e, s) - q, 0.0, curve.edge_length[e]
            )
            if ref is None:
                assert hi[0, e] < lo[0, e]
                continue
            found += 1
            assert abs(lo[0, e] - ref[0]) < 1e-9 and abs(hi[0, e] - ref[1]) < 1e-9
    assert found > 0


@pytest.mark.parametrize(("name", "theta"), CASES)
def test_vertex_region_endpoints_match_brute_force(name, theta):
    curve = PROTO.curve_of(load_polygon(OBJECTS / f"{name}.json"))
    q = 0.25 * PROTO.quality
    found = 0
    for i in range(PROTO.ggp.n_contacts):
        lo, hi = vertex_intervals(rotated_normals(facet_normals(PROTO.ggp, i), [theta]), curve, q)
        for k in range(curve.n_vertices):
            a = curve.vertex_phi0[k]
            ref = _scan_interval(
                lambda p, i=i, k=k: _vertex_cq(i, theta, curve, k, p) - q,
                a,
                a + curve.vertex_sweep[k],
            )
            if ref is None:
                assert hi[0, k] < lo[0, k]
                continue
            found += 1
            assert abs(lo[0, k] - ref[0]) < 1e-9 and abs(hi[0, k] - ref[1]) < 1e-9
    assert found > 0


@pytest.mark.parametrize(("name", "theta"), CASES)
def test_maxima_are_exact_against_dense_scans(name, theta):
    curve = PROTO.curve_of(load_polygon(OBJECTS / f"{name}.json"))
    n = 20001
    for i in range(PROTO.ggp.n_contacts):
        m = rotated_normals(facet_normals(PROTO.ggp, i), [theta])
        slope = curve.torque_scale * np.max(np.abs(m[0, :, 2]))
        value, arg = edge_maxima(m, curve)
        for e in range(curve.n_edges):
            s = np.linspace(0, curve.edge_length[e], n)
            scan = _edge_cq(i, theta, curve, e, s).max()
            assert scan <= value[0, e] + 1e-12
            assert value[0, e] - scan <= slope * curve.edge_length[e] / (n - 1) + 1e-12
            assert _edge_cq(i, theta, curve, e, arg[0, e])[0] == pytest.approx(
                value[0, e], abs=1e-12
            )
        value, arg = vertex_maxima(m, curve)
        for k in range(curve.n_vertices):
            phi = curve.vertex_phi0[k] + np.linspace(0, curve.vertex_sweep[k], n)
            scan = _vertex_cq(i, theta, curve, k, phi).max()
            assert scan <= value[0, k] + 1e-12
            # |d cq / d phi| <= |m_j| |dw/dphi| <= |m_j| sqrt(1 + (lam |v|)^2)
            rate = np.max(np.linalg.norm(m[0], axis=1)) * np.hypot(
                1.0, curve.torque_scale * np.linalg.norm(curve.vertex_point[k])
            )
            assert value[0, k] - scan <= rate * curve.vertex_sweep[k] / (n - 1) + 1e-12
            got = _vertex_cq(i, theta, curve, k, arg[0, k])[0]
            assert got == pytest.approx(value[0, k], abs=1e-12)
            assert curve.vertex_phi0[k] - 1e-12 <= arg[0, k]
            assert arg[0, k] <= curve.vertex_phi0[k] + curve.vertex_sweep[k] + 1e-12


def test_prototype_contacts_lie_in_their_own_regions():
    """Paper property 2: for q <= Q_proto the prototype is in GGP(TS, q)."""
    regions = contact_regions(PROTO.ggp, PROTO.curve, 0.75 * PROTO.quality)
    for i, (e, s) in enumerate(zip(PROTO.edges, PROTO.s, strict=True)):
        mine = [r for r in regions if r.contact == i and r.kind == "edge" and r.feature == e]
        assert any(r.lo - 1e-12 <= s <= r.hi + 1e-12 for r in mine)


def test_constraint_set_is_the_set_of_contact_quality_at_least_q(rng):
    q = 0.75 * PROTO.quality
    x = rng.uniform(-np.pi, np.pi, 4000)
    tau = rng.uniform(-1.2, 1.2, 4000)
    w = np.stack([np.cos(x), np.sin(x), tau], axis=1)
    for i in range(PROTO.ggp.n_contacts):
        lo, hi = constraint_set(PROTO.ggp, i, q, x)
        inside = (tau >= lo) & (tau <= hi)
        cq = PROTO.ggp.contact_quality(i, w)
        margin = np.abs(cq - q) > 1e-9
        np.testing.assert_array_equal(inside[margin], (cq >= q)[margin])
        assert inside.any()


def test_merged_sizes_analytic():
    # positions 0..3 on a cycle; 0 joins 3 (wrap) and 3 joins 2: the chain 2-3-0
    size = np.array([[1.0, 2.0, 0.5, 4.0]])
    joins = np.array([[True, False, False, True]])
    full = np.ones_like(joins)
    assert merged_sizes(size, joins, full)[0] == pytest.approx(0.5 + 4.0 + 1.0)
    assert merged_sizes(size, np.zeros_like(joins), full)[0] == pytest.approx(4.0)
    assert merged_sizes(size, np.ones_like(joins), full)[0] == pytest.approx(7.5)
    assert merged_sizes(0 * size, joins, ~full)[0] == -np.inf


def test_regions_merge_across_a_vertex_only_where_the_curve_is_continuous():
    curve = PROTO.curve_of(load_polygon(OBJECTS / "l_shape.json"))
    seq = boundary_sequence(curve)
    assert seq.kinds.size == curve.n_edges + curve.n_vertices
    m = rotated_normals(facet_normals(PROTO.ggp, 0), np.linspace(0, 2 * np.pi, 64))
    size, joins, _, _ = sequence_pieces(
        seq, curve, edge_intervals(m, curve, 0.0), vertex_intervals(m, curve, 0.0)
    )
    # two consecutive edges (across the reflex vertex) never join
    same_kind = np.roll(seq.kinds, 1) == seq.kinds
    assert same_kind.sum() == 1 and not joins[:, same_kind].any()


def test_region_centre_halves_a_region_that_wraps_past_position_zero():
    """Synthetic curve: positions 3 (edge), 0 (vertex), 1 (edge) form one region."""
    curve = PROTO.curve
    seq = boundary_sequence(curve)
    f = seq.kinds.size
    size = np.zeros((1, f))
    joins = np.zeros((1, f), bool)
    full = np.zeros((1, f), bool)
    lo = np.zeros((1, f))
    last, first, second = f - 1, 0, 1  # V0 (last), E0, V1 in the cyclic order
    size[0, [last, first, second]] = [0.01, 0.03, 0.005]
    full[0, [last, first, second]] = True
    joins[0, [first, second]] = True
    lo[0, [last, first, second]] = [1.0, 0.002, 2.0]
    pos, param, total = region_centre(size, joins, lo, full, seq, curve)
    assert total == pytest.approx(0.045)
    # half = 0.0225: 0.01 on V0, then 0.0125 into E0, which starts at lo = 0.002
    assert pos == first and param == pytest.approx(0.002 + 0.0125)


def _merged_reference(size, joins, full):
    """Plain loops: the largest run of joined pieces on the cycle (two laps)."""
    out = []
    for s, j, ok in zip(size, joins, full, strict=True):
        if not ok.any():
            out.append(-np.inf)
            continue
        run = best = 0.0
        for k in range(2 * s.size):
            run = s[k % s.size] + (run if (j[k % s.size] and k > 0) else 0.0)
            best = max(best, run)
        out.append(min(best, float(s.sum())))
    return np.array(out)


def test_merged_sizes_match_plain_loops(rng):
    for f in (1, 2, 5, 12):
        full = rng.random((300, f)) < 0.7
        size = np.where(full, rng.uniform(0, 1, (300, f)), 0.0)
        joins = (rng.random((300, f)) < 0.5) | (rng.random((300, 1)) < 0.1)
        np.testing.assert_allclose(
            merged_sizes(size, joins, full), _merged_reference(size, joins, full), atol=1e-12
        )
