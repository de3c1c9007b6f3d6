"""Hand-object scenes composed with `mujoco.MjSpec`.

`build_scene` puts the Salisbury hand and one object mesh into a model:

- base "floating": the palm gets a free joint `palm_freejoint` (IK moves the palm);
  base "fixed": the palm is welded to the world at the given pose (simulation).
- The object is a free body `object` (joint `object_freejoint`) whose frame is the
  mesh's own frame. Its collision geoms `object_part_<i>` are the convex parts of
  `convex_decomposition` (a convex mesh is used as it is); a visual geom
  `object_visual` shows the original mesh. Mass, centre of mass and inertia come
  from the original mesh and `density` (trimesh), set as an explicit inertial.
- contact "frictionless": condim 1 on every collision geom (the paper's model);
  contact "frictional": condim 3, friction `mu`, elliptic cones.
- A hand file with a default class `hand_contact` (the squeeze protocol's
  `scene_squeeze.xml`) gives its solref and solimp to the hand's collision geoms
  (MJCF cannot re-class the geoms of an included file).

The keyframes of the hand (open, power_wrap, pinch) are kept, extended to the full
qpos: palm pose (if floating), hand joints, object pose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError, ModelError
from planner.hand.decompose import MeshLike, as_arrays, convex_decomposition
from planner.hand.model import HAND_XML, JOINT_NAMES, PALM_BODY, hand_qpos_indices

BaseMode = Literal["floating", "fixed"]
ContactMode = Literal["frictionless", "frictional"]
OBJECT_BODY = "object"
HAND_CONTACT_CLASS = "hand_contact"
"""Default class of a hand file whose solref and solimp the hand's collision geoms get."""


@dataclass(frozen=True)
class SceneInfo:
    """Names and ids of a scene built by `build_scene`.

    Attributes:
        base: "floating" or "fixed".
        contact: "frictionless" or "frictional".
        mu: Sliding friction coefficient (0 when frictionless).
        object_body_id: Body id of the object.
        object_geom_ids: (P,) ids of the object's convex collision parts.
        hand_geom_ids: (G,) ids of the hand's collision geoms.
        hand_geom_names: (G,) their names.
        hand_qpos_adr: (9,) qpos addresses of the hand joints (`JOINT_NAMES` order).
        object_qpos_adr: qpos address of the object's free joint (pos 3, wxyz 4).
        palm_qpos_adr: qpos address of the palm's free joint, or -1 for a fixed base.
        object_mass: Object mass [kg].
        object_volume: Object volume [m^3].
    """

    base: BaseMode
    contact: ContactMode
    mu: float
    object_body_id: int
    object_geom_ids: tuple[int, ...]
    hand_geom_ids: tuple[int, ...]
    hand_geom_names: tuple[str, ...]
    hand_qpos_adr: tuple[int, ...]
    object_qpos_adr: int
    palm_qpos_adr: int
    object_mass: float
    object_volume: float


def _pose(pos: ArrayLike, wxyz: ArrayLike, what: str) -> tuple[NDArray, NDArray]:
    p = finite_array(pos, f"{what}_pos", ndim=1)
    q = finite_array(wxyz, f"{what}_wxyz", ndim=1)
    if p.shape != (3,) or q.shape != (4,) or np.linalg.norm(q) < 1e-9:
        raise InvalidInputError(f"{what} pose needs pos (3,) and a nonzero wxyz (4,)")
    return p, q / np.linalg.norm(q)


