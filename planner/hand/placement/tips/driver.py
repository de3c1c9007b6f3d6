"""`place_hand` for fingertip prototypes: each tip sphere put on a point of its region.

Per pass (one region fraction f, `FRACTIONS` in order), per orientation of the
synthesis (best first):

1. Regions at one threshold t = f * bound(R) > 0 (`targets.region_samples`, computed
   once per orientation, filtered at t by `targets.regions_at`; none when the
   bound is not positive, with the reason).
2. Palm poses around the prototype's hand carried over by R^T and two rigid fits, each
   scored by the smallest over the fingers of the best region cq it reaches
   (`targets.palm_poses`), best first.
3. Given the palm, each finger independently: its region rows, best cq first, that its
   joint grid reaches; the joints refined so the sphere centre is at p + (r - depth) n
   (`reach.FingerReach.solve`); kept when, with the other fingers open, MuJoCo reports
   this fingertip (and no other geom of the finger) touching, at most `max_penetration`
   deep, with cq_i >= t. Nothing closes or slides the finger afterwards.
4. The fingers chained and checked in MuJoCo (`check_pose`): penetration, no
   self-collision, only the fingertips touching, every realized cq_i >= t, Q > 0.
   A pose that passes is offered to `validate` (the squeeze test).

A returned success has `in_regions` True: every contact MuJoCo reports has
cq_i >= t > 0, so `lower_bound >= threshold > 0` and `quality >= lower_bound` (eq. 6).
Failures are values (success False, with reasons). Frames: the target object's.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner import budget
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import GraspPrototype
from planner.hand.model import JOINT_NAMES, finger_joints
from planner.hand.placement.tips.check import Checked, check_pose
from planner.hand.placement.tips.reach import TIP_RADIUS, finger_reach
from planner.hand.placement.tips.targets import (
    RegionSamples,
    TipRegions,
    edge_pieces,
    palm_poses,
    reachable,
    region_samples,
    regions_at,
    target_sets,
)
from planner.hand.placement.types import HELD_EMPTY, Placement, empty_placement
from planner.hand.realized import (
    ContactReport,
    hand_pose,
    placement_scene,
    read_contacts,
    set_hand_pose,
)
from planner.mesh import ObjectMesh
from planner.rotations import mat_of, quat_of
from planner.synthesis import ContactSynthesis
from planner.wrench import FrictionLike, as_friction, contact_wrenches, rotation_block

#: Region thresholds as fractions of the orientation's bound, one pass each.
FRACTIONS = (0.5, 0.25)
#: Hand geoms report contacts up to this gap [m] (as the approach placement's).
#: Largest error [m] of a refined sphere centre.
REACH_TOL = 1e-4
#: Smallest distance [m] between two sphere centres (2 r plus a gap).
TIP_SPACING = 0.02
#: Region points tried per finger and palm pose, at most, each at least
#: RETRY_SPACING [m] from those that failed.
ROWS_PER_FINGER = 8
RETRY_SPACING = 0.0
#: Palm poses checked for the open hand's clearance per orientation and pass, at most
#: (a pose whose open hand touches the object is skipped, not configured).
MAX_CLEAR_CHECKS = 600
#: The palm fit's IK: a light posture pull (the fingers spread to far targets) and
#: enough iterations to converge (0.1 mm on a box in about 200).
IK_POSTURE_COST = 0.002
IK_ITERATIONS = 200
#: Costs of the distal axes' alignment with -n in the palm fits (0: none; 0.01 keeps
#: the fingers within about 20-40 degrees of -n on a box, 3 mm from the targets).
IK_AXIS_COSTS = (0.0, 0.01)
#: The placement starts no orientation after this many seconds of CPU [s].
TIME_CAP_S = 8.0


def is_fingertip_prototype(prototype: GraspPrototype) -> bool:
    """Whether every contact of `prototype` is a fingertip, one per finger."""
    links = tuple(prototype.links)
    fingers = [n.split("_")[0] for n in links]
    return (
        bool(links)
        and all(n.endswith("_tip_contact") for n in links)
        and (len(set(fingers)) == len(fingers))
    )


@dataclass
class Scene:
    """The target's MuJoCo scene and the prototype's GGP (world = object frame)."""

    mesh: ObjectMesh
    prototype: GraspPrototype
    synthesis: ContactSynthesis
    friction: FrictionLike
    max_penetration: float
    cache_dir: str | Path | None
    links: tuple[str, ...] = ()
    fingers: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.links = tuple(self.prototype.links)
        self.fingers = tuple(n.split("_")[0] for n in self.links)
        self.ggp = self.prototype.generalize()
        self.lam = self.prototype.torque_scale
        self.surface = self.synthesis.surface
        if self.friction is None:
            self.friction = self.surface.friction
        else:
            self.friction = as_friction(self.friction)
        self.model, self.info, self.data = placement_scene(self.mesh, self.cache_dir)
        self.joints0, self.palm_pos0, self.palm_rot0 = hand_pose(self.prototype)
        self.open = self.joints0.copy()
        lo = self.model.jnt_range[[self.model.joint(n).id for n in JOINT_NAMES], 0]
        self.open[[1, 4, 7]] = lo[[1, 4, 7]]
        self.open[[2, 5, 8]] = 0.0
        self.reaches = [finger_reach(f) for f in self.fingers]
        self.pieces = edge_pieces(self.mesh, self.surface)
        self.ik: Any = None  # the palm fits' HandIK, built on first use

    def fit(
        self,
        centres: NDArray[np.float64],
        pos: NDArray[np.float64],
        rot: NDArray[np.float64],
        axis_cost: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A palm pose from which the fingertip sphere centres reach `centres` (c, 3):
        mink IK of the whole hand (palm free, fingers kept apart) from (pos, rot), the
        distal axes pulled toward the centres' inward normals at `axis_cost`."""
        from planner.hand.placement.approach.ik import ContactTarget, HandIK

        if self.ik is None:
            self.ik = HandIK(posture_cost=IK_POSTURE_COST, iterations=IK_ITERATIONS)
        q0 = self.ik.initial_q(self.joints0, pos, quat_of(rot))
        targets = [
            ContactTarget(link, c - TIP_RADIUS * n, n)  # the IK puts the centre at p + r n
            for link, c, n in zip(self.links, centres, self._unit(centres, pos), strict=True)
        ]
        _, res = self.ik.solve(
            q0, targets, posture=self.joints0, avoid_self_collision=True, tip_axis_cost=axis_cost
        )
        return res.palm_pos, mat_of(res.palm_wxyz)

    def _unit(self, centres: NDArray[np.float64], pos: NDArray[np.float64]) -> NDArray:
        """(c, 3) unit directions from the palm to each centre (any direction does:
        the IK only uses a fingertip target's point plus r n)."""
        d = centres - pos
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def contact_quality(
        self, i: int, point: NDArray[np.float64], normal: NDArray[np.float64], rot: NDArray
    ) -> float:
        """cq_i of one contact (object frame) at orientation `rot`."""
        w = contact_wrenches(point[None], normal[None], torque_scale=self.lam,
                             friction=self.friction) @ rotation_block(rot).T  # fmt: skip
        return float(self.ggp.contact_quality(i, w)[0])

    def values(self, rot: NDArray[np.float64]) -> NDArray[np.float64]:
        """(c, M) exact cq of every candidate row at every contact at orientation `rot`."""
        w = self.surface.wrenches @ rotation_block(rot).T
        return np.asarray(self.ggp.contact_qualities(w), dtype=float).T

    def report(self, joints: NDArray, pos: NDArray, rot: NDArray) -> ContactReport:
        """MuJoCo's contact report of a hand pose (`planner.hand.realized`)."""
        set_hand_pose(self.model, self.data, self.info, joints, pos, quat_of(rot))
        return read_contacts(self.model, self.data, self.info, self.links)


