"""The validated object mesh (design sections 1, 2 and 5).

An :class:`ObjectMesh` is the output of the runtime stage "load/validate": a
triangle mesh in the object frame (origin at the centre of mass, metres) with unit
outward face normals, face areas, and a record of every repair and warning. It is
plain, immutable data: the arrays are read-only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray


@dataclass(frozen=True)
class SolidRepair:
    """How the input surface was made into the closed solid the planner uses
    (:func:`planner.mesh.solid.make_solid`).

    Attributes:
        input_faces: Faces of the input after cleaning (merged vertices, degenerate and
            duplicate faces dropped).
        faces: Faces of the solid.
        simplified: The input was over the face budget and was quadric-simplified.
        face_budget: The face budget [faces] (``None``: no simplification asked).
        holes_filled: Boundary loops closed by a fan (any size).
        remeshed: Hole filling and winding fixes did not give a closed solid: it is the
            watertight remesh of :mod:`planner.mesh.remesh`.
        remesh_pitch_m: The remesh's grid spacing [m] (``None`` if not remeshed).
        hausdorff_m: Estimated Hausdorff distance [m] between the input surface and the
            solid's (0 when the surface is unchanged).
        input_to_solid_m: Largest distance [m] from the input surface to the solid's.
        solid_to_input_m: Largest distance [m] from the solid's surface to the input
            (hole caps and remesh pieces far from any input face).
        steps: What was done, in order (also in ``ObjectMesh.repairs``).
    """

    input_faces: int
    faces: int
    simplified: bool
    face_budget: int | None
    holes_filled: int
    remeshed: bool
    remesh_pitch_m: float | None
    hausdorff_m: float
    input_to_solid_m: float
    solid_to_input_m: float
    steps: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        """The plan's ``object.repair`` section (distances in mm)."""
        return {
            "input_faces": self.input_faces,
            "faces": self.faces,
            "simplified": self.simplified,
            "face_budget": self.face_budget,
            "holes_filled": self.holes_filled,
            "remeshed": self.remeshed,
            "remesh_pitch_mm": None if self.remesh_pitch_m is None else 1e3 * self.remesh_pitch_m,
            "hausdorff_mm": 1e3 * self.hausdorff_m,
            "input_to_solid_mm": 1e3 * self.input_to_solid_m,
            "solid_to_input_mm": 1e3 * self.solid_to_input_m,
            "hausdorff_method": "estimated: max over area-weighted samples of the exact "
            "point-to-triangle distance to the other surface (KD-tree candidates)",
            "steps": list(self.steps),
        }


@dataclass(frozen=True, eq=False)
class ObjectMesh:
    """A validated triangle mesh in the object frame: origin at the centre of mass, metres.

    Attributes:
        vertices: (V, 3) vertex positions [m], centre of mass at the origin.
        faces: (F, 3) vertex indices, counter-clockwise seen from outside.
        face_normals: (F, 3) unit outward face normals.
        face_areas: (F,) face areas [m^2], positive (a solid's repair may keep a few
            zero-area faces where dropping them would open it; their normal is their
            neighbours').
        com_in_file: (3,) centre of mass in the file's frame after scaling [m]: a file
            point ``p`` is at ``p * scale - com_in_file`` in the object frame.
        scale: Factor applied to the file's coordinates (1.0 if none was given).
        volume: Enclosed volume [m^3]; ``None`` if the mesh is not closed.
        watertight: Every edge is shared by exactly two faces with opposite winding.
        repairs: Human-readable descriptions of what was repaired.
        warnings: Human-readable non-fatal problems (open mesh, likely millimetres...).
        path: The file the mesh came from, or ``None`` for arrays.
        sha256: Hex digest of the validated ``vertices`` (little-endian float64) and
            ``faces`` (little-endian int64), for caches and the grasp library.
        solid: How the input was made a solid (``load_mesh(..., solid=True)``), else
            ``None``.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    face_normals: NDArray[np.float64]
    face_areas: NDArray[np.float64]
    com_in_file: NDArray[np.float64]
    scale: float
    volume: float | None
    watertight: bool
    repairs: tuple[str, ...]
    warnings: tuple[str, ...]
    path: str | None
    sha256: str
    solid: SolidRepair | None = None

    @property
    def max_radius(self) -> float:
        """Largest distance [m] from the centre of mass to the surface (``lam = 1/max_radius``).

        The distance to a fixed point is convex, so its maximum over a triangle is at
        a vertex: the maximum over the vertices is exact.
        """
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    @property
    def n_faces(self) -> int:
        """Number of triangles."""
        return int(self.faces.shape[0])

    @property
    def extents(self) -> NDArray[np.float64]:
        """(3,) axis-aligned bounding-box side lengths [m]."""
        return np.ptp(self.vertices, axis=0)

    @property
    def area(self) -> float:
        """Total surface area [m^2]."""
        return float(self.face_areas.sum())

    @property
    def face_centroids(self) -> NDArray[np.float64]:
        """(F, 3) centroids of the faces [m]."""
        return self.vertices[self.faces].mean(axis=1)

    def to_trimesh(self) -> trimesh.Trimesh:
        """A new (mutable) ``trimesh.Trimesh`` with the same vertices, faces and normals."""
        return trimesh.Trimesh(
            vertices=self.vertices.copy(),
            faces=self.faces.copy(),
            face_normals=self.face_normals.copy(),
            process=False,
            validate=False,
        )


def triangle_geometry(
    vertices: NDArray[np.float64], faces: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Face areas (F,) [m^2] and the raw cross products (F, 3) ``(b - a) x (c - a)``."""
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return 0.5 * np.linalg.norm(cross, axis=1), cross


def volume_and_centroid(
    vertices: NDArray[np.float64], faces: NDArray[np.int64]
) -> tuple[float, NDArray[np.float64]]:
    """Signed volume [m^3] and volume centroid (3,) [m] of a closed, oriented mesh.

    Divergence theorem: the mesh is a sum of signed tetrahedra (reference point, face).
    The reference point is the bounding-box centre, which keeps the sums well
    conditioned for meshes far from the origin. Positive volume means outward
    normals. The centroid is meaningless if the volume is (near) zero.
    """
    ref = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    tri = vertices[faces] - ref
    six_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
    total = float(six_vol.sum())
    if total == 0.0:
        return 0.0, ref
    centroid = (six_vol[:, None] * tri.sum(axis=1)).sum(axis=0) / (4.0 * total)
    return total / 6.0, centroid + ref


def surface_centroid(
    vertices: NDArray[np.float64], faces: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Area-weighted centroid (3,) [m] of the surface (the COM of a thin uniform shell)."""
    areas, _ = triangle_geometry(vertices, faces)
    centres = vertices[faces].mean(axis=1)
    return (areas[:, None] * centres).sum(axis=0) / areas.sum()
