"""Orientation search (paper section 10, steps 3a-3c; DESIGN.md section 6).

The objective at an orientation is ``min_i`` over contacts of the best value over the
whole boundary curve: the largest connected region at a threshold, or the largest
contact quality. Orientations and contacts share one batch axis, so each evaluation is
a few matrix products and vectorized closed forms.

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
from planner.planar.regions import (
    edge_intervals,
    edge_maxima,
    rotated_normals,
    vertex_intervals,
    vertex_maxima,
)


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
    m: NDArray[np.float64], curve: BoundaryCurve, q: float, seq: BoundarySequence, vertices: bool
):
    edge = edge_intervals(m, curve, q)
    vertex = vertex_intervals(m, curve, q) if vertices and curve.n_vertices else None
    return sequence_pieces(seq, curve, edge, vertex)


def stack_contacts(normals: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """All contacts' scaled normals padded to a common ``g`` by repeating a member
    (a minimum or an intersection is unchanged by duplicates): ``(c, g, 3)``."""
    g = max(m.shape[0] for m in normals)
    return np.stack([np.resize(m, (g, 3)) for m in normals])


def objective_profile(
    stacked: NDArray[np.float64],
    curve: BoundaryCurve,
    objective: str,
    q: float,
    seq: BoundarySequence,
    vertices: bool,
    thetas: NDArray[np.float64],
    chunk: int,
) -> NDArray[np.float64]:
    """Objective ``min_i max_boundary`` at every orientation ``(T,)``.

    Orientations and contacts share one batch axis (``T * c``), so every feature is one
    matrix product and one vectorized closed form; there is no Python loop over
    contacts or features.
    """
    c, g, _ = stacked.shape
    flat = stacked.reshape(c * g, 3)
    profile = np.empty(thetas.size)
    step = max(1, chunk // c)
    for lo in range(0, thetas.size, step):
        th = thetas[lo : lo + step]
        mt = rotated_normals(flat, th).reshape(th.size * c, g, 3)
        if objective == "contact_quality":
            value = quality_scores(mt, curve, vertices)[0]
        else:
            size, joins, _, full = region_pieces(mt, curve, q, seq, vertices)
            value = merged_sizes(size, joins, full)
        profile[lo : lo + step] = value.reshape(th.size, c).min(axis=1)
    return profile


def branch_and_bound(
    f: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    resolution: int,
    lipschitz: float,
    split: int = 2,
    coarse: int = 64,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float, float]:
    """Certified orientation search for a ``lipschitz``-continuous objective ``f``.

    Starts from a coarse grid, keeps only cells whose centre value plus
    ``lipschitz * radius`` can still beat the best value found, and splits them until
    the cell radius is at most ``pi / resolution`` (DESIGN.md section 6). Every
    orientation outside the kept cells is provably worse than the answer, so the result
    is within ``lipschitz * radius`` of the global maximum. Returns the coarse grid, its
    values, the best orientation and value, and the final cell radius [rad].
    """
    n0 = min(resolution, coarse)
    levels = int(np.ceil(np.log(resolution / n0) / np.log(split) - 1e-12))
    grid = 2.0 * np.pi * np.arange(n0) / n0
    values = f(grid)
    radius = np.pi / n0
    k = int(np.argmax(values))
    theta, value = float(grid[k]), float(values[k])
    centres, cell_values = grid, values
    for _ in range(levels):
        keep = centres[cell_values + lipschitz * radius >= value]
        offsets = radius * ((2 * np.arange(split) + 1) / split - 1.0)
        radius /= split
        centres = (keep[:, None] + offsets[None, :]).ravel()
        cell_values = f(centres)
        k = int(np.argmax(cell_values))
        if cell_values[k] > value:
            theta, value = float(np.mod(centres[k], 2.0 * np.pi)), float(cell_values[k])
    return grid, values, theta, value, radius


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
