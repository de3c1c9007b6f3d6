"""The Salisbury hand in the viewer, built from the MuJoCo model's own geoms.

:class:`HandGeoms` reads every visual geom of the model (``group 2``; collision geoms
if a model has no visual ones): its type, size and colour become a small triangle
mesh in the geom's frame, and :meth:`HandGeoms.poses` gives every geom's pose for a
palm pose and 9 joint angles (``mj_kinematics``). The viewer adds one scene node per
geom, ``/hand/<geom name without "_visual">`` (e.g. ``/hand/f1_distal``), and moves
them by setting the nodes' ``position`` and ``wxyz``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from planner.exceptions import InvalidInputError
from planner.hand.model import JOINT_NAMES, PALM_BODY, hand_qpos_indices, load_hand_model

VISUAL_GROUP = 2
_GT = mujoco.mjtGeom


@dataclass(frozen=True, eq=False)
class GeomShape:
    """One geom as a mesh in its own frame.

    Attributes:
        name: Scene-node name (geom name without ``_visual``).
        geom_id: MuJoCo geom id.
        vertices: ``(V, 3)`` [m] in the geom frame.
        faces: ``(F, 3)`` vertex indices.
        rgb: Colour, 0-255.
        opacity: Alpha, 0-1.
    """

    name: str
    geom_id: int
    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    rgb: tuple[int, int, int]
    opacity: float


def geom_mesh(model: mujoco.MjModel, g: int) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Vertices ``(V, 3)`` and faces of geom ``g`` in its frame (box, sphere, capsule,
    cylinder, ellipsoid or mesh). Raises for planes, heightfields and SDFs."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == _GT.mjGEOM_BOX:
        m = trimesh.creation.box(extents=2.0 * size)
    elif t == _GT.mjGEOM_SPHERE:
        m = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == _GT.mjGEOM_CAPSULE:
        m = trimesh.creation.capsule(height=2.0 * size[1], radius=size[0], count=[16, 16])
    elif t == _GT.mjGEOM_CYLINDER:
        m = trimesh.creation.cylinder(radius=size[0], height=2.0 * size[1], sections=24)
    elif t == _GT.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.apply_scale(size)
    elif t == _GT.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        v0, nv = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        f0, nf = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        return (
            model.mesh_vert[v0 : v0 + nv].astype(np.float64),
            model.mesh_face[f0 : f0 + nf].astype(np.int64),
        )
    else:
        raise InvalidInputError(f"geom {g} has a type the viewer cannot draw ({t})")
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def _rgba(model: mujoco.MjModel, g: int) -> NDArray[np.float32]:
    mat = int(model.geom_matid[g])
    return model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]


class HandGeoms:
    """The hand's drawable geoms and their poses.

    Args:
        model: A model containing the hand (default: the hand alone).
    """

    def __init__(self, model: mujoco.MjModel | None = None) -> None:
        self.model = load_hand_model() if model is None else model
        m = self.model
        drawable = {_GT.mjGEOM_BOX, _GT.mjGEOM_SPHERE, _GT.mjGEOM_CAPSULE}
        drawable |= {_GT.mjGEOM_CYLINDER, _GT.mjGEOM_ELLIPSOID, _GT.mjGEOM_MESH}
        palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, PALM_BODY)
        if palm < 0:
            raise InvalidInputError("the model has no body named 'palm'")
        self._palm = palm
        hand_bodies = {b for b in range(m.nbody) if _under(m, b, palm)}
        ids = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in hand_bodies]
        ids = [g for g in ids if int(m.geom_type[g]) in drawable]
        visual = [g for g in ids if int(m.geom_group[g]) == VISUAL_GROUP]
        shapes = []
        for g in visual or ids:
            raw = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
            name = raw[: -len("_visual")] if raw.endswith("_visual") else raw
            v, f = geom_mesh(m, g)
            rgba = _rgba(m, g)
            rgb = tuple(int(round(255 * float(x))) for x in rgba[:3])
            shapes.append(GeomShape(name, g, v, f, (rgb[0], rgb[1], rgb[2]), float(rgba[3])))
        self.shapes: tuple[GeomShape, ...] = tuple(shapes)
        self._qadr = hand_qpos_indices(m)
        self._data = mujoco.MjData(m)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.shapes)

    def poses(
        self,
        joints: ArrayLike,
        palm_pos: ArrayLike = (0.0, 0.0, 0.0),
        palm_wxyz: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Geom positions ``(G, 3)`` [m] and orientations ``(G, 4)`` wxyz in the frame
        where the palm is at ``palm_pos``, ``palm_wxyz``, for joints ``(9,)`` [rad]
        in ``JOINT_NAMES`` order."""
        q = np.asarray(joints, dtype=np.float64).ravel()
        pos = np.asarray(palm_pos, dtype=np.float64).ravel()
        quat = np.asarray(palm_wxyz, dtype=np.float64).ravel()
        if q.shape != (len(JOINT_NAMES),) or pos.shape != (3,) or quat.shape != (4,):
            raise InvalidInputError(
                f"need joints (9,), palm_pos (3,), palm_wxyz (4,); got {q.shape}, {pos.shape}, "
                f"{quat.shape}"
            )
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(pos)) and np.all(np.isfinite(quat))):
            raise InvalidInputError("joints and palm pose must be finite")
        norm = float(np.linalg.norm(quat))
        if norm < 1e-9:
            raise InvalidInputError("palm_wxyz must be a nonzero quaternion")
        d = self._data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, d)
        r_palm = d.xmat[self._palm].reshape(3, 3)
        r_target = np.zeros(9)
        mujoco.mju_quat2Mat(r_target, quat / norm)
        rot = r_target.reshape(3, 3) @ r_palm.T
        ids = np.array([s.geom_id for s in self.shapes], dtype=np.int64)
        positions = (d.geom_xpos[ids] - d.xpos[self._palm]) @ rot.T + pos
        mats = rot @ d.geom_xmat[ids].reshape(-1, 3, 3)
        wxyz = np.zeros((ids.size, 4))
        for k, mat in enumerate(mats):
            mujoco.mju_mat2Quat(wxyz[k], mat.ravel())
        return positions, wxyz


def _under(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Is ``body`` the body ``root`` or one of its descendants?"""
    while body != root and body != 0:
        body = int(model.body_parentid[body])
    return body == root
