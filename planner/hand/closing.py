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

import mujoco
import numpy as np
from numpy.typing import NDArray

from planner.hand.model import JOINT_NAMES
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

    def dist(x: float) -> float:
        data.qpos[adr] = x
        mujoco.mj_kinematics(model, data)
        return geom_distance(model, data, info, geoms)

    if dist(lo) <= -depth:
        data.qpos[adr] = lo
        return None if dist(lo) < -2 * depth - 5e-4 else lo
    if dist(hi) > -depth:
        data.qpos[adr] = lo
        return None
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if dist(mid) > -depth:
            lo = mid
        else:
            hi = mid
    dist(hi)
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
    idx = [JOINT_NAMES.index(f"{finger}_j{k}") for k in (1, 2, 3)]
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
    idx = [JOINT_NAMES.index(f"{finger}_j{k}") for k in (1, 2, 3)]
    adr = [info.hand_qpos_adr[i] for i in idx]
    rng = model.jnt_range[[model.joint(JOINT_NAMES[i]).id for i in idx]]
    geoms = _geoms(
        model, tuple(f"{finger}_{g}_collision" for g in ("proximal", "middle", "distal", "tip"))
    )

    def at(s: float) -> float:
        data.qpos[adr] = np.clip(q_from + s * (q_to - q_from), rng[:, 0], rng[:, 1])
        mujoco.mj_kinematics(model, data)
        return geom_distance(model, data, info, geoms)

    if at(0.0) <= -depth or at(reach) > -depth:
        data.qpos[adr] = q_from
        return None
    lo, hi = 0.0, reach
    for _ in range(18):
        mid = 0.5 * (lo + hi)
        if at(mid) > -depth:
            lo = mid
        else:
            hi = mid
    at(hi)
    return data.qpos[adr].copy()
