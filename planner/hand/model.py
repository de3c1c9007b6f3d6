"""The Salisbury hand model: paths, names, joint ranges, keyframes, contact-site frames.

The model lives in `models/salisbury_hand/` (MuJoCo Menagerie layout). Frames:

- Palm frame: origin at the centre of the palm's contact face, +z out of the palm.
- Contact sites (group 4): the site z-axis points out of the link's contact surface
  toward where a grasped object would be. The object's outward normal at that contact
  is therefore `-z_site`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner._validate import finite_array
from planner.exceptions import InvalidInputError, ModelError
from planner.rotations import quaternion_to_matrix

MODEL_DIR: Path = Path(__file__).resolve().parents[2] / "models" / "salisbury_hand"
"""Folder of the hand model (`salisbury_hand.xml`, `scene.xml`, README, pictures)."""
HAND_XML: Path = MODEL_DIR / "salisbury_hand.xml"
SCENE_XML: Path = MODEL_DIR / "scene.xml"

FINGERS: tuple[str, ...] = ("f1", "f2", "th")
"""Finger prefixes: f1 (+y) and f2 (-y) side by side at +x, the thumb th opposing at -x."""
PALM_BODY = "palm"
LINK_BODIES: tuple[str, ...] = (PALM_BODY,) + tuple(
    f"{f}_{link}" for f in FINGERS for link in ("proximal", "middle", "distal")
)
JOINT_NAMES: tuple[str, ...] = tuple(f"{f}_j{i}" for f in FINGERS for i in (1, 2, 3))
ACTUATOR_NAMES: tuple[str, ...] = tuple(f"{f}_a{i}" for f in FINGERS for i in (1, 2, 3))
CONTACT_SITE_NAMES: tuple[str, ...] = ("palm_contact",) + tuple(
    f"{f}_{s}_contact" for f in FINGERS for s in ("middle", "distal", "tip")
)
KEYFRAME_NAMES: tuple[str, ...] = ("open", "power_wrap", "pinch")

# Dimensions of the model in metres (also in the model README; tested against the XML).
PROXIMAL_LENGTH = 0.020
"""Distance from joint 1 (on the palm face) to joint 2 along the straight finger."""
MIDDLE_LENGTH = 0.050
"""Distance between the parallel flexion axes j2 and j3."""
DISTAL_LENGTH = 0.045
"""Distance from j3 to the end of the fingertip."""
LINK_HALF_WIDTH = 0.009
"""Half thickness of the middle and distal links (and radius of the fingertip)."""


@dataclass(frozen=True)
class ContactSurface:
    """Where a contact may lie on one link, in the link body's frame.

    A contact point is `center + axes.T @ s` with `|s_k| <= half_lengths[k]`; the
    link's outward normal there is `normal` (the site z-axis), the object's is `-normal`.

    Attributes:
        site: Name of the contact site at `center`.
        body: Name of the link body whose frame the vectors are expressed in.
        geom: Name of the collision geom carrying the surface.
        center: (3,) site position in the body frame [m].
        normal: (3,) unit outward normal of the link surface in the body frame.
        axes: (k, 3) unit directions the contact may slide along, orthogonal to
            `normal`; k = 2 for the palm face, 1 for a link face, 0 for a fingertip.
        half_lengths: (k,) how far the contact may slide along each axis [m].
    """

    site: str
    body: str
    geom: str
    center: tuple[float, float, float]
    normal: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]
    half_lengths: tuple[float, ...]


def _finger_surfaces(f: str) -> tuple[ContactSurface, ...]:
    w = LINK_HALF_WIDTH
    return (
        ContactSurface(
            f"{f}_middle_contact",
            f"{f}_middle",
            f"{f}_middle_collision",
            (w, 0.0, MIDDLE_LENGTH / 2),
            (1.0, 0.0, 0.0),
            ((0.0, 0.0, 1.0),),
            (0.020,),
        ),
        ContactSurface(
            f"{f}_distal_contact",
            f"{f}_distal",
            f"{f}_distal_collision",
            (w, 0.0, 0.018),
            (1.0, 0.0, 0.0),
            ((0.0, 0.0, 1.0),),
            (0.015,),
        ),
        ContactSurface(
            f"{f}_tip_contact",
            f"{f}_distal",
            f"{f}_tip_collision",
            (0.0, 0.0, DISTAL_LENGTH),
            (0.0, 0.0, 1.0),
            (),
            (),
        ),
    )


CONTACT_SURFACES: tuple[ContactSurface, ...] = (
    ContactSurface(
        "palm_contact",
        PALM_BODY,
        "palm_collision",
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 1.0),
        ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
        (0.020, 0.035),
    ),
) + tuple(s for f in FINGERS for s in _finger_surfaces(f))
"""Contact surfaces in `CONTACT_SITE_NAMES` order: palm face, then per finger the inner
faces of the middle and distal links (slide along the link axis) and the fingertip."""


@dataclass(frozen=True)
class ContactFrames:
    """Positions and normals of contact sites in the world frame.

    Attributes:
        names: (n,) site names.
        positions: (n, 3) site positions [m].
        normals: (n, 3) unit site z-axes: outward normals of the link surfaces.
    """

    names: tuple[str, ...]
    positions: NDArray[np.float64]
    normals: NDArray[np.float64]

    @property
    def object_normals(self) -> NDArray[np.float64]:
        """(n, 3) the grasped object's outward normals at the contacts (`-normals`)."""
        return -self.normals


