"""Scene nodes of the viewer (viser): the object, heat map, regions, contacts, prototype.

Node layout (every group is a frame, so a playback can move it as one):

- ``/object`` (frame), ``/object/mesh`` (plain), ``/object/heatmap`` (per-face values
  as vertex colours of an unshared-vertex copy);
- ``/regions`` (frame), ``/regions/contact_<i>`` (exact region polygons of contact i,
  triangulated, lifted a little along the face normals);
- ``/contacts`` (frame), ``/contacts/points``, ``/contacts/normals`` (outward),
  ``/contacts/forces`` (primitive forces pushing on the object, ending at the contact),
  ``/contacts/torques`` (``lam (p x f)`` drawn from the contact), ``/contacts/label_<i>``;
- ``/prototype``: the prototype inset (:mod:`planner.viewer.inset`).
"""

from __future__ import annotations

import numpy as np
import trimesh
import viser
from numpy.typing import NDArray

from planner.mesh import ObjectMesh
from planner.regions import ContactRegion
from planner.viewer.colors import contact_color, heat_colors, unshared_face_colors
from planner.viewer.session import GraspView

OBJECT_RGB = (200, 200, 205)
#: Frames that move with the object (squeeze playback).
GROUPS = ("/object", "/regions", "/contacts")
MAX_LABELS = 32


def extent(mesh: ObjectMesh) -> float:
    """Largest distance from the COM to a vertex [m] (the scene's length scale)."""
    return float(np.max(np.linalg.norm(mesh.vertices, axis=1)))


def region_node(i: int) -> str:
    return f"/regions/contact_{i}"


def region_mesh(
    region: ContactRegion, face_normals: NDArray[np.float64], lift: float
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Triangles of a region ``(3T, 3)``, faces ``(T, 3)``, lifted ``lift`` [m] along
    the normal of the face each triangle lies on (so it draws above the object)."""
    tris, face = region.triangles()
    if tris.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    tris = tris + lift * face_normals[face][:, None, :]
    return tris.reshape(-1, 3), np.arange(3 * tris.shape[0], dtype=np.int64).reshape(-1, 3)


def arrow_points(starts: NDArray[np.float64], vectors: NDArray[np.float64]) -> NDArray[np.float64]:
    """``(N, 2, 3)`` start/end pairs for ``add_arrows``."""
    s = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    return np.stack([s, s + np.asarray(vectors, dtype=np.float64).reshape(-1, 3)], axis=1)


def add_object(server: viser.ViserServer, mesh: ObjectMesh) -> dict[str, viser.FrameHandle]:
    """The object and the group frames that move with it; returns the frames by name."""
    frames = {g: server.scene.add_frame(g, show_axes=False) for g in GROUPS}
    server.scene.add_mesh_simple(
        "/object/mesh", mesh.vertices, mesh.faces, color=OBJECT_RGB, flat_shading=False
    )
    return frames


def set_heatmap(
    server: viser.ViserServer,
    mesh: ObjectMesh,
    face_values: NDArray[np.float64] | None,
    vmax: float,
) -> None:
    """Show ``face_values`` ``(F,)`` as the heat map (``None`` hides it)."""
    if face_values is None:
        server.scene.remove_by_name("/object/heatmap")
        server.scene.add_mesh_simple(
            "/object/mesh", mesh.vertices, mesh.faces, color=OBJECT_RGB, visible=True
        )
        return
    v, f, rgb = unshared_face_colors(mesh.vertices, mesh.faces, heat_colors(face_values, 0.0, vmax))
    tm = trimesh.Trimesh(v, f, process=False)
    tm.visual = trimesh.visual.ColorVisuals(tm, vertex_colors=rgb)
    server.scene.add_mesh_trimesh("/object/heatmap", tm)
    server.scene.add_mesh_simple(
        "/object/mesh", mesh.vertices, mesh.faces, color=OBJECT_RGB, visible=False
    )


def draw_regions(
    server: viser.ViserServer,
    mesh: ObjectMesh,
    regions: tuple[ContactRegion, ...],
    show: list[int],
    n_contacts: int,
) -> None:
    """One node per contact, ``/regions/contact_<i>``; contacts not in ``show`` are hidden."""
    lift = 2e-3 * extent(mesh)
    meshes = {i: region_mesh(r, mesh.face_normals, lift) for i, r in enumerate(regions)}
    draw_region_meshes(server, meshes, show, n_contacts)


def draw_region_meshes(
    server: viser.ViserServer,
    meshes: dict[int, tuple[NDArray[np.float64], NDArray[np.int64]]],
    show: list[int],
    n_contacts: int,
) -> None:
    """``/regions/contact_<i>`` from triangle meshes (an empty, hidden frame when a
    contact has no region, so every name is always there)."""
    for i in range(n_contacts):
        v, f = meshes.get(i, (np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)))
        if len(f) == 0:
            server.scene.add_frame(region_node(i), show_axes=False, visible=False)
            continue
        server.scene.add_mesh_simple(
            region_node(i), v, f, color=contact_color(i), side="double", visible=i in show
        )


def draw_contacts(
    server: viser.ViserServer, grasp: GraspView, size: float, *, wrenches: bool = True
) -> None:
    """Points, normals, force and torque arrows (if ``wrenches``) of the chosen contacts."""
    c = grasp.points.shape[0]
    for name in ("/contacts/forces", "/contacts/torques"):
        server.scene.remove_by_name(name)
    for i in range(c, MAX_LABELS):
        server.scene.remove_by_name(f"/contacts/label_{i}")
    colors = np.array([contact_color(i) for i in range(c)], dtype=np.uint8)
    server.scene.add_point_cloud(
        "/contacts/points",
        grasp.points,
        colors,
        point_size=0.04 * size,
        point_shape="circle",
        precision="float32",
    )
    radius = 0.006 * size
    server.scene.add_arrows(
        "/contacts/normals",
        arrow_points(grasp.points, 0.3 * size * grasp.normals),
        colors,
        shaft_radius=radius,
        head_radius=2.5 * radius,
        head_length=0.05 * size,
    )
    if wrenches and grasp.wrenches.size:
        rt = grasp.rotation.T  # prototype frame -> object frame
        k = grasp.wrenches.shape[1]
        forces = grasp.wrenches[..., :3].reshape(-1, 3) @ rt.T
        torques = grasp.wrenches[..., 3:].reshape(-1, 3) @ rt.T
        pts = np.repeat(grasp.points, k, axis=0)
        wcol = np.repeat(colors, k, axis=0)
        length = 0.25 * size
        server.scene.add_arrows(
            "/contacts/forces",
            arrow_points(pts - length * forces, length * forces),
            wcol,
            shaft_radius=0.6 * radius,
            head_radius=1.8 * radius,
            head_length=0.04 * size,
        )
        server.scene.add_arrows(
            "/contacts/torques",
            arrow_points(pts, length * torques),
            (wcol * 0.6).astype(np.uint8),
            shaft_radius=0.4 * radius,
            head_radius=1.4 * radius,
            head_length=0.03 * size,
        )
    for i in range(c):
        name = grasp.links[i] if i < len(grasp.links) and grasp.links[i] else ""
        text = f"{i} {name}".strip()
        server.scene.add_label(
            f"/contacts/label_{i}", text, position=grasp.points[i] + 0.32 * size * grasp.normals[i]
        )
