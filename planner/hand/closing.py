"""Close a finger onto an object until its links touch (signed distances from MuJoCo).

Used to author hand prototypes and to settle placed fingers: with the palm and the
finger's roll (j1) fixed, flex j2 until the middle link touches, then j3 until the
distal link touches (`wrap`), or flex j3 with j2 fixed until the fingertip touches
(`tip`). Each step is a bisection on the signed distance (`mj_geomDistance`, the
object as the union of its convex parts), stopped at a small penetration `depth`
so MuJoCo's collision detection reports the contact.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.hand.model import JOINT_NAMES, finger_joints
from planner.hand.scene import SceneInfo

#: Largest distance [m] `mj_geomDistance` looks at.
DIST_MAX = 0.05


def geom_distance(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    geoms: list[int],
    against: Sequence[int] | None = None,
) -> float:
    """Smallest signed distance [m] between any of `geoms` and the object, or the geoms
    `against` if given (kinematics must be current); at most `DIST_MAX`."""
    fromto = np.zeros(6)
    best = DIST_MAX
    parts = list(info.object_geom_ids if against is None else against)
    if not parts:
        return best
    # Bounding spheres bound each pair's distance from below: visit the pairs nearest
    # first and stop at the first that cannot beat the best found (same result, fewer
    # calls to the narrow phase).
    g = np.asarray(geoms)
    low = (
        np.linalg.norm(data.geom_xpos[g][:, None, :] - data.geom_xpos[parts][None], axis=2)
        - model.geom_rbound[g][:, None]
        - model.geom_rbound[parts][None]
    ).ravel()
    n = len(parts)
    for k in np.argsort(low).tolist():
        if low[k] >= best:
            break
        d = mujoco.mj_geomDistance(model, data, geoms[k // n], parts[k % n], DIST_MAX, fromto)
        if d < best:
            best = d
    return float(best)


#: Slack [m] of the culling bounds of `reaches` (covers rounding and MuJoCo's
#: convex-solver tolerance: a pair is skipped only if it stays this far above the depth).
CULL_SLACK = 1e-5
NARROW = 0.0625


def pair_lower_bounds(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: Sequence[int], parts: Sequence[int]
) -> NDArray[np.float64]:
    """(G, P) lower bounds of the signed distance of each geom of `geoms` to each of
    `parts` (kinematics must be current).

    Each geom is bounded by its bounding sphere (`geom_rbound` about `geom_xpos`), each
    part by its bounding sphere and by its box (`geom_aabb` in the part's frame); the
    larger bound is returned. A penetration depth (the shortest translation that
    separates two sets) never exceeds that of sets containing them, so the signed
    distance of two bounding spheres, and of a sphere whose centre is outside a box
    (its distance to the box minus its radius), bound the pair's from below.
    """
    g = np.asarray(geoms, dtype=np.intp)
    p = np.asarray(parts, dtype=np.intp)
    centre = data.geom_xpos[g]
    radius = model.geom_rbound[g][:, None]
    gap = centre[:, None, :] - data.geom_xpos[p][None]  # (G, P, 3), world
    sphere = np.sqrt(np.einsum("gpk,gpk->gp", gap, gap)) - radius - model.geom_rbound[p][None]
    frames = data.geom_xmat[p].reshape(-1, 3, 3)
    aabb = model.geom_aabb[p]
    local = np.einsum("pki,gpk->gpi", frames, gap) - aabb[None, :, :3]
    outside = np.maximum(np.abs(local) - aabb[None, :, 3:], 0.0)
    delta = np.sqrt(np.einsum("gpk,gpk->gp", outside, outside))
    # A centre inside the box bounds nothing (the depth may exceed the radius).
    box = np.where(delta > 0.0, delta - radius, -np.inf)
    return np.maximum(sphere, box)


def reaches(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    geoms: list[int],
    depth: float,
    against: Sequence[int] | None = None,
) -> bool:
    """Whether `geom_distance(model, data, info, geoms, against) <= -depth`, decided
    with fewer narrow-phase calls (kinematics must be current; `depth` >= 0).

    A pair whose bounding sets (`pair_lower_bounds`) overlap by less than `depth` cannot
    penetrate that deep, so only the others are tested, nearest first, and the first
    that reaches `depth` decides. The bisections only ask this question, never the
    distance.
    """
    parts = info.object_geom_ids if against is None else against
    if not len(parts):
        return DIST_MAX <= -depth
    low = pair_lower_bounds(model, data, geoms, parts).ravel()
    near = np.flatnonzero(low <= CULL_SLACK - depth)
    if near.size == 0:
        return False
    fromto = np.zeros(6)
    n = len(parts)
    for k in near[np.argsort(low[near], kind="stable")].tolist():
        g1, g2 = int(geoms[k // n]), int(parts[k % n])
        if mujoco.mj_geomDistance(model, data, g1, g2, DIST_MAX, fromto) <= -depth:
            return True
    return False


class Sweep:
    """`reaches` along one hinge, for bisections: `deep(x)` is `reaches(model, data,
    info, geoms, depth, against)` with `data.qpos[adr] = x` (the rest of `data.qpos` as
    it is), for x in [lo, hi], with no culling bounds computed per call.

    Turning the hinge by dx moves a point by at most rho |dx| (rho: its distance to the
    axis), so a pair's lower bound (`pair_lower_bounds`) at the interval's middle, minus
    rho times the half interval, bounds it over the whole interval: only the pairs that
    may reach `depth` somewhere in it are tested, nearest first. `narrow(lo, hi)`
    recomputes them when the interval has shrunk to `NARROW` of theirs. Geoms the hinge
    does not move are tested once (their answer does not depend on x). The parts must
    not move with the hinge (else every call falls back to `reaches`).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        info: SceneInfo,
        adr: int,
        lo: float,
        hi: float,
        geoms: list[int],
        depth: float,
        against: Sequence[int] | None = None,
    ) -> None:
        self.model, self.data, self.info = model, data, info
        self.adr, self.geoms, self.depth, self.against = adr, list(geoms), depth, against
        self.parts = list(info.object_geom_ids if against is None else against)
        self.pairs: list[tuple[int, int]] | None = None
        self.span = float("inf")
        hinge = np.flatnonzero(
            (model.jnt_qposadr == adr) & (model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
        )
        self.joint = int(hinge[0]) if hinge.size else -1
        self.moving = [g for g in self.geoms if self.joint >= 0 and self._moves(g)]
        self.static = [g for g in self.geoms if g not in self.moving]
        #: Whether the geoms the hinge does not move reach `depth` (None: not known yet).
        self.static_deep: bool | None = None if self.static else False
        if self.joint >= 0 and not any(self._moves(g) for g in self.parts):
            self._candidates(lo, hi)

    def _moves(self, geom: int) -> bool:
        """Whether the hinge moves `geom` (its body is in the hinge body's subtree)."""
        body, root = int(self.model.geom_bodyid[geom]), int(self.model.jnt_bodyid[self.joint])
        while body > 0:
            if body == root:
                return True
            body = int(self.model.body_parentid[body])
        return False

    def _at(self, x: float) -> None:
        self.data.qpos[self.adr] = x
        mujoco.mj_kinematics(self.model, self.data)

    def _candidates(self, lo: float, hi: float) -> None:
        model, data = self.model, self.data
        self.span = hi - lo
        if not self.moving:
            self.pairs = []
            return
        self._at(0.5 * (lo + hi))
        low = pair_lower_bounds(model, data, self.moving, self.parts)
        arm = data.geom_xpos[self.moving] - data.xanchor[self.joint]
        axis = data.xaxis[self.joint]
        rho = np.linalg.norm(arm - np.outer(arm @ axis, axis), axis=1)
        swept = (low - (rho * 0.5 * (hi - lo))[:, None]).ravel()
        keep = np.flatnonzero(swept <= CULL_SLACK - self.depth)
        n = len(self.parts)
        order = keep[np.argsort(low.ravel()[keep], kind="stable")].tolist()
        self.pairs = [(self.moving[k // n], self.parts[k % n]) for k in order]

    def narrow(self, lo: float, hi: float) -> None:
        """The interval is now [lo, hi] (inside the first): maybe fewer candidates."""
        if self.pairs is not None and hi - lo <= NARROW * self.span:
            self._candidates(lo, hi)

    def deep(self, x: float) -> bool:
        """`geom_distance(...) <= -depth` at angle x (kinematics left at x)."""
        self._at(x)
        if self.pairs is None:
            return reaches(self.model, self.data, self.info, self.geoms, self.depth, self.against)
        if self.static_deep is None:
            self.static_deep = reaches(
                self.model, self.data, self.info, self.static, self.depth, self.against
            )
        if self.static_deep:
            return True
        fromto, depth = np.zeros(6), self.depth
        for g1, g2 in self.pairs:
            if mujoco.mj_geomDistance(self.model, self.data, g1, g2, DIST_MAX, fromto) <= -depth:
                return True
        return False


def _geoms(model: mujoco.MjModel, names: tuple[str, ...]) -> list[int]:
    return [int(model.geom(n).id) for n in names]


def bisect_touch(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    adr: int,
    lo: float,
    hi: float,
    geoms: list[int],
    depth: float,
    iterations: int = 18,
) -> float | None:
    """Smallest angle in [lo, hi] at which `geoms` reach penetration `depth`, or None."""

    sweep = Sweep(model, data, info, adr, lo, hi, geoms, depth)
    if sweep.deep(lo):
        return None if geom_distance(model, data, info, geoms) < -2 * depth - 5e-4 else lo
    if not sweep.deep(hi):
        data.qpos[adr] = lo
        return None
    for _ in range(iterations):
        sweep.narrow(lo, hi)
        mid = 0.5 * (lo + hi)
        if not sweep.deep(mid):
            lo = mid
        else:
            hi = mid
    data.qpos[adr] = hi
    mujoco.mj_kinematics(model, data)
    return hi


def close_finger(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    finger: str,
    *,
    mode: str = "wrap",
    depth: float = 3e-4,
) -> NDArray[np.float64] | None:
    """Flex one finger of `data` onto the object; returns its (3,) joints or None.

    `data.qpos` holds the palm pose and the finger's start angles (j1 is kept; j2, j3
    start where they are and only close). On success the finger is left touching at
    penetration `depth` [m]; on failure `data` keeps the start angles.
    """
    idx = finger_joints(finger)
    adr = [info.hand_qpos_adr[i] for i in idx]
    rng = model.jnt_range[[model.joint(JOINT_NAMES[i]).id for i in idx]]
    start = data.qpos[adr].copy()
    middle = _geoms(model, (f"{finger}_middle_collision",))
    distal = _geoms(model, (f"{finger}_distal_collision", f"{finger}_tip_collision"))
    if mode == "wrap":
        j2 = bisect_touch(model, data, info, adr[1], start[1], rng[1, 1], middle + distal, depth)
        if j2 is None:
            data.qpos[adr] = start
            return None
        mujoco.mj_kinematics(model, data)
        if geom_distance(model, data, info, middle) > 2 * depth:
            data.qpos[adr] = start  # the distal link touched first: no wrap
            return None
        j3 = bisect_touch(model, data, info, adr[2], start[2], rng[2, 1], distal, depth)
    elif mode == "tip":
        j3 = bisect_touch(model, data, info, adr[2], start[2], rng[2, 1], middle + distal, depth)
    else:
        raise ValueError(f"mode must be 'wrap' or 'tip', got {mode!r}")
    if j3 is None:
        data.qpos[adr] = start
        return None
    return data.qpos[adr].copy()


def close_along(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    info: SceneInfo,
    finger: str,
    q_from: NDArray[np.float64],
    q_to: NDArray[np.float64],
    *,
    depth: float = 3e-4,
    reach: float = 1.5,
) -> NDArray[np.float64] | None:
    """Move one finger along the joint-space ray q_from + s (q_to - q_from), s in
    [0, reach], to the first touch of any of its links (penetration `depth`).

    `q_from` must be clear of the object. Joint limits clip the ray. On success the
    finger is left touching and its (3,) joints are returned; else None and `q_from`.
    """
    idx = finger_joints(finger)
    adr = [info.hand_qpos_adr[i] for i in idx]
    rng = model.jnt_range[[model.joint(JOINT_NAMES[i]).id for i in idx]]
    geoms = _geoms(
        model, tuple(f"{finger}_{g}_collision" for g in ("proximal", "middle", "distal", "tip"))
    )

    def at(s: float) -> None:
        data.qpos[adr] = np.clip(q_from + s * (q_to - q_from), rng[:, 0], rng[:, 1])
        mujoco.mj_kinematics(model, data)

    def deep(s: float) -> bool:  # geom_distance(...) <= -depth at s
        at(s)
        return reaches(model, data, info, geoms, depth)

    if deep(0.0) or not deep(reach):
        data.qpos[adr] = q_from
        return None
    lo, hi = 0.0, reach
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        if not deep(mid):
            lo = mid
        else:
            hi = mid
    at(hi)
    return data.qpos[adr].copy()


FINGER_GEOMS = ("proximal", "middle", "distal", "tip")
"""A finger's collision geoms, base first (`{finger}_{name}_collision`)."""
CLEAR_BISECTIONS = 12
CLEAR_GAP = 5e-5
"""Gap [m] kept between a closing finger and the fingers closed before it."""


class HandState(Protocol):
    """A hand-object scene being closed: its model, data and `SceneInfo`."""

    model: mujoco.MjModel
    data: mujoco.MjData
    info: SceneInfo


def _cap(
    scene: HandState, adr: int, lo: float, hi: float, mine: list[int], others: list[int]
) -> float:
    """Largest angle in [lo, hi] at which geoms `mine` stay clear of `others` (bisection)."""
    if not others:
        return hi
    sweep = Sweep(scene.model, scene.data, scene.info, adr, lo, hi, mine, CLEAR_GAP, against=others)
    if not sweep.deep(hi):
        return hi
    if sweep.deep(lo):
        return lo
    for _ in range(CLEAR_BISECTIONS):
        sweep.narrow(lo, hi)
        mid = 0.5 * (lo + hi)
        if not sweep.deep(mid):
            lo = mid
        else:
            hi = mid
    return lo


def close_clear(
    scene: HandState, finger: str, mode: str, others: list[int], depth: float = 3e-4
) -> NDArray[np.float64] | None:
    """Close `finger` of `scene.data` onto the object: "wrap" closes j2 (j3 straight)
    until the middle or distal link touches, then j3 until the distal link does; "tip"
    closes j3. Each joint's travel is first capped where the finger would hit the geoms
    `others` (fingers closed before it). Returns (3,) joints or None (nothing touched;
    the finger is left where it started)."""
    model, data, info = scene.model, scene.data, scene.info
    adr = [info.hand_qpos_adr[JOINT_NAMES.index(f"{finger}_j{j}")] for j in (1, 2, 3)]
    rng = model.jnt_range[[model.joint(f"{finger}_j{j}").id for j in (1, 2, 3)]]
    mine = [model.geom(f"{finger}_{g}_collision").id for g in FINGER_GEOMS[1:]]
    start = data.qpos[adr].copy()
    n = CLEAR_BISECTIONS
    if mode == "wrap":
        hi2 = _cap(scene, adr[1], start[1], rng[1, 1], mine, others)
        data.qpos[adr[1]] = start[1]
        if bisect_touch(model, data, info, adr[1], start[1], hi2, mine, depth, n) is None:
            data.qpos[adr] = start
            return None
        hi3 = _cap(scene, adr[2], start[2], rng[2, 1], mine, others)
        data.qpos[adr[2]] = start[2]
        if bisect_touch(model, data, info, adr[2], start[2], hi3, mine[1:], depth, n) is None:
            # the distal link cannot reach: keep the middle contact
            data.qpos[adr[2]] = hi3 if hi3 < rng[2, 1] else start[2]
            mujoco.mj_kinematics(model, data)
    else:
        hi3 = _cap(scene, adr[2], start[2], rng[2, 1], mine, others)
        data.qpos[adr[2]] = start[2]
        if bisect_touch(model, data, info, adr[2], start[2], hi3, mine, depth, n) is None:
            data.qpos[adr] = start
            return None
    return data.qpos[adr].copy()
