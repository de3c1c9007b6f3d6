"""Convex parts of one mesh, connected component by connected component.

`split_components` splits a closed mesh into its connected components (faces joined
by shared edges, all the faces on a non-manifold edge together), and
`decompose_components` gives each its convex parts, recording how in a
`ComponentRecord`:

- "convex": a convex component is its own hull;
- "hull": small or nearly convex components are their hulls, without CoACD, smallest
  spill first while the spills add up to at most `hull_tolerance` of the object's volume;
- "coacd": CoACD's parts, computed in a child process (`planner.isolate`) with a time
  limit per component and one for the whole mesh;
- "hull_fallback": CoACD crashed, raised, returned nothing or ran out of time: the
  component's hull, with the volume it spills over the component;
- "skipped": a shell facing inward (a cavity inside another component) or one enclosing
  no volume: nothing to collide with.

CoACD 1.0.14 with its manifold preprocessing off segfaults on some inputs (a mesh of
several overlapping or disjoint solids: `tests/data/rand_594.obj`) and can run for
minutes (six disjoint spheres in one call); per component, each in a child with a
time limit, neither reaches the planner. A component whose "off" run crashes or
raises is retried once with preprocessing "on" (a voxel remesh) before its hull.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from planner.isolate import run_isolated

Part = tuple[NDArray[np.float64], NDArray[np.int64]]
"""A convex part: vertices (k, 3) [m] and faces (m, 3)."""

CONVEX_RTOL = 1e-6
"""A mesh is convex when its volume is within this fraction of its hull's."""


@dataclass(frozen=True)
class ComponentRecord:
    """How one connected component of the mesh became convex parts.

    Attributes:
        faces: Number of triangles of the component.
        method: "convex", "hull", "coacd", "hull_fallback" or "skipped" (module docstring).
        reason: Why this method (for "hull_fallback": what CoACD did).
        seconds: Wall time spent on the component [s] (CoACD's child included).
        parts: Number of convex parts it gave.
        volume_m3: Volume the component encloses [m^3].
        hull_volume_m3: Volume of its convex hull [m^3].
        spill_m3: For a hull ("convex", "hull", "hull_fallback"): hull volume minus
            component volume [m^3]; None for CoACD's parts and skipped components.
        spill_fraction: `spill_m3` over the component's volume; None likewise.
    """

    faces: int
    method: str
    reason: str
    seconds: float
    parts: int
    volume_m3: float
    hull_volume_m3: float
    spill_m3: float | None
    spill_fraction: float | None


def split_components(faces: NDArray[np.int64]) -> list[NDArray[np.int64]]:
    """Face indices of each connected component, faces joined by a shared edge (all the
    faces on a non-manifold edge join); ordered by each component's first face."""
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, edge_id = np.unique(edges, axis=0, return_inverse=True)
    n_faces = len(faces)
    rows = np.repeat(np.arange(n_faces), 3)
    cols = n_faces + edge_id.ravel()
    size = n_faces + int(edge_id.max()) + 1
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(size, size))
    _, labels = connected_components(graph, directed=False)
    order = np.argsort(labels[:n_faces], kind="stable")  # each group keeps face order
    _, starts = np.unique(labels[:n_faces][order], return_index=True)
    groups = np.split(order, starts[1:])
    return sorted(groups, key=lambda g: int(g[0]))


@dataclass(frozen=True)
class _Piece:
    """One component: its arrays (faces outward), signed volume and hull."""

    v: NDArray[np.float64]
    f: NDArray[np.int64]
    volume: float  # > 0 for an outward shell, < 0 for a cavity [m^3]
    hull: tuple[NDArray[np.float64], NDArray[np.int64], float] | None

    @property
    def spill(self) -> float:
        """Hull volume minus volume [m^3] (inf without a hull)."""
        return np.inf if self.hull is None else max(self.hull[2] - abs(self.volume), 0.0)


def decompose_components(
    v: NDArray[np.float64],
    f: NDArray[np.int64],
    coacd_params: dict[str, Any],
    volume: float,
    hull_tolerance: float,
    part_timeout_s: float | None,
    total_timeout_s: float | None,
) -> tuple[tuple[Part, ...], tuple[ComponentRecord, ...]]:
    """Parts and records of every component (see the module docstring). The "hull"
    components are those of smallest spill whose spills add up to at most
    `hull_tolerance` of `volume` (so many small islands cannot add much together)."""
    deadline = None if total_timeout_s is None else time.perf_counter() + total_timeout_s
    sign = 1.0 if _signed_volume(v, f) > 0 else -1.0
    pieces = []
    for face_ids in split_components(f):
        t = time.perf_counter()
        cv, cf = _submesh(v, f[face_ids])
        if sign < 0:
            cf = cf[:, ::-1]  # outward faces (CoACD expects them)
        pieces.append(
            (_Piece(cv, cf, _signed_volume(cv, cf), _hull(cv, cf)), time.perf_counter() - t)
        )
    as_hull = _hull_budget([p for p, _ in pieces], hull_tolerance * volume)
    parts: list[Part] = []
    records: list[ComponentRecord] = []
    for i, (piece, prep_s) in enumerate(pieces):
        t = time.perf_counter()
        comp_parts, record = _one_component(
            piece, i in as_hull, coacd_params, volume, part_timeout_s, deadline
        )
        parts.extend(comp_parts)
        seconds = prep_s + time.perf_counter() - t
        records.append(dataclasses.replace(record, seconds=seconds))
    return tuple(parts), tuple(records)


