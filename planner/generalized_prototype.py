"""The generalized grasp prototype GGP(TS, Q) (paper sections 6-8; design section 4).

From the prototype's wrenches ``w_ik`` (contact ``i``, primitive ``k``) we keep the
distinct facets ``(n_j, b_j)`` of its grasp wrench space, ``gamma_j = h_TS(n_j)`` and
the sets ``G_ik = {j : n_j.w_ik = b_j}``. A new grasp lies in ``GGP(TS, Q)`` iff each
new contact wrench satisfies ``n_j.w'_i >= gamma_j Q`` for all ``j in G_i`` (eq. 5).

Contact quality (eq. 6), frictionless: ``cq_i(w) = min_{j in G_i} n_j.w / gamma_j``.
With friction, a candidate contact has primitives ``w'_k'`` and

    cq_i = min_k max_k' min_{j in G_ik} n_j.w'_k' / gamma_j.

Theorem: ``Q(new grasp) >= Q_min = min_i cq_i`` whenever ``Q_min > 0``. The proof is in
design section 4; the tests check it as a property over many random grasps.

Everything is a matrix product: candidates ``(n, d)`` times the scaled facet normals
``n_j / gamma_j``, then minima over small contiguous blocks.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.contact_quality import (
    FacetSlots,
    best_over_groups,
    make_slots,
    pruned_lower_bounds,
    qualities_from_slots,
    sorted_groups,
)
from planner.exceptions import InvalidInputError, PrototypeError
from planner.quality import hull_facets
from planner.task import Task, as_task, task_from_dict
from planner.wrench import as_wrench_set


class GeneralizedPrototype:
    """A grasp prototype generalized for a task: the GGP of paper section 6.

    Build it with :meth:`from_wrenches`. Attributes (read-only):

    - ``wrenches``: the prototype's primitive wrenches ``(c, k, d)``.
    - ``task``: the task wrench space.
    - ``normals`` ``(J, d)``, ``offsets`` ``(J,)``: distinct facets of ``GS_proto``.
    - ``gamma`` ``(J,)``: ``h_TS(n_j)``, the size of ``TS`` along each facet normal.
    - ``membership`` ``(c, k, J)`` bool: ``G_ik``.
    - ``quality``: ``Q_proto = min_j b_j / gamma_j`` (> 0).
    """

    def __init__(
        self,
        wrenches: NDArray[np.float64],
        task: Task,
        normals: NDArray[np.float64],
        offsets: NDArray[np.float64],
        membership: NDArray[np.bool_],
    ) -> None:
        self.wrenches = wrenches
        self.task = task
        self.normals = normals
        self.offsets = offsets
        self.membership = membership
        self.gamma = task.support(normals)
        self.scaled_normals = normals / self.gamma[:, None]
        self.quality = float(np.min(offsets / self.gamma))
        if not self.quality > 0:
            raise PrototypeError(f"prototype quality must be > 0, got {self.quality}")
        self._slots = make_slots(self.scaled_normals, membership)
        self._contact_slots = [
            make_slots(self.scaled_normals, membership[i : i + 1], contact_offset=i)
            for i in range(membership.shape[0])
        ]
        self._sorted_groups = sorted_groups(self.scaled_normals, membership, wrenches)
        for arr in (self.wrenches, self.normals, self.offsets, self.membership, self.gamma):
            arr.setflags(write=False)

    @classmethod
    def from_wrenches(cls, wrenches: ArrayLike, task: Task | None = None) -> GeneralizedPrototype:
        """Generalize a prototype grasp given by its contact wrenches.

        Args:
            wrenches: ``(c, k, d)`` or ``(c, d)`` unit contact wrenches of the prototype.
            task: Task wrench space (``None``: the unit ball).

        Raises:
            PrototypeError: The prototype is not force closure (``Q_proto = 0``) or its
                wrenches do not span the wrench space.
            InvalidInputError: Malformed wrenches or a task of another dimension.
        """
        w = as_wrench_set(wrenches).copy()
        ts = as_task(task)
        c, k, d = w.shape
        ts.check_dim(d)
        facets = hull_facets(w.reshape(-1, d))
        if facets is None:
            raise PrototypeError(
                "prototype wrenches do not span the wrench space (Q_proto = 0); "
                f"{c * k} wrenches in {d} dimensions"
            )
        if not facets.force_closure:
            raise PrototypeError(
                "prototype grasp is not force closure (Q_proto = 0): the origin is not "
                "inside its grasp wrench space, so it cannot be generalized"
            )
        membership = facets.incidence.reshape(c, k, -1)
        return cls(w, ts, facets.normals, facets.offsets, membership)

    # ------------------------------------------------------------------ sizes
    @property
    def n_contacts(self) -> int:
        return int(self.wrenches.shape[0])

    @property
    def n_primitives(self) -> int:
        return int(self.wrenches.shape[1])

    @property
    def dim(self) -> int:
        return int(self.wrenches.shape[2])

    @property
    def n_facets(self) -> int:
        return int(self.normals.shape[0])

    @property
    def slots(self) -> FacetSlots:
        """The facet groups in the slot-major layout used by the fast evaluators."""
        return self._slots

    def facet_sets(self, i: int) -> list[NDArray[np.intp]]:
        """``G_ik`` as facet index arrays, one per primitive ``k`` of contact ``i``."""
        self._check_contact(i)
        return [np.flatnonzero(row) for row in self.membership[i]]

    # ------------------------------------------------------- contact quality
    def _check_contact(self, i: int) -> None:
        if not 0 <= i < self.n_contacts:
            raise InvalidInputError(f"contact index {i} out of range 0..{self.n_contacts - 1}")

    def _candidates(self, candidates: ArrayLike) -> NDArray[np.float64]:
        cand = finite_array(candidates, "candidates", ndim=(2, 3))
        if cand.ndim == 2:
            cand = cand[:, None, :]
        if cand.shape[2] != self.dim:
            raise InvalidInputError(
                f"candidate wrenches have dimension {cand.shape[2]}, the prototype {self.dim}"
            )
        if cand.shape[1] == 0:
            raise InvalidInputError("candidate contacts need at least one primitive wrench")
        return cand

    def contact_qualities(self, candidates: ArrayLike) -> NDArray[np.float64]:
        """Contact quality (eq. 6) of every candidate at every contact.

        Args:
            candidates: Candidate contact wrenches ``(n, k', d)`` or ``(n, d)``.

        Returns:
            ``(n, c)``: ``cq_i`` of candidate ``m`` at contact ``i``. ``+inf`` for a
            contact none of whose wrenches lies on a facet (it is unconstrained).
        """
        cand = self._candidates(candidates)
        return qualities_from_slots(self._slots, cand, self.n_contacts)

    def contact_quality(self, i: int, candidates: ArrayLike) -> NDArray[np.float64]:
        """Contact quality ``cq_i`` (eq. 6) of candidates ``(n, k', d)`` or ``(n, d)``: ``(n,)``."""
        self._check_contact(i)
        return best_over_groups(self._contact_slots[i], self._candidates(candidates))

    def lower_bound(self, wrenches: ArrayLike) -> float:
        """The guaranteed quality ``Q_min = min_i cq_i(w'_i)`` (eq. 6) of a new grasp.

        Args:
            wrenches: New grasp ``(c, k', d)`` or ``(c, d)``, contacts in prototype order.

        Returns:
            ``Q_min``; if it is > 0 then ``grasp_quality(wrenches, task) >= Q_min``.
        """
        w = as_wrench_set(wrenches, "wrenches")
        return float(self.lower_bounds(w[None])[0])

    def lower_bounds(self, grasps: ArrayLike, *, method: str = "auto") -> NDArray[np.float64]:
        """``Q_min`` of a batch of grasps ``(N, c, k', d)`` -> ``(N,)``.

        Args:
            grasps: New grasps, contacts in prototype order.
            method: ``"dense"`` (one matrix product per contact), ``"pruned"`` (exact
                early termination over facets sorted per ``G_ik``; see
                :mod:`planner.contact_quality`) or ``"auto"``: pruned when the groups are
                large (friction cones), dense otherwise. All give the same values.
        """
        g = finite_array(grasps, "grasps", ndim=4)
        n, c, kp, d = g.shape
        if c != self.n_contacts:
            raise InvalidInputError(f"grasps have {c} contacts, the prototype {self.n_contacts}")
        if d != self.dim:
            raise InvalidInputError(f"grasps have wrench dimension {d}, the prototype {self.dim}")
        if method == "auto":
            method = "pruned" if self._slots.size > 32 else "dense"
        if method == "pruned":
            return pruned_lower_bounds(self._sorted_groups, g)
        if method != "dense":
            raise InvalidInputError(f"method must be 'auto', 'dense' or 'pruned', got {method!r}")
        out = np.full(n, np.inf)
        for i, slots in enumerate(self._contact_slots):
            np.minimum(out, best_over_groups(slots, g[:, i]), out=out)
        return out

    def contains(self, wrenches: ArrayLike, q: float, *, tol: float = 1e-12) -> bool:
        """Membership test of eq. 5: is the grasp in ``GGP(TS, q)``?"""
        return self.lower_bound(wrenches) >= q - tol

    # --------------------------------------------------------------- storage
    def to_dict(self) -> dict[str, object]:
        """Plain-data form (lists) for JSON or the grasp library."""
        return {
            "wrenches": self.wrenches.tolist(),
            "task": self.task.to_dict(),
            "normals": self.normals.tolist(),
            "offsets": self.offsets.tolist(),
            "membership": self.membership.astype(int).tolist(),
            "quality": self.quality,
        }

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> GeneralizedPrototype:
        """Inverse of :meth:`to_dict` (no hull is recomputed)."""
        return cls(
            np.asarray(data["wrenches"], dtype=np.float64),
            task_from_dict(data["task"]),  # type: ignore[arg-type]
            np.asarray(data["normals"], dtype=np.float64),
            np.asarray(data["offsets"], dtype=np.float64),
            np.asarray(data["membership"], dtype=bool),
        )

    def __repr__(self) -> str:
        return (
            f"GeneralizedPrototype(contacts={self.n_contacts}, primitives={self.n_primitives}, "
            f"dim={self.dim}, facets={self.n_facets}, quality={self.quality:.6g})"
        )
