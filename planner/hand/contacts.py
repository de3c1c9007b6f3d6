"""Hand-object contacts and signed distances read from MuJoCo.

`contact_arrays` is the one reader of MuJoCo's hand-object contacts (the squeeze's
planned contacts, the realized contacts of `planner.hand.realized` and
`hand_object_contacts` all go through it), and `merged_normal` the one rule that
merges a patch of them into one normal. The helpers recompute positions from
`data.qpos` (`mj_kinematics`), so pass a separate `MjData` if the caller's data must
stay untouched. Distances are signed: positive is a gap, negative a penetration
depth. Normals are the object's outward normals (from the object into the hand),
matching `-z` of the hand's contact sites.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.hand.scene import SceneInfo


@dataclass(frozen=True)
class HandContact:
    """One MuJoCo contact between a hand collision geom and an object part.

    Attributes:
        hand_geom: Name of the hand geom.
        hand_body: Name of the hand link carrying it.
        object_part: Index of the object's convex part.
        position: (3,) contact point in the world (midway between the surfaces) [m].
        normal: (3,) unit outward normal of the object, pointing into the hand.
        dist: Signed distance [m]; negative is penetration.
    """

    hand_geom: str
    hand_body: str
    object_part: int
    position: NDArray[np.float64]
    normal: NDArray[np.float64]
    dist: float


@dataclass(frozen=True)
class HandObjectDistances:
    """Signed distance of every hand collision geom to the object (all parts).

    Attributes:
        hand_geoms: (G,) hand geom names.
        dist: (G,) signed distances [m], capped at `distmax` for far geoms.
        hand_points: (G, 3) nearest point on each hand geom [m].
        object_points: (G, 3) nearest point on the object [m].
    """

    hand_geoms: tuple[str, ...]
    dist: NDArray[np.float64]
    hand_points: NDArray[np.float64]
    object_points: NDArray[np.float64]

    def of(self, geom: str) -> float:
        """Signed distance of the hand geom named `geom` [m]."""
        if geom not in self.hand_geoms:
            raise InvalidInputError(f"no hand geom {geom!r}; valid names: {self.hand_geoms}")
        return float(self.dist[self.hand_geoms.index(geom)])


#: A patch whose mean normal is shorter than this has cancelling normals.
CANCELLING_NORMALS = 1e-6


@dataclass(frozen=True)
class ContactArrays:
    """The hand-object contacts of one collision pass, in MuJoCo's order (K of them).

    Attributes:
        hand_geom: (K,) ids of the hand collision geoms.
        object_part: (K,) index of the object's convex part (in `object_geom_ids`).
        position: (K, 3) contact points in the world (midway between the surfaces) [m].
        normal: (K, 3) unit outward normals of the object (into the hand), world frame.
        dist: (K,) signed distances [m]; negative is penetration.
        mu: (K,) sliding friction of the contacts (0 for condim 1).
    """

    hand_geom: NDArray[np.intp]
    object_part: NDArray[np.intp]
    position: NDArray[np.float64]
    normal: NDArray[np.float64]
    dist: NDArray[np.float64]
    mu: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.dist)


def contact_arrays(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo, *, margin: float | None = None
) -> ContactArrays:
    """Run `mj_kinematics` and `mj_collision` on `data` and read its hand-object contacts.

    MuJoCo's contact frame normal points from geom1 to geom2; it is flipped where the
    hand geom comes first, so every normal is the object's outward normal. With
    `margin` [m], the hand geoms' margins are raised to at least `margin` for this pass
    (then restored: `model` is left as it was) and only pairs closer than `margin` are
    kept; without it, every pair within the geoms' own margins (0 by default:
    touching or penetrating).
    """
    hand_ids = np.asarray(info.hand_geom_ids, dtype=np.intp)
    if margin is None:
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
    else:
        saved = model.geom_margin[hand_ids].copy()
        model.geom_margin[hand_ids] = np.maximum(saved, margin)
        try:
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
        finally:
            model.geom_margin[hand_ids] = saved
    hand = np.zeros(model.ngeom, dtype=bool)
    hand[hand_ids] = True
    part_of = np.full(model.ngeom, -1, dtype=np.intp)
    part_of[list(info.object_geom_ids)] = np.arange(len(info.object_geom_ids))
    n = data.ncon
    con = data.contact
    pair = np.asarray(con.geom[:n], dtype=np.intp).reshape(n, 2)
    dist = np.asarray(con.dist[:n], dtype=float)
    g1, g2 = pair[:, 0], pair[:, 1]
    first = hand[g1] & (part_of[g2] >= 0)  # hand geom first: the frame normal flipped
    second = hand[g2] & (part_of[g1] >= 0) & ~first
    keep = first | second
    if margin is not None:
        keep &= dist <= margin
    keep = np.flatnonzero(keep)
    flip = first[keep]
    sign = np.where(flip, -1.0, 1.0)[:, None]
    frame = np.asarray(con.frame[:n], dtype=float).reshape(n, 9)
    friction = np.asarray(con.friction[:n], dtype=float).reshape(n, 5)[keep, 0]
    dim = np.asarray(con.dim[:n]).reshape(n)[keep]
    return ContactArrays(
        hand_geom=np.where(flip, g1[keep], g2[keep]),
        object_part=part_of[np.where(flip, g2[keep], g1[keep])],
        position=np.asarray(con.pos[:n], dtype=float).reshape(n, 3)[keep],
        normal=sign * frame[keep, :3],
        dist=dist[keep],
        mu=np.where(dim >= 3, friction, 0.0),
    )


def merged_normal(normals: NDArray[np.float64], dist: NDArray[np.float64]) -> NDArray[np.float64]:
    """The unit normal of a patch of contacts: the normalized mean of `normals` (k, 3);
    when they cancel (mean shorter than `CANCELLING_NORMALS`, e.g. a link through a
    thin wall), the normal of the deepest contact (smallest `dist` (k,))."""
    mean = np.asarray(normals, dtype=float).mean(axis=0)
    if np.linalg.norm(mean) < CANCELLING_NORMALS:
        mean = np.asarray(normals[int(np.argmin(dist))], dtype=float).copy()
    return mean / np.linalg.norm(mean)


def hand_object_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo
) -> tuple[HandContact, ...]:
    """Contacts MuJoCo's collision detection reports between the hand and the object.

    Runs `mj_kinematics` and `mj_collision` on `data` (`contact_arrays`). Only pairs
    within the geoms' margin (0 by default) are reported, so these are touching or
    penetrating pairs; use `hand_object_distances` for gaps.
    """
    arr = contact_arrays(model, data, info)
    return tuple(
        HandContact(
            hand_geom=model.geom(g).name,
            hand_body=model.body(model.geom_bodyid[g]).name,
            object_part=int(arr.object_part[k]),
            position=arr.position[k].copy(),
            normal=arr.normal[k].copy(),
            dist=float(arr.dist[k]),
        )
        for k, g in enumerate(arr.hand_geom.tolist())
    )


def hand_object_distances(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo, *, distmax: float = 0.05
) -> HandObjectDistances:
    """Signed distance from every hand collision geom to the object (`mj_geomDistance`).

    The object's distance is the minimum over its convex parts. Geoms farther than
    `distmax` [m] report `distmax` and NaN points.
    """
    if not distmax > 0:
        raise InvalidInputError(f"distmax must be > 0, got {distmax}")
    mujoco.mj_kinematics(model, data)
    n = len(info.hand_geom_ids)
    dist = np.full(n, float(distmax))
    hand_pts = np.full((n, 3), np.nan)
    obj_pts = np.full((n, 3), np.nan)
    fromto = np.zeros(6)
    for k, g in enumerate(info.hand_geom_ids):
        for part in info.object_geom_ids:
            d = mujoco.mj_geomDistance(model, data, g, part, distmax, fromto)
            if d < dist[k]:
                dist[k] = d
                hand_pts[k], obj_pts[k] = fromto[:3], fromto[3:]
    return HandObjectDistances(info.hand_geom_names, dist, hand_pts, obj_pts)
