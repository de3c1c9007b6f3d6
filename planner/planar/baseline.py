"""Direct-search baseline: what a user would write without the GGP (issue 3, item 7).

Optimize the target's orientation and the positions of ``c`` point-edge contacts on
its boundary (arc-length coordinates along the perimeter) by random restarts plus a
compass (pattern) search, evaluating the exact hull quality ``Q`` (eqs. 1-4,
:func:`planner.quality.grasp_quality`) at every step. With ``TS_ball`` the
orientation does not change ``Q`` (``B`` is orthogonal), but it is searched anyway,
as it must be for a general task.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.planar.boundary import BoundaryCurve
from planner.planar.synthesis import rotation
from planner.quality import grasp_quality
from planner.task import Task
from planner.wrench import contact_wrenches


@dataclass(frozen=True, eq=False)
class BaselineResult:
    """Outcome of the direct search.

    Attributes:
        quality: Best exact ``Q`` found.
        theta: Its orientation [rad].
        positions: Perimeter coordinates of its contacts ``(c,)`` [m].
        points: Its contact points in the target's frame ``(c, 2)`` [m].
        target: The quality the search was asked to reach (``None``: none).
        time_to_target_s: Wall time until ``quality >= target`` [s], or ``None``.
        evaluations: Number of hull evaluations.
        restarts: Number of random restarts begun.
        time_s: Total wall time [s].
        history: Every improvement of the best quality as ``(time [s], Q)``, in order.
    """

    quality: float
    theta: float
    positions: NDArray[np.float64]
    points: NDArray[np.float64]
    target: float | None
    time_to_target_s: float | None
    evaluations: int
    restarts: int
    time_s: float
    history: tuple[tuple[float, float], ...]

    def time_to(self, quality: float) -> float | None:
        """Wall time [s] at which the search first reached ``quality``, or ``None``."""
        for t, q in self.history:
            if q >= quality:
                return t
        return None


class PerimeterGrasp:
    """Map perimeter coordinates of point-edge contacts to wrenches and ``Q``."""

    def __init__(self, curve: BoundaryCurve, task: Task | None = None) -> None:
        self.curve = curve
        self.task = task
        self.cumulative = np.concatenate([[0.0], np.cumsum(curve.edge_length)])
        self.perimeter = float(self.cumulative[-1])

    def locate(self, u: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """Edge index and arc length of perimeter coordinates ``u`` ``(c,)`` [m]."""
        u = np.mod(u, self.perimeter)
        e = np.clip(
            np.searchsorted(self.cumulative, u, side="right") - 1, 0, self.curve.n_edges - 1
        )
        return e, np.clip(u - self.cumulative[e], 0.0, self.curve.edge_length[e])

    def quality(self, theta: float, u: NDArray[np.float64]) -> float:
        """Exact ``Q`` of contacts at ``u`` with the target rotated by ``theta``."""
        e, s = self.locate(u)
        r = rotation(theta)
        pts = self.curve.edge_points(e, s) @ r.T
        nrm = self.curve.edge_normal[e] @ r.T
        w = contact_wrenches(pts, nrm, torque_scale=self.curve.torque_scale)
        return grasp_quality(w, self.task)


def direct_search(
    curve: BoundaryCurve,
    n_contacts: int,
    rng: np.random.Generator,
    *,
    task: Task | None = None,
    target: float | None = None,
    time_cap_s: float = 10.0,
    min_step: float = 1e-7,
) -> BaselineResult:
    """Random restarts plus compass search over orientation and contact positions.

    Args:
        curve: Target boundary curve (in the prototype's ``lam``).
        n_contacts: Number of contacts ``c``.
        rng: Random generator for the restarts.
        task: Task wrench space (``None``: ``TS_ball``).
        target: Stop as soon as ``Q >= target`` (``None``: run until ``time_cap_s``).
        time_cap_s: Wall-time budget [s].
        min_step: A local search ends when its step falls below this fraction of the
            perimeter.
    """
    if n_contacts < 3:
        raise InvalidInputError(f"a planar grasp needs at least 3 contacts, got {n_contacts}")
    if not time_cap_s > 0:
        raise InvalidInputError(f"time_cap_s must be > 0, got {time_cap_s}")
    grasp = PerimeterGrasp(curve, task)
    p = grasp.perimeter
    start = time.perf_counter()
    best_q, best_theta, best_u = -1.0, 0.0, np.zeros(n_contacts)
    reached: float | None = None
    evals = restarts = 0
    history: list[tuple[float, float]] = []

    def done() -> bool:
        return reached is not None or time.perf_counter() - start > time_cap_s

    while not done():
        restarts += 1
        x = np.concatenate([[rng.uniform(0, 2 * np.pi)], rng.uniform(0, p, n_contacts)])
        scale = np.concatenate([[2 * np.pi / p], np.ones(n_contacts)])
        fx = grasp.quality(x[0], x[1:])
        evals += 1
        step = 0.1 * p
        while step > min_step * p and not done():
            improved = False
            for k in range(x.size):
                for sign in (1.0, -1.0):
                    y = x.copy()
                    y[k] += sign * step * scale[k]
                    fy = grasp.quality(y[0], y[1:])
                    evals += 1
                    if fy > fx:
                        x, fx, improved = y, fy, True
                        break
            if fx > best_q:
                best_q, best_theta, best_u = fx, float(np.mod(x[0], 2 * np.pi)), np.mod(x[1:], p)
                now = time.perf_counter() - start
                history.append((now, best_q))
                if target is not None and best_q >= target:
                    reached = now
            if not improved:
                step *= 0.5
    e, s = grasp.locate(best_u)
    return BaselineResult(
        quality=max(best_q, 0.0),
        theta=best_theta,
        positions=best_u,
        points=curve.edge_points(e, s),
        target=target,
        time_to_target_s=reached,
        evaluations=evals,
        restarts=restarts,
        time_s=time.perf_counter() - start,
        history=tuple(history),
    )
