"""Repair to a solid: any cleaned triangle surface -> a closed, outward solid, or a reason.

The planner needs a solid: its mass and centre of mass, the squeeze test's
decomposition. Scans and CAD exports are often open, non-manifold or inconsistently
wound. :func:`make_solid` runs, in order, recording each step that changes something:

1. non-manifold edges: each sheet through them gets its own vertices
   (:func:`planner.mesh.topology.split_nonmanifold`);
2. winding made consistent; holes of at most ``MAX_HOLE_EDGES`` edges filled, then any
   remaining boundary loop, by a fan around its centroid;
3. every part oriented outward; closed parts that enclose no volume are dropped;
4. a closed solid over the face budget: quadric simplification
   (:mod:`planner.mesh.simplify`), or manifold3d's if the quadric one leaves it open;
   a quadric result more than 2% of the diagonal off the input goes to step 5;
5. if the surface is still not closed (holes meeting at a vertex, non-orientable
   sheets, self-overlaps left open): the watertight remesh of
   :mod:`planner.mesh.remesh` at ``REMESH_CELLS`` cells along the largest extent, then
   simplified to the budget by manifold3d (which keeps it closed, unlike the quadric
   simplifier on a remesh's thin parts), at a tolerance of a quarter pitch or more.

The Hausdorff distance between the input surface and the solid is estimated
(:mod:`planner.mesh.distance`) whenever the surface changed. A flat surface (one
triangle, a planar sheet) encloses no volume and cannot be made a solid: that is a
:class:`planner.exceptions.MeshError`, as is a remesh that is not closed.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from planner.budget import check as budget_check
from planner.exceptions import MeshError
from planner.mesh import topology
from planner.mesh.distance import hausdorff
from planner.mesh.object_mesh import SolidRepair
from planner.mesh.remesh import REMESH_CELLS, voxel_remesh
from planner.mesh.simplify import simplify, simplify_closed

MAX_HOLE_EDGES = 32
"""Holes of at most this many edges are "small" (filled first, also without ``solid``)."""
_FLAT_REL = 1e-6  # thickness (smallest principal extent) / diagonal below which it is flat
_REMESH_TOL = 0.25  # [pitches] first tolerance of the remesh's simplification
_SOLID_TOL = 1e-3  # [diagonals] first tolerance of manifold3d's simplification of a solid
_KEEP_REL = 0.02  # [diagonals] a quadric result farther than this from the input is remeshed
_EMPTY_REL = 1e-9  # |part volume| / diagonal^3 below which a closed part is empty


class RepairLog(Protocol):
    """Where the steps go (``planner.mesh.repair``'s log)."""

    def repair(self, message: str) -> None: ...

    def warn(self, message: str) -> None: ...


def fill_holes(
    v: NDArray[np.float64], f: NDArray[np.int64], max_edges: int | None, log: RepairLog
) -> tuple[NDArray[np.float64], NDArray[np.int64], int]:
    """Fill boundary loops of at most ``max_edges`` edges (``None``: any), logging the count."""
    limit = MAX_HOLE_EDGES if max_edges is None else max_edges
    v, f, n = topology.fill_holes(v, f, len(f) + 3 if max_edges is None else limit)
    if n and max_edges is None:
        log.repair(f"filled {n} hole(s) of more than {MAX_HOLE_EDGES} edges (fan to the centroid)")
    elif n:
        log.repair(f"filled {n} small hole(s) of at most {limit} edges")
    return v, f, n


def fix_winding(f: NDArray[np.int64], log: RepairLog) -> NDArray[np.int64]:
    """Consistent winding across 2-face edges, logging the faces flipped."""
    fixed, n_flipped = topology.fix_winding(f)
    if n_flipped:
        log.repair(f"made the winding consistent (flipped {n_flipped} faces)")
    return fixed


def orient_outward(
    v: NDArray[np.float64], f: NDArray[np.int64], log: RepairLog
) -> NDArray[np.int64]:
    """Invert the parts with negative volume, logging them."""
    f, n_inverted, n_parts = topology.orient_outward(v, f)
    if n_inverted and n_parts == 1:
        log.repair("inverted all faces: the normals pointed inward (negative volume)")
    elif n_inverted:
        log.repair(
            f"inverted {n_inverted} of {n_parts} parts whose normals pointed inward "
            "(negative volume)"
        )
    return f


def thickness(v: NDArray[np.float64]) -> float:
    """Extent [m] of the points ``(V, 3)`` along their smallest principal axis."""
    c = v - v.mean(axis=0)
    _, _, vt = np.linalg.svd(c[:: max(1, len(c) // 100_000)], full_matrices=False)
    return float(np.ptp(c @ vt[-1]))


def _no_volume(label: str, why: str) -> MeshError:
    return MeshError(
        f"{label}: the surface encloses no volume ({why}): no solid can be made for its "
        "mass and the squeeze test"
    )


def _drop_empty_parts(
    v: NDArray[np.float64], f: NDArray[np.int64], label: str, log: RepairLog
) -> NDArray[np.int64]:
    """Drop closed parts whose volume is (near) zero; an error if that is all of them."""
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    face_part, vol = topology.part_volumes(v, f)
    has_faces = np.bincount(face_part, minlength=len(vol)) > 0
    empty = (np.abs(vol) <= _EMPTY_REL * diag**3) & has_faces
    if not np.any(has_faces & ~empty):
        raise _no_volume(label, "every closed part is flat")
    if np.any(empty):
        log.repair(f"dropped {int(np.count_nonzero(empty))} closed part(s) with no volume")
        f = f[~empty[face_part]]
    return f


def _simplify(
    v: NDArray[np.float64], f: NDArray[np.int64], budget: int, log: RepairLog
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    n0 = len(f)
    v, f, fins = simplify(v, f, budget)
    extra = f" ({fins} fin faces removed)" if fins else ""
    log.repair(f"simplified {n0} -> {len(f)} faces (quadric, face budget {budget}){extra}")
    return v, f


def _remesh(
    v: NDArray[np.float64], f: NDArray[np.int64], cells: int, face_budget: int | None,
    label: str, log: RepairLog,
) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:  # fmt: skip
    """Step 5: the watertight remesh, simplified to the budget; an error if not closed."""
    problems = topology.edge_report(f)
    v, f, pitch = voxel_remesh(v, f, cells, closed=problems == (0, 0, 0))
    why = (
        "closed but not simplifiable faithfully"
        if problems == (0, 0, 0)
        else f"not closed after hole filling ({problems[0]} boundary, {problems[1]} "
        f"non-manifold, {problems[2]} misoriented edges)"
    )
    log.repair(
        f"{why}: watertight remesh at {pitch * 1e3:.3g} mm ({cells} cells along the "
        f"largest extent), {len(f)} faces"
    )
    if face_budget is not None and len(f) > face_budget:
        budget_check("load")
        v, f = _simplify_closed(v, f, face_budget, pitch, label, log)
    f = orient_outward(v, f, log)
    if not topology.is_closed(f):
        b, nm, mis = topology.edge_report(f)
        raise MeshError(
            f"{label}: no solid can be made: the watertight remesh at {pitch * 1e3:.3g} mm "
            f"still has {b} boundary, {nm} non-manifold and {mis} misoriented edges"
        )
    return v, _drop_empty_parts(v, f, label, log), pitch


def _simplify_solid(
    v: NDArray[np.float64], f: NDArray[np.int64], budget: int, label: str, log: RepairLog
) -> tuple[NDArray[np.float64], NDArray[np.int64], bool]:
    """Simplify a closed solid over the budget: quadric (fast-simplification) first; if
    that leaves it open, manifold3d's collapses from the closed input; if it moves the
    surface by over ``_KEEP_REL`` diagonals (a noisy scan's handle can be swallowed),
    the closed input is returned as not closed: the caller remeshes it. Returns the
    result and whether it is closed."""
    vs, fs = _simplify(v, f, budget, log)
    budget_check("load")
    vs, fs, _, closed = _close(vs, fs, label, log)
    diag = float(np.linalg.norm(np.ptp(v, axis=0)))
    if closed and hausdorff(v, f, vs, fs).a_to_b <= _KEEP_REL * diag:
        return vs, fs, True
    if closed:  # quadric collapses can swallow a part (a handle) of a noisy scan
        log.repair(
            f"the quadric result lies over {_KEEP_REL:g} diagonals off the input in places: "
            "the input is remeshed instead"
        )
        return v, f, False
    done = simplify_closed(v, f, budget, _SOLID_TOL * diag)
    if done is None:
        return vs, fs, False
    vm, fm, tol = done
    log.repair(
        f"the quadric result was not closed: simplified {len(f)} -> {len(fm)} faces with "
        f"manifold3d instead (tolerance {tol * 1e3:.3g} mm)"
    )
    return vm, orient_outward(vm, fm, log), topology.is_closed(fm)


def _simplify_closed(
    v: NDArray[np.float64], f: NDArray[np.int64], budget: int, pitch: float, label: str,
    log: RepairLog,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:  # fmt: skip
    """Simplify the closed remesh to ``budget`` faces, keeping it closed (quadric
    collapses pinch its thin parts into non-manifold edges: manifold3d's never do)."""
    done = simplify_closed(v, f, budget, _REMESH_TOL * pitch)
    if done is None:
        log.warn(f"kept the remesh's {len(f)} faces: manifold3d did not accept it to simplify")
        return v, f
    vs, fs, tol = done
    log.repair(
        f"simplified the remesh {len(f)} -> {len(fs)} faces (manifold3d, tolerance "
        f"{tol * 1e3:.3g} mm; face budget {budget})"
    )
    if len(fs) > budget:  # manifold3d stops at its tolerance: the quadric one, if closed
        budget_check("load")
        vq, fq, fins = simplify(vs, fs, budget)
        vq, fq, _, closed = _close(vq, fq, label, _Quiet())
        if closed:
            log.repair(f"then {len(fs)} -> {len(fq)} faces (quadric; {fins} fin faces removed)")
            return vq, fq
    return vs, fs


class _Quiet:
    """A log that keeps nothing (a trial whose steps are reported as one)."""

    def repair(self, message: str) -> None:
        pass

    def warn(self, message: str) -> None:
        pass


def _close(
    v: NDArray[np.float64], f: NDArray[np.int64], label: str, log: RepairLog
) -> tuple[NDArray[np.float64], NDArray[np.int64], int, bool]:
    """Steps 1-3: split non-manifold edges, winding, holes, orientation, empty parts.
    Returns the vertices, faces, holes filled and whether the result is closed (each
    step runs only if the edge counts call for it: a large closed mesh costs little)."""
    n_boundary, n_nonmanifold, n_misoriented = topology.edge_report(f)
    if n_nonmanifold:
        v, f, added = topology.split_nonmanifold(v, f)
        if added:
            log.repair(f"split the sheets meeting at non-manifold edges ({added} vertices added)")
    if n_misoriented or n_nonmanifold:
        f = fix_winding(f, log)
    n_small = n_large = 0
    open_surface = (v, f)  # before any hole is filled: what a remesh starts from
    if n_boundary or n_nonmanifold:
        v, f, n_small = fill_holes(v, f, MAX_HOLE_EDGES, log)
        if topology.edge_report(f)[0]:
            v, f, n_large = fill_holes(v, f, None, log)
    f = orient_outward(v, f, log)
    closed = topology.is_closed(f) if (n_boundary or n_nonmanifold or n_misoriented) else True
    if closed:
        return v, _drop_empty_parts(v, f, label, log), n_small + n_large, True
    # Not closed: the remesh starts from the surface without the fans, whose caps across
    # loops that wind through the mesh (holes meeting at vertices) may be far off it.
    v, f = open_surface
    return v, topology.orient_outward(v, f)[0], 0, False


def make_solid(
    v: NDArray[np.float64],
    f: NDArray[np.int64],
    *,
    label: str,
    log: RepairLog,
    face_budget: int | None,
    cells: int = REMESH_CELLS,
) -> tuple[NDArray[np.float64], NDArray[np.int64], SolidRepair]:
    """A closed, outward solid from a cleaned surface ``(v, f)`` [m] (module docstring).

    Returns the solid's vertices and faces (unreferenced vertices removed) and the record.

    Raises:
        MeshError: the surface is flat (no volume), or the remesh is not closed.
    """
    v_in, f_in = v, f
    steps_before = len(getattr(log, "repairs", []))
    v, f, filled, closed = _close(v, f, label, log)
    budget_check("load")
    remeshed, pitch = False, None
    over = face_budget is not None and len(f) > face_budget
    simplified = over
    if over and closed:
        assert face_budget is not None
        v, f, closed = _simplify_solid(v, f, face_budget, label, log)
    if not closed:
        if thickness(v) <= _FLAT_REL * float(np.linalg.norm(np.ptp(v, axis=0))):
            raise _no_volume(label, "it is flat")
        budget_check("load")
        v, f, pitch = _remesh(v, f, cells, face_budget, label, log)
        remeshed = True
    budget_check("load")
    v, f = _compact(v, f)
    changed = simplified or remeshed or filled > 0
    h = hausdorff(v_in, f_in, v, f) if changed else None
    record = SolidRepair(
        input_faces=len(f_in),
        faces=len(f),
        simplified=simplified,
        face_budget=face_budget,
        holes_filled=filled,
        remeshed=remeshed,
        remesh_pitch_m=pitch,
        hausdorff_m=0.0 if h is None else h.distance,
        input_to_solid_m=0.0 if h is None else h.a_to_b,
        solid_to_input_m=0.0 if h is None else h.b_to_a,
        steps=tuple(getattr(log, "repairs", [])[steps_before:]),
    )
    return v, f, record


def _compact(
    v: NDArray[np.float64], f: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    index = np.cumsum(used) - 1
    return v[used], index[f]
