"""Prototype selection: plan an object with several prototypes, keep the best grasp.

The best plan is a validated one ("ok") before any other, then the one with the
highest realized exact quality, then the highest realized bound.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any


def plan_rank(plan: dict[str, Any]) -> tuple[int, float, float]:
    """Sort key: larger is better."""
    realized = plan.get("realized") or {}
    q = realized.get("quality")
    b = realized.get("lower_bound")
    return (
        int(plan.get("status") == "ok"),
        float(q) if q is not None else float("-inf"),
        float(b) if b is not None else float("-inf"),
    )


def best_plan(plans: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The best of several plans of one object (ties: the first)."""
    ranked = list(plans)
    if not ranked:
        raise ValueError("no plans to choose from")
    return max(ranked, key=plan_rank)


def plan_with_prototypes(
    mesh_path: str,
    prototypes: Iterable[str],
    planner: Callable[..., dict[str, Any]] | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Plan ``mesh_path`` with every prototype and return the best plan, with the others'
    summaries under ``"alternatives"``."""
    if planner is None:
        from planner.plan import plan_grasp

        planner = plan_grasp
    plans = [planner(mesh_path, prototype=p, **options) for p in prototypes]
    best = dict(best_plan(plans))
    best["alternatives"] = [
        {
            "prototype": p.get("prototype"),
            "status": p.get("status"),
            "quality": (p.get("realized") or {}).get("quality"),
        }
        for p in plans
    ]
    return best
