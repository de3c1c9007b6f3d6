"""Turning the orientation under a placed hand: the realized contacts fixed, the
orientation R (object -> prototype frame) whose smallest contact quality is largest.

Eq. 6 bounds the grasp's quality by ``min_i cq_i(B(R) w_i)`` at *every* orientation R,
and Q itself does not depend on R (the task is a ball). The search picks R for the
candidate contacts; the hand then lands its links a few millimetres from them, and a
slightly turned R often fits the realized contacts better: every cq_i moves at once, so
a hand whose worst link misses its region by a little can be inside all of them a few
degrees away. `refine` is a seeded (1+1) search on SO(3) from the search's R, at most
`MAX_TURN` from it (`turned` runs it on a placed hand); the hand's check
(`checks.evaluate`) is then made at the R found, with the same threshold t (a fraction
of the search's bound at its own R), and the plan records that R
(`placement.orientation_wxyz`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from planner.hand.placement.linkwise.checks import Evaluation, contact_qualities
from planner.hand.placement.linkwise.context import Context

#: Steps of the local search (one evaluation of every contact's cq each).
STEPS = 200
#: First step size [rad]; it grows by 1.5 after a success, shrinks by 0.97 after a failure.
FIRST_STEP = 0.1
#: Largest turn [rad] from the search's orientation.
MAX_TURN = np.radians(20.0)
#: Poses whose smallest margin is below -WINDOW t are not turned (hopeless).
WINDOW = 1.0


def worth_refining(ev: Evaluation, threshold: float) -> bool:
    """Whether turning may accept the pose: every link realized, nothing wrong but
    contacts outside their regions, the worst within `WINDOW` t of its region."""
    if ev.accepted or not bool(ev.present.all()):
        return False
    other = [r for r in ev.reasons if not r.startswith("contact outside its region")]
    return not other and ev.min_margin >= -WINDOW * threshold


def refine(
    worst: Callable[[NDArray[np.float64]], float], rotation: NDArray[np.float64], seed: int
) -> tuple[float, NDArray[np.float64]]:
    """The orientation near `rotation` (at most `MAX_TURN` from it) whose `worst` (the
    smallest cq of the realized contacts there) is largest: (that value, the
    orientation); `rotation` itself (the same object) when nothing near beats it."""
    best_r, best = rotation, worst(rotation)
    rng = np.random.default_rng(seed)
    sigma = FIRST_STEP
    for _ in range(STEPS):
        r = Rotation.from_rotvec(rng.normal(size=3) * sigma).as_matrix() @ best_r
        if np.linalg.norm(Rotation.from_matrix(r @ rotation.T).as_rotvec()) > MAX_TURN:
            sigma = max(0.97 * sigma, 0.003)
            continue
        v = worst(r)
        if v > best:
            best, best_r, sigma = v, r, min(1.5 * sigma, 0.3)
        else:
            sigma = max(0.97 * sigma, 0.003)
    return best, best_r


def turned(
    ctx: Context, ev: Evaluation, rotation: NDArray[np.float64], seed: int
) -> NDArray[np.float64] | None:
    """`refine` on a placed hand's realized contacts (`ev.points`, `ev.normals`); None
    when no orientation near `rotation` beats it."""
    which = list(range(len(ctx.links)))

    def worst(r: NDArray[np.float64]) -> float:
        return float(contact_qualities(ctx, which, ev.points, ev.normals, r).min())

    _, r = refine(worst, rotation, seed)
    return None if r is rotation else r
