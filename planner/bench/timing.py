"""Timing helpers for the benchmarks."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(fn: Callable[[], object], repeats: int = 5, min_time: float = 0.05) -> float:
    """Best wall time of ``fn`` over ``repeats`` rounds (each round loops to ``min_time``)."""
    best = float("inf")
    for _ in range(repeats):
        loops = 0
        start = time.perf_counter()
        while True:
            fn()
            loops += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        best = min(best, elapsed / loops)
    return best