def _hull_budget(pieces: list[_Piece], budget: float) -> set[int]:
    """Indices of the non-convex outward pieces replaced by their hulls: the smallest
    spills first, while their sum stays within `budget` [m^3]."""
    candidates = [
        i
        for i, p in enumerate(pieces)
        if p.hull is not None and p.volume > 0 and p.volume < (1.0 - CONVEX_RTOL) * p.hull[2]
    ]
    chosen: set[int] = set()
    total = 0.0
    for i in sorted(candidates, key=lambda i: pieces[i].spill):
        if total + pieces[i].spill > budget:
            break
        chosen.add(i)
        total += pieces[i].spill
    return chosen


def _one_component(
    piece: _Piece,
    as_hull: bool,
    coacd_params: dict[str, Any],
    volume: float,
    part_timeout_s: float | None,
    deadline: float | None,
) -> tuple[list[Part], ComponentRecord]:
    cv, cf, signed, hull = piece.v, piece.f, piece.volume, piece.hull
    tiny = 1e-9 * float(np.linalg.norm(np.ptp(cv, axis=0))) ** 3
    hull_vol = float(hull[2]) if hull is not None else 0.0

    def record(method: str, reason: str, n: int, spill: bool) -> ComponentRecord:
        s = max(hull_vol - abs(signed), 0.0) if spill else None
        frac = s / abs(signed) if s is not None and signed else None
        return ComponentRecord(len(cf), method, reason, 0.0, n, abs(signed), hull_vol, s, frac)

    if hull is None or abs(signed) <= tiny:
        return [], record("skipped", "the component encloses no volume", 0, False)
    if signed < 0:
        return [], record(
            "skipped", "the component faces inward: a cavity inside another component", 0, False
        )
    hull_part = (hull[0], hull[1])
    if abs(signed) >= (1.0 - CONVEX_RTOL) * hull_vol:
        return [hull_part], record("convex", "the component is convex", 1, True)
    if as_hull:
        share = piece.spill / volume
        why = (
            f"its hull adds {share:.2%} of the object's volume (such hulls add at most"
            " the hull tolerance together)"
        )
        return [hull_part], record("hull", why, 1, True)
    outcome, reason = _coacd_isolated(cv, cf, coacd_params, part_timeout_s, deadline)
    if outcome:
        return list(outcome), record("coacd", reason, len(outcome), False)
    return [hull_part], record("hull_fallback", reason, 1, True)


def _coacd_isolated(
    cv: NDArray[np.float64],
    cf: NDArray[np.int64],
    coacd_params: dict[str, Any],
    part_timeout_s: float | None,
    deadline: float | None,
) -> tuple[tuple[Part, ...], str]:
    """CoACD's parts of one component in a child process (empty on failure) and why."""
    modes = [coacd_params["preprocess_mode"]]
    if modes[0] == "off":
        modes.append("on")  # remeshing avoids the crashes of "off" on bad topology
    failures: list[str] = []
    for mode in modes:
        limit, overall = part_timeout_s, False
        if deadline is not None:
            left = deadline - time.perf_counter()
            if left <= 0:
                failures.append("the decomposition's overall time limit was spent")
                break
            if limit is None or left < limit:
                limit, overall = left, True
        outcome = run_isolated(
            _coacd_child,
            cv,
            cf,
            {**coacd_params, "preprocess_mode": mode},
            timeout_s=limit,
            preload=("coacd",),
        )
        parts = _hull_parts(outcome.value) if outcome.ok else ()
        if parts:
            retried = f" (after {'; '.join(failures)})" if failures else ""
            return parts, f"CoACD with preprocess_mode {mode!r}{retried}"
        why = outcome.reason if not outcome.ok else "it returned no convex part with volume"
        if outcome.kind == "timeout" and overall:
            why += "; the rest of the decomposition's overall time limit"
        failures.append(f"CoACD with preprocess_mode {mode!r}: {why}")
        if outcome.kind == "timeout":
            break  # a slower remeshed run would time out too
    return (), "; ".join(failures)


def _coacd_child(
    v: NDArray[np.float64], f: NDArray[np.int64], params: dict[str, Any]
) -> list[tuple[NDArray[np.float64], NDArray[np.int64]]]:
    """Runs in the child process: CoACD's raw parts of one closed component."""
    import coacd

    coacd.set_log_level("error")
    raw = coacd.run_coacd(coacd.Mesh(v, f), **params)
    return [(np.asarray(pv, np.float64), np.asarray(pf, np.int64)) for pv, pf in raw]


def _hull_parts(raw: Any) -> tuple[Part, ...]:
    """The convex hull of each of CoACD's parts that has volume."""
    parts = []
    for pv, pf in raw or ():
        if len(pv) >= 4 and len(pf) >= 4:
            hull = _hull(np.asarray(pv, np.float64), np.asarray(pf, np.int64))
            if hull is not None and hull[2] > 0:
                parts.append((hull[0], hull[1]))
    return tuple(parts)


def _hull(
    v: NDArray[np.float64], f: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64], float] | None:
    """(vertices, faces, volume) of the convex hull, or None if it is flat (qhull)."""
    try:
        hull = trimesh.Trimesh(v, f, process=False).convex_hull
        vol = float(hull.volume)
    except Exception:  # qhull raises several types on flat input
        return None
    if not vol > 0:
        return None
    return np.asarray(hull.vertices, np.float64), np.asarray(hull.faces, np.int64), vol


def _submesh(
    v: NDArray[np.float64], f: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    used, inverse = np.unique(f, return_inverse=True)
    return v[used], inverse.reshape(f.shape).astype(np.int64)


def _signed_volume(v: NDArray[np.float64], f: NDArray[np.int64]) -> float:
    """Volume enclosed by the oriented triangles (positive for outward faces) [m^3]."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
