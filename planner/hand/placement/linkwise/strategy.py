"""Placement strategies behind one interface: palm poses, then each finger given the palm.

A `Strategy` turns one orientation (its rotation, the search's contacts and the
regions) into hand poses to check, or the reasons none could be made. `Linkwise` is
the paper's two steps (Sec. 11): each link configured independently given the palm
(`place_finger` over the finger's starts), then the fingers chained, each closed
clear of the fingers placed before it. The two strategies differ only in the finger
starts: `SAMPLED` (dense joint-box samples landing in the regions) and `CLOSED` (the
open finger at a fan of rolls).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner.hand.model import FINGERS, finger_joints
from planner.hand.placement.linkwise.context import FINGER_GEOMS, Attempt, Context
from planner.hand.placement.linkwise.fingers import (
    FingerStarts,
    fan_starts,
    finger_score,
    prototype_starts,
    sampled_starts,
)
from planner.hand.placement.linkwise.palm import palm_poses
from planner.hand.placement.linkwise.region_rows import AnyRegionRows
from planner.hand.placement.linkwise.settle import place_finger


class Strategy(Protocol):
    """How hand poses are made at one orientation."""

    name: str

    def poses(
        self,
        ctx: Context,
        rotation: NDArray[np.float64],
        grasp_points: NDArray[np.float64],
        regions: AnyRegionRows,
    ) -> Iterator[Attempt | str]:
        """Hand poses (with their MuJoCo report) or, for palm poses that gave none, why."""
        ...


@dataclass(frozen=True)
class Linkwise:
    """Palm poses, then each finger from its starts (module docstring).

    Attributes:
        name: "sampled" or "closed".
        starts: The finger starts.
        first: Starts tried before `starts` (the sampler runs only when none of these
            lands in the finger's regions); None: `starts` alone.
        palm_rows: Palm candidates (or fits) per orientation.
        max_palms: Palm poses placed per orientation (the best previews).
        palm_pool: Clear palm poses previewed per orientation.
    """

    name: str
    starts: FingerStarts
    first: FingerStarts | None = None
    palm_rows: int = 4
    max_palms: int = 8
    palm_pool: int = 12

    def poses(
        self,
        ctx: Context,
        rotation: NDArray[np.float64],
        grasp_points: NDArray[np.float64],
        regions: AnyRegionRows,
    ) -> Iterator[Attempt | str]:
        t = regions.threshold
        any_palm = False
        for label, pos, rot in self._ranked_palms(ctx, rotation, grasp_points, regions):
            any_palm = True
            joints = ctx.open_joints()
            done: list[int] = []
            failed = ""
            for f in FINGERS:
                if not ctx.finger_contacts[f]:
                    continue
                placed = None
                if self.first is not None:
                    early = self.first(ctx, f, pos, rot, rotation, t)
                    placed = place_finger(ctx, f, joints, pos, rot, rotation, t, done, early)
                if placed is None or placed.joints is None:
                    if time.process_time() > ctx.cpu_deadline:
                        failed = f"{f}: CPU cap reached before sampling"
                        break
                    starts = self.starts(ctx, f, pos, rot, rotation, t)
                    if not starts:
                        failed = f"{f}: no configuration touches the object with every contact link"
                        break
                    placed = place_finger(ctx, f, joints, pos, rot, rotation, t, done, starts)
                if placed.joints is None:
                    failed = f"{f}: {placed.why} (best of {len(starts)} starts)"
                    break
                k = finger_joints(f)
                joints[k] = placed.joints
                done += [ctx.model.geom(f"{f}_{g}_collision").id for g in FINGER_GEOMS[1:]]
            if failed:
                yield f"{self.name}, {label}: {failed}"
                continue
            att = Attempt(joints, pos, rot, method=self.name, label=label)
            ctx.report(att)
            yield att
        if not any_palm:
            yield f"{self.name}: no palm pose clear of the object"

    def _ranked_palms(
        self,
        ctx: Context,
        rotation: NDArray[np.float64],
        grasp_points: NDArray[np.float64],
        regions: AnyRegionRows,
    ) -> Iterator[tuple[str, NDArray[np.float64], NDArray[np.float64]]]:
        """The clear palm poses (at most `palm_pool`), `max_palms` of them: the first
        (the prototype's hand carried over, or the best palm candidate at its yaw) at
        once, then the rest best preview first: the smallest over the fingers of each
        finger's best coarse margin (`finger_score`), computed only if the first pose
        did not do (and once per orientation and threshold: every strategy places the
        same palms)."""
        t = regions.threshold
        key = (rotation.tobytes(), t)
        if key in ctx.palm_cache:
            yield from ctx.palm_cache[key]
            return
        poses = []
        for n, pose in enumerate(palm_poses(ctx, rotation, grasp_points, regions, self.palm_rows)):
            if n >= self.palm_pool:
                break
            poses.append(pose)
        if not poses:
            ctx.palm_cache[key] = []
            return
        yield poses[0]
        scored = []
        for n, pose in enumerate(poses[1:]):
            if time.process_time() > ctx.cpu_deadline:  # the previews made so far
                break
            _, pos, rot = pose
            score = min(
                (finger_score(ctx, f, pos, rot, rotation, t) for f in FINGERS
                 if ctx.finger_contacts[f]),
                default=0.0,
            )  # fmt: skip
            scored.append((score, n, pose))
        rest = [p[2] for p in sorted(scored, key=lambda p: (-p[0], p[1]))]
        ctx.palm_cache[key] = ([poses[0]] + rest)[: self.max_palms]
        yield from ctx.palm_cache[key][1:]


#: Four palm poses per orientation (the best previews of eight): the orientations are
#: covered breadth first (toy plane, handle36f: the hand reaches the 7th of 8; with 8 of
#: 12 palms per orientation that took 22 s of placement, with 4 of 8 12 s).
SAMPLED = Linkwise("sampled", sampled_starts, prototype_starts, max_palms=4, palm_pool=8)
CLOSED = Linkwise("closed", fan_starts)
STRATEGIES: tuple[Strategy, ...] = (SAMPLED, CLOSED)
