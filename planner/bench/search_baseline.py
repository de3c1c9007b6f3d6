"""The direct-search comparison of ``grasp bench search``: the time for
:func:`planner.baseline.direct_search` to reach our result's exact ``Q``, and the ratio.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planner.baseline import direct_search
from planner.grasp_prototype import GraspPrototype
from planner.mesh import ObjectMesh
from planner.synthesis import synthesize_contacts

#: The target ratio of the direct search's time over ours.
TARGET_RATIO = 100.0


def _median_time(times: list[float | None]) -> float | None:
    """Median with ``None`` (never reached) counted as +inf; ``None`` if that is the median."""
    values = sorted(np.inf if t is None else t for t in times)
    mid = float(np.median(values))
    return None if not np.isfinite(mid) else mid


def bench_ratio(
    name: str,
    mesh: ObjectMesh,
    proto: GraspPrototype,
    *,
    covering_deg: float = 10.0,
    cap_s: float = 60.0,
    seeds: int = 3,
) -> dict[str, Any]:
    """Time for the direct search to reach our result's exact ``Q``, and the ratio."""
    ggp = proto.generalize()
    first = synthesize_contacts(mesh, proto, covering_deg=covering_deg)
    goal = first.best.quality
    surface = first.surface
    times: list[float | None] = []
    found: list[float] = []
    failures = 0
    for seed in range(seeds):
        if failures > seeds // 2:  # the median is already "never": skip the rest
            break
        res = direct_search(
            surface,
            ggp.n_contacts,
            np.random.default_rng(seed),
            task=ggp.task,
            target=goal,
            time_cap_s=cap_s,
        )
        times.append(res.time_to_target_s)
        found.append(res.quality)
        failures += res.time_to_target_s is None
    second = synthesize_contacts(mesh, proto, covering_deg=covering_deg)
    ours = 0.5 * (first.timings_s["total"] + second.timings_s["total"])
    # What the direct search finds in the time our search takes.
    in_our_time = [
        direct_search(
            surface, ggp.n_contacts, np.random.default_rng(100 + s), task=ggp.task, time_cap_s=ours
        ).quality
        for s in range(seeds)
    ]
    median = _median_time(times)
    lower = median is None
    closure = goal > 0
    # Without force closure (Q = 0) the baseline "reaches" our Q at its first step, and
    # any grasp it finds beats ours: no ratio.
    ratio = ((cap_s if median is None else median) / ours) if closure else None
    return {
        "object": name,
        "faces": int(mesh.faces.shape[0]),
        "ours_time_s": ours,
        "ours_quality": goal,
        "ours_force_closure": closure,
        "ours_lower_bound": first.best.lower_bound,
        "baseline_time_to_our_q_s": times,
        "baseline_median_s": median,
        "baseline_best_q_per_seed": found,
        "baseline_q_within_our_time": in_our_time,
        "ratio": ratio,
        "ratio_is_lower_bound": lower and closure,
        "cap_s": cap_s,
        "meets_target_100x": bool(ratio is not None and ratio >= TARGET_RATIO),
    }
