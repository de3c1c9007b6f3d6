"""Realized contacts: what MuJoCo reports between the hand and the object, per prototype link.

A hand prototype names one contact site per contact (`GraspPrototype.links`); each
site belongs to a collision geom (`CONTACT_SURFACES`). MuJoCo's contacts of that geom
(or, when no prototype contact uses the geom, of its link body: a distal link touching
with its fingertip sphere still realizes the distal contact) are merged into one
contact: the mean point and the normalized mean normal of the patch. Points and
normals are returned in the OBJECT's frame (read from the object body's pose), so the
scene may place the object anywhere.

Hand-hand contacts with penetration are self-collisions. Hand geoms get a reporting
margin (`margin` [m]) so that links touching without penetrating are reported too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.hand.model import CONTACT_SURFACES
from planner.hand.scene import SceneInfo
from planner.prototype import GeneralizedPrototype
from planner.quality import grasp_quality
from planner.wrench import FrictionLike, contact_wrenches, rotation_block

SURFACE_BY_SITE = {s.site: s for s in CONTACT_SURFACES}
#: Penetration [m] between two hand geoms that counts as a self-collision.
SELF_COLLISION_TOL = 1e-4


@dataclass(frozen=True)
class RealizedContact:
    """One prototype contact as MuJoCo realizes it.

    Attributes:
        link: The prototype's contact site (e.g. `f1_distal_contact`).
        geoms: Hand geoms whose MuJoCo contacts were merged.
        point: (3,) mean contact point [m], object frame.
        normal: (3,) unit mean outward normal of the object there, object frame.
        dist: Smallest signed distance of the patch [m] (negative: penetration).
        n_points: MuJoCo contacts merged.
    """

    link: str
    geoms: tuple[str, ...]
    point: NDArray[np.float64]
    normal: NDArray[np.float64]
    dist: float
    n_points: int


@dataclass(frozen=True)
class ContactReport:
    """Hand-object and hand-hand contacts of one configuration.

    Attributes:
        contacts: Per prototype contact (the order of `links`), its realized contact or
            None when its link does not touch the object.
        max_penetration_m: Largest hand-object penetration over every hand geom [m]
            (0 when nothing penetrates).
        deepest_geom: Hand geom of that penetration ("" when none).
        self_collision: Whether two hand geoms penetrate (more than 0.1 mm).
        self_pairs: Names of the self-colliding geom pairs, "a|b".
        penetration: Largest penetration [m] per hand geom that touches the object.
    """

    contacts: tuple[RealizedContact | None, ...]
    max_penetration_m: float
    deepest_geom: str
    self_collision: bool
    self_pairs: tuple[str, ...]
    penetration: dict[str, float] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        """Every prototype contact is realized."""
        return all(c is not None for c in self.contacts)

    def missing(self, links: tuple[str, ...]) -> list[str]:
        """Links of the contacts that are not realized."""
        return [name for name, c in zip(links, self.contacts, strict=True) if c is None]


def set_report_margin(model: mujoco.MjModel, info: SceneInfo, margin: float) -> None:
    """Give the hand's collision geoms a reporting margin [m] (a model the caller owns)."""
    if not margin >= 0:
        raise InvalidInputError(f"margin must be >= 0, got {margin}")
    model.geom_margin[list(info.hand_geom_ids)] = margin


def _link_of_geom(links: tuple[str, ...], model: mujoco.MjModel) -> dict[str, int]:
    """Hand geom name -> index of the prototype contact it realizes."""
    for name in links:
        if name not in SURFACE_BY_SITE:
            raise InvalidInputError(
                f"unknown contact link {name!r}; valid names: {sorted(SURFACE_BY_SITE)}"
            )
    by_geom = {SURFACE_BY_SITE[n].geom: i for i, n in enumerate(links)}
    out = dict(by_geom)
    bodies = {SURFACE_BY_SITE[n].body: i for i, n in enumerate(links)}
    for g in range(model.ngeom):
        name = model.geom(g).name
        if not name.endswith("_collision") or name in out:
            continue
        body = model.body(model.geom_bodyid[g]).name
        if body in bodies:
            out[name] = bodies[body]
    return out


