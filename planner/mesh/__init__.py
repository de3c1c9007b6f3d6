"""Object meshes: loading, validation and repair, and sharp features (design section 5).

``load_mesh`` / ``mesh_from_arrays`` turn a file or arrays into an :class:`ObjectMesh`
in the object frame (origin at the centre of mass, metres) or raise
:class:`planner.exceptions.MeshError` with a message naming the file and the problem.
``load_solid`` is the planner's: the mesh repaired into a closed solid and simplified
above ``FACE_BUDGET`` faces. ``sharp_edges`` and ``sharp_vertices`` give the edge and
vertex candidate contacts.
Repairs and warnings are logged on the "planner.mesh" logger.
"""

from planner.mesh.features import (
    FaceAdjacency,
    SharpEdges,
    SharpVertices,
    face_adjacency,
    sharp_edges,
    sharp_vertices,
)
from planner.mesh.io import SUPPORTED_FORMATS, load_mesh, load_solid
from planner.mesh.object_mesh import ObjectMesh, SolidRepair
from planner.mesh.repair import LIKELY_MM_EXTENT, MAX_HOLE_EDGES, mesh_from_arrays
from planner.mesh.simplify import FACE_BUDGET

__all__ = [
    "FACE_BUDGET",
    "LIKELY_MM_EXTENT",
    "MAX_HOLE_EDGES",
    "SUPPORTED_FORMATS",
    "FaceAdjacency",
    "ObjectMesh",
    "SharpEdges",
    "SharpVertices",
    "SolidRepair",
    "face_adjacency",
    "load_mesh",
    "load_solid",
    "mesh_from_arrays",
    "sharp_edges",
    "sharp_vertices",
]
