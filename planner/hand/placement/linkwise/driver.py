"""`place_hand`: the hand placed link by link inside the independent contact regions.

Per orientation of the synthesis (best bound first):

1. RegionRows with one threshold t = fraction * bound > 0 (`lazy_regions`: the search's
   bound, each contact's region computed when first used); an orientation
   with bound <= 0 has none and is rejected with the reason.
2. Each strategy (`STRATEGIES`: sampled, then closed), over every orientation before
   the next strategy, proposes hand poses: palm on its region, each finger configured
   given the palm, then chained (`Linkwise`).
3. Each pose is checked on MuJoCo's contacts (`checks.evaluate`): no penetration or
   self-collision, every link touching, every realized contact's cq_i >= t, at the
   search's orientation or, when only some contacts miss their regions, at an
   orientation turned a little from it (`orient.refine`: eq. 6 holds at every one). A pose that
   passes is offered to `validate` (the squeeze test); the first it accepts is returned.

The result's `in_regions` is exactly `evaluate`'s verdict, so a successful placement
has `lower_bound >= threshold > 0` and `quality >= lower_bound`. Failures are values
(success False, one reason per orientation or pose); the best pose seen (fewest
problems, then largest smallest margin) is returned with them.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype
from planner.hand.model import JOINT_NAMES
from planner.hand.placement.linkwise import orient
from planner.hand.placement.linkwise.checks import Evaluation, evaluate
from planner.hand.placement.linkwise.context import Attempt, Context, quat_of
from planner.hand.placement.linkwise.region_rows import (
    DEFAULT_FRACTION,
    AnyRegionRows,
    lazy_regions,
)
from planner.hand.placement.linkwise.strategy import STRATEGIES, Strategy
from planner.hand.placement.types import (
    HELD_EMPTY,
    CollisionSummary,
    IKSummary,
    PlacedContact,
    Placement,
    empty_placement,
    placement_timings,
    rejected_placement,
)
from planner.mesh import ObjectMesh
from planner.synthesis import ContactSynthesis
from planner.wrench import FrictionLike


def place_hand(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    synthesis: ContactSynthesis,
    *,
    friction: FrictionLike = None,
    validate: Callable[[Placement], str | None] | None = None,
    fraction: float | Sequence[float] = DEFAULT_FRACTION,
    max_penetration: float = 1e-3,
    max_poses: int = 40,
    max_tries: int = 48,
    max_validations: int = 6,
    max_orientations: int = 4,
    time_cap_s: float = 12.0,
    strategies: Sequence[Strategy] = STRATEGIES,
    cache_dir: str | Path | None = None,
    rng: np.random.Generator | None = None,
) -> Placement:
    """Place the hand on `mesh` inside the regions of the synthesis' orientations.

    Args:
        mesh: The target object (COM frame).
        prototype: A hand prototype (`links` and `extra["hand"]`).
        synthesis: `synthesize_contacts(mesh, prototype, ...)` of this mesh.
        friction: Contact model of the realized contacts; None uses the synthesis'.
        validate: Called on every pose that passes the checks; returns None to accept
            it, or why it is rejected (a failed squeeze), and the search goes on.
        fraction: Region threshold t as a fraction of the orientation's bound, in (0, 1);
            a sequence: at each orientation (best bound first) one pass per fraction,
            in order (each pass with its one threshold; the plan records the one used).
        max_penetration: Largest hand-object penetration accepted [m].
        max_poses: Hand poses checked over all orientations, at most.
        max_tries: Palm poses tried (a hand pose or a reason each), at most.
        max_validations: Calls of `validate`, at most.
        max_orientations: The synthesis' best-bound orientations tried, at most.
        time_cap_s: CPU seconds of this process in this placement, about (CPU, not
            wall time: the same work is capped the same on a loaded machine; the
            plan's wall-clock budget is `planner.budget`'s): no new pose is started after
            them (a prototype whose regions the hand cannot reach fails fast, and the
            planner goes on to the next-ranked one); the validation of a pose that
            passed the checks is never cut.
        strategies: Tried in order at each orientation.
        cache_dir: CoACD cache folder (None: the default cache).
        rng: Unused (the placement is deterministic); kept for callers that pass one.

    Returns:
        A `Placement`; failures are values (success False, with reasons).

    Raises:
        InvalidInputError: Not a hand prototype, an empty synthesis, a bad option.
    """
    del rng
    fractions = _fractions(fraction)
    if max_poses < 1 or max_validations < 1 or max_orientations < 1 or not time_cap_s > 0:
        raise InvalidInputError(
            "max_poses, max_validations and max_orientations must be >= 1, time_cap_s > 0"
        )
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    ctx = Context(mesh, prototype, synthesis, friction, max_penetration, cache_dir)
    ctx.cpu_deadline = cpu0 + time_cap_s
    limits = _Limits(max_poses, max_tries, max_validations, time_cap_s)
    run = _Run(ctx, validate, limits, cpu0, t0)
    order = sorted(range(len(synthesis.grasps)), key=lambda k: -synthesis.grasps[k].lower_bound)
    # Each strategy over every orientation (best bound first) at the first fraction,
    # then at the next, before the next strategy: the first strategy's poses at the
    # later orientations are likelier than the second's (or a lower threshold's) at the
    # first ones.
    passes = [(k, f) for f in fractions for k in order[:max_orientations]]
    region_of: dict[tuple[int, float], AnyRegionRows | str] = {}
    for strategy, (k, f) in ((s, p) for s in strategies for p in passes):
        if run.over_cpu():
            break
        grasp = synthesis.grasps[k]
        rot = grasp.orientation.rotation
        if (k, f) not in region_of:
            region_of[k, f] = lazy_regions(ctx.ggp, ctx.candidates, rot, grasp.lower_bound, f)
            if isinstance(region_of[k, f], str) and f == fractions[0]:  # said once
                run.reasons.append(f"orientation {k}: {region_of[k, f]}")
        regions = region_of[k, f]
        if isinstance(regions, str):
            continue
        placed = run.orientation(k, rot, grasp.points, regions, (strategy,))
        if placed is not None:
            return placed
        if run.tries >= max_tries or run.capped:
            break
    return run.finish()


def _fractions(fraction: float | Sequence[float]) -> tuple[float, ...]:
    """The region fractions as a tuple, each in (0, 1)."""
    fractions = (fraction,) if isinstance(fraction, (int, float)) else tuple(fraction)
    if not fractions or not all(0.0 < f < 1.0 for f in fractions):
        raise InvalidInputError(f"fractions must be in (0, 1), got {fraction}")
    return fractions


@dataclasses.dataclass(frozen=True)
class _Limits:
    """The caps of one placement (see `place_hand`)."""

    max_poses: int
    max_tries: int
    max_validations: int
    time_cap_s: float


@dataclasses.dataclass
class _Run:
    """The state of one `place_hand` call: counters, reasons, the best pose seen."""

    ctx: Context
    validate: Callable[[Placement], str | None] | None
    limits: _Limits
    cpu0: float
    t0: float
    t1: float = dataclasses.field(default_factory=time.perf_counter)
    reasons: list[str] = dataclasses.field(default_factory=list)
    best: tuple[tuple[int, float], Attempt, Evaluation, int, NDArray, AnyRegionRows] | None = None
    poses: int = 0
    validations: int = 0
    tries: int = 0
    capped: bool = False
    rejected: Placement | None = None

    def over_cpu(self) -> bool:
        """Whether the CPU cap is spent (and remember it)."""
        if time.process_time() - self.cpu0 > self.limits.time_cap_s:
            self.capped = True
        return self.capped

    def orientation(
        self, k: int, rot: NDArray, points: NDArray, regions: AnyRegionRows,
        strategies: Sequence[Strategy],
    ) -> Placement | None:  # fmt: skip
        """Each strategy's poses at orientation k, until one validates or a cap."""
        lim = self.limits
        for strategy in strategies:
            if self.poses >= lim.max_poses or self.validations >= lim.max_validations:
                break
            placed = self.strategy_poses(strategy, k, rot, points, regions)
            if placed is not None:
                return placed
            if self.tries >= lim.max_tries or self.capped:
                break
        return None

    def strategy_poses(
        self, strategy: Strategy, k: int, rot: NDArray, points: NDArray, regions: AnyRegionRows
    ) -> Placement | None:
        """One strategy's poses (a pose or why not each), checked and offered."""
        lim = self.limits
        for item in strategy.poses(self.ctx, rot, points, regions):
            budget.check("placement")
            if self.over_cpu():
                break
            self.tries += 1
            if isinstance(item, str):
                self.reasons.append(f"orientation {k}, t {regions.threshold:.4f}: {item}")
                if self.tries >= lim.max_tries:
                    break
                continue
            placed = self.check_pose(item, k, rot, regions)
            if placed is not None:
                return placed
            if (
                self.poses >= lim.max_poses
                or self.validations >= lim.max_validations
                or self.tries >= lim.max_tries
            ):
                break
        return None

    def check_pose(
        self, item: Attempt, k: int, rot: NDArray, regions: AnyRegionRows
    ) -> Placement | None:
        """The verdict on MuJoCo's contacts; a pose that passes goes to `validate`."""
        self.poses += 1
        assert item.report is not None
        ev = evaluate(self.ctx, item.report, rot, regions.threshold)
        if orient.worth_refining(ev, regions.threshold):
            turned = orient.turned(self.ctx, ev, rot, k)
            if turned is not None:
                rot = turned
                ev = evaluate(self.ctx, item.report, rot, regions.threshold)
        tag = f"orientation {k}, t {regions.threshold:.4f}, {item.method}, {item.label}"
        key = (-len(ev.reasons), ev.min_margin)
        if self.best is None or key > self.best[0]:
            self.best = (key, item, ev, k, rot, regions)
        if not ev.accepted:
            self.reasons.append(f"{tag}: " + "; ".join(ev.reasons))
            return None
        placed = _result(
            self.ctx, item, ev, k, rot, regions, True, self.reasons, self.poses, self.t0, self.t1
        )
        self.validations += 1
        veto = self.validate(placed) if self.validate is not None else None
        if veto is None:
            return placed
        self.reasons.append(f"{tag}: {veto}")
        self.rejected = placed
        return None

    def finish(self) -> Placement:
        """No pose validated: why the search stopped, and the best pose seen."""
        lim, reasons = self.limits, self.reasons
        if self.capped:
            reasons.append(
                f"stopped after {lim.time_cap_s:.0f} CPU s (time_cap_s), "
                f"{self.tries} palm poses tried"
            )
        if self.tries >= lim.max_tries:
            reasons.append(f"stopped after {self.tries} palm poses tried (max_tries)")
        if self.poses >= lim.max_poses:
            reasons.append(f"stopped after {self.poses} hand poses (max_poses)")
        if self.rejected is not None:  # passed the checks, failed validation: the last
            return rejected_placement(self.rejected, reasons, self.poses, self.t0, self.t1)
        if self.best is None:
            return empty_placement(
                len(self.ctx.links),
                len(JOINT_NAMES),
                reasons,
                self.poses,
                self.t0,
                self.t1,
                **HELD_EMPTY,
            )
        _, att, ev, k, rot, regions = self.best
        return _result(
            self.ctx, att, ev, k, rot, regions, False, reasons, self.poses, self.t0, self.t1
        )


