"""Link-wise placement of the hand on a target object (paper Sec. 11; design section 7).

Input: the target mesh, a hand prototype (contacts with `links` and `extra["hand"]`),
and the `ContactSynthesis` of the target (top-k orientations R, each the target's
orientation relative to the prototype frame: a target point p sits at R p there).

Frames: everything is computed and returned in the TARGET OBJECT's frame (origin at
its COM). The prototype's hand pose (prototype frame) is carried over by R^T: a palm
at (pos, rot) in the prototype frame starts at (R^T pos, R^T rot) on the target.

Per orientation, per attempt:

1. RegionRows: cq_i of every candidate row (`OrientationEvaluator.contact_values`, exact)
   and the threshold t = min(f Q_proto, objective(R) - f Q_proto), f =
   `threshold_fraction`; at a good orientation t = f Q_proto, at a poor one the
   regions are what is still within f Q_proto of the orientation's max-min value.
2. Targets: per contact, the region row nearest to where its link is (the start pose),
   rows already tried excluded; rigid fit (Kabsch) of the start hand to the targets;
   then the palm: its face turned onto the palm target's tangent plane (normal
   aligned) and moved onto it (the contact point slides on the palm face).
3. Each finger chain alone (mink IK, palm and other fingers frozen), toward targets
   re-picked near the fitted links; then the whole hand polished (palm free, every
   contact, collision avoidance between the fingers).
4. Settle: each finger backed off and closed again onto the object by bisection on
   MuJoCo's signed distance (`planner.hand.closing`), so the links really touch.
5. Check in MuJoCo with the object's convex parts: hand-object penetration at most
   `max_penetration`, no self-collision, every prototype link touching, each realized
   contact in its region (cq_i >= t), and force closure (Q > 0).

Each rejected attempt records why; the next attempt re-targets the failing contacts
(nearest region row to where the link ended, drawn among the nearest few with `rng`),
then the next orientation. The realized contacts are what MuJoCo reports, mapped to
the prototype contacts by link; their exact Q and GGP bound use the prototype's lam
and the contact model of the synthesis (or `friction`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype
from planner.hand.model import JOINT_NAMES
from planner.hand.placement.approach.close import approach_attempts
from planner.hand.placement.approach.placer import (
    Attempt,
    Placer,
    back_off,
    palm_on_region,
    quat_of,
)
from planner.hand.placement.approach.targets import RegionRows
from planner.hand.placement.approach.verdict import (
    attempt_margin,
    attempt_quality,
    check_attempt,
    regions_at,
)
from planner.hand.placement.types import (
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

__all__ = ["CollisionSummary", "IKSummary", "PlacedContact", "Placement", "place_hand"]


def place_hand(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    synthesis: ContactSynthesis,
    *,
    friction: FrictionLike = None,
    max_attempts: int = 12,
    rng: np.random.Generator | None = None,
    attempts_per_orientation: int = 3,
    threshold_fraction: float = 0.25,
    min_region_rows: int = 40,
    max_penetration: float = 1e-3,
    cache_dir: str | Path | None = None,
    approach_poses: int = 6,
    max_validations: int = 8,
    validate: Callable[[Placement], str | None] | None = None,
) -> Placement:
    """Place the hand on `mesh` link by link (see the module docstring).

    Args:
        mesh: The target object (COM frame).
        prototype: A hand prototype (`links` and `extra["hand"]`).
        synthesis: `synthesize_contacts(mesh, prototype, ...)` of this mesh.
        friction: Contact model of the realized contacts; None uses the synthesis'.
        max_attempts: IK attempts over all orientations (after the approach phase;
            at most `attempts_per_orientation` when the approach found poses outside
            their regions, which come next).
        rng: Draws among the nearest region rows after the first attempt of an
            orientation, and the random anchors of every other retry (None: a
            generator seeded 0, so the result is deterministic).
        attempts_per_orientation: Attempts before moving on to the next orientation.
        threshold_fraction: f of the region threshold (module docstring).
        min_region_rows: Every region keeps at least this many candidate rows, or 2% of
            the rows if fewer (its threshold lowered to its n-th best row's cq; see
            `RegionRows`).
        max_penetration: Largest hand-object penetration accepted [m].
        cache_dir: CoACD cache folder (None: the default cache).
        approach_poses: Palm poses per orientation of the approach-and-close phase
            (`planner.hand.placement.approach.close`; 0 skips it). Palm-region rows with a palm
            contact, rigid fits to the contacts (times back-offs) without.
        validate: Called on every placement that passes the checks; returns None to
            accept it, or why it is rejected (e.g. a failed squeeze test), and the
            search goes on.
        max_validations: Calls of `validate` in the approach phase, at most.

    Returns:
        A `Placement`; failures are values (success False, with reasons), not errors.

    Raises:
        InvalidInputError: Not a hand prototype, or an empty synthesis.
    """
    if max_attempts < 1 or attempts_per_orientation < 1:
        raise InvalidInputError("max_attempts and attempts_per_orientation must be >= 1")
    if not 0 < threshold_fraction <= 1:
        raise InvalidInputError(f"threshold_fraction must be in (0, 1], got {threshold_fraction}")
    t0 = time.perf_counter()
    pl = Placer(
        mesh, prototype, synthesis, friction, threshold_fraction, max_penetration, cache_dir
    )
    run = _Run(pl, synthesis, validate, threshold_fraction, min_region_rows, t0)
    gen = rng if rng is not None else np.random.default_rng(0)
    placed = run.approach_phase(approach_poses, max_validations)
    if placed is None:
        # Only one orientation's worth of IK when the approach already holds candidates.
        if run.deferred:
            max_attempts = min(max_attempts, attempts_per_orientation)
        placed = run.ik_phase(max_attempts, attempts_per_orientation, gen)
    if placed is None:
        placed = run.deferred_phase(max_validations)
    return placed if placed is not None else run.failure()


@dataclasses.dataclass
class _Run:
    """The state of one `place_hand` call across its three phases.

    Phase 1, approach and close (no IK), every orientation: poses that touch with every
    link, without penetration or self-collision, and hold in force closure are
    validated at once if every contact is in its region (best GGP margin first); those
    with a contact outside wait until the IK phase has had its turn (phase 3).
    Phase 2, IK toward region rows (module docstring). Phase 3, the deferred approach
    poses, best margin first.
    """

    pl: Placer
    synthesis: ContactSynthesis
    validate: Callable[[Placement], str | None] | None
    threshold_fraction: float
    min_region_rows: int
    t0: float
    t1: float = dataclasses.field(default_factory=time.perf_counter)
    reasons: list[str] = dataclasses.field(default_factory=list)
    best: tuple[int, Attempt, int, NDArray[np.float64], NDArray[np.float64]] | None = None
    n: int = 0  # attempts so far (both phases)
    tests: int = 0  # calls of validate
    rejected: Placement | None = None
    deferred: list[tuple[float, int, int, Attempt, list[str], NDArray, NDArray]] = (
        dataclasses.field(default_factory=list)
    )
    cached: dict[int, RegionRows] = dataclasses.field(default_factory=dict)

    def regions(self, k: int, rot: NDArray) -> RegionRows:
        """Orientation k's regions (both phases use them)."""
        if k not in self.cached:
            self.cached[k] = regions_at(self.pl, rot, self.threshold_fraction, self.min_region_rows)
        return self.cached[k]

    def keep_best(self, why: list[str], att: Attempt, k: int, rot: NDArray, thr: NDArray) -> None:
        """Remember the attempt with the fewest problems (the failure's best pose)."""
        if self.best is None or len(why) < self.best[0]:
            self.best = (len(why), att, k, rot, thr)

    def offer(
        self, att: Attempt, k: int, rot: NDArray, thresholds: NDArray, tag: str, why: list[str]
    ) -> Placement | None:
        """Validate a pose that passed the checks; the placement if accepted."""
        pl = self.pl
        placed = _result(pl, att, k, rot, thresholds, True, self.reasons, self.n, self.t0, self.t1)
        self.tests += 1
        veto = self.validate(placed) if self.validate is not None else None
        if veto is None:
            return placed
        self.reasons.append(f"{tag}: {veto}" + "".join(f"; {w}" for w in why))
        self.rejected = placed
        return None

    def approach_phase(self, approach_poses: int, max_validations: int) -> Placement | None:
        """Phase 1: approach and close at every orientation."""
        pl = self.pl
        for k, grasp in enumerate(self.synthesis.grasps if approach_poses > 0 else ()):
            rot = grasp.orientation.rotation
            regions = self.regions(k, rot)
            ranked: list[tuple[float, int, Attempt]] = []
            for j, att in enumerate(
                approach_attempts(pl, grasp.points, rot, regions, approach_poses)
            ):
                budget.check("placement")
                self.n += 1
                why, _ = check_attempt(pl, att, rot, regions.thresholds)
                hard = [w for w in why if not w.startswith("contact outside its region")]
                margin = attempt_margin(pl, att, rot, regions.thresholds)
                self.keep_best(why, att, k, rot, regions.thresholds)
                if hard:
                    self.reasons.append(f"orientation {k} approach {j}: " + "; ".join(hard))
                elif why:
                    self.deferred.append((margin, k, j, att, why, rot, regions.thresholds))
                else:
                    ranked.append((margin, j, att))
            ranked.sort(key=lambda r: -r[0])
            for _, j, att in ranked[: max(0, max_validations - self.tests)]:
                tag = f"orientation {k} approach {j}"
                placed = self.offer(att, k, rot, regions.thresholds, tag, [])
                if placed is not None:
                    return placed
        return None

    def ik_phase(
        self, max_attempts: int, per_orientation: int, gen: np.random.Generator
    ) -> Placement | None:
        """Phase 2: IK toward region rows, `max_attempts` attempts at most."""
        n_approach = self.n
        for k, grasp in enumerate(self.synthesis.grasps):
            if self.n - n_approach >= max_attempts:
                break
            rot = grasp.orientation.rotation
            placed = self.ik_orientation(k, rot, per_orientation, max_attempts + n_approach, gen)
            if placed is not None:
                return placed
        return None

    def ik_orientation(
        self, k: int, rot: NDArray, per_orientation: int, n_max: int, gen: np.random.Generator
    ) -> Placement | None:
        """The IK attempts at orientation k (until `n_max` attempts in all)."""
        pl = self.pl
        regions = self.regions(k, rot)
        thresholds = regions.thresholds
        # The prototype's hand carried to the target by R^T (prototype -> object frame).
        start_rot = rot.T @ pl.proto_palm_rot
        start_pos = rot.T @ pl.proto_palm_pos
        pts, nrm = pl.site_frames(pl.proto_joints, start_pos, start_rot)
        rows = [0] * len(pl.links)
        tried: list[set[int]] = [set() for _ in pl.links]
        palm_tried: set[int] = set()
        for j in range(per_orientation):
            if self.n >= n_max:
                break
            budget.check("placement")
            self.n += 1
            tag = f"orientation {k} attempt {j}"
            att = Attempt(pl.proto_joints.copy(), start_pos.copy(), start_rot.copy(), rows)
            if j > 0 and j % 2 == 0:
                # Every other retry: move the hand so that the contact with the smallest
                # region lands on one of its rows drawn at random (spreads the attempts).
                a = int(np.argmin(regions.sizes()))
                anchor = int(gen.choice(np.flatnonzero(regions.members[a])))
                p0, _ = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
                shift = pl.surface.points[anchor] - p0[a]
                att.palm_pos = att.palm_pos + shift
                pts = pts + shift
            empty = pl.pick_rows(
                regions, pts, nrm, list(range(len(pl.links))), rows, tried, gen if j else None, 4
            )
            if empty:
                self.reasons.append(f"{tag}: no region candidate left for {', '.join(empty)}")
                break
            pl.fit(att)
            placed_palm = self.place_palm(att, regions, tried, palm_tried, gen if j else None, tag)
            if placed_palm == "stop":
                break
            if placed_palm == "next":
                continue
            pl.fingers(att)
            why, bad = check_attempt(pl, att, rot, thresholds)
            for i in bad:
                tried[i].add(att.rows[i])
            self.keep_best(why, att, k, rot, thresholds)
            if not why:
                placed = self.offer(att, k, rot, thresholds, tag, [])
                if placed is not None:
                    return placed
            else:
                self.reasons.append(f"{tag}: " + "; ".join(why))
            rows = list(att.rows)
            # Re-target near where the links ended up.
            pts, nrm = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
        return None

    def place_palm(
        self,
        att: Attempt,
        regions: RegionRows,
        tried: list[set[int]],
        palm_tried: set[int],
        gen: np.random.Generator | None,
        tag: str,
    ) -> str:
        """The palm of a fitted attempt onto its region: "ok", "next" (retry) or "stop"."""
        pl = self.pl
        if pl.palm_index >= 0:
            if not palm_on_region(pl, att, regions, palm_tried):
                self.reasons.append(
                    f"{tag}: no collision-free palm placement in the palm region "
                    f"({len(palm_tried)} candidates tried)"
                )
                return "stop"
            # Finger targets re-picked near the links of the placed hand.
            p2, n2 = pl.site_frames(att.joints, att.palm_pos, att.palm_rot)
            fingers = [i for i in range(len(pl.links)) if i != pl.palm_index]
            pl.pick_rows(regions, p2, n2, fingers, att.rows, tried, gen, 4)
        elif not back_off(pl, att):
            self.reasons.append(f"{tag}: the fitted palm penetrates the object")
            for i in range(len(pl.links)):
                tried[i].add(att.rows[i])
            return "next"
        return "ok"

    def deferred_phase(self, max_validations: int) -> Placement | None:
        """Phase 3: the approach poses with a contact outside its region, best margin first."""
        self.deferred.sort(key=lambda r: -r[0])
        for _, k, j, att, why, rot, thr in self.deferred[: max(0, max_validations - self.tests)]:
            placed = self.offer(att, k, rot, thr, f"orientation {k} approach {j}", why)
            if placed is not None:
                return placed
        return None

    def failure(self) -> Placement:
        """No pose validated: the last rejected by validation, else the best pose seen."""
        pl, reasons = self.pl, self.reasons
        if self.rejected is not None:  # passed the checks, failed validation
            return rejected_placement(self.rejected, reasons, self.n, self.t0, self.t1)
        if self.best is None:
            return empty_placement(
                len(pl.links), len(JOINT_NAMES), reasons, self.n, self.t0, self.t1
            )
        _, att, k, rot, thresholds = self.best
        return _result(pl, att, k, rot, thresholds, False, reasons, self.n, self.t0, self.t1)


