"""Hand-object contacts and signed distances read from MuJoCo.

Both helpers recompute positions from `data.qpos` (`mj_kinematics`), so pass a
separate `MjData` if the caller's data must stay untouched. Distances are signed:
positive is a gap, negative a penetration depth. Normals are the object's outward
normals (from the object into the hand), matching `-z` of the hand's contact sites.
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


def hand_object_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo
) -> tuple[HandContact, ...]:
    """Contacts MuJoCo's collision detection reports between the hand and the object.

    Runs `mj_kinematics` and `mj_collision` on `data`. Only pairs within the geoms'
    margin (0 by default) are reported, so these are touching or penetrating pairs;
    use `hand_object_distances` for gaps.
    """
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    hand = set(info.hand_geom_ids)
    parts = {g: i for i, g in enumerate(info.object_geom_ids)}
    out = []
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        # MuJoCo's frame normal points from geom1 to geom2.
        if g1 in hand and g2 in parts:
            hand_geom, part, normal = g1, parts[g2], -c.frame[:3]
        elif g2 in hand and g1 in parts:
            hand_geom, part, normal = g2, parts[g1], c.frame[:3].copy()
        else:
            continue
        out.append(
            HandContact(
                hand_geom=model.geom(hand_geom).name,
                hand_body=model.body(model.geom_bodyid[hand_geom]).name,
                object_part=part,
                position=c.pos.copy(),
                normal=np.asarray(normal, dtype=float),
                dist=float(c.dist),
            )
        )
    return tuple(out)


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
