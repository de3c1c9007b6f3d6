"""From the grid to the answer: a pool of distinct orientations, refined continuously.

Grid values 5-10 degrees off an optimum can rank it low (the objective is steep), so a
wide pool of distinct orientations gets a short refinement of the contact quality, and
the best of it (by the chosen objective) a long one.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.parallel import fork_map
from planner.search.bnb import concatenated
from planner.search.levels import Level, LevelEvaluator
from planner.so3 import rotation_angle

#: Rounds of the screened ranking's floor before every cell is resolved (cells that
#: tie at the floor can otherwise take one round each).
RESOLVE_ROUNDS = 4
#: The pool is drawn from this many best cells per requested orientation.
POOL_DEPTH = 200


def nelder_mead(
    value: Callable[[NDArray[np.float64]], float],
    start: NDArray[np.float64],
    radius: float,
    iterations: int,
) -> NDArray[np.float64]:
    """Continuous local refinement (Nelder-Mead on a rotation vector) of max-min cq,
    ``value`` of an orientation (float32, as the grid; the answer is redone in float64)."""
    from scipy.optimize import minimize
    from scipy.spatial.transform import Rotation

    def rot(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return start @ Rotation.from_rotvec(x).as_matrix()

    def cost(x: NDArray[np.float64]) -> float:
        return -value(rot(x))

    x = np.zeros(3)
    best = cost(x)
    size = 0.5 * radius
    for _ in range(4):  # restarts with a shrinking simplex: the objective has kinks
        res = minimize(
            cost,
            x,
            method="Nelder-Mead",
            options={
                "initial_simplex": np.vstack([x, x + size * np.eye(3)]),
                "maxfev": iterations // 4,
                "xatol": 1e-6,
                "fatol": 1e-10,
            },
        )
        if res.fun < best:
            x, best = res.x, float(res.fun)
        size *= 0.3
    return rot(x)


def distinct(
    rotations: NDArray[np.float64], order: NDArray[np.intp], k: int, separation: float
) -> list[int]:
    """Up to ``k`` of ``order`` (indices of ``rotations``), each more than ``separation``
    [rad] from those chosen before it."""
    chosen: list[int] = []
    for idx in order:
        if all(rotation_angle(rotations[idx], rotations[j]) > separation for j in chosen):
            chosen.append(int(idx))
            if len(chosen) == k:
                break
    return chosen


def _next_floor(
    impl: LevelEvaluator, levels: tuple[Level, ...], lower: NDArray, used: NDArray
) -> float:
    """A floor below which about twice the cells read lie by their bounds, at least a
    quarter of the exact values' range lower (bounds crowd just below a floor), and
    below the values read (ties included, as the dense ranking orders equal values by
    index)."""
    bound = np.where(np.isfinite(lower), lower, concatenated(levels, "ubl"))
    want = min(bound.size, 2 * used.size + 64)
    floor = float(np.partition(bound, bound.size - want)[bound.size - want])
    exact = lower[np.isfinite(lower)]
    floor = min(floor, impl.floor - max(0.25 * (float(exact.max()) - impl.floor), 1e-4))
    read = lower[used][np.isfinite(lower[used])]
    if read.size:
        floor = min(floor, float(np.nextafter(read.min(), -np.inf)))
    return floor


def select_pool(
    impl: LevelEvaluator, levels: tuple[Level, ...], k: int, depth: int, separation: float
) -> list[int]:
    """``k`` distinct orientations (indices into the levels' concatenated cells), best
    first: the dense ranking's, resolving screened cells until it is read exactly."""
    rot_all = concatenated(levels, "rotations")
    rounds = 0
    while True:
        lower = concatenated(levels, "lower")
        order = np.argsort(-lower, kind="stable")
        pool = distinct(rot_all, order[:depth], k, separation)
        # The ranking is the dense one as far as it was read: every value above the
        # floor is exact, every other one below it.
        used = order[
            : (int(np.flatnonzero(np.isin(order, pool[-1:]))[0]) + 1) if len(pool) == k else depth
        ]
        if impl.floor == -np.inf or bool(np.all(lower[used] > impl.floor)):
            return pool
        floor = _next_floor(impl, levels, lower, used)
        rounds += 1
        budget.check("search")
        if rounds > RESOLVE_ROUNDS:
            floor = -np.inf  # ties at the floor: the screen is not paying off, resolve all
        impl.resolve(list(levels), floor)


def refine_pool(
    impl: LevelEvaluator,
    starts: list[NDArray[np.float64]],
    *,
    objective: str,
    top_k: int,
    radius: float,
    iterations: int,
) -> tuple[list[NDArray[np.float64]], NDArray[np.float64]]:
    """A short refinement of every start, then the best ``top_k`` distinct ones (by the
    objective) a long one. Returns their rotations and screened region areas."""
    ev = impl.ev

    # The refinements are independent (the values do not depend on the evaluator's
    # caches): on two cores when there are two.
    def quick_one(r0: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
        r = nelder_mead(impl.value, r0, radius, iterations // 6)
        return r, (float(impl.lowers(r[None])[0]) if objective == "quality" else np.nan)

    budget.check("search")
    quick_values = fork_map(quick_one, starts)
    quick = [r for r, _ in quick_values]
    if objective == "area":
        s = ev.evaluate(np.asarray(quick), area=True)
        key = s.area + 1e-9 * s.lower
    else:
        key = np.array([v for _, v in quick_values])
    kept: list[NDArray[np.float64]] = []
    for i in np.argsort(-key, kind="stable"):
        if all(rotation_angle(quick[i], r) > radius for r in kept):
            kept.append(quick[i])
        if len(kept) == top_k:
            break
    budget.check("search")
    if objective == "quality":
        kept = fork_map(lambda r: nelder_mead(impl.value, r, radius / 4, iterations), kept)
    return kept, ev.evaluate(np.asarray(kept), area=True).area
