"""The sampling planner's loop: batches of random hands, closed, filtered, squeezed.

`plan_baseline(mesh, budget_s=60, seed=0)`:

1. Load the object as `grasp plan` does (`planner.mesh.load_solid`, the size limits of
   `planner.plan.check_size`) and build the GGP placement's scene (the same convex
   parts, `planner.hand.decompose`).
2. Until the budget is spent (or `max_samples` hands were drawn): draw a batch of
   `BaselineConfig.batch` samples (`planner.baseline_hand.hands`), close them on the
   available cores (`planner.parallel.fork_map`, as the GGP placement closes its
   approach poses), keep those that pass the checks, and squeeze-test them best Q
   first with the GGP planner's test (`squeeze_test`, frictional mode, the plan's
   `SqueezeConfig(density=DENSITY)`).
3. Every passed squeeze is a validated grasp, stamped with the seconds since the
   start of the call; a squeeze that ends after the budget does not count.

The draws depend on the seed only (one generator, drawn in sample order in this
process), so with `max_samples` and an ample budget the run is deterministic; with a
budget, how far it gets depends on the machine.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from planner.baseline_hand.hands import HandScene, close_hand, draw_sample, hand_scene
from planner.baseline_hand.values import BaselineConfig, BaselineGrasp, BaselineResult, ClosedHand
from planner.exceptions import InvalidInputError
from planner.mesh import ObjectMesh
from planner.parallel import fork_map


def _budget(budget_s: float) -> float:
    try:
        value = float(budget_s)
    except (TypeError, ValueError):
        raise InvalidInputError(f"budget must be a number of seconds, got {budget_s!r}") from None
    if not value >= 0:
        raise InvalidInputError(f"budget must be >= 0 seconds, got {budget_s!r}")
    return value


def _object(mesh: ObjectMesh | str | os.PathLike[str]) -> ObjectMesh:
    """The object as `grasp plan` loads it (bad input raises `InvalidInputError`)."""
    from planner.plan import check_size

    if isinstance(mesh, ObjectMesh):
        solid = mesh
    else:
        from planner.mesh import load_solid

        solid = load_solid(mesh)
    if solid.volume is None or not solid.volume > 0:
        raise InvalidInputError("the mesh is not closed (no volume): the squeeze needs a solid")
    check_size(solid)
    return solid


def plan_baseline(
    mesh: ObjectMesh | str | os.PathLike[str],
    *,
    budget_s: float = 60.0,
    seed: int = 0,
    config: BaselineConfig | None = None,
    max_samples: int | None = None,
    max_grasps: int | None = None,
    squeeze_config: Any = None,
    workers: int | None = None,
) -> BaselineResult:
    """Validated grasps of `mesh` by sampling, within `budget_s` [s] (module docstring).

    Args:
        mesh: An `ObjectMesh` (COM frame) or a mesh file.
        budget_s: Seconds from the call's start (loading included); 0 does nothing.
        seed: Seed of the draws.
        config: The sampling (default `BaselineConfig()`).
        max_samples: Stop after this many samples (None: only the budget stops).
        max_grasps: Stop after this many validated grasps (None: none).
        squeeze_config: A `SqueezeConfig` (default: the plan's, `DENSITY`).
        workers: Processes that close a batch (None: `planner.parallel`'s choice).

    Returns:
        A `BaselineResult`; no grasp is a value with reasons, not an error.

    Raises:
        InvalidInputError: A negative budget, or a mesh `grasp plan` would refuse.
    """
    start = time.perf_counter()
    budget = _budget(budget_s)
    cfg = config if config is not None else BaselineConfig()
    if budget == 0 or max_samples == 0:
        why = "a budget of 0 s: nothing sampled" if budget == 0 else "max_samples = 0"
        return BaselineResult((), 0, 0, {}, budget, seed, time.perf_counter() - start, 0.0, (why,))
    from planner.hand.squeeze import SqueezeConfig
    from planner.plan import DENSITY

    sq_cfg = squeeze_config if squeeze_config is not None else SqueezeConfig(density=DENSITY)
    solid = _object(mesh)
    scene = hand_scene(solid)
    setup = time.perf_counter() - start
    rng = np.random.default_rng(seed)
    grasps: list[BaselineGrasp] = []
    rejected: Counter[str] = Counter()
    n = tests = 0

    def left() -> float:
        return budget - (time.perf_counter() - start)

    def done() -> bool:
        return (
            left() <= 0
            or (max_samples is not None and n >= max_samples)
            or (max_grasps is not None and len(grasps) >= max_grasps)
        )

    while not done():
        size = cfg.batch if max_samples is None else min(cfg.batch, max_samples - n)
        samples = [draw_sample(scene, cfg, rng, n + i) for i in range(size)]
        n += size
        hands = _close_all(scene, samples, cfg, workers)
        for h in hands:
            if not h.ok:
                rejected[_kind(h.reason)] += 1
        tests += _squeeze_best(solid, hands, sq_cfg, grasps, rejected, start, budget, max_grasps)
    reasons: tuple[str, ...] = ()
    if not grasps:
        reasons = (
            f"no validated grasp in {n} samples and {tests} squeeze tests "
            f"(budget {budget:g} s): " + ", ".join(f"{k} {v}" for k, v in rejected.most_common()),
        )
    return BaselineResult(
        tuple(grasps), n, tests, dict(rejected), budget, seed,
        time.perf_counter() - start, setup, reasons,
    )  # fmt: skip


def _kind(reason: str) -> str:
    """The kind of a rejection ("penetration", "self-collision", ...) for the counts."""
    for kind in ("penetration", "self-collision", "no force closure", "no contact"):
        if reason.startswith(kind):
            return kind
    return reason


def _close_all(
    scene: HandScene, samples: list[Any], cfg: BaselineConfig, workers: int | None
) -> list[ClosedHand]:
    """`close_hand` of every sample, on up to `workers` processes (each closing sets the
    whole hand pose first: a pure function of the scene and the sample)."""
    return fork_map(lambda s: close_hand(scene, s, cfg), samples, workers)


def _squeeze_best(
    solid: Any,
    hands: Sequence[ClosedHand],
    sq_cfg: Any,
    grasps: list[BaselineGrasp],
    rejected: Counter[str],
    start: float,
    budget: float,
    max_grasps: int | None,
) -> int:
    """Squeeze-test a batch's closed hands, best Q first, into `grasps`; the tests run."""
    from planner.hand.squeeze import squeeze_test

    tests = 0
    for h in sorted((h for h in hands if h.ok), key=lambda h: -h.quality):
        if budget - (time.perf_counter() - start) <= 0:
            break
        if max_grasps is not None and len(grasps) >= max_grasps:
            break
        result = squeeze_test(
            (solid.vertices, solid.faces),
            h.joints,
            h.palm_pos,
            h.palm_wxyz,
            mode="frictional",
            config=sq_cfg,
        )
        tests += 1
        stamp = time.perf_counter() - start
        if result.passed and stamp <= budget:
            grasps.append(BaselineGrasp(stamp, h, result))
        elif not result.passed:
            rejected["squeeze failed"] += 1
    return tests
