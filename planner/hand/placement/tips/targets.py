"""Fingertip targets inside the regions at one threshold t > 0, and the palm poses
from which the fingers reach them (paper Sec. 11, for fingertip prototypes).

At an orientation R the region of contact i is `{m : cq_i(m) >= t}` over the
candidate rows of the boundary surface, with ONE threshold `t = fraction * bound(R)`,
bound(R) = min_i max_m cq_i(m) the orientation's search bound (never lowered: an
orientation whose bound is not positive has no regions). A row is a target for its
fingertip as the sphere centre p + (r - depth) n. A palm pose is scored by the
smallest, over the fingers, of the best cq among the region rows its finger reaches
(the grid of `planner.hand.placement.tips.reach`, the distal link clear of the
surface: `is_clear`); its margin is that minus t.

Frames: the target object's (origin at its COM), metres.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from planner.boundary import EDGE, FACE
from planner.generalized_prototype import GeneralizedPrototype
from planner.hand.placement.tips.reach import TIP_RADIUS, FingerReach
from planner.mesh.features import sharp_edges
from planner.wrench import contact_wrenches, rotation_block

#: Penetration [m] of a placed fingertip sphere (so that MuJoCo reports the contact).
DEPTH = 3e-4
#: A finger is clear of a plane its sphere touches when |n_x| + |n_y| <= CLEAR (and
#: n_z < 0), n the plane's normal in the distal link's frame: the link's box (half
#: width r, ending at the sphere's centre) then stays REPORT_GAP off the plane while
#: the sphere is DEPTH into it; (r - DEPTH - REPORT_GAP) / r. Tilts below 45 degrees
#: always pass, up to 90 in the link's own planes (measured: beyond, the box touches).
CLEAR = (TIP_RADIUS - 3e-4 - 5e-4) / TIP_RADIUS
#: A grid centre this close [m] to a wanted centre counts as reachable (the grid's
#: spacing is 3.7 mm median, 4.5 mm at the 95th percentile); refinement decides.
NEAR = 3.5e-3
#: Region points kept per contact, best cq first.
MAX_ROWS = 600
#: Spacing [m] of a region's samples: coarse, then fine around the best coarse ones.
COARSE = 5e-3
SPACING = 1.5e-3
#: Coarse samples refined per contact, at most.
KEEP_COARSE = 120
#: Samples per contact and level, about, at most (the spacing grows on large regions).
MAX_SAMPLES = 5000
#: Normals sampled inside a sharp edge's arc.
ARC = 5
#: Palm poses drawn around each base pose: how many, the standard deviation [m] of
#: their offset along each palm axis and [rad] of their rotation (measured on seven
#: boxes and brackets: 5 mm and 0.1 rad place all seven, 10 mm and 12 deg five).
PERTURBATIONS = 150
OFFSET_SD = 0.005
TURN_SD = 0.1
#: Palm poses swung about the centroid of the regions' best targets (rotations of
#: `SWING_SD` [rad] about a random axis through it), per base pose: the fingertips keep
#: about their reach of the targets while the palm moves out of an object's way (a
#: wing, a handle's head) that the carried-over pose runs into.
SWINGS = 150
SWING_SD = 0.5


@dataclass(frozen=True)
class TipRegions:
    """The regions of one orientation, as fingertip targets (object frame).

    Attributes:
        rotation: (3, 3) the orientation R (object -> prototype frame).
        bound: The orientation's bound min_i max_m cq_i(m) (> 0).
        threshold: The one threshold t = fraction * bound > 0.
        rows: Per contact, (n_i,) indices of its region points (resampled), best cq
            first (at most `MAX_ROWS`).
        cq: Per contact, (n_i,) their cq_i.
        centres: Per contact, (n_i, 3) the sphere centre that touches each row [m].
        normals: Per contact, (n_i, 3) each row's outward normal.
    """

    rotation: NDArray[np.float64]
    bound: float
    threshold: float
    rows: tuple[NDArray[np.int_], ...]
    cq: tuple[NDArray[np.float64], ...]
    centres: tuple[NDArray[np.float64], ...]
    normals: tuple[NDArray[np.float64], ...]


def lipschitz(ggp: GeneralizedPrototype, lam: float) -> float:
    """L [1/m] with |cq_i(p') - cq_i(p)| <= L |p' - p| at a fixed normal: moving a unit
    force's point by d changes its torque by at most lam d, and each cq is a min-max of
    the facets' scaled normals n_j / gamma_j dotted with the wrenches."""
    return float(lam * np.linalg.norm(ggp.scaled_normals[:, 3:], axis=1).max())


def face_samples(
    triangles: NDArray[np.float64], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.int_]]:
    """Points on (F, 3, 3) triangles, at most about `spacing` [m] apart: the centroids
    of each triangle's k^2 congruent sub-triangles (k from its longest edge); (n, 3)
    points and (n,) the triangle of each."""
    if not len(triangles):
        return np.zeros((0, 3)), np.zeros(0, dtype=int)
    pts, owner = [], []
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    for f, (tri, longest) in enumerate(zip(triangles, edges, strict=True)):
        k = max(1, int(np.ceil(longest / spacing)))
        bary = [((i + 1 / 3) / k, (j + 1 / 3) / k) for i in range(k) for j in range(k - i)] + [
            ((i + 2 / 3) / k, (j + 2 / 3) / k) for i in range(k) for j in range(k - i - 1)
        ]
        uv = np.array(bary)
        a, b, c = tri
        pts.append(a + uv[:, :1] * (b - a) + uv[:, 1:] * (c - a))
        owner.append(np.full(len(uv), f))
    return np.concatenate(pts), np.concatenate(owner)


