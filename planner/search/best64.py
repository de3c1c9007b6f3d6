"""The best candidate of every contact at one orientation, in float64, without the dense
product (the answer's recomputation, :func:`planner.search.results.candidate_at`).

The dense float64 evaluation scores every facet slot of every group against every
primitive of every candidate. Only the best candidate of each contact is needed: a
subset of each group's slots bounds ``min`` over the group from above, so
``ub(m) = min_q max_k' min_{s in sub} a_s.w'_mk' >= cq_i(m)`` over the same float64
entries. Candidates are then evaluated exactly, best bounds first, until the next bound
is below the best exact value: the result (the first index of the maximum, and its
value) is the dense one, bit for bit (the same dot products; minima and maxima are
exact).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.contact_quality import FacetSlots

#: Every ``STRIDE``-th slot of each group enters the bound pass.
STRIDE = 8
#: Candidates evaluated exactly at a time, best bounds first.
CHUNK = 64


def _values(
    rows: NDArray[np.float64], n_groups: int, cand: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``min_q max_k' min_s`` of slot-major ``rows`` ``(size * n_groups, d)`` against
    candidates ``(n, k', d)`` -> ``(n,)``."""
    n, kp, d = cand.shape
    scores = rows @ cand.transpose(1, 0, 2).reshape(-1, d).T  # (size * groups, k' * n)
    minima = np.minimum.reduce(scores.reshape(-1, n_groups, kp * n), axis=0)
    return np.minimum.reduce(np.maximum.reduce(minima.reshape(n_groups, kp, n), axis=1), axis=0)


def best_per_contact(
    slots: FacetSlots, wrenches: NDArray[np.float64], n_contacts: int
) -> tuple[NDArray[np.intp], NDArray[np.float64]] | None:
    """Per contact, the first candidate of largest cq and that cq (float64), as
    ``values.argmax(axis=0)`` of the dense ``(M, c)`` values; ``None`` when a contact
    has no facet groups (the dense path then applies).

    Args:
        slots: The prototype's facet slots (:class:`FacetSlots`).
        wrenches: ``(M, k', d)`` the candidates' rotated primitive wrenches.
        n_contacts: Contacts of the prototype.
    """
    size, ng = slots.size, slots.n_groups
    if ng == 0 or wrenches.shape[0] == 0:
        return None
    layout = slots.rows.reshape(size, ng, -1)
    rows = np.empty(n_contacts, dtype=np.intp)
    cq = np.empty(n_contacts)
    for i in range(n_contacts):
        qs = np.flatnonzero(slots.group_contact == i)
        if not qs.size:
            return None
        full = np.ascontiguousarray(layout[:, qs]).reshape(-1, layout.shape[2])
        sub = np.ascontiguousarray(layout[::STRIDE, qs]).reshape(-1, layout.shape[2])
        rows[i], cq[i] = _best_one(full, sub, qs.size, wrenches)
    return rows, cq


def _best_one(
    full: NDArray[np.float64],
    sub: NDArray[np.float64],
    n_groups: int,
    wrenches: NDArray[np.float64],
) -> tuple[int, float]:
    """The first candidate of largest value over the slots ``full`` and that value."""
    ub = _values(sub, n_groups, wrenches)  # >= the exact value, entry for entry
    order = np.argsort(-ub, kind="stable")
    best = -np.inf
    found: list[tuple[NDArray[np.intp], NDArray[np.float64]]] = []
    for lo in range(0, order.size, CHUNK):
        take = order[lo : lo + CHUNK]
        if ub[take[0]] < best:  # neither above nor tied with the best: the rest neither
            break
        v = _values(full, n_groups, wrenches[take])
        found.append((take, v))
        best = max(best, float(v.max()))
    ms = np.concatenate([t for t, _ in found])
    vs = np.concatenate([v for _, v in found])
    top = ms[vs == vs.max()]
    return int(top.min()), float(vs.max())
