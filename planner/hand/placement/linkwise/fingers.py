"""Each finger configured independently given the palm (paper Sec. 11, first step).

Two ways to choose where a finger's closing starts, behind one signature
(`FingerStarts`): `sampled_starts` and `fan_starts`. Both are then settled the same
way (`planner.hand.placement.linkwise.settle`): the finger opens a little from its start and
closes onto the object in MuJoCo, stopped short of the fingers placed before it, and
its realized contacts are scored by their smallest margin cq_i - t.

`sampled_starts` (WHOLEHAND.md): the finger's touching configurations are found in
numpy, with no MuJoCo call per sample: vectorized forward kinematics (`FingerChain`)
and the object's approximate signed distance (`ObjectSurface`). A fingertip closes j3
at every (j1, j2) of a grid; a wrapping finger closes j2 until its middle link touches,
then j3 until its distal link does, at every roll j1 of a fan (the first touch along
the closing joint's samples, then regula falsi). Each configuration is scored by the
smallest margin cq_i - t of its contacts, estimated at the surface point nearest each
link (a fingertip's exact closest point and the sphere's normal there; a link face's
normal where it is tangent to a mesh edge); the body of every link must stay clear of
the object. The best coarse configurations are refined on a grid a quarter as fine.
The estimates only order the starts: MuJoCo's contacts decide. `fan_starts`: the open
finger at a fan of rolls around the prototype's (the approach-and-close of earlier
versions), a fallback.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner.hand.model import LINK_HALF_WIDTH, MIDDLE_LENGTH, finger_joints
from planner.hand.placement.linkwise.checks import contact_qualities
from planner.hand.placement.linkwise.context import Context
from planner.hand.placement.linkwise.kinematics import FingerChain

#: Band [m] of signed distance a sampled contact link must lie in.
BAND = (-0.5e-3, 1.5e-3)
#: Largest angle [rad] between a link face's normal and the surface's opposite.
FACE_ANGLE = np.radians(35.0)
#: Largest angle [rad] between a link face and the surface at which the contact pushes
#: along the link face's normal (a mesh edge or vertex inside the face).
TANGENT = np.radians(10.0)
#: How far [m] a link body may dip below its half width toward the object.
CLEARANCE = 1.0e-3
#: Grid of the joint box: j1 offsets around the prototype's roll [rad], j2, j3 counts.
ROLL_OFFSETS = np.linspace(-0.8, 0.8, 17)
FLEX_STEPS = 24
#: Distinct starts kept per finger (best first), and coarse seeds refined.
STARTS = 4
SEEDS = 3
#: Opening [rad] of j2, j3 before the settle closes them.
OPEN_BY = (0.12, 0.25)
#: Roll offsets [rad] of `fan_starts`.
ROLL_FAN = (0.0, -0.15, 0.15, -0.3, 0.3)

FingerStarts = Callable[
    [Context, str, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float],
    list[NDArray[np.float64]],
]
"""(ctx, finger, palm_pos, palm_rot, rotation, threshold) -> starts (3,) j1, j2, j3."""


@dataclass(frozen=True)
class _LinkGeometry:
    """Points of one contact link in its body frame."""

    body: int  # 1 middle, 2 distal
    face: NDArray[np.float64]  # (P, 3) points on the contact face (or the tip centre)
    normal: NDArray[np.float64]  # (3,) the face's outward normal (body frame)
    radius: float  # 0 for a face; the sphere's radius for a fingertip


def _link_geometry(site: str) -> _LinkGeometry:
    w = LINK_HALF_WIDTH
    if site.endswith("_tip_contact"):
        return _LinkGeometry(2, np.array([[0.0, 0.0, 0.036]]), np.array([0.0, 0.0, 1.0]), w)
    if site.endswith("_middle_contact"):
        zs, body = np.linspace(0.006, MIDDLE_LENGTH - 0.004, 7), 1
    else:
        zs, body = np.linspace(0.004, 0.034, 6), 2
    face = np.array([[w, y, z] for z in zs for y in (-0.95 * w, 0.0, 0.95 * w)])
    return _LinkGeometry(body, face, np.array([1.0, 0.0, 0.0]), 0.0)


#: Axis points (body frame) of proximal, middle and distal with their half widths [m].
_AXES = (
    (0, np.array([[0.0, 0.0, z] for z in (0.005, 0.015)]), 0.011),
    (1, np.array([[0.0, 0.0, z] for z in np.linspace(0.005, 0.045, 5)]), LINK_HALF_WIDTH),
    (2, np.array([[0.0, 0.0, z] for z in (0.005, 0.02, 0.036)]), LINK_HALF_WIDTH),
)


def _scores(
    ctx: Context,
    finger: str,
    q: NDArray[np.float64],
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
) -> NDArray[np.float64]:
    """(N,) smallest margin cq_i - t of each sample's contact links (-inf: infeasible)."""
    chain = FingerChain(ctx.model, finger)
    frames = chain.frames(q, palm_pos, palm_rot)
    n = q.shape[0]
    ok = np.ones(n, dtype=bool)
    for body, local, half in _AXES:
        d, _ = ctx.surface.signed_distance(chain.points(frames[body], local))
        ok &= d.min(axis=1) >= half - CLEARANCE
    score = np.full(n, np.inf)
    for i in ctx.finger_contacts[finger]:
        geo = _link_geometry(ctx.links[i])
        pts = chain.points(frames[geo.body], geo.face)  # (N, P, 3)
        d, f = ctx.surface.signed_distance(pts)
        k = np.argmin(d, axis=1)
        rows = np.arange(n)
        dist = d[rows, k] - geo.radius
        face = f[rows, k]
        normal = ctx.surface.face_normals[face]
        link_n = np.einsum("nij,j->ni", frames[geo.body][0], geo.normal)
        ok &= (dist >= BAND[0]) & (dist <= BAND[1])
        if geo.radius == 0.0:
            ok &= np.einsum("ni,ni->n", normal, -link_n) >= np.cos(FACE_ANGLE)
        live = np.flatnonzero(ok)
        if live.size == 0:
            return np.full(n, -np.inf)
        if geo.radius > 0.0:
            # A fingertip sphere: the exact closest point of its centre, and the sphere's
            # normal there (a face's inside a face, the centre's direction at an edge).
            centre = pts[live, 0]
            point, _ = ctx.surface.project(centre)
            away = centre - point
            normal_live = away / np.maximum(np.linalg.norm(away, axis=1, keepdims=True), 1e-12)
        else:
            # A flat link face: where it is tangent to the surface within `TANGENT`, it
            # touches an edge or vertex of the mesh (or a face, parallel) and pushes
            # along its own normal, as MuJoCo reports it; else the face's normal.
            normal_live = normal[live].copy()
            link_live = -link_n[live]
            tangent = np.einsum("ni,ni->n", normal_live, link_live) >= np.cos(TANGENT)
            normal_live[tangent] = link_live[tangent]
            point = pts[live, k[live]] - dist[live][:, None] * normal[live]
        cq = contact_qualities(ctx, [i] * live.size, point, normal_live, rotation)
        margin = np.full(n, -np.inf)
        margin[live] = cq - threshold
        score = np.minimum(score, margin)
    score[~ok] = -np.inf
    return score


