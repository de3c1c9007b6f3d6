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
    m = len(surface)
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
    if not 0.0 <= local_fraction <= 1.0:
        raise InvalidInputError(f"local_fraction must be in [0, 1], got {local_fraction}")
    ts = as_task(task)
    rotate = not isinstance(ts, BallTask) if search_orientation is None else search_orientation
    wait = 20 * n_contacts if patience is None else int(patience)
    if wait < 1:
        raise InvalidInputError(f"patience must be >= 1 or None, got {patience}")

    start = time.perf_counter()
    k = min(neighbours + 1, m)
    near = cKDTree(surface.points).query(surface.points, k=k)[1].reshape(m, k)[:, 1:]
    wrenches = surface.wrenches
    evals = restarts = 0
    best_q, best_rows, best_rot = -1.0, np.arange(n_contacts), np.eye(3)
    reached: float | None = None
    history: list[tuple[float, int, float]] = []

    def quality(rows: NDArray[np.intp], rot: NDArray[np.float64]) -> float:
        nonlocal evals
        evals += 1
        w = wrenches[rows]
        if rotate:
            w = w @ rotation_block(rot).T
        return grasp_quality(w, ts)

    def out_of_budget() -> bool:
        if max_evaluations is not None and evals >= max_evaluations:
            return True
        return time.perf_counter() - start > time_cap_s

    while reached is None and not out_of_budget():
        restarts += 1
        rows = rng.choice(m, size=n_contacts, replace=False)
        rot = Rotation.random(random_state=rng).as_matrix() if rotate else np.eye(3)
        q = quality(rows, rot)
        stale = 0
        while True:
            if q > best_q:
                best_q, best_rows, best_rot = q, rows.copy(), rot.copy()
                now = time.perf_counter() - start
                history.append((now, evals, q))
                if target is not None and q >= target:
                    reached = now
            if reached is not None or stale >= wait or out_of_budget():
                break
            new_rows, new_rot = rows, rot
            if rotate and rng.random() < 1.0 / (n_contacts + 1):
                step = Rotation.from_rotvec(orientation_step_rad * rng.normal(size=3))
                new_rot = rot @ step.as_matrix()
            else:
                i = int(rng.integers(n_contacts))
                if rng.random() < local_fraction and k > 1:
                    cand = int(near[rows[i], rng.integers(k - 1)])
                else:
                    cand = int(rng.integers(m))
                if cand in rows:
                    stale += 1
                    continue
                new_rows = rows.copy()
                new_rows[i] = cand
            new_q = quality(new_rows, new_rot)
            if new_q > q:
                rows, rot, q, stale = new_rows, new_rot, new_q, 0
            else:
                stale += 1

    w = wrenches[best_rows] @ rotation_block(best_rot).T
    return BaselineResult(
        quality=max(best_q, 0.0),
        rows=best_rows,
        rotation=best_rot,
        points=surface.points[best_rows],
        normals=surface.normals[best_rows],
        wrenches=w,
        target=target,
        time_to_target_s=reached,
        evaluations=evals,
        restarts=restarts,
        time_s=time.perf_counter() - start,
        history=tuple(history),
    )
