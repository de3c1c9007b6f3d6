"""Runtime contact synthesis on a 3-D object (paper sections 10-11).

``synthesize_contacts`` runs the pipeline of design section 1 up to the contacts:
the target's boundary surface, the orientation search, and for each of the top-k
orientations the contacts placed at the best candidates, with both the guaranteed
bound (eq. 6) and the exact quality of the chosen contacts (recomputed with the hull,
never assumed).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner.boundary import KIND_NAMES, BoundarySurface, boundary_surface
from planner.generalized_prototype import GeneralizedPrototype
from planner.grasp_prototype import GraspPrototype
from planner.mesh import ObjectMesh
from planner.quality import grasp_quality
from planner.search import Certificate, OrientationCandidate, search_orientations
from planner.wrench import FrictionLike, rotation_block


@dataclass(frozen=True, eq=False)
class ContactGrasp:
    """Contacts on the target at one orientation.

    Attributes:
        orientation: The orientation and its objective values.
        points: ``(c, 3)`` contact points [m] in the object frame (origin at its COM).
        normals: ``(c, 3)`` outward normals there.
        kinds: ``(c,)`` "face", "edge" or "vertex".
        features: ``(c,)`` face, sharp-edge or sharp-vertex id.
        wrenches: ``(c, k, 6)`` the contacts' wrenches in the prototype frame.
        lower_bound: Guaranteed quality ``Q_min`` (eq. 6).
        quality: Exact grasp quality ``Q`` of these contacts (eqs. 3-4).
    """

    orientation: OrientationCandidate
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    kinds: tuple[str, ...]
    features: NDArray[np.int64]
    wrenches: NDArray[np.float64]
    lower_bound: float
    quality: float


@dataclass(frozen=True, eq=False)
class ContactSynthesis:
    """The result of :func:`synthesize_contacts`.

    Attributes:
        grasps: One grasp per top-k orientation, best first.
        certificate: Optimality certificate of the orientation search.
        surface: The candidate contacts used (for regions and the hand stage).
        prototype_quality: ``Q_proto``.
        timings_s: Seconds per phase.
    """

    grasps: tuple[ContactGrasp, ...]
    certificate: Certificate
    surface: BoundarySurface
    prototype_quality: float
    timings_s: dict[str, float]

    @property
    def best(self) -> ContactGrasp:
        return self.grasps[0]


def contacts_at(
    ggp: GeneralizedPrototype, surface: BoundarySurface, cand: OrientationCandidate
) -> ContactGrasp:
    """Place the contacts of ``cand`` and compute their bound and exact quality."""
    rows = cand.rows
    w = surface.wrenches[rows] @ rotation_block(cand.rotation).T
    return ContactGrasp(
        orientation=cand,
        points=surface.points[rows],
        normals=surface.normals[rows],
        kinds=tuple(KIND_NAMES[k] for k in surface.kind[rows]),
        features=surface.feature[rows],
        wrenches=w,
        lower_bound=ggp.lower_bound(w),
        quality=grasp_quality(w, ggp.task),
    )


def face_spacing_for(mesh: ObjectMesh, samples: int) -> float | None:
    """The face-sample slack [m] that gives a mesh of few faces about ``samples`` face
    candidates (None: it has ``samples`` faces or more, one sample per face is kept).

    A face's candidate is its centroid (or those of ``k^2`` sub-triangles, ``k`` =
    ceil(its circumradius / slack)); on a 12-triangle box the 12 centroids leave no
    candidate near the edges and corners where contacts balance, and every bound of a
    fingertip prototype is below 0. ``sum_f (r_f / s)^2 = samples`` gives ``s``.
    """
    if mesh.n_faces >= samples:
        return None
    tri = mesh.vertices[mesh.faces]
    radius = np.linalg.norm(tri - tri.mean(axis=1, keepdims=True), axis=2).max(axis=1)
    return float(np.sqrt(np.sum(radius**2) / samples))


def synthesize_contacts(
    mesh: ObjectMesh,
    prototype: GraspPrototype | GeneralizedPrototype,
    *,
    torque_scale: float | None = None,
    friction: FrictionLike = None,
    objective: str = "quality",
    threshold_fraction: float = 0.25,
    covering_deg: float = 10.0,
    top_k: int = 5,
    face_spacing: float | None = None,
    **search_options: Any,
) -> ContactSynthesis:
    """Best contacts on ``mesh`` for a prototype (paper Sec. 10 step 3, Sec. 11).

    Args:
        mesh: The target object.
        prototype: A :class:`GraspPrototype` (generalized here) or a ready GGP; with a
            bare GGP, ``torque_scale`` (the prototype's ``lam``) is required.
        torque_scale: Overrides the prototype's ``lam``.
        friction: Contact model of the new contacts.
        objective: ``"quality"`` or ``"area"`` (see :func:`search_orientations`).
        threshold_fraction: Area-objective threshold as a fraction of ``Q_proto``.
        covering_deg: Grid covering radius of the orientation search [deg].
        top_k: Distinct orientations to return.
        face_spacing: Largest face-sample slack [m] (``None``: one sample per face).
        search_options: Passed to :func:`planner.search.search_orientations`
            (``bnb_budget``, ``refine_iterations``, ``refine_pool``, ``method``).
    """
    t0 = time.perf_counter()
    if isinstance(prototype, GraspPrototype):
        ggp = prototype.generalize()
        lam = prototype.torque_scale if torque_scale is None else torque_scale
    else:
        ggp = prototype
        if torque_scale is None:
            from planner.exceptions import InvalidInputError

            raise InvalidInputError("torque_scale (the prototype's lam) is required with a GGP")
        lam = torque_scale
    surface = boundary_surface(mesh, torque_scale=lam, friction=friction, face_spacing=face_spacing)
    t1 = time.perf_counter()
    result = search_orientations(
        ggp,
        surface,
        mesh.face_areas,
        objective=objective,
        threshold_fraction=threshold_fraction,
        covering_deg=covering_deg,
        top_k=top_k,
        **search_options,
    )
    t2 = time.perf_counter()
    grasps = tuple(contacts_at(ggp, surface, c) for c in result.top)
    t3 = time.perf_counter()
    timings = {"surface": t1 - t0, **result.timings_s, "contacts": t3 - t2, "total": t3 - t0}
    return ContactSynthesis(grasps, result.certificate, surface, ggp.quality, timings)