def read_contacts(
    model: mujoco.MjModel, data: mujoco.MjData, info: SceneInfo, links: tuple[str, ...]
) -> ContactReport:
    """Run collision detection on `data` and map the hand-object contacts to `links`.

    Args:
        model, data: A scene from `build_scene` (any base); `data.qpos` is used as is.
        info: Its `SceneInfo`.
        links: The prototype's contact sites, one per contact.
    """
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    owner = _link_of_geom(links, model)
    hand = set(info.hand_geom_ids)
    parts = set(info.object_geom_ids)
    rot = data.xmat[info.object_body_id].reshape(3, 3)
    origin = data.xpos[info.object_body_id]
    pts: list[list[NDArray[np.float64]]] = [[] for _ in links]
    nrm: list[list[NDArray[np.float64]]] = [[] for _ in links]
    dists: list[list[float]] = [[] for _ in links]
    geoms: list[set[str]] = [set() for _ in links]
    max_pen, deepest = 0.0, ""
    self_pairs: set[str] = set()
    per_geom: dict[str, float] = {}
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in hand and g2 in hand:
            if c.dist < -SELF_COLLISION_TOL:
                a, b = sorted((model.geom(g1).name, model.geom(g2).name))
                self_pairs.add(f"{a}|{b}")
            continue
        if g1 in hand and g2 in parts:
            g, normal = g1, -np.asarray(c.frame[:3])  # frame normal: geom1 -> geom2
        elif g2 in hand and g1 in parts:
            g, normal = g2, np.asarray(c.frame[:3])
        else:
            continue
        name = model.geom(g).name
        per_geom[name] = max(per_geom.get(name, 0.0), float(-c.dist))
        if -c.dist > max_pen:
            max_pen, deepest = float(-c.dist), name
        i = owner.get(name)
        if i is None:
            continue
        pts[i].append(rot.T @ (c.pos - origin))
        nrm[i].append(rot.T @ normal)
        dists[i].append(float(c.dist))
        geoms[i].add(name)
    contacts: list[RealizedContact | None] = []
    for i, name in enumerate(links):
        if not pts[i]:
            contacts.append(None)
            continue
        n = np.mean(nrm[i], axis=0)
        if np.linalg.norm(n) < 1e-6:  # the patch's normals cancel: take the deepest point's
            n = np.asarray(nrm[i][int(np.argmin(dists[i]))], dtype=float)
        contacts.append(
            RealizedContact(
                link=name,
                geoms=tuple(sorted(geoms[i])),
                point=np.mean(pts[i], axis=0),
                normal=n / np.linalg.norm(n),
                dist=min(dists[i]),
                n_points=len(pts[i]),
            )
        )
    return ContactReport(
        contacts=tuple(contacts),
        max_penetration_m=max_pen,
        deepest_geom=deepest,
        self_collision=bool(self_pairs),
        self_pairs=tuple(sorted(self_pairs)),
        penetration=per_geom,
    )


def set_hand_pose(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    joints: NDArray[np.float64],
    palm_pos: NDArray[np.float64],
    palm_wxyz: NDArray[np.float64],
) -> None:
    """Put the hand of a floating-base scene at a palm pose (object frame) and joints.

    The object is put at the origin with the identity orientation, so the world frame
    is the object frame.
    """
    if info.palm_qpos_adr < 0:
        raise InvalidInputError("set_hand_pose needs a scene built with base='floating'")
    a = info.palm_qpos_adr
    data.qpos[a : a + 3] = palm_pos
    data.qpos[a + 3 : a + 7] = np.asarray(palm_wxyz) / np.linalg.norm(palm_wxyz)
    data.qpos[list(info.hand_qpos_adr)] = joints
    o = info.object_qpos_adr
    data.qpos[o : o + 7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class RealizedQuality:
    """Exact quality and GGP bound of realized contacts.

    Attributes:
        quality: Exact grasp quality Q (eqs. 3-4) of the contacts, 0 without closure.
        lower_bound: The GGP bound min_i cq_i (eq. 6), from the prototype's facets.
        contact_quality: (c,) cq_i of each realized contact at its prototype contact.
    """

    quality: float
    lower_bound: float
    contact_quality: NDArray[np.float64]


def prototype_frame_wrenches(
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    rotation: NDArray[np.float64],
    torque_scale: float,
    friction: FrictionLike = None,
) -> NDArray[np.float64]:
    """Wrenches `(c, k, 6)` of contacts given in the object frame, in the prototype frame
    (the object at `rotation` there: rotated by blockdiag(R, R))."""
    w = contact_wrenches(points, normals, torque_scale=torque_scale, friction=friction)
    return w @ rotation_block(rotation).T


def realized_quality(
    ggp: GeneralizedPrototype,
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    rotation: NDArray[np.float64],
    *,
    torque_scale: float,
    friction: FrictionLike = None,
) -> RealizedQuality:
    """Q and the GGP bound of contacts `(c, 3)` given in the object frame.

    The object is at `rotation` relative to the prototype frame (a point p of the
    object is R p there), so the wrenches are rotated by blockdiag(R, R) first; Q and
    the bound are those of the prototype frame's task. `torque_scale` is the
    prototype's lam, `friction` the contact model of the new contacts.
    """
    w = prototype_frame_wrenches(points, normals, rotation, torque_scale, friction)
    cq = np.diag(ggp.contact_qualities(w)).copy()
    return RealizedQuality(
        quality=float(grasp_quality(w, ggp.task)),
        lower_bound=float(cq.min()),
        contact_quality=cq,
    )
