"""Object meshes: loading, validation and repair, and sharp features (DESIGN.md section 5).

``load_mesh`` / ``mesh_from_arrays`` turn a file or arrays into an :class:`ObjectMesh`
in the object frame (origin at the centre of mass, metres) or raise
:class:`planner.exceptions.MeshError` with a message naming the file and the problem.
``sharp_edges`` and ``sharp_vertices`` give the edge and vertex candidate contacts.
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
from planner.mesh.io import SUPPORTED_FORMATS, load_mesh
from planner.mesh.object_mesh import ObjectMesh
from planner.mesh.repair import LIKELY_MM_EXTENT, MAX_HOLE_EDGES, mesh_from_arrays

__all__ = [
    "LIKELY_MM_EXTENT",
    "MAX_HOLE_EDGES",
    "SUPPORTED_FORMATS",
    "FaceAdjacency",
    "ObjectMesh",
    "SharpEdges",
    "SharpVertices",
    "face_adjacency",
    "load_mesh",
    "mesh_from_arrays",
    "sharp_edges",
    "sharp_vertices",
]
