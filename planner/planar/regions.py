"""Contact constraint sets and independent contact regions (paper sections 7-9).

For contact ``i`` of a frictionless prototype with facet set ``G_i``, the contact
quality of a candidate wrench is ``cq_i(w) = min_{j in G_i} m_j.w`` with the scaled
facet normals ``m_j = n_j / gamma_j`` (eq. 6); its constraint set at threshold ``Q`` is
``{w : cq_i(w) >= Q}`` (eq. 5). With the target rotated by ``theta`` the test is
``(B' m_j).w`` (design section 5), so only the ``g = |G_i|`` normals rotate.

Everything is exact, and vectorized over orientations ``(T,)`` x features:

- Edges: ``m_j.w(s) = a_j + b_j s`` is affine in the arc length ``s`` (``b_j = lam m_jz``,
  orientation independent), so ``{cq_i >= Q}`` is one interval, the intersection of
  ``g`` half-lines, and ``max_s cq_i`` is attained at an end or at a crossing of two
  of the lines (a concave piecewise-linear maximum).
- Convex vertices: ``m_j.w(phi) = A_j cos phi + B_j sin phi = R_j cos(phi - alpha_j)``,
  a sinusoid in the normal angle. For ``Q >= 0`` every constraint is one arc of width
  ``2 arccos(Q / R_j) <= pi`` and the normal arc is narrower than ``pi``, so the region
  is again one interval, solved in closed form. ``max_phi cq_i`` is attained at an end
  of the arc, at the peak of one sinusoid or where two sinusoids cross: all candidates
  are enumerated in closed form, no sampling.

Sizes: edge regions are lengths [m]; vertex regions are angles [rad]. To compare them
(the region-size objective) a vertex angle ``a`` counts as the length ``a / lam``: in
the unrolled wrench space an edge region is ``lam * length`` tall and a vertex region
``a`` wide.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.planar.boundary import BoundaryCurve


def facet_normals(ggp: GeneralizedPrototype, contact: int) -> NDArray[np.float64]:
    """Scaled normals ``m_j = n_j / gamma_j`` of ``G_i`` ``(g, 3)`` for a planar prototype."""
    if ggp.dim != 3 or ggp.n_primitives != 1:
        raise InvalidInputError(
            "planar synthesis needs a frictionless planar prototype: wrenches (c, 1, 3), "
            f"got (c, {ggp.n_primitives}, {ggp.dim})"
        )
    (members,) = ggp.facet_sets(contact)
    if members.size == 0:
        raise InvalidInputError(
            f"prototype contact {contact} lies on no facet of its hull (it is redundant); "
            "remove it from the prototype"
        )
    return ggp.scaled_normals[members]


def rotated_normals(normals: NDArray[np.float64], thetas: ArrayLike) -> NDArray[np.float64]:
    """``B(theta)' m_j`` for orientations ``(T,)`` [rad] -> ``(T, g, 3)``."""
    t = np.atleast_1d(np.asarray(thetas, dtype=np.float64))
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    mx, my = normals[None, :, 0], normals[None, :, 1]
    mz = np.broadcast_to(normals[None, :, 2], (t.size, normals.shape[0]))
    return np.stack([c * mx + s * my, -s * mx + c * my, mz], axis=-1)


def _edge_lines(m: NDArray[np.float64], curve: BoundaryCurve):
    """``a`` ``(T, E, g)`` and slopes ``b = lam m_z`` ``(T, 1, g)`` of ``m_j.w(s) = a + b s``.

    Rows of ``m`` may belong to different contacts, so each row keeps its own slopes.
    """
    a = np.matmul(m, curve.edge_w0.T).transpose(0, 2, 1)  # (T, E, g); matmul, not einsum
    b = curve.torque_scale * m[:, None, :, 2]
    return a, b