@dataclass(frozen=True)
class EdgePieces:
    """Where the regions are resampled: faces (F, 3, 3) and sharp edges (E, 2, 3) with
    their two face normals (E, 2, 3), and which coarse rows stand for each edge."""

    edge_rows: NDArray[np.int_]  # (R,) coarse EDGE rows
    edge_of_row: NDArray[np.int_]  # (R,) their edge in `ends`
    ends: NDArray[np.float64]
    normals: NDArray[np.float64]


def edge_pieces(mesh: Any, surface: Any) -> EdgePieces:
    """The sharp edges of `mesh` matched to the surface's EDGE rows (by midpoint)."""
    edges = sharp_edges(mesh)
    rows = np.flatnonzero(surface.kind == EDGE)
    if not len(edges) or not rows.size:
        return EdgePieces(rows[:0], rows[:0], np.zeros((0, 2, 3)), np.zeros((0, 2, 3)))
    mid = edges.endpoints.mean(axis=1)
    dist, idx = cKDTree(mid).query(surface.points[rows])
    ok = dist < 1e-9
    return EdgePieces(rows[ok], idx[ok], edges.endpoints, edges.normals)


def _edge_samples(
    pieces: EdgePieces, edges: NDArray[np.int_], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points every `spacing` along each edge of `edges`, each with `ARC` normals in
    its arc (slerp of the two face normals): (n, 3) points and (n, 3) normals."""
    pts, nrm = [], []
    for e in edges.tolist():
        a, b = pieces.ends[e]
        k = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        s = (np.arange(k) + 0.5) / k
        n0, n1 = pieces.normals[e]
        angle = float(np.arccos(np.clip(n0 @ n1, -1.0, 1.0)))
        u = (np.arange(ARC) + 1.0) / (ARC + 1.0)
        arc = np.sin((1 - u) * angle)[:, None] * n0 + np.sin(u * angle)[:, None] * n1
        arc /= np.linalg.norm(arc, axis=1, keepdims=True)
        p = a + s[:, None] * (b - a)
        pts.append(np.repeat(p, ARC, axis=0))
        nrm.append(np.tile(arc, (k, 1)))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(nrm)


@dataclass(frozen=True)
class RegionSamples:
    """Points that may lie in the regions of one orientation, with their cq (object
    frame), computed once and filtered at each threshold (`regions_at`).

    Attributes:
        rotation: (3, 3) the orientation R.
        bound: The orientation's bound min_i max_m cq_i(m) over the search's rows.
        points, normals, cq: Per contact, (n_i, 3), (n_i, 3) and (n_i,), best cq first.
    """

    rotation: NDArray[np.float64]
    bound: float
    points: tuple[NDArray[np.float64], ...]
    normals: tuple[NDArray[np.float64], ...]
    cq: tuple[NDArray[np.float64], ...]


def region_samples(sc: Any, rot: NDArray[np.float64], fraction: float) -> RegionSamples | str:
    """The region samples of orientation `rot` down to the threshold fraction *
    bound(R) (the lowest threshold they will be filtered at); or why there are none
    (the bound is not positive).

    The search's candidate rows decide the bound. Each region is then resampled in two
    levels: the faces and sharp edges whose coarse row could reach the threshold (its
    cq plus L times its slack, `lipschitz`) are sampled every `COARSE` (edges at `ARC`
    normals in their arc); around the `KEEP_COARSE` best of those samples that could
    reach it (cq plus L times their own slack), every `SPACING`; each sample's cq_i is
    exact. The coarse edge and vertex rows are kept as they are. `sc` is the
    placement's scene (`ggp`, `lam`, `friction`, `surface`, `mesh`, `pieces`,
    `values(rot)`)."""
    values = sc.values(rot)
    bound = float(values.max(axis=1).min())
    if not bound > 0.0:
        return f"bound {bound:.4f} <= 0 at this orientation: no region at a threshold t > 0"
    t = fraction * bound
    surf = sc.surface
    lip = lipschitz(sc.ggp, sc.lam)
    pts_out, nrm_out, cq_out = [], [], []
    for i, v in enumerate(values):
        near = v + lip * surf.slack >= t
        p0, n0 = _pieces_at(sc, near, COARSE)
        q0 = _quality(sc, i, rot, p0, n0)
        close = np.flatnonzero(q0 + lip * 0.6 * COARSE >= t)
        close = close[np.argsort(-q0[close], kind="stable")][:KEEP_COARSE]
        p1, n1 = _around(sc, near, p0[close], n0[close])
        q1 = _quality(sc, i, rot, p1, n1)
        rows = np.flatnonzero((surf.kind != FACE) & (v >= t))  # coarse edge, vertex rows
        p = np.concatenate([p1, p0[close], surf.points[rows]])
        n = np.concatenate([n1, n0[close], surf.normals[rows]])
        q = np.concatenate([q1, q0[close], v[rows]])
        keep = np.flatnonzero(q >= t)
        keep = keep[np.argsort(-q[keep], kind="stable")]
        pts_out.append(p[keep])
        nrm_out.append(n[keep])
        cq_out.append(q[keep])
    return RegionSamples(rot, bound, tuple(pts_out), tuple(nrm_out), tuple(cq_out))


def _quality(
    sc: Any, i: int, rot: NDArray[np.float64], points: NDArray, normals: NDArray
) -> NDArray[np.float64]:
    """(n,) exact cq_i of contacts (n, 3) at orientation `rot`."""
    if not len(points):
        return np.zeros(0)
    w = contact_wrenches(points, normals, torque_scale=sc.lam, friction=sc.friction)
    return np.asarray(sc.ggp.contact_quality(i, w @ rotation_block(rot).T), dtype=float)


def _pieces_at(
    sc: Any, near: NDArray[np.bool_], spacing: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Samples every `spacing` of the faces and sharp edges of the coarse rows `near`
    (farther apart when there would be more than about `MAX_SAMPLES`)."""
    surf, mesh, pieces = sc.surface, sc.mesh, sc.pieces
    faces = np.unique(surf.feature[(surf.kind == FACE) & near])
    area = float(mesh.face_areas[faces].sum())
    spacing = max(spacing, float(np.sqrt(area / (0.43 * MAX_SAMPLES))))
    fp, owner = face_samples(mesh.vertices[mesh.faces[faces]], spacing)
    edges = np.unique(pieces.edge_of_row[near[pieces.edge_rows]])
    ep, en = _edge_samples(pieces, edges, spacing)
    p, n = np.concatenate([fp, ep]), np.concatenate([mesh.face_normals[faces][owner], en])
    step = max(1, int(np.ceil(len(p) / MAX_SAMPLES)))  # small faces, many sharp edges
    return p[::step], n[::step]