def _distances(
    ctx: Context,
    finger: str,
    q: NDArray[np.float64],
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    site: str,
) -> NDArray[np.float64]:
    """(N,) signed distance [m] of link `site`'s contact face (or fingertip sphere) to
    the object, for joint samples `q` (N, 3)."""
    chain = FingerChain(ctx.model, finger)
    geo = _link_geometry(site)
    frame = chain.frames(q, palm_pos, palm_rot)[geo.body]
    d, _ = ctx.surface.signed_distance(chain.points(frame, geo.face))
    return d.min(axis=1) - geo.radius


def first_touch(d: NDArray[np.float64], values: NDArray[np.float64], aim: float) -> NDArray:
    """Along the last axis of distances `d` (A, B), sampled at increasing joint `values`
    (B,): the bracket (A, 2) of joint values around where the distance first falls to
    `aim`, with the distances there (A, 2); NaN rows where it never does, or is
    already below it at the first sample."""
    below = d <= aim
    first = np.argmax(below, axis=1)
    ok = below.any(axis=1) & (first > 0)
    j = np.where(ok, first, 1)
    rows = np.arange(d.shape[0])
    x = np.column_stack([values[j - 1], values[j]])
    dx = np.column_stack([d[rows, j - 1], d[rows, j]])
    x[~ok] = np.nan
    return x, dx


def _solve(
    dist: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    x: NDArray[np.float64],
    dx: NDArray[np.float64],
    aim: float,
    iterations: int = 3,
) -> NDArray[np.float64]:
    """Regula falsi on brackets `x` (n, 2) with distances `dx` (n, 2) (dx[:, 0] > aim >=
    dx[:, 1]): joint values (n,) where `dist` is about `aim`."""
    x, dx = x.copy(), dx.copy()
    for _ in range(iterations):
        frac = np.clip((dx[:, 0] - aim) / np.maximum(dx[:, 0] - dx[:, 1], 1e-12), 0.0, 1.0)
        mid = x[:, 0] + frac * (x[:, 1] - x[:, 0])
        dm = dist(mid)
        hi = dm <= aim
        x[hi, 1], dx[hi, 1] = mid[hi], dm[hi]
        x[~hi, 0], dx[~hi, 0] = mid[~hi], dm[~hi]
    frac = np.clip((dx[:, 0] - aim) / np.maximum(dx[:, 0] - dx[:, 1], 1e-12), 0.0, 1.0)
    return x[:, 0] + frac * (x[:, 1] - x[:, 0])


