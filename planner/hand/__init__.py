"""The hand stage's model layer: the Salisbury hand in MuJoCo and hand-object scenes.

- `model`: paths, names, joint ranges, keyframes, contact surfaces and site frames.
- `decompose`: convex decomposition of object meshes (CoACD, cached on disk).
- `scene`: hand + object models built with `mujoco.MjSpec`.
- `contacts`: hand-object contacts and signed distances from MuJoCo.
- `render`: offscreen render of a scene to PNG.

Contact-site convention: a site's z-axis points out of the link's contact surface
toward the object; the object's outward normal at that contact is `-z`.
"""

from planner.hand.contacts import (
    HandContact,
    HandObjectDistances,
    hand_object_contacts,
    hand_object_distances,
)
from planner.hand.decompose import ConvexDecomposition, convex_decomposition
from planner.hand.model import (
    ACTUATOR_NAMES,
    CONTACT_SITE_NAMES,
    CONTACT_SURFACES,
    FINGERS,
    HAND_XML,
    JOINT_NAMES,
    KEYFRAME_NAMES,
    MODEL_DIR,
    SCENE_XML,
    ContactFrames,
    ContactSurface,
    contact_site_frames,
    forward_kinematics,
    hand_qpos_indices,
    joint_ranges,
    keyframe,
    load_hand_model,
)
from planner.hand.render import Camera, render_png
from planner.hand.scene import SceneInfo, build_scene

__all__ = [
    "ACTUATOR_NAMES",
    "CONTACT_SITE_NAMES",
    "CONTACT_SURFACES",
    "FINGERS",
    "HAND_XML",
    "JOINT_NAMES",
    "KEYFRAME_NAMES",
    "MODEL_DIR",
    "SCENE_XML",
    "Camera",
    "ContactFrames",
    "ContactSurface",
    "ConvexDecomposition",
    "HandContact",
    "HandObjectDistances",
    "SceneInfo",
    "build_scene",
    "contact_site_frames",
    "convex_decomposition",
    "forward_kinematics",
    "hand_object_contacts",
    "hand_object_distances",
    "hand_qpos_indices",
    "joint_ranges",
    "keyframe",
    "load_hand_model",
    "render_png",
]