def _around(
    sc: Any, near: NDArray[np.bool_], centres: NDArray[np.float64], normals: NDArray
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The `SPACING` samples of the pieces `near` within a coarse sample's reach of one
    of `centres` (n, 3) with about its normal (n, 3)."""
    if not len(centres):
        return np.zeros((0, 3)), np.zeros((0, 3))
    # Only the coarse rows' pieces near a centre are resampled.
    surf = sc.surface
    d, _ = cKDTree(centres).query(surf.points)
    p, n = _pieces_at(sc, near & (d <= surf.slack + COARSE), SPACING)
    if not len(p):
        return p, n
    dist, idx = cKDTree(centres).query(p)
    ok = (dist <= 0.6 * COARSE + SPACING) & (np.einsum("ij,ij->i", n, normals[idx]) > 0.9)
    return p[ok], n[ok]


def regions_at(samples: RegionSamples, fraction: float) -> TipRegions:
    """The regions at t = fraction * bound from the samples (those at or above t, at
    most `MAX_ROWS` per contact, best cq first)."""
    t = fraction * samples.bound
    rows, cq, centres, nrm = [], [], [], []
    for p, n, q in zip(samples.points, samples.normals, samples.cq, strict=True):
        keep = np.flatnonzero(q >= t)[:MAX_ROWS]
        rows.append(keep)
        cq.append(q[keep])
        centres.append(p[keep] + (TIP_RADIUS - DEPTH) * n[keep])
        nrm.append(n[keep])
    return TipRegions(
        samples.rotation, samples.bound, t, tuple(rows), tuple(cq), tuple(centres), tuple(nrm)
    )


def tip_regions(sc: Any, rot: NDArray[np.float64], fraction: float) -> TipRegions | str:
    """The regions of orientation `rot` at t = fraction * bound(R) (`region_samples`
    then `regions_at`), or why there are none."""
    samples = region_samples(sc, rot, fraction)
    return samples if isinstance(samples, str) else regions_at(samples, fraction)


def reachable(
    reach: FingerReach,
    regions: TipRegions,
    contact: int,
    palm_pos: NDArray[np.float64],
    palm_rot: NDArray[np.float64],
) -> tuple[NDArray[np.int_], NDArray[np.int_]]:
    """Indices into contact `contact`'s region rows that the finger's grid reaches from
    the palm pose (its distal link clear, `is_clear`), best cq first, and their grid
    points."""
    local = (regions.centres[contact] - palm_pos) @ palm_rot
    dist, idx = reach.nearest(local)
    ok = np.flatnonzero(dist <= NEAR)
    n_palm = regions.normals[contact][ok] @ palm_rot  # palm frame
    clear = is_clear(reach.rotations[idx[ok]], n_palm)
    return ok[clear], idx[ok][clear]


def is_clear(rotations: NDArray[np.float64], normals: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(n,) whether distal links at (n, 3, 3) rotations stay off the planes of (n, 3)
    normals (same frame) that their spheres touch (`CLEAR`)."""
    n = np.einsum("nji,nj->ni", rotations, normals)  # the normals in the link frames
    return (np.abs(n[:, 0]) + np.abs(n[:, 1]) <= CLEAR) & (n[:, 2] < 0.0)


def pose_score(
    reaches: list[FingerReach], regions: TipRegions, palm_pos: NDArray, palm_rot: NDArray
) -> float:
    """Smallest over the fingers of the best reachable cq, minus t (-inf: a finger
    reaches no row of its region)."""
    best = np.inf
    for i, reach in enumerate(reaches):
        ok, _ = reachable(reach, regions, i, palm_pos, palm_rot)
        if ok.size == 0:
            return float("-inf")
        best = min(best, float(regions.cq[i][ok[0]]))
    return best - regions.threshold


def _about(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def target_sets(regions: TipRegions, start_centres: NDArray[np.float64]) -> list[NDArray]:
    """Sphere-centre targets (c, 3) to fit the hand to: the best point of every region,
    and the region points nearest to where the prototype's hand puts the centres
    (`start_centres` (c, 3))."""
    best = np.array([c[0] for c in regions.centres])
    near = np.array(
        [
            c[int(np.argmin(np.linalg.norm(c - start_centres[i], axis=1)))]
            for i, c in enumerate(regions.centres)
        ]
    )
    return [best, near]


def palm_poses(
    reaches: list[FingerReach],
    regions: TipRegions,
    bases: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
) -> Iterator[tuple[float, NDArray[np.float64], NDArray[np.float64]]]:
    """(margin, palm_pos, palm_rot): each base, `PERTURBATIONS` poses drawn around it
    (offsets of `OFFSET_SD` along each palm axis, rotations of `TURN_SD` about a random
    axis) and `SWINGS` swung about the best targets' centroid (a generator seeded 0,
    so deterministic) whose every finger reaches its region, best margin first."""
    rng = np.random.default_rng(0)
    scored = []
    pivot = np.mean([c[0] for c in regions.centres], axis=0)  # the best targets' centroid
    for pos0, rot0 in bases:
        moves = [(np.zeros(3), np.zeros(3))] + [
            (rng.normal(0.0, OFFSET_SD, 3), rng.normal(0.0, TURN_SD, 3))
            for _ in range(PERTURBATIONS)
        ]
        poses = []
        for offset, turn in moves:
            angle = float(np.linalg.norm(turn))
            rot = _about(turn, angle) @ rot0 if angle > 0 else rot0
            poses.append((pos0 + rot0 @ offset, rot))
        for turn in rng.normal(0.0, SWING_SD, (SWINGS, 3)):  # the palm swung about the pivot
            turn_rot = _about(turn, float(np.linalg.norm(turn)))
            poses.append((pivot + turn_rot @ (pos0 - pivot), turn_rot @ rot0))
        for pos, rot in poses:
            s = pose_score(reaches, regions, pos, rot)
            if s >= 0.0:
                scored.append((s, len(scored), pos, rot))
    scored.sort(key=lambda e: (-e[0], e[1]))
    for s, _, pos, rot in scored:
        yield s, pos, rot