def finger_joints(finger: str) -> list[int]:
    """Indices of `finger`'s (j1, j2, j3) in `JOINT_NAMES` (`finger` in `FINGERS`)."""
    return [JOINT_NAMES.index(f"{finger}_j{k}") for k in (1, 2, 3)]


def load_hand_model(*, scene: bool = False) -> mujoco.MjModel:
    """Compile the hand alone (palm fixed at the origin), or `scene.xml` if `scene`."""
    path = SCENE_XML if scene else HAND_XML
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, FileNotFoundError) as exc:
        raise ModelError(f"cannot compile {path}: {exc}") from None


def _ids(model: mujoco.MjModel, objtype: mujoco.mjtObj, names: tuple[str, ...]) -> NDArray:
    ids = np.array([mujoco.mj_name2id(model, objtype, n) for n in names], dtype=int)
    if np.any(ids < 0):
        missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
        raise ModelError(f"model has no {objtype.name[6:].lower()} named {missing}")
    return ids


def hand_qpos_indices(model: mujoco.MjModel) -> NDArray[np.int_]:
    """(9,) qpos addresses of the hand joints, in `JOINT_NAMES` order."""
    return model.jnt_qposadr[_ids(model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAMES)].copy()


def joint_ranges(model: mujoco.MjModel) -> NDArray[np.float64]:
    """(9, 2) lower and upper limits of the hand joints [rad], `JOINT_NAMES` order."""
    return model.jnt_range[_ids(model, mujoco.mjtObj.mjOBJ_JOINT, JOINT_NAMES)].copy()


def keyframe(model: mujoco.MjModel, name: str) -> NDArray[np.float64]:
    """(9,) hand joint angles [rad] of the keyframe `name` (`JOINT_NAMES` order)."""
    valid = [model.key(i).name for i in range(model.nkey)]
    if name not in valid:
        raise InvalidInputError(f"unknown keyframe {name!r}; valid names: {valid}")
    return model.key(name).qpos[hand_qpos_indices(model)].copy()


def contact_site_frames(
    model: mujoco.MjModel, data: mujoco.MjData, names: tuple[str, ...] = CONTACT_SITE_NAMES
) -> ContactFrames:
    """Contact-site frames from `data` (call `mj_kinematics` or `mj_forward` first)."""
    ids = _ids(model, mujoco.mjtObj.mjOBJ_SITE, names)
    positions = data.site_xpos[ids].copy()
    normals = data.site_xmat[ids].reshape(-1, 3, 3)[:, :, 2].copy()
    return ContactFrames(tuple(names), positions, normals)


def forward_kinematics(
    model: mujoco.MjModel,
    joints: ArrayLike,
    palm_pos: ArrayLike = (0.0, 0.0, 0.0),
    palm_wxyz: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    names: tuple[str, ...] = CONTACT_SITE_NAMES,
) -> ContactFrames:
    """Contact-site frames in the world for a palm pose and 9 joint angles.

    Works on any model containing the hand (the hand alone or a built scene): the
    frames are computed relative to the palm body and then placed at `palm_pos`,
    `palm_wxyz` (unit quaternion, w first).

    Args:
        model: A model containing the hand.
        joints: (9,) joint angles [rad] in `JOINT_NAMES` order.
        palm_pos: (3,) palm position in the world [m].
        palm_wxyz: (4,) palm orientation.
        names: Sites to report.
    """
    q = finite_array(joints, "joints", ndim=1)
    pos = finite_array(palm_pos, "palm_pos", ndim=1)
    quat = finite_array(palm_wxyz, "palm_wxyz", ndim=1)
    if q.shape != (len(JOINT_NAMES),) or pos.shape != (3,) or quat.shape != (4,):
        raise InvalidInputError(
            f"need joints (9,), palm_pos (3,), palm_wxyz (4,); got {q.shape}, {pos.shape}, "
            f"{quat.shape}"
        )
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise InvalidInputError("palm_wxyz must be a nonzero quaternion")
    data = mujoco.MjData(model)
    data.qpos[hand_qpos_indices(model)] = q
    mujoco.mj_kinematics(model, data)
    palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PALM_BODY)
    if palm < 0:
        raise ModelError("model has no body named 'palm'")
    local = contact_site_frames(model, data, names)
    r_palm = data.xmat[palm].reshape(3, 3)
    rot = quaternion_to_matrix(quat / norm) @ r_palm.T
    positions = (local.positions - data.xpos[palm]) @ rot.T + pos
    return ContactFrames(local.names, positions, local.normals @ rot.T)
