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
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.generalized_prototype import GeneralizedPrototype
from planner.hand.contacts import contact_arrays, merged_normal
from planner.hand.model import CONTACT_SURFACES, JOINT_NAMES
from planner.hand.scene import SceneInfo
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


#: Reporting margin [m] of the hand's geoms in the placement scenes: a link within it of
#: the object counts as touching, so links resting on the surface are reported.
REPORT_MARGIN = 5e-4


def placement_scene(
    mesh: Any, cache_dir: Any = None
) -> tuple[mujoco.MjModel, SceneInfo, mujoco.MjData]:
    """The scene every placement checks its poses in: the hand with a floating base and
    the object `mesh` (an `ObjectMesh`, COM frame) as convex parts, frictionless, no
    gravity, hand geoms reporting contacts up to `REPORT_MARGIN`; with its scratch data.
    `cache_dir`: the convex decomposition's cache (`build_scene`)."""
    from planner.hand.scene import build_scene

    model, info = build_scene(
        (mesh.vertices, mesh.faces),
        base="floating",
        contact="frictionless",
        gravity=False,
        cache_dir=cache_dir,
    )
    set_report_margin(model, info, REPORT_MARGIN)
    return model, info, mujoco.MjData(model)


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


@dataclass(frozen=True)
class _GeomTable:
    """Per geom id of one model and link tuple: its name, whether it is a hand
    collision geom, and the prototype contact it realizes (-1: none)."""

    model: mujoco.MjModel  # kept so that a cached table never outlives its model's id
    names: tuple[str, ...]
    hand: NDArray[np.bool_]
    owner: NDArray[np.intp]


_TABLES: dict[tuple[int, tuple[str, ...], tuple[int, ...]], _GeomTable] = {}
_TABLES_MAX = 16


def _geom_table(model: mujoco.MjModel, info: SceneInfo, links: tuple[str, ...]) -> _GeomTable:
    key = (id(model), tuple(links), info.hand_geom_ids)
    table = _TABLES.get(key)
    if table is not None and table.model is model:
        return table
    owner_by_name = _link_of_geom(tuple(links), model)
    names = tuple(model.geom(g).name for g in range(model.ngeom))
    hand = np.zeros(model.ngeom, dtype=bool)
    hand[list(info.hand_geom_ids)] = True
    owner = np.array([owner_by_name.get(n, -1) for n in names], dtype=np.intp)
    table = _GeomTable(model, names, hand, owner)
    if len(_TABLES) >= _TABLES_MAX:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = table
    return table


def _self_pairs(data: mujoco.MjData, table: _GeomTable) -> set[str]:
    """Names "a|b" of the hand geom pairs of `data`'s contacts that penetrate more than
    `SELF_COLLISION_TOL`."""
    n = data.ncon
    pair = np.asarray(data.contact.geom[:n], dtype=np.intp).reshape(n, 2)
    dist = np.asarray(data.contact.dist[:n], dtype=float)
    g1, g2 = pair[:, 0], pair[:, 1]
    out: set[str] = set()
    for k in np.flatnonzero(table.hand[g1] & table.hand[g2] & (dist < -SELF_COLLISION_TOL)):
        a, b = sorted((table.names[g1[k]], table.names[g2[k]]))
        out.add(f"{a}|{b}")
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
    arr = contact_arrays(model, data, info)
    table = _geom_table(model, info, links)
    rot = data.xmat[info.object_body_id].reshape(3, 3)
    origin = data.xpos[info.object_body_id]
    self_pairs = _self_pairs(data, table)
    geom, kept = arr.hand_geom, arr.dist
    per_geom: dict[str, float] = {}
    max_pen, deepest = 0.0, ""
    for g, d in zip(geom.tolist(), (-kept).tolist(), strict=True):
        name = table.names[g]
        per_geom[name] = max(per_geom.get(name, 0.0), d)
        if d > max_pen:
            max_pen, deepest = d, name
    owner = table.owner[geom]
    pts = (arr.position - origin) @ rot
    nrm = arr.normal @ rot
    contacts: list[RealizedContact | None] = []
    for i, name in enumerate(links):
        mine = np.flatnonzero(owner == i)
        if not mine.size:
            contacts.append(None)
            continue
        contacts.append(
            RealizedContact(
                link=name,
                geoms=tuple(sorted({table.names[g] for g in geom[mine].tolist()})),
                point=pts[mine].mean(axis=0),
                normal=merged_normal(nrm[mine], kept[mine]),
                dist=float(kept[mine].min()),
                n_points=int(mine.size),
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


def hand_pose(
    prototype: Any,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """A hand prototype's recorded pose, validated: joints (9,), palm position (3,) and
    palm rotation (3, 3), in the prototype object's frame.

    Raises:
        InvalidInputError: not a hand prototype (no links or no ``extra['hand']``), a
            link per contact missing, an unknown link, or a malformed pose.
    """
    from planner.rotations import mat_of

    hand = prototype.extra.get("hand")
    if not prototype.links or not isinstance(hand, dict):
        raise InvalidInputError(
            f"prototype {prototype.name!r} is not a hand prototype: it needs `links` and "
            "extra['hand'] = {palm_pos, palm_wxyz, joints}"
        )
    if len(prototype.links) != prototype.n_contacts:
        raise InvalidInputError("a hand prototype needs one link per contact")
    for link in prototype.links:
        if link not in SURFACE_BY_SITE:
            raise InvalidInputError(
                f"unknown link {link!r}; valid names: {sorted(SURFACE_BY_SITE)}"
            )
    try:
        joints = np.asarray(hand["joints"], dtype=float).reshape(len(JOINT_NAMES))
        palm_pos = np.asarray(hand["palm_pos"], dtype=float).reshape(3)
        palm_rot = mat_of(np.asarray(hand["palm_wxyz"], dtype=float).reshape(4))
    except (KeyError, ValueError) as exc:
        raise InvalidInputError(f"bad extra['hand'] in prototype: {exc}") from None
    return joints, palm_pos, palm_rot