def build_scene(
    mesh: MeshLike,
    *,
    base: BaseMode = "fixed",
    contact: ContactMode = "frictional",
    mu: float = 0.6,
    density: float = 500.0,
    object_pos: ArrayLike = (0.0, 0.0, 0.05),
    object_wxyz: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    palm_pos: ArrayLike = (0.0, 0.0, 0.0),
    palm_wxyz: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    gravity: bool = True,
    cache_dir: str | Path | None = None,
    hand_xml: str | Path = HAND_XML,
) -> tuple[mujoco.MjModel, SceneInfo]:
    """Compile the hand plus one free object mesh into a MuJoCo model.

    Args:
        mesh: Object mesh in its own frame [m] (closed; convex or not).
        base: "floating" (palm free joint) or "fixed" (palm welded at the palm pose).
        contact: "frictionless" (condim 1) or "frictional" (condim 3, elliptic cones).
        mu: Sliding friction coefficient for "frictional".
        density: Object density [kg/m^3].
        object_pos, object_wxyz: Initial object pose (qpos0 and keyframes).
        palm_pos, palm_wxyz: Palm pose (the weld for "fixed", qpos0 for "floating").
        gravity: Keep gravity (-9.81 z) or switch it off.
        cache_dir: CoACD cache folder (see `convex_decomposition`).
        hand_xml: The hand model file; `SCENE_XML` adds a floor, light and skybox
            (for pictures), `scene_squeeze.xml` the squeeze protocol's solver
            (`planner.hand.squeeze.SQUEEZE_XML`), `HAND_XML` (default) is the bare hand.

    Returns:
        The compiled model and a `SceneInfo`.
    """
    if base not in ("floating", "fixed"):
        raise InvalidInputError(f"base must be 'floating' or 'fixed', got {base!r}")
    if contact not in ("frictionless", "frictional"):
        raise InvalidInputError(f"contact must be 'frictionless' or 'frictional', got {contact!r}")
    if not (np.isfinite(mu) and mu >= 0) or not (np.isfinite(density) and density > 0):
        raise InvalidInputError(f"need mu >= 0 and density > 0, got {mu}, {density}")
    obj_p, obj_q = _pose(object_pos, object_wxyz, "object")
    palm_p, palm_q = _pose(palm_pos, palm_wxyz, "palm")
    v, f = as_arrays(mesh)
    decomposition = convex_decomposition(v, f, cache_dir=cache_dir)
    solid = trimesh.Trimesh(v, f, process=True)
    solid.density = density

    spec = _hand_spec(hand_xml, base, contact, gravity, palm_p, palm_q)
    _add_object(spec, v, f, decomposition.parts, solid, obj_p, obj_q)
    _set_contact_model(spec, contact, mu)
    _extend_keyframes(spec, hand_xml, base, palm_p, palm_q, obj_p, obj_q)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise ModelError(f"scene does not compile: {exc}") from None
    if base == "floating":
        adr = model.jnt_qposadr[model.joint("palm_freejoint").id]
        model.qpos0[adr : adr + 7] = np.concatenate([palm_p, palm_q])
    return model, _scene_info(model, base, contact, mu, len(decomposition.parts), solid)


def _hand_spec(
    hand_xml: str | Path,
    base: BaseMode,
    contact: ContactMode,
    gravity: bool,
    palm_p: NDArray,
    palm_q: NDArray,
) -> mujoco.MjSpec:
    """The hand's spec with the palm at its pose (free or welded), gravity, cone and
    the `HAND_CONTACT_CLASS` contact parameters."""
    spec = mujoco.MjSpec.from_file(str(hand_xml))
    palm = spec.body(PALM_BODY)
    if palm is None:
        raise ModelError(f"{hand_xml} has no body {PALM_BODY!r}")
    palm.pos, palm.quat = palm_p, palm_q
    if base == "floating":
        palm.add_freejoint(name="palm_freejoint")
    if not gravity:
        spec.option.gravity = [0.0, 0.0, 0.0]
    if contact == "frictional":
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    hand_contact = spec.find_default(HAND_CONTACT_CLASS)
    if hand_contact is not None:
        for geom in spec.geoms:
            if geom.name.endswith("_collision"):
                geom.solref = hand_contact.geom.solref
                geom.solimp = hand_contact.geom.solimp
    return spec


