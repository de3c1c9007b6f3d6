"""Plans compared field by field, ignoring what a clock measures (and versions).

:func:`diff` yields every differing leaf of two plan JSON objects as ``(path, before,
after)``; ``scripts/compare_plans.py`` prints them for two files or folders.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

CLOCK_KEYS = frozenset(
    {"timings_s", "versions", "total_s", "wall_time_s", "search_s", "elapsed_s", "seconds"}
)
ABSENT = "<absent>"


def diff(
    a: Any,
    b: Any,
    *,
    ignore: frozenset[str] = CLOCK_KEYS,
    rel: float = 1e-9,
    abs_tol: float = 1e-12,
    path: str = "",
) -> Iterator[tuple[str, Any, Any]]:
    """``(path, before, after)`` for every differing leaf of two JSON values."""  # fmt: skip
    if isinstance(a, dict) and isinstance(b, dict):
        for key in [*a, *(k for k in b if k not in a)]:
            if key in ignore:
                continue
            sub = f"{path}.{key}" if path else key
            if key not in b or key not in a:
                yield sub, a.get(key, ABSENT), b.get(key, ABSENT)
            else:
                yield from diff(a[key], b[key], ignore=ignore, rel=rel, abs_tol=abs_tol, path=sub)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            yield f"{path} (length)", len(a), len(b)
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            yield from diff(x, y, ignore=ignore, rel=rel, abs_tol=abs_tol, path=f"{path}[{i}]")
    elif _number(a) and _number(b):
        if not math.isclose(a, b, rel_tol=rel, abs_tol=abs_tol):
            yield path, a, b
    elif a != b or type(a) is not type(b):
        yield path, a, b


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)
