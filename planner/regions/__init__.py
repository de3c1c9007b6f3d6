"""Independent contact regions on meshes, exact (paper sections 7-11; design sections 4-6).

``contact_regions(mesh, ggp, R, torque_scale=lam, threshold=Q)`` gives, for every
contact of a generalized prototype, the exact part of every face where a new face
contact has contact quality ``cq_i >= Q`` (eq. 6), as polygons on the faces, with
areas, connected components over the mesh, the best point and the centre of the
largest component. ``region_areas`` / :class:`RegionSolver` evaluate region sizes at
many orientations (the region-size objective of section 10).

Modules: :mod:`.clip` (batched convex clipping in face coordinates), :mod:`.faces`
(affine wrench fields of face contacts), :mod:`.pieces` (the region on each face),
:mod:`.maxima` (best points), :mod:`.components` (connection rule), :mod:`.result`
(the result dataclasses) and :mod:`.solver` (the API).
"""

from planner.regions.result import ContactRegion, ContactRegions
from planner.regions.solver import RegionSolver, contact_regions, region_areas

__all__ = [
    "ContactRegion",
    "ContactRegions",
    "RegionSolver",
    "contact_regions",
    "region_areas",
]