def _add_object(
    spec: mujoco.MjSpec,
    v: NDArray,
    f: NDArray,
    parts: Sequence[tuple[NDArray, NDArray]],
    solid: trimesh.Trimesh,
    obj_p: NDArray,
    obj_q: NDArray,
) -> None:
    """Add the free object body: explicit inertia, visual mesh, convex collision parts."""
    body = spec.worldbody.add_body(name=OBJECT_BODY, pos=obj_p, quat=obj_q)
    body.add_freejoint(name="object_freejoint")
    body.explicitinertial = True
    body.mass = float(solid.mass)
    body.ipos = np.asarray(solid.center_mass)
    body.fullinertia = _full_inertia(solid.moment_inertia)
    # The body's inertia is explicit; "shell" keeps MuJoCo's own per-mesh inertia (used
    # only to centre each mesh) from failing on thin parts or non-manifold visual meshes.
    shell = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    spec.add_mesh(name="object_mesh", uservert=v.ravel(), userface=f.ravel(), inertia=shell)
    body.add_geom(
        name="object_visual",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname="object_mesh",
        contype=0,
        conaffinity=0,
        group=2,
        density=0,
        rgba=[0.85, 0.55, 0.25, 1],
    )
    for i, (pv, pf) in enumerate(parts):
        spec.add_mesh(
            name=f"object_part_{i}", uservert=pv.ravel(), userface=pf.ravel(), inertia=shell
        )
        body.add_geom(
            name=f"object_part_{i}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=f"object_part_{i}",
            group=3,
            density=0,
            rgba=[0.9, 0.6, 0.3, 0.5],
        )


def _set_contact_model(spec: mujoco.MjSpec, contact: ContactMode, mu: float) -> None:
    """condim (and friction `mu` when frictional) on every hand and object collision geom."""
    condim = 1 if contact == "frictionless" else 3
    for geom in spec.geoms:
        if geom.name.endswith("_collision") or geom.name.startswith("object_part_"):
            geom.condim = condim
            if contact == "frictional":
                geom.friction = [mu, 0.005, 0.0001]


def _extend_keyframes(
    spec: mujoco.MjSpec,
    hand_xml: str | Path,
    base: BaseMode,
    palm_p: NDArray,
    palm_q: NDArray,
    obj_p: NDArray,
    obj_q: NDArray,
) -> None:
    """Extend the hand's keyframes to the scene's qpos: palm pose (if floating), hand
    joints, object pose."""
    for key in spec.keys:
        hand = np.asarray(key.qpos, dtype=float)
        if hand.size != len(JOINT_NAMES):
            raise ModelError(f"keyframe {key.name!r} of {hand_xml} must have 9 qpos")
        palm_part = np.concatenate([palm_p, palm_q]) if base == "floating" else np.zeros(0)
        key.qpos = np.concatenate([palm_part, hand, obj_p, obj_q])


def _scene_info(
    model: mujoco.MjModel,
    base: BaseMode,
    contact: ContactMode,
    mu: float,
    n_parts: int,
    solid: trimesh.Trimesh,
) -> SceneInfo:
    """The `SceneInfo` of a compiled scene."""
    hand_geoms = [i for i in range(model.ngeom) if model.geom(i).name.endswith("_collision")]
    return SceneInfo(
        base=base,
        contact=contact,
        mu=float(mu) if contact == "frictional" else 0.0,
        object_body_id=int(model.body(OBJECT_BODY).id),
        object_geom_ids=tuple(int(model.geom(f"object_part_{i}").id) for i in range(n_parts)),
        hand_geom_ids=tuple(hand_geoms),
        hand_geom_names=tuple(model.geom(i).name for i in hand_geoms),
        hand_qpos_adr=tuple(int(a) for a in hand_qpos_indices(model)),
        object_qpos_adr=int(model.jnt_qposadr[model.joint("object_freejoint").id]),
        palm_qpos_adr=(
            int(model.jnt_qposadr[model.joint("palm_freejoint").id]) if base == "floating" else -1
        ),
        object_mass=float(solid.mass),
        object_volume=float(abs(solid.volume)),
    )


def _full_inertia(tensor: NDArray[np.float64]) -> NDArray[np.float64]:
    """MuJoCo `fullinertia` (ixx, iyy, izz, ixy, ixz, iyz) from a 3x3 tensor at the COM."""
    t = np.asarray(tensor, dtype=float)
    return np.array([t[0, 0], t[1, 1], t[2, 2], t[0, 1], t[0, 2], t[1, 2]])
