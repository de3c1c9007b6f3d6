"""``grasp plan --grasps N``: up to N distinct validated grasps of one mesh.

The first grasp is the plan's usual one (the placement over every orientation). Then
each other orientation of the search's top k is placed and validated alone, until N
grasps hold; with several prototypes (``auto``: the
``GRASPS_PROTOTYPES``; ``library``) the next prototypes add theirs. Grasps are
distinct by construction (a different orientation, or prototype), ranked by realized
GGP bound, then realized Q, best first; the plan's top-level grasp fields are the first
one's (:meth:`Plan.with_grasp`), so readers of one grasp keep working.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence

from planner.budget import BudgetExceeded
from planner.pipeline.model import GraspEntry, Plan
from planner.pipeline.sections import build_plan
from planner.pipeline.stages import (
    Loaded,
    Synthesized,
    Validator,
    place_stage,
    validate_stage,
)


def _key(entry: GraspEntry) -> tuple[float, float]:
    bound, q = entry.realized.lower_bound, entry.realized.quality
    return (
        -(bound if bound is not None else -math.inf),
        -(q if q is not None else -math.inf),
    )


def ranked(entries: Sequence[GraspEntry]) -> tuple[GraspEntry, ...]:
    """Best realized bound first, then best realized Q (a stable sort: ties keep the
    order they were found in)."""
    return tuple(sorted(entries, key=_key))


def entries_of(plan: Plan) -> tuple[GraspEntry, ...]:
    """A plan's validated grasps (its ``grasps``, else its own grasp if validated)."""
    if plan.grasps is not None:
        return plan.grasps
    return (plan.grasp(),) if plan.ok else ()


def more_grasps(
    loaded: Loaded,
    synthesized: Synthesized,
    first: Plan,
    validator: Validator,
    *,
    want: int,
    linkwise: bool = False,
    seed: int = 0,
) -> Plan:
    """``first`` with up to ``want`` validated grasps of its prototype, one per
    orientation (``first``'s own first), ranked; its ``timings_s["grasps"]`` is the time
    spent on the others [s].

    Every other orientation is placed alone with the default effort (a second pass
    with more approach poses and IK attempts on the orientations that gave none found
    no grasp on the toy plane: 0 of 15, for 3 s each, so there is none). Each grasp kept
    passed the squeeze test. When the time budget runs out, the grasps found so far are
    kept."""
    start = time.perf_counter()
    entries = list(entries_of(first))
    syn = synthesized.synthesis
    try:
        for k in range(len(syn.grasps)):
            if not first.ok or len(entries) >= want:
                break
            if k != first.orientation_index:
                entry = _place_one(loaded, synthesized, k, validator, linkwise, seed)
                entries += [entry] if entry is not None else []
    except BudgetExceeded:  # keep the grasps found so far
        pass
    timings = dict(first.timings_s or {})
    timings["grasps"] = time.perf_counter() - start
    timings["total"] = timings.get("total", 0.0) + timings["grasps"]
    return with_grasps(dataclasses.replace(first, timings_s=timings), entries, want)


def _place_one(
    loaded: Loaded,
    synthesized: Synthesized,
    k: int,
    validator: Validator,
    linkwise: bool,
    seed: int,
) -> GraspEntry | None:
    """The validated grasp of orientation ``k`` placed alone, or None."""
    syn = synthesized.synthesis
    one = dataclasses.replace(
        synthesized, synthesis=dataclasses.replace(syn, grasps=(syn.grasps[k],))
    )
    placed = place_stage(loaded, one, validator, linkwise=linkwise, seed=seed)
    validation = validate_stage(loaded, placed)
    if not validation.validated:
        return None
    plan = build_plan(loaded, one, placed, validation, None, {})
    return dataclasses.replace(plan.grasp(), orientation_index=k)


def with_grasps(plan: Plan, entries: Sequence[GraspEntry], want: int) -> Plan:
    """``plan`` with the best ``want`` of ``entries`` as its ``grasps`` and the first
    at the top level (``plan`` must be the first's prototype's plan)."""
    best = ranked(entries)[:want]
    top = plan.with_grasp(best[0]) if best else plan
    return dataclasses.replace(top, grasps=best)


def merge(plans: Sequence[Plan], want: int) -> Plan:
    """One plan of several prototypes' plans (each with its ``grasps``): the plan of
    the best grasp's prototype, with the best ``want`` grasps of all (the last plan
    when none validated)."""
    entries = ranked([e for p in plans for e in entries_of(p)])[:want]
    if not entries:
        return dataclasses.replace(plans[-1], grasps=())
    base = next(p for p in plans if p.ok and entries[0] in entries_of(p))
    return dataclasses.replace(base.with_grasp(entries[0]), grasps=entries)
