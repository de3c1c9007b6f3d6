"""The prototype inset: the prototype object, its contacts and its hand pose.

Drawn beside the target under ``/prototype`` (``/prototype/object``,
``/prototype/contacts``, ``/prototype/normals``, ``/prototype/label`` and, for a hand
prototype, ``/prototype/hand/<geom>`` in the prototype's own hand pose), turned by
``R^T`` so the prototype shows in the orientation the target has relative to it.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import viser
from numpy.typing import NDArray

from planner.grasp_prototype import GraspPrototype
from planner.mesh import ObjectMesh, load_mesh
from planner.rotations import matrix_to_quaternion
from planner.viewer.colors import contact_color
from planner.viewer.hand import HandGeoms
from planner.viewer.scene import arrow_points, extent
from planner.viewer.session import hand_pose_from


@lru_cache(maxsize=8)
def _prototype_mesh(path: Path) -> ObjectMesh | None:
    try:
        return load_mesh(path)
    except Exception:  # the inset is optional: no mesh, contacts only
        return None


def draw_inset(
    server: viser.ViserServer,
    proto: GraspPrototype,
    hand: HandGeoms,
    rotation: NDArray[np.float64],
    target_size: float,
) -> None:
    """The inset for orientation ``rotation`` beside a target of size ``target_size``."""
    pmesh = _prototype_mesh(Path(proto.object_path))
    psize = extent(pmesh) if pmesh is not None else 0.05
    offset = np.array([0.0, 1.4 * target_size + 1.4 * psize, 0.0])
    draw_prototype(
        server, pmesh, proto.points, proto.normals, rotation, offset, f"prototype {proto.name}"
    )
    pose = hand_pose_from(proto.extra.get("hand") or {}, "prototype")
    if pose is None:
        return
    pos, wxyz = hand.poses(pose.joints, pose.palm_pos, pose.palm_wxyz)
    for s, p, q in zip(hand.shapes, pos, wxyz, strict=True):
        server.scene.add_mesh_simple(
            f"/prototype/hand/{s.name}", s.vertices, s.faces, color=s.rgb, position=p, wxyz=q
        )


def draw_prototype(
    server: viser.ViserServer,
    proto_mesh: ObjectMesh | None,
    points: NDArray[np.float64],
    normals: NDArray[np.float64],
    rotation: NDArray[np.float64],
    offset: NDArray[np.float64],
    title: str,
) -> None:
    """The prototype inset at ``offset``, turned by ``rotation.T`` (prototype -> object)."""
    server.scene.remove_by_name("/prototype")
    server.scene.add_frame(
        "/prototype", show_axes=False, position=offset, wxyz=matrix_to_quaternion(rotation.T)
    )
    size = extent(proto_mesh) if proto_mesh is not None else 0.05
    if proto_mesh is not None:
        server.scene.add_mesh_simple(
            "/prototype/object",
            proto_mesh.vertices,
            proto_mesh.faces,
            color=(170, 185, 210),
            opacity=0.6,
        )
    colors = np.array([contact_color(i) for i in range(points.shape[0])], dtype=np.uint8)
    server.scene.add_point_cloud(
        "/prototype/contacts",
        points,
        colors,
        point_size=0.06 * size,
        point_shape="circle",
        precision="float32",
    )
    server.scene.add_arrows(
        "/prototype/normals",
        arrow_points(points, 0.3 * size * normals),
        colors,
        shaft_radius=0.008 * size,
        head_radius=0.02 * size,
        head_length=0.06 * size,
    )
    up = rotation @ np.array([0.0, 0.0, 1.3 * size])  # world +z in the turned frame
    server.scene.add_label("/prototype/label", title, position=up)
