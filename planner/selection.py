"""Selection of the hand prototype by the GGP bound (paper Sec. 10-11).

The generalized prototype's bound is cheap to evaluate: for each library prototype, the
best bound over the target's orientations on a shared coarse grid (no branch and bound,
a short continuous refinement of the best cells), over a shared subsample of the
target's candidate contacts (`RANK_ROWS`, spread over the surface and its normals),
says how well that prototype can fit this object before any hand is placed. The
subsample's bound never exceeds the full candidates' at the same orientation (a max
over fewer candidates), so the ranking is conservative. `rank_prototypes` orders the
library by it; the planner then places the hand with the best-ranked prototypes
first. A prototype whose best bound is <= 0 has no region at any threshold t > 0
(`planner.hand.placement.linkwise`): it is never planned with.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from planner.boundary import BoundarySurface, boundary_surface
from planner.exceptions import InvalidInputError
from planner.grasp_prototype import DATA_DIR, GraspPrototype, load_prototype
from planner.mesh import ObjectMesh
from planner.search import SearchResult, _candidate, search_orientations
from planner.synthesis import ContactSynthesis, contacts_at
from planner.wrench import FrictionLike

#: Search options of the ranking (the fine search of the chosen prototype is the plan's).
RANK_OPTIONS = {"top_k": 6, "bnb_budget": 0, "refine_iterations": 60, "refine_pool": 2}
#: Candidate rows of the ranking's subsample, about.
RANK_ROWS = 400


@dataclass(frozen=True)
class Ranked:
    """One library prototype's rank on the target.

    Attributes:
        name: The prototype's name.
        bound: Best GGP bound over the coarse grid's orientations (quality units).
        prototype_quality: Its Q_proto.
        search_s: Seconds of its coarse search.
        orientation_wxyz: (4,) the orientation of that bound.
        result: The coarse search (its top orientations, best first).
    """

    name: str
    bound: float
    prototype_quality: float
    search_s: float
    orientation_wxyz: NDArray[np.float64]
    result: SearchResult = dataclasses.field(repr=False, compare=False, default=None)  # type: ignore[assignment]


def is_hand_prototype(proto: GraspPrototype) -> bool:
    """Whether a prototype has hand links and a hand pose (can be placed)."""
    return bool(proto.links) and isinstance(proto.extra.get("hand"), dict)


def library(folder: Path = DATA_DIR) -> list[tuple[Path, GraspPrototype]]:
    """The hand prototypes of the library folder with their files, by file name.

    Raises:
        InvalidInputError: A malformed prototype file (the message names it).
    """
    out = []
    for path in sorted(folder.glob("*.json")):
        try:
            proto = load_prototype(path)
        except InvalidInputError as exc:
            raise InvalidInputError(f"library prototype {path}: {exc}") from None
        if is_hand_prototype(proto):
            out.append((path, proto))
    if not out:
        raise InvalidInputError(f"no hand prototype in the library {folder}")
    return out


def spread_rows(surface: BoundarySurface, n: int) -> NDArray[np.intp]:
    """About `n` rows of `surface` spread over its points and normals (deterministic):
    one row per cell of a grid on (point / h, normal / 0.5), h grown until <= 1.2 n."""
    pts, nrm = surface.points, surface.normals
    if len(surface) <= n:
        return np.arange(len(surface))
    extent = float(np.max(pts.max(axis=0) - pts.min(axis=0)))
    h = extent / np.cbrt(n)
    for _ in range(40):
        keys = np.column_stack([np.floor(pts / h), np.floor(nrm / 0.5)]).astype(np.int64)
        _, first = np.unique(keys, axis=0, return_index=True)
        if first.size <= 1.2 * n:
            break
        h *= 1.15
    return np.sort(first)


def subsample(surface: BoundarySurface, rows: NDArray[np.intp]) -> BoundarySurface:
    """The candidate rows `rows` of `surface` (faces first, as in the full surface)."""
    return dataclasses.replace(
        surface,
        points=surface.points[rows],
        normals=surface.normals[rows],
        kind=surface.kind[rows],
        feature=surface.feature[rows],
        wrenches=surface.wrenches[rows],
        slack=surface.slack[rows],
    )


def rank_prototypes(
    mesh: ObjectMesh,
    prototypes: list[GraspPrototype],
    covering_deg: float,
    frictions: list[FrictionLike] | None = None,
    method: str = "auto",
) -> list[Ranked]:
    """Each prototype's best bound on `mesh`, best first; `frictions` are the contact
    models of the target's candidates per prototype (None: each prototype's own);
    `method` is the search's evaluation (:func:`planner.search.search_orientations`:
    every method gives the same bounds)."""
    ranked = []
    models = frictions if frictions is not None else [p.friction for p in prototypes]
    rows: NDArray[np.intp] | None = None
    for proto, fr in zip(prototypes, models, strict=True):
        t = time.perf_counter()
        ggp = proto.generalize()
        surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=fr)
        if rows is None:
            rows = spread_rows(surface, RANK_ROWS)
        result = search_orientations(
            ggp, subsample(surface, rows), mesh.face_areas, covering_deg=covering_deg,
            method=method, **RANK_OPTIONS,
        )  # fmt: skip
        ranked.append(
            Ranked(
                proto.name,
                float(result.best.objective),
                float(ggp.quality),
                time.perf_counter() - t,
                result.best.quaternion.copy(),
                result,
            )  # fmt: skip
        )
    return sorted(ranked, key=lambda r: -r.bound)


def synthesis_of(
    mesh: ObjectMesh, proto: GraspPrototype, friction: FrictionLike, ranked: Ranked
) -> ContactSynthesis:
    """The ranking's orientations as a `ContactSynthesis` on the FULL candidate surface
    (each orientation's bound recomputed there, >= the subsample's), best bound first:
    the placement's input, without a second search."""
    t = time.perf_counter()
    ggp = proto.generalize()
    surface = boundary_surface(mesh, torque_scale=proto.torque_scale, friction=friction)
    grasps = [
        contacts_at(ggp, surface, _candidate(ggp, surface, c.rotation, c.area))
        for c in ranked.result.top
    ]
    grasps.sort(key=lambda g: -g.lower_bound)
    timings = {"rank": ranked.search_s, "contacts": time.perf_counter() - t}
    return ContactSynthesis(tuple(grasps), ranked.result.certificate, surface, ggp.quality, timings)
