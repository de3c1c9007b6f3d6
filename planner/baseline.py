"""Direct-search baseline in 3-D: what a user would write without the GGP (issue 4).

Choose ``c`` contacts among the target's candidate contacts (the rows of a
:class:`~planner.boundary.BoundarySurface`: the same candidates the GGP search picks
from) and maximize the exact hull quality ``Q`` (eqs. 1-4,
:func:`planner.quality.grasp_quality`) evaluated at every step:

- a *restart* draws ``c`` distinct candidates uniformly at random;
- a *move* replaces one contact (chosen at random) by one of its ``neighbours``
  nearest candidates (probability ``local_fraction``) or by any candidate, and, when
  the orientation matters, perturbs the object's orientation instead with
  probability ``1 / (c + 1)``; a move is kept if it raises ``Q`` (first improvement);
- after ``patience`` moves in a row without improvement the search restarts.

With the ball task ``TS_ball`` the orientation does not change ``Q`` (``B(R)`` is
orthogonal), so it is searched only for other tasks (``search_orientation=None``).
The search is deterministic given the generator when it is stopped by
``max_evaluations`` (a time cap stops it at a load-dependent point).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from planner.boundary import BoundarySurface
from planner.exceptions import InvalidInputError
from planner.quality import grasp_quality
from planner.task import BallTask, Task, as_task
from planner.wrench import rotation_block


@dataclass(frozen=True, eq=False)
class BaselineResult:
    """Outcome of :func:`direct_search`.

    Attributes:
        quality: Best exact ``Q`` found (0 if no force-closure grasp was seen).
        rows: ``(c,)`` candidate rows (of the boundary surface) of its contacts.
        rotation: ``(3, 3)`` its object orientation relative to the prototype frame.
        points: ``(c, 3)`` its contact points [m] in the object frame.
        normals: ``(c, 3)`` their outward normals.
        wrenches: ``(c, k, 6)`` their wrenches, rotated by ``rotation``: ``quality`` is
            ``grasp_quality(wrenches, task)``.
        target: The quality the search was asked to reach (``None``: none).
        time_to_target_s: Wall time until ``quality >= target`` [s], or ``None``.
        evaluations: Hull evaluations made.
        restarts: Random restarts begun.
        time_s: Total wall time [s].
        history: Every improvement of the best ``Q`` as ``(time [s], evaluations, Q)``,
            in order (``Q`` strictly increasing).
    """

    quality: float
    rows: NDArray[np.intp]
    rotation: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    target: float | None
    time_to_target_s: float | None
    evaluations: int
    restarts: int
    time_s: float
    history: tuple[tuple[float, int, float], ...]

    def time_to(self, quality: float) -> float | None:
        """Wall time [s] at which the search first reached ``quality``, or ``None``."""
        for t, _, q in self.history:
            if q >= quality:
                return t
        return None


def direct_search(
    surface: BoundarySurface,
    n_contacts: int,
    rng: np.random.Generator,
    *,
    task: Task | None = None,
    target: float | None = None,
    time_cap_s: float = 10.0,
    max_evaluations: int | None = None,
    neighbours: int = 16,
    local_fraction: float = 0.5,
    patience: int | None = None,
    search_orientation: bool | None = None,
    orientation_step_rad: float = 0.2,
) -> BaselineResult:
    """Random restarts plus local search over contact choices, exact ``Q`` at every step.

    Args:
        surface: The target's candidate contacts (in the prototype's ``lam``).
        n_contacts: Number of contacts ``c`` (at most the number of candidates).
        rng: Random generator (the only source of randomness).
        task: Task wrench space (``None``: ``TS_ball``).
        target: Stop as soon as ``Q >= target`` (``None``: run to a cap).
        time_cap_s: Wall-time budget [s].
        max_evaluations: Hull-evaluation budget (``None``: no limit).
        neighbours: Size of the "nearby candidate" set of a contact (nearest points).
        local_fraction: Probability that a replacement is a nearby candidate.
        patience: Moves without improvement before a restart (``None``: ``20 * c``).
        search_orientation: Also move the orientation (``None``: unless the task is a
            ball, for which ``Q`` does not depend on it).
        orientation_step_rad: Standard deviation of an orientation move's angle [rad].
    """
    _check_budget(len(surface), n_contacts, time_cap_s, max_evaluations, neighbours)
    if not 0.0 <= local_fraction <= 1.0:
        raise InvalidInputError(f"local_fraction must be in [0, 1], got {local_fraction}")
    ts = as_task(task)
    rotate = not isinstance(ts, BallTask) if search_orientation is None else search_orientation
    wait = 20 * n_contacts if patience is None else int(patience)
    if wait < 1:
        raise InvalidInputError(f"patience must be >= 1 or None, got {patience}")
    search = _Search(
        surface, n_contacts, rng, ts, rotate, target, time_cap_s, max_evaluations, neighbours
    )
    while search.reached is None and not search.out_of_budget():
        search.climb(wait, local_fraction, orientation_step_rad)
    best_rows, best_rot = search.best_rows, search.best_rot
    return BaselineResult(
        quality=max(search.best_q, 0.0),
        rows=best_rows,
        rotation=best_rot,
        points=surface.points[best_rows],
        normals=surface.normals[best_rows],
        wrenches=surface.wrenches[best_rows] @ rotation_block(best_rot).T,
        target=target,
        time_to_target_s=search.reached,
        evaluations=search.evals,
        restarts=search.restarts,
        time_s=time.perf_counter() - search.start,
        history=tuple(search.history),
    )


def _check_budget(
    m: int, n_contacts: int, time_cap_s: float, max_evaluations: int | None, neighbours: int
) -> None:
    """Raise `InvalidInputError` on a contact count or budget `direct_search` cannot use."""
    if not 1 <= n_contacts <= m:
        raise InvalidInputError(
            f"n_contacts must be in [1, {m}] (the candidates), got {n_contacts}"
        )
    if not time_cap_s > 0:
        raise InvalidInputError(f"time_cap_s must be > 0, got {time_cap_s}")
    if max_evaluations is not None and max_evaluations < 1:
        raise InvalidInputError(f"max_evaluations must be >= 1 or None, got {max_evaluations}")
    if neighbours < 1:
        raise InvalidInputError(f"neighbours must be >= 1, got {neighbours}")


class _Search:
    """The running state of one `direct_search`: budget, best grasp so far, history."""

    def __init__(
        self,
        surface: BoundarySurface,
        n_contacts: int,
        rng: np.random.Generator,
        task: Task,
        rotate: bool,
        target: float | None,
        time_cap_s: float,
        max_evaluations: int | None,
        neighbours: int,
    ) -> None:
        self.start = time.perf_counter()
        self.m, self.c, self.rng = len(surface), n_contacts, rng
        self.task, self.rotate = task, rotate
        self.target, self.time_cap_s, self.max_evaluations = target, time_cap_s, max_evaluations
        self.k = min(neighbours + 1, self.m)
        tree = cKDTree(surface.points)
        self.near = tree.query(surface.points, k=self.k)[1].reshape(self.m, self.k)[:, 1:]
        self.wrenches = surface.wrenches
        self.evals = self.restarts = 0
        self.best_q, self.best_rows, self.best_rot = -1.0, np.arange(n_contacts), np.eye(3)
        self.reached: float | None = None
        self.history: list[tuple[float, int, float]] = []

    def quality(self, rows: NDArray[np.intp], rot: NDArray[np.float64]) -> float:
        """Exact ``Q`` of the contacts ``rows`` at orientation ``rot`` (one evaluation)."""
        self.evals += 1
        w = self.wrenches[rows]
        if self.rotate:
            w = w @ rotation_block(rot).T
        return grasp_quality(w, self.task)

    def out_of_budget(self) -> bool:
        if self.max_evaluations is not None and self.evals >= self.max_evaluations:
            return True
        return time.perf_counter() - self.start > self.time_cap_s

    def _record(self, q: float, rows: NDArray[np.intp], rot: NDArray[np.float64]) -> None:
        """Keep ``(rows, rot)`` if it beats the best so far; note the target's time."""
        if q > self.best_q:
            self.best_q, self.best_rows, self.best_rot = q, rows.copy(), rot.copy()
            now = time.perf_counter() - self.start
            self.history.append((now, self.evals, q))
            if self.target is not None and q >= self.target:
                self.reached = now

    def _move(
        self, rows: NDArray[np.intp], rot: NDArray[np.float64], local_fraction: float, step: float
    ) -> tuple[NDArray[np.intp], NDArray[np.float64]] | None:
        """A random neighbour of ``(rows, rot)``, or None if it repeats a contact."""
        rng = self.rng
        if self.rotate and rng.random() < 1.0 / (self.c + 1):
            turn = Rotation.from_rotvec(step * rng.normal(size=3))
            return rows, rot @ turn.as_matrix()
        i = int(rng.integers(self.c))
        if rng.random() < local_fraction and self.k > 1:
            cand = int(self.near[rows[i], rng.integers(self.k - 1)])
        else:
            cand = int(rng.integers(self.m))
        if cand in rows:
            return None
        new_rows = rows.copy()
        new_rows[i] = cand
        return new_rows, rot

    def climb(self, wait: int, local_fraction: float, step: float) -> None:
        """One restart: a random grasp, improved by first-improvement moves until
        ``wait`` moves in a row fail, the target is reached or the budget runs out."""
        self.restarts += 1
        rows = self.rng.choice(self.m, size=self.c, replace=False)
        rot = Rotation.random(random_state=self.rng).as_matrix() if self.rotate else np.eye(3)
        q = self.quality(rows, rot)
        stale = 0
        while True:
            self._record(q, rows, rot)
            if self.reached is not None or stale >= wait or self.out_of_budget():
                return
            move = self._move(rows, rot, local_fraction, step)
            if move is None:
                stale += 1
                continue
            new_q = self.quality(*move)
            if new_q > q:
                (rows, rot), q, stale = move, new_q, 0
            else:
                stale += 1
