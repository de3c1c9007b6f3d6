"""Connected independent contact regions along the object boundary curve (sec. 9).

At a convex vertex the boundary curve is continuous: the end of edge ``k``, the vertex's
line contacts and the start of edge ``k+1`` give one unbroken curve of wrenches, so a
region can run from an edge over the vertex onto the next edge (the paper's Fig. 4:
"the region ... overflows onto the edge"). At a reflex vertex the curve jumps. The size
of a connected region is the sum of its pieces' equivalent lengths (edge length, or
vertex angle / ``lam``; see :mod:`planner.planar.regions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.planar.boundary import BoundaryCurve


@dataclass(frozen=True)
class BoundarySequence:
    """Boundary features in order along the boundary curve, with their joins.

    Edge ``k`` is followed by the line-vertex contacts of vertex ``k+1`` when that vertex
    is convex (and vertex contacts are used): the wrench is continuous there, so a region
    can run from the end of edge ``k`` over the vertex onto edge ``k+1``. At reflex
    vertices the curve jumps and regions end.

    Attributes:
        kinds: ``0`` edge, ``1`` vertex, per position ``(F,)``.
        index: Edge index or index into ``curve.vertex_index`` per position ``(F,)``.
    """

    kinds: NDArray[np.intp]
    index: NDArray[np.intp]


def boundary_sequence(curve: BoundaryCurve, vertex_contacts: bool = True) -> BoundarySequence:
    """The cyclic feature order ``E0, V1, E1, V2, ..., E(n-1), V0`` (convex vertices only)."""
    slot = {int(v): k for k, v in enumerate(curve.vertex_index)}
    kinds, index = [], []
    n = curve.n_edges
    for e in range(n):
        kinds.append(0)
        index.append(e)
        v = (e + 1) % n
        if vertex_contacts and v in slot:
            kinds.append(1)
            index.append(slot[v])
    return BoundarySequence(np.asarray(kinds, np.intp), np.asarray(index, np.intp))


def sequence_pieces(
    seq: BoundarySequence,
    curve: BoundaryCurve,
    edge: tuple[NDArray[np.float64], NDArray[np.float64]],
    vertex: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64], NDArray[np.bool_]]:
    """Per-position region pieces ``(T, F)``: equivalent size [m], join-to-previous, lo,
    non-empty."""
    t = edge[0].shape[0]
    f = seq.kinds.size
    lo = np.empty((t, f))
    hi = np.empty((t, f))
    start = np.empty((t, f))
    end = np.empty((t, f))
    scale = np.empty(f)
    is_edge = seq.kinds == 0
    e_idx = seq.index[is_edge]
    lo[:, is_edge], hi[:, is_edge] = edge[0][:, e_idx], edge[1][:, e_idx]
    start[:, is_edge], end[:, is_edge] = 0.0, curve.edge_length[e_idx]
    scale[is_edge] = 1.0
    if vertex is not None and np.any(~is_edge):
        v_idx = seq.index[~is_edge]
        lo[:, ~is_edge], hi[:, ~is_edge] = vertex[0][:, v_idx], vertex[1][:, v_idx]
        start[:, ~is_edge] = curve.vertex_phi0[v_idx]
        end[:, ~is_edge] = curve.vertex_phi0[v_idx] + curve.vertex_sweep[v_idx]
        scale[~is_edge] = 1.0 / curve.torque_scale
    full = hi >= lo
    size = np.where(full, (hi - lo) * scale, 0.0)
    tol = 1e-12 * np.maximum(1.0, np.abs(end))
    at_start = full & (lo <= start + tol)
    at_end = full & (hi >= end - tol)
    # position k joins k-1 if they are consecutive along a continuous piece of curve
    continuous = np.roll(seq.kinds, 1) != seq.kinds
    joins = continuous & np.roll(at_end, 1, axis=1) & at_start
    return size, joins, lo, full


def merged_sizes(
    size: NDArray[np.float64], joins: NDArray[np.bool_], full: NDArray[np.bool_]
) -> NDArray[np.float64]:
    """Largest connected region size ``(T,)`` [m] from pieces ``(T, F)`` on the cyclic
    curve; ``-inf`` where no piece is non-empty."""
    f = size.shape[1]
    # two laps (the second completes regions that wrap past position 0) of segmented
    # cumulative sums: a run restarts wherever a piece does not join the previous one
    size2 = np.concatenate([size, size], axis=1)
    restart = ~np.concatenate([joins, joins], axis=1)
    restart[:, 0] = True
    csum = np.cumsum(size2, axis=1)
    start = np.where(restart, csum - size2, -np.inf)  # sum before each restart
    np.maximum.accumulate(start, axis=1, out=start)  # sizes >= 0: the latest restart
    best = np.maximum((csum - start).max(axis=1), 0.0)
    best = np.minimum(best, csum[:, f - 1])
    return np.where(np.any(full, axis=1), best, -np.inf)


def region_centre(
    size: NDArray[np.float64],
    joins: NDArray[np.bool_],
    lo: NDArray[np.float64],
    full: NDArray[np.bool_],
    seq: BoundarySequence,
    curve: BoundaryCurve,
) -> tuple[int, float, float]:
    """Centre of the largest connected region for one orientation (rows ``[0]``).

    Returns the sequence position, the parameter there (arc length [m] or normal angle
    [rad]) and the region's equivalent size [m].
    """
    s, j, low, ok = size[0], joins[0], lo[0], full[0]
    f = s.size
    total = float(merged_sizes(size[:1], joins[:1], full[:1])[0])
    if np.all(j):
        first = 0
    else:
        # the region ends where its run is largest: walk back to where it starts
        run, end, best = 0.0, 0, -1.0
        for k in range(2 * f):
            run = s[k % f] + (run if (j[k % f] and k > 0) else 0.0)
            if ok[k % f] and run > best + 1e-15:
                best, end = run, k
        first = end
        while j[first % f] and end - first < f - 1:
            first -= 1
    half = 0.5 * total
    for step in range(f):
        k = (first + step) % f
        if s[k] >= half or step == f - 1:
            scale = 1.0 if seq.kinds[k] == 0 else curve.torque_scale
            return k, float(low[k] + min(half, s[k]) * scale), total
        half -= s[k]
    raise AssertionError("unreachable")