def _result(
    ctx: Context,
    att: Attempt,
    ev: Evaluation,
    k: int,
    rot: NDArray[np.float64],
    regions: AnyRegionRows,
    success: bool,
    reasons: list[str],
    n: int,
    t0: float,
    t1: float,
) -> Placement:
    assert att.report is not None
    rep = att.report
    contacts = tuple(
        PlacedContact(
            ctx.links[i],
            ev.points[i].copy(),
            ev.normals[i].copy(),
            float(ev.contact_quality[i]),
            float(ev.margins[i]),
        )
        for i in range(len(ctx.links))
        if ev.present[i]
    )
    return Placement(
        success=success,
        reasons=tuple(reasons),
        joints=att.joints.copy(),
        palm_pos=np.asarray(att.palm_pos, dtype=float).copy(),
        palm_wxyz=quat_of(att.palm_rot),
        orientation_index=k,
        rotation=np.asarray(rot, dtype=float).copy(),
        ik=IKSummary(True, 0.0, 0.0),  # closed onto the object: no IK target to miss
        collision=CollisionSummary(rep.max_penetration_m, rep.self_collision),
        contacts=contacts,
        quality=ev.quality,
        lower_bound=ev.lower_bound,
        thresholds=regions.thresholds,
        attempts=n,
        timings_s=placement_timings(t0, t1),
        method=att.method,
        in_regions=ev.accepted,
        threshold=regions.threshold,
    )
