"""Orientation search (paper section 10, steps 3a-3c; design section 6).

The objective at an orientation is ``min_i`` over contacts of the best value over the
whole boundary curve: the largest connected region at a threshold, or the largest
contact quality. Orientations and contacts share one batch axis, so each evaluation is
a few matrix products and vectorized closed forms (:mod:`planner.planar.kernels`).

For the region-size objective the search is exact over the grid ``2 pi k / N``: every
contact quality moves by at most ``K_i r`` within ``r`` of an orientation, so the
regions there lie inside the regions at the threshold ``q - K_i r`` at the cell centre,
and their sizes bound every grid point of the cell (:func:`grid_branch_and_bound`).

For the contact-quality objective the search is a certified branch and bound: rotating
by ``delta`` changes every ``m_j.w`` by at most ``delta |m_j,xy|`` (``|f| = 1``; the torque
does not rotate), so the objective is Lipschitz with ``K = max_j |m_j,xy|`` and a cell of
radius ``r`` whose centre scores ``f`` holds nothing better than ``f + K r``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from planner.planar.boundary import BoundaryCurve
from planner.planar.connected import BoundarySequence, merged_sizes, sequence_pieces
from planner.planar.kernels import SearchKernels
from planner.planar.regions import (
    edge_intervals,
    edge_maxima,
    rotated_normals,
    vertex_cover,
    vertex_maxima,
)

_ELEMENTS = 150_000


def quality_scores(
    m: NDArray[np.float64], curve: BoundaryCurve, vertices: bool
) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.float64]]:
    """Max contact quality over the boundary per orientation: value, feature, param ``(T,)``.

    Features are numbered edges first, then ``curve.vertex_index`` positions.
    """
    ev, es = edge_maxima(m, curve)
    if vertices and curve.n_vertices:
        vv, vp = vertex_maxima(m, curve)
        ev, es = np.concatenate([ev, vv], axis=1), np.concatenate([es, vp], axis=1)
    k = np.argmax(ev, axis=1)
    rows = np.arange(ev.shape[0])
    return ev[rows, k], k, es[rows, k]


def region_pieces(
    m: NDArray[np.float64],
    curve: BoundaryCurve,
    q: float | NDArray[np.float64],
    seq: BoundarySequence,
    vertices: bool,
):
    """Region pieces along ``seq`` (see :func:`sequence_pieces`) at threshold ``q``: one
    value, or one per row ``(T,)`` of any sign (negative: relaxed vertex arcs, an upper
    bound; see :func:`planner.planar.regions.vertex_cover`)."""
    edge = edge_intervals(m, curve, q)
    vertex = None
    if vertices and curve.n_vertices:
        vertex = vertex_cover(m, curve, np.broadcast_to(np.asarray(q, np.float64), m.shape[:1]))
    return sequence_pieces(seq, curve, edge, vertex)


def stack_contacts(normals: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """All contacts' scaled normals padded to a common ``g`` by repeating a member
    (a minimum or an intersection is unchanged by duplicates): ``(c, g, 3)``."""
    g = max(m.shape[0] for m in normals)
    return np.stack([np.resize(m, (g, 3)) for m in normals])


def contact_lipschitz(stacked: NDArray[np.float64]) -> NDArray[np.float64]:
    """``K_i = max_{j in G_i} |m_j,xy|`` per contact ``(c,)``: rotating the target by
    ``delta`` changes ``cq_i`` of every boundary wrench by at most ``K_i |delta|``."""
    return np.max(np.linalg.norm(stacked[:, :, :2], axis=2), axis=1)


def contact_values(
    stacked: NDArray[np.float64],
    curve: BoundaryCurve,
    objective: str,
    q: float,
    seq: BoundarySequence,
    vertices: bool,
    thetas: NDArray[np.float64],
    chunk: int,
    relax: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Best value over the boundary of every contact at every orientation ``(T, c)``.

    Orientations and contacts share one batch axis (``T * c``), so every feature is one
    matrix product and one vectorized closed form; there is no Python loop over
    contacts or features. ``relax`` ``(T, c)`` lowers the region threshold per
    orientation and contact (``q - relax``), for the upper bounds of
    :func:`grid_branch_and_bound`; the contact-quality objective ignores it.
    """
    c, g, _ = stacked.shape
    flat = stacked.reshape(c * g, 3)
    out = np.empty((thetas.size, c))
    step = max(1, chunk // c)
    for lo in range(0, thetas.size, step):
        th = thetas[lo : lo + step]
        mt = rotated_normals(flat, th).reshape(th.size * c, g, 3)
        if objective == "contact_quality":
            value = quality_scores(mt, curve, vertices)[0]
        else:
            qr: float | NDArray[np.float64] = q
            if relax is not None:
                qr = (q - relax[lo : lo + step]).ravel()
            size, joins, _, full = region_pieces(mt, curve, qr, seq, vertices)
            value = merged_sizes(size, joins, full)
        out[lo : lo + step] = value.reshape(th.size, c)
    return out


def kernel_values(
    kernels: SearchKernels,
    objective: str,
    q: float,
    thetas: NDArray[np.float64],
    chunk: int,
    relax: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """:func:`contact_values` through the precomputed :class:`SearchKernels` ``(T, c)``."""
    c = kernels.shape[0]
    out = np.empty((thetas.size, c))
    # batches of at most ``chunk`` pairs and about 1.2 MB per array (cache-sized: larger
    # batches were up to 3.5x slower on the 24-gon)
    step = max(1, min(chunk // c, _ELEMENTS // int(np.prod(kernels.shape))))
    for lo in range(0, thetas.size, step):
        th = thetas[lo : lo + step]
        if objective == "contact_quality":
            out[lo : lo + step] = kernels.contact_quality(th)
        else:
            part = None if relax is None else relax[lo : lo + step]
            out[lo : lo + step] = kernels.region_size(th, q, part)
    return out


def branch_and_bound(
    f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    resolution: int,
    lipschitz: float | NDArray[np.float64],
    split: int = 4,
    coarse: int = 128,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, float]:
    """Certified orientation search for a Lipschitz objective ``min_i f_i``.

    ``f`` maps orientations ``(T,)`` to per-contact values ``(T, c)`` (or objective
    values ``(T,)``), each ``f_i`` ``lipschitz[i]``-continuous. Starts from a coarse grid,
    keeps only cells whose bound ``min_i (f_i(centre) + K_i radius)`` can still reach
    the best value found, and splits them until the cell radius is at most
    ``pi / resolution`` (design section 6). Every orientation outside the kept cells
    is provably worse than the answer, so the result is within ``max_i K_i * radius``
    of the global maximum. Returns the coarse grid, its values, the best orientation
    and value, and the final cell radius [rad].
    """
    k_i = np.atleast_1d(np.asarray(lipschitz, dtype=np.float64))

    def evaluate(t: NDArray[np.float64], r: float):
        v = np.asarray(f(t))
        if v.ndim == 1:
            return v, v + float(np.max(k_i)) * r
        return v.min(axis=1), (v + k_i * r).min(axis=1)

    n0 = min(resolution, coarse)
    levels = int(np.ceil(np.log(resolution / n0) / np.log(split) - 1e-12))
    grid = 2.0 * np.pi * np.arange(n0) / n0
    radius = np.pi / n0
    values, bounds = evaluate(grid, radius)
    k = int(np.argmax(values))
    theta, value = float(grid[k]), float(values[k])
    centres = grid
    for _ in range(levels):
        keep = centres[bounds >= value]
        offsets = radius * ((2 * np.arange(split) + 1) / split - 1.0)
        radius /= split
        centres = (keep[:, None] + offsets[None, :]).ravel()
        cell_values, bounds = evaluate(centres, radius)
        k = int(np.argmax(cell_values))
        if cell_values[k] > value:
            theta, value = float(np.mod(centres[k], 2.0 * np.pi)), float(cell_values[k])
    return grid, values, theta, value, radius


def grid_branch_and_bound(
    f: Callable[[NDArray[np.int64], NDArray[np.int64]], NDArray[np.float64]],
    resolution: int,
    half: int = 13,
    tol: float = 1e-12,
) -> tuple[NDArray[np.int64], NDArray[np.float64], int, float]:
    """Exact maximum of an objective over the grid ``theta_k = 2 pi k / N`` with pruning.

    ``f(k, h)`` returns, for grid indices ``k`` and half-widths ``h`` (in grid steps),
    an upper bound of the objective at every grid point ``k - h .. k + h`` (cyclic); at
    ``h = 0`` it must be the objective itself. Cells of ``2h + 1`` points start at
    ``h = half`` and split into three until single points; a cell whose bound is below
    the best exact value found (by more than ``tol``), or ``-inf``, is dropped. Every
    grid maximizer survives, so the answer -- the first maximizing index, as
    ``np.argmax`` over the full grid would return -- is the full grid's. Returns the
    top-level centres, their exact values, the best index and its value (``-inf`` if
    no grid point is finite).
    """
    n = int(resolution)
    h = 0
    while 3 * h + 1 <= min(int(half), (n - 1) // 2):  # cells of 3**m points split into 3
        h = 3 * h + 1
    exact = np.full(n, np.nan)
    top = np.arange(0, n, 2 * h + 1, dtype=np.int64)
    cells = top
    while True:
        new = cells[np.isnan(exact[cells])]
        if h == 0:
            exact[new] = f(new, np.zeros_like(new))
            break
        both = f(np.concatenate([new, cells]), np.concatenate([0 * new, h + 0 * cells]))
        exact[new] = both[: new.size]
        bounds = both[new.size :]
        best = np.nanmax(np.where(np.isnan(exact), -np.inf, exact))
        keep = cells[(bounds >= best - tol) & (bounds > -np.inf)]
        child = (2 * h + 1) // 3
        h = (child - 1) // 2
        cells = np.unique(np.mod((keep[:, None] + child * np.arange(-1, 2)[None, :]).ravel(), n))
    done = np.where(np.isnan(exact), -np.inf, exact)
    k = int(np.argmax(done))
    return top, done[top], k, float(done[k])


def refine_orientation(
    f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    theta: float,
    value: float,
    step: float,
    rounds: int = 3,
    points: int = 17,
) -> tuple[float, float]:
    """Batched zoom for a better orientation in ``[theta - step, theta + step]``.

    Each round evaluates ``points`` orientations in one batch and shrinks the window
    16-fold around the best; 3 rounds resolve ``step / 8 / 16**3`` (about 3e-8 rad for
    the default resolution).
    """
    half = step
    for _ in range(rounds):
        grid = theta + np.linspace(-half, half, points)
        values = f(grid)
        k = int(np.argmax(values))
        if values[k] > value:
            theta, value = float(np.mod(grid[k], 2.0 * np.pi)), float(values[k])
        half /= 16.0
    return theta, value