def _result(
    pl: Placer,
    att: Attempt,
    k: int,
    rot: NDArray[np.float64],
    thresholds: NDArray[np.float64],
    success: bool,
    reasons: list[str],
    n: int,
    t0: float,
    t1: float,
) -> Placement:
    assert att.report is not None
    rep = att.report
    contacts: tuple[PlacedContact, ...] = ()
    quality, bound = 0.0, float("-inf")
    if rep.complete:
        rq = attempt_quality(pl, att, rot)
        quality, bound = rq.quality, rq.lower_bound
        contacts = tuple(
            PlacedContact(c.link, c.point, c.normal, float(cq))
            for c, cq in zip(rep.contacts, rq.contact_quality, strict=True)
            if c is not None
        )
    else:
        contacts = tuple(
            PlacedContact(c.link, c.point, c.normal, float("nan"))
            for c in rep.contacts
            if c is not None
        )
    return Placement(
        success=success,
        reasons=tuple(reasons),
        joints=att.joints.copy(),
        palm_pos=att.palm_pos.copy(),
        palm_wxyz=quat_of(att.palm_rot),
        orientation_index=k,
        rotation=np.asarray(rot, dtype=float).copy(),
        ik=(
            IKSummary(att.ik.converged, att.ik.max_position_error, att.ik.max_normal_error_deg)
            if att.ik is not None
            else IKSummary(True, 0.0, 0.0)  # closed onto the object: no IK target to miss
        ),
        collision=CollisionSummary(rep.max_penetration_m, rep.self_collision),
        contacts=contacts,
        quality=quality,
        lower_bound=bound,
        thresholds=np.asarray(thresholds, dtype=float).copy(),
        attempts=n,
        timings_s=placement_timings(t0, t1),
        method="ik" if att.ik is not None else "approach",
        in_regions=bool(
            rep.complete and np.all(np.asarray([c.contact_quality for c in contacts]) >= thresholds)
        ),
    )