def place_hand(
    mesh: ObjectMesh,
    prototype: GraspPrototype,
    synthesis: ContactSynthesis,
    *,
    friction: FrictionLike = None,
    validate: Callable[[Placement], str | None] | None = None,
    fractions: Sequence[float] = FRACTIONS,
    max_penetration: float = 1e-3,
    max_poses: int = 24,
    max_validations: int = 3,
    time_cap_s: float = TIME_CAP_S,
    cache_dir: str | Path | None = None,
) -> Placement:
    """Place a fingertip prototype's tips inside their regions (module docstring).

    Args:
        mesh: The target object (COM frame).
        prototype: A fingertip hand prototype (`is_fingertip_prototype`).
        synthesis: `synthesize_contacts(mesh, prototype, ...)` of this mesh.
        friction: Contact model of the realized contacts; None uses the synthesis'.
        validate: Called on every pose that passes the checks; None accepts it, a str
            says why not (a failed squeeze) and the search goes on.
        fractions: Region thresholds t = f * bound(R), one pass per f, each in (0, 1).
        max_poses: Palm poses whose fingers are configured, per orientation and pass.
        max_validations: Calls of `validate`, at most.
        max_penetration: Largest hand-object penetration accepted [m].
        time_cap_s: No orientation or palm pose is started after this many seconds of
            this process's CPU time [s] (CPU, not wall: the same work at any machine
            load; the approach placement still has its turn when this finds nothing).
        cache_dir: CoACD cache folder (None: the default cache).

    Raises:
        InvalidInputError: Not a fingertip prototype, an empty synthesis, or a fraction
            outside (0, 1).
    """
    if not is_fingertip_prototype(prototype):
        raise InvalidInputError(f"prototype {prototype.name!r} is not a fingertip prototype")
    if not synthesis.grasps:
        raise InvalidInputError("the synthesis has no orientations")
    if not fractions or not all(0.0 < f < 1.0 for f in fractions):
        raise InvalidInputError(f"every region fraction must be in (0, 1), got {fractions}")
    t0 = time.perf_counter()
    if not any(g.lower_bound > 0.0 for g in synthesis.grasps):
        # The search's bound at R is min_i max_m cq_i: no region at any t > 0.
        why = [
            f"orientation {k}: bound {g.lower_bound:.4f} <= 0 at this orientation: no region "
            "at a threshold t > 0"
            for k, g in enumerate(synthesis.grasps)
        ]
        return empty_placement(len(prototype.links), len(JOINT_NAMES), why, 0, t0, t0, **HELD_EMPTY)
    run = _Run(Scene(mesh, prototype, synthesis, friction, max_penetration, cache_dir), validate)
    run.cap = time.process_time() + time_cap_s
    t1 = time.perf_counter()
    passes = [
        (f, k, g.orientation.rotation) for f in fractions for k, g in enumerate(synthesis.grasps)
    ]
    for f, k, rot in passes:
        budget.check("placement")
        if time.process_time() > run.cap:
            run.reasons.append(f"time cap of {time_cap_s:.0f} s of CPU reached")
            break
        placed = run.orientation(k, rot, f, min(fractions), max_poses, max_validations)
        if placed is not None:
            return placed
        if run.tests >= max_validations:
            break
    if run.rejected is not None:
        return run.rejected.failed(run.reasons, run.n, t0, t1)
    sc = run.scene
    return empty_placement(
        len(sc.links), len(JOINT_NAMES), run.reasons, run.n, t0, t1, **HELD_EMPTY
    )