def edge_intervals(
    m: NDArray[np.float64], curve: BoundaryCurve, q: float | NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``{s : cq_i(w(s)) >= q}`` on every edge: ``lo, hi`` ``(T, E)`` [m].

    ``m`` are rotated scaled normals ``(T, g, 3)``; ``q`` is one threshold or one per
    row ``(T,)``. A region is empty where ``hi < lo``.
    """
    a, b = _edge_lines(m, curve)
    q = np.asarray(q, dtype=np.float64)
    if q.ndim:
        q = q[:, None]
    lo = np.zeros(a.shape[:2])
    hi = np.broadcast_to(curve.edge_length[None, :], a.shape[:2]).copy()
    slope_tol = 1e-14 * max(curve.torque_scale, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(a.shape[2]):
            bj = b[..., j]
            bound = (q - a[..., j]) / bj
            np.maximum(lo, np.where(bj > slope_tol, bound, -np.inf), out=lo)
            np.minimum(hi, np.where(bj < -slope_tol, bound, np.inf), out=hi)
            flat = (np.abs(bj) <= slope_tol) & (a[..., j] < q)
            hi[flat] = -np.inf
    return lo, hi


def edge_maxima(
    m: NDArray[np.float64], curve: BoundaryCurve
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``max_s cq_i(w(s))`` on every edge and its argmax: ``(T, E)`` each."""
    a, b = _edge_lines(m, curve)
    g = a.shape[2]
    length = np.broadcast_to(curve.edge_length[None, :], a.shape[:2])
    cands = [np.zeros(a.shape[:2]), length]
    tol = 1e-14 * max(curve.torque_scale, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        for j, k in combinations(range(g), 2):
            db = b[..., j] - b[..., k]
            cross = np.where(np.abs(db) > tol, (a[..., k] - a[..., j]) / db, 0.0)
            cands.append(np.clip(cross, 0.0, length))
    s = np.stack(cands, axis=-1)  # (T, E, P)
    values = a[..., 0:1] + b[..., 0:1] * s
    for j in range(1, g):  # elementwise minima: a reduction over tiny g is slow
        np.minimum(values, a[..., j : j + 1] + b[..., j : j + 1] * s, out=values)
    best = np.argmax(values, axis=-1)[..., None]
    return np.take_along_axis(values, best, -1)[..., 0], np.take_along_axis(s, best, -1)[..., 0]


def _vertex_sinusoids(m: NDArray[np.float64], curve: BoundaryCurve):
    """``m_j.w(mid + psi) = A_j cos psi + B_j sin psi`` in each arc's own frame.

    ``psi`` is measured from the arc's middle normal ``mid``, so the arc is
    ``|psi| <= half`` and angles from ``arctan2`` need no wrapping. Returns ``A, B``
    ``(T, g, V)`` (contiguous per facet), ``mid`` and ``half`` ``(V,)``.
    """
    half = 0.5 * curve.vertex_sweep
    mid = curve.vertex_phi0 + half
    c, s = np.cos(mid)[:, None], np.sin(mid)[:, None]
    d1 = c * curve.vertex_c1 + s * curve.vertex_c2  # (V, 3)
    d2 = -s * curve.vertex_c1 + c * curve.vertex_c2
    return np.matmul(m, d1.T), np.matmul(m, d2.T), mid, half


def vertex_intervals(
    m: NDArray[np.float64], curve: BoundaryCurve, q: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``{phi : cq_i(w(phi)) >= q}`` (``q >= 0``) at convex vertices: ``(T, V)`` [rad].

    Angles are absolute outward-normal angles in the object frame; empty where ``hi < lo``.
    """
    if q < 0:
        raise InvalidInputError(f"region thresholds must be >= 0, got {q}")
    return vertex_cover(m, curve, np.full(m.shape[0], float(q)))


def vertex_cover(
    m: NDArray[np.float64], curve: BoundaryCurve, q: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`vertex_intervals` with one threshold per row ``(T,)``, any sign.

    Rows with ``q >= 0`` are exact. A row with ``q < 0`` gets the whole normal arc, a
    superset of ``{cq_i >= q}`` (which may then be two pieces): the relaxed regions of
    the orientation search's upper bounds only need to contain the true ones.
    """
    big_a, big_b, mid, half = _vertex_sinusoids(m, curve)
    radius = np.hypot(big_a, big_b)
    centre = np.arctan2(big_b, big_a)  # peak of each sinusoid, in (-pi, pi] from mid
    qq = np.maximum(q, 0.0)[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(radius > 0, qq / radius, np.where(qq > 0, np.inf, 0.0))
    width = np.arccos(np.clip(ratio, -1.0, 1.0))
    lo = np.broadcast_to(-half, centre.shape[:1] + half.shape).copy()
    hi = np.broadcast_to(half, lo.shape).copy()
    for j in range(centre.shape[1]):  # widths <= pi, arc < pi: one interval each
        np.maximum(lo, centre[:, j] - width[:, j], out=lo)
        np.minimum(hi, centre[:, j] + width[:, j], out=hi)
    hi[np.any(ratio > 1.0, axis=1)] = -np.inf
    relaxed = q < 0
    if relaxed.any():
        lo[relaxed], hi[relaxed] = -half, half
    return mid + lo, mid + hi


def vertex_maxima(
    m: NDArray[np.float64], curve: BoundaryCurve
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact ``max_phi cq_i(w(phi))`` at convex vertices and its argmax angle: ``(T, V)``."""
    big_a, big_b, mid, half = _vertex_sinusoids(m, curve)
    t, g, v = big_a.shape
    ends = np.broadcast_to(half, (t, v))
    cands = [-ends, ends]
    cands += [np.clip(np.arctan2(big_b[:, j], big_a[:, j]), -ends, ends) for j in range(g)]
    for j, k in combinations(range(g), 2):
        cross = np.arctan2(-(big_a[:, j] - big_a[:, k]), big_b[:, j] - big_b[:, k])
        other = np.where(cross > 0, cross - np.pi, cross + np.pi)
        cands += [np.clip(cross, -ends, ends), np.clip(other, -ends, ends)]
    psi = np.stack(cands, axis=-1)  # (T, V, P)
    cos, sin = np.cos(psi), np.sin(psi)
    values = cos * big_a[:, 0, :, None] + sin * big_b[:, 0, :, None]
    for j in range(1, g):
        np.minimum(values, cos * big_a[:, j, :, None] + sin * big_b[:, j, :, None], out=values)
    best = np.argmax(values, axis=-1)[..., None]
    arg = np.take_along_axis(psi, best, -1)[..., 0]
    return np.take_along_axis(values, best, -1)[..., 0], mid + arg


@dataclass(frozen=True)
class ContactRegion:
    """One independent contact region: a piece of the boundary where ``cq_i >= Q``.

    Attributes:
        contact: Prototype contact index ``i``.
        kind: ``"edge"`` (point-edge contact) or ``"vertex"`` (line-vertex contact).
        feature: Edge index, or the polygon index of the vertex.
        lo: Start: arc length along the edge [m], or outward-normal angle [rad].
        hi: End, same units (``hi >= lo``).
        size: ``hi - lo``: length [m] on an edge, angular extent [rad] at a vertex.
        equivalent_length: Size compared across kinds [m]: the length, or ``size / lam``.
    """

    contact: int
    kind: str
    feature: int
    lo: float
    hi: float
    size: float
    equivalent_length: float

    @property
    def centre(self) -> float:
        return 0.5 * (self.lo + self.hi)


def contact_regions(
    ggp: GeneralizedPrototype, curve: BoundaryCurve, threshold: float, theta: float = 0.0
) -> list[ContactRegion]:
    """All non-empty independent contact regions at quality ``threshold`` and orientation.

    Args:
        ggp: Frictionless planar prototype.
        curve: Boundary curve of the target (in the prototype's ``lam``).
        threshold: ``Q`` of eq. 5 (>= 0), e.g. ``0.75 * ggp.quality``.
        theta: Orientation of the target with respect to the prototype frame [rad].
    """
    out: list[ContactRegion] = []
    lam = curve.torque_scale
    for i in range(ggp.n_contacts):
        m = rotated_normals(facet_normals(ggp, i), [theta])
        lo, hi = edge_intervals(m, curve, threshold)
        for e in np.flatnonzero(hi[0] >= lo[0]):
            size = float(hi[0, e] - lo[0, e])
            out.append(
                ContactRegion(i, "edge", int(e), float(lo[0, e]), float(hi[0, e]), size, size)
            )
        lo, hi = vertex_intervals(m, curve, threshold)
        for k in np.flatnonzero(hi[0] >= lo[0]):
            size = float(hi[0, k] - lo[0, k])
            vertex = int(curve.vertex_index[k])
            out.append(
                ContactRegion(
                    i, "vertex", vertex, float(lo[0, k]), float(hi[0, k]), size, size / lam
                )
            )
    return out


def constraint_set(
    ggp: GeneralizedPrototype, contact: int, q: float, force_angles: ArrayLike, theta: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Contact constraint set (sec. 7) in the unrolled plane: torque bounds per force angle.

    For the unit force ``f = (cos x, sin x)`` each constraint ``m_j.[f, tau] >= q`` is a
    half-line in the scaled torque ``tau``. Returns ``lo, hi`` ``(X,)``; the set at ``x``
    is ``lo <= tau <= hi`` (empty where ``hi < lo``). ``theta`` rotates the prototype
    frame as for a target at that orientation.
    """
    x = np.asarray(force_angles, dtype=np.float64)
    m = rotated_normals(facet_normals(ggp, contact), [theta])[0]
    f = np.stack([np.cos(x), np.sin(x)], axis=-1)
    rest = q - f @ m[:, :2].T  # (X, g): need m_z tau >= rest
    lo = np.full(x.shape, -np.inf)
    hi = np.full(x.shape, np.inf)
    for j in range(m.shape[0]):
        mz = m[j, 2]
        if abs(mz) < 1e-14:
            hi = np.where(rest[:, j] <= 0, hi, -np.inf)
        elif mz > 0:
            lo = np.maximum(lo, rest[:, j] / mz)
        else:
            hi = np.minimum(hi, rest[:, j] / mz)
    return lo, hi
