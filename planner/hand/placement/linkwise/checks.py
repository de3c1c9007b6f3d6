"""Checks of a hand pose on the contacts MuJoCo reports (the definition of "in regions").

A pose is accepted when, in MuJoCo (the object as its convex parts):

- no hand geom penetrates the object deeper than `max_penetration`, and no two hand
  geoms penetrate each other (`read_contacts`);
- every prototype link touches the object (its contact is realized);
- every realized contact lies in its region: cq_i >= t, t > 0 the orientation's one
  threshold (`planner.hand.placement.linkwise.region_rows`).

Which point and normal a realized contact has: MuJoCo merges a link's contacts into
one (mean point of the patch); here that point is projected onto the MESH (its closest
point) and the normal is the mesh's there (`ObjectSurface.project`): inside a face, the
face's normal; at a mesh edge or vertex (nearby faces whose normals differ), MuJoCo's
normal when it lies within their normal cone (a fingertip on a box's edge pushes along
the sphere's normal), else the nearest face normal. The convex parts' normals differ
from the mesh's by a few degrees on curved surfaces (and cq_i is sensitive to the
normal), while the regions are defined on the mesh's candidates: the mesh is the
object, the parts only approximate it. The angle between MuJoCo's normal and the one
used is recorded (`normal_deviation_deg`).

With every cq_i >= t > 0 the realized GGP bound min_i cq_i is >= t > 0 and the realized
Q is >= the bound (eq. 6): `realized.lower_bound >= threshold > 0` holds by construction
of an accepted pose, and `tests/test_plan.py` recomputes it from the plan alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.hand.placement.linkwise.context import Context
from planner.hand.realized import ContactReport, prototype_frame_wrenches
from planner.quality import grasp_quality


@dataclass(frozen=True)
class Evaluation:
    """A pose's realized contacts and what is wrong with them.

    Attributes:
        reasons: Why the pose is rejected ([] if accepted).
        present: (c,) bool, prototype contact i is realized.
        points: (c, 3) realized contact points on the mesh [m] (NaN if missing).
        normals: (c, 3) the mesh's outward normals there (NaN if missing).
        contact_quality: (c,) cq_i of each realized contact (-inf if missing).
        margins: (c,) cq_i - t.
        quality: Exact Q of the realized contacts (0 without closure or if one is missing).
        lower_bound: min_i cq_i (-inf if one is missing).
        normal_deviation_deg: (c,) angle between MuJoCo's normal and the mesh's (NaN).
    """

    reasons: tuple[str, ...]
    present: NDArray[np.bool_]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    contact_quality: NDArray[np.float64]
    margins: NDArray[np.float64]
    quality: float
    lower_bound: float
    normal_deviation_deg: NDArray[np.float64]

    @property
    def accepted(self) -> bool:
        return not self.reasons

    @property
    def min_margin(self) -> float:
        return float(self.margins.min())


def contact_qualities(
    ctx: Context,
    which: list[int],
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    rotation: NDArray[np.float64],
) -> NDArray[np.float64]:
    """cq of contacts (n, 3) (object frame) at prototype contact which[j] each: (n,)."""
    out = np.empty(len(which))
    w = prototype_frame_wrenches(points, normals, rotation, ctx.lam, ctx.friction)
    idx = np.asarray(which, dtype=np.intp)
    for i in np.unique(idx).tolist():
        rows = np.flatnonzero(idx == i)
        out[rows] = ctx.ggp.contact_quality(i, w[rows])
    return out


def evaluate(
    ctx: Context, report: ContactReport, rotation: NDArray[np.float64], threshold: float
) -> Evaluation:
    """Check a pose's MuJoCo report at orientation `rotation` (module docstring)."""
    c = len(ctx.links)
    reasons: list[str] = []
    if report.max_penetration_m > ctx.max_penetration:
        reasons.append(
            f"penetration {1000 * report.max_penetration_m:.1f} mm by {report.deepest_geom}"
        )
    if report.self_collision:
        reasons.append(f"self-collision {', '.join(report.self_pairs)}")
    present = np.array([r is not None for r in report.contacts])
    missing = [ctx.links[i] for i in np.flatnonzero(~present)]
    if missing:
        reasons.append(f"no contact on {', '.join(missing)}")
    points = np.full((c, 3), np.nan)
    normals = np.full((c, 3), np.nan)
    cq = np.full(c, -np.inf)
    deviation = np.full(c, np.nan)
    idx = np.flatnonzero(present).tolist()
    if idx:
        raw = np.array([report.contacts[i].point for i in idx])  # type: ignore[union-attr]
        raw_n = np.array([report.contacts[i].normal for i in idx])  # type: ignore[union-attr]
        p, n = ctx.surface.project(raw, raw_n)
        points[idx], normals[idx] = p, n
        deviation[idx] = np.degrees(np.arccos(np.clip(np.sum(n * raw_n, axis=1), -1.0, 1.0)))
        cq[idx] = contact_qualities(ctx, idx, p, n, rotation)
    margins = cq - threshold
    outside = [i for i in idx if margins[i] < 0]
    if outside:
        reasons.append(
            "contact outside its region: "
            + ", ".join(f"{ctx.links[i]} cq {cq[i]:.4f} < t {threshold:.4f}" for i in outside)
        )
    quality, bound = 0.0, float("-inf")
    if not missing:
        w = prototype_frame_wrenches(points, normals, rotation, ctx.lam, ctx.friction)
        quality = float(grasp_quality(w, ctx.prototype.task))
        bound = float(cq.min())
        if not quality > 0.0:
            reasons.append("realized contacts not force closure (Q = 0)")
    return Evaluation(
        tuple(reasons), present, points, normals, cq, margins, quality, bound, deviation
    )