def touching(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    j1: NDArray[np.float64],
    j2: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Configurations (n, 3) of `finger` whose contact links just touch the object as
    the finger closes: a fingertip closes j3 at every (j1, j2) of the grid `j1` x `j2`;
    a wrapping finger, at every roll of `j1`, closes j2 until its middle link touches,
    then j3 until its distal link does (`j2` unused)."""
    k = finger_joints(finger)
    lo, hi = ctx.lower[k], ctx.upper[k]
    sites = [ctx.links[i] for i in ctx.finger_contacts[finger]]
    aim = 0.5 * BAND[0]
    j3s = np.linspace(lo[2], hi[2], FLEX_STEPS)
    if all(s.endswith("_tip_contact") for s in sites):
        out = _tip_touching(ctx, finger, palm_pos, palm_rot, sites[0], j1, j2, j3s, aim)
    else:
        out = _wrap_touching(ctx, finger, palm_pos, palm_rot, sites, j1, lo, hi, j3s, aim)
    return out[np.all(np.isfinite(out), axis=1)]


def _tip_touching(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    site: str,
    j1: NDArray[np.float64],
    j2: NDArray[np.float64],
    j3s: NDArray[np.float64],
    aim: float,
) -> NDArray[np.float64]:
    """`touching` for a fingertip: j3 closed at every (j1, j2) (NaN: never touches)."""
    pairs = np.stack(np.meshgrid(j1, j2, indexing="ij"), axis=-1).reshape(-1, 2)
    q = np.concatenate(
        [np.repeat(pairs, j3s.size, axis=0), np.tile(j3s, pairs.shape[0])[:, None]], axis=1
    )
    d = _distances(ctx, finger, q, palm_pos, palm_rot, site).reshape(-1, j3s.size)
    x, dx = first_touch(d, j3s, aim)
    live = np.isfinite(x[:, 0])
    out = np.column_stack([pairs, np.full(pairs.shape[0], np.nan)])
    if live.any():
        fixed = pairs[live]
        out[live, 2] = _solve(
            lambda v: _distances(
                ctx, finger, np.column_stack([fixed, v]), palm_pos, palm_rot, site
            ),
            x[live],
            dx[live],
            aim,
        )
    return out


def _wrap_touching(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    sites: list[str],
    j1: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    j3s: NDArray[np.float64],
    aim: float,
) -> NDArray[np.float64]:
    """`touching` for a wrapping finger: j2 until the middle link touches, then j3 until
    the distal link does, at every roll of `j1` (NaN: never touches)."""
    middle = next(s for s in sites if s.endswith("_middle_contact"))
    distal = [s for s in sites if not s.endswith("_middle_contact")]
    j2s = np.linspace(lo[1], hi[1], 2 * FLEX_STEPS)
    q = np.column_stack(
        [np.repeat(j1, j2s.size), np.tile(j2s, j1.size), np.zeros(j1.size * j2s.size)]
    )
    d = _distances(ctx, finger, q, palm_pos, palm_rot, middle).reshape(j1.size, -1)
    x, dx = first_touch(d, j2s, aim)
    out = np.column_stack([j1, np.full(j1.size, np.nan), np.zeros(j1.size)])
    live = np.isfinite(x[:, 0])
    if live.any():
        r = j1[live]
        out[live, 1] = _solve(
            lambda v: _distances(
                ctx,
                finger,
                np.column_stack([r, v, np.zeros_like(v)]),
                palm_pos,
                palm_rot,
                middle,
            ),
            x[live],
            dx[live],
            aim,
        )
    live = np.isfinite(out[:, 1])
    if distal and live.any():
        fixed = out[live, :2]
        q = np.column_stack([np.repeat(fixed, j3s.size, axis=0), np.tile(j3s, int(live.sum()))])
        d = _distances(ctx, finger, q, palm_pos, palm_rot, distal[0]).reshape(-1, j3s.size)
        x, dx = first_touch(d, j3s, aim)
        j3 = np.full(fixed.shape[0], np.nan)
        ok = np.isfinite(x[:, 0])
        if ok.any():
            f2 = fixed[ok]
            j3[ok] = _solve(
                lambda v: _distances(
                    ctx, finger, np.column_stack([f2, v]), palm_pos, palm_rot, distal[0]
                ),
                x[ok],
                dx[ok],
                aim,
            )
        out[live, 2] = j3
    return out


def sampled_starts(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
) -> list[NDArray[np.float64]]:
    """Touching configurations (3,) of `finger`, largest estimated smallest margin first
    (negative ones too: the estimate is the sampler's, the verdict MuJoCo's), at most
    `STARTS`, mutually apart (module doc).

    A coarse grid of (j1, j2) (j1 alone for a wrap), then a grid a quarter as fine
    around each of the `SEEDS` best coarse configurations."""
    k = finger_joints(finger)
    lo, hi = ctx.lower[k], ctx.upper[k]
    roll0 = float(ctx.proto_joints[k[0]])
    j1 = np.unique(np.clip(roll0 + ROLL_OFFSETS, lo[0], hi[0]))
    j2 = np.linspace(lo[1], hi[1], FLEX_STEPS)
    steps = np.array([ROLL_OFFSETS[1] - ROLL_OFFSETS[0], j2[1] - j2[0]])
    q = touching(ctx, finger, palm_pos, palm_rot, j1, j2)
    if q.shape[0] == 0:
        return []
    score = _scores(ctx, finger, q, palm_pos, palm_rot, rotation, threshold)
    pool, pool_score = [q], [score]
    fine = np.linspace(-1.0, 1.0, 9)
    for m in np.argsort(-score, kind="stable")[:SEEDS].tolist():
        if not np.isfinite(score[m]):
            break
        f1 = np.clip(q[m, 0] + fine * steps[0], lo[0], hi[0])
        f2 = np.clip(q[m, 1] + fine * steps[1], lo[1], hi[1])
        qf = touching(ctx, finger, palm_pos, palm_rot, f1, f2)
        if qf.shape[0]:
            pool.append(qf)
            pool_score.append(_scores(ctx, finger, qf, palm_pos, palm_rot, rotation, threshold))
    q, score = np.concatenate(pool), np.concatenate(pool_score)
    starts: list[NDArray[np.float64]] = []
    for m in np.argsort(-score, kind="stable").tolist():
        if not np.isfinite(score[m]) or len(starts) >= STARTS:
            break
        if any(np.abs(q[m] - s).max() < 0.03 for s in starts):
            continue
        starts.append(q[m])
    return starts


def fan_starts(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
) -> list[NDArray[np.float64]]:
    """The open finger at a fan of rolls around the prototype's (the settle closes it)."""
    k = finger_joints(finger)
    lo, hi = ctx.lower[k], ctx.upper[k]
    roll0 = float(ctx.proto_joints[k[0]])
    tip = all(ctx.links[i].endswith("_tip_contact") for i in ctx.finger_contacts[finger])
    flex = float(ctx.proto_joints[k[1]]) if tip else float(lo[1])
    open_j3 = float(lo[2]) if tip else 0.0
    return [np.clip([roll0 + d, flex + OPEN_BY[0], open_j3 + OPEN_BY[1]], lo, hi) for d in ROLL_FAN]


def prototype_starts(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
) -> list[NDArray[np.float64]]:
    """The prototype's own joints of `finger` (the generalized prototype's hand shape,
    carried over with the palm), then the same flexion at a fan of rolls around the
    prototype's (`ROLL_FAN`): where the target looks like the prototype object, the
    prototype's finger closes onto it (the settle opens it by `OPEN_BY` first)."""
    k = finger_joints(finger)
    lo, hi = ctx.lower[k], ctx.upper[k]
    q0 = ctx.proto_joints[k].astype(float)
    return [np.clip(q0 + np.array([d, 0.0, 0.0]), lo, hi) for d in ROLL_FAN]


def finger_score(
    ctx: Context,
    finger: str,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
    rotation: NDArray[np.float64],
    threshold: float,
) -> float:
    """The best smallest margin of `finger`'s coarse touching configurations at this
    palm pose (-inf: none touches with every contact link): a cheap preview of
    `sampled_starts`, for ranking palm poses."""
    k = finger_joints(finger)
    lo, hi = ctx.lower[k], ctx.upper[k]
    roll0 = float(ctx.proto_joints[k[0]])
    j1 = np.unique(np.clip(roll0 + ROLL_OFFSETS, lo[0], hi[0]))
    j2 = np.linspace(lo[1], hi[1], FLEX_STEPS)
    q = touching(ctx, finger, palm_pos, palm_rot, j1, j2)
    if q.shape[0] == 0:
        return float("-inf")
    return float(_scores(ctx, finger, q, palm_pos, palm_rot, rotation, threshold).max())
