"""Runtime grasp synthesis on a new polygon (paper section 10, step 3).

(a) Sample all orientations ``theta_k = 2 pi k / N`` of the target; (b) at each,
for every contact compute its best value over the whole boundary curve -- the largest
independent contact region at the threshold ``Q_t`` (``"region_size"``) or the
largest contact quality (``"contact_quality"``, the inner expression of eq. 6) -- and
take the minimum over contacts; (c) maximize over orientations; (d) place each
contact at the centre of its largest region or at its point of maximum contact
quality. The target is never rotated: the prototype's facet normals are (docs/design.md
section 5), and all features are solved exactly (see :mod:`planner.planar.regions`).

Every result carries the guaranteed bound ``Q_min`` (eq. 6, from the core
:meth:`GeneralizedPrototype.lower_bound`) and the exact ``Q`` of the placed contacts
(from the hull, :func:`planner.quality.grasp_quality`), never assumed.

The search itself (the exact maximum over the orientation grid for region sizes, with
cells pruned by relaxed-threshold upper bounds; certified branch and bound for contact
quality; a batched zoom to polish the orientation) is in
:mod:`planner.planar.orientation_search`, and evaluates the objective through the
matrix-product kernels of :mod:`planner.planar.kernels`; connected regions across
convex vertices are in :mod:`planner.planar.connected`. The chosen contacts, their
regions and the reported sizes are recomputed with the per-feature closed forms of
:mod:`planner.planar.regions`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from planner.exceptions import InvalidInputError
from planner.planar.boundary import BoundaryCurve
from planner.planar.connected import boundary_sequence, merged_sizes, region_centre
from planner.planar.grasp_prototype import PlanarPrototype
from planner.planar.kernels import search_kernels
from planner.planar.orientation_search import (
    branch_and_bound,
    contact_lipschitz,
    grid_branch_and_bound,
    kernel_values,
    quality_scores,
    refine_orientation,
    region_pieces,
    stack_contacts,
)
from planner.planar.polygon import Polygon
from planner.planar.regions import facet_normals, rotated_normals
from planner.quality import grasp_quality
from planner.wrench import contact_wrenches

OBJECTIVES = ("region_size", "contact_quality")
PLACEMENTS = ("centre", "best")
#: Default orientation resolution ``N`` per objective. Region sizes: the maximum over a
#: grid of 1800 samples (0.2 degrees; measured on the test polygons, the exact Q of the
#: result moves by less than 5e-5 against 14400 samples), found exactly with pruning.
#: Contact quality: branch-and-bound cells down to a radius of at most pi / 7200
#: (128 * 4**3 cells: pi / 8192), so the certified gap ``K pi / N`` is below 1e-3.
DEFAULT_RESOLUTION = {"region_size": 1800, "contact_quality": 7200}


@dataclass(frozen=True, eq=False)
class PlanarGrasp:
    """A synthesized grasp of a target polygon.

    Attributes:
        polygon: Name of the target.
        status: ``"ok"``, or ``"no_region_at_threshold"`` when no orientation gives every
            contact a region at ``threshold``; the grasp then maximizes the min contact
            quality instead (``objective_value`` is that quality).
        objective: ``"region_size"`` or ``"contact_quality"``.
        placement: ``"centre"`` (region centres) or ``"best"`` (max contact quality).
        threshold: ``Q_t`` of the regions [wrench units], or ``None``.
        theta: Best orientation of the target in the prototype frame [rad], in [0, 2 pi).
        objective_value: Objective at ``theta``: a size [m] or a contact quality.
        kinds: ``"edge"`` or ``"vertex"`` per contact ``(c,)``.
        features: Edge index or polygon vertex index per contact ``(c,)``.
        params: Arc length along the edge [m] or normal angle [rad] per contact ``(c,)``.
        points: Contact points in the target's frame (unrotated) ``(c, 2)`` [m].
        normals: Outward contact normals in the target's frame ``(c, 2)``.
        wrenches: Contact wrenches in the prototype frame (target rotated) ``(c, 3)``.
        contact_qualities: ``cq_i`` of the placed contacts ``(c,)``.
        region_sizes: Equivalent length of each contact's largest region at
            ``threshold`` ``(c,)`` [m] (``None`` without a threshold).
        lower_bound: Guaranteed quality ``Q_min = min_i cq_i`` (eq. 6).
        quality: Exact ``Q`` of the placed contacts (hull, eqs. 3-4).
        resolution: Number of orientation samples ``N``.
        optimality_gap: Upper bound on how much any orientation could improve the
            contact-quality objective (Lipschitz certificate of the branch and bound);
            ``None`` for sizes.
        profile: Objective at the orientations ``profile_thetas``: the top-level cells
            of the search (every ``N``-th of the full grid with ``search="grid"``).
        profile_thetas: Orientations of ``profile`` [rad].
        time_s: Wall time of the synthesis [s].
    """

    polygon: str
    status: str
    objective: str
    placement: str
    threshold: float | None
    theta: float
    objective_value: float
    kinds: tuple[str, ...]
    features: tuple[int, ...]
    params: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    contact_qualities: NDArray[np.float64]
    region_sizes: NDArray[np.float64] | None
    lower_bound: float
    quality: float
    resolution: int
    optimality_gap: float | None
    profile: NDArray[np.float64]
    profile_thetas: NDArray[np.float64]
    time_s: float


def synthesize(
    prototype: PlanarPrototype,
    target: Polygon,
    *,
    objective: str = "region_size",
    fraction: float = 0.25,
    placement: str | None = None,
    resolution: int | None = None,
    vertex_contacts: bool = True,
    refine: bool = True,
    search: str = "branch_and_bound",
    chunk: int = 2048,
) -> PlanarGrasp:
    """Find the best grasp of ``target`` from the generalized ``prototype`` (section 10).

    Args:
        prototype: The generalized planar prototype (frictionless).
        target: The new polygon.
        objective: ``"region_size"`` (max-min region size at ``fraction * Q_proto``) or
            ``"contact_quality"`` (max-min contact quality).
        fraction: Region threshold as a fraction of ``Q_proto`` (> 0); also used for
            the reported region sizes of the contact-quality objective.
        placement: ``"centre"`` or ``"best"``; default: centres for region size, best
            points for contact quality.
        resolution: Orientation resolution ``N`` over the full circle (``None``: the
            objective's :data:`DEFAULT_RESOLUTION`).
        vertex_contacts: Allow line-vertex contacts at convex vertices.
        refine: Polish the best sampled orientation by a batched zoom within one
            sample step on either side (3 rounds for contact quality, 2 for sizes).
        search: ``"branch_and_bound"`` (pruning: certified cells for contact quality;
            for region sizes the exact maximum over the ``N``-grid, with cells dropped by
            upper bounds) or ``"grid"`` (evaluate all ``N`` orientations).
        chunk: Orientation-contact pairs evaluated per batch (memory bound).
    """
    start = time.perf_counter()
    place = _checked(objective, placement, fraction, search, resolution)
    ggp = prototype.ggp
    curve = prototype.curve_of(target)
    q_t = fraction * ggp.quality
    stacked = stack_contacts([facet_normals(ggp, i) for i in range(ggp.n_contacts)])
    seq = boundary_sequence(curve, vertex_contacts)
    k_i = contact_lipschitz(stacked)
    kernels = search_kernels(stacked, curve, seq, vertex_contacts)

    found = _best_orientation(kernels, q_t, k_i, objective, resolution, search, refine, chunk)
    if found.status != "ok":
        place = "best"  # no region at Q_t: the best points of contact quality
    theta = found.theta
    kinds, features, params, sizes = _contacts_at(
        stacked, curve, theta, q_t, seq, vertex_contacts, place
    )
    grasp = _place(prototype, stacked, curve, theta, kinds, features, np.asarray(params))
    return PlanarGrasp(
        polygon=target.name,
        status=found.status,
        objective=objective,
        placement=place,
        threshold=q_t,
        theta=theta,
        objective_value=found.value,
        kinds=tuple(kinds),
        features=tuple(features),
        region_sizes=np.asarray(sizes),
        resolution=found.resolution,
        optimality_gap=found.gap,
        profile=found.profile,
        profile_thetas=found.profile_thetas,
        time_s=time.perf_counter() - start,
        **grasp._asdict(),
    )


class _Orientation(NamedTuple):
    """The orientation search's outcome (see `PlanarGrasp` for the fields)."""

    status: str
    theta: float
    value: float
    profile: NDArray[np.float64]
    profile_thetas: NDArray[np.float64]
    gap: float | None
    resolution: int


def _best_orientation(
    kernels: Any,
    q_t: float,
    k_i: NDArray[np.float64],
    objective: str,
    resolution: int | None,
    search: str,
    refine: bool,
    chunk: int,
) -> _Orientation:
    """Maximize the objective over orientations: the region-size grid search (falling
    back to contact quality when no orientation gives every contact a region at `q_t`)
    or contact quality's branch and bound, then the refinement zoom."""

    def values_at(
        thetas: NDArray[np.float64], use: str, relax: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        return kernel_values(kernels, use, q_t, thetas, chunk, relax)

    def profile_at(thetas: NDArray[np.float64], use: str) -> NDArray[np.float64]:
        return values_at(thetas, use).min(axis=1)

    status, use = "ok", objective
    gap: float | None = None
    if objective == "region_size":
        n = resolution or DEFAULT_RESOLUTION["region_size"]
        theta, value, profile, profile_thetas = _search_region_size(
            values_at, profile_at, k_i, n, search
        )
        if not np.isfinite(value):
            # no orientation gives every contact a region at Q_t: use contact quality
            status, use = "no_region_at_threshold", "contact_quality"
    if use == "contact_quality":
        n = resolution or DEFAULT_RESOLUTION["contact_quality"]
        profile_thetas, profile, theta, value, radius = branch_and_bound(
            lambda t: values_at(t, "contact_quality"),
            n,
            k_i,
            coarse=128 if search == "branch_and_bound" else n,
        )
        gap = float(np.max(k_i)) * radius
    if refine:
        # contact quality: 3 rounds (2e-7 rad, for the self-test's Q to 1e-6); region
        # sizes: 2 rounds (3e-5 rad; the third moved Q by at most 6e-6 on the test set)
        theta, value = refine_orientation(
            lambda t: profile_at(t, use),
            theta,
            value,
            2.0 * np.pi / n,
            rounds=3 if use == "contact_quality" else 2,
        )
    return _Orientation(status, theta, value, profile, profile_thetas, gap, int(n))


def _checked(
    objective: str, placement: str | None, fraction: float, search: str, resolution: int | None
) -> str:
    """Validate :func:`synthesize`'s options; returns the placement to use."""
    if objective not in OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    place = placement or ("centre" if objective == "region_size" else "best")
    if place not in PLACEMENTS:
        raise InvalidInputError(f"placement must be one of {PLACEMENTS}, got {placement!r}")
    if not (np.isfinite(fraction) and fraction > 0):
        raise InvalidInputError(f"fraction must be > 0, got {fraction}")
    if search not in ("branch_and_bound", "grid"):
        raise InvalidInputError(f"search must be 'branch_and_bound' or 'grid', got {search!r}")
    if resolution is not None and (int(resolution) != resolution or resolution < 4):
        raise InvalidInputError(f"resolution must be an integer >= 4, got {resolution}")
    return place


def _search_region_size(
    values_at: Callable[..., NDArray[np.float64]],
    profile_at: Callable[[NDArray[np.float64], str], NDArray[np.float64]],
    k_i: NDArray[np.float64],
    n: int,
    search: str,
) -> tuple[float, float, NDArray[np.float64], NDArray[np.float64]]:
    """``(theta, value, profile, profile_thetas)`` of the max-min region size over the
    ``n``-grid: every orientation (``search == "grid"``) or branch and bound."""
    step = 2.0 * np.pi / n

    def bounded_sizes(k: NDArray[np.int64], h: NDArray[np.int64]) -> NDArray[np.float64]:
        # sizes at threshold q_t - K_i h step bound every grid point within h steps
        relax = (h * step)[:, None] * k_i[None, :]
        return values_at(k.astype(np.float64) * step, "region_size", relax).min(axis=1)

    if search == "grid":
        profile_thetas = step * np.arange(n, dtype=np.float64)
        profile = profile_at(profile_thetas, "region_size")
        best = int(np.argmax(profile))
        return float(profile_thetas[best]), float(profile[best]), profile, profile_thetas
    top, profile, best, value = grid_branch_and_bound(bounded_sizes, n)
    return float(best * step), value, profile, top.astype(np.float64) * step


def _contacts_at(
    stacked: NDArray[np.float64],
    curve: BoundaryCurve,
    theta: float,
    q_t: float,
    seq: Any,
    vertex_contacts: bool,
    place: str,
) -> tuple[list[str], list[int], list[float], list[float]]:
    """Each contact's kind, feature, parameter and region size at orientation
    ``theta``: at its region's centre (``place == "centre"``) or its best point."""
    kinds: list[str] = []
    features: list[int] = []
    params: list[float] = []
    sizes: list[float] = []
    c, g, _ = stacked.shape
    mt = rotated_normals(stacked.reshape(c * g, 3), [theta]).reshape(c, g, 3)  # row = contact
    all_size, all_joins, all_low, all_full = region_pieces(mt, curve, q_t, seq, vertex_contacts)
    if place == "best":
        _, best_k, best_p = quality_scores(mt, curve, vertex_contacts)
    totals = merged_sizes(all_size, all_joins, all_full)
    for i in range(c):
        row = slice(i, i + 1)
        pos, centre = -1, 0.0
        if place == "centre" and all_full[i].any():
            pos, centre, _ = region_centre(
                all_size[row], all_joins[row], all_low[row], all_full[row], seq, curve
            )
        sizes.append(float(totals[i]) if np.isfinite(totals[i]) else 0.0)
        if place == "best":
            flat, param = int(best_k[i]), float(best_p[i])
            is_edge = flat < curve.n_edges
            index = flat if is_edge else flat - curve.n_edges
        else:
            is_edge = bool(seq.kinds[pos] == 0)
            index, param = int(seq.index[pos]), centre
        kinds.append("edge" if is_edge else "vertex")
        features.append(index if is_edge else int(curve.vertex_index[index]))
        params.append(param)
    return kinds, features, params, sizes


def rotation(theta: float) -> NDArray[np.float64]:
    """2-D rotation matrix by ``theta`` [rad]."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


class _Placed(NamedTuple):
    params: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    wrenches: NDArray[np.float64]
    contact_qualities: NDArray[np.float64]
    lower_bound: float
    quality: float


def _place(
    prototype: PlanarPrototype,
    stacked: NDArray[np.float64],
    curve: BoundaryCurve,
    theta: float,
    kinds: list[str],
    features: list[int],
    params: NDArray[np.float64],
) -> _Placed:
    """Contacts from features and parameters; bound and exact Q with the core."""
    points, normals = [], []
    poly = curve.polygon
    for kind, feat, p in zip(kinds, features, params, strict=True):
        if kind == "edge":
            points.append(curve.edge_points(feat, p))
            normals.append(curve.edge_normal[feat])
        else:
            points.append(poly.vertices[feat])
            normals.append(curve.vertex_normals(p))
    pts, nrm = np.asarray(points), np.asarray(normals)
    r = rotation(theta)
    w = contact_wrenches(pts @ r.T, nrm @ r.T, torque_scale=prototype.torque_scale)
    ggp = prototype.ggp
    # eq. 6 per contact, cq_i = min_{j in G_i} m_j.w_i, as one product with the (padded)
    # scaled normals of G_i; the bound itself comes from the core
    cq = np.min(np.matmul(stacked, w[:, 0, :, None])[..., 0], axis=1)
    return _Placed(
        params=params,
        points=pts,
        normals=nrm,
        wrenches=w[:, 0, :],
        contact_qualities=cq,
        lower_bound=float(ggp.lower_bound(w)),
        quality=grasp_quality(w, ggp.task),
    )