@dataclass
class _Run:
    """The state of one `place_hand` call."""

    scene: Scene
    validate: Callable[[Placement], str | None] | None
    reasons: list[str] = field(default_factory=list)
    n: int = 0  # palm poses configured
    tests: int = 0  # calls of validate
    rejected: Checked | None = None
    t0: float = field(default_factory=time.perf_counter)
    cap: float = float("inf")  # process CPU time after which no orientation starts
    samples: dict[int, RegionSamples | str] = field(default_factory=dict)
    bases: dict[int, list[tuple[NDArray[np.float64], NDArray[np.float64]]]] = field(
        default_factory=dict
    )

    def orientation(
        self,
        k: int,
        rot: NDArray[np.float64],
        fraction: float,
        lowest: float,
        max_poses: int,
        max_tests: int,
    ) -> Placement | None:
        """Orientation k at one fraction: the first validated pose, else None (its
        region samples and palm fits computed once, at the `lowest` fraction)."""
        sc = self.scene
        tag = f"orientation {k}, t = {fraction} bound"
        if k not in self.samples:
            self.samples[k] = region_samples(sc, rot, lowest)
        samples = self.samples[k]
        if isinstance(samples, str):
            self.reasons.append(f"{tag}: {samples}")
            return None
        regions = regions_at(samples, fraction)
        if not all(len(r) for r in regions.rows):
            self.reasons.append(f"{tag}: a region has no point at this threshold")
            return None
        if k not in self.bases:
            self.bases[k] = self.palm_bases(regions, rot)
        why: dict[str, int] = {}
        tried = 0
        for seen, (_, pos, prot) in enumerate(palm_poses(sc.reaches, regions, self.bases[k])):
            if tried >= max_poses or self.tests >= max_tests or time.process_time() > self.cap:
                break
            if seen >= MAX_CLEAR_CHECKS:
                break
            touching = self.touching_open(pos, prot)
            if touching is not None:  # not a pose to configure: the next one is tried
                why[touching] = why.get(touching, 0) + 1
                continue
            tried += 1
            self.n += 1
            checked = self.configure(regions, k, pos, prot)
            if isinstance(checked, str):
                why[checked] = why.get(checked, 0) + 1
                continue
            placed = checked.placement(True, self.reasons, self.n, self.t0)
            self.tests += 1
            veto = self.validate(placed) if self.validate is not None else None
            if veto is None:
                return placed
            self.reasons.append(f"{tag}, palm pose {tried}: {veto}")
            self.rejected = checked
        if tried == 0 and not why:
            why["no palm pose from which every finger reaches its region"] = 1
        self.reasons += [f"{tag}: {w} ({c} palm poses)" for w, c in why.items()]
        return None

    def palm_bases(
        self, regions: TipRegions, rot: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
        """The palm poses searched around: the prototype's hand carried over by R^T,
        and IK fits of it to the regions' target sets (`target_sets`)."""
        sc = self.scene
        start_rot = rot.T @ sc.palm_rot0
        start_pos = rot.T @ sc.palm_pos0
        centres = np.array(
            [(start_pos + start_rot @ r.frame(sc.joints0[finger_joints(r.finger)])[0])
             for r in sc.reaches]
        )  # fmt: skip
        return [(start_pos, start_rot)] + [
            sc.fit(target, start_pos, start_rot, axis_cost)
            for target in target_sets(regions, centres)
            for axis_cost in IK_AXIS_COSTS
        ]

    def configure(
        self, regions: TipRegions, k: int, pos: NDArray[np.float64], rot: NDArray[np.float64]
    ) -> Checked | str:
        """The fingers configured independently given the palm (whose open hand is clear
        of the object: `touching_open`), chained and checked."""
        sc = self.scene
        joints = sc.open.copy()
        chosen: list[NDArray[np.float64]] = []
        for i in range(len(sc.links)):
            got = self.finger(regions, i, pos, rot, chosen)
            if got is None:
                return f"{sc.links[i]}: no reachable region point touches cleanly"
            q, centre = got
            joints[finger_joints(sc.fingers[i])] = q
            chosen.append(centre)
        return check_pose(sc, regions, k, joints, pos, rot)

    def touching_open(self, pos: NDArray[np.float64], rot: NDArray[np.float64]) -> str | None:
        """Why the open hand at this palm pose touches the object, or None if clear."""
        sc = self.scene
        rep = sc.report(sc.open, pos, rot)
        if rep.penetration and max(rep.penetration.values()) > 0.0:
            return f"the open hand touches the object ({rep.deepest_geom or 'a link'})"
        return None

    def finger(
        self,
        regions: TipRegions,
        i: int,
        pos: NDArray[np.float64],
        rot: NDArray[np.float64],
        chosen: list[NDArray[np.float64]],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Finger i's joints onto its best clean region point from the palm pose (the
        other fingers open), and its sphere centre; None if none."""
        sc = self.scene
        reach = sc.reaches[i]
        f = sc.fingers[i]
        ok, grid = reachable(reach, regions, i, pos, rot)
        geoms = {f"{f}_{g}_collision" for g in ("proximal", "middle", "distal")}
        failed: list[NDArray[np.float64]] = []
        for j, g in zip(ok.tolist(), grid.tolist(), strict=True):
            centre = regions.centres[i][j]
            if any(np.linalg.norm(centre - c) < TIP_SPACING for c in chosen):
                continue
            if any(np.linalg.norm(centre - c) < RETRY_SPACING for c in failed):
                continue  # next to a point that failed: try elsewhere first
            if len(failed) >= ROWS_PER_FINGER:
                break
            tip = reach.solve((centre - pos) @ rot, g)
            if tip.error <= REACH_TOL:
                joints = sc.open.copy()
                joints[finger_joints(f)] = tip.joints
                rep = sc.report(joints, pos, rot)
                c = rep.contacts[i]
                clean = (
                    c is not None
                    and c.geoms == (f"{f}_tip_collision",)
                    and rep.penetration.get(f"{f}_tip_collision", 0.0) <= sc.max_penetration
                    and not any(g2 in rep.penetration for g2 in geoms)
                )
                # ... and MuJoCo's contact still in the region
                if clean and sc.contact_quality(i, c.point, c.normal, regions.rotation) >= (
                    regions.threshold
                ):
                    return tip.joints, centre
            failed.append(centre)
        return None
