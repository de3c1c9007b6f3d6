"""The approach placement's verdict on an attempt: its regions, checks and margin.

The regions of an orientation are candidate rows (`RegionRows`) at the threshold
t = min(f Q_proto, objective(R) - f Q_proto) (the driver's module docstring, step 1);
an attempt passes when MuJoCo reports no penetration beyond the limit, no
self-collision, every link touching, each realized contact in its region and force
closure.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner.hand.placement.approach.placer import (
    MAX_IK_ERROR,
    MIN_REGION_SHARE,
    Attempt,
    Placer,
)
from planner.hand.placement.approach.targets import RegionRows
from planner.hand.realized import RealizedQuality, realized_quality


def check_attempt(
    pl: Placer, att: Attempt, rot: NDArray[np.float64], thresholds: NDArray[np.float64]
) -> tuple[list[str], list[int]]:
    """Why an attempt fails ([] if it passes) and the contacts to re-target."""
    assert att.report is not None
    rep = att.report
    why: list[str] = []
    bad: list[int] = []
    if att.ik is not None and att.ik.max_position_error > MAX_IK_ERROR:
        i = att.ik_contacts[int(np.argmax(att.ik.position_errors))]
        why.append(
            f"IK residual {1000 * att.ik.max_position_error:.1f} mm at {pl.links[i]} "
            f"(normal {att.ik.max_normal_error_deg:.0f} deg)"
        )
        bad.append(i)
    if rep.max_penetration_m > pl.max_penetration:
        why.append(f"penetration {1000 * rep.max_penetration_m:.1f} mm by {rep.deepest_geom}")
    if rep.self_collision:
        why.append(f"self-collision {', '.join(rep.self_pairs)}")
    missing = rep.missing(pl.links)
    if missing:
        why.append(f"no contact on {', '.join(missing)}")
        bad += [pl.links.index(m) for m in missing]
        return why, bad
    rq = attempt_quality(pl, att, rot)
    for i, cq in enumerate(rq.contact_quality):
        if cq < thresholds[i]:
            why.append(
                f"contact outside its region: {pl.links[i]} cq {cq:.4f} < {thresholds[i]:.4f}"
            )
            bad.append(i)
    if rq.quality <= 0.0:
        why.append("realized contacts not force closure (Q = 0)")
    return why, bad


def attempt_quality(pl: Placer, att: Attempt, rot: NDArray[np.float64]) -> RealizedQuality:
    """Q and the GGP bound of the attempt's realized contacts (computed once per report)."""
    rep = att.report
    assert rep is not None
    if att.realized is None or att.realized[0] is not rep:
        pts = np.array([c.point for c in rep.contacts if c is not None])
        nrm = np.array([c.normal for c in rep.contacts if c is not None])
        rq = realized_quality(pl.ggp, pts, nrm, rot, torque_scale=pl.lam, friction=pl.friction)
        att.realized = (rep, rq)
    return att.realized[1]


def regions_at(
    pl: Placer, rot: NDArray[np.float64], threshold_fraction: float, min_region_rows: int
) -> RegionRows:
    """The regions at orientation `rot` (module docstring, step 1)."""
    values = pl.evaluator.contact_values(rot[None], exact=True)[0]
    qp = pl.ggp.quality
    objective = float(values.max(axis=1).min())
    threshold = min(threshold_fraction * qp, objective - threshold_fraction * qp)
    n_min = min(min_region_rows, max(1, int(MIN_REGION_SHARE * values.shape[1])))
    return RegionRows.at(values, threshold, n_min)


def attempt_margin(
    pl: Placer, att: Attempt, rot: NDArray[np.float64], thresholds: NDArray[np.float64]
) -> float:
    """Smallest cq_i - t_i of a complete attempt (-inf if a contact is missing)."""
    assert att.report is not None
    if not att.report.complete:
        return float("-inf")
    return float((attempt_quality(pl, att, rot).contact_quality - thresholds).min())
