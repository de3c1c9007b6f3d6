"""The plan's time budget: a :class:`Deadline` and the checks the long stages make.

``grasp plan --budget S`` (default ``DEFAULT_BUDGET_S``) gives every object at most S
seconds: :func:`planner.plan.plan_grasp` makes a :class:`Deadline` and activates it
for the duration of the plan; the stages call :func:`check` between steps and inside
their long loops (the orientation search's branch and bound and refinements, the
placement's attempts, before each squeeze test). When the time is up, :func:`check`
raises :class:`BudgetExceeded` naming the stage that was running; ``plan_grasp``
turns it into a plan with status "no_grasp" (exit 3) whose ``budget`` section says
which stage ran out.

Checks are made only in the process that activated the deadline: the search's forked
workers (:func:`planner.parallel.fork_map`) never raise; the grid sweeps' workers stop
their loop early when :func:`out_of_time` (the parent raises as soon as they return).
Steps that cannot be interrupted (one squeeze test, one decomposition) may overrun
the budget by their own length.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass

from planner.exceptions import InvalidInputError

DEFAULT_BUDGET_S = 60.0
"""[s] Default time budget of one ``grasp plan`` (every prototype the portfolio tries)."""


STOP_MARGIN_S = 5.0
STOP_MARGIN = 0.1
"""The plan stops when less than ``min(STOP_MARGIN_S, STOP_MARGIN * budget)`` seconds
are left: time for the stage running to reach its next check, for forked workers to
finish their share, for the plan to be written and the process to exit."""


class BudgetExceeded(Exception):  # noqa: N818 - not an error of the input: exit 3, not 2
    """The plan's time budget ran out in ``stage`` (not a ``PlannerError``: exit 3)."""

    def __init__(self, stage: str, budget_s: float, elapsed_s: float) -> None:
        self.stage = stage
        self.budget_s = budget_s
        self.elapsed_s = elapsed_s
        super().__init__(
            f"time budget of {budget_s:g} s ran out in stage {stage!r} "
            f"(after {elapsed_s:.1f} s); raise it with --budget"
        )


@dataclass(frozen=True)
class Deadline:
    """A time budget started at ``start`` (``time.perf_counter()`` seconds).

    Attributes:
        budget_s: Seconds allowed (``inf``: no limit).
        start: ``time.perf_counter()`` when the budget started.
        pid: The process that checks it (forked children never raise).
    """

    budget_s: float
    start: float
    pid: int

    @staticmethod
    def after(budget_s: float) -> Deadline:
        """A deadline ``budget_s`` seconds from now; ``InvalidInputError`` unless > 0."""
        try:
            value = float(budget_s)
        except (TypeError, ValueError):
            message = f"budget must be a number of seconds, got {budget_s!r}"
            raise InvalidInputError(message) from None
        if math.isnan(value) or value <= 0:
            raise InvalidInputError(f"budget must be > 0 seconds, got {budget_s!r}")
        return Deadline(value, time.perf_counter(), os.getpid())

    def elapsed(self) -> float:
        """Seconds since the start."""
        return time.perf_counter() - self.start

    def remaining(self) -> float:
        """Seconds left (negative once expired; ``inf`` without a limit)."""
        return self.budget_s - self.elapsed()

    def expired(self) -> bool:
        """The budget is used up, but for its stop margin (``STOP_MARGIN``)."""
        return self.remaining() <= min(STOP_MARGIN_S, STOP_MARGIN * self.budget_s)

    def check(self, stage: str) -> None:
        """Raise :class:`BudgetExceeded` for ``stage`` if the budget is used up (in the
        process that made the deadline only)."""
        if os.getpid() == self.pid and self.expired():
            raise BudgetExceeded(stage, self.budget_s, self.elapsed())


_active: list[Deadline] = []


@contextlib.contextmanager
def active(deadline: Deadline) -> Iterator[Deadline]:
    """Make ``deadline`` the one :func:`check` reads, for the ``with`` block."""
    _active.append(deadline)
    try:
        yield deadline
    finally:
        _active.remove(deadline)


def current() -> Deadline | None:
    """The active deadline (the innermost), or ``None``."""
    return _active[-1] if _active else None


def out_of_time() -> bool:
    """The active deadline (inherited by forked workers too) is used up: a worker's loop
    stops early, its partial share unused since the parent raises at its next check."""
    return bool(_active) and _active[-1].expired()


def check(stage: str) -> None:
    """:meth:`Deadline.check` of the active deadline; nothing if none is active."""
    if _active:
        _active[-1].check(stage)
